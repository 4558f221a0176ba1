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

// A grid of 0.5 mm voxels, x from -20 mm, centred on the x axis.
ImageGeometry HalfMillimetreGrid(int ny, int nz) {
  ImageGeometry g;
  g.size = {80, ny, nz};
  g.spacing_mm = {0.5, 0.5, 0.5};
  g.origin_mm = {-20, -0.25 * ny, -0.25 * nz};
  return g;
}

ImageGeometry BallsGrid() { return HalfMillimetreGrid(44, 44); }

Fixture MakeBone(const std::function<bool(double, double, double)>& inside,
                 const ImageGeometry& g = BallsGrid()) {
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

// An ankle along x, proximal end at x = +20: a tibial shaft (6.5 mm radius)
// on a plafond block (x -18..-8, depth 5 mm) and a fibular shaft (4 mm) on a
// malleolus (a 5.5 mm ball), 3.5 mm from the tibia above and joined to the
// block by a bridge of radius `bridge` across a 1.5 mm gap: a syndesmosis
// pressed shut. With a 3 mm bridge the cores connect and the neck rule keeps
// them joined (3 mm is over half the malleolus's 5.5 mm), but the bridge is
// shallower than the fibular shaft.
ImageGeometry AnkleGrid() { return HalfMillimetreGrid(64, 40); }

Fixture Ankle(double bridge) {
  return MakeBone(
      [bridge](double x, double y, double z) {
        const bool tibia = x >= -8 && (y + 6) * (y + 6) + z * z <= 6.5 * 6.5;
        const bool plafond = x >= -18 && x <= -8 && y >= -13 && y <= 1 && std::abs(z) <= 7;
        const bool fibula = x >= -10 && (y - 8) * (y - 8) + z * z <= 16.0;
        const bool malleolus = (x + 13) * (x + 13) + (y - 8) * (y - 8) + z * z <= 5.5 * 5.5;
        const bool joint = y >= 0 && y <= 4 && (x + 13) * (x + 13) + z * z <= bridge * bridge;
        return tibia || plafond || fibula || malleolus || joint;
      },
      AnkleGrid());
}

int LabelAt(const Components& cores, double x, double y, double z) {
  const Eigen::Vector3d idx = cores.labels.geometry.WorldToIndex(Eigen::Vector3d(x, y, z));
  return cores.labels.at(static_cast<int>(std::lround(idx.x())), static_cast<int>(std::lround(idx.y())),
                         static_cast<int>(std::lround(idx.z())));
}

constexpr ShaftSplitOptions kAtXEnd{
    .axis = 0, .proximal_slice = 79, .min_section_voxels = 8, .max_section_ratio = 0.6};

TEST(CoreShafts, ACoreHoldingTheTibiaAndTheThinnerFibulaIsCutBetweenThem) {
  const Fixture f = Ankle(3.0);
  ASSERT_EQ(f.cores.voxels.size(), 1u);
  const auto necks = SplitCoresAtNecks(f.cores, f.depth, {.fraction = 0.5, .min_voxels = 20});
  ASSERT_TRUE(necks.ok());
  ASSERT_EQ(necks->cores.voxels.size(), 1u);  // what the neck rule alone leaves

  const auto split = SplitCoresAtShafts(f.cores, f.depth, kAtXEnd);
  ASSERT_TRUE(split.ok());
  ASSERT_EQ(split->cores.voxels.size(), 2u);
  ASSERT_EQ(split->apart, (std::vector<std::pair<int, int>>{{1, 2}}));
  ASSERT_EQ(split->contacts.size(), 1u);
  EXPECT_TRUE(split->contacts[0].cut);
  EXPECT_LT(split->contacts[0].contact_depth_mm, 3.5f);
  // The tibia keeps label 1 (the larger part) along its shaft and in the
  // plafond, the fibula label 2 along its shaft and in the malleolus.
  for (double x : {18.0, 0.0, -6.0}) {
    EXPECT_EQ(LabelAt(split->cores, x, -6, 0), 1) << "tibia at x = " << x;
    EXPECT_EQ(LabelAt(split->cores, x, 8, 0), 2) << "fibula at x = " << x;
  }
  EXPECT_EQ(LabelAt(split->cores, -13, -6, 0), 1);
  EXPECT_EQ(LabelAt(split->cores, -13, 8, 0), 2);
  // The neck rule keeps the two apart: parts of different input labels never join.
  const auto again = SplitCoresAtNecks(split->cores, f.depth, {.fraction = 0.5, .min_voxels = 20});
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->cores.voxels.size(), 2u);
  EXPECT_NE(LabelAt(again->cores, 18, -6, 0), LabelAt(again->cores, 18, 8, 0));
}

TEST(CoreShafts, NoCutWithoutAThinnerSecondSectionOrAContactShallowerThanTheShaft) {
  const Fixture f = Ankle(3.0);
  ASSERT_EQ(f.cores.voxels.size(), 1u);
  const auto unchanged = [](const Fixture& bone, const ShaftSplitOptions& o) {
    const auto split = SplitCoresAtShafts(bone.cores, bone.depth, o);
    ASSERT_TRUE(split.ok());
    EXPECT_EQ(split->cores.voxels, bone.cores.voxels);
    EXPECT_EQ(split->cores.labels.voxels, bone.cores.labels.voxels);
    EXPECT_TRUE(split->apart.empty());
  };
  // No proximal end on this grid; the fibula's section below the minimum;
  // the fibula not thin enough for the ratio asked.
  unchanged(f, {.axis = 0, .proximal_slice = -1, .min_section_voxels = 8, .max_section_ratio = 0.6});
  unchanged(f, {.axis = 0, .proximal_slice = 79, .min_section_voxels = 2000, .max_section_ratio = 0.6});
  unchanged(f, {.axis = 0, .proximal_slice = 79, .min_section_voxels = 8, .max_section_ratio = 0.05});
  // A 6 mm bridge, deeper than the fibular shaft: the two fronts meet
  // somewhere along the shaft at its own depth, no contact to cut at.
  const Fixture fused = Ankle(6.0);
  ASSERT_EQ(fused.cores.voxels.size(), 1u);
  unchanged(fused, kAtXEnd);
  const auto split = SplitCoresAtShafts(fused.cores, fused.depth, kAtXEnd);
  ASSERT_TRUE(split.ok());
  ASSERT_EQ(split->contacts.size(), 1u);
  EXPECT_FALSE(split->contacts[0].cut);
  EXPECT_FALSE(SplitCoresAtShafts(f.cores, FloatVolume(ImageGeometry{}, 0.0f), {}).ok());
  EXPECT_FALSE(SplitCoresAtShafts(f.cores, f.depth, {.axis = 3}).ok());
  EXPECT_FALSE(SplitCoresAtShafts(f.cores, f.depth, {.max_contact_fraction = 0.0}).ok());
}
}  // namespace
}  // namespace fracrecon::segment
