#include "engine/solve/placement.h"

#include <chrono>

namespace fracrecon::solve {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The search's verdict into `out` (placed, pose, counts, the refusal's rival).
void TakeSearch(const HypothesisSearch& search, PlacementResult& out) {
  out.tested = search.tested;
  out.rejected_at_stage = search.rejected_at_stage;
  out.rejected_by_validation = search.rejected_by_validation;
  out.rejected_by_check = search.rejected_by_check;
  out.outcome = search.outcome;
  out.placed = search.placed;
  out.ambiguous = search.ambiguous;
  out.rival_pose = search.rival_pose;
  out.dismissed_rival_note = search.dismissed_rival_note;
  out.passing = search.passing;
  if (search.placed) {
    out.winner = search.winner;
    out.pose = search.outcome.pose;
  }
}

}  // namespace

Result<PlacementResult> PlaceFragment(const SurfaceModel& template_model, const std::vector<uint8_t>& template_active,
                                      const IcpTarget& target, const std::vector<uint8_t>* occupied,
                                      const SurfaceModel& fragment,
                                      const std::vector<RigidTransform>& given_poses,
                                      const PlacementOptions& options, const Progress& progress) {
  PlacementResult out;
  auto t0 = std::chrono::steady_clock::now();
  // A manual initial pose that passes the staged test (and the pose
  // validation) is the person's choice: placed there, with no descriptor
  // search and so no rival to refuse it as ambiguous. They gave it because
  // the piece is where the surface alone cannot tell (decision 0056).
  HypothesisSearch given;
  if (!given_poses.empty()) {
    StagedTestOptions trusted = options.staged;
    trusted.ambiguity_distance_mm = 0.0;
    trusted.symmetry_probe = false;
    given = TestHypothesesInOrder(given_poses, fragment.samples, target, occupied, trusted,
                                  progress.Sub(0.0, 0.1));
    out.testing_s = Seconds(t0);
    if (given.placed) {
      TakeSearch(given, out);
      out.hypotheses = static_cast<int>(given_poses.size());
      out.winner_was_given_pose = true;
      return out;
    }
    t0 = std::chrono::steady_clock::now();
  }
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
  // The given poses failed above: only the descriptor hypotheses are left.
  std::vector<RigidTransform> poses;
  for (const Hypothesis& h : hypotheses) poses.push_back(h.pose);
  out.hypotheses = static_cast<int>(given_poses.size() + poses.size());
  out.grouping_s = Seconds(t0);
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("placement"));

  t0 = std::chrono::steady_clock::now();
  const HypothesisSearch search =
      TestHypothesesInOrder(poses, fragment.samples, target, occupied, options.staged, progress.Sub(0.4, 1.0));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("placement"));
  out.testing_s += Seconds(t0);
  TakeSearch(search, out);
  // Counts over every pose tested, the failed given ones first.
  out.tested += given.tested;
  out.rejected_by_validation += given.rejected_by_validation;
  for (size_t s = 0; s < out.rejected_at_stage.size(); ++s)
    out.rejected_at_stage[s] += given.rejected_at_stage[s];
  for (size_t c = 0; c < out.rejected_by_check.size(); ++c)
    out.rejected_by_check[c] += given.rejected_by_check[c];
  if (search.placed) {
    // An index among all tested poses (-1: a rival or probe pose took over).
    if (out.winner >= 0) out.winner += static_cast<int>(given_poses.size());
  } else if (poses.empty()) {
    out.why = initial.empty() ? "no spin-image match (no template point of similar curvature and overlap)"
              : candidates.empty()
                  ? "no geometrically consistent spin-image matches among " + std::to_string(initial.size())
                  : "no group of at least " + std::to_string(options.hypotheses.min_group_size) +
                        " mutually consistent matches among " + std::to_string(candidates.size()) + " candidates";
  } else {
    out.why = search.why;
  }
  if (!out.placed && !given_poses.empty()) out.why += "; the initial pose failed too (" + given.why + ")";
  return out;
}

}  // namespace fracrecon::solve
