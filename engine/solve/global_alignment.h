// Global alignment (the paper's last step): all placed fragments refined
// together against the template. Each template point is matched to at most one
// fragment point over all fragments (the closest), so two fragments cannot both
// claim one region, and a fragment point that lies inside another fragment is
// pushed out by a penalty term (fragment–fragment overlap). Jacobi updates:
// every fragment is solved from the same previous poses, so the result does not
// depend on the order or on threads.
#pragma once

#include <string>
#include <vector>

#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/solve/icp.h"
#include "engine/solve/surface_points.h"

namespace fracrecon::solve {

struct GlobalFragment {
  OrientedPoints outer;   // outer-surface samples, fragment's own (fractured) frame
  OrientedPoints solid;   // all mesh vertices with outward normals, same frame (for overlap)
  RigidTransform pose;    // fractured frame → template frame (start)
  bool fixed = false;     // kept where it is (the base, a fixed manual pose); still claims template points
  OrientedPoints fracture;  // fracture-surface samples, same frame (for mating; may be empty)
};

struct GlobalAlignmentOptions {
  int max_iterations = 30;                     // [0, inf)
  double max_correspondence_distance_mm = 2.0; // the paper: 2γ; (0, inf)
  double max_normal_angle_deg = 60.0;
  double trim_fraction = 0.1;                  // [0, 0.9]
  double overlap_weight = 1.0;                 // penalty weight per penetrating point (template pairs weigh 1); [0, inf)
  double overlap_tolerance_mm = 0.1;           // shallower penetration is not penalised
  double overlap_search_mm = 2.0;              // only points this close to another fragment's vertices
  // ...and within this distance of the nearest vertex's normal line, so that a
  // point just beyond the other fragment's border (on a curved surface, below
  // its border vertex's tangent plane) is not taken for a penetration.
  double overlap_lateral_mm = 1.0;
  double convergence_mm = 1e-3;                // stop when no point moves more than this
  // Fracture mating (StagedTestOptions::mating_target, decision 0082): each
  // fracture sample is also pulled onto the nearest facing fracture sample of
  // another piece within mating_distance_mm (normals opposed within
  // max_normal_angle_deg), each pair weighing mating_weight. 0 = off. [0, inf)
  double mating_weight = 0.0;
  double mating_distance_mm = 2.0;
  double mating_allowance_mm = 0.0;  // IcpTerm::separation_allowance_mm; [0, inf)
};

struct GlobalAlignmentResult {
  std::vector<RigidTransform> poses;            // per fragment, fractured → template frame
  int iterations = 0;
  std::string stop_reason;                      // converged / max_iterations / nothing_to_move
  std::vector<double> fragment_error_mm;        // mean |point-to-plane| of each fragment's outer samples (gate)
  double global_error_mm = 0.0;                 // the same over all fragments' samples together
  int penetrating_points_before = 0;            // outer samples deeper than tolerance inside another fragment
  int penetrating_points_after = 0;
};

Result<GlobalAlignmentResult> GlobalAlignment(const IcpTarget& target, const std::vector<GlobalFragment>& fragments,
                                              const GlobalAlignmentOptions& options, const Progress& progress = {});

}  // namespace fracrecon::solve
