#include "engine/classify/intensity_profile.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "engine/classify/profile_features.h"
#include "engine/core/mesh_primitives.h"

namespace fracrecon::classify {
namespace {

// HU = 10 * x_mm over a grid with non-unit spacing and an offset origin.
Volume RampVolume() {
  ImageGeometry g;
  g.size = Eigen::Vector3i(40, 30, 20);
  g.spacing_mm = Eigen::Vector3d(0.5, 0.8, 1.2);
  g.origin_mm = Eigen::Vector3d(-10, -12, -12);
  Volume v(g);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i)
        v.at(i, j, k) = static_cast<int16_t>(std::lround(10.0 * g.IndexToWorld(Eigen::Vector3d(i, j, k)).x()));
  return v;
}

TEST(SampleTrilinear, IsExactOnALinearField) {
  const Volume v = RampVolume();
  for (double x : {-7.3, -1.0, 0.0, 2.26, 8.9}) {
    EXPECT_NEAR(SampleTrilinear(v, Eigen::Vector3d(x, 1.7, -3.3)), 10.0 * x, 1e-9) << x;
  }
  // Beyond the grid the border is read (clamped).
  EXPECT_NEAR(SampleTrilinear(v, Eigen::Vector3d(50.0, 0, 0)), 10.0 * 9.5, 1e-9);
}

TEST(SampleFaceProfiles, FollowsInwardNormals) {
  const Volume v = RampVolume();
  // Radius 3: every sample (|t| <= 6 mm) stays inside the ramp's grid.
  const Mesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 3.0, 2);
  ProfileOptions o;
  const FaceProfiles p = SampleFaceProfiles(sphere, v, o);
  ASSERT_EQ(p.hu.rows(), sphere.TriangleCount());
  ASSERT_EQ(p.hu.cols(), o.SampleCount());
  EXPECT_EQ(o.SampleCount(), 23);
  EXPECT_NEAR(o.DepthAt(o.ZeroIndex()), 0.0, 1e-12);
  for (int f = 0; f < sphere.TriangleCount(); ++f) {
    const double nx = p.normals(f, 0), cx = p.centroids(f, 0);
    EXPECT_NEAR(p.normals.row(f).norm(), 1.0, 1e-9);
    // Outward normal: points away from the centre.
    EXPECT_GT(p.normals.row(f).dot(p.centroids.row(f)), 0.0);
    for (int s = 0; s < o.SampleCount(); ++s) {
      EXPECT_NEAR(p.hu(f, s), 10.0 * (cx - o.DepthAt(s) * nx), 0.51);  // int16 rounding
    }
  }
}

TEST(ProfileFeatures, ReadTheLayer) {
  ProfileOptions o;
  Eigen::MatrixXf hu = Eigen::MatrixXf::Constant(1, o.SampleCount(), 50.0f);
  // Dense layer 0.5..1.0 mm deep, cancellous beneath, a partner bone at -3 mm.
  for (int s = 0; s < o.SampleCount(); ++s) {
    const double t = o.DepthAt(s);
    if (t >= 0.0) hu(0, s) = 300.0f;
    if (t >= 0.5 && t <= 1.0) hu(0, s) = 1200.0f;
    if (std::abs(t + 3.0) < 0.01) hu(0, s) = 900.0f;
  }
  const FeatureMatrix x = ComputeProfileFeatures(hu, o);
  EXPECT_DOUBLE_EQ(x(0, kPeakIn), 1200.0);
  EXPECT_DOUBLE_EQ(x(0, kPeakDepth), 0.5);
  EXPECT_DOUBLE_EQ(x(0, kDeepMean), 300.0);
  EXPECT_DOUBLE_EQ(x(0, kOutsideMax), 900.0);
  EXPECT_DOUBLE_EQ(x(0, kOutsideNear), 50.0);
  EXPECT_DOUBLE_EQ(x(0, kAt05), 1200.0);
  EXPECT_DOUBLE_EQ(x(0, kAt20), 300.0);
  EXPECT_NEAR(x(0, kLayerMean), (2 * 1200.0 + 4 * 300.0) / 6.0, 1e-9);
}

// HU = 50 for x < edge, 1000 beyond, blurred over ~1 mm by a linear ramp:
// the steepest rise is at the edge.
Volume StepVolume(double edge_x_mm) {
  ImageGeometry g;
  g.size = Eigen::Vector3i(60, 10, 10);
  g.spacing_mm = Eigen::Vector3d(0.25, 1.0, 1.0);
  g.origin_mm = Eigen::Vector3d(-7.5, -5, -5);
  Volume v(g);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const double x = g.IndexToWorld(Eigen::Vector3d(i, j, k)).x();
        const double w = std::clamp((x - edge_x_mm) / 1.0 + 0.5, 0.0, 1.0);
        v.at(i, j, k) = static_cast<int16_t>(std::lround(50.0 + 950.0 * (0.5 - 0.5 * std::cos(w * 3.14159265358979))));
      }
  return v;
}

TEST(LocateEdge, FindsTheSteepestRiseWithinTheWindow) {
  for (double edge : {-0.8, -0.3, 0.0, 0.4, 1.1}) {
    const Volume v = StepVolume(edge);
    // From x = 0 looking along +x (inward): the edge lies `edge` mm deep.
    EXPECT_NEAR(LocateEdge(v, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 1.5), edge, 0.1) << edge;
  }
  const Volume v = StepVolume(0.6);
  // No search window: no shift; an edge beyond the window: clamped to it.
  EXPECT_DOUBLE_EQ(LocateEdge(v, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 0.0), 0.0);
  EXPECT_LE(std::abs(LocateEdge(v, Eigen::Vector3d(-3, 0, 0), Eigen::Vector3d(1, 0, 0), 1.5)), 1.5);
  // Looking the other way HU only falls: no edge, no shift.
  EXPECT_DOUBLE_EQ(LocateEdge(v, Eigen::Vector3d(0.6, 0, 0), Eigen::Vector3d(-1, 0, 0), 1.5), 0.0);
}

TEST(SampleFaceProfiles, AlignedProfilesStartAtTheEdge) {
  // A plane at x = 0 with outward normal -x (inward +x) over an edge at
  // x = 0.7: aligned depths are measured from the edge.
  const Volume v = StepVolume(0.7);
  Mesh plane;
  plane.vertices.resize(3, 3);
  plane.vertices << 0, -1, -1, 0, 2, -1, 0, -1, 2;
  plane.triangles.resize(1, 3);
  plane.triangles << 0, 2, 1;  // outward normal -x
  ProfileOptions o;
  o.align_to_edge = true;
  const FaceProfiles p = SampleFaceProfiles(plane, v, o);
  ASSERT_EQ(p.hu.rows(), 1);
  ASSERT_LT(p.normals(0, 0), 0.0);
  EXPECT_NEAR(p.edge_offset_mm(0), 0.7, 0.1);
  EXPECT_NEAR(p.hu(0, o.ZeroIndex()), 525.0, 40.0);  // half-way up the edge
  o.align_to_edge = false;
  const FaceProfiles q = SampleFaceProfiles(plane, v, o);
  EXPECT_FLOAT_EQ(q.edge_offset_mm(0), 0.0f);
  EXPECT_LT(q.hu(0, o.ZeroIndex()), 200.0);
}

}  // namespace
}  // namespace fracrecon::classify
