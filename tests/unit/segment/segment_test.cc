#include "engine/segment/segment.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace fracrecon::segment {
namespace {

// A small synthetic scan: a shaft tube reaching the top of the field of view,
// and below it two blocks with thin cortex whose faces meet through a narrow
// low-density fracture line. Truth labels: 1 shaft, 2 and 3 the blocks.
struct Scene {
  Volume ct;
  LabelVolume truth;
};

Scene MakeScene(double hu_shift, double noise_hu, uint64_t seed) {
  ImageGeometry g;
  g.size = {80, 80, 90};
  g.spacing_mm = {0.5, 0.5, 0.6};
  g.origin_mm = {-20, -20, -30};  // +z superior, k increases upwards
  Scene s{Volume(g, 0), LabelVolume(g, 0)};
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_hu);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        double hu = std::hypot(p.x(), p.y()) < 19 ? 40.0 : -1000.0;  // leg, air around
        int label = 0;
        const double r = std::hypot(p.x() + 2, p.y());
        if (p.z() > 5 && r < 9) {  // shaft: 3 mm cortex, marrow inside
          label = 1;
          hu = r > 6 ? 1500.0 : -60.0;
        }
        // A one-voxel splinter sticking out of the shaft: stays with the shaft.
        if (p.z() > 12 && p.z() < 20 && std::abs(p.y()) < 0.3 && p.x() > 6 && p.x() < 12) {
          label = 1;
          hu = 900;
        }
        // Blocks below, 1 mm cortex over cancellous bone; they meet at x = 0
        // through a 1 mm fracture line of soft-tissue density.
        const bool in_y = std::abs(p.y()) < 8, in_z = p.z() > -20 && p.z() < 2;
        if (in_y && in_z && p.x() > -12 && p.x() < 12 && std::abs(p.x()) > 0.5) {
          label = p.x() < 0 ? 2 : 3;
          const double depth = std::min({8 - std::abs(p.y()), p.z() + 20, 2 - p.z(), 12 - std::abs(p.x())});
          const bool fracture_face = std::abs(p.x()) < 1.25;  // no cortex on the fracture surface
          hu = (depth < 1.0 && !fracture_face) ? 1300.0 : 250.0;
        }
        s.truth.at(i, j, k) = static_cast<uint16_t>(label);
        s.ct.at(i, j, k) = static_cast<int16_t>(std::lround(hu + hu_shift + noise(rng)));
      }
  return s;
}

double Dice(const LabelVolume& a, int la, const LabelVolume& b, int lb) {
  int64_t both = 0, na = 0, nb = 0;
  for (size_t i = 0; i < a.voxels.size(); ++i) {
    const bool x = a.voxels[i] == la, y = b.voxels[i] == lb;
    both += x && y;
    na += x;
    nb += y;
  }
  return na + nb > 0 ? 2.0 * both / static_cast<double>(na + nb) : 0.0;
}

// Best-matching segmented label for a truth label.
int BestMatch(const SegmentResult& r, const LabelVolume& truth, int truth_label) {
  int best = 0;
  double best_dice = -1;
  for (const auto& region : r.regions) {
    const double d = Dice(r.labels, region.label, truth, truth_label);
    if (d > best_dice) {
      best_dice = d;
      best = region.label;
    }
  }
  return best;
}

