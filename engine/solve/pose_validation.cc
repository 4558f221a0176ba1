#include "engine/solve/pose_validation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Dense>

namespace fracrecon::solve {

WeakestMode WeakestFitMode(const OrientedPoints& source, const IcpTarget& target, const RigidTransform& pose,
                           double gate_mm, double noise_floor_mm, const std::vector<uint8_t>* excluded) {
  WeakestMode mode;
  mode.slide_mm = std::numeric_limits<double>::infinity();
  const double gate2 = gate_mm * gate_mm;
  std::vector<Eigen::Vector3d> ps, ns;
  std::vector<double> rs;
  for (int i = 0; i < source.size(); ++i) {
    const Eigen::Vector3d p = pose.Apply(source.points.row(i).transpose());
    const auto [j, d2] = target.tree.Nearest(p);
    if (j < 0 || d2 > gate2) continue;
    if (excluded != nullptr && (*excluded)[static_cast<size_t>(j)] != 0) continue;
    const Eigen::Vector3d n = target.normals.row(j).transpose();
    ps.push_back(p);
    ns.push_back(n);
    rs.push_back((p - target.points.row(j).transpose()).dot(n));
  }
  const size_t m = ps.size();
  if (m < 6) return mode;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : ps) c += p;
  c /= static_cast<double>(m);
  double r2 = 0.0, res2 = 0.0;
  for (size_t k = 0; k < m; ++k) {
    r2 += (ps[k] - c).squaredNorm();
    res2 += rs[k] * rs[k];
  }
  const double radius = std::sqrt(r2 / static_cast<double>(m));
  if (!(radius > 0)) return mode;
  // Rows [((p - c) × n) / radius, n].
  Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
  for (size_t k = 0; k < m; ++k) {
    Eigen::Matrix<double, 6, 1> a;
    a.head<3>() = (ps[k] - c).cross(ns[k]) / radius;
    a.tail<3>() = ns[k];
    ata += a * a.transpose();
  }
  ata /= static_cast<double>(m);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(ata);
  mode.valid = true;
  mode.center = c;
  mode.radius = radius;
  mode.direction = eig.eigenvectors().col(0);
  const double lambda = eig.eigenvalues()(0);
  const double sigma = std::max(noise_floor_mm, std::sqrt(res2 / static_cast<double>(m)));
  if (lambda > 1e-12) mode.slide_mm = sigma / std::sqrt(lambda);
  return mode;
}

RigidTransform StepAlong(const WeakestMode& mode, double step_mm) {
  if (!mode.valid) return RigidTransform::Identity();
  const Eigen::Vector3d omega = mode.direction.head<3>() * (step_mm / mode.radius);
  const double angle = omega.norm();
  RigidTransform t = angle > 0 ? RigidTransform::RotationAbout(mode.center, omega / angle, angle)
                               : RigidTransform::Identity();
  t.translation += mode.direction.tail<3>() * step_mm;
  return t;
}

double WeakestSlideMm(const OrientedPoints& source, const IcpTarget& target, const RigidTransform& pose,
                      double gate_mm, double noise_floor_mm, const std::vector<uint8_t>* excluded) {
  return WeakestFitMode(source, target, pose, gate_mm, noise_floor_mm, excluded).slide_mm;
}

std::vector<uint8_t> ContactFlags(const RigidTransform& pose, const OrientedPoints& fracture,
                                  const std::vector<SolidNeighbour>& neighbours, double distance_mm) {
  std::vector<uint8_t> touching(static_cast<size_t>(fracture.size()), 0);
  std::vector<RigidTransform> inverse;
  for (const SolidNeighbour& n : neighbours) inverse.push_back(n.pose.Inverse());
  const double contact2 = distance_mm * distance_mm;
  for (int i = 0; i < fracture.size(); ++i) {
    const Eigen::Vector3d p = pose.Apply(fracture.points.row(i).transpose());
    for (size_t j = 0; j < neighbours.size(); ++j) {
      const SolidNeighbour& n = neighbours[j];
      if (n.tree == nullptr || n.tree->size() == 0) continue;
      const auto [q, d2] = n.tree->Nearest(inverse[j].Apply(p));
      if (q >= 0 && d2 <= contact2) {
        touching[static_cast<size_t>(i)] = 1;
        break;
      }
    }
  }
  return touching;
}

