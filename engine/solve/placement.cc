#include "engine/solve/placement.h"

#include <chrono>

namespace fracrecon::solve {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

Result<PlacementResult> PlaceFragment(const SurfaceModel& template_model, const std::vector<uint8_t>& template_active,
                                      const IcpTarget& target, const std::vector<uint8_t>* occupied,
                                      const SurfaceModel& fragment,
                                      const std::vector<RigidTransform>& given_poses,
                                      const PlacementOptions& options, const Progress& progress) {
  PlacementResult out;
  auto t0 = std::chrono::steady_clock::now();
  MatchOptions match = options.match;
  out.lambda = match.lambda = SimilarityLambda(fragment.images, options.lambda_scale);
  FRACRECON_ASSIGN_OR_RETURN(
      const std::vector<Correspondence> initial,
      MatchSpinImages(fragment.images, fragment.descriptor_curvature, template_model.images,
                      template_model.descriptor_curvature, template_active, match, progress.Sub(0.0, 0.3)));
  out.initial_correspondences = static_cast<int>(initial.size());
  out.matching_s = Seconds(t0);

  t0 = std::chrono::steady_clock::now();
  const std::vector<Correspondence> candidates = FilterByGeometricConsistency(
      initial, fragment.descriptor_points, template_model.descriptor_points, options.consistency);
  out.candidate_correspondences = static_cast<int>(candidates.size());
  out.filtering_s = Seconds(t0);

  t0 = std::chrono::steady_clock::now();
  const std::vector<Hypothesis> hypotheses =
      GenerateHypotheses(candidates, fragment.descriptor_points, template_model.descriptor_points, options.hypotheses);
  std::vector<RigidTransform> poses = given_poses;
  for (const Hypothesis& h : hypotheses) poses.push_back(h.pose);
  out.hypotheses = static_cast<int>(poses.size());
  out.grouping_s = Seconds(t0);
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("placement"));

  t0 = std::chrono::steady_clock::now();
  const HypothesisSearch search =
      TestHypothesesInOrder(poses, fragment.samples, target, occupied, options.staged, progress.Sub(0.4, 1.0));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("placement"));
  out.testing_s = Seconds(t0);
  out.tested = search.tested;
  out.rejected_at_stage = search.rejected_at_stage;
  out.rejected_by_validation = search.rejected_by_validation;
  out.rejected_by_check = search.rejected_by_check;
  out.outcome = search.outcome;
  out.placed = search.placed;
  out.ambiguous = search.ambiguous;
  out.rival_pose = search.rival_pose;
  if (search.placed) {
    out.winner = search.winner;
    out.winner_was_given_pose = search.winner < static_cast<int>(given_poses.size());
    out.pose = search.outcome.pose;
  } else if (poses.empty()) {
    out.why = initial.empty() ? "no spin-image match (no template point of similar curvature and overlap)"
              : candidates.empty()
                  ? "no geometrically consistent spin-image matches among " + std::to_string(initial.size())
                  : "no group of at least " + std::to_string(options.hypotheses.min_group_size) +
                        " mutually consistent matches among " + std::to_string(candidates.size()) + " candidates";
  } else {
    out.why = search.why;
  }
  return out;
}

}  // namespace fracrecon::solve
