#include "engine/surface/edge_snap.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "engine/surface/label_surface.h"

namespace fracrecon::surface {
namespace {

constexpr double kSoftHu = 40, kBoneHu = 1240, kBlurMm = 0.7, kRadius = 7.0;

// A solid ball of bone in soft tissue, blurred (its radial profile is the
// error function of a blurred step, exact enough for a radius of ten
// sigmas) with 25 HU noise, on 0.8 mm voxels. Labels: the ball grown by
// `label_excess_mm` (a label off by a fraction of a voxel, as a threshold
// leaves it), and optionally a second label filling the space beside the
// ball's +x cap (a touching neighbour).
struct Scene {
  Volume ct;
  LabelVolume labels;
  Eigen::Vector3d center;
};

Scene MakeScene(double label_excess_mm, bool neighbour) {
  ImageGeometry g;
  g.size = {32, 32, 32};
  g.spacing_mm = {0.8, 0.8, 0.8};
  g.origin_mm = {-12.3, -12.1, -12.2};
  Scene s{Volume(g, 0), LabelVolume(g, 0), Eigen::Vector3d::Zero()};
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 25.0);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        const double r = p.norm();
        const double hu = kSoftHu + (kBoneHu - kSoftHu) * 0.5 * std::erfc((r - kRadius) / (kBlurMm * std::sqrt(2.0)));
        s.ct.at(i, j, k) = static_cast<int16_t>(std::lround(hu + noise(rng)));
        if (r <= kRadius + label_excess_mm) s.labels.at(i, j, k) = 1;
        else if (neighbour && p.x() > kRadius - 2.0) s.labels.at(i, j, k) = 2;
      }
  return s;
}

// Mean signed radial error of the vertices selected by `keep`.
template <typename Keep>
double MeanRadialError(const Mesh& mesh, Keep keep) {
  double sum = 0;
  int count = 0;
  for (int v = 0; v < mesh.VertexCount(); ++v) {
    const Eigen::Vector3d p = mesh.vertices.row(v).transpose();
    if (!keep(p)) continue;
    sum += p.norm() - kRadius;
    ++count;
  }
  return count > 0 ? sum / count : 0.0;
}

TEST(EdgeSnap, MovesAnOffsetSurfaceOntoTheCtEdge) {
  const Scene scene = MakeScene(0.5, false);
  auto surface = ExtractLabelSurface(scene.labels, 1);
  ASSERT_TRUE(surface.ok()) << surface.error().ToString();
  Mesh mesh = surface->mesh;
  const auto all = [](const Eigen::Vector3d&) { return true; };
  const double before = MeanRadialError(mesh, all);
  EXPECT_GT(before, 0.3);  // the label's excess shows in its surface
  const EdgeSnapReport report =
      SnapToEdges(mesh, scene.ct, scene.labels, 1, EdgeModel{.soft_tissue_hu = kSoftHu});
  EXPECT_GT(report.moved, mesh.VertexCount() * 9 / 10);
  EXPECT_EQ(report.contact, 0);
  EXPECT_LT(std::abs(MeanRadialError(mesh, all)), 0.1);
  EXPECT_TRUE(IsClosed(mesh));
  EXPECT_EQ(mesh.normals.rows(), mesh.vertices.rows());
}

TEST(EdgeSnap, LeavesTheFaceTowardATouchingNeighbourInPlace) {
  const Scene scene = MakeScene(0.5, true);
  auto surface = ExtractLabelSurface(scene.labels, 1);
  ASSERT_TRUE(surface.ok()) << surface.error().ToString();
  Mesh mesh = surface->mesh;
  // The cap facing label 2 (away from where its rim meets the soft tissue).
  const auto cap = [](const Eigen::Vector3d& p) { return p.x() > kRadius - 0.8 && std::hypot(p.y(), p.z()) < 1.5; };
  const auto far_side = [](const Eigen::Vector3d& p) { return p.x() < 0; };
  const double cap_before = MeanRadialError(mesh, cap);
  const EdgeSnapReport report =
      SnapToEdges(mesh, scene.ct, scene.labels, 1, EdgeModel{.soft_tissue_hu = kSoftHu});
  EXPECT_GT(report.contact, 0);
  EXPECT_NEAR(MeanRadialError(mesh, cap), cap_before, 0.05);
  EXPECT_LT(std::abs(MeanRadialError(mesh, far_side)), 0.1);
}

}  // namespace
}  // namespace fracrecon::surface
