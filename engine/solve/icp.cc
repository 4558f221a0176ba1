#include "engine/solve/icp.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Dense>

namespace fracrecon::solve {

std::string_view IcpStopReasonName(IcpStopReason reason) {
  switch (reason) {
    case IcpStopReason::kConverged: return "converged";
    case IcpStopReason::kMaxIterations: return "max_iterations";
    case IcpStopReason::kTooFewCorrespondences: return "too_few_correspondences";
    case IcpStopReason::kDegenerate: return "degenerate";
  }
  return "unknown";
}

AlignmentStats EvaluateAlignment(const OrientedPoints& source, const IcpTarget& target,
                                 const RigidTransform& pose, double max_distance_mm,
                                 const std::vector<uint8_t>* excluded_targets) {
  AlignmentStats stats;
  if (source.size() == 0 || target.size() == 0) return stats;
  const double gate2 = max_distance_mm * max_distance_mm;
  double sum = 0.0, sum2 = 0.0;
  for (int i = 0; i < source.size(); ++i) {
    const Eigen::Vector3d p = pose.Apply(source.points.row(i).transpose());
    const auto [j, d2] = target.tree.Nearest(p);
    if (j < 0 || d2 > gate2) continue;
    ++stats.inliers;
    if (excluded_targets != nullptr && (*excluded_targets)[static_cast<size_t>(j)] != 0) {
      ++stats.excluded;
      continue;
    }
    const double r = (p - target.points.row(j).transpose()).dot(target.normals.row(j).transpose());
    sum += std::abs(r);
    sum2 += r * r;
  }
  const int used = stats.inliers - stats.excluded;
  if (used > 0) {
    stats.mean_abs_distance_mm = sum / used;
    stats.rms_distance_mm = std::sqrt(sum2 / used);
  }
  stats.inlier_fraction = static_cast<double>(stats.inliers) / source.size();
  stats.excluded_fraction = static_cast<double>(stats.excluded) / source.size();
  return stats;
}

IcpResult PointToPlaneIcp(const OrientedPoints& source, const IcpTarget& target, const RigidTransform& initial,
                          const IcpOptions& options) {
  return PointToPlaneIcp({IcpTerm{&source, &target, options.excluded_targets}}, initial, options);
}

IcpResult PointToPlaneIcp(const std::vector<IcpTerm>& terms, const RigidTransform& initial,
                          const IcpOptions& options) {
  IcpResult result;
  result.transform = initial;
  const double gate2 = options.max_correspondence_distance_mm * options.max_correspondence_distance_mm;
  const double min_cos = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);
  int n = 0;
  for (const IcpTerm& term : terms) n += term.source->size();
  struct Pair {
    Eigen::Vector3d p, q, normal;
    double r, weight;
  };
  std::vector<Pair> pairs;
  pairs.reserve(static_cast<size_t>(n));
  double extent = 0.0;  // source radius, to turn rotations into displacements
  if (n > 0) {
    Eigen::Vector3d source_center = Eigen::Vector3d::Zero();
    for (const IcpTerm& term : terms) source_center += term.source->points.colwise().sum().transpose();
    source_center /= n;
    for (const IcpTerm& term : terms) {
      if (term.source->size() == 0) continue;
      extent = std::max(extent, (term.source->points.rowwise() - source_center.transpose()).rowwise().norm().maxCoeff());
    }
  }

