// Segmentation + surface benchmark: per-step wall times, peak memory, and
// per-fragment Dice against reference labels.
//
//   bench_segment --ct CT [--truth LABELS.nii.gz] [--labels-out L.nii.gz] [--gap-diff G.nii.gz]
//        one CT (DICOM dir or NIfTI)
//   bench_segment --fracsegnet DIR                  the real fractured-pelvis crops
//        (DIR = ../shared/data/fracsegnet-pelvic-fracture/DataSet/testData)
//   bench_segment --seeds N [--first-seed S] [--size small|clinical]
//        phantom cases generated in memory (seeds S..S+N-1, 3..12 fragments),
//        scored against their truth labels and truth surfaces (issue 3 targets)
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "engine/evaluate/fragment_matching.h"
#include "engine/io/nifti_io.h"
#include "engine/phantom/mesh_sdf.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/ct_input.h"
#include "engine/pipeline/segment_stage.h"
#include "engine/segment/fracture_gaps.h"
#include "engine/segment/image_filters.h"
#include "engine/solve/kd_tree.h"

namespace {

using namespace fracrecon;

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// --verbose: every contact the merge step judged (segment.h RegionContact).
void PrintContacts(const segment::SegmentResult& s) {
  for (const segment::RegionContact& c : s.contacts) {
    std::printf(
        "  contact %8.0f | %8.0f mm3 at (%.0f %.0f %.0f): faces %lld ratio %.2f HU %.0f (bound %.0f) "
        "gap share %.2f depth %.1f of %.1f mm: %s\n",
        c.volume_mm3[0], c.volume_mm3[1], c.centre_mm.x(), c.centre_mm.y(), c.centre_mm.z(),
        static_cast<long long>(c.faces), c.ratio, c.mean_hu, c.dense_hu, c.gap_share, c.depth_mm,
        c.shallower_depth_mm, std::string(segment::OutcomeName(c.outcome)).c_str());
  }
}

struct FragmentScore {
  int truth_label;
  double truth_mm3;
  int predicted_label;
  double dice;
};

// For each reference label over min_mm3, the predicted label overlapping it
// most, and their Dice.
std::vector<FragmentScore> ScoreAgainst(const LabelVolume& predicted, const LabelVolume& truth, double min_mm3) {
  std::vector<FragmentScore> scores;
  auto counts = evaluate::CountLabelPairs(truth, predicted);
  if (!counts.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", counts.error().ToString().c_str());
    return scores;
  }
  const double voxel_mm3 = truth.geometry.spacing_mm.prod();
  for (const int t : counts->truth_labels) {
    const double truth_mm3 = static_cast<double>(counts->TruthVoxels(t)) * voxel_mm3;
    if (truth_mm3 < min_mm3) continue;
    const auto [p, dice] = counts->BestMatch(t);
    scores.push_back({t, truth_mm3, p, dice});
  }
  return scores;
}

pipeline::SegmentStageOptions g_options;
bool g_verbose = false;
double g_fracture_gap_mm = phantom::PhantomOptions{}.fracture_gap_mm;
std::string g_gap_diff, g_labels_out;  // --ct mode: --gap-diff, --labels-out
double g_hu_offset = 0.0, g_noise_scale = 1.0;

// Mean distance from the vertices of `from` to the surface of `to` (exact
// point-triangle distance over the triangles incident to the vertices of
// `to` near the query).
class SurfaceDistance {
 public:
  explicit SurfaceDistance(const Mesh& to) : to_(to), tree_(to.vertices) {
    incident_.resize(static_cast<size_t>(to.VertexCount()));
    for (int f = 0; f < to.TriangleCount(); ++f)
      for (int c = 0; c < 3; ++c) incident_[static_cast<size_t>(to.triangles(f, c))].push_back(f);
    for (int f = 0; f < to.TriangleCount(); ++f)
      for (int c = 0; c < 3; ++c)
        max_edge_ = std::max(max_edge_, (to.vertices.row(to.triangles(f, c)) - to.vertices.row(to.triangles(f, (c + 1) % 3))).norm());
  }
  double Distance(const Eigen::Vector3d& p) const {
    const auto [nearest, d2] = tree_.Nearest(p);
    if (nearest < 0) return 0;
    tree_.Radius(p, std::sqrt(d2) + max_edge_, hits_);
    double best = std::sqrt(d2);
    for (const auto& [v, unused] : hits_) {
      for (int f : incident_[v]) {
        const Eigen::Vector3d a = to_.vertices.row(to_.triangles(f, 0)).transpose();
        const Eigen::Vector3d b = to_.vertices.row(to_.triangles(f, 1)).transpose();
        const Eigen::Vector3d c = to_.vertices.row(to_.triangles(f, 2)).transpose();
        best = std::min(best, (phantom::ClosestPointOnTriangle(p, a, b, c) - p).norm());
      }
    }
    return best;
  }
  double Mean(const Mesh& from) const {
    double sum = 0;
    for (int v = 0; v < from.VertexCount(); ++v) sum += Distance(from.vertices.row(v).transpose());
    return from.VertexCount() > 0 ? sum / from.VertexCount() : 0.0;
  }

