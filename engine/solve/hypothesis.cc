#include "engine/solve/hypothesis.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <Eigen/Dense>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/solve/geometric_consistency.h"

namespace fracrecon::solve {

RigidTransform PointNormalAlignment(const Vertices& src_points, const Vertices& src_normals,
                                    const Vertices& dst_points, const Vertices& dst_normals,
                                    double normal_weight_mm2) {
  const auto n = src_points.rows();
  const bool with_normals = src_normals.rows() == n && dst_normals.rows() == n;
  if (n < (with_normals ? 2 : 3) || dst_points.rows() != n) return {};
  const Eigen::Vector3d cs = src_points.colwise().mean().transpose();
  const Eigen::Vector3d cd = dst_points.colwise().mean().transpose();
  const Vertices s = src_points.rowwise() - cs.transpose();
  const Vertices d = dst_points.rowwise() - cd.transpose();
  Eigen::Matrix3d h = s.transpose() * d;
  if (with_normals) {
    const double w = normal_weight_mm2 >= 0 ? normal_weight_mm2 : s.rowwise().squaredNorm().mean();
    h += w * (src_normals.transpose() * dst_normals);
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d correction = Eigen::Matrix3d::Identity();
  correction(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1.0 : 1.0;
  RigidTransform t;
  t.rotation = svd.matrixV() * correction * svd.matrixU().transpose();
  t.translation = cd - t.rotation * cs;
  return t;
}

std::vector<Hypothesis> GenerateHypotheses(const std::vector<Correspondence>& candidates,
                                           const OrientedPoints& fragment, const OrientedPoints& target,
                                           const HypothesisOptions& options) {
  const size_t n = candidates.size();
  const std::vector<uint8_t> consistent =
      ConsistencyMatrix(candidates, fragment, target, options.consistency_distance_mm);
  std::vector<Hypothesis> grown(n);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 8), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t s = r.begin(); s < r.end(); ++s) {
      Hypothesis h;
      h.seed = static_cast<int>(s);
      h.members.push_back(static_cast<int>(s));
      for (size_t j = 0; j < n && static_cast<int>(h.members.size()) < options.max_group_size; ++j) {
        if (j == s) continue;
        bool ok = true;
        for (const int m : h.members) {
          if (consistent[static_cast<size_t>(m) * n + j] == 0) {
            ok = false;
            break;
          }
        }
        if (ok) h.members.push_back(static_cast<int>(j));
      }
      if (static_cast<int>(h.members.size()) < options.min_group_size) continue;
      const auto k = static_cast<Eigen::Index>(h.members.size());
      Vertices sp(k, 3), sn(k, 3), dp(k, 3), dn(k, 3);
      for (Eigen::Index i = 0; i < k; ++i) {
        const Correspondence& c = candidates[static_cast<size_t>(h.members[static_cast<size_t>(i)])];
        sp.row(i) = fragment.points.row(c.fragment);
        sn.row(i) = fragment.normals.row(c.fragment);
        dp.row(i) = target.points.row(c.target);
        dn.row(i) = target.normals.row(c.target);
        h.score += c.similarity;
      }
      h.pose = PointNormalAlignment(sp, sn, dp, dn);
      grown[s] = std::move(h);
    }
  });
  std::vector<Hypothesis> sorted;
  for (auto& h : grown) {
    if (!h.members.empty()) sorted.push_back(std::move(h));
  }
  std::stable_sort(sorted.begin(), sorted.end(), [](const Hypothesis& a, const Hypothesis& b) {
    return a.score > b.score || (a.score == b.score && a.seed < b.seed);
  });
  // Duplicates: poses that put the fragment's points within duplicate_distance_mm.
  const Vertices& pts = fragment.points;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  double radius = 0.0;
  if (pts.rows() > 0) {
    c = pts.colwise().mean().transpose();
    radius = (pts.rowwise() - c.transpose()).rowwise().norm().maxCoeff();
  }
  std::vector<Hypothesis> out;
  for (auto& h : sorted) {
    bool duplicate = false;
    for (const Hypothesis& o : out) {
      const double dt = (h.pose.Apply(c) - o.pose.Apply(c)).norm();
      const double da = AngleBetween(h.pose, o.pose) * radius;
      if (dt + da < options.duplicate_distance_mm) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) continue;
    out.push_back(std::move(h));
    if (static_cast<int>(out.size()) >= options.max_hypotheses) break;
  }
  return out;
}