double FlagShare(const std::vector<uint8_t>& flags) {
  if (flags.empty()) return 0.0;
  return static_cast<double>(std::count(flags.begin(), flags.end(), uint8_t{1})) / static_cast<double>(flags.size());
}

double ContactFraction(const RigidTransform& pose, const OrientedPoints& fracture,
                       const std::vector<SolidNeighbour>& neighbours, double distance_mm) {
  return FlagShare(ContactFlags(pose, fracture, neighbours, distance_mm));
}

PoseValidation ValidatePose(const RigidTransform& pose, const PoseValidationInput& input,
                            const OrientedPoints& outer_samples, const IcpTarget& target,
                            const PoseValidationOptions& options) {
  PoseValidation v;
  v.checked = true;
  std::vector<RigidTransform> inverse;  // template frame → each neighbour's frame
  inverse.reserve(input.neighbours.size());
  for (const SolidNeighbour& n : input.neighbours) inverse.push_back(n.pose.Inverse());
  // Overlap with the placed pieces.
  if (input.body != nullptr && input.body->size() > 0 && !input.neighbours.empty()) {
    const double depth_max2 = options.max_depth_mm * options.max_depth_mm;
    const double cos45 = std::sqrt(0.5);
    int inside = 0;
    for (int i = 0; i < input.body->size(); ++i) {
      const Eigen::Vector3d p = pose.Apply(input.body->points.row(i).transpose());
      for (size_t j = 0; j < input.neighbours.size(); ++j) {
        const SolidNeighbour& n = input.neighbours[j];
        if (n.tree == nullptr || n.tree->size() == 0) continue;
        const Eigen::Vector3d pl = inverse[j].Apply(p);
        const auto [q, d2] = n.tree->Nearest(pl);
        if (q < 0 || d2 > depth_max2) continue;
        const Eigen::Vector3d d = pl - n.points->points.row(q).transpose();
        const double depth = -d.dot(n.points->normals.row(q).transpose());  // > 0 behind the surface
        if (depth > options.contact_tolerance_mm && depth >= cos45 * std::sqrt(d2)) {
          ++inside;
          break;
        }
      }
    }
    v.overlap_fraction = static_cast<double>(inside) / input.body->size();
  }
  // Fracture faces against the placed pieces: a reduced fragment's fracture
  // surface meets its neighbours' across the fracture line.
  if (input.fracture != nullptr && input.fracture->size() > 0 && !input.neighbours.empty()) {
    v.contact_fraction = ContactFraction(pose, *input.fracture, input.neighbours, options.contact_distance_mm);
  }
  // Fracture faces beyond the template surface.
  if (input.fracture != nullptr && input.fracture->size() > 0 && target.size() > 0) {
    int outside = 0;
    for (int i = 0; i < input.fracture->size(); ++i) {
      const Eigen::Vector3d p = pose.Apply(input.fracture->points.row(i).transpose());
      const auto [q, d2] = target.tree.Nearest(p);
      if (q < 0) continue;
      const double h = (p - target.points.row(q).transpose()).dot(target.normals.row(q).transpose());
      if (h > options.outside_tolerance_mm) ++outside;
    }
    v.outside_fraction = static_cast<double>(outside) / input.fracture->size();
  }
  v.slide_mm =
      WeakestSlideMm(outer_samples, target, pose, options.slide_gate_mm, options.slide_noise_floor_mm);
  if (v.overlap_fraction > options.max_overlap_fraction) {
    v.failed = "overlap";
  } else if (v.outside_fraction > options.max_outside_fraction) {
    v.failed = "outside";
  } else if (options.max_slide_mm > 0 && v.slide_mm > options.max_slide_mm) {
    v.failed = "slide";
  }
  v.passed = v.failed.empty();
  return v;
}

}  // namespace fracrecon::solve
