#include "engine/analyze/analyze.h"

#include <gtest/gtest.h>

#include <numbers>

#include "engine/core/fragment_motion.h"
#include "engine/core/mesh_primitives.h"
#include "tests/unit/analyze/synthetic_case.h"

namespace fracrecon::analyze {
namespace {

using testing::MakeSyntheticCase;

constexpr double kDeg = 180.0 / std::numbers::pi;

TEST(FragmentMotion, BoxTurnedAboutItsLongAxisHasNoAngularDislocation) {
  const Mesh box = MakeBox({0, 0, 0}, {40, 20, 10});  // longest along x
  const RigidTransform t = RigidTransform::RotationAbout({20, 10, 5}, Eigen::Vector3d::UnitX(), 50.0 / kDeg);
  const FragmentMotionMeasures m = MeasureFragmentMotion(box, t);
  EXPECT_LT((m.centroid_mm - Eigen::Vector3d(20, 10, 5)).norm(), 1e-9);
  EXPECT_NEAR(m.displacement_mm, 0.0, 1e-9);  // turned about its own centroid
  EXPECT_NEAR(m.angular_dislocation_deg, 0.0, 1e-6);
  EXPECT_NEAR(m.rotation_angle_deg, 50.0, 1e-9);
  EXPECT_NEAR(std::abs(m.principal_axis.x()), 1.0, 1e-9);
}

TEST(FragmentMotion, AxisAngleIsMeasuredBetweenLines) {
  const Mesh box = MakeBox({0, 0, 0}, {40, 20, 10});
  // 150° about z turns the x axis to a line 30° from it.
  const RigidTransform t = RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitZ(), 150.0 / kDeg, {3, 4, 0});
  const FragmentMotionMeasures m = MeasureFragmentMotion(box, t);
  EXPECT_NEAR(m.angular_dislocation_deg, 30.0, 1e-6);
  EXPECT_NEAR(m.rotation_angle_deg, 150.0, 1e-6);
  const Eigen::Vector3d c(20, 10, 5);
  EXPECT_LT((m.displacement_vector_mm - (c - t.Apply(c))).norm(), 1e-9);
  EXPECT_NEAR(m.displacement_mm, (c - t.Apply(c)).norm(), 1e-9);
}

TEST(Histogram, EdgesAndCountsFollowTheBinsAndOverflow) {
  const AnalyzeOptions options;  // 0.25 mm to 3 mm, then overflow
  const std::vector<double> edges = HistogramEdges(options, 5.0);
  ASSERT_EQ(edges.size(), 14u);
  EXPECT_DOUBLE_EQ(edges[0], 0.0);
  EXPECT_DOUBLE_EQ(edges[1], 0.25);
  EXPECT_DOUBLE_EQ(edges[12], 3.0);
  EXPECT_DOUBLE_EQ(edges[13], 5.0);
  // Without values beyond the range the overflow bin is one bin wide.
  EXPECT_DOUBLE_EQ(HistogramEdges(options, 1.0).back(), 3.25);

  Eigen::VectorXd d(7);
  d << 0.1, -0.3, 0.26, 2.99, 3.0, 5.0, -0.0;
  const std::vector<int64_t> counts = HistogramCounts(d, edges);
  ASSERT_EQ(counts.size(), 13u);
  EXPECT_EQ(counts[0], 2);   // 0.1 and -0.0
  EXPECT_EQ(counts[1], 2);   // |-0.3| and 0.26
  EXPECT_EQ(counts[11], 1);  // 2.99
  EXPECT_EQ(counts[12], 2);  // 3.0 (lower edge inclusive) and 5.0 (last bin closed)
  int64_t sum = 0;
  for (const int64_t c : counts) sum += c;
  EXPECT_EQ(sum, 7);
}

TEST(ClassAreas, ClassesSumToTheTotal) {
  const Mesh box = MakeBox({0, 0, 0}, {40, 20, 10});
  auto a = ClassAreas(box, testing::ClassesByNormal(box));
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  EXPECT_NEAR(a->articular, 40 * 10, 1e-9);
  EXPECT_NEAR(a->fracture, 2 * 20 * 10, 1e-9);
  EXPECT_NEAR(a->periosteal, 40 * 10 + 2 * 40 * 20, 1e-9);
  EXPECT_NEAR(a->periosteal + a->fracture + a->articular, a->total, 1e-9);
  EXPECT_NEAR(a->total, 2 * (40 * 20 + 40 * 10 + 20 * 10), 1e-9);

  auto unclassified = ClassAreas(box, {});
  ASSERT_TRUE(unclassified.ok());
  EXPECT_NEAR(unclassified->total, a->total, 1e-9);
  EXPECT_EQ(unclassified->fracture, 0.0);

  EXPECT_FALSE(ClassAreas(box, std::vector<SurfaceClass>(3, SurfaceClass::kFracture)).ok());
}

TEST(Analyze, PerFragmentMeasuresMatchTheKnownShapesAndTransforms) {
  auto c = MakeSyntheticCase();
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->fragments.size(), 4u);
  EXPECT_EQ(r->base_fragment, "F1");
  EXPECT_EQ(r->engine_version.value_or(""), "test");
  EXPECT_DOUBLE_EQ(r->global_alignment_error_mm, 0.4);

