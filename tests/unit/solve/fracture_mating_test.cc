// Fracture mating (decision 0082): a fragment's fracture face pulled onto the
// facing fracture face of a piece in place pins a motion that its outer
// surface, fitted to the template, leaves free.
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "engine/core/mesh_primitives.h"
#include "engine/solve/global_alignment.h"
#include "engine/solve/hypothesis.h"
#include "engine/solve/icp.h"

namespace fracrecon::solve {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// A shaft that is a body of revolution about z (radius 12 mm, half-length
// 40 mm): the template. A fragment is its outer surface between the azimuths
// 0° and 90° and heights 0..20 mm, cut from the base along the half-plane
// y = 0, x > 0. Its fracture face there points to -y; the base's face on the
// same plane points to +y.
struct Shaft {
  OrientedPoints template_points;
  OrientedPoints fragment_outer;
  OrientedPoints fragment_fracture;
  OrientedPoints base_fracture;
};

Shaft MakeShaft() {
  Mesh m = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 5);
  for (int v = 0; v < m.VertexCount(); ++v) {
    const Eigen::Vector3d u = m.vertices.row(v).transpose();
    m.vertices.row(v) = Eigen::Vector3d(12.0 * u.x(), 12.0 * u.y(), 40.0 * u.z()).transpose();
  }
  m.normals = VertexNormals(m);
  Shaft s;
  s.template_points = MeshOrientedPoints(m, 0.0);
  std::vector<int> patch;
  for (int v = 0; v < s.template_points.size(); ++v) {
    const Eigen::Vector3d p = s.template_points.points.row(v).transpose();
    const double azimuth = std::atan2(p.y(), p.x());
    if (p.z() >= 0 && p.z() <= 20 && azimuth >= 0 && azimuth <= 90 * kRad) patch.push_back(v);
  }
  s.fragment_outer = SelectPoints(s.template_points, patch);
  const int rows = 21, cols = 8;
  s.fragment_fracture.points.resize(rows * cols, 3);
  s.fragment_fracture.normals.resize(rows * cols, 3);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      s.fragment_fracture.points.row(i * cols + j) << 4.0 + j, 0.0, i;
      s.fragment_fracture.normals.row(i * cols + j) << 0.0, -1.0, 0.0;
    }
  }
  s.base_fracture = s.fragment_fracture;
  s.base_fracture.normals.col(1).setConstant(1.0);
  return s;
}

// The base's fracture face as a mating target: normals reversed, as
// solve.cc's MatingTarget builds it.
IcpTarget MatingTargetOf(const OrientedPoints& base_fracture) {
  return IcpTarget(base_fracture.points, -base_fracture.normals);
}

RigidTransform Rolled(double degrees) {
  return RigidTransform::RotationAbout(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), degrees * kRad);
}

double RollDegrees(const RigidTransform& t) { return AngleBetween(t, RigidTransform::Identity()) / kRad; }

TEST(FractureMating, AnIcpTermOnTheNeighboursFracturePinsTheRollAndStaysOutOfTheFigures) {
  const Shaft s = MakeShaft();
  const IcpTarget shaft(s.template_points.points, s.template_points.normals);
  const IcpTarget mating = MatingTargetOf(s.base_fracture);
  const IcpOptions o{.max_iterations = 100, .max_correspondence_distance_mm = 4.0};
  const IcpResult alone = PointToPlaneIcp(s.fragment_outer, shaft, Rolled(6), o);
  EXPECT_GT(RollDegrees(alone.transform), 5.0);  // the template alone leaves the roll
  const IcpResult mated = PointToPlaneIcp(
      {IcpTerm{&s.fragment_outer, &shaft, nullptr},
       IcpTerm{.source = &s.fragment_fracture, .target = &mating, .weight = 1.0, .in_stats = false}},
      Rolled(6), o);
  EXPECT_LT(RollDegrees(mated.transform), 0.2);
  EXPECT_LT(mated.transform.translation.norm(), 0.2);
  // The term's own gate, tighter than the 0.4-1.2 mm the roll put between the
  // faces: no pair, and the roll stays.
  const IcpResult gated = PointToPlaneIcp(
      {IcpTerm{&s.fragment_outer, &shaft, nullptr},
       IcpTerm{.source = &s.fragment_fracture, .target = &mating, .max_distance_mm = 0.3, .in_stats = false}},
      Rolled(6), o);
  EXPECT_GT(RollDegrees(gated.transform), 5.0);
  // Only the outer samples are in the figures.
  EXPECT_LE(mated.stats.inliers, s.fragment_outer.size());
  EXPECT_GT(mated.stats.inlier_fraction, 0.99);
  EXPECT_LE(mated.stats.inlier_fraction, 1.0);
}

