#include "engine/partition/partition.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "engine/core/mesh_primitives.h"
#include "engine/partition/mesh_adjacency.h"
#include "tests/unit/partition/test_meshes.h"

namespace fracrecon::partition {
namespace {

// Which box side (0..5) a face lies on, from its normal.
int BoxSide(const Mesh& m, const Vertices& normals, int f) {
  (void)m;
  Eigen::Index axis = 0;
  normals.row(f).cwiseAbs().maxCoeff(&axis);
  return static_cast<int>(axis) * 2 + (normals(f, axis) > 0 ? 1 : 0);
}

TEST(MeshAdjacency, ClosedBoxHasSymmetricNeighboursAndNoBoundary) {
  const Mesh box = testing::MakeGridBox(Eigen::Vector3d::Zero(), Eigen::Vector3d(10, 10, 10), 4);
  ASSERT_TRUE(IsClosed(box));
  const FaceNeighbours nb = ComputeFaceNeighbours(box);
  for (int f = 0; f < box.TriangleCount(); ++f) {
    for (int e = 0; e < 3; ++e) {
      const int g = nb(f, e);
      ASSERT_GE(g, 0) << "face " << f << " edge " << e;
      EXPECT_TRUE(nb(g, 0) == f || nb(g, 1) == f || nb(g, 2) == f);
    }
  }
}

TEST(MeshAdjacency, OpenEdgeHasNoNeighbour) {
  Mesh m;
  m.vertices = Vertices(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  m.triangles = Triangles(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  const FaceNeighbours nb = ComputeFaceNeighbours(m);
  EXPECT_EQ((nb.array() >= 0).count(), 2);  // only the shared diagonal (0, 2)
  EXPECT_EQ(nb(0, 2), 1);
  EXPECT_EQ(nb(1, 0), 0);
}

TEST(PartitionSurface, BoxSplitsIntoItsSixSidesWithoutCrossingEdges) {
  const Mesh box = testing::MakeGridBox(Eigen::Vector3d::Zero(), Eigen::Vector3d(20, 20, 20), 20);
  auto p = PartitionSurface(box);
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  const Vertices normals = FaceNormals(box);
  // Every face belongs to one patch; each patch lies on one side (a patch
  // never crosses a crease) and each side is one patch.
  ASSERT_EQ(p->face_patch.size(), static_cast<size_t>(box.TriangleCount()));
  std::vector<std::set<int>> sides_of_patch(static_cast<size_t>(p->patch_count));
  std::vector<std::set<int>> patches_of_side(6);
  for (int f = 0; f < box.TriangleCount(); ++f) {
    const int patch = p->face_patch[static_cast<size_t>(f)];
    ASSERT_GE(patch, 0);
    ASSERT_LT(patch, p->patch_count);
    sides_of_patch[static_cast<size_t>(patch)].insert(BoxSide(box, normals, f));
    patches_of_side[static_cast<size_t>(BoxSide(box, normals, f))].insert(patch);
  }
  EXPECT_EQ(p->patch_count, 6);
  for (const auto& s : sides_of_patch) EXPECT_EQ(s.size(), 1u);
  for (const auto& s : patches_of_side) EXPECT_EQ(s.size(), 1u);
  double area = 0;
  for (double a : p->patch_area_mm2) area += a;
  EXPECT_NEAR(area, 6 * 400.0, 1e-6);
  EXPECT_GT(std::count(p->vertex_ridge.begin(), p->vertex_ridge.end(), 1), 0);
}

TEST(PartitionSurface, SmoothSphereIsOnePatch) {
  const Mesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 20.0, 4);
  auto p = PartitionSurface(sphere);
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  EXPECT_EQ(p->patch_count, 1);
  EXPECT_EQ(std::count(p->vertex_ridge.begin(), p->vertex_ridge.end(), 1), 0);
}

TEST(PartitionSurface, CylinderSeparatesCapsFromSide) {
  const Mesh cyl = testing::MakeCappedCylinder(12.0, 0.0, 30.0, 80, 1.0);
  ASSERT_TRUE(IsClosed(cyl));
  ASSERT_GT(SignedVolume(cyl), 0.0);
  auto p = PartitionSurface(cyl);
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  const Vertices normals = FaceNormals(cyl);
  // Area of each patch on the side / top / bottom; each patch's area is
  // >= 97 % on one of them.
  std::vector<std::array<double, 3>> share(static_cast<size_t>(p->patch_count), {0, 0, 0});
  const Eigen::VectorXd areas = FaceAreas(cyl);
  for (int f = 0; f < cyl.TriangleCount(); ++f) {
    const int part = normals(f, 2) > 0.7 ? 1 : (normals(f, 2) < -0.7 ? 2 : 0);
    share[static_cast<size_t>(p->face_patch[static_cast<size_t>(f)])][static_cast<size_t>(part)] += areas(f);
  }
  for (const auto& s : share) {
    const double total = s[0] + s[1] + s[2];
    EXPECT_GE(*std::max_element(s.begin(), s.end()), 0.97 * total);
  }
  EXPECT_GE(p->patch_count, 3);
}

TEST(PartitionSurface, TinyPatchesAreMerged) {
  const Mesh box = testing::MakeGridBox(Eigen::Vector3d::Zero(), Eigen::Vector3d(20, 20, 4), 20);
  PartitionOptions options;
  options.merging.min_patch_area_mm2 = 100.0;  // the four 20 x 4 sides (80 mm2) must merge
  auto p = PartitionSurface(box, options);
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  for (double a : p->patch_area_mm2) EXPECT_GE(a, 100.0);
  EXPECT_LT(p->patch_count, 6);
  EXPECT_GE(p->patches_before_merge, 6);
}

TEST(MeanEdgeLength, UnitGridOfSplitSquares) {
  // Each unit square is two triangles: edges 1, 1 and sqrt(2) per triangle.
  const Mesh box = testing::MakeGridBox(Eigen::Vector3d::Zero(), Eigen::Vector3d(10, 10, 10), 10);
  EXPECT_NEAR(MeanEdgeLength(box), (2.0 + std::sqrt(2.0)) / 3.0, 1e-9);
  EXPECT_EQ(MeanEdgeLength(Mesh{}), 0.0);
}

TEST(PartitionSurface, CurvatureRadiusFollowsACoarseMesh) {
  // A coarse sphere (edges ~5 mm, like a decimated surface but coarser):
  // within 1.5 mm of a vertex there are too few vertices for the quadric
  // fit, so curvature reads 0; a radius of 2 mean edges recovers 1/r.
  const Mesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 20.0, 2);
  const double edge = MeanEdgeLength(sphere);
  ASSERT_GT(edge, 3.0);
  auto fixed = PartitionSurface(sphere);
  ASSERT_TRUE(fixed.ok()) << fixed.error().ToString();
  EXPECT_DOUBLE_EQ(fixed->curvature_radius_mm, 1.5);
  EXPECT_NEAR(fixed->curvature.mean.cwiseAbs().maxCoeff(), 0.0, 1e-12);
  PartitionOptions options;
  options.curvature_radius_edges = 2.0;
  auto scaled = PartitionSurface(sphere, options);
  ASSERT_TRUE(scaled.ok()) << scaled.error().ToString();
  EXPECT_NEAR(scaled->curvature_radius_mm, 2.0 * edge, 1e-9);
  EXPECT_NEAR(scaled->curvature.mean.mean(), 1.0 / 20.0, 0.01);
  EXPECT_EQ(scaled->patch_count, 1);
  // On a fine mesh the fixed radius wins: nothing changes.
  const Mesh fine = MakeIcosphere(Eigen::Vector3d::Zero(), 10.0, 5);
  ASSERT_LT(2.0 * MeanEdgeLength(fine), 1.5);
  auto fine_scaled = PartitionSurface(fine, options);
  ASSERT_TRUE(fine_scaled.ok());
  EXPECT_DOUBLE_EQ(fine_scaled->curvature_radius_mm, 1.5);
  options.curvature_radius_edges = -1.0;
  EXPECT_FALSE(PartitionSurface(sphere, options).ok());
}

TEST(PartitionSurface, RejectsEmptyMesh) {
  const auto p = PartitionSurface(Mesh{});
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.error().code, ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace fracrecon::partition
