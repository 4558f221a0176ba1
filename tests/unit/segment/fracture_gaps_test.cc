#include "engine/segment/fracture_gaps.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "engine/segment/segment.h"

namespace fracrecon::segment {
namespace {

// Two 3 mm cortical slabs (x < -0.3 mm and x > 0.3 mm, |x| < 3.3 mm) in soft
// tissue: after the blur the 0.6 mm crack between them is brighter than the
// cortical threshold but still a valley across x.
TEST(FractureGaps, FindsTheCrackBetweenTwoSlabsAndNothingInsideOne) {
  ImageGeometry g;
  g.size = {40, 20, 20};
  g.spacing_mm = {0.4, 0.4, 0.4};
  g.origin_mm = {-8, -4, -4};
  Volume ct(g, 40);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const double x = g.IndexToWorld(Eigen::Vector3d(i, j, k)).x();
        if (std::abs(x) > 0.3 && std::abs(x) < 3.3) ct.at(i, j, k) = 1500;
      }
  const auto smoothed = SmoothGaussian(ct, 0.5);
  ASSERT_TRUE(smoothed.ok());
  ScanLevels levels{.soft_tissue_hu = 40, .soft_tissue_sigma_hu = 10, .bone_threshold_hu = 130, .cortical_threshold_hu = 500};
  Mask candidates(g, 0);
  for (size_t i = 0; i < candidates.voxels.size(); ++i) candidates.voxels[i] = smoothed->voxels[i] >= 130;
  const Mask gaps = FindFractureGaps(*smoothed, candidates, levels);
  int in_crack = 0, elsewhere = 0;
  for (int k = 2; k < g.size.z() - 2; ++k)
    for (int j = 2; j < g.size.y() - 2; ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const double x = g.IndexToWorld(Eigen::Vector3d(i, j, k)).x();
        if (!gaps.at(i, j, k)) continue;
        (std::abs(x) < 0.5 ? in_crack : elsewhere)++;
      }
  // The crack plane (x = 0, one voxel column of 16 x 16 interior voxels) is found whole.
  EXPECT_GE(in_crack, 16 * 16);
  EXPECT_EQ(elsewhere, 0);
  // And the crack voxels are bright enough to join the two cortices.
  const int mid = static_cast<int>(std::lround((0.0 - g.origin_mm.x()) / g.spacing_mm.x()));
  EXPECT_GT(smoothed->at(mid, 10, 10), 130.0f);
}

// Cancellous bone (300 HU) with trabecular troughs (fatty spheres of 0.8 mm
// radius at -50 HU, after the blur valleys deep in every direction), crossed by a cortical
// plate (1500 HU) with a 1.2 mm crack of soft tissue: the crack is a gap, the troughs between
// cancellous sides are not (decision 0051: they made false gaps inside bones).
TEST(FractureGaps, TroughsBetweenCancellousSidesAreNotGaps) {
  ImageGeometry g;
  g.size = {40, 40, 30};
  g.spacing_mm = {0.4, 0.4, 0.4};
  g.origin_mm = {-8, -8, -6};
  Volume ct(g, 300);
  const std::vector<Eigen::Vector3d> troughs = {{-4, -4, -2}, {3, -3, 2}, {-3, 4, 0}, {4, 4, -3}};
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        for (const auto& t : troughs)
          if ((p - t).norm() < 0.8) ct.at(i, j, k) = -50;
        // The plate: 3 mm thick, cracked across x = 0 (three voxel columns).
        if (std::abs(p.z() - 4.0) < 1.5) ct.at(i, j, k) = std::abs(p.x()) > 0.5 ? 1500 : 40;
      }
  const auto smoothed = SmoothGaussian(ct, 0.5);
  ASSERT_TRUE(smoothed.ok());
  ScanLevels levels{.soft_tissue_hu = 40, .soft_tissue_sigma_hu = 10, .bone_threshold_hu = 130, .cortical_threshold_hu = 500};
  Mask candidates(g, 1);
  const Mask gaps = FindFractureGaps(*smoothed, candidates, levels);
  int in_troughs = 0, in_crack = 0;
  for (int k = 2; k < g.size.z() - 2; ++k)
    for (int j = 2; j < g.size.y() - 2; ++j)
      for (int i = 2; i < g.size.x() - 2; ++i) {
        if (!gaps.at(i, j, k)) continue;
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        for (const auto& t : troughs) in_troughs += (p - t).norm() < 1.6;
        in_crack += std::abs(p.x()) < 0.5 && std::abs(p.z() - 4.0) < 1.0;
      }
  EXPECT_EQ(in_troughs, 0);
  EXPECT_GT(in_crack, 16 * 4);
  // With dense sides not required, the troughs read as gaps: the rule is what refuses them.
  const Mask any_side = FindFractureGaps(*smoothed, candidates, levels, {.dense_side_fraction = 0.0});
  int any_troughs = 0;
  for (int k = 2; k < g.size.z() - 2; ++k)
    for (int j = 2; j < g.size.y() - 2; ++j)
      for (int i = 2; i < g.size.x() - 2; ++i) {
        if (!any_side.at(i, j, k)) continue;
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        for (const auto& t : troughs) any_troughs += (p - t).norm() < 1.6;
      }
  EXPECT_GT(any_troughs, 0);
}

// Two balls (r = 6 mm, 1 mm cortex over cancellous bone) overlapping in a
// contact disc of about 0.8 mm radius (blur widens it): their cortical shells form one seed,
// but the bone has a neck there, narrower than the cores.
Volume TwoTouchingBalls(LabelVolume& truth) {
  ImageGeometry g;
  g.size = {64, 36, 36};
  g.spacing_mm = {0.5, 0.5, 0.5};
  g.origin_mm = {-16, -9, -9};
  Volume ct(g, 40);
  truth = LabelVolume(g, 0);
  const double half = 5.95;
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        const int side = p.x() < 0 ? 0 : 1;
        const double r = (p - Eigen::Vector3d(side ? half : -half, 0, 0)).norm();
        if (r >= 6.0) continue;
        ct.at(i, j, k) = static_cast<int16_t>(r > 5.0 ? 1500 : 300);
        truth.at(i, j, k) = static_cast<uint16_t>(side + 1);
      }
  return ct;
}

double Dice(const LabelVolume& a, int la, const LabelVolume& b, int lb) {
  int64_t both = 0, na = 0, nb = 0;
  for (size_t i = 0; i < a.voxels.size(); ++i) {
    both += a.voxels[i] == la && b.voxels[i] == lb;
    na += a.voxels[i] == la;
    nb += b.voxels[i] == lb;
  }
  return 2.0 * both / static_cast<double>(na + nb);
}

TEST(FractureGaps, BonesTouchingThroughANarrowNeckAreSplitThere) {
  LabelVolume truth;
  const Volume ct = TwoTouchingBalls(truth);
  SegmentOptions options;
  options.label_bones = false;
  const auto r = Segment(ct, options);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->regions.size(), 2u) << "seeds " << r->seeds << " merges " << r->merges << " specks " << r->dropped_specks;
  for (int t = 1; t <= 2; ++t) {
    const double best = std::max(Dice(r->labels, 1, truth, t), Dice(r->labels, 2, truth, t));
    EXPECT_GT(best, 0.9) << "ball " << t;
  }
  // Without the cores the connected shells stay one region.
  options.core_depth_mm = 0;
  const auto shells_only = Segment(ct, options);
  ASSERT_TRUE(shells_only.ok());
  EXPECT_EQ(shells_only->regions.size(), 1u);
}

}  // namespace
}  // namespace fracrecon::segment
