#include "engine/classify/classify.h"

#include <algorithm>
#include <chrono>

#include "engine/classify/profile_features.h"
#include "engine/classify/scan_reference.h"
#include "engine/partition/mesh_adjacency.h"

namespace fracrecon::classify {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

struct FragmentWork {
  partition::SurfacePartition partition;
  FaceProfiles profiles;
  FeatureMatrix features;
  std::vector<uint8_t> fov_cut;  // #F
  bool coarse = false;           // CoarseSurfaceOptions apply
};

Status Validate(const ClassifyInput& in) {
  if (in.fractured_ct == nullptr || in.fractured_ct->empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "classify: no fractured CT");
  }
  if (in.fragments.empty()) return MakeError(ErrorCode::kInvalidArgument, "classify: no fragment surfaces");
  for (size_t i = 0; i < in.fragments.size(); ++i) {
    if (in.fragments[i] == nullptr || in.fragments[i]->TriangleCount() == 0) {
      return MakeError(ErrorCode::kInvalidArgument, "classify: fragment " + std::to_string(i) + " is empty");
    }
  }
  if ((in.intact_ct == nullptr) != (in.intact_surface == nullptr)) {
    return MakeError(ErrorCode::kInvalidArgument, "classify: intact_ct and intact_surface go together");
  }
  if (in.intact_ct != nullptr && (in.intact_ct->empty() || in.intact_surface->TriangleCount() == 0)) {
    return MakeError(ErrorCode::kInvalidArgument, "classify: empty intact CT or surface");
  }
  for (const PatchOverride& o : in.overrides) {
    if (o.fragment < 0 || o.fragment >= static_cast<int>(in.fragments.size())) {
      return MakeError(ErrorCode::kInvalidArgument, "classify: override names fragment " +
                                                        std::to_string(o.fragment) + ", out of range");
    }
  }
  return {};
}

void AddBoxLabels(const std::vector<TrainingBox>& boxes, bool on_intact, const Vertices& centroids,
                  std::vector<int>& labels, std::array<int, kSurfaceClassCount>& counts) {
  for (const TrainingBox& b : boxes) {
    if (b.on_intact != on_intact) continue;
    for (Eigen::Index f = 0; f < centroids.rows(); ++f) {
      if (!b.box_mm.contains(centroids.row(f).transpose())) continue;
      labels[static_cast<size_t>(f)] = static_cast<int>(b.label);
      ++counts[static_cast<size_t>(b.label)];
    }
  }
}

}  // namespace

std::vector<uint8_t> FragmentClasses::OuterFaces() const {
  std::vector<uint8_t> out(face_class.size());
  for (size_t f = 0; f < face_class.size(); ++f) out[f] = IsOuterSurface(face_class[f]) ? 1 : 0;
  return out;
}

void SumClassAreas(const Mesh& mesh, FragmentClasses& c) {
  const Eigen::VectorXd areas = FaceAreas(mesh);
  c.periosteal_mm2 = c.fracture_mm2 = c.articular_mm2 = 0.0;
  for (int f = 0; f < mesh.TriangleCount() && f < static_cast<int>(c.face_class.size()); ++f) {
    switch (c.face_class[static_cast<size_t>(f)]) {
      case SurfaceClass::kPeriosteal: c.periosteal_mm2 += areas(f); break;
      case SurfaceClass::kFracture: c.fracture_mm2 += areas(f); break;
      case SurfaceClass::kArticular: c.articular_mm2 += areas(f); break;
    }
  }
  c.total_mm2 = c.periosteal_mm2 + c.fracture_mm2 + c.articular_mm2;
}

