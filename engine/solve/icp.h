// Point-to-plane ICP of a source point set onto a fixed target (points with
// normals), with a rejection chain (distance gate, normal-angle gate, trimming)
// and a stop reason.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "engine/core/rigid_transform.h"
#include "engine/solve/kd_tree.h"
#include "engine/solve/surface_points.h"

namespace fracrecon::solve {

// A target for ICP: points, their unit normals and a k-d tree over the points.
struct IcpTarget {
  Vertices points;   // #T by 3
  Vertices normals;  // #T by 3 unit normals
  KdTree tree;       // over points

  IcpTarget() = default;
  IcpTarget(const Vertices& p, const Vertices& n) : points(p), normals(n), tree(p) {}
  int size() const { return static_cast<int>(points.rows()); }
};

struct IcpOptions {
  int max_iterations = 40;  // [1, inf)
  // Correspondences farther apart than this are rejected (mm). (0, inf)
  double max_correspondence_distance_mm = 5.0;
  // Correspondences whose normals (source rotated) differ more than this are
  // rejected. (0, 180]
  double max_normal_angle_deg = 60.0;
  // After the gates, this fraction of the worst (largest |point-to-plane|)
  // correspondences is dropped. [0, 0.9]
  double trim_fraction = 0.1;
  // Converged when one update moves no source point more than this (mm). (0, inf)
  double convergence_mm = 1e-4;
  // Fewer accepted correspondences than this stops with kTooFewCorrespondences. [6, inf)
  int min_correspondences = 12;
  // Optional, #target entries: target points marked non-zero (occupied by
  // placed fragments) are rejected as partners — the source point is ignored,
  // not pulled to the nearest free point. Not owned; may be null.
  const std::vector<uint8_t>* excluded_targets = nullptr;
};

enum class IcpStopReason {
  kConverged,               // the last update moved nothing more than convergence_mm
  kMaxIterations,           // max_iterations reached while still moving
  kTooFewCorrespondences,   // the gates left fewer than min_correspondences pairs
  kDegenerate,              // the normal equations were singular (e.g. a plane slides)
};
std::string_view IcpStopReasonName(IcpStopReason reason);

// How well a source set sits on a target, at one pose.
struct AlignmentStats {
  double mean_abs_distance_mm = 0.0;  // mean |point-to-plane| over the inliers on non-excluded targets
  double rms_distance_mm = 0.0;       // RMS point-to-plane over the same
  int inliers = 0;                    // source points with a target point within the gate (excluded or not)
  double inlier_fraction = 0.0;       // inliers / source points
  int excluded = 0;                   // inliers whose nearest target point is excluded
  double excluded_fraction = 0.0;     // excluded / source points
};

struct IcpResult {
  RigidTransform transform;  // source → target
  int iterations = 0;
  IcpStopReason stop_reason = IcpStopReason::kMaxIterations;
  AlignmentStats stats;      // at the final pose, gate = max_correspondence_distance_mm
};

// Mean point-to-plane distance of `source` moved by `pose` to the nearest
// target points within `max_distance_mm` (no normal gate, no trimming).
AlignmentStats EvaluateAlignment(const OrientedPoints& source, const IcpTarget& target,
                                 const RigidTransform& pose, double max_distance_mm,
                                 const std::vector<uint8_t>* excluded_targets = nullptr);

// Refines `initial` (source → target). Deterministic; single-threaded so that
// many hypotheses can run in parallel.
IcpResult PointToPlaneIcp(const OrientedPoints& source, const IcpTarget& target,
                          const RigidTransform& initial, const IcpOptions& options = {});

// One source set and the target its points may pair with. Several terms share
// one rigid transform: the template is fitted on the base fragment and the
// fibula at once, each surface to its own counterpart, so that a point of one
// bone never pairs with the other bone's surface across the narrow gap
// between them. `excluded_targets` as IcpOptions' (null = none; not owned).
struct IcpTerm {
  const OrientedPoints* source = nullptr;
  const IcpTarget* target = nullptr;
  const std::vector<uint8_t>* excluded_targets = nullptr;
  // Weight of each of its pairs in the normal equations (the others' 1). (0, inf)
  double weight = 1.0;
  // Its own correspondence gate when tighter than the options' (mm); 0 = the options'.
  double max_distance_mm = 0.0;
  // A pair whose point lies in front of its target's surface (negative
  // point-to-plane residual, the target's normals pointing into the partner)
  // by at most this is not pulled; one farther off is pulled by the excess
  // only. Two fracture faces of one break are apart by the lucent line and
  // both faces' segmentation error at the truth. 0 = none. [0, inf)
  double separation_allowance_mm = 0.0;
  // Whether its pairs count in IcpResult::stats. A term that only steers the
  // fit (fracture mating, StagedTestOptions::mating_target) leaves the
  // figures the staged test judges to the template term.
  bool in_stats = true;
};

// IcpTerm::separation_allowance_mm on a point-to-plane residual `r`: false
// when the pair lies in front of its target by no more than the allowance
// (not pulled); otherwise true, with a separation reduced to its excess.
inline bool ApplySeparationAllowance(double allowance_mm, double& r) {
  if (allowance_mm <= 0 || r >= 0) return true;
  if (r >= -allowance_mm) return false;
  r += allowance_mm;
  return true;
}

// The same ICP over several terms (options.excluded_targets is not used; each
// term carries its own). Trimming runs over all pairs together. The result's
// stats are those of the terms with in_stats together: inliers and excluded
// summed, distances averaged over every used pair, fractions of their source
// points.
IcpResult PointToPlaneIcp(const std::vector<IcpTerm>& terms, const RigidTransform& initial,
                          const IcpOptions& options = {});

}  // namespace fracrecon::solve
