#include "engine/phantom/phantom.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <numeric>
#include <sstream>

#include "engine/core/fragment_motion.h"
#include "engine/phantom/fragment_surface.h"
#include "engine/phantom/mesh_anatomy.h"
#include "engine/phantom/parametric_anatomy.h"
#include "engine/phantom/phantom_log.h"
#include "engine/phantom/random.h"

namespace fracrecon::phantom {
namespace {

class StepTimer {
 public:
  explicit StepTimer(std::vector<StepTiming>& out) : out_(out), start_(std::chrono::steady_clock::now()) {}
  void Done(const std::string& step) {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - start_).count();
    out_.push_back({step, s});
    Log().info("phantom: {:<22} {:7.2f} s", step, s);
    start_ = now;
  }

 private:
  std::vector<StepTiming>& out_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace

std::string PhantomUid(uint64_t seed, std::string_view what) {
  const uint64_t a = SubSeed(seed, what), b = Mix64(a);
  std::ostringstream s;
  s << "2.25." << (a % 900000000000000000ULL + 100000000000000000ULL);
  std::string tail = std::to_string(b % 10000000000000000000ULL);
  s << std::string(19 - tail.size(), '0') << tail;
  return s.str();
}

namespace {

// Box of the voxels with a negative value.
Eigen::AlignedBox3d NegativeBox(const ScalarGrid& g) {
  Eigen::AlignedBox3d box;
  for (int k = 0; k < g.size.z(); ++k) {
    for (int j = 0; j < g.size.y(); ++j) {
      for (int i = 0; i < g.size.x(); ++i) {
        if (g.at(i, j, k) < 0.0f) box.extend(g.Point(i, j, k));
      }
    }
  }
  return box;
}

// Lattice points within one voxel of a bone's surface, every `stride`-th.
void AddSurfacePoints(std::vector<Eigen::Vector3d>& points, const ScalarGrid& sdf, const RigidTransform& t,
                      int stride) {
  int64_t n = 0;
  const float band = static_cast<float>(sdf.spacing_mm);
  for (int k = 0; k < sdf.size.z(); ++k)
    for (int j = 0; j < sdf.size.y(); ++j)
      for (int i = 0; i < sdf.size.x(); ++i)
        if (std::abs(sdf.at(i, j, k)) < band && n++ % stride == 0)
          points.push_back(t.Apply(sdf.Point(i, j, k)));
}

void AddCorners(std::vector<Eigen::Vector3d>& points, const Eigen::AlignedBox3d& box,
                const RigidTransform& t) {
  if (box.isEmpty()) return;
  for (int c = 0; c < 8; ++c)
    points.push_back(t.Apply(box.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c))));
}

io::TruthSeries SeriesTruth(const ImageGeometry& g, const std::string& uid, const std::string& dir,
                            const std::string& side) {
  io::TruthSeries s;
  s.series_instance_uid = uid;
  s.directory = dir;
  s.dimensions = {g.size.x(), g.size.y(), g.size.z()};
  s.spacing_mm = g.spacing_mm;
  s.origin_mm = g.origin_mm;
  s.direction = g.direction;
  s.laterality = side;
  return s;
}

Status CheckScanFits(const ImageGeometry& g, const Leg& leg, const RigidTransform& scanner_to_body,
                     const std::string& which) {
  // The top slice's centre must stay below the cap closing tibia and fibula.
  const Eigen::Vector3d top = scanner_to_body.Apply(
      g.IndexToWorld(Eigen::Vector3d(0.5 * (g.size.x() - 1), 0.5 * (g.size.y() - 1), g.size.z() - 1)));
  if (top.z() > leg.cap_z_mm - 3.0) {
    return MakeError(ErrorCode::kInternal, which + " scan reaches above the anatomy region");
  }
  return {};
}

}  // namespace

std::string FragmentId(int index_from_zero) { return "F" + std::to_string(index_from_zero + 1); }

SizePreset PresetFor(PhantomSize size) {
  if (size == PhantomSize::kSmall) {
    return {.anatomy_spacing_mm = 0.6,
            .fractured_scan = {.columns = 256, .rows = 256, .slices = 120, .pixel_mm = 0.8, .slice_mm = 1.0},
            .intact_scan = {.columns = 240,
                            .rows = 240,
                            .slices = 100,
                            .pixel_mm = 0.85,
                            .slice_mm = 1.2,
                            .oblique_deg = 4.0},
            .min_fragment_mm3 = 400.0};
  }
  return {
      .anatomy_spacing_mm = 0.4,
      .fractured_scan = {.columns = 512, .rows = 512, .slices = 250, .pixel_mm = 0.4, .slice_mm = 0.8},
      .intact_scan =
          {.columns = 512, .rows = 512, .slices = 224, .pixel_mm = 0.43, .slice_mm = 0.9, .oblique_deg = 4.0},
      .min_fragment_mm3 = 300.0};
}

