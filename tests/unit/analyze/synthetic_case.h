// A small case with known answers for the analysis tests: boxes as fragments
// with classes by face normal, a solve result with a base, a placed, an
// unplaced fragment, and a fibula outside the puzzle.
#pragma once

#include <memory>
#include <numbers>
#include <vector>

#include "engine/analyze/analyze.h"
#include "engine/core/mesh_primitives.h"

namespace fracrecon::analyze::testing {

// Classes by face normal: -y articular, ±x fracture, the rest periosteal.
// On a box of extent (a, b, c): articular a·c, fracture 2·b·c, periosteal the rest.
inline std::vector<SurfaceClass> ClassesByNormal(const Mesh& mesh) {
  const Vertices n = FaceNormals(mesh);
  std::vector<SurfaceClass> c(static_cast<size_t>(mesh.TriangleCount()), SurfaceClass::kPeriosteal);
  for (int f = 0; f < mesh.TriangleCount(); ++f) {
    if (n(f, 1) < -0.9) c[static_cast<size_t>(f)] = SurfaceClass::kArticular;
    if (std::abs(n(f, 0)) > 0.9) c[static_cast<size_t>(f)] = SurfaceClass::kFracture;
  }
  return c;
}

struct SyntheticCase {
  Mesh base_mesh, placed_mesh, unplaced_mesh, fibula_mesh;
  solve::SolveResult solve;
  AnalyzeInput input;
  RigidTransform placed_transform;  // F2: fractured → reduced
};

// F1 base: box (0,0,0)-(40,20,10). F2 placed: box (60,0,0)-(100,20,10) (a
// 40 x 20 x 10 box, longest along x) with a 30° turn about z and a shift.
// F3 unplaced: box (0,40,0)-(10,50,10). F4 fibula: box (-40,0,0)-(-30,10,60).
inline std::unique_ptr<SyntheticCase> MakeSyntheticCase() {
  auto c = std::make_unique<SyntheticCase>();
  c->base_mesh = MakeBox({0, 0, 0}, {40, 20, 10});
  c->placed_mesh = MakeBox({60, 0, 0}, {100, 20, 10});
  c->unplaced_mesh = MakeBox({0, 40, 0}, {10, 50, 10});
  c->fibula_mesh = MakeBox({-40, 0, 0}, {-30, 10, 60});
  c->placed_transform = RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitZ(), std::numbers::pi / 6,
                                                      Eigen::Vector3d(-30, 5, 2));

  solve::SolveResult& s = c->solve;
  s.global_alignment_error_mm = 0.4;
  s.template_result.residual_mean_mm = 0.3;
  s.template_result.passed_staged_test = true;
  s.global.ran = true;
  s.base.id = "F1";
  s.base.status = solve::FragmentStatus::kBase;
  s.base.alignment_error_mm = 0.2;
  s.base.vertex_distances_mm = Eigen::VectorXd::Constant(8, 0.2);
  s.base.sampled_points = 100;
  s.base.matched_points = 90;
  s.base.unmatched_points = 10;
  s.fragments.resize(2);
  solve::FragmentSolveResult& placed = s.fragments[0];
  placed.id = "F2";
  placed.status = solve::FragmentStatus::kPlaced;
  placed.transform = c->placed_transform;
  placed.alignment_error_mm = 1.5;
  placed.vertex_distances_mm.resize(7);
  placed.vertex_distances_mm << 0.1, -0.3, 0.26, 2.99, 3.0, 5.0, -0.0;
  placed.sampled_points = 50;
  placed.matched_points = 40;
  placed.unmatched_points = 10;
  solve::FragmentSolveResult& unplaced = s.fragments[1];
  unplaced.id = "F3";
  unplaced.status = solve::FragmentStatus::kUnplaced;
  // A solver bug or an edit could leave a pose here; the contract says identity.
  unplaced.transform = RigidTransform::FromAxisAngle(Eigen::Vector3d::UnitX(), 0.5, Eigen::Vector3d(1, 2, 3));
  unplaced.why_unplaced = "no hypothesis passed stage 2 <4γ>";
  unplaced.sampled_points = 12;
  unplaced.unmatched_points = 12;

  AnalyzeInput& in = c->input;
  in.solve = &s;
  in.engine_version = "test";
  in.timings_s = {{"segment", 1.5}, {"solve", 2.0}};
  in.fragments.push_back(
      {"F1", 1, io::FragmentBone::kTibia, &c->base_mesh, ClassesByNormal(c->base_mesh), &s.base});
  in.fragments.push_back(
      {"F2", 2, io::FragmentBone::kTibia, &c->placed_mesh, ClassesByNormal(c->placed_mesh), &s.fragments[0]});
  in.fragments.push_back({"F3", 3, io::FragmentBone::kTibia, &c->unplaced_mesh,
                          ClassesByNormal(c->unplaced_mesh), &s.fragments[1]});
  in.fragments.push_back({"F4", 7, io::FragmentBone::kFibula, &c->fibula_mesh, {}, nullptr});
  return c;
}

}  // namespace fracrecon::analyze::testing