void ExpectThreeFragments(const Scene& scene) {
  const auto r = Segment(scene.ct);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->regions.size(), 3u) << "seeds " << r->seeds << " merges " << r->merges << " levels " << r->levels.soft_tissue_hu << " " << r->levels.bone_threshold_hu << " " << r->levels.cortical_threshold_hu;
  EXPECT_TRUE(r->regions[0].base);
  EXPECT_EQ(r->regions[0].bone, Bone::kTibia);
  // The base is the shaft (truth label 1).
  EXPECT_GT(Dice(r->labels, 1, scene.truth, 1), 0.95);
  for (int t = 2; t <= 3; ++t) {
    const int m = BestMatch(*r, scene.truth, t);
    EXPECT_NE(m, 1);
    EXPECT_GT(Dice(r->labels, m, scene.truth, t), 0.93) << "truth fragment " << t;
  }
  EXPECT_NE(BestMatch(*r, scene.truth, 2), BestMatch(*r, scene.truth, 3));
  // The thin splinter stays with the shaft: most of its voxels carry label 1.
  int64_t splinter = 0, with_base = 0;
  const ImageGeometry& g = scene.ct.geometry;
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        if (scene.truth.at(i, j, k) != 1 || p.x() < 8 || p.z() > 20 || p.z() < 12) continue;
        ++splinter;
        with_base += r->labels.at(i, j, k) == 1;
      }
  ASSERT_GT(splinter, 0);
  EXPECT_GT(static_cast<double>(with_base) / splinter, 0.8) << with_base << " of " << splinter;
}

TEST(Segment, SplitsFragmentsAtThinLowDensityContacts) { ExpectThreeFragments(MakeScene(0, 20, 1)); }

TEST(Segment, SameResultWithShiftedLevelsAndDoubledNoise) {
  ExpectThreeFragments(MakeScene(+150, 40, 2));
  ExpectThreeFragments(MakeScene(-150, 40, 3));
}

TEST(Segment, ScanLevelsFollowTheScan) {
  const Scene a = MakeScene(0, 20, 4), b = MakeScene(150, 20, 4);
  const auto fa = SmoothGaussian(a.ct, 0.5), fb = SmoothGaussian(b.ct, 0.5);
  ASSERT_TRUE(fa.ok() && fb.ok());
  const auto la = EstimateScanLevels(*fa), lb = EstimateScanLevels(*fb);
  ASSERT_TRUE(la.ok() && lb.ok());
  EXPECT_NEAR(la->soft_tissue_hu, 40, 10);
  EXPECT_NEAR(lb->soft_tissue_hu - la->soft_tissue_hu, 150, 10);
  EXPECT_NEAR(lb->bone_threshold_hu - la->bone_threshold_hu, 150, 15);
  EXPECT_GT(la->cortical_threshold_hu, 400);
  EXPECT_LT(la->cortical_threshold_hu, 1300);
}

// A block of bone, 1.5 mm cortex on five faces and cancellous bone exposed
// on the sixth (a fracture face, x = +8 mm), rendered with partial volume
// (4³ samples per voxel), a 0.6 mm Gaussian point spread and 25 HU noise on
// 0.8 mm voxels, like a clinical scan of a displaced fragment. Truth: voxel
// centres inside the block.
// A cortical block (1.5 mm cortex, or thin_cortex_mm on its +-y and +-z
// faces with a 4.5 mm -x face as the scan's thick-cortex reference, a shaft's) whose +x
// face is bare cancellous bone, rendered with partial volume, blurred
// (sigma 0.6 mm) and noisy (25 HU).
Scene MakeBlockWithFractureFace(uint64_t seed, double thin_cortex_mm = 0) {
  ImageGeometry g;
  g.size = {48, 44, 40};
  g.spacing_mm = {0.8, 0.8, 0.8};
  g.origin_mm = {-19, -17.5, -15.8};
  Volume sharp(g, 0);
  Scene s{Volume(g, 0), LabelVolume(g, 0)};
  const Eigen::Vector3d half_extent(8, 7, 6);
  auto material_hu = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = half_extent - p.cwiseAbs();  // depth below each face pair
    if ((d.array() < 0).any()) return 40.0;                // soft tissue
    if (thin_cortex_mm <= 0) {
      const double cortex_depth = std::min({p.x() < 0 ? d.x() : 1e9, d.y(), d.z()});  // +x face bare
      return cortex_depth < 1.5 ? 1600.0 : 260.0;
    }
    const bool cortex = (p.x() < 0 && d.x() < 4.5) || std::min(d.y(), d.z()) < thin_cortex_mm;
    return cortex ? 1600.0 : 260.0;
  };
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d c = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        double sum = 0;
        for (int a = 0; a < 4; ++a)
          for (int b = 0; b < 4; ++b)
            for (int e = 0; e < 4; ++e)
              sum += material_hu(c + 0.8 * (Eigen::Vector3d(a, b, e) - Eigen::Vector3d::Constant(1.5)) / 4.0);
        sharp.at(i, j, k) = static_cast<int16_t>(std::lround(sum / 64.0));
        s.truth.at(i, j, k) = (half_extent - c.cwiseAbs()).minCoeff() >= 0 ? 1 : 0;
      }
  const auto blurred = SmoothGaussian(sharp, 0.6);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 25.0);
  for (size_t v = 0; v < s.ct.voxels.size(); ++v) {
    s.ct.voxels[v] = static_cast<int16_t>(std::lround((blurred.ok() ? blurred->voxels[v] : 0.0f) + noise(rng)));
  }
  return s;
}

