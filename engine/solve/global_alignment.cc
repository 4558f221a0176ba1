#include "engine/solve/global_alignment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Dense>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/solve/kd_tree.h"

namespace fracrecon::solve {
namespace {

struct Claim {
  int target = -1;
  double d2 = std::numeric_limits<double>::infinity();
};

struct Row {
  Eigen::Vector3d p, normal;
  double r, weight;
};

// Rows of penetration residuals of fragment i's moved samples `moved` into the
// other fragments; returns the number of penetrating samples.
int PenetrationRows(int i, const Vertices& moved, const std::vector<GlobalFragment>& fragments,
                    const std::vector<RigidTransform>& poses, const std::vector<KdTree>& solid_trees,
                    const GlobalAlignmentOptions& options, std::vector<Row>* rows) {
  int count = 0;
  const double s2 = options.overlap_search_mm * options.overlap_search_mm;
  for (size_t j = 0; j < fragments.size(); ++j) {
    if (static_cast<int>(j) == i || solid_trees[j].size() == 0) continue;
    const RigidTransform inv = poses[j].Inverse();
    for (Eigen::Index k = 0; k < moved.rows(); ++k) {
      const Eigen::Vector3d p = moved.row(k).transpose();
      const Eigen::Vector3d pl = inv.Apply(p);
      const auto [q, d2] = solid_trees[j].Nearest(pl);
      if (q < 0 || d2 > s2) continue;
      const Eigen::Vector3d nq = fragments[j].solid.normals.row(q).transpose();
      const Eigen::Vector3d d = pl - fragments[j].solid.points.row(q).transpose();
      const double depth = d.dot(nq);
      if (depth >= -options.overlap_tolerance_mm) continue;
      if ((d - depth * nq).norm() > options.overlap_lateral_mm) continue;
      ++count;
      if (rows != nullptr) {
        const Eigen::Vector3d nw = poses[j].rotation * nq;
        rows->push_back({p, nw, depth, options.overlap_weight});
      }
    }
  }
  return count;
}

// Rows pulling fragment i's fracture samples (moved by its pose) onto the
// nearest facing fracture sample of another fragment. `inverse_poses`: the
// poses' inverses, computed once per iteration.
void MatingRows(int i, const std::vector<GlobalFragment>& fragments, const std::vector<RigidTransform>& poses,
                const std::vector<RigidTransform>& inverse_poses, const std::vector<KdTree>& fracture_trees,
                const GlobalAlignmentOptions& options, std::vector<Row>* rows) {
  const RigidTransform& pose_i = poses[static_cast<size_t>(i)];
  const double gate2 = options.mating_distance_mm * options.mating_distance_mm;
  const double min_cos = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);
  const OrientedPoints& own = fragments[static_cast<size_t>(i)].fracture;
  for (int k = 0; k < own.size(); ++k) {
    const Eigen::Vector3d p = pose_i.Apply(own.points.row(k).transpose());
    const Eigen::Vector3d np = pose_i.rotation * own.normals.row(k).transpose();
    double best = gate2;
    Row row{};
    bool found = false;
    for (size_t j = 0; j < fragments.size(); ++j) {
      if (static_cast<int>(j) == i || fracture_trees[j].size() == 0) continue;
      const auto [q, d2] = fracture_trees[j].Nearest(inverse_poses[j].Apply(p));
      if (q < 0 || d2 > best) continue;
      // The partner's normal reversed: facing fracture surfaces agree.
      const Eigen::Vector3d nq = -(poses[j].rotation * fragments[j].fracture.normals.row(q).transpose());
      if (np.dot(nq) < min_cos) continue;
      const Eigen::Vector3d qw = poses[j].Apply(fragments[j].fracture.points.row(q).transpose());
      best = d2;
      row = {p, nq, (p - qw).dot(nq), options.mating_weight};
      found = true;
    }
    if (found && ApplySeparationAllowance(options.mating_allowance_mm, row.r)) rows->push_back(row);
  }
}

}  // namespace

