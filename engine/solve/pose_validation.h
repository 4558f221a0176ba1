// Pose validation: a pose whose outer surface fits the template can still be
// impossible or undetermined. Checked on every hypothesis that passes the
// staged ICP test (see docs/decisions/0011-solve-pose-validation.md):
//  - overlap: the fragment's body (its whole surface, fracture faces
//    included) must not lie inside the base or an already placed fragment
//    deeper than a contact tolerance — two pieces of one bone never share
//    volume;
//  - outside: its fracture surfaces must lie inside the template, not beyond
//    its periosteal surface;
//  - slide: the point-to-plane fit must pin the pose — the displacement along
//    the weakest direction of the normal matrix that raises the residual by
//    its own RMS must stay small (on a near-cylindrical shaft a patch spins
//    and slides with no change of fit).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "engine/core/rigid_transform.h"
#include "engine/solve/icp.h"
#include "engine/solve/kd_tree.h"
#include "engine/solve/surface_points.h"

namespace fracrecon::solve {

// A placed piece, as a solid to stay out of.
struct SolidNeighbour {
  const OrientedPoints* points =
      nullptr;                   // surface points with outward normals, the piece's own frame; not owned
  const KdTree* tree = nullptr;  // over points->points; not owned
  RigidTransform pose;           // piece frame → template frame
  // Its fracture-surface samples, the piece's own frame (for fracture mating,
  // StagedTestOptions::mating_target); null = none. Not owned.
  const OrientedPoints* fracture = nullptr;
};

struct PoseValidationInput {
  const OrientedPoints* body = nullptr;      // fragment surface samples, all faces, fragment frame; not owned
  const OrientedPoints* fracture = nullptr;  // the non-outer ones (may be empty or null); not owned
  std::vector<SolidNeighbour> neighbours;    // base and placed fragments
};

struct PoseValidationOptions {
  // Overlap: a body point counts as inside a neighbour when it lies behind the
  // nearest neighbour point's tangent plane by more than contact_tolerance_mm
  // (touching fracture faces), by at most max_depth_mm (so that an open
  // surface does not claim everything behind it), and within 45° of that
  // point's inward normal. (0, inf)
  double contact_tolerance_mm = 1.0;
  double max_depth_mm = 10.0;
  double max_overlap_fraction = 0.05;  // of the body points; [0, 1]
  // Outside: fracture points farther than this beyond the template surface. (0, inf)
  double outside_tolerance_mm = 2.0;
  double max_outside_fraction = 0.25;  // of the fracture points; [0, 1]
  // Slide: noise floor for the residual RMS (a perfect fit still has voxel
  // and template noise), and the largest weakest-direction slide accepted.
  // max_slide_mm <= 0 disables the slide check.
  double slide_noise_floor_mm = 0.25;
  double max_slide_mm = 0.0;
  double slide_gate_mm = 2.0;  // correspondences for the normal matrix: nearest template point within this
  // Contact: a fracture point touches a placed piece when that piece's surface
  // is within this distance (the lucent gap, both faces' roughness and the
  // segmentation's error). A figure, not a check: see CheckRivals. (0, inf)
  double contact_distance_mm = 3.0;
};

struct PoseValidation {
  bool checked = false;
  bool passed = true;
  double overlap_fraction = 0.0;  // of body points inside a placed neighbour
  double outside_fraction = 0.0;  // of fracture points beyond the template surface
  double slide_mm = 0.0;          // weakest-direction displacement that raises the residual by its RMS
  double contact_fraction = 0.0;  // of fracture points touching a placed neighbour (puzzle fit)
  std::string failed;             // "overlap", "outside", "slide" (first failed check), empty when passed
};

// Per `fracture` point (fragment frame, moved by `pose`): 1 when a
// neighbour's surface lies within distance_mm, else 0.
std::vector<uint8_t> ContactFlags(const RigidTransform& pose, const OrientedPoints& fracture,
                                  const std::vector<SolidNeighbour>& neighbours, double distance_mm);
// The share of set flags (0 for none): ContactFlags as a fraction.
double FlagShare(const std::vector<uint8_t>& flags);
// The share of those points (PoseValidation::contact_fraction).
double ContactFraction(const RigidTransform& pose, const OrientedPoints& fracture,
                       const std::vector<SolidNeighbour>& neighbours, double distance_mm);

// Figures and verdict for `pose` (fragment frame → template frame).
// `outer_samples` (fragment frame) against `target` give the slide figure.
PoseValidation ValidatePose(const RigidTransform& pose, const PoseValidationInput& input,
                            const OrientedPoints& outer_samples, const IcpTarget& target,
                            const PoseValidationOptions& options);

// The least constrained rigid motion of a point-to-plane fit: the
// eigenvector of the smallest eigenvalue of the normal matrix, rotations
// about `center` scaled by `radius` (RMS distance to it) so that a unit
// step moves the points by about 1 mm.
struct WeakestMode {
  bool valid = false;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;
  Eigen::Matrix<double, 6, 1> direction =
      Eigen::Matrix<double, 6, 1>::Zero();  // (rotation × radius, translation), unit
  double slide_mm = 0.0;                    // see PoseValidation::slide_mm
};
WeakestMode WeakestFitMode(const OrientedPoints& source, const IcpTarget& target, const RigidTransform& pose,
                           double gate_mm, double noise_floor_mm,
                           const std::vector<uint8_t>* excluded = nullptr);
// The motion `step_mm` along a mode (applied after the pose: Step * pose).
RigidTransform StepAlong(const WeakestMode& mode, double step_mm);

// The weakest-direction slide of `source` at `pose` on `target` (see
// PoseValidation::slide_mm): correspondences within gate_mm, rotations scaled
// by the RMS radius so that a unit step moves points by about 1 mm.
// Infinity when the normal matrix is singular or there are under 6 pairs.
double WeakestSlideMm(const OrientedPoints& source, const IcpTarget& target, const RigidTransform& pose,
                      double gate_mm, double noise_floor_mm, const std::vector<uint8_t>* excluded = nullptr);

}  // namespace fracrecon::solve