// Share of the two voxel layers under the block's bare (+x) face, away from
// its rim, that carry `label`.
double FractureFaceKept(const Scene& scene, const LabelVolume& labels, int label) {
  int64_t face = 0, kept = 0;
  const ImageGeometry& g = scene.ct.geometry;
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        if (scene.truth.at(i, j, k) == 1 && p.x() > 6.4 && std::abs(p.y()) < 4.5 && std::abs(p.z()) < 3.5) {
          ++face;
          kept += labels.at(i, j, k) == label;
        }
      }
  return face > 0 ? static_cast<double>(kept) / static_cast<double>(face) : 0.0;
}

// The half-maximum boundary: the exposed cancellous face keeps its outer
// layers (it is judged against its own cancellous level, not the cortex
// beside it) and the blur outside the dense cortex is peeled. Before the
// inward profile (a 5-voxel cube with a cone around the HU gradient) two
// thirds of the face's two outer layers were peeled and Dice was 0.934.
TEST(Segment, BoundaryFollowsBothCortexAndExposedCancellousBone) {
  const Scene scene = MakeBlockWithFractureFace(7);
  SegmentOptions options;
  options.label_bones = false;
  const auto r = Segment(scene.ct, options);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->regions.size(), 1u);
  const int label = r->regions[0].label;
  EXPECT_GT(Dice(r->labels, label, scene.truth, 1), 0.94);
  int64_t truth_voxels = 0, labelled = 0;
  for (size_t v = 0; v < scene.truth.voxels.size(); ++v) {
    truth_voxels += scene.truth.voxels[v] == 1;
    labelled += r->labels.voxels[v] == label;
  }
  EXPECT_GT(FractureFaceKept(scene, r->labels, label), 0.9);
  // The half-maximum puts the boundary of a cortex thinner than a few blur
  // sigmas (here 1.5 mm under ~0.8 mm of blur) about 0.35 mm outside its true
  // face, so the label comes out a few per cent large, never small.
  const double volume_ratio = static_cast<double>(labelled) / static_cast<double>(truth_voxels);
  EXPECT_GT(volume_ratio, 0.99) << labelled << " of " << truth_voxels;
  EXPECT_LT(volume_ratio, 1.13) << labelled << " of " << truth_voxels;
}

