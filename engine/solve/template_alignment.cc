#include "engine/solve/template_alignment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include <Eigen/Dense>

namespace fracrecon::solve {
namespace {

// Area-weighted centroid and principal axes of a point set.
struct Axes {
  Eigen::Vector3d centroid;
  Eigen::Matrix3d axes;  // columns, largest variance first; a proper rotation
};

Axes WeightedAxes(const OrientedPoints& p) {
  Axes a;
  const double total = p.areas.sum();
  a.centroid = (p.points.transpose() * p.areas) / total;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d d = p.points.row(i).transpose() - a.centroid;
    cov += p.areas(i) * d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  for (int k = 0; k < 3; ++k) a.axes.col(k) = eig.eigenvectors().col(2 - k);
  if (a.axes.determinant() < 0) a.axes.col(2) = -a.axes.col(2);
  return a;
}

std::vector<RigidTransform> PrincipalAxesPoses(const Axes& base, const Axes& templ) {
  std::vector<RigidTransform> poses;
  const double signs[4][3] = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  for (const auto& s : signs) {
    RigidTransform t;
    t.rotation = templ.axes * Eigen::Vector3d(s[0], s[1], s[2]).asDiagonal() * base.axes.transpose();
    t.translation = templ.centroid - t.rotation * base.centroid;
    poses.push_back(t);
  }
  return poses;
}

double RotationAngleDeg(const RigidTransform& t) { return t.AngleRad() * 180.0 / std::numbers::pi; }

// The patient-frame candidate: the least rotation that lays the base's long
// axis on the template's, centroids matched. The roll about the shaft is the
// patient frame's; the principal axes' roll is arbitrary when the section's
// two axes are nearly equal.
RigidTransform LongAxisPose(const Axes& base, const Axes& templ) {
  const Eigen::Vector3d from = base.axes.col(0);
  const Eigen::Vector3d to = from.dot(templ.axes.col(0)) >= 0 ? Eigen::Vector3d(templ.axes.col(0))
                                                              : Eigen::Vector3d(-templ.axes.col(0));
  RigidTransform t;
  t.rotation = Eigen::Quaterniond::FromTwoVectors(from, to).toRotationMatrix();
  t.translation = templ.centroid - t.rotation * base.centroid;
  return t;
}

// The base's outer samples within distal_length_mm of its fracture surface
// (none when either is not given).
OrientedPoints DistalSamples(const OrientedPoints& samples, const TemplateAlignmentOptions& options) {
  if (!(options.distal_length_mm > 0) || options.fracture_points == nullptr ||
      options.fracture_points->rows() == 0) {
    return {};
  }
  const KdTree fracture(*options.fracture_points);
  const double limit2 = options.distal_length_mm * options.distal_length_mm;
  std::vector<int> near;
  for (int i = 0; i < samples.size(); ++i) {
    if (fracture.Nearest(samples.points.row(i).transpose()).second <= limit2) near.push_back(i);
  }
  return SelectPoints(samples, near);
}

// The fibula samples (fractured frame) whose counterpart the intact scan
// shows: mapped by `pose` into the template frame, their projection on the
// template's long axis lies within the mirrored intact fibula's extent, less
// `margin_mm` at each end. A sample beyond the intact field of view would
// count against every pose.
OrientedPoints FibulaInView(const OrientedPoints& fibula, const IcpTarget& template_fibula, const Axes& template_axes,
                            const RigidTransform& pose, double margin_mm) {
  if (fibula.size() == 0 || template_fibula.size() == 0) return {};
  const Eigen::Vector3d axis = template_axes.axes.col(0);
  const Eigen::VectorXd along = (template_fibula.points.rowwise() - template_axes.centroid.transpose()) * axis;
  const double lo = along.minCoeff() + margin_mm, hi = along.maxCoeff() - margin_mm;
  std::vector<int> kept;
  for (int i = 0; i < fibula.size(); ++i) {
    const double t = (pose.Apply(fibula.points.row(i).transpose()) - template_axes.centroid).dot(axis);
    if (t >= lo && t <= hi) kept.push_back(i);
  }
  return SelectPoints(fibula, kept);
}

// At most `limit` of the points, evenly spread over their order (the
// samples are spread over the surface already); all when limit <= 0.
OrientedPoints EveryKth(const OrientedPoints& points, int limit) {
  if (limit <= 0 || points.size() <= limit) return points;
  const int step = (points.size() + limit - 1) / limit;
  std::vector<int> kept;
  for (int i = 0; i < points.size(); i += step) kept.push_back(i);
  return SelectPoints(points, kept);
}

}  // namespace

OrientedPoints FibulaBesideBase(const OrientedPoints& fibula_samples, const OrientedPoints& base_outer) {
  if (fibula_samples.size() == 0 || base_outer.size() < 3 || !(base_outer.areas.sum() > 0)) return {};
  const Axes axes = WeightedAxes(base_outer);
  const Eigen::Vector3d axis = axes.axes.col(0);
  const Eigen::VectorXd along = (base_outer.points.rowwise() - axes.centroid.transpose()) * axis;
  const double lo = along.minCoeff(), hi = along.maxCoeff();
  std::vector<int> beside;
  for (int i = 0; i < fibula_samples.size(); ++i) {
    const double t = (fibula_samples.points.row(i).transpose() - axes.centroid).dot(axis);
    if (t >= lo && t <= hi) beside.push_back(i);
  }
  return SelectPoints(fibula_samples, beside);
}

Result<TemplateAlignment> AlignTemplateToBase(const SurfaceModel& template_model, const SurfaceModel& base,
                                              const TemplateAlignmentOptions& options, const Progress& progress) {
  if (base.samples.size() < 12 || template_model.dense.size() < 12) {
    return MakeError(ErrorCode::kInvalidArgument, "template alignment: base fragment or template has too few points");
  }
  const IcpTarget target(template_model.dense.points, template_model.dense.normals);
  TemplateAlignment out;
  struct Candidate {
    RigidTransform pose;
    std::string method;
    HypothesisOutcome outcome;
  };
  std::vector<Candidate> candidates;
  if (options.given_pose) {
    candidates.push_back({*options.given_pose, "given", {}});
  } else {
    if (options.coarse != TemplateCoarse::kPrincipalAxes) {
      FRACRECON_ASSIGN_OR_RETURN(out.descriptor_search,
                                 PlaceFragment(template_model, {}, target, nullptr, base, {}, options.placement,
                                               progress.Sub(0.0, 0.7)));
      if (out.descriptor_search.placed) candidates.push_back({out.descriptor_search.pose, "descriptors", {}});
    }
    if (options.coarse != TemplateCoarse::kDescriptors) {
      const Axes base_axes = WeightedAxes(base.dense), template_axes = WeightedAxes(template_model.dense);
      for (const RigidTransform& t : PrincipalAxesPoses(base_axes, template_axes)) {
        candidates.push_back({t, "principal_axes", {}});
      }
      if (options.max_rotation_deg > 0) candidates.push_back({LongAxisPose(base_axes, template_axes), "long_axis", {}});
    }
  }
  if (candidates.empty()) {
    return MakeError(ErrorCode::kInconsistent,
                     "template alignment: no coarse pose of the template on the base fragment (" +
                         out.descriptor_search.why + ")");
  }
  for (Candidate& c : candidates) c.outcome = TestHypothesis(c.pose, base.samples, target, nullptr, options.placement.staged);
  // Prefer poses that pass; among those (or among all when none passes) the
  // one that got furthest, then the smallest error at its last stage.
  const auto rank = [](const HypothesisOutcome& o) { return o.passed ? 4 : o.rejected_at_stage; };
  const auto last_error = [](const HypothesisOutcome& o) {
    for (int s = 2; s >= 0; --s) {
      if (o.stage_errors_mm[static_cast<size_t>(s)] >= 0) return o.stage_errors_mm[static_cast<size_t>(s)];
    }
    return 1e300;
  };
  // The patient-frame prior: candidates beyond it compete only when no
  // candidate is within it.
  std::vector<uint8_t> eligible(candidates.size(), 1);
  if (options.max_rotation_deg > 0 && !options.given_pose) {
    int within = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      eligible[i] = RotationAngleDeg(candidates[i].pose) <= options.max_rotation_deg;
      within += eligible[i];
    }
    out.candidates_beyond_prior = static_cast<int>(candidates.size()) - within;
    if (within == 0) {
      std::fill(eligible.begin(), eligible.end(), uint8_t{1});
      out.prior_note = "no coarse pose within " + std::to_string(static_cast<int>(options.max_rotation_deg)) +
                       " deg of the patient frame; all candidates competed";
    }
  }
  size_t best = 0;
  while (!eligible[best]) ++best;
  for (size_t i = best + 1; i < candidates.size(); ++i) {
    if (!eligible[i]) continue;
    const auto& a = candidates[i].outcome;
    const auto& b = candidates[best].outcome;
    if (rank(a) > rank(b) || (rank(a) == rank(b) && last_error(a) < last_error(b))) best = i;
  }
  // The candidate is chosen on the whole base (as without the distal fit):
  // choosing by the distal fit was tried and flips the template by 180° about
  // the shaft on the parametric phantom, whose shaft near the fracture is
  // nearly two-fold symmetric (docs/decisions/0012). The other candidates of
  // the same rank are refined too, for the record and to say when the
  // template's pose is ambiguous.
  const OrientedPoints distal = DistalSamples(base.samples, options);
  out.distal_points = distal.size();
  const bool distal_usable = distal.size() >= std::max(12, options.min_distal_points);
  if (options.distal_length_mm > 0 && distal.size() > 0 && !distal_usable) {
    out.distal_note = "too few outer samples near the fracture (" + std::to_string(distal.size()) + ")";
  }
  const double gate = options.residual_gate_mm;
  // RMS point-to-plane with points beyond the gate counted at the gate.
  const auto clipped_rms_to = [&](const OrientedPoints& pts, const IcpTarget& to, const RigidTransform& pose) {
    const AlignmentStats a = EvaluateAlignment(pts, to, pose, gate);
    const int n = pts.size();
    if (n == 0) return 1e300;
    const double used = a.inliers - a.excluded;
    return std::sqrt((a.rms_distance_mm * a.rms_distance_mm * used + (n - a.inliers) * gate * gate) / n);
  };
  const auto clipped_rms = [&](const OrientedPoints& pts, const RigidTransform& pose) {
    return clipped_rms_to(pts, target, pose);
  };
  struct Fit {
    IcpResult whole, distal;
    bool distal_kept = false;
    std::string note;
    RigidTransform pose;
    double distal_score = 1e300;
  };
  const auto refine = [&](const Candidate& c) {
    Fit f;
    const RigidTransform start = c.outcome.rejected_at_stage == 0 ? c.pose : c.outcome.pose;
    f.whole = PointToPlaneIcp(base.samples, target, start, options.refine);
    f.pose = f.whole.transform;
    if (distal_usable) {
      f.distal = PointToPlaneIcp(distal, target, f.pose, options.refine);
      if (f.distal.stop_reason == IcpStopReason::kDegenerate ||
          f.distal.stop_reason == IcpStopReason::kTooFewCorrespondences) {
        f.note = "distal ICP stopped: " + std::string(IcpStopReasonName(f.distal.stop_reason));
      } else {
        f.distal_kept = true;
        f.pose = f.distal.transform;
      }
      f.distal_score = clipped_rms(distal, f.pose);
    }
    return f;
  };
  const bool keep_given = options.given_pose && options.keep_given_pose;
  Fit fit;
  if (keep_given) {
    fit.pose = fit.whole.transform = *options.given_pose;
  } else {
    fit = refine(candidates[best]);
  }
  size_t chosen_index = best;
  if (distal_usable && !keep_given) {
    for (size_t i = 0; i < candidates.size(); ++i) {
      // Candidates beyond the prior are compared too: one that fits about as
      // well says the surface alone does not pin the pose (then the
      // fragments' thresholds are not widened, see solve.cc).
      if (rank(candidates[i].outcome) != rank(candidates[best].outcome)) continue;
      const Fit f = i == best ? fit : refine(candidates[i]);
      const double apart = MeanPoseDistance(distal, f.pose, fit.pose);
      out.candidates.push_back({candidates[i].method, rank(candidates[i].outcome),
                                last_error(candidates[i].outcome), f.distal_score, apart});
      if (i != best && apart > options.ambiguity_distance_mm &&
          f.distal_score <= options.ambiguity_ratio * fit.distal_score) {
        char note[200];
        std::snprintf(note, sizeof note,
                      "a %s pose %.1f mm away fits the distal base about as well (RMS %.3f vs %.3f mm)",
                      candidates[i].method.c_str(), apart, f.distal_score, fit.distal_score);
        if (out.ambiguity_note.empty()) out.ambiguity_note = note;
      }
    }
  }
  std::string chosen_method = candidates[chosen_index].method;
  if (!keep_given && options.fibula_points != nullptr && options.template_fibula != nullptr) {
    const OrientedPoints& fit_set = distal_usable ? distal : base.samples;
    const IcpTarget& fibula_target = *options.template_fibula;
    const Axes template_axes = WeightedAxes(template_model.dense);
    const OrientedPoints fibula = EveryKth(
        FibulaInView(*options.fibula_points, fibula_target, template_axes, fit.pose, 2.0 * gate),
        options.max_fibula_points);
    out.fibula_points = fibula.size();
    if (out.fibula_points < std::max(12, options.min_fibula_points) || fibula_target.size() < 12) {
      out.fibula_note = "fibula not used: too few of its samples beside the base and within the intact scan (" +
                        std::to_string(out.fibula_points) + ")";
    } else {
      // Joint score: clipped RMS over the base's fit samples and the fibula together.
      const auto joint_score = [&](const RigidTransform& pose) {
        const double b = clipped_rms(fit_set, pose), f = clipped_rms_to(fibula, fibula_target, pose);
        const double nb = fit_set.size(), nf = fibula.size();
        return std::sqrt((nb * b * b + nf * f * f) / (nb + nf));
      };
      const IcpTerm fibula_term{&fibula, &fibula_target, nullptr};
      const auto refine_joint = [&](const RigidTransform& start) {
        Fit f;
        f.whole = PointToPlaneIcp({IcpTerm{&base.samples, &target, nullptr}, fibula_term}, start, options.refine);
        f.pose = f.whole.transform;
        if (distal_usable) {
          f.distal = PointToPlaneIcp({IcpTerm{&distal, &target, nullptr}, fibula_term}, f.pose, options.refine);
          if (f.distal.stop_reason != IcpStopReason::kDegenerate &&
              f.distal.stop_reason != IcpStopReason::kTooFewCorrespondences) {
            f.distal_kept = true;
            f.pose = f.distal.transform;
          }
        }
        f.distal_score = joint_score(f.pose);
        return f;
      };
      // Starts: every eligible coarse candidate, whatever its base-only rank
      // (a half turn about the shaft can pass the base's staged test, and
      // only the fibula tells it apart), and the base-only fit rolled about
      // the template's long axis, the few rolls that put the fibula nearest
      // its counterpart: the coarse candidates' rolls are arbitrary on a
      // near-cylindrical shaft, and ICP does not turn the fibula in from
      // beyond the gate.
      struct Start {
        RigidTransform pose;
        std::string method;
        size_t candidate;  // index into candidates, or candidates.size() for a roll
      };
      std::vector<Start> starts;
      for (size_t i = 0; i < candidates.size(); ++i) {
        if (!eligible[i]) continue;
        const Candidate& c = candidates[i];
        starts.push_back({c.outcome.rejected_at_stage == 0 ? c.pose : c.outcome.pose, c.method, i});
      }
      std::vector<std::pair<double, RigidTransform>> rolls;
      const Eigen::Vector3d center = fit.pose.Apply(WeightedAxes(base.samples).centroid);
      for (int k = 0; k < options.fibula_roll_steps; ++k) {
        RigidTransform roll;
        roll.rotation = Eigen::AngleAxisd(2.0 * std::numbers::pi * k / options.fibula_roll_steps,
                                          template_axes.axes.col(0))
                            .toRotationMatrix();
        roll.translation = center - roll.rotation * center;
        const RigidTransform seed = roll * fit.pose;
        if (options.max_rotation_deg > 0 && RotationAngleDeg(seed) > options.max_rotation_deg) continue;
        rolls.push_back({joint_score(seed), seed});
      }
      std::sort(rolls.begin(), rolls.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
      for (size_t k = 0; k < rolls.size() && k < static_cast<size_t>(options.fibula_roll_starts); ++k) {
        starts.push_back({rolls[k].second, "roll", candidates.size()});
      }
      std::vector<Fit> joint;
      size_t joint_best = 0;
      for (size_t i = 0; i < starts.size(); ++i) {
        joint.push_back(refine_joint(starts[i].pose));
        if (joint[i].distal_score < joint[joint_best].distal_score) joint_best = i;
      }
      const Fit& jf = joint[joint_best];
      out.fibula_residual = EvaluateAlignment(fibula, fibula_target, jf.pose, gate);
      out.fibula_shift_mm = MeanPoseDistance(fit_set, jf.pose, fit.pose);
      const double base_joint = clipped_rms(fit_set, jf.pose), base_only = clipped_rms(fit_set, fit.pose);
      char note[240];
      if (out.fibula_residual.mean_abs_distance_mm > options.fibula_max_residual_mm ||
          out.fibula_residual.inlier_fraction < options.fibula_min_inlier_fraction) {
        std::snprintf(note, sizeof note,
                      "fibula not used: it does not fit the mirrored intact fibula (residual %.2f mm, %.0f%% within "
                      "%.1f mm); broken or displaced beside the base?",
                      out.fibula_residual.mean_abs_distance_mm, 100.0 * out.fibula_residual.inlier_fraction, gate);
        out.fibula_note = note;
      } else if (base_joint > options.fibula_base_ratio * base_only) {
        std::snprintf(note, sizeof note,
                      "fibula not used: fitting it costs the base too much (distal RMS %.3f vs %.3f mm alone)",
                      base_joint, base_only);
        out.fibula_note = note;
      } else {
        out.fibula_fit = true;
        fit = jf;
        const Start& won = starts[joint_best];
        if (won.candidate < candidates.size()) chosen_index = won.candidate;
        chosen_method = won.method + "+fibula";
        // The starts compared again by the joint score: the fibula is what
        // pins the pose now, so the ambiguity is judged with it.
        out.candidates.clear();
        out.ambiguity_note.clear();
        for (size_t i = 0; i < starts.size(); ++i) {
          const double apart = MeanPoseDistance(fit_set, joint[i].pose, fit.pose);
          const bool is_candidate = starts[i].candidate < candidates.size();
          const HypothesisOutcome* o = is_candidate ? &candidates[starts[i].candidate].outcome : nullptr;
          out.candidates.push_back({starts[i].method, o ? rank(*o) : 0, o ? last_error(*o) : -1.0,
                                    joint[i].distal_score, apart});
          if (i != joint_best && apart > options.ambiguity_distance_mm &&
              joint[i].distal_score <= options.ambiguity_ratio * fit.distal_score && out.ambiguity_note.empty()) {
            std::snprintf(note, sizeof note,
                          "a %s pose %.1f mm away fits the distal base and the fibula about as well (RMS %.3f vs %.3f mm)",
                          starts[i].method.c_str(), apart, joint[i].distal_score, fit.distal_score);
            out.ambiguity_note = note;
          }
        }
      }
    }
  }
  const Candidate& chosen = candidates[chosen_index];
  out.coarse_method = chosen_method;
  out.passed_staged_test = chosen.outcome.passed;
  out.refine = fit.whole;
  out.distal_refine = fit.distal;
  out.distal_fit = fit.distal_kept;
  if (!fit.note.empty()) out.distal_note = fit.note;
  out.base_to_template = fit.pose;
  out.rotation_deg = RotationAngleDeg(fit.pose);
  if (options.max_rotation_deg > 0 && !options.given_pose && out.prior_note.empty() &&
      out.rotation_deg > options.max_rotation_deg) {
    char note[160];
    std::snprintf(note, sizeof note, "the refined template pose is rotated %.0f deg from the patient frame (prior %.0f deg)",
                  out.rotation_deg, options.max_rotation_deg);
    out.prior_note = note;
  }
  out.whole_base_residual = EvaluateAlignment(base.dense, target, fit.whole.transform, gate);
  out.residual = EvaluateAlignment(base.dense, target, out.base_to_template, gate);
  out.distal_residual =
      distal.size() > 0 ? EvaluateAlignment(distal, target, out.base_to_template, gate) : out.residual;
  double sum = 0.0, sum2 = 0.0;
  for (int i = 0; i < base.dense.size(); ++i) {
    const double d = std::sqrt(target.tree.Nearest(out.base_to_template.Apply(base.dense.points.row(i).transpose())).second);
    sum += d;
    sum2 += d * d;
  }
  out.residual_point_mean_mm = sum / base.dense.size();
  out.residual_point_rms_mm = std::sqrt(sum2 / base.dense.size());
  progress.Report(1.0, "template aligned");
  return out;
}

}  // namespace fracrecon::solve
