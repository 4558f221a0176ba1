// Placing one fragment on the free template: spin-image matching (L_initial),
// geometric-consistency filtering (L_candidate), grouping into hypotheses, and
// the staged ICP test — the paper's per-fragment step.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/solve/descriptor_model.h"
#include "engine/solve/geometric_consistency.h"
#include "engine/solve/hypothesis.h"
#include "engine/solve/icp.h"
#include "engine/solve/matching.h"

namespace fracrecon::solve {

struct PlacementOptions {
  MatchOptions match;                // lambda is set per fragment from lambda_scale
  double lambda_scale = 0.5;         // λ = this × mean non-empty bins (the paper: half)
  ConsistencyOptions consistency;
  HypothesisOptions hypotheses;
  StagedTestOptions staged;
};

struct PlacementResult {
  bool placed = false;
  RigidTransform pose;  // fragment frame → template frame
  std::string why;      // when not placed
  bool ambiguous = false;  // not placed because a rival pose fits about as well (HypothesisSearch::ambiguous)
  RigidTransform rival_pose;  // when ambiguous: the rival's pose (`outcome.pose` is the refused winner's)
  std::string
      dismissed_rival_note;  // a far passing pose set aside by its fracture contact (HypothesisSearch)
  std::vector<PassingPose>
      passing;  // every passing pose the descriptor search met (HypothesisSearch::passing)
  double lambda = 0.0;
  int initial_correspondences = 0;    // |L_initial|
  int candidate_correspondences = 0;  // |L_candidate|
  int hypotheses = 0;                 // tested poses available (given poses + groups)
  int tested = 0;
  int winner = -1;                    // index among the tested poses (given poses first)
  bool winner_was_given_pose = false;
  HypothesisOutcome outcome;
  std::array<int, 4> rejected_at_stage = {0, 0, 0, 0};
  int rejected_by_validation = 0;            // passed the staged test, refused by the pose validation
  std::array<int, 3> rejected_by_check = {0, 0, 0};  // overlap, outside, slide
  double matching_s = 0, filtering_s = 0, grouping_s = 0, testing_s = 0;
};

// `template_active` marks the template's descriptor points that are free
// (empty: all); `target` is the whole dense template and `occupied` (#target,
// or null) its points already taken.
// `given_poses` (manual initial poses) are tested before any hypothesis; one
// that passes is placed without a descriptor search or an ambiguity check.
Result<PlacementResult> PlaceFragment(const SurfaceModel& template_model, const std::vector<uint8_t>& template_active,
                                      const IcpTarget& target, const std::vector<uint8_t>* occupied,
                                      const SurfaceModel& fragment,
                                      const std::vector<RigidTransform>& given_poses,
                                      const PlacementOptions& options, const Progress& progress = {});

}  // namespace fracrecon::solve
