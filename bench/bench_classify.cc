// Surface classification benchmark (issue 4): phantom cases generated in
// memory, their fragment surfaces partitioned and classified with a model
// trained on the case's own CTs, scored against the phantom's per-face truth.
//
//   bench_classify [--seeds N] [--first-seed S] [--fragments K]
//                  [--hu-offset HU] [--noise-scale X] [--size small|clinical] [--segmented] [--features]
//                  [--intact-from-segmentation] [--align [--edge-search MM]]
//                  [--no-intact-articular] [--fragment-articular]
//                  [--rim-growth MM] [--coarse-purity P] [--coarse-edge MM] [--coarse-no-align]
//                  [--curvature-edges N] [--curvature-radius MM]
//                  [--min-region MM2] [--continuations-only true|false]
//                  [--intact-diagnostics] [--rim-diagnostics] [--patch-diagnostics] [--crest-diagnostics]
//
// Per case: area-weighted confusion, accuracy, per-class recall, fracture
// area error per fragment (>= 200 mm2) and per case, partition + classify
// time. --segmented also classifies the segmented fragment surfaces (labels
// from the nearest truth face within 2 mm; fracture area compared with the
// area of segmented faces whose nearest truth face is fracture).
// --intact-from-segmentation trains on the intact scan's segmented tibia,
// as `fracrecon reconstruct` does. --features prints per-class feature means
// (truth surfaces, and with --segmented the segmented ones with the mean
// located-edge offset). --intact-diagnostics scores the intact surface's
// training labels against the phantom's truth; --rim-diagnostics bins the
// segmented fracture / periosteal recall by distance to the other class and
// prints mean profiles, curvature and the oracle patch-vote accuracy
// (decision 0035).
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "engine/classify/class_confusion.h"
#include "engine/classify/classify.h"
#include "engine/classify/profile_features.h"
#include "engine/classify/scan_reference.h"
#include "engine/classify/training_labels.h"
#include "engine/phantom/isosurface.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/segment_stage.h"
#include "engine/solve/kd_tree.h"

namespace {

using namespace fracrecon;
using Clock = std::chrono::steady_clock;

Eigen::Vector3d FaceCentre(const Mesh& mesh, int t) {
  return ((mesh.vertices.row(mesh.triangles(t, 0)) + mesh.vertices.row(mesh.triangles(t, 1)) +
           mesh.vertices.row(mesh.triangles(t, 2))) /
          3.0)
      .transpose();
}

void PrintConfusion(const char* title, const classify::ClassConfusion& c) {
  std::printf("  %s (area mm2, rows truth, columns predicted)\n", title);
  std::printf("    %-11s %10s %10s %10s  recall\n", "", "periosteal", "fracture", "articular");
  for (int t = 0; t < kSurfaceClassCount; ++t) {
    std::printf("    %-11s %10.0f %10.0f %10.0f  %6.3f\n",
                std::string(SurfaceClassName(static_cast<SurfaceClass>(t))).c_str(), c.area_mm2[t][0],
                c.area_mm2[t][1], c.area_mm2[t][2], c.Recall(static_cast<SurfaceClass>(t)));
  }
  std::printf("    accuracy %.4f\n", c.Accuracy());
}

// Truth of the intact training surface, for --intact-diagnostics: per face
// 0 periosteal, 2 articular (the phantom's rule: within the articular distance
// of the talus and facing it), 3 another bone (fibula or talus nearer than
// the tibia), from the intact leg's signed distances in its body frame.
std::vector<int> IntactSurfaceTruth(const phantom::PhantomCase& pc, const Mesh& intact) {
  const phantom::Leg& leg = pc.anatomy->intact;
  const RigidTransform to_body = pc.intact_pose.Inverse();
  const Vertices normals = FaceNormals(intact);
  std::vector<int> out(static_cast<size_t>(intact.TriangleCount()), 0);
  for (int f = 0; f < intact.TriangleCount(); ++f) {
    const Eigen::Vector3d c = to_body.Apply(FaceCentre(intact, f));
    const Eigen::Vector3d n = to_body.ApplyToVector(normals.row(f).transpose());
    const double tibia = std::abs(leg.tibia.sdf.Sample(c));
    if (std::abs(leg.fibula.sdf.Sample(c)) < tibia || std::abs(leg.talus.sdf.Sample(c)) < tibia) {
      out[static_cast<size_t>(f)] = 3;
      continue;
    }
    Eigen::Vector3d grad;
    const double talus = leg.talus.sdf.Sample(c, &grad);
    const bool faces_talus = grad.norm() > 1e-6 && n.dot(-grad.normalized()) > 0.5;
    out[static_cast<size_t>(f)] = talus < leg.articular_distance_mm && faces_talus ? 2 : 0;
  }
  return out;
}

// --crest-diagnostics (truth surfaces): where fracture and periosteum meet.
// Each truth-fracture face is binned by its distance to the nearest
// truth-periosteal face of its fragment, and each truth-periosteal face by
// its distance to the nearest truth-fracture face; per bin, the share
// labelled the other of the two (decision 0078).
struct CrestBands {
  static constexpr std::array<double, 7> kUpper{0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 1e30};
  std::array<std::array<double, kUpper.size()>, 2> total{}, wrong{};  // [0] fracture faces, [1] periosteal

