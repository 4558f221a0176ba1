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

// Two thin cortical shells (0.8 mm at 1200 HU over 260 HU cancellous bone)
// facing each other across 2 mm of soft tissue, on 0.4 mm voxels and blurred
// like a scan (PSF and smoothing, 0.8 mm): the shells peak below the
// cortical threshold and the gap stays above the bone threshold, as between
// a distal fibula and a fragment on a clinical scan (decision 0052). The gap
// is found; it was not when the darker side had to reach the cortical
// threshold, nor with single-voxel steps (0.8 mm: inside the valley).
TEST(FractureGaps, FindsAWideGapBetweenThinShellsOnFineVoxels) {
  ImageGeometry g;
  g.size = {40, 16, 16};
  g.spacing_mm = {0.4, 0.4, 0.4};
  g.origin_mm = {-8, -3, -3};
  Volume ct(g, 40);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const double x = std::abs(g.IndexToWorld(Eigen::Vector3d(i, j, k)).x());
        // Voxel centres at |x| = 1.2 and 1.6 mm (bounds off the grid points).
        if (x > 1.1 && x < 1.7) ct.at(i, j, k) = 1200;
        else if (x >= 1.7 && x < 7.0) ct.at(i, j, k) = 260;
      }
  const auto smoothed = SmoothGaussian(ct, 0.8);
  ASSERT_TRUE(smoothed.ok());
  const ScanLevels levels{.soft_tissue_hu = 40, .soft_tissue_sigma_hu = 10, .bone_threshold_hu = 138,
                          .cortical_threshold_hu = 800};
  const int mid = static_cast<int>(std::lround((0.0 - g.origin_mm.x()) / g.spacing_mm.x()));
  const int shell = static_cast<int>(std::lround((1.3 - g.origin_mm.x()) / g.spacing_mm.x()));
  ASSERT_GT(smoothed->at(mid, 8, 8), levels.bone_threshold_hu);     // the gap joins the shells as bone
  ASSERT_LT(smoothed->at(shell, 8, 8), levels.cortical_threshold_hu);  // thin shells are not "cortical"
  Mask candidates(g, 0);
  for (size_t i = 0; i < candidates.voxels.size(); ++i) candidates.voxels[i] = smoothed->voxels[i] >= 138;
  auto in_gap = [&](const Mask& gaps) {
    int count = 0;
    for (int k = 2; k < g.size.z() - 2; ++k)
      for (int j = 2; j < g.size.y() - 2; ++j)
        for (int i = 0; i < g.size.x(); ++i)
          count += gaps.at(i, j, k) && std::abs(g.IndexToWorld(Eigen::Vector3d(i, j, k)).x()) < 0.5;
    return count;
  };
  EXPECT_GE(in_gap(FindFractureGaps(*smoothed, candidates, levels)), 12 * 12);
  EXPECT_EQ(in_gap(FindFractureGaps(*smoothed, candidates, levels, {.dense_side_fraction = 1.0})), 0);
  EXPECT_EQ(in_gap(FindFractureGaps(*smoothed, candidates, levels, {.min_step_mm = 0.0})), 0);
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
  // The cortical threshold of a scan whose cortex is 1500 HU over 300 HU
  // cancellous bone (Otsu lands near their midpoint; the phantoms get
  // ~800). At 500, the cancellous level would sit 44 % of the way from the
  // bone to the cortical threshold and a trough against the plate's underside
  // had a "dense" cancellous side (0.6 of the way, decision 0052).
  ScanLevels levels{.soft_tissue_hu = 40, .soft_tissue_sigma_hu = 10, .bone_threshold_hu = 130, .cortical_threshold_hu = 800};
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

// A joint space two voxels wide with its flanks at different distances:
// the smoothed HU along z through the middle of an intact phantom ankle at
// 0.9 mm slices (clinical seed 2; decision 0081, where the option is off by
// default), constant across x and y.
// The darker voxel (592) has a plate at r = 1 on one side (976) but its r = 2
// sample there (732) is already on the way down into cancellous bone, below
// the contrast over 592 that the r = 2 sample on the other side (893)
// passes; the equal-radius rule finds neither valley voxel, the uneven one
// both. A voxel against the inner face of a cortex (cortex at r = 1,
// cancellous bone at r = 2 on the other side) stays no gap, also where a
// trabecular peak lies there.
TEST(FractureGaps, FindsAJointSpaceWhoseFlanksLieAtDifferentDistances) {
  ImageGeometry g;
  const std::vector<float> profile{300, 300, 300, 520, 893, 659, 592, 976, 732, 377, 300, 300, 300,
                                   300, 900, 900, 900, 300, 300, 300, 900, 250, 300, 650, 300, 300};
  g.size = {5, 5, static_cast<int>(profile.size())};
  g.spacing_mm = {0.43, 0.43, 0.9};
  FloatVolume smoothed(g, 0.0f);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) smoothed.at(i, j, k) = profile[static_cast<size_t>(k)];
  const ScanLevels levels{.soft_tissue_hu = 48,
                          .soft_tissue_sigma_hu = 10,
                          .bone_threshold_hu = 138,
                          .cortical_threshold_hu = 808};
  const Mask candidates(g, 1);
  const Mask uneven = FindFractureGaps(smoothed, candidates, levels, {.uneven_flanks = true});
  const Mask even = FindFractureGaps(smoothed, candidates, levels);
  EXPECT_TRUE(uneven.at(2, 2, 5));
  EXPECT_TRUE(uneven.at(2, 2, 6));
  EXPECT_FALSE(even.at(2, 2, 5));
  EXPECT_FALSE(even.at(2, 2, 6));
  // Inside the cortex and cancellous bone beside it: no gap either way.
  for (const int k : {4, 7, 11, 12, 13, 15, 17, 18}) EXPECT_FALSE(uneven.at(2, 2, k)) << "z " << k;
  // Cancellous bone beside a cortex's inner face (900 | 250 300 | 650): the
  // trabecular peak two steps away is dense but not cortical, so neither
  // voxel is a gap. With the dense level as the flanks' bound (decision
  // 0081's first version) 250 was one, and such voxels split a Denver tibia.
  EXPECT_FALSE(uneven.at(2, 2, 21));
  EXPECT_FALSE(uneven.at(2, 2, 22));
}

}  // namespace
}  // namespace fracrecon::segment