// A cortex thinner than the blur (0.8 mm under ~0.8 mm sigma, the distal
// tibia's) peaks at ~40 % of its density; half of that peak lies ~0.5 mm
// outside it, and the block came out 14 % large. The thin-layer model
// (decision 0074) puts the boundary back on the face, and leaves the bare
// cancellous face (a step, not a layer) where it was.
TEST(Segment, BoundaryOfAThinCortexIsNotHalfItsBlurredPeak) {
  const Scene scene = MakeBlockWithFractureFace(7, 0.8);
  SegmentOptions options;
  options.label_bones = false;
  for (const bool thin : {false, true}) {
    options.boundary_thin_cortex = thin;
    const auto r = Segment(scene.ct, options);
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    ASSERT_EQ(r->regions.size(), 1u);
    const int label = r->regions[0].label;
    int64_t truth_voxels = 0, labelled = 0;
    for (size_t v = 0; v < scene.truth.voxels.size(); ++v) {
      truth_voxels += scene.truth.voxels[v] == 1;
      labelled += r->labels.voxels[v] == label;
    }
    const double volume_ratio = static_cast<double>(labelled) / static_cast<double>(truth_voxels);
    const double dice = Dice(r->labels, label, scene.truth, 1);
    SCOPED_TRACE(testing::Message() << "thin-layer model " << thin << ": volume ratio " << volume_ratio
                                    << ", Dice " << dice << ", dense cortex " << r->levels.dense_cortex_hu
                                    << " HU");
    if (thin) {
      // 1.041 and 0.970 when written (the half maximum: 1.139 and 0.928);
      // the rest of the excess sits at the block's edges and corners.
      EXPECT_GT(volume_ratio, 0.98);
      EXPECT_LT(volume_ratio, 1.05);
      EXPECT_GT(dice, 0.96);
      EXPECT_GT(FractureFaceKept(scene, r->labels, label), 0.9);
    } else {
      EXPECT_GT(volume_ratio, 1.06);  // the bias the model removes
    }
  }
}

// A bone threshold above the cancellous face's half level (as soft tissue +
// 4 sigma is under twice the noise: decision 0071) grows the label short of
// the face; the refinement, judging background voxels on the same inward
// profile, gives the face back. Without the growing side it stays short.
TEST(Segment, BoundaryGrowsBackAFractureFaceBelowTheBoneThreshold) {
  const Scene scene = MakeBlockWithFractureFace(7);
  SegmentOptions options;
  options.label_bones = false;
  options.levels.min_bone_contrast_hu = 190;  // the face's half level is ~110 HU above soft tissue
  for (const bool grow : {false, true}) {
    options.boundary_grow = grow;
    const auto r = Segment(scene.ct, options);
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    ASSERT_EQ(r->regions.size(), 1u);
    const double kept = FractureFaceKept(scene, r->labels, r->regions[0].label);
    if (grow) {
      EXPECT_GT(kept, 0.9);  // 1.000 when written
      EXPECT_GT(Dice(r->labels, r->regions[0].label, scene.truth, 1), 0.94);
    } else {
      EXPECT_LT(kept, 0.8);  // 0.545 when written
    }
  }
}

// A bone-masked scan (one fill value outside the bone) is recognised, and
// a real one, with noise everywhere and air around, is not.
TEST(Segment, MaskedBackgroundIsRecognised) {
  Scene scene = MakeBlockWithFractureFace(7);
  EXPECT_FALSE(MaskedBackground(scene.ct));
  for (size_t v = 0; v < scene.ct.voxels.size(); ++v) {
    if (!scene.truth.voxels[v]) scene.ct.voxels[v] = 0;
  }
  EXPECT_TRUE(MaskedBackground(scene.ct));
  SegmentOptions options;
  options.label_bones = false;
  const auto r = Segment(scene.ct, options);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_TRUE(r->levels.masked_background);
  EXPECT_EQ(EdgeModelOf(r->levels).dense_cortex_hu, 0.0);
}

// A tibia (8 mm radius) and a fibula (4 mm) reaching the top of the field
// of view, 3 mm apart, and joined at the ankle by a bar of bone 6.4 mm thick
// with no gap in it: a syndesmosis pressed shut. Uniform bone (no cortex, so
// no valley to find a gap in): the cores meet through the bar, about 3 mm deep
// against the fibula's 4 mm. Truth labels: 1 tibia, 2 fibula (the bar is
// neither).
Scene ShaftsJoinedAtTheAnkle() {
  ImageGeometry g;
  g.size = {80, 60, 90};
  g.spacing_mm = {0.5, 0.5, 0.6};
  g.origin_mm = {-20, -15, -30};  // +z superior
  Scene s{Volume(g, 0), LabelVolume(g, 0)};
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 20.0);
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        double hu = 40.0;
        int label = 0;
        const double rt = std::hypot(p.x() + 6, p.y()), rf = std::hypot(p.x() - 9, p.y());
        if (p.z() > -24 && rt < 8) {
          label = 1;
          hu = 900.0;
        } else if (p.z() > -24 && rf < 4) {
          label = 2;
          hu = 900.0;
        } else if (p.z() > -22 && p.z() < -10 && p.x() > 0 && p.x() < 7 && std::abs(p.y()) < 3.2) {
          hu = 900.0;
        }
        s.truth.at(i, j, k) = static_cast<uint16_t>(label);
        s.ct.at(i, j, k) = static_cast<int16_t>(std::lround(hu + noise(rng)));
      }
  return s;
}