TEST(FractureMating, FacesApartByLessThanTheAllowanceAreNotPulledShut) {
  Shaft s = MakeShaft();
  // At the truth the base's face lies 0.5 mm off the fragment's (the lucent
  // line of the break).
  s.base_fracture.points.col(1).setConstant(-0.5);
  const IcpTarget shaft(s.template_points.points, s.template_points.normals);
  const IcpTarget mating = MatingTargetOf(s.base_fracture);
  const IcpOptions o{.max_iterations = 100, .max_correspondence_distance_mm = 4.0};
  const auto run = [&](double allowance) {
    return PointToPlaneIcp(
        {IcpTerm{&s.fragment_outer, &shaft, nullptr}, IcpTerm{.source = &s.fragment_fracture,
                                                              .target = &mating,
                                                              .separation_allowance_mm = allowance,
                                                              .in_stats = false}},
        RigidTransform::Identity(), o);
  };
  EXPECT_GT(RollDegrees(run(0.0).transform), 1.0);   // pulled shut: the piece rolls onto the base's face
  EXPECT_LT(RollDegrees(run(1.0).transform), 1e-6);  // within the allowance: it stays at the truth
}

TEST(FractureMating, TermWeightsSetTheBalanceBetweenDisagreeingTargets) {
  const Mesh ball = MakeIcosphere(Eigen::Vector3d::Zero(), 10.0, 4);
  const OrientedPoints p = MeshOrientedPoints(ball, 0.0);
  const IcpTarget at_zero(p.points, p.normals);
  const Vertices lifted = p.points.rowwise() + Eigen::RowVector3d(0.0, 0.0, 1.0);
  const IcpTarget at_one(lifted, p.normals);
  const IcpOptions o{.max_iterations = 100, .max_correspondence_distance_mm = 3.0, .trim_fraction = 0.0};
  for (const double w : {1.0, 3.0}) {
    const IcpResult r = PointToPlaneIcp(
        {IcpTerm{&p, &at_zero, nullptr}, IcpTerm{.source = &p, .target = &at_one, .weight = w}},
        RigidTransform::Identity(), o);
    EXPECT_NEAR(r.transform.translation.z(), w / (1.0 + w), 0.03) << "weight " << w;
    EXPECT_NEAR(r.transform.translation.head<2>().norm(), 0.0, 0.02);
  }
}

TEST(FractureMating, TheStagedTestRefinesOntoTheNeighbourWhenGivenOne) {
  const Shaft s = MakeShaft();
  const IcpTarget shaft(s.template_points.points, s.template_points.normals);
  const IcpTarget mating = MatingTargetOf(s.base_fracture);
  StagedTestOptions o;
  o.thresholds_mm = {4.0, 2.0, 1.0};
  const HypothesisOutcome plain = TestHypothesis(Rolled(6), s.fragment_outer, shaft, nullptr, o);
  ASSERT_TRUE(plain.passed);
  EXPECT_GT(RollDegrees(plain.pose), 5.0);
  o.mating_source = &s.fragment_fracture;
  o.mating_target = &mating;
  o.mating_weight = 1.0;
  const HypothesisOutcome mated = TestHypothesis(Rolled(6), s.fragment_outer, shaft, nullptr, o);
  ASSERT_TRUE(mated.passed);
  EXPECT_LT(RollDegrees(mated.pose), 0.2);
  // Far from the neighbour (half a turn away) no pair is made: as without it.
  const HypothesisOutcome far = TestHypothesis(Rolled(180), s.fragment_outer, shaft, nullptr, o);
  o.mating_weight = 0.0;
  const HypothesisOutcome far_plain = TestHypothesis(Rolled(180), s.fragment_outer, shaft, nullptr, o);
  EXPECT_NEAR(AngleBetween(far.pose, far_plain.pose) / kRad, 0.0, 0.01);
  EXPECT_NEAR((far.pose.translation - far_plain.pose.translation).norm(), 0.0, 0.01);
}

// A cylinder sampled on a grid of 2° by 1 mm (radius 12 mm, z from -40 to
// 40): a half turn about its axis maps the grid onto itself, so a patch fits
// it exactly at both rolls; only its fracture face tells them apart.
OrientedPoints GridCylinder() {
  const int around = 180, along = 81;
  OrientedPoints c;
  c.points.resize(around * along, 3);
  c.normals.resize(around * along, 3);
  for (int i = 0; i < around; ++i) {
    const double a = 2.0 * i * kRad;
    for (int k = 0; k < along; ++k) {
      c.points.row(i * along + k) << 12.0 * std::cos(a), 12.0 * std::sin(a), k - 40.0;
      c.normals.row(i * along + k) << std::cos(a), std::sin(a), 0.0;
    }
  }
  return c;
}