Result<ClassifyResult> ClassifyFragments(const ClassifyInput& input, const ClassifyOptions& options,
                                         const Progress& progress) {
  FRACRECON_RETURN_IF_ERROR(Validate(input));
  const ProfileOptions& po = options.profile;
  if (!(po.begin_mm < 0.0 && po.end_mm > 0.0 && po.step_mm > 0.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "classify: profile must span t < 0 < t with step > 0");
  }
  ClassifyResult result;
  ModelSummary& summary = result.model;
  const size_t k = input.fragments.size();

  const auto ProfileFor = [&](bool coarse) {
    ProfileOptions p = po;
    p.align_to_edge = po.align_to_edge || (coarse && options.coarse.align_to_edge);
    return p;
  };

  // 1. Partition and profiles of every fragment.
  auto t0 = Clock::now();
  std::vector<FragmentWork> work(k);
  double partition_s = 0.0;
  for (size_t i = 0; i < k; ++i) {
    const auto tp = Clock::now();
    FRACRECON_ASSIGN_OR_RETURN(
        work[i].partition,
        partition::PartitionSurface(*input.fragments[i], options.partition,
                                    progress.Sub(0.6 * i / k, 0.6 * (i + 0.8) / k)));
    partition_s += Seconds(tp);
    work[i].coarse = work[i].partition.mean_edge_mm >= options.coarse.min_mean_edge_mm;
    work[i].profiles = SampleFaceProfiles(*input.fragments[i], *input.fractured_ct, ProfileFor(work[i].coarse));
    work[i].features = ComputeProfileFeatures(work[i].profiles.hu, po);
    work[i].fov_cut = FieldOfViewCutFaces(work[i].profiles.centroids, work[i].profiles.normals,
                                          *input.fractured_ct, options.field_of_view);
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("classify"));
  }
  result.timings_s.emplace_back("partition", partition_s);
  result.timings_s.emplace_back("fragment profiles", Seconds(t0) - partition_s);
  progress.Report(0.6, "classify: partitions and profiles");

  // 2. Training sets.
  t0 = Clock::now();
  std::vector<FeatureMatrix> train_x;
  std::vector<int> train_y;
  auto append = [&](const FeatureMatrix& x, const std::vector<int>& y) {
    train_x.push_back(x);
    train_y.insert(train_y.end(), y.begin(), y.end());
  };
  const bool use_intact = options.train_from_intact && input.intact_ct != nullptr;
  double intact_thin_hu = 0.0, intact_typical_hu = 0.0;  // cortical levels; 0: not measured
  if (use_intact) {
    const bool intact_coarse = partition::MeanEdgeLength(*input.intact_surface) >= options.coarse.min_mean_edge_mm;
    const FaceProfiles ip = SampleFaceProfiles(*input.intact_surface, *input.intact_ct, ProfileFor(intact_coarse));
    const FeatureMatrix ix = ComputeProfileFeatures(ip.hu, po);
    summary.intact_reference = EstimateScanReference(ip, ix, po, {}, options.dense_quantile);
    std::vector<int> labels = IntactTrainingLabels(*input.intact_surface, *input.intact_ct, ip, ix,
                                                   summary.intact_reference, options.intact_labels);
    const std::vector<uint8_t> cut = FieldOfViewCutFaces(ip.centroids, ip.normals, *input.intact_ct,
                                                         options.field_of_view);
    for (size_t f = 0; f < labels.size(); ++f) {
      if (cut[f] != 0) labels[f] = kNoLabel;
    }
    for (int l : labels) {
      if (l >= 0) ++summary.training_intact[static_cast<size_t>(l)];
    }
    {
      std::vector<double> peaks;
      for (size_t f = 0; f < labels.size(); ++f) {
        if (labels[f] == static_cast<int>(SurfaceClass::kPeriosteal)) peaks.push_back(ix(static_cast<Eigen::Index>(f), kPeakIn));
      }
      if (!peaks.empty()) {
        intact_thin_hu = Quantile(peaks, options.dense_quantile);
        intact_typical_hu = Quantile(peaks, 0.5);
      }
    }
    AddBoxLabels(input.training_boxes, true, ip.centroids, labels, summary.training_boxes);
    append(ix, labels);
  }
  // Fragments pooled: Otsu on the dense-layer peak splits cortical from
  // cancellous faces; the fractured scan's reference levels come from the
  // cortical side.
  Eigen::Index pooled_rows = 0;
  for (const auto& w : work) pooled_rows += w.features.rows();
  FeatureMatrix pooled(pooled_rows, static_cast<int>(kProfileFeatureCount));
  {
    Eigen::Index r = 0;
    for (const auto& w : work) {
      pooled.middleRows(r, w.features.rows()) = w.features;
      r += w.features.rows();
    }
  }
  {
    std::vector<double> peaks(static_cast<size_t>(pooled_rows)), deep(static_cast<size_t>(pooled_rows));
    for (Eigen::Index r = 0; r < pooled_rows; ++r) {
      peaks[static_cast<size_t>(r)] = pooled(r, kPeakIn);
      deep[static_cast<size_t>(r)] = pooled(r, kDeepMean);
    }
    double thin = intact_thin_hu, typical = intact_typical_hu;
    if (thin == 0.0) thin = typical = Quantile(peaks, 0.75);
    summary.self_training = SelfTrainingSplit(Quantile(deep, 0.5), thin, typical, options.self_training);
    FaceProfiles stacked;
    stacked.hu.resize(pooled_rows, po.SampleCount());
    Eigen::Index r = 0;
    for (const auto& w : work) {
      stacked.hu.middleRows(r, w.profiles.hu.rows()) = w.profiles.hu;
      r += w.profiles.hu.rows();
    }
    std::vector<uint8_t> mask(static_cast<size_t>(pooled_rows));
    for (Eigen::Index q = 0; q < pooled_rows; ++q) {
      mask[static_cast<size_t>(q)] = pooled(q, kPeakIn) > summary.self_training.split_hu;
    }
    summary.fractured_reference = EstimateScanReference(stacked, pooled, po, mask, options.dense_quantile);
  }
  if (options.train_from_fragments) {
    std::vector<int> labels =
        SelfTrainingLabels(pooled, summary.fractured_reference, summary.self_training, options.self_training);
    {
      Vertices centroids(pooled_rows, 3), normals(pooled_rows, 3);
      Eigen::Index r = 0;
      for (const auto& w : work) {
        centroids.middleRows(r, w.profiles.centroids.rows()) = w.profiles.centroids;
        normals.middleRows(r, w.profiles.normals.rows()) = w.profiles.normals;
        r += w.profiles.centroids.rows();
      }
      FragmentArticularLabels(pooled, centroids, normals, summary.fractured_reference, summary.self_training,
                              options.self_training, labels);
    }
    {
      size_t r = 0;
      for (const auto& w : work) {
        for (uint8_t c : w.fov_cut) {
          if (c != 0) labels[r] = kNoLabel;
          ++r;
        }
      }
    }
    for (int l : labels) {
      if (l >= 0) ++summary.training_fragments[static_cast<size_t>(l)];
    }
    Eigen::Index r = 0;
    for (const auto& w : work) {
      std::vector<int> part(labels.begin() + r, labels.begin() + r + w.features.rows());
      AddBoxLabels(input.training_boxes, false, w.profiles.centroids, part, summary.training_boxes);
      std::copy(part.begin(), part.end(), labels.begin() + r);
      r += w.features.rows();
    }
    append(pooled, labels);
  } else if (!input.training_boxes.empty()) {
    Eigen::Index r = 0;
    std::vector<int> labels(static_cast<size_t>(pooled_rows), kNoLabel);
    for (const auto& w : work) {
      std::vector<int> part(static_cast<size_t>(w.features.rows()), kNoLabel);
      AddBoxLabels(input.training_boxes, false, w.profiles.centroids, part, summary.training_boxes);
      std::copy(part.begin(), part.end(), labels.begin() + r);
      r += w.features.rows();
    }
    append(pooled, labels);
  }
  Eigen::Index train_rows = 0;
  for (const auto& x : train_x) train_rows += x.rows();
  FeatureMatrix all_x(train_rows, static_cast<int>(kProfileFeatureCount));
  {
    Eigen::Index r = 0;
    for (const auto& x : train_x) {
      all_x.middleRows(r, x.rows()) = x;
      r += x.rows();
    }
  }
  for (int c : options.model_features) {
    if (c < 0 || c >= kProfileFeatureCount) {
      return MakeError(ErrorCode::kInvalidArgument, "classify: model feature index out of range");
    }
  }
  if (options.model_features.empty()) return MakeError(ErrorCode::kInvalidArgument, "classify: no model features");
  const auto select = [&](const FeatureMatrix& x) {
    FeatureMatrix y = FeatureMatrix::Zero(x.rows(), static_cast<int>(kProfileFeatureCount));
    for (size_t j = 0; j < options.model_features.size(); ++j) {
      y.col(static_cast<Eigen::Index>(j)) = x.col(options.model_features[j]);
    }
    return y;
  };
  FRACRECON_ASSIGN_OR_RETURN(GaussianClassModel model,
                             TrainGaussianClassModel(select(all_x), train_y, options.model,
                                                     static_cast<int>(options.model_features.size())));
  for (int c = 0; c < kSurfaceClassCount; ++c) {
    summary.class_present[static_cast<size_t>(c)] = model.classes[static_cast<size_t>(c)].present;
    if (!model.classes[static_cast<size_t>(c)].present) {
      summary.notes.push_back("no " + std::string(SurfaceClassName(static_cast<SurfaceClass>(c))) +
                              " training samples: that class is not predicted");
    }
  }
  result.timings_s.emplace_back("train", Seconds(t0));
  progress.Report(0.7, "classify: model trained");

  // 3. Classify every fragment.
  t0 = Clock::now();
  for (size_t i = 0; i < k; ++i) {
    const Mesh& mesh = *input.fragments[i];
    FragmentWork& w = work[i];
    Eigen::MatrixXd scores = model.LogDensities(select(w.features));
    for (Eigen::Index f = 0; f < scores.rows(); ++f) {
      for (int c = 0; c < kSurfaceClassCount; ++c) scores(f, c) += options.log_prior[static_cast<size_t>(c)];
      const double best = scores.row(f).maxCoeff();
      for (int c = 0; c < kSurfaceClassCount; ++c) {
        scores(f, c) = std::max(scores(f, c) - best, -options.max_log_ratio);
      }
    }
    const partition::FaceNeighbours nb = partition::ComputeFaceNeighbours(mesh);
    SmoothFaceScores(nb, options.smoothing_passes, scores);
    FragmentClasses fc;
    fc.face_patch = w.partition.face_patch;
    fc.patch_count = w.partition.patch_count;
    fc.face_class.resize(static_cast<size_t>(mesh.TriangleCount()));
    for (Eigen::Index f = 0; f < scores.rows(); ++f) {
      Eigen::Index best = 0;
      scores.row(f).maxCoeff(&best);
      fc.face_class[static_cast<size_t>(f)] = static_cast<SurfaceClass>(best);
    }
    const Eigen::VectorXd areas = FaceAreas(mesh);
    PatchVoteOptions vote = options.vote;
    if (w.coarse) vote.min_purity = options.coarse.vote_min_purity;
    fc.patches_voted = VotePatches(fc.face_patch, fc.patch_count, areas, fc.face_class, vote, &nb);
    fc.mean_edge_mm = w.partition.mean_edge_mm;
    fc.coarse = w.coarse;
    fc.rim_grown_mm2 = GrowFractureIntoRidges(
        nb, w.profiles.centroids, areas, w.partition.face_ridge,
        w.coarse ? options.coarse.rim_growth_mm : options.fine_rim_growth_mm, fc.face_class,
        w.coarse ? options.coarse.rim_split_lead_mm : options.fine_rim_split_lead_mm);
    for (size_t f = 0; f < w.fov_cut.size(); ++f) {
      if (w.fov_cut[f] == 0) continue;
      fc.face_class[f] = SurfaceClass::kPeriosteal;
      fc.field_of_view_cut_mm2 += areas(static_cast<Eigen::Index>(f));
    }
    for (const PatchOverride& o : input.overrides) {
      if (o.fragment != static_cast<int>(i)) continue;
      if (o.patch < 0 || o.patch >= fc.patch_count) {
        return MakeError(ErrorCode::kInvalidArgument, "classify: override names patch " + std::to_string(o.patch) +
                                                          " of fragment " + std::to_string(i) + ", out of range");
      }
      for (size_t f = 0; f < fc.face_patch.size(); ++f) {
        if (fc.face_patch[f] == o.patch) fc.face_class[f] = o.label;
      }
    }
    SumClassAreas(mesh, fc);
    result.fragments.push_back(std::move(fc));
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("classify"));
  }
  result.timings_s.emplace_back("classify", Seconds(t0));
  progress.Report(1.0, "classify");
  return result;
}

}  // namespace fracrecon::classify
