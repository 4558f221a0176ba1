// Pose validation on the case that placed a demo fragment wrong: a piece of a
// near-cylindrical shaft fits the periosteal surface just as well spun 180°
// about its surface normal, so the fit alone cannot tell; the spun piece then
// lies inside the base fragment, which two pieces of one bone never do.
#include "engine/solve/pose_validation.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>

#include <gtest/gtest.h>

#include "engine/solve/curvature_sampling.h"
#include "engine/solve/hypothesis.h"
#include "engine/solve/solve.h"
#include "engine/surface/label_surface.h"
#include "tests/unit/solve/synthetic_fracture.h"

namespace fracrecon::solve {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

// An elliptic rod (semi-axes 12 x 10 mm, z in [-40, 40], a gentle bulge
// symmetric about z = -13) voxelised at 0.6 mm. Label 2 is a shaft fragment:
// x >= 5, from z = -30 up to a slanted fracture z = y + 10; label 1,
// the base, is the rest of the rod.
struct Shaft {
  Mesh whole, base, fragment;  // reduced (anatomic) frame
  std::vector<uint8_t> fragment_outer, base_outer;
};

double Bulge(double z) { return 1.0 + 0.06 * std::cos((z + 13.0) * std::numbers::pi / 40.0); }

std::vector<uint8_t> OuterFaces(const Mesh& m) {
  std::vector<uint8_t> outer(static_cast<size_t>(m.TriangleCount()), 0);
  for (int t = 0; t < m.TriangleCount(); ++t) {
    const Eigen::Vector3d c = (m.vertices.row(m.triangles(t, 0)) + m.vertices.row(m.triangles(t, 1)) +
                               m.vertices.row(m.triangles(t, 2))) /
                              3.0;
    const double s = Bulge(c.z());
    const double e = std::hypot(c.x() / (12.0 * s), c.y() / (10.0 * s));
    outer[static_cast<size_t>(t)] = e > 0.93 && std::abs(c.z()) < 39.0 ? 1 : 0;
  }
  return outer;
}

const Shaft& MakeShaft() {
  static const Shaft shaft = [] {
    ImageGeometry g;
    g.spacing_mm = {0.6, 0.6, 0.6};
    g.size = {50, 42, 145};
    g.origin_mm = {-15.0, -12.6, -43.2};
    LabelVolume parts(g, 0), rod(g, 0);
    for (int k = 0; k < g.size.z(); ++k) {
      for (int j = 0; j < g.size.y(); ++j) {
        for (int i = 0; i < g.size.x(); ++i) {
          const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
          const double s = Bulge(p.z());
          if (std::hypot(p.x() / (12.0 * s), p.y() / (10.0 * s)) > 1.0 || std::abs(p.z()) > 40.0) continue;
          rod.at(i, j, k) = 1;
          const bool fragment = p.x() >= 5.0 && p.z() >= -30.0 && p.z() <= 1.0 * (p.y() + 10.0);
          parts.at(i, j, k) = fragment ? 2 : 1;
        }
      }
    }
    Shaft s;
    s.whole = surface::ExtractLabelSurface(rod, 1).value().mesh;
    s.base = surface::ExtractLabelSurface(parts, 1).value().mesh;
    s.fragment = surface::ExtractLabelSurface(parts, 2).value().mesh;
    s.fragment_outer = OuterFaces(s.fragment);
    s.base_outer = OuterFaces(s.base);
    return s;
  }();
  return shaft;
}

// Everything the staged test and the validation need, in the reduced frame
// (the template frame: the base is in place).
struct Setup {
  double gamma = 0.0;
  IcpTarget target;
  OrientedPoints outer_samples, body_samples, fracture_samples, base_body;
  KdTree base_tree;
  PoseValidationInput validation;
  StagedTestOptions staged;
};

std::unique_ptr<Setup> MakeSetup() {
  const Shaft& s = MakeShaft();
  auto u = std::make_unique<Setup>();
  u->gamma = MeanEdgeLength(s.whole);
  const double g = u->gamma;
  const OrientedPoints whole = MeshOrientedPoints(s.whole, 2 * g);
  u->target = IcpTarget(whole.points, whole.normals);
  const OrientedPoints outer = MeshOrientedPoints(SubmeshOfFaces(s.fragment, s.fragment_outer), 2 * g);
  u->outer_samples = SelectPoints(outer, SampleByDistance(outer.points, 1.5 * g, 1));
  const OrientedPoints body = MeshOrientedPoints(s.fragment, g);
  const std::vector<int> picked = SampleByDistance(body.points, 1.5 * g, 2);
  u->body_samples = SelectPoints(body, picked);
  std::vector<uint8_t> on_outer(static_cast<size_t>(s.fragment.VertexCount()), 0);
  for (int t = 0; t < s.fragment.TriangleCount(); ++t) {
    if (s.fragment_outer[static_cast<size_t>(t)] == 0) continue;
    for (int k = 0; k < 3; ++k) on_outer[static_cast<size_t>(s.fragment.triangles(t, k))] = 1;
  }
  std::vector<int> fracture;
  for (const int v : picked) {
    if (on_outer[static_cast<size_t>(v)] == 0) fracture.push_back(v);
  }
  u->fracture_samples = SelectPoints(body, fracture);
  u->base_body = MeshOrientedPoints(s.base, g);
  u->base_tree = KdTree(u->base_body.points);
  u->validation = {
      .body = &u->body_samples,
      .fracture = &u->fracture_samples,
      .neighbours = {{.points = &u->base_body, .tree = &u->base_tree, .pose = RigidTransform::Identity()}}};
  u->staged.thresholds_mm = {4 * g, 2 * g, g};
  u->staged.batch_size = 1;  // the paper's rule: the first pose that passes wins
  u->staged.validation_options = {.contact_tolerance_mm = g,
                                  .max_depth_mm = 8 * g,
                                  .outside_tolerance_mm = 2 * g,
                                  .slide_noise_floor_mm = 0.25 * g,
                                  .slide_gate_mm = 2 * g};
  return u;
}

TEST(PoseValidation, TruePoseOfAShaftFragmentPassesAndTheSpunPoseOverlapsTheBase) {
  const auto u = MakeSetup();
  const RigidTransform truth = RigidTransform::Identity();
  const PoseValidation right =
      ValidatePose(truth, u->validation, u->outer_samples, u->target, u->staged.validation_options);
  EXPECT_TRUE(right.passed) << right.failed;
  EXPECT_LT(right.overlap_fraction, 0.02);
  EXPECT_LT(right.outside_fraction, 0.02);
  std::printf("  true pose: overlap %.3f outside %.3f slide %.2f mm (gamma %.2f)\n", right.overlap_fraction,
              right.outside_fraction, right.slide_mm, u->gamma);
  const RigidTransform spun = SpunAboutMeanNormal(u->outer_samples, truth);
  ASSERT_GT(AngleBetween(spun, truth) * kDeg, 170.0);
  const PoseValidation wrong =
      ValidatePose(spun, u->validation, u->outer_samples, u->target, u->staged.validation_options);
  EXPECT_FALSE(wrong.passed);
  EXPECT_EQ(wrong.failed, "overlap");
  EXPECT_GT(wrong.overlap_fraction, 2 * u->staged.validation_options.max_overlap_fraction);
  std::printf("  spun pose: overlap %.3f outside %.3f slide %.2f mm\n", wrong.overlap_fraction,
              wrong.outside_fraction, wrong.slide_mm);
  // Pushed 8 mm outward off the shaft, the fracture faces leave the template.
  RigidTransform out = truth;
  out.translation = Eigen::Vector3d(8.0, 0, 0);
  PoseValidationInput alone = u->validation;
  alone.neighbours.clear();
  const PoseValidation outside =
      ValidatePose(out, alone, u->outer_samples, u->target, u->staged.validation_options);
  EXPECT_EQ(outside.failed, "outside");
  EXPECT_GT(outside.outside_fraction, u->staged.validation_options.max_outside_fraction);
}

TEST(PoseValidation, SpunShaftFragmentIsNotPlacedWrong) {
  const auto u = MakeSetup();
  // The fragment in a fractured position; the truth maps it back.
  const RigidTransform move = RigidTransform::FromAxisAngle(Eigen::Vector3d(0.3, 1, 0.2).normalized(),
                                                            50 / kDeg, Eigen::Vector3d(25, -10, -20));
  const RigidTransform truth = move.Inverse();
  const OrientedPoints samples = TransformPoints(u->outer_samples, move);
  const OrientedPoints body = TransformPoints(u->body_samples, move);
  const OrientedPoints fracture = TransformPoints(u->fracture_samples, move);
  PoseValidationInput validation = u->validation;
  validation.body = &body;
  validation.fracture = &fracture;
  // The descriptors proposed the spun pose first (as in the demo case), the
  // true one second; both start 1 mm / 2° off.
  const RigidTransform nudge = RigidTransform::FromAxisAngle(Eigen::Vector3d(1, -1, 0.5).normalized(),
                                                             2 / kDeg, Eigen::Vector3d(0.6, 0.5, -0.6));
  const RigidTransform spun = nudge * SpunAboutMeanNormal(samples, truth);
  const std::vector<RigidTransform> poses = {spun, nudge * truth};

  // Without validation the spun pose fits the periosteal surface and wins:
  // the confident wrong answer.
  StagedTestOptions plain = u->staged;
  const HypothesisSearch before = TestHypothesesInOrder(poses, samples, u->target, nullptr, plain);
  ASSERT_TRUE(before.placed) << before.why;
  EXPECT_GT(AngleBetween(before.outcome.pose, truth) * kDeg, 150.0);
  std::printf("  without validation: placed %.1f deg off, error %.3f mm\n",
              AngleBetween(before.outcome.pose, truth) * kDeg, before.outcome.stage_errors_mm[2]);

  // With it, the spun pose is refused for lying inside the base and the true
  // pose is placed.
  StagedTestOptions checked = u->staged;
  checked.validation = &validation;
  const HypothesisSearch after = TestHypothesesInOrder(poses, samples, u->target, nullptr, checked);
  ASSERT_TRUE(after.placed) << after.why;
  EXPECT_EQ(after.winner, 1);
  EXPECT_EQ(after.rejected_by_validation, 1);
  EXPECT_EQ(after.rejected_by_check[0], 1);
  EXPECT_LT(testing::MeanTre(MakeShaft().fragment, after.outcome.pose * move, RigidTransform::Identity()),
            1.0);

  // Only the spun pose on offer: refused, unplaced, and the reason says why.
  const HypothesisSearch only = TestHypothesesInOrder({spun}, samples, u->target, nullptr, checked);
  EXPECT_FALSE(only.placed);
  EXPECT_NE(only.why.find("pose validation"), std::string::npos) << only.why;

  // Only the true pose on offer, with the ambiguity check and the symmetry
  // probe: the spun rival is tried and refused, so the true pose stands.
  checked.ambiguity_distance_mm = 3 * u->gamma;
  checked.symmetry_probe = true;
  const HypothesisSearch probed =
      TestHypothesesInOrder({nudge * truth}, samples, u->target, nullptr, checked);
  EXPECT_TRUE(probed.placed) << probed.why;
}

TEST(PoseValidation, SymmetryProbeRefusesASpunWinnerNothingElseCanTellApart) {
  // No neighbour to overlap: only the descriptors' spun pose is on offer and
  // it passes everything. Its own 180° spin (the true pose) fits as well, so
  // the fragment is refused as ambiguous instead of placed wrong.
  const auto u = MakeSetup();
  PoseValidationInput alone = u->validation;
  alone.neighbours.clear();
  StagedTestOptions checked = u->staged;
  checked.validation = &alone;
  checked.ambiguity_distance_mm = 3 * u->gamma;
  const RigidTransform spun = SpunAboutMeanNormal(u->outer_samples, RigidTransform::Identity());
  checked.symmetry_probe = false;
  const HypothesisSearch unprobed =
      TestHypothesesInOrder({spun}, u->outer_samples, u->target, nullptr, checked);
  ASSERT_TRUE(unprobed.placed) << unprobed.why;  // what happened before the probe
  EXPECT_GT(AngleBetween(unprobed.outcome.pose, RigidTransform::Identity()) * kDeg, 150.0);
  checked.symmetry_probe = true;
  const HypothesisSearch s = TestHypothesesInOrder({spun}, u->outer_samples, u->target, nullptr, checked);
  EXPECT_FALSE(s.placed);
  EXPECT_TRUE(s.ambiguous);
  EXPECT_TRUE(s.rival_from_symmetry_probe);
  EXPECT_NE(s.why.find("spun 180"), std::string::npos) << s.why;
}

// The ambiguity check alone (validation without neighbours, no symmetry
// probe, batches of 16), and 40 hypotheses 300 mm away that all fail: a
// search's list with its rivals far down it (decisions 0057, 0084).
struct RivalSearch {
  std::unique_ptr<Setup> u = MakeSetup();
  PoseValidationInput alone;
  StagedTestOptions checked;
  RivalSearch() : alone(u->validation), checked(u->staged) {
    alone.neighbours.clear();
    checked.validation = &alone;
    checked.ambiguity_distance_mm = 3 * u->gamma;
    checked.symmetry_probe = false;
    checked.batch_size = 16;
  }
  RivalSearch(const RivalSearch&) = delete;
  RivalSearch& operator=(const RivalSearch&) = delete;
};

void AddFailingHypotheses(std::vector<RigidTransform>& poses) {
  for (int i = 0; i < 40; ++i) {
    poses.push_back(
        RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitZ(), 0.1 * i, Eigen::Vector3d(300, 0, 0)));
  }
}

