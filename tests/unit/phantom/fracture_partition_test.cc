#include "engine/phantom/fracture_partition.h"

#include <cmath>
#include <queue>
#include <utility>

#include <gtest/gtest.h>

#include "engine/phantom/fragment_surface.h"
#include "engine/phantom/parametric_anatomy.h"

namespace fracrecon::phantom {
namespace {

const Anatomy& TestAnatomy() {
  static const Anatomy anatomy = [] {
    auto a = BuildParametricAnatomy({.seed = 3, .spacing_mm = 0.8, .region_height_mm = 120.0});
    return std::move(a).value();
  }();
  return anatomy;
}

FractureOptions Options(uint64_t seed, int k) {
  return {.seed = seed, .fragments = k, .min_fragment_mm3 = 400.0};
}

TEST(FracturePartitionTest, FragmentsPartitionTheTibiaExactly) {
  const Leg& leg = TestAnatomy().fractured;
  auto p = PartitionTibia(leg, Options(1, 7));
  ASSERT_TRUE(p.ok()) << p.error().ToString();
  ASSERT_EQ(p->fragments.size(), 7u);
  EXPECT_EQ(p->seeds_mm.size(), 6u);
  const ScalarGrid& tib = leg.tibia.sdf;
  int64_t inside = 0, unowned = 0, shared = 0;
  for (int k = 0; k < tib.size.z(); ++k)
    for (int j = 0; j < tib.size.y(); ++j)
      for (int i = 0; i < tib.size.x(); ++i) {
        if (tib.at(i, j, k) >= 0) continue;
        ++inside;
        int owners = 0;
        for (const Fragment& f : p->fragments) owners += f.cell.Sample(tib.Point(i, j, k)) < 0 ? 1 : 0;
        if (owners == 0) ++unowned;
        if (owners > 1) ++shared;
      }
  EXPECT_EQ(unowned, 0);
  EXPECT_EQ(shared, 0);
  int64_t total = 0;
  for (const Fragment& f : p->fragments) {
    total += f.voxels;
    EXPECT_GE(f.volume_mm3, 400.0);
    EXPECT_NEAR(f.volume_mm3, f.voxels * std::pow(0.8, 3), 1e-6);
  }
  EXPECT_EQ(total, inside);
  // The base is the proximal piece.
  for (size_t f = 1; f < p->fragments.size(); ++f) {
    EXPECT_GT(leg.HeightOf(p->fragments[0].centroid_mm), leg.HeightOf(p->fragments[f].centroid_mm));
  }
}

TEST(FracturePartitionTest, EveryFragmentIsOneConnectedPiece) {
  const Leg& leg = TestAnatomy().fractured;
  // 15: the most the phantom makes (kMaxPhantomFragments), where the island
  // votes use every label slot.
  for (const auto& [seed, k] : {std::pair<uint64_t, int>{2, 8}, {5, 8}, {3, kMaxPhantomFragments}}) {
    auto p = PartitionTibia(leg, Options(seed, k));
    ASSERT_TRUE(p.ok()) << p.error().ToString();
    ASSERT_EQ(static_cast<int>(p->fragments.size()), k);
    for (const Fragment& f : p->fragments) {
      const ScalarGrid& c = f.cell;
      const Eigen::Vector3i off = c.OffsetIn(leg.tibia.sdf);
      auto in = [&](int i, int j, int k) {
        return i >= 0 && j >= 0 && k >= 0 && i < c.size.x() && j < c.size.y() && k < c.size.z() &&
               c.at(i, j, k) < 0 && leg.tibia.sdf.at(i + off.x(), j + off.y(), k + off.z()) < 0;
      };
      std::vector<uint8_t> seen(static_cast<size_t>(c.VoxelCount()), 0);
      int64_t reached = 0;
      std::queue<Eigen::Vector3i> todo;
      for (int k = 0; k < c.size.z() && todo.empty(); ++k)
        for (int j = 0; j < c.size.y() && todo.empty(); ++j)
          for (int i = 0; i < c.size.x() && todo.empty(); ++i)
            if (in(i, j, k)) {
              todo.push({i, j, k});
              seen[static_cast<size_t>(c.Index(i, j, k))] = 1;
            }
      while (!todo.empty()) {
        const Eigen::Vector3i v = todo.front();
        todo.pop();
        ++reached;
        for (int a = 0; a < 3; ++a)
          for (int s : {-1, 1}) {
            Eigen::Vector3i u = v;
            u(a) += s;
            if (in(u.x(), u.y(), u.z()) && !seen[static_cast<size_t>(c.Index(u.x(), u.y(), u.z()))]) {
              seen[static_cast<size_t>(c.Index(u.x(), u.y(), u.z()))] = 1;
              todo.push(u);
            }
          }
      }
      EXPECT_EQ(reached, f.voxels) << "seed " << seed << " fragment " << f.index;
    }
  }
}

TEST(FracturePartitionTest, DeterministicForASeedAndDifferentAcrossSeeds) {
  const Leg& leg = TestAnatomy().fractured;
  auto a = PartitionTibia(leg, Options(9, 5));
  auto b = PartitionTibia(leg, Options(9, 5));
  auto c = PartitionTibia(leg, Options(10, 5));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  for (size_t f = 0; f < a->fragments.size(); ++f) {
    EXPECT_EQ(a->fragments[f].cell.values, b->fragments[f].cell.values);
    EXPECT_EQ(a->fragments[f].voxels, b->fragments[f].voxels);
  }
  EXPECT_NE(a->fragments[1].voxels, c->fragments[1].voxels);
}

TEST(FracturePartitionTest, RoughnessEnlargesTheFractureSurfaces) {
  const Leg& leg = TestAnatomy().fractured;
  auto area = [&](double roughness) {
    FractureOptions o = Options(4, 5);
    o.roughness_mm = roughness;
    auto p = PartitionTibia(leg, o);
    EXPECT_TRUE(p.ok());
    double fracture = 0.0;
    for (const Fragment& f : p->fragments) fracture += FragmentSurface(leg, f)->area.fracture_mm2;
    return fracture;
  };
  const double smooth = area(0.0), rough = area(2.0);
  EXPECT_GT(rough, 1.08 * smooth);
}

// A fracture gap of width g: every lattice point on a shared cell boundary
// belongs to no fragment, no point belongs to two, the base's proximal part is
// untouched, and the bone lost is about g times the area of the interfaces
// (half the summed fracture area, which counts each interface from both sides).
TEST(FracturePartitionTest, FractureGapOpensALineOfTheRequestedWidthBetweenCells) {
  const Leg& leg = TestAnatomy().fractured;
  constexpr double kGap = 0.8;
  auto closed = PartitionTibia(leg, Options(2, 6));
  FractureOptions o = Options(2, 6);
  o.gap_mm = kGap;
  auto open = PartitionTibia(leg, o);
  ASSERT_TRUE(closed.ok() && open.ok());
  ASSERT_EQ(closed->fragments.size(), open->fragments.size());
  const ScalarGrid& tib = leg.tibia.sdf;
  int64_t on_boundary = 0, boundary_owned = 0, shared = 0, inside_closed = 0, inside_open = 0;
  for (int k = 0; k < tib.size.z(); ++k)
    for (int j = 0; j < tib.size.y(); ++j)
      for (int i = 0; i < tib.size.x(); ++i) {
        if (tib.at(i, j, k) >= 0) continue;
        const Eigen::Vector3d p = tib.Point(i, j, k);
        int owners = 0;
        bool boundary = false;
        for (size_t f = 0; f < open->fragments.size(); ++f) {
          const float c = closed->fragments[f].cell.Sample(p);
          inside_closed += c < 0;
          boundary = boundary || std::abs(c) < 0.1 * kGap;
          owners += open->fragments[f].cell.Sample(p) < 0 ? 1 : 0;
        }
        inside_open += owners > 0;
        shared += owners > 1;
        if (boundary) {
          ++on_boundary;
          boundary_owned += owners > 0;
        }
      }
  EXPECT_EQ(shared, 0);
  ASSERT_GT(on_boundary, 100);
  EXPECT_LE(boundary_owned, on_boundary / 100);
  double interface_mm2 = 0.0;
  int64_t voxels = 0;
  for (size_t f = 0; f < open->fragments.size(); ++f) {
    interface_mm2 += 0.5 * FragmentSurface(leg, closed->fragments[f])->area.fracture_mm2;
    voxels += open->fragments[f].voxels;
  }
  EXPECT_EQ(voxels, inside_open);
  const double h3 = std::pow(tib.spacing_mm, 3);
  const double lost_mm3 = static_cast<double>(inside_closed - inside_open) * h3;
  EXPECT_GT(lost_mm3, 0.7 * kGap * interface_mm2);
  EXPECT_LT(lost_mm3, 1.4 * kGap * interface_mm2);
  // The shaft above the distal region is no cut: the base keeps its top.
  const Fragment& base = open->fragments[0];
  EXPECT_LT(base.cell.Sample(base.cell.Bounds().max() - Eigen::Vector3d(0, 0, 3.0) -
                             0.5 * (base.cell.Bounds().max() - base.cell.Bounds().min()).cwiseProduct(Eigen::Vector3d(1, 1, 0))),
            0.0f);
  o.gap_mm = 2.5;
  EXPECT_EQ(PartitionTibia(leg, o).error().code, ErrorCode::kInvalidArgument);
}

TEST(FracturePartitionTest, RejectsImpossibleRequests) {
  const Leg& leg = TestAnatomy().fractured;
  EXPECT_EQ(PartitionTibia(leg, Options(1, kMaxPhantomFragments + 1)).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(PartitionTibia(leg, Options(1, 2)).error().code, ErrorCode::kInvalidArgument);
  FractureOptions huge = Options(1, 12);
  huge.min_fragment_mm3 = 20000.0;
  huge.max_attempts = 3;
  EXPECT_EQ(PartitionTibia(leg, huge).error().code, ErrorCode::kInconsistent);
}

}  // namespace
}  // namespace fracrecon::phantom
