// Training labels of the intact surface, on a hand-made face list whose
// features are set directly: which faces may teach the model "articular".
#include "engine/classify/training_labels.h"

#include <vector>

#include <gtest/gtest.h>

namespace fracrecon::classify {
namespace {

TEST(IntactTrainingLabels, AnArticularFaceNeedsADensePlateOfItsOwn) {
  // Four faces on the distal end of a tall mesh, all facing down with a
  // partner bone outside; they differ only in the dense-layer peak.
  Mesh mesh;
  mesh.vertices.resize(6, 3);
  mesh.vertices << 0, 0, 0, 10, 0, 0, 0, 10, 0, 10, 10, 0, 5, 5, 80, 0, 0, 1;
  mesh.triangles.resize(4, 3);
  mesh.triangles << 0, 1, 2, 1, 3, 2, 0, 2, 4, 1, 3, 4;
  ImageGeometry g;
  g.size = Eigen::Vector3i(60, 60, 120);
  g.spacing_mm = Eigen::Vector3d(1, 1, 1);
  g.origin_mm = Eigen::Vector3d(-25, -25, -20);
  const Volume ct(g);
  FaceProfiles profiles;
  profiles.centroids.resize(4, 3);
  profiles.normals.resize(4, 3);
  for (int f = 0; f < 4; ++f) {
    profiles.centroids.row(f) << 2.0 + 2 * f, 5, 1;
    profiles.normals.row(f) << 0, 0, -1;
  }
  const ScanReference ref{.soft_hu = 50, .dense_hu = 850};  // contrast 800
  FeatureMatrix x = FeatureMatrix::Zero(4, kProfileFeatureCount);
  x.col(kOutsideMax).setConstant(800);  // partner outside everywhere
  x(0, kPeakIn) = 900;                  // the plate
  x(1, kPeakIn) = 0.8 * 800 + 50 + 1;   // just above the default gate
  x(2, kPeakIn) = 0.8 * 800 + 50 - 1;   // just below it
  x(3, kPeakIn) = 500;                  // a face in the joint gap

  const std::vector<int> labels = IntactTrainingLabels(mesh, ct, profiles, x, ref);
  const int a = static_cast<int>(SurfaceClass::kArticular);
  EXPECT_EQ(labels[0], a);
  EXPECT_EQ(labels[1], a);
  EXPECT_EQ(labels[2], kNoLabel);
  EXPECT_EQ(labels[3], kNoLabel);

  IntactLabelOptions open;
  open.articular_min_peak_fraction = 0.0;
  for (int l : IntactTrainingLabels(mesh, ct, profiles, x, ref, open)) EXPECT_EQ(l, a);
}

// Decision 0078: the cancellous side is drawn from the thin cortex's level,
// the cortical side from the typical cortex's, so at fine voxels (a shaft
// twice as dense as the thin cortex) a thin-cortex face is neither an
// obviously cancellous nor an obviously cortical example.
TEST(SelfTrainingSplit, EachSideComesFromTheLevelThatBoundsIt) {
  const SelfTrainingOptions o;  // split 0.5, margin 0.15
  const SelfTrainingThresholds t = SelfTrainingSplit(300.0, 800.0, 1600.0, o);
  EXPECT_DOUBLE_EQ(t.split_hu, 550.0);
  EXPECT_DOUBLE_EQ(t.cancellous_below_hu, 475.0);
  EXPECT_DOUBLE_EQ(t.cortical_above_hu, 1145.0);
  // A thin-cortex face (peak 800) gets no label; cancellous (350) and shaft
  // (1500) faces do.
  FeatureMatrix x = FeatureMatrix::Zero(3, kProfileFeatureCount);
  x(0, kPeakIn) = 800.0;
  x(1, kPeakIn) = 350.0;
  x(2, kPeakIn) = 1500.0;
  const ScanReference ref{.soft_hu = 50, .dense_hu = 800};
  const std::vector<int> labels = SelfTrainingLabels(x, ref, t, o);
  EXPECT_EQ(labels[0], kNoLabel);
  EXPECT_EQ(labels[1], static_cast<int>(SurfaceClass::kFracture));
  EXPECT_EQ(labels[2], static_cast<int>(SurfaceClass::kPeriosteal));
}

TEST(SelfTrainingSplit, EqualLevelsGiveTheSymmetricSplit) {
  const SelfTrainingThresholds t = SelfTrainingSplit(300.0, 1000.0, 1000.0, SelfTrainingOptions{});
  EXPECT_DOUBLE_EQ(t.split_hu, 650.0);
  EXPECT_DOUBLE_EQ(t.cancellous_below_hu, 545.0);
  EXPECT_DOUBLE_EQ(t.cortical_above_hu, 755.0);
}

}  // namespace
}  // namespace fracrecon::classify