  for (int iter = 0; iter < options.max_iterations; ++iter) {
    result.iterations = iter + 1;
    pairs.clear();
    const RigidTransform& t = result.transform;
    for (const IcpTerm& term : terms) {
      const OrientedPoints& source = *term.source;
      const IcpTarget& target = *term.target;
      const double term_gate2 =
          term.max_distance_mm > 0 ? std::min(gate2, term.max_distance_mm * term.max_distance_mm) : gate2;
      for (int i = 0; i < source.size(); ++i) {
        const Eigen::Vector3d p = t.Apply(source.points.row(i).transpose());
        const auto [j, d2] = target.tree.Nearest(p);
        if (j < 0 || d2 > term_gate2) continue;
        if (term.excluded_targets != nullptr && (*term.excluded_targets)[static_cast<size_t>(j)] != 0) continue;
        const Eigen::Vector3d nq = target.normals.row(j).transpose();
        const Eigen::Vector3d np = t.rotation * source.normals.row(i).transpose();
        if (np.dot(nq) < min_cos) continue;
        const Eigen::Vector3d q = target.points.row(j).transpose();
        double r = (p - q).dot(nq);
        if (!ApplySeparationAllowance(term.separation_allowance_mm, r)) continue;
        pairs.push_back({p, q, nq, r, term.weight});
      }
    }
    if (options.trim_fraction > 0 && pairs.size() > 10) {
      const auto keep = static_cast<size_t>(std::ceil((1.0 - options.trim_fraction) * pairs.size()));
      std::nth_element(pairs.begin(), pairs.begin() + static_cast<long>(keep - 1), pairs.end(),
                       [](const Pair& a, const Pair& b) { return std::abs(a.r) < std::abs(b.r); });
      pairs.resize(keep);
    }
    if (static_cast<int>(pairs.size()) < options.min_correspondences) {
      result.stop_reason = IcpStopReason::kTooFewCorrespondences;
      break;
    }
    // Linearised point-to-plane about the moved source's centroid c:
    // x -> x + ω×(x-c) + v; residual r + ((x-c)×n)·ω + n·v.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const Pair& pr : pairs) c += pr.p;
    c /= static_cast<double>(pairs.size());
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
    for (const Pair& pr : pairs) {
      Eigen::Matrix<double, 6, 1> row;
      row.head<3>() = (pr.p - c).cross(pr.normal);
      row.tail<3>() = pr.normal;
      ata += pr.weight * row * row.transpose();
      atb -= pr.weight * row * pr.r;
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(ata);
    if (eig.eigenvalues()(0) <= 1e-9 * std::max(1.0, eig.eigenvalues()(5))) {
      result.stop_reason = IcpStopReason::kDegenerate;
      break;
    }
    const Eigen::Matrix<double, 6, 1> x = ata.ldlt().solve(atb);
    const Eigen::Vector3d omega = x.head<3>();
    const double angle = omega.norm();
    const Eigen::Matrix3d dr =
        angle > 0 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    RigidTransform delta;
    delta.rotation = dr;
    delta.translation = c - dr * c + x.tail<3>();
    result.transform = delta * result.transform;
    result.transform.rotation = NearestRotation(result.transform.rotation);
    const double moved = x.tail<3>().norm() + angle * (extent + 1.0);
    if (moved < options.convergence_mm) {
      result.stop_reason = IcpStopReason::kConverged;
      break;
    }
    result.stop_reason = IcpStopReason::kMaxIterations;
  }
  double sum = 0.0, sum2 = 0.0;
  int used = 0, counted = 0;
  for (const IcpTerm& term : terms) {
    if (!term.in_stats) continue;
    counted += term.source->size();
    const AlignmentStats s = EvaluateAlignment(*term.source, *term.target, result.transform,
                                               options.max_correspondence_distance_mm, term.excluded_targets);
    const int u = s.inliers - s.excluded;
    result.stats.inliers += s.inliers;
    result.stats.excluded += s.excluded;
    sum += s.mean_abs_distance_mm * u;
    sum2 += s.rms_distance_mm * s.rms_distance_mm * u;
    used += u;
  }
  if (used > 0) {
    result.stats.mean_abs_distance_mm = sum / used;
    result.stats.rms_distance_mm = std::sqrt(sum2 / used);
  }
  if (counted > 0) {
    result.stats.inlier_fraction = static_cast<double>(result.stats.inliers) / counted;
    result.stats.excluded_fraction = static_cast<double>(result.stats.excluded) / counted;
  }
  return result;
}

}  // namespace fracrecon::solve