TEST(Segment, AFibulaJoinedToTheTibiaAtTheAnkleIsCutOffAtTheJoin) {
  const Scene scene = ShaftsJoinedAtTheAnkle();
  const auto r = Segment(scene.ct);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->shaft_cuts, 1);
  int fibula = 0;
  for (const auto& region : r->regions) {
    if (region.bone == Bone::kFibula) fibula = region.label;
  }
  ASSERT_NE(fibula, 0) << r->regions.size() << " regions";
  EXPECT_TRUE(r->regions[0].base);
  EXPECT_GT(Dice(r->labels, r->regions[0].label, scene.truth, 1), 0.9);
  EXPECT_GT(Dice(r->labels, fibula, scene.truth, 2), 0.9);

  // Without the cut the fibula grows from the tibia's seed and stays in it.
  SegmentOptions off;
  off.shaft_split = false;
  const auto joined = Segment(scene.ct, off);
  ASSERT_TRUE(joined.ok());
  EXPECT_EQ(joined->shaft_cuts, 0);
  for (const auto& region : joined->regions) EXPECT_NE(region.bone, Bone::kFibula);
  EXPECT_EQ(BestMatch(*joined, scene.truth, 1), BestMatch(*joined, scene.truth, 2));
}

TEST(Segment, TheMergeStepSaysWhereTwoFragmentsMetAndWhyTheyStayApart) {
  const auto r = Segment(ShaftsJoinedAtTheAnkle().ct);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_FALSE(r->contacts.empty());
  // Widest first; the widest is where the shaft cut's flood met, in the bar
  // (0 < x < 7, |y| < 3.2, -22 < z < -10). Dense, but narrower than a
  // merge needs (ratio 0.46 when written) and not deep enough for a thick neck.
  const RegionContact& bar = r->contacts.front();
  EXPECT_GT(bar.centre_mm.x(), -1.0);
  EXPECT_LT(bar.centre_mm.x(), 8.0);
  EXPECT_LT(std::abs(bar.centre_mm.y()), 3.5);
  EXPECT_GT(bar.centre_mm.z(), -23.0);
  EXPECT_LT(bar.centre_mm.z(), -9.0);
  EXPECT_EQ(bar.outcome, RegionContact::Outcome::kNarrow)
      << OutcomeName(bar.outcome) << " ratio " << bar.ratio;
  EXPECT_LT(bar.ratio, SegmentOptions{}.merge_contact_ratio);
  EXPECT_GT(bar.faces, 0);
  EXPECT_LT(bar.depth_mm, bar.shallower_depth_mm);
  EXPECT_GE(bar.volume_mm3[0], bar.volume_mm3[1]);
  for (size_t c = 1; c < r->contacts.size(); ++c) EXPECT_LE(r->contacts[c].faces, r->contacts[c - 1].faces);
  // The log and the count agree.
  const auto merged = std::count_if(r->contacts.begin(), r->contacts.end(), [](const RegionContact& c) {
    return c.outcome == RegionContact::Outcome::kMerged;
  });
  EXPECT_EQ(merged, r->merges);
}

TEST(Segment, RejectsScanWithoutBone) {
  ImageGeometry g;
  g.size = {20, 20, 20};
  Volume ct(g, 40);
  const auto r = Segment(ct);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("bone"), std::string::npos);
}

}  // namespace
}  // namespace fracrecon::segment