  void Add(const Mesh& mesh, const std::vector<SurfaceClass>& predicted, const std::vector<int>& truth) {
    const Eigen::VectorXd areas = FaceAreas(mesh);
    const int fracture = static_cast<int>(SurfaceClass::kFracture),
              periosteal = static_cast<int>(SurfaceClass::kPeriosteal);
    for (int side = 0; side < 2; ++side) {
      const int own = side == 0 ? fracture : periosteal, other = side == 0 ? periosteal : fracture;
      std::vector<int> rows;
      for (int t = 0; t < mesh.TriangleCount(); ++t)
        if (truth[static_cast<size_t>(t)] == other) rows.push_back(t);
      if (rows.empty()) continue;
      Vertices points(static_cast<Eigen::Index>(rows.size()), 3);
      for (size_t r = 0; r < rows.size(); ++r)
        points.row(static_cast<Eigen::Index>(r)) = FaceCentre(mesh, rows[r]).transpose();
      const solve::KdTree tree(points);
      for (int t = 0; t < mesh.TriangleCount(); ++t) {
        if (truth[static_cast<size_t>(t)] != own) continue;
        const double d = std::sqrt(tree.Nearest(FaceCentre(mesh, t)).second);
        const size_t b =
            static_cast<size_t>(std::lower_bound(kUpper.begin(), kUpper.end(), d) - kUpper.begin());
        total[static_cast<size_t>(side)][b] += areas(t);
        if (static_cast<int>(predicted[static_cast<size_t>(t)]) == other)
          wrong[static_cast<size_t>(side)][b] += areas(t);
      }
    }
  }
  void Print() const {
    const char* names[2] = {"fracture faces labelled periosteal", "periosteal faces labelled fracture"};
    std::printf("  crest bands, truth surfaces (distance to the other class <=0.5/1/1.5/2/3/5/more mm):\n");
    for (size_t side = 0; side < 2; ++side) {
      std::printf("    %-36s", names[side]);
      for (size_t b = 0; b < kUpper.size(); ++b)
        std::printf("  %.3f of %.0f", total[side][b] > 0 ? wrong[side][b] / total[side][b] : 0.0,
                    total[side][b]);
      std::printf("\n");
    }
  }
};

// --patch-diagnostics: each patch of 100 mm2 or more with its true class
// mix (truth -1: no truth face near; counted in the area only), its
// predicted mix, its area-weighted centre and, given face_ridge, its share
// of ridge-band faces. label names the surface ("F2", "surface 0").
void PrintPatchTruth(const std::string& label, const Mesh& mesh, const classify::FragmentClasses& fc,
                     const std::vector<int>& truth, const std::vector<uint8_t>* face_ridge = nullptr) {
  const Eigen::VectorXd areas = FaceAreas(mesh);
  std::vector<std::array<double, 3>> per(static_cast<size_t>(fc.patch_count), {0, 0, 0});
  std::vector<std::array<double, 3>> pred = per;
  std::vector<double> ridge(per.size(), 0.0);
  std::vector<Eigen::Vector3d> centre(per.size(), Eigen::Vector3d::Zero());
  for (int t = 0; t < mesh.TriangleCount(); ++t) {
    const auto f = static_cast<size_t>(t);
    const auto q = static_cast<size_t>(fc.face_patch[f]);
    if (truth[f] >= 0) per[q][static_cast<size_t>(truth[f])] += areas(t);
    pred[q][static_cast<size_t>(fc.face_class[f])] += areas(t);
    if (face_ridge != nullptr) ridge[q] += areas(t) * (*face_ridge)[f];
    centre[q] += areas(t) * FaceCentre(mesh, t);
  }
  for (size_t q = 0; q < per.size(); ++q) {
    const double a = pred[q][0] + pred[q][1] + pred[q][2];
    if (a < 100) continue;
    const Eigen::Vector3d c = centre[q] / a;
    std::printf(
        "    %s patch %3zu area %6.0f truth P/F/A %.2f %.2f %.2f  predicted %.2f %.2f %.2f  at %.0f %.0f "
        "%.0f",
        label.c_str(), q, a, per[q][0] / a, per[q][1] / a, per[q][2] / a, pred[q][0] / a, pred[q][1] / a,
        pred[q][2] / a, c.x(), c.y(), c.z());
    if (face_ridge != nullptr) std::printf("  ridge %.2f", ridge[q] / a);
    std::printf("\n");
  }
}

const pipeline::RegionSurface* LargestTibia(const pipeline::SegmentStageResult& seg) {
  const pipeline::RegionSurface* best = nullptr;
  for (const auto& r : seg.regions) {
    if (r.region.bone != segment::Bone::kTibia) continue;
    if (best == nullptr || r.region.voxels > best->region.voxels) best = &r;
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_classify: periosteal / fracture / articular classification on phantom cases"};
  int seeds = 10, first_seed = 1, fragments = 5;
  double hu_offset = 0.0, noise_scale = 1.0;
  pipeline::SegmentStageOptions seg_options;
  bool segmented = false, features = false, intact_from_segmentation = false;
  app.add_option("--seeds", seeds, "number of phantom cases")->check(CLI::Range(1, 100));
  app.add_option("--first-seed", first_seed, "first seed");
  app.add_option("--fragments", fragments, "tibial fragments per case")->check(CLI::Range(3, 15));
  app.add_option("--hu-offset", hu_offset, "HU offset of both scans (scanner difference)");
  app.add_option("--noise-scale", noise_scale, "noise sigma multiplier")->check(CLI::Range(0.0, 8.0));
  std::string size = "small";
  app.add_option("--size", size, "phantom size: small (256x256x120, 0.8 mm) or clinical (512x512x250, 0.4 mm)")
      ->check(CLI::IsMember({"small", "clinical"}));
  app.add_flag("--segmented", segmented, "also classify segmented surfaces (nearest-truth-face labels)");
  app.add_flag("!--no-thin-cortex", seg_options.segment.boundary_thin_cortex,
               "segmentation: SegmentOptions::boundary_thin_cortex off (decision 0074)");
  app.add_option("--core-neck", seg_options.segment.core_neck_fraction,
                 "segmentation: SegmentOptions::core_neck_fraction (0 = off, decision 0077)");
  app.add_option("--joint-neck", seg_options.segment.joint_neck_fraction,
                 "segmentation: SegmentOptions::joint_neck_fraction (0 = off, decision 0075)");
  app.add_flag("--gap-uneven-flanks", seg_options.segment.gaps.uneven_flanks,
               "segmentation: GapOptions::uneven_flanks on (decision 0081)");
  app.add_flag("--intact-from-segmentation", intact_from_segmentation,
               "intact tibia surface from the segment stage instead of the phantom's truth");
  app.add_flag("--features", features, "print per-class feature means on truth surfaces");
  bool intact_diagnostics = false, rim_diagnostics = false, patch_diagnostics = false,
       crest_diagnostics = false;
  app.add_flag(
      "--crest-diagnostics", crest_diagnostics,
      "truth surfaces: fracture / periosteal confusion by distance to the other class (decision 0078)");
  app.add_flag("--patch-diagnostics", patch_diagnostics,
               "per-patch truth and prediction (truth surfaces; with --rim-diagnostics the segmented ones)");
  app.add_flag("--rim-diagnostics", rim_diagnostics,
               "segmented fracture / periosteal recall by distance to the nearest face of another class");
  app.add_flag("--intact-diagnostics", intact_diagnostics,
               "score the intact surface's training labels against the phantom's truth");
  classify::ClassifyOptions copt;
  app.add_option("--components", copt.model.components_per_class, "Gaussian components per class");
  app.add_option("--prior-articular", copt.log_prior[2], "log prior of articular");
  app.add_option("--prior-fracture", copt.log_prior[1], "log prior of fracture");
  app.add_option("--purity", copt.vote.min_purity, "patch vote purity");
  app.add_option(
      "--min-region", copt.vote.min_region_mm2,
      "a minority-class region of a voted patch at least this large (mm2) keeps its class; 0: none");
  app.add_option("--continuations-only", copt.vote.continuations_only,
                 "with --min-region: only regions that border a patch voted their class (true/false)");
  app.add_option("--smoothing", copt.smoothing_passes, "score smoothing passes");
  app.add_option("--curvature-radius", copt.partition.curvature.radius_mm, "partition curvature fit radius, mm");
  app.add_option("--min-patch", copt.partition.merging.min_patch_area_mm2, "smallest patch, mm2");
  app.add_option("--dihedral", copt.partition.growing.max_dihedral_deg, "patch growing dihedral bound, deg");
  app.add_option("--ridge", copt.partition.ridges.min_curvature_per_mm, "ridge curvature threshold");
  app.add_option("--model-features", copt.model_features, "feature indices the model reads");
  app.add_option("--rim-split-lead", copt.coarse.rim_split_lead_mm,
                 "coarse surfaces: ridge band split, fracture's lead (mm); negative: no split");
  app.add_option("--articular-min-peak", copt.intact_labels.articular_min_peak_fraction,
                 "intact articular training faces: least dense-layer peak, fraction of the scan's contrast");
  bool align = false, no_intact_articular = false, fragment_articular = false;
  app.add_flag("--no-intact-articular", no_intact_articular, "no articular training from the intact scan");
  app.add_flag("--fragment-articular", fragment_articular, "articular training from the fragments too");
  app.add_option("--rim-growth", copt.coarse.rim_growth_mm, "coarse surfaces: fracture growth into ridge bands, mm");
  app.add_option("--fine-rim-growth", copt.fine_rim_growth_mm,
                 "fine surfaces: fracture growth into ridge bands, mm (0 = off, decision 0078)");
  app.add_option("--fine-rim-split-lead", copt.fine_rim_split_lead_mm,
                 "fine surfaces: ridge band split, fracture's lead (mm); negative: no split");
  app.add_option("--dense-quantile", copt.dense_quantile,
                 "quantile of the dense-layer peak read as the cortex's level (0.5 = before decision 0078)")
      ->check(CLI::Range(0.01, 0.99));
  app.add_option("--coarse-purity", copt.coarse.vote_min_purity, "coarse surfaces: patch vote purity");
  app.add_option("--coarse-edge", copt.coarse.min_mean_edge_mm, "mean edge (mm) from which a surface is coarse");
  bool coarse_no_align = false;
  app.add_flag("--coarse-no-align", coarse_no_align, "coarse surfaces: profiles from the mesh, not the edge");
  app.add_option("--curvature-edges", copt.partition.curvature_radius_edges, "curvature radius, mean edges");
  app.add_flag("--align", align, "sample profiles from the located bone edge, not from the mesh");
  app.add_option("--normal-smoothing", copt.profile.normal_smoothing_passes, "normal smoothing passes");
  app.add_option("--edge-search", copt.profile.edge_search_mm, "edge search half-window, mm");
  CLI11_PARSE(app, argc, argv);
  copt.profile.align_to_edge = align;
  if (coarse_no_align) copt.coarse.align_to_edge = false;
  if (no_intact_articular) copt.intact_labels.articular = false;
  copt.self_training.articular = fragment_articular;

  classify::ClassConfusion all, all_seg;
  CrestBands crest;
  int fragments_checked = 0, fragments_within = 0, cases_within = 0, seg_cases_within = 0;
  double worst_fragment_err = 0, worst_case_err = 0, total_time = 0, max_time = 0;
  for (int s = first_seed; s < first_seed + seeds; ++s) {
    phantom::PhantomOptions po;
    po.seed = static_cast<uint64_t>(s);
    po.size = size == "clinical" ? phantom::PhantomSize::kClinical : phantom::PhantomSize::kSmall;
    po.fragments = fragments;
    po.appearance.hu_offset_hu = hu_offset;
    po.appearance.noise_sigma_hu *= noise_scale;
    auto pc = phantom::GeneratePhantom(po);
    if (!pc.ok()) {
      std::printf("seed %d: phantom failed: %s\n", s, pc.error().ToString().c_str());
      continue;
    }
    // The intact tibia: by default the phantom's true surface in the intact
    // scanner frame (the segment stage merges tibia, fibula and talus of the
    // intact scan today); --intact-from-segmentation uses the segment stage.
    Mesh intact_mesh;
    classify::ClassifyInput in;
    in.fractured_ct = &pc->fractured_ct;
    if (intact_from_segmentation) {
      auto intact_seg = pipeline::RunSegmentStage(pc->intact_ct, seg_options);
      const pipeline::RegionSurface* intact = intact_seg.ok() ? LargestTibia(*intact_seg) : nullptr;
      if (intact != nullptr) intact_mesh = intact->surface.mesh;
    } else {
      auto iso = phantom::ExtractIsosurface(pc->anatomy->intact.tibia.sdf);
      if (iso.ok()) intact_mesh = Transformed(*iso, pc->intact_pose);
    }
    if (intact_mesh.TriangleCount() > 0) {
      in.intact_ct = &pc->intact_ct;
      in.intact_surface = &intact_mesh;
      if (intact_diagnostics) {
        const auto ip = classify::SampleFaceProfiles(intact_mesh, pc->intact_ct, copt.profile);
        const auto ix = classify::ComputeProfileFeatures(ip.hu, copt.profile);
        const auto ref = classify::EstimateScanReference(ip, ix, copt.profile, {}, copt.dense_quantile);
        const std::vector<int> labels =
            classify::IntactTrainingLabels(intact_mesh, pc->intact_ct, ip, ix, ref, copt.intact_labels);
        const std::vector<int> truth = IntactSurfaceTruth(*pc, intact_mesh);
        const Eigen::VectorXd areas = FaceAreas(intact_mesh);
        std::array<std::array<double, 4>, 4> table{};  // truth P/-/A/other by label P/F/A/none
        for (size_t f = 0; f < labels.size(); ++f) {
          table[static_cast<size_t>(truth[f])][static_cast<size_t>(labels[f] < 0 ? 3 : labels[f])] +=
              areas(static_cast<Eigen::Index>(f));
        }
        std::printf("  intact training labels (mm2; rows truth P / A / other bone, columns label P / A / none):");
        for (int t : {0, 2, 3}) {
          std::printf("  [%.0f %.0f %.0f]", table[static_cast<size_t>(t)][0], table[static_cast<size_t>(t)][2],
                      table[static_cast<size_t>(t)][3]);
        }
        std::printf("\n");
      }
    } else {
      std::printf("seed %d: no intact tibia surface; training from fragments only\n", s);
    }
    std::vector<size_t> used;
    for (size_t f = 0; f < pc->fragments.size(); ++f) {
      if (pc->truth.fragments[f].missing) continue;
      in.fragments.push_back(&pc->fragments[f].fractured);
      used.push_back(f);
    }
    const auto t0 = Clock::now();
    auto res = classify::ClassifyFragments(in, copt);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!res.ok()) {
      std::printf("seed %d: classify failed: %s\n", s, res.error().ToString().c_str());
      continue;
    }
    total_time += secs;
    max_time = std::max(max_time, secs);
    std::printf("seed %d: %zu fragments, partition+classify %.2f s (", s, used.size(), secs);
    for (const auto& [name, t] : res->timings_s) std::printf(" %s %.2f", name.c_str(), t);
    const auto& m = res->model;
    std::printf(" ); training intact P/F/A %d/%d/%d, fragments P/F/A %d/%d/%d; levels soft %.0f dense %.0f\n",
                m.training_intact[0], m.training_intact[1], m.training_intact[2], m.training_fragments[0],
                m.training_fragments[1], m.training_fragments[2], m.fractured_reference.soft_hu,
                m.fractured_reference.dense_hu);
    classify::ClassConfusion case_conf;
    double true_fracture = 0, predicted_fracture = 0;
    std::array<std::array<double, classify::kProfileFeatureCount>, 3> fsum{};
    std::array<double, 3> fcount{};
    for (size_t i = 0; i < used.size(); ++i) {
      const auto& truth = pc->fragments[used[i]];
      const auto& fc = res->fragments[i];
      const auto conf = classify::ScoreFaceClasses(truth.fractured, fc.face_class, truth.face_class);
      case_conf.Add(conf);
      const double tf = conf.TrueArea(SurfaceClass::kFracture), pf = fc.fracture_mm2;
      true_fracture += tf;
      predicted_fracture += pf;
      const double err = tf > 0 ? (pf - tf) / tf : 0.0;
      const bool checked = conf.Total() >= 200.0;
      if (checked) {
        ++fragments_checked;
        fragments_within += std::abs(err) <= 0.10;
        worst_fragment_err = std::max(worst_fragment_err, std::abs(err));
      }
      std::printf("  %-4s area %7.0f  patches %4d (voted %4d)  acc %.3f  recall P %.3f F %.3f A %.3f  "
                  "fracture %6.0f / %6.0f mm2 (%+.1f%%)%s\n",
                  truth.id.c_str(), conf.Total(), fc.patch_count, fc.patches_voted, conf.Accuracy(),
                  conf.Recall(SurfaceClass::kPeriosteal), conf.Recall(SurfaceClass::kFracture),
                  conf.Recall(SurfaceClass::kArticular), pf, tf, 100 * err, checked ? "" : "  (< 200 mm2)");
      if (crest_diagnostics) crest.Add(truth.fractured, fc.face_class, truth.face_class);
      if (patch_diagnostics && !rim_diagnostics)
        PrintPatchTruth(truth.id, truth.fractured, fc, truth.face_class);
      if (features) {
        const auto prof = classify::SampleFaceProfiles(truth.fractured, pc->fractured_ct, copt.profile);
        const auto x = classify::ComputeProfileFeatures(prof.hu, copt.profile);
        const Eigen::VectorXd areas = FaceAreas(truth.fractured);
        for (int f = 0; f < truth.fractured.TriangleCount(); ++f) {
          const int c = truth.face_class[static_cast<size_t>(f)];
          for (int d = 0; d < classify::kProfileFeatureCount; ++d) fsum[c][d] += areas(f) * x(f, d);
          fcount[c] += areas(f);
        }
      }
    }
    if (features) {
      for (int c = 0; c < 3; ++c) {
        std::printf("  features %-10s", std::string(SurfaceClassName(static_cast<SurfaceClass>(c))).c_str());
        for (int d = 0; d < classify::kProfileFeatureCount; ++d)
          std::printf(" %8.1f", fcount[c] > 0 ? fsum[c][d] / fcount[c] : 0.0);
        std::printf("\n");
      }
    }
    const double case_err = true_fracture > 0 ? (predicted_fracture - true_fracture) / true_fracture : 0.0;
    cases_within += std::abs(case_err) <= 0.05;
    worst_case_err = std::max(worst_case_err, std::abs(case_err));
    std::printf("  case: accuracy %.4f  recall P %.3f F %.3f A %.3f  fracture %.0f / %.0f mm2 (%+.1f%%)\n",
                case_conf.Accuracy(), case_conf.Recall(SurfaceClass::kPeriosteal),
                case_conf.Recall(SurfaceClass::kFracture), case_conf.Recall(SurfaceClass::kArticular),
                predicted_fracture, true_fracture, 100 * case_err);
    all.Add(case_conf);

    if (segmented) {
      auto seg = pipeline::RunSegmentStage(pc->fractured_ct, seg_options);
      if (!seg.ok()) {
        std::printf("  segmented: failed: %s\n", seg.error().ToString().c_str());
        continue;
      }
      // Nearest-truth-face labels for segmented faces.
      Eigen::Index rows = 0;
      for (size_t f : used) rows += pc->fragments[f].fractured.TriangleCount();
      Vertices centres(rows, 3);
      std::vector<int> labels;
      for (size_t f : used) {
        const Mesh& m = pc->fragments[f].fractured;
        for (int t = 0; t < m.TriangleCount(); ++t) {
          centres.row(static_cast<Eigen::Index>(labels.size())) = FaceCentre(m, t).transpose();
          labels.push_back(pc->fragments[f].face_class[static_cast<size_t>(t)]);
        }
      }
      const solve::KdTree tree(centres);
      // For --rim-diagnostics: truth faces of the other classes, to bin the
      // segmented faces by their distance from the fracture/outer boundary.
      std::vector<Eigen::Index> fracture_rows, outer_rows;
      for (size_t r = 0; r < labels.size(); ++r) {
        (labels[r] == static_cast<int>(SurfaceClass::kFracture) ? fracture_rows : outer_rows)
            .push_back(static_cast<Eigen::Index>(r));
      }
      const solve::KdTree fracture_tree(centres(fracture_rows, Eigen::all));
      const solve::KdTree outer_tree(centres(outer_rows, Eigen::all));
      constexpr std::array<double, 6> kRimBins{0.5, 1.0, 1.5, 2.0, 3.0, 1e9};
      std::array<std::array<double, 6>, 2> rim_total{}, rim_right{};
      double oracle_right = 0, oracle_total = 0;
      // Mean profiles: rim fracture (<= 2 mm), inner fracture (> 3 mm), periosteal (> 3 mm from fracture).
      std::array<Eigen::VectorXd, 3> rim_profile;
      for (auto& v : rim_profile) v = Eigen::VectorXd::Zero(copt.profile.SampleCount());
      std::array<double, 3> rim_profile_area{};
      std::vector<classify::FaceProfiles> seg_profiles;
      std::vector<partition::SurfacePartition> seg_partitions;
      std::array<std::vector<double>, 3> rim_curv;  // face max(k1,-k2) mean of corners per group
      std::array<double, 3> rim_ridge{}, rim_ridge_area{};
      classify::ClassifyInput sin = in;
      sin.fragments.clear();
      std::vector<const Mesh*> meshes;
      for (const auto& r : seg->regions) {
        if (r.region.bone == segment::Bone::kTibia) sin.fragments.push_back(&r.surface.mesh);
      }
      const auto ts = Clock::now();
      auto sres = classify::ClassifyFragments(sin, copt);
      const double ssecs = std::chrono::duration<double>(Clock::now() - ts).count();
      if (!sres.ok()) {
        std::printf("  segmented: classify failed: %s\n", sres.error().ToString().c_str());
        continue;
      }
      if (rim_diagnostics) {
        for (const Mesh* m : sin.fragments) {
          seg_profiles.push_back(classify::SampleFaceProfiles(*m, pc->fractured_ct, copt.profile));
          auto part = partition::PartitionSurface(*m, copt.partition);
          seg_partitions.push_back(part.ok() ? std::move(*part) : partition::SurfacePartition{});
        }
      }
      classify::ClassConfusion sc;
      std::array<std::array<double, classify::kProfileFeatureCount>, 3> seg_fsum{};
      std::array<double, 3> seg_fcount{}, seg_edge{};
      // Predicted fracture on segmented faces with no truth face within 2 mm
      // (a bridge between merged pieces, a bump off the bone): part of the
      // case's fracture area that the confusion matrix does not see.
      double seg_true_fracture = 0, seg_pred_fracture = 0, seg_unmapped_fracture = 0;
      for (size_t i = 0; i < sin.fragments.size(); ++i) {
        const Mesh& m = *sin.fragments[i];
        std::vector<int> truth(static_cast<size_t>(m.TriangleCount()), -1);
        for (int t = 0; t < m.TriangleCount(); ++t) {
          const Eigen::Vector3d c = FaceCentre(m, t);
          const auto [idx, d2] = tree.Nearest(c);
          if (idx >= 0 && d2 < 4.0) truth[static_cast<size_t>(t)] = labels[static_cast<size_t>(idx)];
        }
        const auto fconf = classify::ScoreFaceClasses(m, sres->fragments[i].face_class, truth);
        if (rim_diagnostics) {
          const Eigen::VectorXd areas = FaceAreas(m);
          // Oracle vote: each patch takes its true majority class; the
          // accuracy bound of any whole-patch labelling of this partition.
          const auto& fp = sres->fragments[i].face_patch;
          std::vector<std::array<double, 3>> per(static_cast<size_t>(sres->fragments[i].patch_count), {0, 0, 0});
          for (int t = 0; t < m.TriangleCount(); ++t) {
            if (truth[static_cast<size_t>(t)] >= 0)
              per[static_cast<size_t>(fp[static_cast<size_t>(t)])][static_cast<size_t>(truth[static_cast<size_t>(t)])] +=
                  areas(t);
          }
          if (patch_diagnostics) {
            PrintPatchTruth("surface " + std::to_string(i), m, sres->fragments[i], truth,
                            seg_partitions.empty() ? nullptr : &seg_partitions[i].face_ridge);
          }
          for (const auto& a : per) {
            oracle_right += std::max({a[0], a[1], a[2]});
            oracle_total += a[0] + a[1] + a[2];
          }
          for (int t = 0; t < m.TriangleCount(); ++t) {
            const int c = truth[static_cast<size_t>(t)];
            if (c != static_cast<int>(SurfaceClass::kFracture) && c != static_cast<int>(SurfaceClass::kPeriosteal))
              continue;
            const Eigen::Vector3d x = FaceCentre(m, t);
            const bool is_fracture = c == static_cast<int>(SurfaceClass::kFracture);
            const double d = std::sqrt((is_fracture ? outer_tree : fracture_tree).Nearest(x).second);
            size_t b = 0;
            while (d > kRimBins[b]) ++b;
            rim_total[is_fracture][b] += areas(t);
            const size_t group = is_fracture ? (d <= 2.0 ? 0 : (d > 3.0 ? 1 : 3)) : (d > 3.0 ? 2 : 3);
            if (group < 3) {
              rim_profile[group] += areas(t) * seg_profiles[i].hu.row(t).cast<double>().transpose();
              rim_profile_area[group] += areas(t);
              const auto& cv = seg_partitions[i].curvature;
              if (cv.k1.size() == m.VertexCount()) {
                double k = 0;
                for (int q = 0; q < 3; ++q) k += std::max(cv.k1(m.triangles(t, q)), -cv.k2(m.triangles(t, q))) / 3;
                rim_curv[group].push_back(k);
                rim_ridge[group] += areas(t) * seg_partitions[i].face_ridge[static_cast<size_t>(t)];
                rim_ridge_area[group] += areas(t);
              }
            }
            if (static_cast<int>(sres->fragments[i].face_class[static_cast<size_t>(t)]) == c)
              rim_right[is_fracture][b] += areas(t);
          }
        }
        sc.Add(fconf);
        seg_true_fracture += fconf.TrueArea(SurfaceClass::kFracture);
        seg_pred_fracture += sres->fragments[i].fracture_mm2;
        {
          const Eigen::VectorXd areas = FaceAreas(m);
          for (int t = 0; t < m.TriangleCount(); ++t) {
            if (truth[static_cast<size_t>(t)] < 0 &&
                sres->fragments[i].face_class[static_cast<size_t>(t)] == SurfaceClass::kFracture)
              seg_unmapped_fracture += areas(t);
          }
        }
        if (features) {
          const auto prof = classify::SampleFaceProfiles(m, pc->fractured_ct, copt.profile);
          const auto x = classify::ComputeProfileFeatures(prof.hu, copt.profile);
          const Eigen::VectorXd areas = FaceAreas(m);
          for (int t = 0; t < m.TriangleCount(); ++t) {
            const int c = truth[static_cast<size_t>(t)];
            if (c < 0) continue;
            for (int d = 0; d < classify::kProfileFeatureCount; ++d) seg_fsum[c][d] += areas(t) * x(t, d);
            seg_edge[c] += areas(t) * prof.edge_offset_mm(t);
            seg_fcount[c] += areas(t);
          }
        }
      }
      if (features) {
        for (int c = 0; c < 3; ++c) {
          std::printf("  seg features %-10s edge %+5.2f", std::string(SurfaceClassName(static_cast<SurfaceClass>(c))).c_str(),
                      seg_fcount[c] > 0 ? seg_edge[c] / seg_fcount[c] : 0.0);
          for (int d = 0; d < classify::kProfileFeatureCount; ++d)
            std::printf(" %8.1f", seg_fcount[c] > 0 ? seg_fsum[c][d] / seg_fcount[c] : 0.0);
          std::printf("\n");
        }
      }
      if (rim_diagnostics) {
        // The same bins on the truth surfaces (their own classification).
        std::array<double, 6> tt{}, tr{};
        for (size_t i = 0; i < used.size(); ++i) {
          const Mesh& m = pc->fragments[used[i]].fractured;
          const Eigen::VectorXd areas = FaceAreas(m);
          for (int t = 0; t < m.TriangleCount(); ++t) {
            if (pc->fragments[used[i]].face_class[static_cast<size_t>(t)] != static_cast<int>(SurfaceClass::kFracture))
              continue;
            const Eigen::Vector3d x = FaceCentre(m, t);
            const double d = std::sqrt(outer_tree.Nearest(x).second);
            size_t b = 0;
            while (d > kRimBins[b]) ++b;
            tt[b] += areas(t);
            if (res->fragments[i].face_class[static_cast<size_t>(t)] == SurfaceClass::kFracture) tr[b] += areas(t);
          }
        }
        std::printf("  rim fracture, truth surfaces:                                  ");
        for (size_t b = 0; b < kRimBins.size(); ++b) std::printf("  %.0f mm2 %.2f", tt[b], tt[b] > 0 ? tr[b] / tt[b] : 0.0);
        std::printf("\n");
        const char* names[3] = {"rim fracture", "inner fracture", "periosteal"};
        for (int g = 0; g < 3; ++g) {
          std::printf("  profile %-15s", names[g]);
          for (int q = 0; q < copt.profile.SampleCount(); ++q)
            std::printf(" %5.0f", rim_profile_area[g] > 0 ? rim_profile[g](q) / rim_profile_area[g] : 0.0);
          std::printf("\n");
          std::printf("  curvature %-15s q10/50/90 %.3f %.3f %.3f  ridge-face share %.2f\n", names[g],
                      classify::Quantile(rim_curv[g], 0.1), classify::Quantile(rim_curv[g], 0.5),
                      classify::Quantile(rim_curv[g], 0.9),
                      rim_ridge_area[g] > 0 ? rim_ridge[g] / rim_ridge_area[g] : 0.0);
        }
        std::printf("  oracle patch vote accuracy %.4f\n", oracle_total > 0 ? oracle_right / oracle_total : 0.0);
        for (int k = 1; k >= 0; --k) {
          std::printf("  rim %s by distance to the other class (<=0.5/1/1.5/2/3/more mm):",
                      k == 1 ? "fracture" : "periosteal");
          for (size_t b = 0; b < kRimBins.size(); ++b) {
            std::printf("  %.0f mm2 %.2f", rim_total[k][b],
                        rim_total[k][b] > 0 ? rim_right[k][b] / rim_total[k][b] : 0.0);
          }
          std::printf("\n");
        }
      }
      if (rim_diagnostics) {
        for (const auto& f : sres->fragments) std::printf("  segmented mean edge %.2f mm, rim grown %.0f mm2\n", f.mean_edge_mm, f.rim_grown_mm2);
        for (const auto& f : res->fragments) std::printf("  truth mean edge %.2f mm, rim grown %.0f mm2\n", f.mean_edge_mm, f.rim_grown_mm2);
      }
      const double seg_err =
          seg_true_fracture > 0 ? (seg_pred_fracture - seg_true_fracture) / seg_true_fracture : 0.0;
      seg_cases_within += std::abs(seg_err) <= 0.05;
      std::printf("  segmented (%zu tibial surfaces, %.2f s): accuracy %.4f  recall P %.3f F %.3f A %.3f  "
                  "fracture %.0f / %.0f mm2 (%+.1f%%; %.0f mm2 of it on faces 2 mm off every truth face)\n",
                  sin.fragments.size(), ssecs, sc.Accuracy(), sc.Recall(SurfaceClass::kPeriosteal),
                  sc.Recall(SurfaceClass::kFracture), sc.Recall(SurfaceClass::kArticular), seg_pred_fracture,
                  seg_true_fracture, 100 * seg_err, seg_unmapped_fracture);
      all_seg.Add(sc);
    }
  }
  std::printf("\nall cases (hu offset %+.0f, noise x%.1f):\n", hu_offset, noise_scale);
  PrintConfusion("truth surfaces", all);
  if (crest_diagnostics) crest.Print();
  std::printf("  fragments >= 200 mm2 with fracture area within 10%%: %d / %d (worst %.1f%%)\n", fragments_within,
              fragments_checked, 100 * worst_fragment_err);
  std::printf("  cases with total fracture area within 5%%: %d / %d (worst %.1f%%)\n", cases_within, seeds,
              100 * worst_case_err);
  std::printf("  partition + classify per case: mean %.2f s, max %.2f s\n", total_time / seeds, max_time);
  if (segmented) {
    PrintConfusion("segmented surfaces (nearest truth face)", all_seg);
    std::printf("  segmented cases with total fracture area within 5%% (of the mapped truth): %d / %d\n",
                seg_cases_within, seeds);
  }
  return 0;
}
