#include "engine/phantom/parametric_anatomy.h"

#include <cmath>

#include <gtest/gtest.h>

namespace fracrecon::phantom {
namespace {

AnatomyOptions Coarse(double asymmetry = 0.0, uint64_t seed = 1) {
  return {.seed = seed,
          .spacing_mm = 0.8,
          .below_talus_mm = 12.0,
          .region_height_mm = 120.0,
          .asymmetry_mm = asymmetry};
}

Eigen::Vector3d Mirror(const Eigen::Vector3d& p) { return {-p.x(), p.y(), p.z()}; }

// Built once: the plain anatomy most tests look at.
const Result<Anatomy>& Plain() {
  static const Result<Anatomy> anatomy = BuildParametricAnatomy(Coarse());
  return anatomy;
}

TEST(ParametricAnatomyTest, BonesAreDisjointWithAJointGap) {
  const auto& anatomy = Plain();
  ASSERT_TRUE(anatomy.ok()) << anatomy.error().ToString();
  const Leg& leg = anatomy->fractured;
  const ScalarGrid& tib = leg.tibia.sdf;
  int tibia_inside = 0, overlaps = 0;
  double min_gap = 1e9;
  for (int k = 0; k < tib.size.z(); ++k)
    for (int j = 0; j < tib.size.y(); ++j)
      for (int i = 0; i < tib.size.x(); ++i) {
        const Eigen::Vector3d p = tib.Point(i, j, k);
        const float t = tib.at(i, j, k);
        if (t < 0) ++tibia_inside;
        if (t < 0 && (leg.talus.sdf.Sample(p) < 0 || leg.fibula.sdf.Sample(p) < 0)) ++overlaps;
        if (std::abs(t) < 0.2) min_gap = std::min(min_gap, static_cast<double>(leg.talus.sdf.Sample(p)));
      }
  EXPECT_GT(tibia_inside, 50000);
  EXPECT_EQ(overlaps, 0);
  // The closest tibial surface point to the talus is about one joint gap away.
  EXPECT_GT(min_gap, 0.4 * leg.joint_gap_mm);  // the rounded groove corners narrow it
  EXPECT_LT(min_gap, leg.joint_gap_mm + 0.5);
  EXPECT_NEAR(leg.articular_distance_mm, leg.joint_gap_mm + 3.0, 1e-9);
  // The plafond apex is on the tibial surface, the talus one gap below it.
  EXPECT_NEAR(tib.Sample(leg.plafond_mm), 0.0, 0.3);
  EXPECT_NEAR(leg.talus.sdf.Sample(leg.plafond_mm), leg.joint_gap_mm, 0.35);
}

TEST(ParametricAnatomyTest, LandmarksAreAnatomical) {
  const auto& anatomy = Plain();
  ASSERT_TRUE(anatomy.ok());
  const Leg& leg = anatomy->fractured;
  EXPECT_EQ(leg.side, "R");
  EXPECT_NEAR(leg.superior.norm(), 1.0, 1e-12);
  EXPECT_NEAR(leg.medial.dot(leg.superior), 0.0, 1e-12);
  EXPECT_NEAR(leg.anterior.dot(leg.superior), 0.0, 1e-12);
  // Right leg in LPS: on the patient's right (x < 0), medial toward +x, anterior toward -y.
  EXPECT_LT(leg.plafond_mm.x(), 0.0);
  EXPECT_GT(leg.medial.x(), 0.9);
  EXPECT_LT(leg.anterior.y(), -0.9);
  auto centroid = [](const ScalarGrid& g) {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    int n = 0;
    double lowest = 1e9;
    for (int k = 0; k < g.size.z(); ++k)
      for (int j = 0; j < g.size.y(); ++j)
        for (int i = 0; i < g.size.x(); ++i)
          if (g.at(i, j, k) < 0) {
            s += g.Point(i, j, k);
            ++n;
            lowest = std::min(lowest, g.Point(i, j, k).z());
          }
    return std::make_pair(Eigen::Vector3d(s / n), lowest);
  };
  const auto [fib, fib_low] = centroid(leg.fibula.sdf);
  const auto [tal, tal_low] = centroid(leg.talus.sdf);
  const auto [tib, tib_low] = centroid(leg.tibia.sdf);
  EXPECT_LT((fib - leg.plafond_mm).dot(leg.medial), -15.0);    // fibula lateral
  EXPECT_GT((fib - leg.plafond_mm).dot(leg.anterior), -12.0);  // and not in front
  EXPECT_LT(leg.HeightOf(tal), -5.0);                          // talus under the plafond
  EXPECT_LT(tib_low - leg.plafond_mm.z(), -10.0);              // medial malleolus below it
  EXPECT_LT(fib_low, tib_low);                                 // lateral malleolus lower still
  EXPECT_GT(tal_low, leg.region_bottom_z_mm);
  // Capped below the region top.
  EXPECT_GT(leg.tibia.sdf.Sample(Eigen::Vector3d(tib.x(), tib.y(), leg.cap_z_mm + 0.5)), 0.0);
  EXPECT_LT(leg.tibia.sdf.Sample(Eigen::Vector3d(leg.plafond_mm.x(), leg.plafond_mm.y(), leg.cap_z_mm - 3.0)),
            0.0);
}

TEST(ParametricAnatomyTest, IntactLegIsTheExactMirrorWithoutAsymmetry) {
  const auto& anatomy = Plain();
  ASSERT_TRUE(anatomy.ok());
  const Leg& r = anatomy->fractured;
  const Leg& l = anatomy->intact;
  EXPECT_EQ(l.side, "L");
  EXPECT_LT((Mirror(r.plafond_mm) - l.plafond_mm).norm(), 1e-9);
  const ScalarGrid& g = r.tibia.sdf;
  double worst = 0.0;
  for (int k = 0; k < g.size.z(); k += 3)
    for (int j = 0; j < g.size.y(); j += 3)
      for (int i = 0; i < g.size.x(); i += 3) {
        worst = std::max(worst, std::abs(static_cast<double>(g.at(i, j, k) -
                                                             l.tibia.sdf.Sample(Mirror(g.Point(i, j, k))))));
      }
  EXPECT_LT(worst, 1e-3);
  const Eigen::Matrix4d& m = anatomy->intact_to_fractured_body;
  EXPECT_NEAR((m.topLeftCorner<3, 3>().determinant()), -1.0, 1e-12);
  EXPECT_LT((m.topLeftCorner<3, 3>() * l.plafond_mm + m.topRightCorner<3, 1>() - r.plafond_mm).norm(), 1e-9);
}

TEST(ParametricAnatomyTest, AsymmetryMovesTheSurfaceByAboutItsRms) {
  auto anatomy = BuildParametricAnatomy(Coarse(1.0));
  ASSERT_TRUE(anatomy.ok());
  const Leg& r = anatomy->fractured;
  const Leg& l = anatomy->intact;
  const ScalarGrid& g = r.tibia.sdf;
  double sum2 = 0.0;
  int n = 0;
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.Point(i, j, k);
        if (std::abs(g.at(i, j, k)) > 0.3 || p.z() > r.cap_z_mm - 5.0) continue;
        const double d = l.tibia.sdf.Sample(Mirror(p));
        sum2 += d * d;
        ++n;
      }
  ASSERT_GT(n, 1000);
  const double rms = std::sqrt(sum2 / n);
  EXPECT_GT(rms, 0.4);
  EXPECT_LT(rms, 1.6);
}

TEST(ParametricAnatomyTest, SeedChangesTheShapeAndIsDeterministic) {
  const auto& a = Plain();
  auto b = BuildParametricAnatomy(Coarse(0.0, 1));
  auto c = BuildParametricAnatomy(Coarse(0.0, 2));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->fractured.tibia.sdf.values, b->fractured.tibia.sdf.values);
  EXPECT_GT((a->fractured.plafond_mm - c->fractured.plafond_mm).norm(), 0.1);
}

TEST(ParametricAnatomyTest, RejectsBadSpacing) {
  AnatomyOptions o = Coarse();
  o.spacing_mm = 0.05;
  EXPECT_EQ(BuildParametricAnatomy(o).error().code, ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace fracrecon::phantom