HypothesisOutcome TestHypothesis(const RigidTransform& coarse, const OrientedPoints& fragment_samples,
                                 const IcpTarget& target, const std::vector<uint8_t>* occupied,
                                 const StagedTestOptions& options) {
  HypothesisOutcome out;
  out.pose = coarse;
  // Stage 0: a coarse pose that leaves the fragment mostly off the template is
  // not worth an ICP run.
  const AlignmentStats pre = EvaluateAlignment(fragment_samples, target, coarse, 2.0 * options.thresholds_mm[0]);
  if (pre.inlier_fraction < 0.5 * options.min_inlier_fraction) {
    out.rejected_at_stage = 0;
    return out;
  }
  const bool mating = FractureMatingOn(options);
  for (int s = 0; s < 3; ++s) {
    IcpOptions icp;
    icp.max_iterations = options.icp_iterations[static_cast<size_t>(s)];
    icp.max_correspondence_distance_mm = 2.0 * options.thresholds_mm[static_cast<size_t>(s)];
    icp.max_normal_angle_deg = options.max_normal_angle_deg;
    icp.trim_fraction = options.trim_fraction;
    icp.excluded_targets = occupied;
    out.icp = mating ? PointToPlaneIcp({IcpTerm{&fragment_samples, &target, occupied},
                                        IcpTerm{.source = options.mating_source,
                                                .target = options.mating_target,
                                                .weight = options.mating_weight,
                                                .max_distance_mm = options.mating_distance_mm,
                                                .separation_allowance_mm = options.mating_allowance_mm,
                                                .in_stats = false}},
                                       out.pose, icp)
                     : PointToPlaneIcp(fragment_samples, target, out.pose, icp);
    out.pose = out.icp.transform;
    out.iterations += out.icp.iterations;
    out.stage_errors_mm[static_cast<size_t>(s)] = out.icp.stats.mean_abs_distance_mm;
    out.stage_inlier_fractions[static_cast<size_t>(s)] = out.icp.stats.inlier_fraction;
    if (out.icp.stats.inliers == out.icp.stats.excluded || out.icp.stats.mean_abs_distance_mm > options.thresholds_mm[static_cast<size_t>(s)] ||
        out.icp.stats.inlier_fraction < options.min_inlier_fraction ||
        out.icp.stats.excluded_fraction > options.max_occupied_fraction) {
      out.rejected_at_stage = s + 1;
      return out;
    }
  }
  out.mated_fraction = MatedFraction(out.pose, options);
  if (options.validation != nullptr) {
    out.validation = ValidatePose(out.pose, *options.validation, fragment_samples, target, options.validation_options);
    if (!out.validation.passed) {
      out.rejected_at_stage = 4;
      return out;
    }
  }
  out.passed = true;
  return out;
}

bool ClearlyMore(double a, double b, double margin, double ratio) {
  return margin > 0 && a >= b + margin && a >= ratio * b;
}

double MatedFraction(const RigidTransform& pose, const OrientedPoints& source, const IcpTarget& target,
                     double gate_mm, double max_angle_deg) {
  if (source.size() == 0 || target.size() == 0) return 0.0;
  const double gate2 = gate_mm * gate_mm;
  const double min_cos = std::cos(max_angle_deg * std::numbers::pi / 180.0);
  int mated = 0;
  for (int i = 0; i < source.size(); ++i) {
    const Eigen::Vector3d p = pose.Apply(source.points.row(i).transpose());
    const auto [j, d2] = target.tree.Nearest(p);
    if (j < 0 || d2 > gate2) continue;
    const Eigen::Vector3d n = pose.rotation * source.normals.row(i).transpose();
    if (n.dot(target.normals.row(j).transpose()) >= min_cos) ++mated;
  }
  return static_cast<double>(mated) / source.size();
}

bool FractureMatingOn(const StagedTestOptions& options) {
  return options.mating_weight > 0 && options.mating_source != nullptr && options.mating_target != nullptr &&
         options.mating_source->size() > 0 && options.mating_target->size() > 0;
}

