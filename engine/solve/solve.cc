#include "engine/solve/solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <string>

#include <spdlog/spdlog.h>

#include "engine/solve/descriptor_model.h"
#include "engine/solve/global_alignment.h"
#include "engine/solve/occupancy.h"
#include "engine/solve/placement.h"
#include "engine/solve/pose_validation.h"
#include "engine/solve/surface_points.h"

namespace fracrecon::solve {

std::string_view FragmentStatusName(FragmentStatus status) {
  switch (status) {
    case FragmentStatus::kBase: return "base";
    case FragmentStatus::kPlaced: return "placed";
    case FragmentStatus::kUnplaced: return "unplaced";
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// One fragment's surfaces: the outer sub-mesh (what is matched) and the whole
// mesh's vertices (for the overlap penalty).
struct PreparedFragment {
  Mesh outer;
  std::vector<int> outer_map;  // outer vertex → mesh vertex
  SurfaceModel model;          // descriptors only when needed
  OrientedPoints solid;
  // For the pose validation: the whole surface with plane-scale normals (a
  // solid to stay out of, with its tree), its samples at Δs and the samples
  // on fracture (non-outer) faces.
  OrientedPoints body;
  KdTree body_tree;
  OrientedPoints body_samples;
  OrientedPoints fracture_samples;
  bool usable = false;
  std::string why;             // when not usable
  double size = 0.0;           // for the largest-first order
};

struct Prepared {
  std::optional<MirrorPlane> plane;  // set when the intact tibia is mirrored
  Mesh mirrored;
  Eigen::Matrix4d mirror = Eigen::Matrix4d::Identity();
  double gamma = 0.0;
  SurfaceModel template_model;
  PreparedFragment base;
  std::vector<PreparedFragment> fragments;
  // The fibulae (both or neither): the fractured one's samples beside the
  // base, and the mirrored intact one as a target.
  OrientedPoints fibula_beside_base;
  IcpTarget template_fibula;
};

DescriptorOptions MakeDescriptorOptions(const SolveOptions& o, double gamma, uint64_t seed) {
  return {.gamma_mm = gamma,
          .sampling_distance_gamma = o.sampling_distance_gamma,
          .normal_radius_gamma = o.normal_radius_gamma,
          .curvature_radius_gamma = o.curvature_radius_gamma,
          .spin_bin_size_gamma = o.spin_bin_size_gamma,
          .spin_image_width_bins = o.spin_image_width_bins,
          .spin_support_angle_deg = o.spin_support_angle_deg,
          .curvature_bins = o.curvature_bins,
          .max_descriptors = o.max_descriptors_per_fragment,
          .seed = seed};
}

// Dense points and samples only (no curvature, no spin images).
SurfaceModel GeometryOnly(const Mesh& mesh, const DescriptorOptions& d) {
  SurfaceModel m;
  m.dense = MeshOrientedPoints(mesh, d.normal_radius_gamma * d.gamma_mm);
  m.dense_tree = KdTree(m.dense.points);
  m.sample_indices = SampleByDistance(m.dense.points, d.sampling_distance_gamma * d.gamma_mm, d.seed);
  m.samples = SelectPoints(m.dense, m.sample_indices);
  return m;
}

Status ValidateFragment(const FragmentInput& f, const std::string& what) {
  if (f.mesh.TriangleCount() == 0) return MakeError(ErrorCode::kInvalidArgument, what + ": fragment mesh is empty");
  if (!f.outer_faces.empty() && static_cast<int>(f.outer_faces.size()) != f.mesh.TriangleCount()) {
    return MakeError(ErrorCode::kInvalidArgument, what + ": outer_faces has " + std::to_string(f.outer_faces.size()) +
                                                      " entries for " + std::to_string(f.mesh.TriangleCount()) + " faces");
  }
  if (f.fix_pose && !f.initial_pose) {
    return MakeError(ErrorCode::kInvalidArgument, what + ": fix_pose needs initial_pose");
  }
  return {};
}

Result<PreparedFragment> PrepareFragment(const FragmentInput& f, const CurvatureBins& bins, const DescriptorOptions& d,
                                         bool descriptors, const Progress& progress) {
  PreparedFragment p;
  p.outer = SubmeshOfFaces(f.mesh, f.outer_faces, &p.outer_map);
  p.solid = MeshOrientedPoints(f.mesh, 0.0);
  p.body = MeshOrientedPoints(f.mesh, d.gamma_mm);
  p.body_tree = KdTree(p.body.points);
  {
    const std::vector<int> picked = SampleByDistance(p.body.points, d.sampling_distance_gamma * d.gamma_mm, d.seed + 7919);
    p.body_samples = SelectPoints(p.body, picked);
    std::vector<uint8_t> on_outer(static_cast<size_t>(f.mesh.VertexCount()), 0), on_fracture = on_outer;
    for (int t = 0; t < f.mesh.TriangleCount(); ++t) {
      const bool outer = f.outer_faces.empty() || f.outer_faces[static_cast<size_t>(t)] != 0;
      for (int k = 0; k < 3; ++k) (outer ? on_outer : on_fracture)[static_cast<size_t>(f.mesh.triangles(t, k))] = 1;
    }
    std::vector<int> fracture;
    for (const int v : picked) {
      if (on_fracture[static_cast<size_t>(v)] != 0 && on_outer[static_cast<size_t>(v)] == 0) fracture.push_back(v);
    }
    p.fracture_samples = SelectPoints(p.body, fracture);
  }
  p.size = IsClosed(f.mesh) ? std::abs(SignedVolume(f.mesh)) : SurfaceArea(f.mesh) * d.gamma_mm;
  if (p.outer.TriangleCount() < 8) {
    p.why = "outer surface too small (" + std::to_string(p.outer.TriangleCount()) + " faces)";
    return p;
  }
  if (descriptors) {
    FRACRECON_ASSIGN_OR_RETURN(p.model, BuildFragmentModel(p.outer, bins, d, progress));
  } else {
    p.model = GeometryOnly(p.outer, d);
  }
  if (p.model.samples.size() < 12) {
    p.why = "outer surface too small (" + std::to_string(p.model.samples.size()) + " samples at Δs)";
    return p;
  }
  p.usable = true;
  return p;
}

Result<Prepared> Prepare(const SolveInput& input, const SolveOptions& options, bool descriptors,
                         std::vector<StepTiming>& timings, const Progress& progress) {
  FRACRECON_RETURN_IF_ERROR(ValidateFragment(input.base, "base"));
  for (size_t k = 0; k < input.fragments.size(); ++k) {
    FRACRECON_RETURN_IF_ERROR(ValidateFragment(input.fragments[k], "fragment " + std::to_string(k)));
  }
  if (input.intact.TriangleCount() == 0) return MakeError(ErrorCode::kInvalidArgument, "solve: intact mesh is empty");
  if (input.fix_template_pose && !input.template_pose) {
    return MakeError(ErrorCode::kInvalidArgument, "solve: fix_template_pose needs template_pose");
  }
  Prepared p;
  auto t0 = Clock::now();
  if (input.mirror_intact) {
    const MirrorPlane plane = input.mirror_plane.value_or(SagittalPlaneThroughCentroid(input.intact));
    p.plane = plane;
    p.mirror = MirrorMatrix(plane);
    p.mirrored = MirrorMesh(input.intact, plane);
  } else {
    p.mirrored = input.intact;
  }
  p.gamma = MeanEdgeLength(p.mirrored);
  if (!(p.gamma > 0)) return MakeError(ErrorCode::kInvalidArgument, "solve: intact mesh has no edge length");
  p.gamma = std::max(p.gamma, options.min_gamma_mm);
  timings.push_back({"mirror", Since(t0)});

  t0 = Clock::now();
  const DescriptorOptions td = MakeDescriptorOptions(options, p.gamma, input.seed);
  if (descriptors) {
    FRACRECON_ASSIGN_OR_RETURN(p.template_model, BuildTemplateModel(p.mirrored, td, progress.Sub(0.0, 0.5)));
  } else {
    p.template_model = GeometryOnly(p.mirrored, td);
  }
  timings.push_back({"template_descriptors", Since(t0)});

  t0 = Clock::now();
  FRACRECON_ASSIGN_OR_RETURN(p.base, PrepareFragment(input.base, p.template_model.bins,
                                                     MakeDescriptorOptions(options, p.gamma, input.seed + 1), descriptors,
                                                     progress.Sub(0.5, 0.6)));
  if (!p.base.usable) return MakeError(ErrorCode::kInvalidArgument, "solve: base fragment " + p.base.why);
  for (size_t k = 0; k < input.fragments.size(); ++k) {
    FRACRECON_ASSIGN_OR_RETURN(
        PreparedFragment f,
        PrepareFragment(input.fragments[k], p.template_model.bins,
                        MakeDescriptorOptions(options, p.gamma, input.seed + 2 + k), descriptors,
                        progress.Sub(0.6 + 0.4 * k / input.fragments.size(), 0.6 + 0.4 * (k + 1) / input.fragments.size())));
    p.fragments.push_back(std::move(f));
  }
  timings.push_back({"fragment_descriptors", Since(t0)});
  if (options.template_fibula && input.fibula.TriangleCount() > 0 && input.intact_fibula.TriangleCount() > 0) {
    const double normal_radius = options.normal_radius_gamma * p.gamma;
    // Mirrored across the tibia's plane, so that it keeps its place beside the template.
    const Mesh mirrored_fibula = p.plane ? MirrorMesh(input.intact_fibula, *p.plane) : input.intact_fibula;
    const OrientedPoints target = MeshOrientedPoints(mirrored_fibula, normal_radius);
    p.template_fibula = IcpTarget(target.points, target.normals);
    const OrientedPoints fibula = MeshOrientedPoints(input.fibula, normal_radius);
    const OrientedPoints samples =
        SelectPoints(fibula, SampleByDistance(fibula.points, options.sampling_distance_gamma * p.gamma, input.seed + 104729));
    p.fibula_beside_base = FibulaBesideBase(samples, p.base.model.samples);
  }
  return p;
}

// Global alignment (optional) and every fragment's errors, in the template
// frame. `poses`: per fragment, fractured → template frame (base first at 0).
Status Finish(const Prepared& p, const SolveInput& input, const SolveOptions& options, const RigidTransform& base_pose,
              std::vector<RigidTransform>& poses, SolveResult& result, const Progress& progress) {
  const double g = p.gamma;
  const IcpTarget full(p.template_model.dense.points, p.template_model.dense.normals);
  auto t0 = Clock::now();
  // Base at 0, then placed fragments.
  std::vector<int> members;  // -1 = base, else fragment index
  std::vector<GlobalFragment> gf;
  gf.push_back({p.base.model.samples, p.base.solid, base_pose, true, p.base.fracture_samples});
  members.push_back(-1);
  for (size_t k = 0; k < p.fragments.size(); ++k) {
    if (result.fragments[k].status != FragmentStatus::kPlaced) continue;
    gf.push_back({p.fragments[k].model.samples, p.fragments[k].solid, poses[k], input.fragments[k].fix_pose,
                  p.fragments[k].fracture_samples});
    members.push_back(static_cast<int>(k));
  }
  const GlobalAlignmentOptions go{.max_iterations = options.global_alignment ? options.global_iterations : 0,
                                  .max_correspondence_distance_mm = options.global_distance_gamma * g,
                                  .overlap_weight = options.overlap_weight,
                                  .overlap_tolerance_mm = options.overlap_tolerance_gamma * g,
                                  .overlap_search_mm = 2.0 * g,
                                  .overlap_lateral_mm = 0.75 * g,
                                  .mating_weight = options.fracture_mating_weight,
                                  .mating_distance_mm = options.mating_distance_gamma * g,
                                  .mating_allowance_mm = options.mating_allowance_gamma * g};
  GlobalAlignmentOptions before_opts = go;
  before_opts.max_iterations = 0;
  FRACRECON_ASSIGN_OR_RETURN(const GlobalAlignmentResult before, GlobalAlignment(full, gf, before_opts, progress));
  result.global.error_before_mm = before.global_error_mm;
  if (options.global_alignment && gf.size() > 1) {
    FRACRECON_ASSIGN_OR_RETURN(const GlobalAlignmentResult ga, GlobalAlignment(full, gf, go, progress));
    result.global.ran = true;
    result.global.iterations = ga.iterations;
    result.global.penetrating_points_before = ga.penetrating_points_before;
    // Its Jacobi steps move touching pieces at once; where that left both the
    // template error and the overlap worse than it found them (exact-mirror
    // mir-s4 of bench/solve_cases: error 0.179 -> 0.191 mm, penetrating samples
    // 22 -> 70, a piece 0.60 -> 2.17 mm TRE), it made nothing better and the
    // poses it started from stay (decision 0056).
    if (ga.global_error_mm > before.global_error_mm && ga.penetrating_points_after > ga.penetrating_points_before) {
      char why[200];
      std::snprintf(why, sizeof why, "%s; not kept: template error %.3f -> %.3f mm and penetrating samples %d -> %d",
                    ga.stop_reason.c_str(), before.global_error_mm, ga.global_error_mm, ga.penetrating_points_before,
                    ga.penetrating_points_after);
      result.global.stop_reason = why;
      result.global.error_mm = before.global_error_mm;
      result.global.penetrating_points_after = ga.penetrating_points_before;
    } else {
      result.global.stop_reason = ga.stop_reason;
      result.global.error_mm = ga.global_error_mm;
      result.global.penetrating_points_after = ga.penetrating_points_after;
      for (size_t m = 1; m < members.size(); ++m) poses[static_cast<size_t>(members[m])] = ga.poses[m];
    }
  } else {
    result.global.stop_reason = "not_run";
    result.global.error_mm = before.global_error_mm;
    result.global.penetrating_points_before = result.global.penetrating_points_after = before.penetrating_points_before;
  }
  result.timings.push_back({"global_alignment", Since(t0)});

  t0 = Clock::now();
  const RigidTransform to_fractured = base_pose.Inverse();
  double total = 0.0;
  long total_n = 0;
  auto errors = [&](const PreparedFragment& f, const RigidTransform& pose, FragmentSolveResult& r) {
    r.outer_vertex_indices = f.outer_map;
    r.outer_vertices = f.outer.VertexCount();
    r.sampled_points = f.model.samples.size();
    r.vertex_distances_mm = Eigen::VectorXd::Zero(f.outer.VertexCount());
    double sum = 0.0;
    for (int v = 0; v < f.outer.VertexCount(); ++v) {
      const Eigen::Vector3d x = pose.Apply(f.model.dense.points.row(v).transpose());
      const auto [q, d2] = full.tree.Nearest(x);
      const double d = (x - full.points.row(q).transpose()).dot(full.normals.row(q).transpose());
      r.vertex_distances_mm(v) = d;
      sum += std::abs(d);
    }
    r.alignment_error_mm = f.outer.VertexCount() > 0 ? sum / f.outer.VertexCount() : 0.0;
    total += sum;
    total_n += f.outer.VertexCount();
    const double gate2 = std::pow(options.matched_distance_gamma * g, 2);
    r.matched_points = 0;
    for (int s = 0; s < f.model.samples.size(); ++s) {
      if (full.tree.Nearest(pose.Apply(f.model.samples.points.row(s).transpose())).second <= gate2) ++r.matched_points;
    }
    r.unmatched_points = r.sampled_points - r.matched_points;
  };
  errors(p.base, base_pose, result.base);
  for (size_t k = 0; k < p.fragments.size(); ++k) {
    FragmentSolveResult& r = result.fragments[k];
    if (r.status == FragmentStatus::kPlaced) {
      errors(p.fragments[k], poses[k], r);
      r.transform = to_fractured * poses[k];
    } else {
      r.transform = RigidTransform::Identity();
      r.outer_vertices = p.fragments[k].outer.VertexCount();
      r.sampled_points = p.fragments[k].model.samples.size();
      r.matched_points = 0;
      r.unmatched_points = r.sampled_points;
    }
  }
  result.global_alignment_error_mm = total_n > 0 ? total / total_n : 0.0;
  result.timings.push_back({"errors", Since(t0)});
  return {};
}

void FillTemplate(const Prepared& p, const RigidTransform& base_pose, TemplateSolveResult& t) {
  const RigidTransform to_fractured = base_pose.Inverse();
  t.mesh = Transformed(p.mirrored, to_fractured);
  t.mirror = p.mirror;
  t.mirrored_to_fractured = to_fractured;
  t.intact_to_fractured = to_fractured.ToMatrix4() * p.mirror;
  t.gamma_mm = p.gamma;
  t.points = p.template_model.dense.size();
  t.samples = p.template_model.samples.size();
  t.spin_images = p.template_model.descriptor_points.size();
}

// The pieces in place, their fracture samples in the template frame with the
// normals reversed: the surface a fragment's fracture faces mate with
// (StagedTestOptions::mating_target).
IcpTarget MatingTarget(const std::vector<SolidNeighbour>& neighbours) {
  Eigen::Index n = 0;
  for (const SolidNeighbour& s : neighbours) n += s.fracture != nullptr ? s.fracture->points.rows() : 0;
  Vertices points(n, 3), normals(n, 3);
  Eigen::Index row = 0;
  for (const SolidNeighbour& s : neighbours) {
    if (s.fracture == nullptr) continue;
    const OrientedPoints moved = TransformPoints(*s.fracture, s.pose);
    points.middleRows(row, moved.points.rows()) = moved.points;
    normals.middleRows(row, moved.points.rows()) = -moved.normals;
    row += moved.points.rows();
  }
  return IcpTarget(points, normals);
}

PoseValidationOptions MakeValidationOptions(const SolveOptions& o, double g) {
  return {.contact_tolerance_mm = o.contact_tolerance_gamma * g,
          .max_depth_mm = o.max_penetration_depth_gamma * g,
          .max_overlap_fraction = o.max_overlap_fraction,
          .outside_tolerance_mm = o.outside_tolerance_gamma * g,
          .max_outside_fraction = o.max_outside_fraction,
          .slide_noise_floor_mm = 0.25 * g,
          .max_slide_mm = o.max_slide_gamma * g,
          .slide_gate_mm = o.stage_thresholds_gamma[2] * 2.0 * g,
          .contact_distance_mm = o.contact_distance_gamma * g};
}

void NoteValidation(const PoseValidation& v, FragmentSolveResult& r) {
  if (!v.checked) return;
  r.overlap_fraction = v.overlap_fraction;
  r.outside_fraction = v.outside_fraction;
  r.slide_mm = v.slide_mm;
  r.contact_fraction = v.contact_fraction;
  char note[200];
  std::snprintf(note, sizeof note, "overlap %.3f, fracture outside %.3f, slide %.2f mm, contact %.3f%s%s",
                v.overlap_fraction, v.outside_fraction, v.slide_mm, v.contact_fraction, v.passed ? "" : "; failed: ",
                v.failed.c_str());
  r.validation_note = note;
}

// Per fracture sample of `from` (at pose_from): 1 within the contact
// distance of `to`'s surface (at pose_to).
std::vector<uint8_t> ContactFlagsOn(const PreparedFragment& from, const RigidTransform& pose_from,
                                    const PreparedFragment& to, const RigidTransform& pose_to,
                                    double distance_mm) {
  return ContactFlags(pose_from, from.fracture_samples,
                      {{.points = &to.body, .tree = &to.body_tree, .pose = pose_to}}, distance_mm);
}

// SolveOptions::require_connected: every placed fragment not joined to the
// base through touching placed pieces is set unplaced. The joined set grows
// from the base (and the fragments at a manual pose): a piece joins when at
// least the bound's share of its fracture samples touches pieces already
// joined, taken together, or when that share of one joined piece's fracture
// samples touches it (a small piece filling a notch of a large one). Taken
// together, because a piece of a comminuted fracture meets several
// neighbours, each over part of its fracture surface (decision 0055).
// Returns the fragments it set unplaced.
std::vector<int> CheckAssembly(const Prepared& p, const SolveInput& input, const SolveOptions& options,
                               const RigidTransform& base_pose, const std::vector<RigidTransform>& poses,
                               SolveResult& result) {
  const size_t nf = p.fragments.size();
  // Node 0 is the base, node k + 1 fragment k.
  std::vector<int> nodes = {-1};
  for (size_t k = 0; k < nf; ++k) {
    if (result.fragments[k].status == FragmentStatus::kPlaced) nodes.push_back(static_cast<int>(k));
  }
  const auto piece = [&](int node) -> const PreparedFragment& {
    return node < 0 ? p.base : p.fragments[static_cast<size_t>(node)];
  };
  const auto pose = [&](int node) { return node < 0 ? base_pose : poses[static_cast<size_t>(node)]; };
  const double distance = options.contact_distance_gamma * p.gamma;
  const size_t n = nodes.size();
  // touch[a][b]: which of a's fracture samples touch b.
  std::vector<std::vector<std::vector<uint8_t>>> touch(n, std::vector<std::vector<uint8_t>>(n));
  for (size_t a = 0; a < n; ++a) {
    for (size_t b = 0; b < n; ++b) {
      if (a != b)
        touch[a][b] =
            ContactFlagsOn(piece(nodes[a]), pose(nodes[a]), piece(nodes[b]), pose(nodes[b]), distance);
    }
  }
  std::vector<uint8_t> joined(n, 0);
  joined[0] = 1;
  for (size_t a = 1; a < n; ++a) {
    const FragmentInput& in = input.fragments[static_cast<size_t>(nodes[a])];
    if (in.fix_pose || result.fragments[static_cast<size_t>(nodes[a])].from_initial_pose) joined[a] = 1;
  }
  // a's contact with the joined pieces: its own samples touching any of them,
  // or the most of one joined piece's samples touching a.
  const auto contact_with_joined = [&](size_t a) {
    std::vector<uint8_t> any(touch[a][a == 0 ? 1 : 0].size(), 0);
    double reverse = 0.0;
    for (size_t b = 0; b < n; ++b) {
      if (b == a || !joined[b]) continue;
      for (size_t i = 0; i < any.size(); ++i) any[i] |= touch[a][b][i];
      reverse = std::max(reverse, FlagShare(touch[b][a]));
    }
    return std::max(FlagShare(any), reverse);
  };
  for (bool grew = n > 1; grew;) {
    grew = false;
    for (size_t a = 1; a < n; ++a) {
      if (!joined[a] && contact_with_joined(a) >= options.connection_contact_fraction)
        joined[a] = grew = true;
    }
  }
  std::vector<int> removed;
  for (size_t a = 1; a < n; ++a) {
    FragmentSolveResult& r = result.fragments[static_cast<size_t>(nodes[a])];
    r.assembly_contact_fraction = contact_with_joined(a);
    r.connected_to_base = joined[a] != 0;
    if (joined[a] || !options.require_connected) continue;
    removed.push_back(nodes[a]);
    char why[240];
    std::snprintf(
        why, sizeof why,
        "placed by its outer surface alone: with every fragment in place its fracture surfaces touch the "
        "pieces joined to the base over %.2f of their samples (%.2f needed)",
        r.assembly_contact_fraction, options.connection_contact_fraction);
    r.status = FragmentStatus::kUnplaced;
    r.why_unplaced = why;
    r.transform = RigidTransform::Identity();
    spdlog::debug("solve: fragment {} unplaced: {}", r.id, r.why_unplaced);
  }
  return removed;
}

// A fragment refused as ambiguous is tried again once the other pieces are
// in place, so that they can rule one of its two poses out. The new winner
// must then be one of those two poses (within `distance_mm`): a third pose
// winning means the new neighbours changed what fits, not that they settled
// the question (on deformed synthetic templates such third poses were the
// wrong placements: docs/decisions/0055-solve-retry-keeps-the-ambiguous-poses.md).
// With SolveOptions::ambiguity_mating_margin, a third pose whose fracture
// faces clearly meet the pieces in place more than every one of those poses'
// is the neighbours settling the question, and is accepted with
// `settled_note` saying so (decision 0083). `staged`: this try's staged
// test, whose mating target holds the pieces in place now.
// Empty when accepted, else the reason for refusing it.
std::string RetryLeftTheAmbiguousPoses(const OrientedPoints& samples, const RigidTransform& winner,
                                       const std::vector<RigidTransform>& ambiguous, double distance_mm,
                                       const SolveOptions& options, const StagedTestOptions& staged,
                                       std::string& settled_note) {
  if (!options.retry_within_ambiguous_poses || ambiguous.empty()) return {};
  double nearest = std::numeric_limits<double>::infinity();
  for (const RigidTransform& a : ambiguous) nearest = std::min(nearest, MeanPoseDistance(samples, a, winner));
  if (nearest <= distance_mm) return {};
  const double winner_mated = MatedFraction(winner, staged);
  bool settled = winner_mated >= 0;
  char why[320];
  std::string figures;
  if (winner_mated >= 0) {
    std::snprintf(why, sizeof why, " (mated %.2f; the poses it was torn between", winner_mated);
    figures = why;
    for (const RigidTransform& a : ambiguous) {
      const double m = MatedFraction(a, staged);
      settled = settled &&
                ClearlyMore(winner_mated, m, options.ambiguity_mating_margin, options.ambiguity_mating_ratio);
      std::snprintf(why, sizeof why, " %.2f", m);
      figures += why;
    }
    figures += ")";
  }
  if (settled) {
    std::snprintf(
        why, sizeof why,
        "ambiguous at first; tried again after the other fragments, a third pose %.1f mm away met their "
        "fracture faces clearly more",
        nearest);
    settled_note = why + figures;
    return {};
  }
  std::snprintf(
      why, sizeof why,
      "ambiguous, and when tried again after the other fragments a third pose won, %.1f mm from either "
      "of the two that had both fitted",
      nearest);
  return why + figures;
}

// The poses an unplaced fragment was torn between, fractured → reduced: a
// third pose that a retry refused, this try's refused winner and rival, then
// those of earlier tries; one per pose (within `distance_mm`). Empty when it
// was never ambiguous.
std::vector<RigidTransform> CandidateTransforms(const OrientedPoints& samples,
                                                const RigidTransform& base_pose,
                                                const PlacementResult& placement,
                                                const std::vector<RigidTransform>& ambiguous,
                                                bool third_pose_refused, double distance_mm) {
  std::vector<RigidTransform> poses;
  if (third_pose_refused) poses.push_back(placement.pose);
  if (placement.ambiguous) {
    poses.push_back(placement.outcome.pose);
    poses.push_back(placement.rival_pose);
  }
  poses.insert(poses.end(), ambiguous.begin(), ambiguous.end());
  const RigidTransform to_fractured = base_pose.Inverse();
  std::vector<RigidTransform> kept, out;
  for (const RigidTransform& pose : poses) {
    const bool seen = std::any_of(kept.begin(), kept.end(), [&](const RigidTransform& k) {
      return MeanPoseDistance(samples, k, pose) <= distance_mm;
    });
    if (seen) continue;
    kept.push_back(pose);
    out.push_back(to_fractured * pose);
  }
  return out;
}

}  // namespace

Result<SolveResult> Solve(const SolveInput& input, const SolveOptions& options, const Progress& progress) {
  const auto start = Clock::now();
  SolveResult result;
  FRACRECON_ASSIGN_OR_RETURN(Prepared p, Prepare(input, options, true, result.timings, progress.Sub(0.0, 0.3)));
  const double g = p.gamma;
  const SurfaceModel& tm = p.template_model;

  PlacementOptions po;
  po.match = {.matches_per_point = options.matches_per_point,
              .min_overlap_bins = options.min_overlap_bins,
              .max_curvature_difference_per_mm =
                  options.curvature_pair_tolerance_fraction * (tm.bins.high_per_mm - tm.bins.low_per_mm)};
  if (!(po.match.max_curvature_difference_per_mm > 0)) po.match.max_curvature_difference_per_mm = 1e300;
  po.lambda_scale = options.lambda_scale;
  po.consistency = {.distance_mm = options.consistency_distance_gamma * g,
                    .split_fraction = options.candidate_split_fraction,
                    .min_support_fraction = options.min_support_fraction};
  po.hypotheses = {.consistency_distance_mm = options.consistency_distance_gamma * g,
                   .max_group_size = options.max_group_size,
                   .max_hypotheses = options.max_hypotheses,
                   .duplicate_distance_mm = g};
  po.staged.thresholds_mm = {options.stage_thresholds_gamma[0] * g, options.stage_thresholds_gamma[1] * g,
                             options.stage_thresholds_gamma[2] * g};
  po.staged.min_inlier_fraction = options.min_inlier_fraction;
  po.staged.max_occupied_fraction = options.max_occupied_fraction;
  po.staged.batch_size = options.hypothesis_batch_size;
  po.staged.ambiguity_distance_mm = options.ambiguity_distance_gamma * g;
  po.staged.ambiguity_error_ratio = options.ambiguity_error_ratio;
  po.staged.ambiguity_extra_batches = options.ambiguity_extra_batches;
  po.staged.test_every_far_pose = options.test_every_far_pose;
  po.staged.ambiguity_contact_margin = options.ambiguity_contact_margin;
  po.staged.ambiguity_contact_ratio = options.ambiguity_contact_ratio;
  po.staged.ambiguity_mating_margin = options.ambiguity_mating_margin;
  po.staged.ambiguity_mating_ratio = options.ambiguity_mating_ratio;
  po.staged.symmetry_probe = options.symmetry_probe;
  po.staged.weakest_mode_probes = options.weakest_mode_probes;
  po.staged.validation_options = MakeValidationOptions(options, g);

  // Template on the base.
  auto t0 = Clock::now();
  TemplateAlignmentOptions ta;
  ta.coarse = options.template_coarse;
  if (input.template_pose) ta.given_pose = input.template_pose->Inverse();
  ta.keep_given_pose = input.fix_template_pose;
  ta.placement = po;
  ta.placement.staged.thresholds_mm = {options.template_stage_thresholds_gamma[0] * g,
                                       options.template_stage_thresholds_gamma[1] * g,
                                       options.template_stage_thresholds_gamma[2] * g};
  ta.placement.staged.min_inlier_fraction = options.template_min_inlier_fraction;
  // The template's coarse candidates are compared by their fit anyway (and
  // the principal-axes fallback competes with them), so no ambiguity refusal.
  ta.placement.staged.ambiguity_distance_mm = 0.0;
  ta.placement.staged.symmetry_probe = false;
  ta.placement.staged.validation = nullptr;
  ta.refine = {.max_iterations = 60, .max_correspondence_distance_mm = options.template_icp_distance_gamma * g};
  ta.residual_gate_mm = options.template_icp_distance_gamma * g;
  ta.fracture_points = &p.base.fracture_samples.points;
  ta.distal_length_mm = options.template_distal_length_mm;
  ta.ambiguity_distance_mm = options.template_ambiguity_distance_mm;
  ta.ambiguity_ratio = options.template_ambiguity_ratio;
  if (input.mirror_intact) ta.max_rotation_deg = options.template_max_rotation_deg;
  if (p.template_fibula.size() > 0) {
    ta.fibula_points = &p.fibula_beside_base;
    ta.template_fibula = &p.template_fibula;
    ta.fibula_max_residual_mm = options.fibula_max_residual_gamma * g;
    ta.fibula_base_ratio = options.fibula_base_ratio;
  }
  FRACRECON_ASSIGN_OR_RETURN(const TemplateAlignment alignment,
                             AlignTemplateToBase(tm, p.base.model, ta, progress.Sub(0.3, 0.4)));
  const RigidTransform base_pose = alignment.base_to_template;
  FillTemplate(p, base_pose, result.template_result);
  TemplateSolveResult& tr = result.template_result;
  tr.coarse_method = alignment.coarse_method;
  tr.passed_staged_test = alignment.passed_staged_test;
  tr.residual_mean_mm = alignment.residual.mean_abs_distance_mm;
  tr.residual_rms_mm = alignment.residual.rms_distance_mm;
  tr.residual_inlier_fraction = alignment.residual.inlier_fraction;
  tr.residual_point_mean_mm = alignment.residual_point_mean_mm;
  const IcpResult& final_icp = alignment.distal_fit ? alignment.distal_refine : alignment.refine;
  tr.icp_iterations = final_icp.iterations;
  tr.icp_stop_reason = std::string(IcpStopReasonName(final_icp.stop_reason));
  tr.distal_fit = alignment.distal_fit;
  tr.distal_points = alignment.distal_points;
  tr.distal_note = alignment.distal_note;
  tr.distal_residual_mean_mm = alignment.distal_residual.mean_abs_distance_mm;
  tr.whole_base_residual_mean_mm = alignment.whole_base_residual.mean_abs_distance_mm;
  tr.candidates = alignment.candidates;
  tr.ambiguity_note = alignment.ambiguity_note;
  tr.rotation_deg = alignment.rotation_deg;
  tr.candidates_beyond_prior = alignment.candidates_beyond_prior;
  tr.prior_note = alignment.prior_note;
  tr.fibula_fit = alignment.fibula_fit;
  tr.fibula_points = alignment.fibula_points;
  tr.fibula_residual_mm = alignment.fibula_residual.mean_abs_distance_mm;
  tr.fibula_shift_mm = alignment.fibula_shift_mm;
  tr.fibula_note = alignment.fibula_note;
  if (!tr.fibula_note.empty()) spdlog::warn("solve: template pose: {}", tr.fibula_note);
  if (!tr.prior_note.empty()) spdlog::warn("solve: template pose: {}", tr.prior_note);
  if (!tr.ambiguity_note.empty()) spdlog::warn("solve: template pose ambiguous: {}", tr.ambiguity_note);
  // Residual-scaled thresholds: a contralateral template that fits the base
  // near the fracture only to r mm cannot be asked to fit a fragment to γ.
  const double t3 = options.stage_thresholds_gamma[2] * g;
  tr.threshold_scale = t3 > 0 && tr.ambiguity_note.empty()
                           ? std::clamp(options.residual_threshold_scale * tr.distal_residual_mean_mm / t3,
                                        1.0, std::max(1.0, options.max_threshold_scale))
                           : 1.0;
  for (size_t s = 0; s < 3; ++s) po.staged.thresholds_mm[s] *= tr.threshold_scale;
  po.staged.validation_options.slide_gate_mm = 2.0 * po.staged.thresholds_mm[2];
  tr.stage_thresholds_mm = po.staged.thresholds_mm;
  result.timings.push_back({"template_alignment", Since(t0)});
  spdlog::debug(
      "solve: template on base by {}: residual {:.3f} mm, distal {:.3f} mm ({} samples{}{}), γ {:.3f} mm, "
      "thresholds ×{:.2f}",
      tr.coarse_method, tr.residual_mean_mm, tr.distal_residual_mean_mm, tr.distal_points,
      tr.distal_fit ? "" : ", not kept: ", tr.distal_note, g, tr.threshold_scale);

  result.base.id = input.base.id;
  result.base.status = FragmentStatus::kBase;

  // Occupancy starts with the base's outer surface.
  t0 = Clock::now();
  std::vector<uint8_t> occupied, claimed;
  const IcpTarget full_target(tm.dense.points, tm.dense.normals);
  const auto occupy = [&](const Vertices& placed) {
    MarkOccupied(tm.dense.points, placed, options.occupancy_radius_gamma * g, occupied);
    MarkOccupied(tm.dense.points, placed, options.claimed_radius_gamma * g, claimed);
  };
  occupy(TransformPoints(p.base.model.dense, base_pose).points);
  const size_t nf = input.fragments.size();
  result.fragments.resize(nf);
  std::vector<RigidTransform> poses(nf);
  result.placement_order.resize(nf);
  std::iota(result.placement_order.begin(), result.placement_order.end(), 0);
  std::stable_sort(result.placement_order.begin(), result.placement_order.end(),
                   [&](int a, int b) { return p.fragments[static_cast<size_t>(a)].size > p.fragments[static_cast<size_t>(b)].size; });
  // The pieces in place, as solids for the pose validation.
  std::vector<SolidNeighbour> neighbours = {{.points = &p.base.body,
                                             .tree = &p.base.body_tree,
                                             .pose = base_pose,
                                             .fracture = &p.base.fracture_samples}};
  int rank = 0;
  // Per fragment, the poses that made it ambiguous in an earlier try (the
  // refused winner and its rival).
  std::vector<std::vector<RigidTransform>> ambiguous_poses(nf);
  // One fragment's search against the template as it is now (occupancy and
  // neighbours of the pieces placed so far); true when it was refused as
  // ambiguous, so that it can be tried again once the others are in place.
  const auto place = [&](const int k, const int attempt) -> Result<bool> {
    const auto tk = Clock::now();
    const FragmentInput& in = input.fragments[static_cast<size_t>(k)];
    const PreparedFragment& f = p.fragments[static_cast<size_t>(k)];
    FragmentSolveResult& r = result.fragments[static_cast<size_t>(k)];
    r.id = in.id;
    r.status = FragmentStatus::kUnplaced;
    r.descriptor_points = f.model.descriptor_points.size();
    if (!f.usable) {
      r.why_unplaced = f.why;
      return false;
    }
    // Only a template that stays ambiguous with the fibula pinning its roll is
    // refused: without the fibula the distal-base test also flags right
    // templates (decision 0057), so there it is a warning only.
    if (options.refuse_on_ambiguous_template && !tr.ambiguity_note.empty() && tr.fibula_fit && !in.fix_pose) {
      r.why_unplaced = "template pose ambiguous: " + tr.ambiguity_note;
      return false;
    }
    const PoseValidationInput validation{.body = &f.body_samples, .fracture = &f.fracture_samples, .neighbours = neighbours};
    if (in.fix_pose) {
      poses[static_cast<size_t>(k)] = base_pose * *in.initial_pose;
      r.status = FragmentStatus::kPlaced;
      r.fixed = true;
      // Reported, not enforced: a person put it there.
      NoteValidation(ValidatePose(poses[static_cast<size_t>(k)], validation, f.model.samples, full_target,
                                  po.staged.validation_options),
                     r);
    } else {
      // Template descriptor points that are still free.
      std::vector<uint8_t> active(static_cast<size_t>(tm.descriptor_points.size()), 1);
      for (size_t i = 0; i < active.size(); ++i) {
        const int dense = tm.sample_indices[static_cast<size_t>(tm.descriptor_indices[i])];
        active[i] = occupied[static_cast<size_t>(dense)] == 0 ? 1 : 0;
      }
      std::vector<RigidTransform> given;
      if (in.initial_pose) given.push_back(base_pose * *in.initial_pose);
      const double span = 0.55 / static_cast<double>(std::max<size_t>(1, nf));
      const Progress sub = attempt == 0 ? progress.Sub(0.4 + span * rank, 0.4 + span * (rank + 1)) : Progress{};
      PlacementOptions pk = po;
      if (options.pose_validation) pk.staged.validation = &validation;
      const IcpTarget mating = options.fracture_mating_weight > 0 ? MatingTarget(neighbours) : IcpTarget();
      if (options.fracture_mating_weight > 0) {
        pk.staged.mating_source = &f.fracture_samples;
        pk.staged.mating_target = &mating;
        pk.staged.mating_weight = options.fracture_mating_weight;
        pk.staged.mating_distance_mm = options.mating_distance_gamma * g;
        pk.staged.mating_allowance_mm = options.mating_allowance_gamma * g;
      }
      FRACRECON_ASSIGN_OR_RETURN(const PlacementResult pr, PlaceFragment(tm, active, full_target, &claimed, f.model, given, pk, sub));
      r.initial_correspondences = pr.initial_correspondences;
      r.candidate_correspondences = pr.candidate_correspondences;
      r.hypotheses = pr.hypotheses;
      r.hypotheses_tested = pr.tested;
      r.rejected_at_stage = pr.rejected_at_stage;
      r.stage_errors_mm = pr.outcome.stage_errors_mm;
      r.icp_iterations = pr.outcome.iterations;
      r.icp_stop_reason = std::string(IcpStopReasonName(pr.outcome.icp.stop_reason));
      r.rejected_by_validation = pr.rejected_by_validation;
      r.rejected_by_check = pr.rejected_by_check;
      r.matching_seconds = pr.matching_s;
      r.filtering_seconds = pr.filtering_s;
      r.hypotheses_seconds = pr.grouping_s;
      r.testing_seconds = pr.testing_s;
      if (pr.outcome.validation.checked) {
        NoteValidation(pr.outcome.validation, r);
      } else if (pr.placed) {
        // Validation off: the figures of the placed pose, for the record.
        NoteValidation(ValidatePose(pr.pose, validation, f.model.samples, full_target, po.staged.validation_options), r);
      }
      if (!pr.dismissed_rival_note.empty()) r.validation_note += "; " + pr.dismissed_rival_note;
      r.passing_poses = pr.passing;
      for (PassingPose& q : r.passing_poses) q.pose = base_pose.Inverse() * q.pose;
      // A manual initial pose that wins is a person's choice, not a third pose.
      std::string settled_note;
      const std::string refused =
          pr.placed && !pr.winner_was_given_pose
              ? RetryLeftTheAmbiguousPoses(f.model.samples, pr.pose, ambiguous_poses[static_cast<size_t>(k)],
                                           po.staged.ambiguity_distance_mm, options, pk.staged, settled_note)
              : std::string();
      if (pr.ambiguous) {
        ambiguous_poses[static_cast<size_t>(k)].push_back(pr.outcome.pose);
        ambiguous_poses[static_cast<size_t>(k)].push_back(pr.rival_pose);
      }
      if (!pr.placed || !refused.empty()) {
        r.why_unplaced = refused.empty() ? pr.why : refused;
        r.candidate_transforms =
            CandidateTransforms(f.model.samples, base_pose, pr, ambiguous_poses[static_cast<size_t>(k)],
                                !refused.empty(), po.staged.ambiguity_distance_mm);
        if (attempt == 1) r.why_unplaced += " (also when tried again after the other fragments)";
        if (attempt == 2) r.why_unplaced += " (also when tried again without the pieces the assembly check removed)";
        r.seconds += Since(tk);
        spdlog::debug("solve: fragment {} unplaced: {}", in.id, r.why_unplaced);
        return pr.ambiguous;
      }
      if (!settled_note.empty()) r.validation_note += "; " + settled_note;
      r.status = FragmentStatus::kPlaced;
      r.why_unplaced.clear();  // a reason from an earlier try
      r.candidate_transforms.clear();
      r.from_initial_pose = pr.winner_was_given_pose;
      poses[static_cast<size_t>(k)] = pr.pose;
    }
    r.placement_rank = rank++;
    occupy(TransformPoints(f.model.dense, poses[static_cast<size_t>(k)]).points);
    neighbours.push_back({.points = &f.body,
                          .tree = &f.body_tree,
                          .pose = poses[static_cast<size_t>(k)],
                          .fracture = &f.fracture_samples});
    r.seconds += Since(tk);
    return false;
  };
  std::vector<int> deferred;
  for (const int k : result.placement_order) {
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("solve"));
    FRACRECON_ASSIGN_OR_RETURN(const bool ambiguous, place(k, 0));
    if (ambiguous) deferred.push_back(k);
  }
  // A fragment refused as ambiguous gets one more search once every other
  // fragment has had its turn: the pieces placed since then occupy template
  // surface and are solids to stay out of, which can rule its rival pose out
  // (the paper's occupied regions, applied in a second pass). Still refused
  // when the rival survives.
  if (options.retry_ambiguous && rank > 0) {
    for (const int k : deferred) {
      FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("solve"));
      FRACRECON_RETURN_IF_ERROR(place(k, 1));
    }
  }
  result.timings.push_back({"placement", Since(t0)});
  t0 = Clock::now();
  const std::vector<int> removed = CheckAssembly(p, input, options, base_pose, poses, result);
  if (!removed.empty()) {
    // The pieces it removed may have kept others out (by overlap, or by
    // occupying their template surface): the fragments left unplaced are
    // searched once more among the pieces that stay, those it removed last,
    // and the assembly is checked again (its verdict then stands).
    std::fill(occupied.begin(), occupied.end(), uint8_t{0});
    std::fill(claimed.begin(), claimed.end(), uint8_t{0});
    neighbours.resize(1);
    occupy(TransformPoints(p.base.model.dense, base_pose).points);
    for (const int k : result.placement_order) {
      const size_t i = static_cast<size_t>(k);
      if (result.fragments[i].status != FragmentStatus::kPlaced) continue;
      occupy(TransformPoints(p.fragments[i].model.dense, poses[i]).points);
      neighbours.push_back({.points = &p.fragments[i].body,
                            .tree = &p.fragments[i].body_tree,
                            .pose = poses[i],
                            .fracture = &p.fragments[i].fracture_samples});
    }
    const auto was_removed = [&](int k) { return std::find(removed.begin(), removed.end(), k) != removed.end(); };
    for (const bool removed_pass : {false, true}) {
      for (const int k : result.placement_order) {
        const FragmentSolveResult& r = result.fragments[static_cast<size_t>(k)];
        if (r.status == FragmentStatus::kPlaced || !p.fragments[static_cast<size_t>(k)].usable ||
            was_removed(k) != removed_pass) {
          continue;
        }
        FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("solve"));
        FRACRECON_RETURN_IF_ERROR(place(k, 2));
      }
    }
    CheckAssembly(p, input, options, base_pose, poses, result);
  }
  result.timings.push_back({"assembly_check", Since(t0)});
  FRACRECON_RETURN_IF_ERROR(Finish(p, input, options, base_pose, poses, result, progress.Sub(0.95, 1.0)));
  result.total_seconds = Since(start);
  progress.Report(1.0, "solve done");
  return result;
}

