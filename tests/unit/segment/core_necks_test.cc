#include "engine/segment/core_necks.h"

#include <cmath>
#include <functional>

#include <gtest/gtest.h>

namespace fracrecon::segment {
namespace {

// Bone = the voxels where `inside(x, y, z)` holds (mm, 0.5 mm voxels around
// the origin); the depth map and the 2 mm cores as Segment computes them.
struct Fixture {
  FloatVolume depth;
  Components cores;
};

Fixture MakeBone(const std::function<bool(double, double, double)>& inside) {
  ImageGeometry g;
  g.size = {80, 44, 44};
  g.spacing_mm = {0.5, 0.5, 0.5};
  g.origin_mm = {-20, -11, -11};
  Mask bone(g, 0);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        bone.at(i, j, k) = inside(p.x(), p.y(), p.z());
      }
  Fixture f;
  auto signed_distance = SignedDistance(bone);
  EXPECT_TRUE(signed_distance.ok());
  f.depth = *signed_distance;
  Mask core(g, 0);
  for (size_t i = 0; i < core.voxels.size(); ++i) {
    f.depth.voxels[i] = std::max(0.0f, -f.depth.voxels[i]);
    core.voxels[i] = f.depth.voxels[i] >= 2.0f;
  }
  auto components = ConnectedComponents(core, false, 1);
  EXPECT_TRUE(components.ok());
  f.cores = *components;
  return f;
}

bool Ball(double x, double y, double z, double cx, double r) {
  return (x - cx) * (x - cx) + y * y + z * z <= r * r;
}

// Two 9 mm balls centred at x = -c and x = +c.
Fixture TwoBalls(double c) {
  return MakeBone([c](double x, double y, double z) { return Ball(x, y, z, -c, 9) || Ball(x, y, z, c, 9); });
}

// Two 9 mm balls overlapping in a lens of radius 3.7 mm: a fragment pressed
// into the base over a broad face. The lens is deeper than the 2 mm cores, so
// the cores connect; against the balls' 9 mm (ratio 0.41) it is a neck, and
// the split gives each ball its own core, with the pair recorded.
TEST(CoreNecks, TwoBallsPressedTogetherGetACoreEach) {
  const Fixture f = TwoBalls(8.2);
  ASSERT_EQ(f.cores.voxels.size(), 1u);
  const auto split = SplitCoresAtNecks(f.cores, f.depth, {.fraction = 0.5, .min_voxels = 20});
  ASSERT_TRUE(split.ok());
  ASSERT_EQ(split->cores.voxels.size(), 2u);
  ASSERT_EQ(split->necks.size(), 1u);
  EXPECT_EQ(split->necks[0], std::make_pair(1, 2));
  // Each ball's centre in its own part; the two parts about the same size.
  const auto centre_label = [&](double x) {
    const Eigen::Vector3d idx = f.depth.geometry.WorldToIndex(Eigen::Vector3d(x, 0, 0));
    return split->cores.labels.at(static_cast<int>(std::lround(idx.x())),
                                  static_cast<int>(std::lround(idx.y())),
                                  static_cast<int>(std::lround(idx.z())));
  };
  EXPECT_NE(centre_label(-8.2), 0);
  EXPECT_NE(centre_label(8.2), 0);
  EXPECT_NE(centre_label(-8.2), centre_label(8.2));
  EXPECT_NEAR(static_cast<double>(split->cores.voxels[0]) / static_cast<double>(split->cores.voxels[1]), 1.0,
              0.05);
  // The same pair at fraction 0 is left alone.
  const auto off = SplitCoresAtNecks(f.cores, f.depth, {.fraction = 0.0, .min_voxels = 20});
  ASSERT_TRUE(off.ok());
  EXPECT_EQ(off->cores.voxels.size(), 1u);
  EXPECT_TRUE(off->necks.empty());
}

// One bone with a broad waist (two 9 mm balls 9 mm apart: the waist is
// 7.8 mm deep, 0.87 of the balls) and one with a bumpy surface (a ball with small balls on it)
// are one piece each: no neck shallower than half the depth behind it.
TEST(CoreNecks, ABroadWaistAndSurfaceBumpsAreNotNecks) {
  const Fixture waist = TwoBalls(4.5);
  ASSERT_EQ(waist.cores.voxels.size(), 1u);
  const auto a = SplitCoresAtNecks(waist.cores, waist.depth, {.fraction = 0.5, .min_voxels = 20});
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->cores.voxels.size(), 1u);
  EXPECT_TRUE(a->necks.empty());

  const Fixture bumps = MakeBone([](double x, double y, double z) {
    if (Ball(x, y, z, 0, 9)) return true;
    for (int s = 0; s < 6; ++s) {
      const double angle = s * M_PI / 3;
      const double cy = 10 * std::cos(angle), cz = 10 * std::sin(angle);
      if ((x * x + (y - cy) * (y - cy) + (z - cz) * (z - cz)) <= 9.0) return true;
    }
    return false;
  });
  const auto b = SplitCoresAtNecks(bumps.cores, bumps.depth, {.fraction = 0.5, .min_voxels = 20});
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->cores.voxels.size(), bumps.cores.voxels.size());
  EXPECT_TRUE(b->necks.empty());
}

TEST(CoreNecks, RejectsAFractionOutOfRangeAndMismatchedGrids) {
  const Fixture f = MakeBone([](double x, double y, double z) { return Ball(x, y, z, 0, 6); });
  EXPECT_FALSE(SplitCoresAtNecks(f.cores, f.depth, {.fraction = 1.0}).ok());
  EXPECT_FALSE(SplitCoresAtNecks(f.cores, f.depth, {.fraction = -0.1}).ok());
  FloatVolume other(ImageGeometry{}, 0.0f);
  EXPECT_FALSE(SplitCoresAtNecks(f.cores, other, {.fraction = 0.5}).ok());
}

}  // namespace
}  // namespace fracrecon::segment