TEST(PoseValidation, ARivalRankedFarDownTheListStillRefusesTheWinner) {
  // The spun pose wins the first batch; the true pose, as good a fit, comes
  // after 40 hypotheses that fail (decision 0057: on a phantom case the rival
  // was past the 80th). One extra batch does not reach it and the spun pose
  // is placed wrong; searching every hypothesis refuses it as ambiguous.
  RivalSearch r;
  const auto& u = r.u;
  StagedTestOptions& checked = r.checked;
  std::vector<RigidTransform> poses = {SpunAboutMeanNormal(u->outer_samples, RigidTransform::Identity())};
  AddFailingHypotheses(poses);
  poses.push_back(RigidTransform::Identity());
  checked.ambiguity_extra_batches = 1;
  const HypothesisSearch near = TestHypothesesInOrder(poses, u->outer_samples, u->target, nullptr, checked);
  ASSERT_TRUE(near.placed) << near.why;
  EXPECT_GT(AngleBetween(near.outcome.pose, RigidTransform::Identity()) * kDeg, 150.0);
  checked.ambiguity_extra_batches = -1;
  const HypothesisSearch all = TestHypothesesInOrder(poses, u->outer_samples, u->target, nullptr, checked);
  EXPECT_FALSE(all.placed);
  EXPECT_TRUE(all.ambiguous) << all.why;
  EXPECT_LT(MeanPoseDistance(u->outer_samples, all.rival_pose, RigidTransform::Identity()), u->gamma);
}