Result<PhantomCase> GeneratePhantom(const PhantomOptions& options, const Progress& progress) {
  const int k = options.fragments;
  if (k < 3 || k > kMaxPhantomFragments) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "--fragments must be in 3.." + std::to_string(kMaxPhantomFragments));
  }
  if (options.missing < 0 || options.missing > k - 2) {
    return MakeError(ErrorCode::kInvalidArgument, "--missing must be in 0..fragments-2");
  }
  const bool meshes = !options.anatomy_dir.empty();
  const double asymmetry = options.asymmetry_mm.value_or(meshes ? 0.0 : 1.0);
  if (!(asymmetry >= 0.0 && asymmetry <= 5.0))
    return MakeError(ErrorCode::kInvalidArgument, "--asymmetry must be in [0, 5] mm");
  if (!(options.fracture_gap_mm >= 0.0 && options.fracture_gap_mm <= 2.0))
    return MakeError(ErrorCode::kInvalidArgument, "--fracture-gap must be in [0, 2] mm");
  const SizePreset preset = PresetFor(options.size);
  const double spacing =
      options.anatomy_spacing_mm > 0 ? options.anatomy_spacing_mm : preset.anatomy_spacing_mm;
  ScanOptions fscan = options.fractured_scan.value_or(preset.fractured_scan);
  if (options.fractured_slices != 0) {
    if (options.fractured_slices < 16 || options.fractured_slices > 1000) {
      return MakeError(ErrorCode::kInvalidArgument, "--slices must be in 16..1000");
    }
    fscan.slice_mm = ScanLength(fscan) / options.fractured_slices;
    fscan.slices = options.fractured_slices;
  }
  ScanOptions iscan = options.intact_scan.value_or(preset.intact_scan);
  if (options.intact_voxel_scale != 1.0) {
    const double s = options.intact_voxel_scale;
    if (!(s >= 0.4 && s <= 2.0))
      return MakeError(ErrorCode::kInvalidArgument, "--intact-voxel-scale must be in 0.4..2");
    iscan.columns = static_cast<int>(std::lround(iscan.columns / s));
    iscan.rows = static_cast<int>(std::lround(iscan.rows / s));
    iscan.slices = static_cast<int>(std::lround(iscan.slices / s));
    iscan.pixel_mm *= s;
    iscan.slice_mm *= s;
  }
  if (fscan.columns < 16 || fscan.rows < 16 || fscan.slices < 16 || iscan.columns < 16 || iscan.rows < 16 ||
      iscan.slices < 16 || !(fscan.pixel_mm > 0) || !(fscan.slice_mm > 0) || !(iscan.pixel_mm > 0) ||
      !(iscan.slice_mm > 0)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "scan matrix must be at least 16 voxels per axis, spacing > 0");
  }

  PhantomCase out;
  StepTimer timer(out.timings);
  const auto all_start = std::chrono::steady_clock::now();

  // 1. Anatomy.
  AnatomyOptions aopt;
  aopt.seed = options.seed;
  aopt.spacing_mm = spacing;
  aopt.asymmetry_mm = asymmetry;
  aopt.region_height_mm = std::max(ScanLength(fscan), ScanLength(iscan)) + fscan.bottom_margin_mm + 18.0;
  auto anatomy_or = meshes ? BuildMeshAnatomy(options.anatomy_dir, aopt, progress.Sub(0.0, 0.2))
                           : BuildParametricAnatomy(aopt, progress.Sub(0.0, 0.2));
  if (!anatomy_or.ok()) return anatomy_or.error();
  auto anatomy = std::make_shared<Anatomy>(std::move(anatomy_or).value());
  for (const auto& note : anatomy->notes) Log().debug("phantom: anatomy: {}", note);
  // The fractured scan's slab starts below the talus and its length is fixed
  // by the slice count. The fractured tibia and fibula are closed half a
  // slice above its top slice, so their truth is what the CT shows.
  const double right_talus_bottom = anatomy->fractured.region_bottom_z_mm + aopt.below_talus_mm;
  const double fov_bottom = right_talus_bottom - fscan.bottom_margin_mm;
  const double fov_top = fov_bottom + (fscan.slices - 1) * fscan.slice_mm;
  anatomy->fractured.cap_z_mm = fov_top + 0.5 * fscan.slice_mm;
  ApplyCap(anatomy->fractured.tibia.sdf, anatomy->fractured.cap_z_mm);
  ApplyCap(anatomy->fractured.fibula.sdf, anatomy->fractured.cap_z_mm);
  timer.Done("anatomy");
  const Leg& leg = anatomy->fractured;
  const Leg& left = anatomy->intact;

  // 2. Fracture.
  FractureOptions fopt;
  fopt.seed = options.seed;
  fopt.fragments = k;
  fopt.roughness_mm = options.roughness_mm;
  fopt.gap_mm = options.fracture_gap_mm;
  fopt.min_fragment_mm3 = options.min_fragment_mm3 > 0 ? options.min_fragment_mm3 : preset.min_fragment_mm3;
  // Keep the cut (with its tilt and undulation) well inside the scanned slab.
  const double fov_top_height = fov_top - leg.plafond_mm.z();
  fopt.cut_height_max_mm = std::clamp(fov_top_height - 30.0, 15.0, fopt.cut_height_max_mm);
  fopt.cut_height_min_mm = std::min(fopt.cut_height_min_mm, fopt.cut_height_max_mm - 5.0);
  FRACRECON_ASSIGN_OR_RETURN(FracturePartition partition_value,
                             PartitionTibia(leg, fopt, progress.Sub(0.2, 0.35)));
  auto partition = std::make_shared<FracturePartition>(std::move(partition_value));
  Log().debug("phantom: fracture after {} draw(s), {} island(s) merged", partition->attempts,
              partition->islands_merged);
  timer.Done("fracture");

  // 3. Missing fragments: the N smallest non-base ones.
  const int count = static_cast<int>(partition->fragments.size());
  std::vector<int> by_size(static_cast<size_t>(count - 1));
  std::iota(by_size.begin(), by_size.end(), 1);
  std::stable_sort(by_size.begin(), by_size.end(), [&](int a, int b) {
    return partition->fragments[a].voxels < partition->fragments[b].voxels;
  });
  std::vector<bool> missing(static_cast<size_t>(count), false);
  for (int m = 0; m < options.missing; ++m) missing[by_size[m]] = true;

  // 4. Placement.
  PlacementOptions popt;
  popt.seed = options.seed;
  popt.max_translation_mm = options.max_translation_mm;
  popt.max_rotation_deg = options.max_rotation_deg;
  popt.region_bottom_z_mm = fov_bottom + 2.0;
  popt.region_top_z_mm = fov_top - 2.0;
  FRACRECON_ASSIGN_OR_RETURN(Placement placement,
                             PlaceFragments(leg, *partition, missing, popt, progress.Sub(0.35, 0.45)));
  timer.Done("placement");

  // 5. Truth surfaces (anatomic), then F-order: base first, the rest by volume.
  std::vector<ClassifiedSurface> surfaces(static_cast<size_t>(count));
  for (int f = 0; f < count; ++f) {
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("truth surfaces"));
    FRACRECON_ASSIGN_OR_RETURN(surfaces[f], FragmentSurface(leg, partition->fragments[f]));
  }
  FRACRECON_ASSIGN_OR_RETURN(out.fibula, BoneSurface(leg.fibula));
  FRACRECON_ASSIGN_OR_RETURN(out.talus, BoneSurface(leg.talus));
  std::vector<int> order(static_cast<size_t>(count));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin() + 1, order.end(),
                   [&](int a, int b) { return surfaces[a].volume_mm3 > surfaces[b].volume_mm3; });
  progress.Report(0.5, "truth surfaces");
  timer.Done("surfaces");

  // 6. Scans: the fractured series in the body frame of the right leg; the
  // intact leg posed in its own scanner.
  Rng scan_rng = MakeRng(options.seed, "scans");
  std::vector<Eigen::Vector3d> right_points, left_points;
  AddCorners(right_points, NegativeBox(leg.fibula.sdf), RigidTransform::Identity());
  AddCorners(right_points, NegativeBox(leg.talus.sdf), RigidTransform::Identity());
  for (int f = 0; f < count; ++f) {
    if (missing[f]) continue;
    const auto [lo, hi] = BoundingBox(Transformed(surfaces[f].mesh, placement.motions[f].displacement));
    AddCorners(right_points, Eigen::AlignedBox3d(lo, hi), RigidTransform::Identity());
  }
  const RigidTransform pose = RandomLimbPose(left.plafond_mm, 4.0, 10.0, 15.0, scan_rng);
  const RigidTransform pose_inv = pose.Inverse();
  for (const Bone* b : {&left.tibia, &left.fibula, &left.talus}) {
    AddCorners(left_points, NegativeBox(b->sdf), RigidTransform::Identity());
  }
  // The talus bottom (at the plafond's x, y) is the lowest bone point unless a
  // fragment moved below it.
  left_points.push_back(
      {left.plafond_mm.x(), left.plafond_mm.y(), left.region_bottom_z_mm + aopt.below_talus_mm});
  std::vector<Eigen::Vector3d> left_scanner;
  for (const auto& p : left_points) left_scanner.push_back(pose.Apply(p));
  const ImageGeometry fgeom = PlanScan(right_points, fscan, scan_rng, fov_bottom);
  const ImageGeometry igeom = PlanScan(left_scanner, iscan, scan_rng);
  FRACRECON_RETURN_IF_ERROR(CheckScanFits(igeom, left, pose_inv, "intact"));

  // 7. Render both legs.
  CtAppearance look = options.appearance;
  look.noise_seed = SubSeed(options.seed, "ct");
  std::vector<uint16_t> label_of(static_cast<size_t>(count), 0);
  for (int r = 0; r < count; ++r) label_of[order[r]] = missing[order[r]] ? 0 : static_cast<uint16_t>(r + 1);
  const uint16_t fibula_label = static_cast<uint16_t>(k + 1), talus_label = static_cast<uint16_t>(k + 2);
  CtScene fractured_scene;
  for (int f = 0; f < count; ++f) {
    if (missing[f]) continue;
    fractured_scene.bodies.push_back({.leg = &leg,
                                      .bone = &leg.tibia,
                                      .cell = &partition->fragments[f].cell,
                                      .partner = &leg.talus.sdf,
                                      .scanner_to_body = placement.motions[f].displacement.Inverse(),
                                      .label = label_of[f]});
  }
  fractured_scene.bodies.push_back({.leg = &leg,
                                    .bone = &leg.fibula,
                                    .cell = nullptr,
                                    .partner = nullptr,
                                    .scanner_to_body = RigidTransform::Identity(),
                                    .label = fibula_label});
  fractured_scene.bodies.push_back({.leg = &leg,
                                    .bone = &leg.talus,
                                    .cell = nullptr,
                                    .partner = &leg.tibia.sdf,
                                    .scanner_to_body = RigidTransform::Identity(),
                                    .label = talus_label});
  std::vector<Eigen::Vector3d> right_limb_points, left_limb_points;
  AddSurfacePoints(right_limb_points, leg.fibula.sdf, RigidTransform::Identity(), 7);
  AddSurfacePoints(right_limb_points, leg.talus.sdf, RigidTransform::Identity(), 7);
  for (int f = 0; f < count; ++f) {
    if (missing[f]) continue;
    const Mesh& m = surfaces[f].mesh;
    for (int v = 0; v < m.VertexCount(); v += 7) {
      right_limb_points.push_back(placement.motions[f].displacement.Apply(m.vertices.row(v).transpose()));
    }
  }
  for (const Bone* b : {&left.tibia, &left.fibula, &left.talus}) {
    AddSurfacePoints(left_limb_points, b->sdf, RigidTransform::Identity(), 7);
  }
  fractured_scene.limb = FitLimb(leg, right_limb_points, 12.0);
  FRACRECON_ASSIGN_OR_RETURN(RenderedCt fractured,
                             RenderCt(fractured_scene, fgeom, look, true, progress.Sub(0.5, 0.75)));
  out.fractured_ct = std::move(fractured.ct);
  out.fractured_labels = std::move(fractured.labels);
  timer.Done("render fractured");

  CtScene intact_scene;
  intact_scene.bodies.push_back({.leg = &left,
                                 .bone = &left.tibia,
                                 .partner = &left.talus.sdf,
                                 .scanner_to_body = pose_inv,
                                 .label = 1});
  intact_scene.bodies.push_back(
      {.leg = &left, .bone = &left.fibula, .scanner_to_body = pose_inv, .label = 2});
  intact_scene.bodies.push_back({.leg = &left,
                                 .bone = &left.talus,
                                 .partner = &left.tibia.sdf,
                                 .scanner_to_body = pose_inv,
                                 .label = 3});
  intact_scene.limb = FitLimb(left, left_limb_points, 10.0);
  intact_scene.limb.scanner_to_body = pose_inv;
  FRACRECON_ASSIGN_OR_RETURN(RenderedCt intact,
                             RenderCt(intact_scene, igeom, look, false, progress.Sub(0.75, 0.98)));
  out.intact_ct = std::move(intact.ct);
  timer.Done("render intact");

  // 8. Truth.
  std::vector<bool> touching(static_cast<size_t>(k + 3), false);
  {
    const LabelVolume& lv = out.fractured_labels;
    const Eigen::Vector3i n = lv.geometry.size;
    auto tibial = [&](uint16_t l) { return l >= 1 && l <= k; };
    for (int z = 0; z < n.z(); ++z) {
      for (int y = 0; y < n.y(); ++y) {
        for (int x = 0; x < n.x(); ++x) {
          const uint16_t l = lv.at(x, y, z);
          if (!tibial(l)) continue;
          const uint16_t nb[3] = {x + 1 < n.x() ? lv.at(x + 1, y, z) : uint16_t{0},
                                  y + 1 < n.y() ? lv.at(x, y + 1, z) : uint16_t{0},
                                  z + 1 < n.z() ? lv.at(x, y, z + 1) : uint16_t{0}};
          for (const uint16_t m : nb) {
            if (tibial(m) && m != l) touching[l] = touching[m] = true;
          }
        }
      }
    }
  }
  io::CaseTruth& truth = out.truth;
  std::ostringstream gen;
  gen << "fracrecon phantom (truth v1): seed=" << options.seed << " fragments=" << k
      << " missing=" << options.missing
      << " size=" << (options.size == PhantomSize::kSmall ? "small" : "clinical")
      << " anatomy=" << anatomy->source << " asymmetry_mm=" << asymmetry
      << " roughness_mm=" << options.roughness_mm << " max_translation_mm=" << options.max_translation_mm
      << " anatomy_spacing_mm=" << spacing;
  truth.generator = gen.str();
  truth.seed = options.seed;
  truth.anatomy = anatomy->source;
  truth.asymmetry_mm = asymmetry;
  truth.base_fragment = "F1";
  out.partition_index = order;
  for (int r = 0; r < count; ++r) {
    const int f = order[r];
    const ClassifiedSurface& s = surfaces[f];
    const FragmentMotion& m = placement.motions[f];
    io::TruthFragment t;
    t.id = FragmentId(r);
    t.label = label_of[f];
    t.missing = missing[f];
    const RigidTransform displacement = missing[f] ? RigidTransform::Identity() : m.displacement;
    t.transform = displacement.Inverse();
    t.volume_mm3 = s.volume_mm3;
    t.area = s.area;
    TruthSurface surface;
    surface.id = t.id;
    surface.reduced = s.mesh;
    surface.fractured = Transformed(s.mesh, displacement);
    surface.face_class = s.face_class;
    // Centroid, displacement and angles by the one definition the analysis
    // reports with (engine/core/fragment_motion.h).
    const FragmentMotionMeasures motion = MeasureFragmentMotion(surface.fractured, t.transform);
    t.centroid_mm = motion.centroid_mm;
    t.displacement_vector_mm = motion.displacement_vector_mm;
    t.displacement_mm = motion.displacement_mm;
    t.angular_dislocation_deg = motion.angular_dislocation_deg;
    t.rotation_angle_deg = motion.rotation_angle_deg;
    t.surface = "truth/fragments/" + t.id + ".stl";
    t.classes = "truth/classes/" + t.id + ".ply";
    t.touching = t.label > 0 && touching[t.label];
    if (!t.missing) truth.total_fracture_area_mm2 += t.area.fracture_mm2;
    truth.fragments.push_back(t);
    out.fragments.push_back(std::move(surface));
    out.motion_class.push_back(m.motion_class);
  }
  truth.other_bones.push_back({"fibula", fibula_label, SignedVolume(out.fibula), "truth/bones/fibula.stl"});
  truth.other_bones.push_back({"talus", talus_label, SignedVolume(out.talus), "truth/bones/talus.stl"});
  truth.fractured = SeriesTruth(fgeom, PhantomUid(options.seed, "series-fractured"), "fractured", "R");
  truth.intact = SeriesTruth(igeom, PhantomUid(options.seed, "series-intact"), "intact", "L");
  truth.intact_to_fractured = anatomy->intact_to_fractured_body * pose_inv.ToMatrix4();
  out.intact_pose = pose;
  out.fractured_limb = fractured_scene.limb;
  out.intact_limb = intact_scene.limb;
  out.anatomy = anatomy;
  out.partition = partition;
  timer.Done("truth");
  Log().info("phantom: generated {} fragments in {:.2f} s", k,
             std::chrono::duration<double>(std::chrono::steady_clock::now() - all_start).count());
  progress.Report(1.0, "phantom generated");
  return out;
}

}  // namespace fracrecon::phantom
