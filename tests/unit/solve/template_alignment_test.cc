#include "engine/solve/template_alignment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include <gtest/gtest.h>

#include "engine/io/mesh_io.h"
#include "engine/solve/mirror.h"
#include "tests/test_support.h"
#include "tests/unit/solve/synthetic_fracture.h"

namespace fracrecon::solve {
namespace {

TEST(TemplateAlignment, PrincipalAxesAndIcpRecoverAMovedCopy) {
  const Mesh bone = testing::MakeSyntheticBone(4);
  const double g = MeanEdgeLength(bone);
  const DescriptorOptions d{.gamma_mm = g};
  const auto tm = BuildTemplateModel(bone, d);
  ASSERT_TRUE(tm.ok());
  // The "base": the proximal two thirds, moved 25°.
  std::vector<uint8_t> faces(static_cast<size_t>(bone.TriangleCount()), 0);
  for (int f = 0; f < bone.TriangleCount(); ++f) faces[static_cast<size_t>(f)] = bone.vertices(bone.triangles(f, 0), 2) > -15 ? 1 : 0;
  const RigidTransform move = RigidTransform::FromAxisAngle(Eigen::Vector3d(1, 0, 1).normalized(), 0.45,
                                                            Eigen::Vector3d(10, 5, -8));
  const Mesh base_mesh = Transformed(SubmeshOfFaces(bone, faces), move);
  const auto base = BuildFragmentModel(base_mesh, tm->bins, d);
  ASSERT_TRUE(base.ok());
  TemplateAlignmentOptions o;
  o.placement.staged.thresholds_mm = {8 * g, 4 * g, 2 * g};
  o.refine.max_correspondence_distance_mm = 3 * g;
  const auto a = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  EXPECT_TRUE(a->passed_staged_test);
  EXPECT_LT(testing::MeanTre(base_mesh, a->base_to_template, move.Inverse()), 0.05);
  EXPECT_LT(a->residual.mean_abs_distance_mm, 0.01);
}

// A contralateral bone that differs from the patient's away from the
// fracture (here: the proximal shaft bulges on one side, up to 3 mm): the
// whole-base fit is pulled by the bulge, the fit on the base's outer surface
// within 25 mm of its fracture edge is not, and that is where the fragments go.
TEST(TemplateAlignment, DistalFitIgnoresAProximalShapeDifference) {
  const Mesh bone = testing::MakeSyntheticBone(4);
  const double g = MeanEdgeLength(bone);
  Mesh contralateral = bone;
  const Vertices n = VertexNormals(bone);
  for (int v = 0; v < bone.VertexCount(); ++v) {
    const double z = bone.vertices(v, 2);
    const double t = std::clamp((z - 15.0) / 25.0, 0.0, 1.0);
    const double bulge = 3.0 * t * t * (3 - 2 * t) * std::max(0.0, n(v, 0));
    contralateral.vertices.row(v) += bulge * n.row(v);
  }
  contralateral.normals = VertexNormals(contralateral);
  const DescriptorOptions d{.gamma_mm = g};
  const auto tm = BuildTemplateModel(contralateral, d);
  ASSERT_TRUE(tm.ok());
  // The base: everything above z = -15 (the fracture edge), moved.
  std::vector<uint8_t> faces(static_cast<size_t>(bone.TriangleCount()), 0);
  for (int f = 0; f < bone.TriangleCount(); ++f)
    faces[static_cast<size_t>(f)] = bone.vertices(bone.triangles(f, 0), 2) > -15 ? 1 : 0;
  const RigidTransform move =
      RigidTransform::FromAxisAngle(Eigen::Vector3d(1, 0, 1).normalized(), 0.45, Eigen::Vector3d(10, 5, -8));
  const Mesh base_reduced = SubmeshOfFaces(bone, faces);
  const Mesh base_mesh = Transformed(base_reduced, move);
  const auto base = BuildFragmentModel(base_mesh, tm->bins, d);
  ASSERT_TRUE(base.ok());
  // The base's fracture edge: its vertices within 2 mm of the cut.
  std::vector<int> edge;
  for (int v = 0; v < base_reduced.VertexCount(); ++v) {
    if (base_reduced.vertices(v, 2) < -13.0) edge.push_back(v);
  }
  ASSERT_GT(edge.size(), 10u);
  Vertices fracture(static_cast<Eigen::Index>(edge.size()), 3);
  for (size_t i = 0; i < edge.size(); ++i)
    fracture.row(static_cast<Eigen::Index>(i)) = base_mesh.vertices.row(edge[i]);
  // TRE over the base's vertices near the fracture (where the fragments sit).
  Mesh near_fracture;
  {
    std::vector<uint8_t> near(static_cast<size_t>(base_reduced.TriangleCount()), 0);
    for (int f = 0; f < base_reduced.TriangleCount(); ++f) {
      near[static_cast<size_t>(f)] = base_reduced.vertices(base_reduced.triangles(f, 0), 2) < 5 ? 1 : 0;
    }
    near_fracture = Transformed(SubmeshOfFaces(base_reduced, near), move);
  }
  TemplateAlignmentOptions o;
  o.placement.staged.thresholds_mm = {8 * g, 4 * g, 2 * g};
  o.placement.staged.min_inlier_fraction = 0.6;
  o.refine = {.max_iterations = 80, .max_correspondence_distance_mm = 3 * g};
  o.residual_gate_mm = 3 * g;
  o.fracture_points = &fracture;
  o.distal_length_mm = 25.0;
  const auto a = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  ASSERT_TRUE(a->distal_fit) << a->distal_note;
  EXPECT_GT(a->distal_points, 40);
  EXPECT_LT(a->distal_points, base->samples.size());
  const double whole = testing::MeanTre(near_fracture, a->refine.transform, move.Inverse());
  const double distal = testing::MeanTre(near_fracture, a->base_to_template, move.Inverse());
  std::printf(
      "  near-fracture TRE: whole-base fit %.3f mm, distal fit %.3f mm; residual whole %.3f distal %.3f mm\n",
      whole, distal, a->whole_base_residual.mean_abs_distance_mm, a->distal_residual.mean_abs_distance_mm);
  EXPECT_GT(whole, 0.1);    // the bulge does pull the whole-base fit
  EXPECT_LT(distal, 0.02);  // the distal fit is not pulled
  EXPECT_LT(distal, 0.2 * whole);
  EXPECT_LT(a->distal_residual.mean_abs_distance_mm, a->whole_base_residual.mean_abs_distance_mm);

  // Without the fracture points (or with distal_length_mm 0) the result is the whole-base fit.
  o.distal_length_mm = 0.0;
  const auto w = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(w.ok());
  EXPECT_FALSE(w->distal_fit);
  EXPECT_NEAR(testing::MeanTre(near_fracture, w->base_to_template, a->refine.transform), 0.0, 1e-9);
}

// A body-of-revolution shaft does not pin the template's roll; the fibula
// beside it does (decision 0054). And a fibula that has moved away from its
// place beside the base is not used: the base-only fit stays, with a note.
TEST(TemplateAlignment, TheFibulaPinsTheRollOfAShaftOfRevolution) {
  Mesh tibia = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  Mesh fibula = tibia;
  for (int v = 0; v < tibia.VertexCount(); ++v) {
    const Eigen::Vector3d u = tibia.vertices.row(v).transpose();
    // A flared distal end (z < 0) pins the slide along the axis, not the roll.
    const double flare = 1.0 + 0.4 * std::pow(std::max(0.0, -u.z()), 2);
    tibia.vertices.row(v) = Eigen::Vector3d(12.0 * flare * u.x(), 12.0 * flare * u.y(), 45.0 * u.z()).transpose();
    fibula.vertices.row(v) = Eigen::Vector3d(24.0 + 3.0 * u.x(), 3.0 * u.y(), 40.0 * u.z()).transpose();
  }
  tibia.normals = VertexNormals(tibia);
  fibula.normals = VertexNormals(fibula);
  const double g = MeanEdgeLength(tibia);
  const DescriptorOptions d{.gamma_mm = g};
  const auto tm = BuildTemplateModel(tibia, d);
  ASSERT_TRUE(tm.ok());
  std::vector<uint8_t> faces(static_cast<size_t>(tibia.TriangleCount()), 0);
  for (int f = 0; f < tibia.TriangleCount(); ++f) faces[static_cast<size_t>(f)] = tibia.vertices(tibia.triangles(f, 0), 2) > -15 ? 1 : 0;
  const RigidTransform move =
      RigidTransform::FromAxisAngle(Eigen::Vector3d(0.3, 0.2, 1).normalized(), 0.35, Eigen::Vector3d(10, 5, -8));
  const Mesh base_mesh = Transformed(SubmeshOfFaces(tibia, faces), move);
  const auto base = BuildFragmentModel(base_mesh, tm->bins, d);
  ASSERT_TRUE(base.ok());
  const OrientedPoints template_fibula = MeshOrientedPoints(fibula, 2 * g);
  const IcpTarget fibula_target(template_fibula.points, template_fibula.normals);
  const auto beside = [&](const RigidTransform& where) {
    const OrientedPoints all = MeshOrientedPoints(Transformed(fibula, where), 2 * g);
    return FibulaBesideBase(SelectPoints(all, SampleByDistance(all.points, 1.5 * g, 3)), base->samples);
  };
  const OrientedPoints fractured_fibula = beside(move);
  ASSERT_GT(fractured_fibula.size(), 30);
  TemplateAlignmentOptions o;
  o.placement.staged.thresholds_mm = {8 * g, 4 * g, 2 * g};
  o.placement.staged.min_inlier_fraction = 0.6;
  o.refine = {.max_iterations = 80, .max_correspondence_distance_mm = 3 * g};
  o.residual_gate_mm = 3 * g;
  o.fibula_points = &fractured_fibula;
  o.template_fibula = &fibula_target;
  const auto a = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  EXPECT_TRUE(a->fibula_fit) << a->fibula_note;
  EXPECT_LT(a->fibula_residual.mean_abs_distance_mm, 0.05);
  const double rotation_error_deg = AngleBetween(a->base_to_template, move.Inverse()) * 180.0 / std::numbers::pi;
  EXPECT_LT(rotation_error_deg, 0.5);
  EXPECT_LT(testing::MeanTre(base_mesh, a->base_to_template, move.Inverse()), 0.1);

  // The fibula shifted 10 mm away from the base: not used, and the result is
  // the base-only fit.
  const OrientedPoints displaced = beside(RigidTransform{.translation = Eigen::Vector3d(10, 0, 0)} * move);
  o.fibula_points = &displaced;
  const auto b = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(b.ok()) << b.error().ToString();
  EXPECT_FALSE(b->fibula_fit);
  EXPECT_NE(b->fibula_note.find("fibula not used"), std::string::npos) << b->fibula_note;
  o.fibula_points = nullptr;
  const auto c = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(b->base_to_template.ToMatrix4().isApprox(c->base_to_template.ToMatrix4(), 1e-12));
  // Without the fibula the roll is whatever the coarse candidates left.
  const double alone_deg = AngleBetween(c->base_to_template, move.Inverse()) * 180.0 / std::numbers::pi;
  std::printf("  rotation error: with the fibula %.3f deg, base alone %.1f deg\n", rotation_error_deg, alone_deg);
  EXPECT_GT(alone_deg, 5.0);
}

// The real left/right pair of one person: the mirrored left tibia on the right
// one leaves about the asymmetry the data's README reports (1.17 mm mean
// nearest-vertex distance with point-to-point ICP).
TEST(TemplateAlignment, MirroredLeftVhfTibiaOnTheRightLeavesTheKnownAsymmetry) {
  FRACRECON_REQUIRE_SHARED(right_path, "denver-vh-bones/VHF_surfaces/Right/VHF_Right_Bone_Tibia_smooth.stl");
  FRACRECON_REQUIRE_SHARED(left_path, "denver-vh-bones/VHF_surfaces/Left/VHF_Left_Bone_Tibia_smooth.stl");
  const auto right = io::ReadStl(right_path);
  const auto left = io::ReadStl(left_path);
  ASSERT_TRUE(right.ok() && left.ok());
  const Mesh mirrored = MirrorMesh(*left, SagittalPlaneThroughCentroid(*left));
  ASSERT_GT(SignedVolume(mirrored), 0.0);
  const double g = MeanEdgeLength(mirrored);
  const DescriptorOptions d{.gamma_mm = g, .max_descriptors = 300};
  const auto tm = BuildTemplateModel(mirrored, d);
  const auto base = BuildFragmentModel(*right, tm->bins, d);
  ASSERT_TRUE(tm.ok() && base.ok());
  TemplateAlignmentOptions o;
  o.coarse = TemplateCoarse::kPrincipalAxes;
  o.placement.staged.thresholds_mm = {8 * g, 4 * g, 2 * g};
  o.placement.staged.min_inlier_fraction = 0.6;
  o.refine = {.max_iterations = 80, .max_correspondence_distance_mm = 3 * g};
  const auto a = AlignTemplateToBase(*tm, *base, o);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  std::printf("  VHF: γ %.2f mm, point mean %.3f rms %.3f mm, point-to-plane %.3f mm, inliers %.3f\n", g,
              a->residual_point_mean_mm, a->residual_point_rms_mm, a->residual.mean_abs_distance_mm,
              a->residual.inlier_fraction);
  EXPECT_GT(a->residual_point_mean_mm, 0.6);  // not the same bone
  EXPECT_LT(a->residual_point_mean_mm, 1.6);
  EXPECT_GT(a->residual.inlier_fraction, 0.9);
}

}  // namespace
}  // namespace fracrecon::solve