Result<GlobalAlignmentResult> GlobalAlignment(const IcpTarget& target, const std::vector<GlobalFragment>& fragments,
                                              const GlobalAlignmentOptions& options, const Progress& progress) {
  if (!(options.max_correspondence_distance_mm > 0) || options.trim_fraction < 0 || options.trim_fraction > 0.9) {
    return MakeError(ErrorCode::kInvalidArgument, "global alignment: max_correspondence_distance_mm > 0, trim in [0, 0.9]");
  }
  const int nf = static_cast<int>(fragments.size());
  GlobalAlignmentResult out;
  out.poses.resize(static_cast<size_t>(nf));
  for (int i = 0; i < nf; ++i) out.poses[static_cast<size_t>(i)] = fragments[static_cast<size_t>(i)].pose;
  std::vector<KdTree> solid_trees;
  solid_trees.reserve(static_cast<size_t>(nf));
  for (const auto& f : fragments) solid_trees.emplace_back(f.solid.points);
  std::vector<KdTree> fracture_trees;
  fracture_trees.reserve(static_cast<size_t>(nf));
  for (const auto& f : fragments) fracture_trees.emplace_back(f.fracture.points);
  const double gate2 = options.max_correspondence_distance_mm * options.max_correspondence_distance_mm;
  const double min_cos = std::cos(options.max_normal_angle_deg * std::numbers::pi / 180.0);
  const bool any_free = std::any_of(fragments.begin(), fragments.end(), [](const GlobalFragment& f) { return !f.fixed; });

  std::vector<Vertices> moved(static_cast<size_t>(nf));
  std::vector<std::vector<Claim>> claims(static_cast<size_t>(nf));
  auto correspond = [&]() {
    tbb::parallel_for(0, nf, [&](int i) {
      const auto& f = fragments[static_cast<size_t>(i)];
      const RigidTransform& t = out.poses[static_cast<size_t>(i)];
      moved[static_cast<size_t>(i)] = (f.outer.points * t.rotation.transpose()).rowwise() + t.translation.transpose();
      auto& c = claims[static_cast<size_t>(i)];
      c.assign(static_cast<size_t>(f.outer.size()), Claim{});
      for (int k = 0; k < f.outer.size(); ++k) {
        const auto [q, d2] = target.tree.Nearest(moved[static_cast<size_t>(i)].row(k).transpose());
        if (q < 0 || d2 > gate2) continue;
        if ((t.rotation * f.outer.normals.row(k).transpose()).dot(target.normals.row(q).transpose()) < min_cos) continue;
        c[static_cast<size_t>(k)] = {q, d2};
      }
    });
    // Unique template correspondences: the closest claim wins (ties: lower
    // fragment, then lower sample index — a fixed, sequential order).
    std::vector<std::pair<double, long>> owner(static_cast<size_t>(target.size()), {std::numeric_limits<double>::infinity(), -1});
    for (int i = 0; i < nf; ++i) {
      const auto& c = claims[static_cast<size_t>(i)];
      for (size_t k = 0; k < c.size(); ++k) {
        if (c[k].target < 0) continue;
        auto& o = owner[static_cast<size_t>(c[k].target)];
        if (c[k].d2 < o.first) o = {c[k].d2, static_cast<long>(i) * (1L << 32) + static_cast<long>(k)};
      }
    }
    for (int i = 0; i < nf; ++i) {
      auto& c = claims[static_cast<size_t>(i)];
      for (size_t k = 0; k < c.size(); ++k) {
        if (c[k].target < 0) continue;
        if (owner[static_cast<size_t>(c[k].target)].second != static_cast<long>(i) * (1L << 32) + static_cast<long>(k)) c[k].target = -1;
      }
    }
  };
  auto penetrating = [&]() {
    int total = 0;
    for (int i = 0; i < nf; ++i) {
      total += PenetrationRows(i, moved[static_cast<size_t>(i)], fragments, out.poses, solid_trees, options, nullptr);
    }
    return total;
  };

  correspond();
  out.penetrating_points_before = penetrating();
  out.stop_reason = any_free ? "max_iterations" : "nothing_to_move";
  for (int iter = 0; any_free && iter < options.max_iterations; ++iter) {
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("global alignment"));
    out.iterations = iter + 1;
    std::vector<RigidTransform> next = out.poses;
    std::vector<double> moved_mm(static_cast<size_t>(nf), 0.0);
    std::vector<RigidTransform> inverse_poses;
    if (options.mating_weight > 0) {
      for (const RigidTransform& t : out.poses) inverse_poses.push_back(t.Inverse());
    }
    tbb::parallel_for(0, nf, [&](int i) {
      const auto& f = fragments[static_cast<size_t>(i)];
      if (f.fixed) return;
      std::vector<Row> rows;
      const auto& c = claims[static_cast<size_t>(i)];
      const Vertices& m = moved[static_cast<size_t>(i)];
      for (size_t k = 0; k < c.size(); ++k) {
        if (c[k].target < 0) continue;
        const Eigen::Vector3d p = m.row(static_cast<Eigen::Index>(k)).transpose();
        const Eigen::Vector3d nq = target.normals.row(c[k].target).transpose();
        rows.push_back({p, nq, (p - target.points.row(c[k].target).transpose()).dot(nq), 1.0});
      }
      if (options.trim_fraction > 0 && rows.size() > 10) {
        const auto keep = static_cast<size_t>(std::ceil((1.0 - options.trim_fraction) * rows.size()));
        std::nth_element(rows.begin(), rows.begin() + static_cast<long>(keep - 1), rows.end(),
                         [](const Row& a, const Row& b) { return std::abs(a.r) < std::abs(b.r); });
        rows.resize(keep);
      }
      if (rows.size() < 12) return;
      if (options.overlap_weight > 0) PenetrationRows(i, m, fragments, out.poses, solid_trees, options, &rows);
      if (options.mating_weight > 0) {
        MatingRows(i, fragments, out.poses, inverse_poses, fracture_trees, options, &rows);
      }
      Eigen::Vector3d center = m.colwise().mean().transpose();
      Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
      for (const Row& r : rows) {
        Eigen::Matrix<double, 6, 1> a;
        a.head<3>() = (r.p - center).cross(r.normal);
        a.tail<3>() = r.normal;
        ata += r.weight * a * a.transpose();
        atb -= r.weight * a * r.r;
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(ata);
      if (eig.eigenvalues()(0) <= 1e-9 * std::max(1.0, eig.eigenvalues()(5))) return;
      const Eigen::Matrix<double, 6, 1> x = ata.ldlt().solve(atb);
      const double angle = x.head<3>().norm();
      const Eigen::Matrix3d dr = angle > 0 ? Eigen::AngleAxisd(angle, x.head<3>() / angle).toRotationMatrix()
                                           : Eigen::Matrix3d::Identity();
      RigidTransform delta;
      delta.rotation = dr;
      delta.translation = center - dr * center + x.tail<3>();
      next[static_cast<size_t>(i)] = delta * out.poses[static_cast<size_t>(i)];
      next[static_cast<size_t>(i)].rotation = NearestRotation(next[static_cast<size_t>(i)].rotation);
      const double radius = (m.rowwise() - center.transpose()).rowwise().norm().maxCoeff();
      moved_mm[static_cast<size_t>(i)] = x.tail<3>().norm() + angle * radius;
    });
    out.poses = std::move(next);
    correspond();
    progress.Report(static_cast<double>(iter + 1) / options.max_iterations, "global alignment");
    if (*std::max_element(moved_mm.begin(), moved_mm.end()) < options.convergence_mm) {
      out.stop_reason = "converged";
      break;
    }
  }
  out.penetrating_points_after = penetrating();
  // Errors with the final unique correspondences.
  double total = 0.0;
  long total_n = 0;
  out.fragment_error_mm.assign(static_cast<size_t>(nf), 0.0);
  for (int i = 0; i < nf; ++i) {
    const auto& c = claims[static_cast<size_t>(i)];
    double sum = 0.0;
    long n = 0;
    for (size_t k = 0; k < c.size(); ++k) {
      if (c[k].target < 0) continue;
      const Eigen::Vector3d p = moved[static_cast<size_t>(i)].row(static_cast<Eigen::Index>(k)).transpose();
      sum += std::abs((p - target.points.row(c[k].target).transpose()).dot(target.normals.row(c[k].target).transpose()));
      ++n;
    }
    out.fragment_error_mm[static_cast<size_t>(i)] = n > 0 ? sum / n : 0.0;
    total += sum;
    total_n += n;
  }
  out.global_error_mm = total_n > 0 ? total / total_n : 0.0;
  return out;
}

}  // namespace fracrecon::solve