 private:
  const Mesh& to_;
  solve::KdTree tree_;
  std::vector<std::vector<int>> incident_;
  double max_edge_ = 0;
  mutable std::vector<std::pair<uint32_t, double>> hits_;
};

// Totals over the phantom seeds (issue 3 targets).
struct SeedTotals {
  int cases = 0, count_right = 0, bone_merges = 0;
  int fragments = 0, fragments_dice_ok = 0, fragments_volume_ok = 0, fragments_mesh_volume_ok = 0, fragments_distance_ok = 0, fragments_found = 0;
  double dice_sum = 0;
  std::map<std::string, double> step_s;
};

// Fragment count for 3..12 over consecutive seeds.
int FragmentsForSeed(uint64_t seed) { return 3 + static_cast<int>((seed * 7) % 10); }

int RunPhantomSeed(uint64_t seed, phantom::PhantomSize size, double min_mm3, SeedTotals& totals) {
  const int k = FragmentsForSeed(seed);
  const auto t0 = std::chrono::steady_clock::now();
  phantom::PhantomOptions options;
  options.seed = seed;
  options.fragments = k;
  options.size = size;
  options.fracture_gap_mm = g_fracture_gap_mm;
  options.appearance.hu_offset_hu = g_hu_offset;
  options.appearance.noise_sigma_hu *= g_noise_scale;
  auto c = phantom::GeneratePhantom(options);
  if (!c.ok()) {
    std::fprintf(stderr, "seed %llu: %s\n", static_cast<unsigned long long>(seed), c.error().ToString().c_str());
    return 1;
  }
  const double gen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& g = c->fractured_ct.geometry;
  int touching = 0;
  for (const auto& f : c->truth.fragments) touching += f.touching && !f.missing;
  std::printf("\nseed %llu: %d fragments (%d touching), %d x %d x %d at %.2f x %.2f x %.2f mm (phantom %.1f s)\n",
              static_cast<unsigned long long>(seed), k, touching, g.size.x(), g.size.y(), g.size.z(),
              g.spacing_mm.x(), g.spacing_mm.y(), g.spacing_mm.z(), gen_s);
  auto result = pipeline::RunSegmentStage(c->fractured_ct, g_options);
  if (!result.ok()) {
    std::fprintf(stderr, "seed %llu: %s\n", static_cast<unsigned long long>(seed), result.error().ToString().c_str());
    return 1;
  }
  double total = 0;
  std::string steps;
  for (const auto& [name, s] : result->segmentation.timings_s) {
    steps += " " + name + " " + std::to_string(s).substr(0, 5);
    totals.step_s["segment." + name] += s;
  }
  for (const auto& [name, s] : result->timings_s) {
    total += s;
    totals.step_s[name] += s;
  }
  std::printf(
      "  steps:%s; total %.2f s, peak RSS %.0f MiB; seeds %d merges %d neck cuts %d shaft cuts %d gap voxels "
      "%lld\n",
      steps.c_str(), total, PeakRssMiB(), result->segmentation.seeds, result->segmentation.merges,
      result->segmentation.neck_cuts, result->segmentation.shaft_cuts,
      static_cast<long long>(result->segmentation.gap_voxels));

  // Voxel overlaps between truth and predicted labels.
  const LabelVolume& truth = c->fractured_labels;
  const LabelVolume& predicted = result->segmentation.labels;
  auto counted = evaluate::CountLabelPairs(truth, predicted);
  if (!counted.ok()) {
    std::fprintf(stderr, "bench_segment: %s\n", counted.error().ToString().c_str());
    return 1;
  }
  const evaluate::LabelPairCounts& counts = *counted;
  const double voxel_mm3 = g.spacing_mm.prod();
  auto region_of = [&](int p) -> const pipeline::RegionSurface* {
    for (const auto& r : result->regions)
      if (r.region.label == p) return &r;
    return nullptr;
  };
  int truth_tibial = 0, predicted_tibial = 0;
  for (const auto& r : result->regions) predicted_tibial += r.region.bone == segment::Bone::kTibia;
  const double half_voxel = 0.5 * g.spacing_mm.minCoeff();
  for (size_t f = 0; f < c->truth.fragments.size(); ++f) {
    const auto& tf = c->truth.fragments[f];
    if (tf.missing || tf.label == 0 || counts.TruthVoxels(tf.label) == 0) continue;
    ++truth_tibial;
    const auto [p, dice] = counts.BestMatch(tf.label);
    const double truth_mm3 = static_cast<double>(counts.TruthVoxels(tf.label)) * voxel_mm3;
    const double volume_error =
        p ? (static_cast<double>(counts.PredictedVoxels(p)) / static_cast<double>(counts.TruthVoxels(tf.label)) - 1.0)
          : -1.0;
    double distance = -1, mesh_volume_error = -1;
    const pipeline::RegionSurface* region = p ? region_of(p) : nullptr;
    if (region && region->surface.mesh.VertexCount() > 0) {
      // The surface's enclosed volume against the true surface's: what the
      // analysis reports (voxel counts above score the labels).
      mesh_volume_error = region->surface.volume_mm3 / SignedVolume(c->fragments[f].fractured) - 1.0;
      const SurfaceDistance to_truth(c->fragments[f].fractured), to_predicted(region->surface.mesh);
      distance = 0.5 * (to_truth.Mean(region->surface.mesh) + to_predicted.Mean(c->fragments[f].fractured));
    }
    const bool scored = truth_mm3 >= min_mm3;
    std::printf(
        "  %-3s %8.0f mm3%s moved %5.1f mm %5.1f deg -> %-3s Dice %.3f  volume %+6.1f %% (mesh %+6.1f %%)  "
        "surface %.3f mm%s\n",
        tf.id.c_str(), truth_mm3, tf.touching ? " touching" : "         ", tf.displacement_mm,
        tf.rotation_angle_deg, region ? region->id.c_str() : "-", dice, 100 * volume_error,
        100 * mesh_volume_error, distance, scored ? "" : "  (below the scored size)");
    if (!scored) continue;
    ++totals.fragments;
    totals.dice_sum += dice;
    totals.fragments_found += p != 0 && dice > 0.5;
    totals.fragments_dice_ok += dice >= 0.95;
    totals.fragments_volume_ok += std::abs(volume_error) <= 0.03;
    totals.fragments_mesh_volume_ok += region != nullptr && std::abs(mesh_volume_error) <= 0.03;
    totals.fragments_distance_ok += distance >= 0 && distance <= half_voxel;
  }
  // Fibula and talus: merged when the predicted region holding most of the
  // bone is tibial or also holds 10 % of a tibial fragment.
  int merges = 0;
  for (const auto& bone : c->truth.other_bones) {
    const auto [p, bone_dice] = counts.BestMatch(bone.label);
    const pipeline::RegionSurface* region = p ? region_of(p) : nullptr;
    bool merged = region && region->region.bone == segment::Bone::kTibia;
    for (const auto& tf : c->truth.fragments) {
      if (tf.label == 0 || counts.TruthVoxels(tf.label) == 0 || !p) continue;
      if (static_cast<double>(counts.Both(tf.label, p)) > 0.1 * static_cast<double>(counts.TruthVoxels(tf.label))) {
        merged = true;
      }
    }
    merges += merged;
    std::printf("  %-6s -> %-3s Dice %.3f%s\n", bone.name.c_str(), region ? region->id.c_str() : "-", bone_dice,
                merged ? "  MERGED with tibia" : "");
  }
  if (g_verbose) {
    PrintContacts(result->segmentation);
    const auto& lv = result->segmentation.levels;
    std::printf("  levels soft %.0f (sigma %.0f) bone %.0f cortical %.0f HU\n", lv.soft_tissue_hu, lv.soft_tissue_sigma_hu,
                lv.bone_threshold_hu, lv.cortical_threshold_hu);
    for (const auto& r : result->regions) {
      std::printf("  %-3s %-6s %8.0f mm3 holds truth:", r.id.c_str(), std::string(segment::BoneName(r.region.bone)).c_str(),
                  r.region.volume_mm3);
      for (const int t : counts.truth_labels) {
        const int64_t both = counts.Both(t, r.region.label);
        if (both * 20 > counts.PredictedVoxels(r.region.label)) std::printf(" %d:%lld", t, static_cast<long long>(both));
      }
      std::printf("\n");
    }
  }
  const bool count_right = predicted_tibial == truth_tibial;
  std::printf("  count: %d tibial fragments found, %d true: %s; fibula/talus merges %d\n", predicted_tibial, truth_tibial,
              count_right ? "right" : "WRONG", merges);
  ++totals.cases;
  totals.count_right += count_right;
  totals.bone_merges += merges;
  return 0;
}

// Writes labels as NIfTI; false (with the error on stderr) when it cannot.
bool WriteLabels(const LabelVolume& labels, const std::string& path) {
  if (const Status st = io::WriteLabelVolumeNifti(labels, path); !st.ok()) {
    std::fprintf(stderr, "%s\n", st.error().ToString().c_str());
    return false;
  }
  return true;
}

int RunOne(const std::string& ct_path, const std::string& truth_path, double min_mm3, std::vector<double>& dices) {
  const auto t0 = std::chrono::steady_clock::now();
  auto ct = pipeline::LoadCt(ct_path);
  if (!ct.ok()) {
    std::fprintf(stderr, "%s\n", ct.error().ToString().c_str());
    return 1;
  }
  const double load_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& g = ct->volume.geometry;
  std::printf("\n%s: %d x %d x %d at %.3f x %.3f x %.3f mm (load %.2f s)\n", ct_path.c_str(), g.size.x(), g.size.y(),
              g.size.z(), g.spacing_mm.x(), g.spacing_mm.y(), g.spacing_mm.z(), load_s);
  auto result = pipeline::RunSegmentStage(ct->volume, g_options);
  if (!result.ok()) {
    std::fprintf(stderr, "%s\n", result.error().ToString().c_str());
    return 1;
  }
  double total = 0;
  for (const auto& [name, s] : result->segmentation.timings_s) std::printf("  segment.%-8s %7.2f s\n", name.c_str(), s);
  for (const auto& [name, s] : result->timings_s) {
    std::printf("  %-16s %7.2f s\n", name.c_str(), s);
    total += s;
  }
  const auto& lv = result->segmentation.levels;
  std::printf(
      "  total %.2f s, peak RSS %.0f MiB; levels soft %.0f bone %.0f cortical %.0f HU; seeds %d merges %d "
      "neck cuts %d shaft cuts %d; regions %zu\n",
      total, PeakRssMiB(), lv.soft_tissue_hu, lv.bone_threshold_hu, lv.cortical_threshold_hu,
      result->segmentation.seeds, result->segmentation.merges, result->segmentation.neck_cuts,
      result->segmentation.shaft_cuts, result->regions.size());
  if (g_verbose) PrintContacts(result->segmentation);
  if (!g_gap_diff.empty()) {
    // Where GapOptions::uneven_flanks changes the gaps (decision 0081): 1 =
    // a gap either way, 2 = a gap only with uneven flanks, 3 = only without.
    // Candidates here are the voxels at or above the bone threshold (the
    // segmentation's own candidate level also depends on the sensitivity).
    // The levels are the segmentation's; the smoothed CT it does not keep.
    auto smoothed = segment::SmoothGaussian(ct->volume, g_options.segment.smoothing_sigma_mm);
    if (!smoothed.ok()) return 1;
    segment::Mask candidates(g, 0);
    for (size_t i = 0; i < candidates.voxels.size(); ++i)
      candidates.voxels[i] = smoothed->voxels[i] >= lv.bone_threshold_hu;
    segment::GapOptions even = g_options.segment.gaps, uneven = g_options.segment.gaps;
    even.uneven_flanks = false;
    uneven.uneven_flanks = true;
    const segment::Mask a = segment::FindFractureGaps(*smoothed, candidates, lv, even);
    const segment::Mask b = segment::FindFractureGaps(*smoothed, candidates, lv, uneven);
    LabelVolume diff(g, 0);
    int64_t both = 0, only_uneven = 0, only_even = 0;
    for (size_t i = 0; i < diff.voxels.size(); ++i) {
      diff.voxels[i] = a.voxels[i] && b.voxels[i] ? 1 : (b.voxels[i] ? 2 : (a.voxels[i] ? 3 : 0));
      both += diff.voxels[i] == 1;
      only_uneven += diff.voxels[i] == 2;
      only_even += diff.voxels[i] == 3;
    }
    std::printf("  gaps: %lld either way, %lld only with uneven flanks, %lld only without\n",
                static_cast<long long>(both), static_cast<long long>(only_uneven),
                static_cast<long long>(only_even));
    if (!WriteLabels(diff, g_gap_diff)) return 1;
  }
  if (!g_labels_out.empty() && !WriteLabels(result->segmentation.labels, g_labels_out)) return 1;
  if (truth_path.empty()) return 0;
  auto truth = io::ReadLabelVolumeNifti(truth_path);
  if (!truth.ok()) {
    std::fprintf(stderr, "%s\n", truth.error().ToString().c_str());
    return 1;
  }
  if (!truth->geometry.SameGrid(g, 1e-3)) {
    std::fprintf(stderr, "%s: reference labels are not on the CT grid\n", truth_path.c_str());
    return 1;
  }
  for (const FragmentScore& s : ScoreAgainst(result->segmentation.labels, *truth, min_mm3)) {
    std::printf("  reference label %d (%.0f mm3) -> F%d  Dice %.3f\n", s.truth_label, s.truth_mm3, s.predicted_label, s.dice);
    dices.push_back(s.dice);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_segment: segmentation + surfaces timing and Dice"};
  std::string ct, truth, fracsegnet;
  double min_mm3 = 1000.0;
  app.add_option("--ct", ct, "CT: DICOM directory or NIfTI file");
  app.add_option("--truth", truth, "reference labels (NIfTI) on the CT grid");
  app.add_option("--labels-out", g_labels_out, "--ct mode: write the segmentation's labels (NIfTI)");
  app.add_option("--gap-diff", g_gap_diff,
                 "--ct mode: write where GapOptions::uneven_flanks changes the gaps (NIfTI: 1 both, 2 only "
                 "on, 3 only off)");
  app.add_option("--fracsegnet", fracsegnet, "FracSegNet testData directory");
  app.add_option("--min-mm3", min_mm3, "score reference fragments at least this large");
  app.add_option("--merge-density", g_options.segment.merge_density_fraction, "SegmentOptions::merge_density_fraction");
  app.add_option("--merge-ratio", g_options.segment.merge_contact_ratio, "SegmentOptions::merge_contact_ratio");
  app.add_option("--sensitivity", g_options.segment.sensitivity, "SegmentOptions::sensitivity");
  int seeds = 0;
  uint64_t first_seed = 1;
  std::string size = "small";
  double phantom_min_mm3 = 200.0;
  app.add_option("--seeds", seeds, "phantom mode: this many seeds");
  app.add_option("--first-seed", first_seed, "phantom mode: the first seed");
  app.add_option("--size", size, "phantom mode: small or clinical")->check(CLI::IsMember({"small", "clinical"}));
  app.add_option("--fracture-gap", g_fracture_gap_mm, "phantom mode: PhantomOptions::fracture_gap_mm (0 = no line)");
  app.add_option("--hu-offset", g_hu_offset, "phantom mode: HU offset of the scan (scanner difference)");
  app.add_option("--noise-scale", g_noise_scale, "phantom mode: noise sigma multiplier")
      ->check(CLI::Range(0.0, 8.0));
  app.add_option("--bone-sigmas", g_options.segment.levels.bone_sigmas, "ScanLevelOptions::bone_sigmas");
  app.add_option("--min-bone-contrast", g_options.segment.levels.min_bone_contrast_hu,
                 "ScanLevelOptions::min_bone_contrast_hu");
  app.add_option("--phantom-min-mm3", phantom_min_mm3, "phantom mode: score fragments at least this large");
  app.add_option("--boundary-passes", g_options.segment.boundary_passes, "SegmentOptions::boundary_passes");
  app.add_option("--boundary-reach", g_options.segment.boundary_reach_mm, "SegmentOptions::boundary_reach_mm");
  app.add_option("--boundary-level", g_options.segment.boundary_level_fraction, "SegmentOptions::boundary_level_fraction");
  app.add_option("--core-depth", g_options.segment.core_depth_mm, "SegmentOptions::core_depth_mm (0 = off)");
  app.add_option("--merge-gap-share", g_options.segment.merge_max_gap_share, "SegmentOptions::merge_max_gap_share");
  app.add_option("--core-neck", g_options.segment.core_neck_fraction,
                 "SegmentOptions::core_neck_fraction (0 = cores are not cut at necks)");
  app.add_option("--joint-neck", g_options.segment.joint_neck_fraction,
                 "SegmentOptions::joint_neck_fraction (0 = the talus and fibula merge like any region)");
  app.add_option("--gap-fraction", g_options.segment.gaps.contrast_fraction, "GapOptions::contrast_fraction");
  app.add_option("--gap-min-hu", g_options.segment.gaps.min_contrast_hu, "GapOptions::min_contrast_hu");
  app.add_option("--gap-dense-fraction", g_options.segment.gaps.dense_side_fraction, "GapOptions::dense_side_fraction");
  app.add_option("--gap-step-mm", g_options.segment.gaps.min_step_mm, "GapOptions::min_step_mm (0 = one voxel)");
  app.add_flag(
      "--verbose", g_verbose,
      "print every contact the merge step judged; phantom mode also the levels and what each region holds");
  app.add_flag("!--no-gaps", g_options.segment.split_at_gaps, "SegmentOptions::split_at_gaps off");
  app.add_flag("--gap-uneven-flanks", g_options.segment.gaps.uneven_flanks,
               "GapOptions::uneven_flanks on (flanks at r = 1 and r = 2 also make a gap; decision 0081)");
  app.add_flag("!--no-boundary-grow", g_options.segment.boundary_grow, "SegmentOptions::boundary_grow off");
  app.add_flag(
      "!--no-thin-cortex", g_options.segment.boundary_thin_cortex,
      "SegmentOptions::boundary_thin_cortex off (labels and snapped surfaces at half the blurred peak)");
  app.add_flag("!--no-snap", g_options.snap_to_edges, "SegmentStageOptions::snap_to_edges off");
  std::vector<std::string> only;
  app.add_option("--only", only, "with --fracsegnet: only these crops, e.g. 002_LI");
  CLI11_PARSE(app, argc, argv);
  std::vector<double> dices;
  int rc = 0;
  if (!ct.empty()) rc |= RunOne(ct, truth, min_mm3, dices);
  if (!fracsegnet.empty()) {
    std::vector<std::filesystem::path> cases;
    for (const auto& e : std::filesystem::directory_iterator(fracsegnet)) cases.push_back(e.path());
    std::sort(cases.begin(), cases.end());
    for (const auto& dir : cases) {
      for (const char* part : {"LI", "RI", "SA"}) {
        const std::string stem = (dir / (dir.filename().string() + "_" + part)).string();
        if (!std::filesystem::exists(stem + ".nii.gz")) continue;
        const std::string name = dir.filename().string() + "_" + part;
        if (!only.empty() && std::find(only.begin(), only.end(), name) == only.end()) continue;
        rc |= RunOne(stem + ".nii.gz", stem + "_mask.nii.gz", min_mm3, dices);
      }
    }
  }
  if (seeds > 0) {
    SeedTotals totals;
    const auto psize = size == "clinical" ? phantom::PhantomSize::kClinical : phantom::PhantomSize::kSmall;
    for (uint64_t seed = first_seed; seed < first_seed + static_cast<uint64_t>(seeds); ++seed)
      rc |= RunPhantomSeed(seed, psize, phantom_min_mm3, totals);
    std::printf("\nphantom %s, seeds %llu..%llu: count right %d / %d; fibula/talus merges %d\n", size.c_str(),
                static_cast<unsigned long long>(first_seed), static_cast<unsigned long long>(first_seed + seeds - 1),
                totals.count_right, totals.cases, totals.bone_merges);
    std::printf("fragments >= %.0f mm3: %d; found %d; Dice >= 0.95: %d; volume error <= 3 %%: %d (labels), %d (surfaces); "
                "surface <= half voxel: %d; mean Dice %.3f\n",
                phantom_min_mm3, totals.fragments, totals.fragments_found, totals.fragments_dice_ok,
                totals.fragments_volume_ok, totals.fragments_mesh_volume_ok, totals.fragments_distance_ok,
                totals.fragments > 0 ? totals.dice_sum / totals.fragments : 0.0);
    std::printf("mean step times:");
    for (const auto& [name, s] : totals.step_s) std::printf(" %s %.2f s", name.c_str(), s / std::max(totals.cases, 1));
    std::printf("; peak RSS %.0f MiB\n", PeakRssMiB());
  }
  if (!dices.empty()) {
    double mean = 0;
    for (double d : dices) mean += d;
    mean /= static_cast<double>(dices.size());
    std::printf("\nmean Dice over %zu reference fragments >= %.0f mm3: %.3f\n", dices.size(), min_mm3, mean);
  }
  return rc;
}