  const io::ResultFragment& f1 = r->fragments[0];
  EXPECT_EQ(f1.status, io::FragmentStatus::kBase);
  EXPECT_TRUE(f1.transform.ToMatrix4().isIdentity(1e-12));
  EXPECT_NEAR(f1.volume_mm3, 40 * 20 * 10, 1e-6);
  EXPECT_NEAR(f1.displacement_mm, 0.0, 1e-12);
  EXPECT_NEAR(f1.outer_to_total_pct.value_or(-1), (2000.0 + 400.0) / 2800.0 * 100.0, 1e-9);
  EXPECT_EQ(f1.surface, "fragments/F1.stl");
  EXPECT_EQ(f1.reduced_surface, "reduced/F1.stl");

  const io::ResultFragment& f2 = r->fragments[1];
  EXPECT_EQ(f2.status, io::FragmentStatus::kPlaced);
  EXPECT_LT((f2.transform.ToMatrix4() - c->placed_transform.ToMatrix4()).cwiseAbs().maxCoeff(), 1e-12);
  const Eigen::Vector3d centroid(80, 10, 5);
  EXPECT_LT((f2.centroid_mm - centroid).norm(), 1e-9);
  // Reduced centroid, by hand: 30° about z, then the shift.
  const double ca = std::cos(std::numbers::pi / 6), sa = std::sin(std::numbers::pi / 6);
  const Eigen::Vector3d reduced(ca * 80 - sa * 10 - 30, sa * 80 + ca * 10 + 5, 5 + 2);
  EXPECT_LT((f2.displacement_vector_mm.value() - (centroid - reduced)).norm(), 1e-9);
  EXPECT_NEAR(f2.displacement_mm, (centroid - reduced).norm(), 1e-9);
  EXPECT_NEAR(f2.angular_dislocation_deg, 30.0, 1e-6);
  EXPECT_NEAR(f2.rotation_angle_deg.value_or(-1), 30.0, 1e-9);
  EXPECT_DOUBLE_EQ(f2.alignment_error_mm, 1.5);
  ASSERT_TRUE(f2.alignment_error_histogram && f2.alignment_error_histogram->counts);
  EXPECT_EQ(f2.alignment_error_histogram->counts->size(), 13u);
  EXPECT_EQ(f2.alignment_error_histogram->counts->back(), 2);
  EXPECT_DOUBLE_EQ(f2.alignment_error_histogram->bin_edges_mm->back(), 5.0);
  ASSERT_TRUE(f2.points);
  EXPECT_EQ(f2.points->sampled.value_or(-1), 50);
  EXPECT_EQ(f2.points->matched.value_or(-1), 40);
  EXPECT_EQ(f2.points->unmatched.value_or(-1), 10);

  const io::ResultFragment& f3 = r->fragments[2];
  EXPECT_EQ(f3.status, io::FragmentStatus::kUnplaced);
  EXPECT_TRUE(f3.transform.ToMatrix4().isIdentity(1e-12)) << "unplaced must report the identity";
  EXPECT_EQ(f3.displacement_mm, 0.0);
  EXPECT_EQ(f3.angular_dislocation_deg, 0.0);
  EXPECT_FALSE(f3.alignment_error_histogram.has_value());