TEST(PoseValidation, AnAmbiguousSearchRecordsItsPassingPosesAndTestsTheRestOnlyWhenAsked) {
  // The spun and the true pose both pass in the first batch: ambiguous. A
  // copy of each comes after 40 failing hypotheses; one of them is far from
  // the winner. The search lists what passed (HypothesisSearch::passing);
  // the far copy is tested, and listed, only with test_every_far_pose, and
  // the verdict does not change (decision 0084).
  RivalSearch r;
  const auto& u = r.u;
  StagedTestOptions& checked = r.checked;
  checked.ambiguity_error_ratio = 2.0;  // the spun pose fits a little worse: still a rival
  const RigidTransform spun = SpunAboutMeanNormal(u->outer_samples, RigidTransform::Identity());
  std::vector<RigidTransform> poses = {spun, RigidTransform::Identity()};
  AddFailingHypotheses(poses);
  poses.push_back(spun);
  poses.push_back(RigidTransform::Identity());
  const HypothesisSearch usual = TestHypothesesInOrder(poses, u->outer_samples, u->target, nullptr, checked);
  EXPECT_TRUE(usual.ambiguous) << usual.why;
  ASSERT_EQ(usual.passing.size(), 2u);
  EXPECT_GT(MeanPoseDistance(u->outer_samples, usual.passing[0].pose, RigidTransform::Identity()), u->gamma);
  EXPECT_LT(MeanPoseDistance(u->outer_samples, usual.passing[1].pose, RigidTransform::Identity()), u->gamma);
  for (const PassingPose& q : usual.passing) EXPECT_GE(q.error_mm, 0.0);
  checked.test_every_far_pose = true;
  const HypothesisSearch every = TestHypothesesInOrder(poses, u->outer_samples, u->target, nullptr, checked);
  EXPECT_TRUE(every.ambiguous);
  EXPECT_EQ(every.why, usual.why);
  ASSERT_EQ(every.passing.size(), 3u);
  EXPECT_GE(MeanPoseDistance(u->outer_samples, every.passing[2].pose, every.outcome.pose),
            checked.ambiguity_distance_mm);
}

TEST(PoseValidation, WeakestSlideIsLargeOnACylinderAndSmallOnABumpyBone) {
  const Mesh bone = testing::MakeSyntheticBone(4);
  const OrientedPoints all = MeshOrientedPoints(bone, 2.0);
  const IcpTarget target(all.points, all.normals);
  std::vector<int> distal;
  for (int v = 0; v < all.size(); ++v) {
    if (all.points(v, 2) < -15) distal.push_back(v);
  }
  const double bumpy =
      WeakestSlideMm(SelectPoints(all, distal), target, RigidTransform::Identity(), 2.0, 0.2);
  const auto u = MakeSetup();
  const double shaft =
      WeakestSlideMm(u->outer_samples, u->target, RigidTransform::Identity(), 2 * u->gamma, 0.2);
  std::printf("  slide: bumpy distal bone %.2f mm, shaft patch %.2f mm\n", bumpy, shaft);
  EXPECT_LT(bumpy, 1.0);
  EXPECT_GT(shaft, 2.0 * bumpy);
}

}  // namespace
}  // namespace fracrecon::solve