TEST(FractureMating, TheMatedFractionCountsFacingFracturePairsWithinTheGate) {
  const Shaft s = MakeShaft();
  const IcpTarget mating = MatingTargetOf(s.base_fracture);
  EXPECT_DOUBLE_EQ(MatedFraction(RigidTransform::Identity(), s.fragment_fracture, mating, 1.0), 1.0);
  // Half a turn away the face is on the other side of the axis.
  EXPECT_DOUBLE_EQ(MatedFraction(Rolled(180), s.fragment_fracture, mating, 1.0), 0.0);
  // Moved 1.5 mm off the base's face: outside a 1 mm gate, inside a 2 mm one.
  RigidTransform apart;
  apart.translation = Eigen::Vector3d(0.0, -1.5, 0.0);
  EXPECT_DOUBLE_EQ(MatedFraction(apart, s.fragment_fracture, mating, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(MatedFraction(apart, s.fragment_fracture, mating, 2.0), 1.0);
  // Touching but not facing (the base's normals not reversed): no mate.
  const IcpTarget same_way(s.base_fracture.points, s.base_fracture.normals);
  EXPECT_DOUBLE_EQ(MatedFraction(RigidTransform::Identity(), s.fragment_fracture, same_way, 1.0), 0.0);
}

TEST(FractureMating, OfTwoPosesThatFitTheTemplateAlikeTheMatedOneIsTakenWithTheMatingMargin) {
  const Shaft s = MakeShaft();
  const OrientedPoints cylinder = GridCylinder();
  const IcpTarget target(cylinder.points, cylinder.normals);
  std::vector<int> patch;
  for (int v = 0; v < cylinder.size(); ++v) {
    const Eigen::Vector3d p = cylinder.points.row(v).transpose();
    const double azimuth = std::atan2(p.y(), p.x());
    if (p.z() >= 0 && p.z() <= 20 && azimuth >= 1 * kRad && azimuth <= 89 * kRad) patch.push_back(v);
  }
  // The patch's samples 0.3 mm proud of the cylinder, so that both rolls fit
  // with the same non-zero error (the ambiguity ratio compares errors).
  OrientedPoints outer = SelectPoints(cylinder, patch);
  outer.points.leftCols(2) *= 12.3 / 12.0;
  const IcpTarget mating = MatingTargetOf(s.base_fracture);
  StagedTestOptions o;
  o.thresholds_mm = {4.0, 2.0, 1.0};
  o.ambiguity_distance_mm = 2.0;
  o.mating_source = &s.fragment_fracture;
  o.mating_target = &mating;
  o.mating_weight = 0.5;
  // The half turn comes first and fits as well: without the margin the piece is ambiguous.
  const std::vector<RigidTransform> poses = {Rolled(180), RigidTransform::Identity()};
  const HypothesisSearch tied = TestHypothesesInOrder(poses, outer, target, nullptr, o);
  EXPECT_FALSE(tied.placed);
  EXPECT_TRUE(tied.ambiguous);
  EXPECT_NE(tied.why.find("mated 0.00 and 1.00"), std::string::npos) << tied.why;
  o.ambiguity_mating_margin = 0.2;
  const HypothesisSearch told = TestHypothesesInOrder(poses, outer, target, nullptr, o);
  ASSERT_TRUE(told.placed) << told.why;
  EXPECT_LT(RollDegrees(told.outcome.pose), 0.2);
  EXPECT_DOUBLE_EQ(told.outcome.mated_fraction, 1.0);
  EXPECT_NE(told.dismissed_rival_note.find("mated 0.00 against 1.00"), std::string::npos)
      << told.dismissed_rival_note;
  // Without mating there is no mated fraction, and the margin cannot tell them apart.
  o.mating_weight = 0.0;
  const HypothesisSearch blind = TestHypothesesInOrder(poses, outer, target, nullptr, o);
  EXPECT_TRUE(blind.ambiguous);
  EXPECT_DOUBLE_EQ(blind.outcome.mated_fraction, -1.0);
}

TEST(FractureMating, GlobalAlignmentPullsAFreePieceOntoTheFixedBasesFractureFace) {
  const Shaft s = MakeShaft();
  const IcpTarget shaft(s.template_points.points, s.template_points.normals);
  // The base: the template's surface below z = -5 (fixed), with the fracture face.
  std::vector<int> below;
  for (int v = 0; v < s.template_points.size(); ++v) {
    if (s.template_points.points(v, 2) < -5) below.push_back(v);
  }
  const OrientedPoints base_outer = SelectPoints(s.template_points, below);
  const GlobalFragment base{base_outer, base_outer, RigidTransform::Identity(), true, s.base_fracture};
  const GlobalFragment piece{s.fragment_outer, s.fragment_outer, Rolled(5), false, s.fragment_fracture};
  GlobalAlignmentOptions o{
      .max_iterations = 60, .max_correspondence_distance_mm = 3.0, .overlap_weight = 0.0};
  const auto plain = GlobalAlignment(shaft, {base, piece}, o);
  ASSERT_TRUE(plain.ok());
  EXPECT_GT(RollDegrees(plain->poses[1]), 4.0);
  o.mating_weight = 1.0;
  o.mating_distance_mm = 3.0;
  const auto mated = GlobalAlignment(shaft, {base, piece}, o);
  ASSERT_TRUE(mated.ok());
  EXPECT_LT(RollDegrees(mated->poses[1]), 0.2);
  EXPECT_TRUE(mated->poses[0].ToMatrix4().isApprox(Eigen::Matrix4d::Identity()));  // the base stays
}

}  // namespace
}  // namespace fracrecon::solve