  const io::ResultFragment& f4 = r->fragments[3];
  EXPECT_EQ(f4.bone.value(), io::FragmentBone::kFibula);
  EXPECT_EQ(f4.status, io::FragmentStatus::kUnplaced);
  EXPECT_EQ(f4.label, 7);
  EXPECT_TRUE(f4.transform.ToMatrix4().isIdentity(1e-12));
  EXPECT_FALSE(f4.outer_to_total_pct.has_value());  // unclassified
  EXPECT_FALSE(f4.points.has_value());
}

TEST(Analyze, SeverityCountsTibialFragmentsOnly) {
  auto c = MakeSyntheticCase();
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->severity.fragment_count, 3);  // F1..F3; the fibula is not a fragment
  // Fracture area: the ±x faces of the three tibial boxes.
  EXPECT_NEAR(r->severity.total_fracture_area_mm2, 2 * 200.0 + 2 * 200.0 + 2 * 100.0, 1e-9);
  EXPECT_EQ(r->severity.articular_fragment_count.value_or(-1), 3);
  EXPECT_NEAR(r->severity.max_displacement_mm.value_or(-1), r->fragments[1].displacement_mm, 1e-12);
  EXPECT_NEAR(r->severity.max_angular_dislocation_deg.value_or(-1), 30.0, 1e-6);
}

TEST(Analyze, AddsAnalyzeAndTotalTimings) {
  auto c = MakeSyntheticCase();
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_TRUE(r->timings_s.contains("analyze"));
  ASSERT_TRUE(r->timings_s.contains("total"));
  EXPECT_GE(r->timings_s.at("analyze"), 0.0);
  EXPECT_NEAR(r->timings_s.at("total"), 1.5 + 2.0 + r->timings_s.at("analyze"), 1e-12);

  c->input.timings_s["total"] = 10.0;
  auto kept = Analyze(c->input);
  ASSERT_TRUE(kept.ok());
  EXPECT_DOUBLE_EQ(kept->timings_s.at("total"), 10.0);
}

TEST(Analyze, ResultRoundTripsThroughTheContract) {
  auto c = MakeSyntheticCase();
  auto r = Analyze(c->input);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  auto json = io::FormatResultJson(*r);
  ASSERT_TRUE(json.ok()) << json.error().ToString();
  auto back = io::ParseResultJson(*json, "analyze_test");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  ASSERT_EQ(back->fragments.size(), r->fragments.size());
  for (size_t i = 0; i < r->fragments.size(); ++i) {
    EXPECT_EQ(back->fragments[i].id, r->fragments[i].id);
    EXPECT_EQ(back->fragments[i].status, r->fragments[i].status);
    EXPECT_NEAR(back->fragments[i].displacement_mm, r->fragments[i].displacement_mm, 1e-9);
    EXPECT_NEAR(back->fragments[i].area_mm2.total, r->fragments[i].area_mm2.total, 1e-9);
  }
  EXPECT_EQ(back->severity.fragment_count, 3);
}

TEST(Analyze, RejectsInputsThatBreakTheContract) {
  {
    auto c = MakeSyntheticCase();
    c->input.fragments[0].face_class.pop_back();
    EXPECT_FALSE(Analyze(c->input).ok());
  }
  {
    auto c = MakeSyntheticCase();
    c->input.fragments[1].mesh = nullptr;
    EXPECT_FALSE(Analyze(c->input).ok());
  }
  {
    auto c = MakeSyntheticCase();  // two bases
    c->solve.fragments[0].status = solve::FragmentStatus::kBase;
    EXPECT_FALSE(Analyze(c->input).ok());
  }
  {
    auto c = MakeSyntheticCase();  // the contract's id pattern
    c->input.fragments[2].id = "frag3";
    auto r = Analyze(c->input);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
  {
    auto c = MakeSyntheticCase();
    c->input.solve = nullptr;
    EXPECT_FALSE(Analyze(c->input).ok());
  }
}

TEST(Analyze, UnplacedReasonNamesTheSolverReasonOrTheBone) {
  auto c = MakeSyntheticCase();
  EXPECT_EQ(UnplacedReason(c->input.fragments[0]), "");
  EXPECT_EQ(UnplacedReason(c->input.fragments[2]), "no hypothesis passed stage 2 <4γ>");
  EXPECT_NE(UnplacedReason(c->input.fragments[3]).find("fibula"), std::string::npos);
}

}  // namespace
}  // namespace fracrecon::analyze