double MatedFraction(const RigidTransform& pose, const StagedTestOptions& options) {
  if (!FractureMatingOn(options)) return -1.0;
  return MatedFraction(pose, *options.mating_source, *options.mating_target,
                       options.mating_allowance_mm + options.thresholds_mm[2], options.max_normal_angle_deg);
}

RigidTransform SpunAboutMeanNormal(const OrientedPoints& samples, const RigidTransform& pose) {
  if (samples.size() == 0) return pose;
  Eigen::Vector3d c = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
  double w = 0.0;
  for (int i = 0; i < samples.size(); ++i) {
    const double a = samples.areas.size() == samples.size() ? samples.areas(i) : 1.0;
    c += a * pose.Apply(samples.points.row(i).transpose());
    n += a * (pose.rotation * samples.normals.row(i).transpose());
    w += a;
  }
  if (!(w > 0) || !(n.norm() > 0)) return pose;
  c /= w;
  return RigidTransform::RotationAbout(c, n.normalized(), std::numbers::pi) * pose;
}

double MeanPoseDistance(const OrientedPoints& samples, const RigidTransform& a, const RigidTransform& b) {
  const Eigen::Index n = samples.points.rows();
  if (n == 0) return 0.0;
  double sum = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = samples.points.row(i).transpose();
    sum += (a.Apply(p) - b.Apply(p)).norm();
  }
  return sum / static_cast<double>(n);
}

namespace {

std::vector<HypothesisOutcome> TestBatch(const std::vector<RigidTransform>& poses, int b0, int b1,
                                         const OrientedPoints& fragment_samples, const IcpTarget& target,
                                         const std::vector<uint8_t>* occupied, const StagedTestOptions& options) {
  std::vector<HypothesisOutcome> outcomes(static_cast<size_t>(b1 - b0));
  tbb::parallel_for(tbb::blocked_range<int>(b0, b1, 1), [&](const tbb::blocked_range<int>& r) {
    for (int i = r.begin(); i < r.end(); ++i) {
      outcomes[static_cast<size_t>(i - b0)] =
          TestHypothesis(poses[static_cast<size_t>(i)], fragment_samples, target, occupied, options);
    }
  });
  return outcomes;
}

// +1 when `a` is clearly the better puzzle fit of two far passing poses, -1
// when `b` is, 0 when neither: by fracture contact
// (StagedTestOptions::ambiguity_contact_margin), then by the mated fraction
// (ambiguity_mating_margin). Each figure is asked only when its margin is on.
int PuzzleFitPreference(const HypothesisOutcome& a, const HypothesisOutcome& b,
                        const StagedTestOptions& options) {
  const double ca = a.validation.contact_fraction, cb = b.validation.contact_fraction;
  if (ClearlyMore(ca, cb, options.ambiguity_contact_margin, options.ambiguity_contact_ratio)) return 1;
  if (ClearlyMore(cb, ca, options.ambiguity_contact_margin, options.ambiguity_contact_ratio)) return -1;
  const double ma = a.mated_fraction, mb = b.mated_fraction;
  if (ma < 0 || mb < 0) return 0;
  if (ClearlyMore(ma, mb, options.ambiguity_mating_margin, options.ambiguity_mating_ratio)) return 1;
  if (ClearlyMore(mb, ma, options.ambiguity_mating_margin, options.ambiguity_mating_ratio)) return -1;
  return 0;
}

void NoteDismissedRival(const HypothesisOutcome& kept, const HypothesisOutcome& dismissed, double d,
                        HypothesisSearch& search) {
  char note[240];
  std::snprintf(
      note, sizeof note,
      "a pose %.1f mm away also passed (final error %.2f mm against %.2f) but fits the placed pieces "
      "less (fracture contact %.2f against %.2f, mated %.2f against %.2f)",
      d, dismissed.stage_errors_mm[2], kept.stage_errors_mm[2], dismissed.validation.contact_fraction,
      kept.validation.contact_fraction, dismissed.mated_fraction, kept.mated_fraction);
  search.dismissed_rival_note = note;
}

// Looks for a passing rival of the winner among `outcomes` (see
// StagedTestOptions::ambiguity_distance_mm); marks `search` ambiguous.
void CheckRivals(const std::vector<HypothesisOutcome>& outcomes, const OrientedPoints& samples,
                 const StagedTestOptions& options, HypothesisSearch& search) {
  for (const HypothesisOutcome& q : outcomes) {
    if (q.passed) {
      search.passing.push_back({.pose = q.pose,
                                .error_mm = q.stage_errors_mm[2],
                                .mated_fraction = q.mated_fraction,
                                .contact_fraction = q.validation.contact_fraction});
    }
    if (!q.passed || search.ambiguous) continue;
    const double winner_error = search.outcome.stage_errors_mm[2];
    if (q.stage_errors_mm[2] > options.ambiguity_error_ratio * winner_error) continue;
    const double d = MeanPoseDistance(samples, q.pose, search.outcome.pose);
    if (d < options.ambiguity_distance_mm) continue;
    const int preference = PuzzleFitPreference(search.outcome, q, options);
    if (preference > 0) {
      NoteDismissedRival(search.outcome, q, d, search);
      continue;
    }
    if (preference < 0) {
      // The rival is the piece's place; the winner gives way, and the
      // remaining poses are measured against the rival.
      NoteDismissedRival(q, search.outcome, d, search);
      search.outcome = q;
      search.winner = -1;
      continue;
    }
    search.ambiguous = true;
    search.rival_distance_mm = d;
    search.rival_pose = q.pose;
    search.rival_error_mm = q.stage_errors_mm[2];
    search.rival_contact_fraction = q.validation.contact_fraction;
    search.rival_mated_fraction = q.mated_fraction;
  }
}

void CountRejection(const HypothesisOutcome& o, HypothesisSearch& search) {
  if (o.rejected_at_stage == 4) {
    ++search.rejected_by_validation;
    const std::string& f = o.validation.failed;
    ++search.rejected_by_check[f == "overlap" ? 0 : f == "outside" ? 1 : 2];
  } else {
    ++search.rejected_at_stage[static_cast<size_t>(o.rejected_at_stage)];
  }
}

}  // namespace