Result<SolveResult> SolveGlobalOnly(const SolveInput& input, const SolveResult& previous, const SolveOptions& options,
                                    const Progress& progress) {
  const auto start = Clock::now();
  if (previous.fragments.size() != input.fragments.size()) {
    return MakeError(ErrorCode::kInconsistent, "solve (global only): previous result has " +
                                                   std::to_string(previous.fragments.size()) + " fragments, input " +
                                                   std::to_string(input.fragments.size()));
  }
  SolveResult result = previous;
  result.timings.clear();
  FRACRECON_ASSIGN_OR_RETURN(Prepared p, Prepare(input, options, false, result.timings, progress.Sub(0.0, 0.3)));
  const RigidTransform base_pose = previous.template_result.mirrored_to_fractured.Inverse();
  std::vector<RigidTransform> poses(input.fragments.size());
  for (size_t k = 0; k < input.fragments.size(); ++k) {
    FragmentSolveResult& r = result.fragments[k];
    if (input.fragments[k].fix_pose) {
      r.status = FragmentStatus::kPlaced;
      r.fixed = true;
      r.why_unplaced.clear();
      poses[k] = base_pose * *input.fragments[k].initial_pose;
    } else {
      poses[k] = base_pose * r.transform;
    }
    if (r.status == FragmentStatus::kPlaced && !p.fragments[k].usable) {
      r.status = FragmentStatus::kUnplaced;
      r.why_unplaced = p.fragments[k].why;
    }
  }
  FRACRECON_RETURN_IF_ERROR(Finish(p, input, options, base_pose, poses, result, progress.Sub(0.3, 1.0)));
  result.total_seconds = Since(start);
  return result;
}

}  // namespace fracrecon::solve
