#include "engine/solve/icp.h"

#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "tests/unit/solve/synthetic_fracture.h"

namespace fracrecon::solve {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

TEST(Icp, ConvergesFromTenDegreesAndFiveMillimetres) {
  const Mesh bone = testing::MakeSyntheticBone(4);
  const OrientedPoints all = MeshOrientedPoints(bone, 2.0);
  const IcpTarget target(all.points, all.normals);
  // The source: the distal third of the surface.
  std::vector<int> distal;
  for (int v = 0; v < all.size(); ++v) {
    if (all.points(v, 2) < -15) distal.push_back(v);
  }
  const OrientedPoints source = SelectPoints(all, distal);
  const Eigen::Vector3d c = source.points.colwise().mean().transpose();
  RigidTransform offset = RigidTransform::RotationAbout(c, Eigen::Vector3d(1, 2, 0.5).normalized(), 10 * kRad);
  offset.translation += Eigen::Vector3d(3, -4, 0);  // 5 mm
  const IcpResult r = PointToPlaneIcp(source, target, offset, {.max_iterations = 100, .max_correspondence_distance_mm = 10.0});
  EXPECT_EQ(r.stop_reason, IcpStopReason::kConverged) << IcpStopReasonName(r.stop_reason);
  EXPECT_LT(AngleBetween(r.transform, RigidTransform::Identity()) / kRad, 0.05);
  EXPECT_LT(r.transform.translation.norm(), 0.05);
  EXPECT_LT(r.stats.mean_abs_distance_mm, 1e-3);
  EXPECT_GT(r.stats.inlier_fraction, 0.99);
  EXPECT_GT(r.iterations, 1);
}

TEST(Icp, ReportsWhyItStopped) {
  const Mesh bone = testing::MakeSyntheticBone(3);
  const OrientedPoints all = MeshOrientedPoints(bone, 0.0);
  const IcpTarget target(all.points, all.normals);
  // Far away: nothing within the gate.
  const IcpResult far = PointToPlaneIcp(all, target, RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitX(), 0.0,
                                                                                  Eigen::Vector3d(500, 0, 0)));
  EXPECT_EQ(far.stop_reason, IcpStopReason::kTooFewCorrespondences);
  EXPECT_EQ(far.stats.inliers, 0);
  // A flat patch on a plane can slide: singular normal equations.
  OrientedPoints plane;
  plane.points.resize(400, 3);
  plane.normals.resize(400, 3);
  for (int i = 0; i < 400; ++i) {
    plane.points.row(i) << i % 20, i / 20, 0.0;
    plane.normals.row(i) << 0, 0, 1;
  }
  const IcpTarget flat(plane.points, plane.normals);
  const IcpResult slide = PointToPlaneIcp(plane, flat, RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitX(), 0.0,
                                                                                    Eigen::Vector3d(0.2, 0.1, 0.5)));
  EXPECT_EQ(slide.stop_reason, IcpStopReason::kDegenerate);
  // Too few iterations to converge from far off.
  const IcpResult short_run = PointToPlaneIcp(all, target, RigidTransform::RotationAbout(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 8 * kRad),
                                              {.max_iterations = 1, .max_correspondence_distance_mm = 10.0});
  EXPECT_EQ(short_run.stop_reason, IcpStopReason::kMaxIterations);
  EXPECT_EQ(short_run.iterations, 1);
}

TEST(Icp, IgnoresExcludedTargets) {
  const Mesh bone = testing::MakeSyntheticBone(3);
  const OrientedPoints all = MeshOrientedPoints(bone, 0.0);
  const IcpTarget target(all.points, all.normals);
  std::vector<uint8_t> excluded(static_cast<size_t>(all.size()), 0);
  for (int v = 0; v < all.size(); ++v) excluded[static_cast<size_t>(v)] = all.points(v, 2) > 0 ? 1 : 0;
  const AlignmentStats s = EvaluateAlignment(all, target, RigidTransform::Identity(), 1.0, &excluded);
  EXPECT_EQ(s.inliers, all.size());
  int upper = 0;
  for (const uint8_t e : excluded) upper += e;
  EXPECT_EQ(s.excluded, upper);
  EXPECT_NEAR(s.excluded_fraction, static_cast<double>(upper) / all.size(), 1e-12);
}

// A shaft that is a body of revolution leaves the roll about its axis free;
// a second body off the axis (the fibula beside the tibia), matched to its
// own counterpart in the same fit, pins it.
TEST(Icp, ASecondBodyOffTheAxisPinsTheRollABodyOfRevolutionLeavesFree) {
  Mesh shaft = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  Mesh rod = shaft;
  for (int v = 0; v < shaft.VertexCount(); ++v) {
    const Eigen::Vector3d u = shaft.vertices.row(v).transpose();
    shaft.vertices.row(v) = Eigen::Vector3d(12.0 * u.x(), 12.0 * u.y(), 40.0 * u.z()).transpose();
    rod.vertices.row(v) = Eigen::Vector3d(22.0 + 3.0 * u.x(), 3.0 * u.y(), 35.0 * u.z()).transpose();
  }
  shaft.normals = VertexNormals(shaft);
  rod.normals = VertexNormals(rod);
  const OrientedPoints s = MeshOrientedPoints(shaft, 0.0), f = MeshOrientedPoints(rod, 0.0);
  const IcpTarget shaft_target(s.points, s.normals), rod_target(f.points, f.normals);
  const RigidTransform rolled = RigidTransform::RotationAbout(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 8 * kRad);
  const IcpOptions o{.max_iterations = 100, .max_correspondence_distance_mm = 6.0};
  const IcpResult alone = PointToPlaneIcp(s, shaft_target, rolled, o);
  EXPECT_GT(AngleBetween(alone.transform, RigidTransform::Identity()) / kRad, 4.0);  // the roll stays
  const IcpResult both = PointToPlaneIcp({IcpTerm{&s, &shaft_target, nullptr}, IcpTerm{&f, &rod_target, nullptr}}, rolled, o);
  EXPECT_LT(AngleBetween(both.transform, RigidTransform::Identity()) / kRad, 0.1);
  EXPECT_LT(both.transform.translation.norm(), 0.05);
  EXPECT_EQ(both.stats.inliers, s.size() + f.size());
  EXPECT_LT(both.stats.mean_abs_distance_mm, 0.01);
  // Each term pairs only with its own target: the shaft alone as one term of
  // two gives the single-term result exactly.
  const OrientedPoints none;
  const IcpResult one = PointToPlaneIcp({IcpTerm{&s, &shaft_target, nullptr}, IcpTerm{&none, &rod_target, nullptr}}, rolled, o);
  EXPECT_TRUE(one.transform.ToMatrix4().isApprox(alone.transform.ToMatrix4(), 1e-12));
}

}  // namespace
}  // namespace fracrecon::solve