HypothesisSearch TestHypothesesInOrder(const std::vector<RigidTransform>& poses,
                                       const OrientedPoints& fragment_samples, const IcpTarget& target,
                                       const std::vector<uint8_t>* occupied, const StagedTestOptions& options,
                                       const Progress& progress) {
  HypothesisSearch search;
  const int n = static_cast<int>(poses.size());
  const int batch = std::max(1, options.batch_size);
  int best_failure = -1;
  for (int b0 = 0; b0 < n && !search.placed; b0 += batch) {
    if (progress.cancelled()) break;
    const int b1 = std::min(n, b0 + batch);
    std::vector<HypothesisOutcome> outcomes =
        TestBatch(poses, b0, b1, fragment_samples, target, occupied, options);
    for (int i = b0; i < b1; ++i) {
      HypothesisOutcome& o = outcomes[static_cast<size_t>(i - b0)];
      search.tested = i + 1;
      if (o.passed) {
        // The best of this batch's passing hypotheses (smallest final error,
        // then order): the batch was computed anyway, and a near-symmetric
        // piece can pass in a wrong pose a little worse than the right one.
        int pick = i;
        for (int j = i + 1; j < b1; ++j) {
          const HypothesisOutcome& q = outcomes[static_cast<size_t>(j - b0)];
          if (q.passed && q.stage_errors_mm[2] < outcomes[static_cast<size_t>(pick - b0)].stage_errors_mm[2]) pick = j;
        }
        search.placed = true;
        search.winner = pick;
        search.tested = b1;
        search.outcome = outcomes[static_cast<size_t>(pick - b0)];
        if (options.ambiguity_distance_mm > 0) {
          CheckRivals(outcomes, fragment_samples, options, search);
          const int extra_end = options.ambiguity_extra_batches < 0
                                    ? n
                                    : std::min(n, b1 + options.ambiguity_extra_batches * batch);
          if ((!search.ambiguous || options.test_every_far_pose) && b1 < extra_end) {
            // A hypothesis that starts within the ambiguity distance of the
            // winner is in its basin: ICP brings it back there, not to a
            // rival, so it is not tested (descriptor hypotheses crowd around
            // the right pose; with every hypothesis searched, decision 0057).
            std::vector<RigidTransform> far;
            for (int i = b1; i < extra_end; ++i) {
              if (MeanPoseDistance(fragment_samples, poses[static_cast<size_t>(i)], search.outcome.pose) >=
                  options.ambiguity_distance_mm)
                far.push_back(poses[static_cast<size_t>(i)]);
            }
            CheckRivals(
                TestBatch(far, 0, static_cast<int>(far.size()), fragment_samples, target, occupied, options),
                fragment_samples, options, search);
          }
          if (!search.ambiguous && options.symmetry_probe) {
            // The spin, and steps both ways along the fit's weakest mode
            // (two and four times the ambiguity distance, so that a probe's
            // ICP pulls back to the winner unless the fit is flat there).
            const RigidTransform& w = search.outcome.pose;
            std::vector<RigidTransform> probes = {SpunAboutMeanNormal(fragment_samples, w)};
            const WeakestMode mode = WeakestFitMode(fragment_samples, target, w, 2.0 * options.thresholds_mm[2],
                                                    0.25 * options.thresholds_mm[2], occupied);
            if (mode.valid && options.weakest_mode_probes) {
              for (const double k : {2.0, -2.0, 4.0, -4.0}) {
                probes.push_back(StepAlong(mode, k * options.ambiguity_distance_mm) * w);
              }
            }
            std::vector<HypothesisOutcome> probed(probes.size());
            tbb::parallel_for(size_t{0}, probes.size(), [&](size_t i) {
              probed[i] = TestHypothesis(probes[i], fragment_samples, target, occupied, options);
            });
            for (size_t i = 0; i < probed.size() && !search.ambiguous; ++i) {
              CheckRivals({probed[i]}, fragment_samples, options, search);
              if (search.ambiguous) search.rival_probe = i == 0 ? 1 : 2;
            }
            search.rival_from_symmetry_probe = search.rival_probe == 1;
          }
        }
        break;
      }
      CountRejection(o, search);
      if (best_failure < 0 || o.rejected_at_stage > search.outcome.rejected_at_stage) {
        best_failure = i;
        search.outcome = o;
      }
    }
    progress.Report(static_cast<double>(b1) / n, "testing hypotheses");
  }
  if (search.ambiguous) {
    search.placed = false;
    char mated[64] = "";
    if (search.outcome.mated_fraction >= 0 && search.rival_mated_fraction >= 0) {
      std::snprintf(mated, sizeof mated, ", mated %.2f and %.2f", search.outcome.mated_fraction,
                    search.rival_mated_fraction);
    }
    char why[384];
    std::snprintf(
        why, sizeof why,
        "ambiguous: two poses %.1f mm apart both pass the staged ICP test (final errors %.2f and %.2f mm, "
        "fracture contact %.2f and %.2f%s)%s",
        search.rival_distance_mm, search.outcome.stage_errors_mm[2], search.rival_error_mm,
        search.outcome.validation.contact_fraction, search.rival_contact_fraction, mated,
        search.rival_probe == 1   ? "; the rival is the winner spun 180° about its surface normal"
        : search.rival_probe == 2 ? "; the rival is the winner moved along the fit's weakest direction"
                                  : "");
    search.why = why;
  } else if (!search.placed) {
    if (n == 0) {
      search.why = "no hypothesis: no group of at least three geometrically consistent spin-image matches";
    } else {
      search.why = "none of " + std::to_string(search.tested) + " hypotheses passed the staged ICP test (rejected at coarse/4γ/2γ/γ: " +
                   std::to_string(search.rejected_at_stage[0]) + "/" + std::to_string(search.rejected_at_stage[1]) + "/" +
                   std::to_string(search.rejected_at_stage[2]) + "/" + std::to_string(search.rejected_at_stage[3]) + ")";
      if (search.rejected_by_validation > 0) {
        search.why += "; " + std::to_string(search.rejected_by_validation) +
                      " passed it but were refused by the pose validation (overlap with placed pieces/fracture faces outside the template/sliding fit: " +
                      std::to_string(search.rejected_by_check[0]) + "/" + std::to_string(search.rejected_by_check[1]) + "/" +
                      std::to_string(search.rejected_by_check[2]) + ")";
      }
    }
  }
  return search;
}

}  // namespace fracrecon::solve
