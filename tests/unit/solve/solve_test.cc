// End-to-end: a synthetic bone cut into pieces, moved randomly, solved against
// its mirrored contralateral copy.
#include "engine/solve/solve.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/test_support.h"
#include "tests/unit/solve/synthetic_fracture.h"

namespace fracrecon::solve {
namespace {

using fracrecon::testing::CutSyntheticBone;
using fracrecon::testing::MakeForeignBlob;
using fracrecon::testing::MakeIntact;
using fracrecon::testing::MakeSolveInput;
using fracrecon::testing::MakeSyntheticBone;
using fracrecon::testing::MeanTre;

constexpr double kDeg = 180.0 / std::numbers::pi;

const Mesh& Bone() {
  static const Mesh bone = MakeSyntheticBone(5);
  return bone;
}

void ExpectRecovered(const testing::SyntheticCase& c, const SolveResult& r, double max_tre_mm, double max_angle_deg) {
  ASSERT_EQ(r.fragments.size(), c.pieces.size() + (r.fragments.size() > c.pieces.size() ? 1 : 0));
  for (size_t k = 0; k < c.pieces.size(); ++k) {
    const FragmentSolveResult& f = r.fragments[k];
    SCOPED_TRACE("fragment " + f.id);
    ASSERT_EQ(f.status, FragmentStatus::kPlaced) << f.why_unplaced;
    const double tre = MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth);
    const double angle = AngleBetween(f.transform, c.pieces[k].truth) * kDeg;
    EXPECT_LT(tre, max_tre_mm);
    EXPECT_LT(angle, max_angle_deg);
    EXPECT_GT(f.matched_points, 0);
    EXPECT_EQ(f.matched_points + f.unmatched_points, f.sampled_points);
    EXPECT_EQ(f.vertex_distances_mm.size(), f.outer_vertices);
    std::printf("  %s: tre %.3f mm, angle %.3f deg, error %.3f mm, tested %d/%d, samples %d\n", f.id.c_str(), tre,
                angle, f.alignment_error_mm, f.hypotheses_tested, f.hypotheses, f.sampled_points);
  }
}

TEST(Solve, ExactMirrorTemplateRecoversEveryFragmentAndRejectsAForeignOne) {
  const auto c = CutSyntheticBone(Bone(), 4, 11);
  SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 3), 5);
  FragmentInput foreign;
  foreign.id = "X";
  foreign.mesh = MakeForeignBlob(9, Eigen::Vector3d(60, 40, -30), 10.0);
  in.fragments.push_back(foreign);
  const auto r = Solve(in);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  std::printf("  global: before %.4f after %.4f pen %d -> %d, iters %d %s\n", r->global.error_before_mm, r->global.error_mm,
              r->global.penetrating_points_before, r->global.penetrating_points_after, r->global.iterations, r->global.stop_reason.c_str());
  for (const auto& t : r->timings) std::printf("  %s: %.3f s\n", t.step.c_str(), t.seconds);
  ExpectRecovered(c, *r, 0.5, 2.0);
  EXPECT_EQ(r->fragments.back().status, FragmentStatus::kUnplaced);
  EXPECT_FALSE(r->fragments.back().why_unplaced.empty());
  EXPECT_TRUE(r->fragments.back().transform.rotation.isIdentity());
  EXPECT_EQ(r->base.status, FragmentStatus::kBase);
  // The template is the mirror of the bone itself: it fits the base exactly,
  // and its mirror flips handedness.
  EXPECT_LT(r->template_result.residual_mean_mm, 0.05);
  const Eigen::Matrix3d linear = r->template_result.intact_to_fractured.topLeftCorner<3, 3>();
  EXPECT_LT(linear.determinant(), 0.0);
  EXPECT_LT(r->global_alignment_error_mm, 0.1);
  EXPECT_TRUE(r->global.ran);

  // Re-running only the global alignment after a manual nudge of one fragment
  // pulls it back; fixing another keeps that one exactly where it was put.
  SolveResult edited = *r;
  const RigidTransform nudge = RigidTransform::FromAxisAngle(Eigen::Vector3d(0, 1, 1).normalized(), 1.5 / kDeg,
                                                             Eigen::Vector3d(0.8, -0.5, 0.4));
  edited.fragments[0].transform = nudge * edited.fragments[0].transform;
  ASSERT_GT(MeanTre(c.pieces[0].mesh, edited.fragments[0].transform, c.pieces[0].truth), 0.8);
  SolveInput adjusted = in;
  const RigidTransform fixed_pose = nudge * r->fragments[1].transform;
  adjusted.fragments[1].initial_pose = fixed_pose;
  adjusted.fragments[1].fix_pose = true;
  const auto g = SolveGlobalOnly(adjusted, edited);
  ASSERT_TRUE(g.ok()) << g.error().ToString();
  EXPECT_LT(MeanTre(c.pieces[0].mesh, g->fragments[0].transform, c.pieces[0].truth), 0.1);
  EXPECT_TRUE(g->fragments[1].fixed);
  EXPECT_LT((g->fragments[1].transform.ToMatrix4() - fixed_pose.ToMatrix4()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(g->fragments.back().status, FragmentStatus::kUnplaced);
}

// The assembly check (decision 0054): with the ring of bone between the base
// and the distal pieces missing, the pieces fit the exact template perfectly
// but touch nothing joined to the base. Without the check they are placed
// (rightly, here); with it they are reported unplaced, as a piece whose place
// rests on its outer surface alone is on a contralateral template.
TEST(Solve, PiecesThatTouchNothingJoinedToTheBaseAreNotPlaced) {
  const auto c = CutSyntheticBone(Bone(), 3, 11);
  SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 3), 5);
  std::vector<uint8_t> keep(static_cast<size_t>(in.base.mesh.TriangleCount()), 0);
  std::vector<uint8_t> outer;
  for (int f = 0; f < in.base.mesh.TriangleCount(); ++f) {
    bool above = true;
    for (int k = 0; k < 3; ++k) above = above && in.base.mesh.vertices(in.base.mesh.triangles(f, k), 2) > -5.0;
    keep[static_cast<size_t>(f)] = above ? 1 : 0;
    if (above) outer.push_back(in.base.outer_faces[static_cast<size_t>(f)]);
  }
  in.base.mesh = SubmeshOfFaces(in.base.mesh, keep);
  in.base.outer_faces = outer;
  SolveOptions loose;
  loose.require_connected = false;
  const auto placed = Solve(in, loose);
  ASSERT_TRUE(placed.ok()) << placed.error().ToString();
  ExpectRecovered(c, *placed, 0.5, 2.0);
  const auto checked = Solve(in);
  ASSERT_TRUE(checked.ok()) << checked.error().ToString();
  for (const FragmentSolveResult& f : checked->fragments) {
    SCOPED_TRACE(f.id);
    EXPECT_EQ(f.status, FragmentStatus::kUnplaced);
    EXPECT_NE(f.why_unplaced.find("outer surface alone"), std::string::npos) << f.why_unplaced;
    EXPECT_FALSE(f.connected_to_base);
    EXPECT_GE(f.assembly_contact_fraction, 0.0);
    EXPECT_TRUE(f.transform.rotation.isIdentity());
  }
  // With the base whole, the same pieces touch it and are placed.
  const auto whole = Solve(MakeSolveInput(c, MakeIntact(Bone(), 3), 5));
  ASSERT_TRUE(whole.ok());
  ExpectRecovered(c, *whole, 0.5, 2.0);
  for (const FragmentSolveResult& f : whole->fragments) EXPECT_TRUE(f.connected_to_base) << f.id;
}

TEST(Solve, SameSeedGivesIdenticalTransforms) {
  const auto c = CutSyntheticBone(Bone(), 3, 31);
  const SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 8, 0.3, 0.1), 42);
  const auto a = Solve(in);
  const auto b = Solve(in);
  ASSERT_TRUE(a.ok() && b.ok());
  for (size_t k = 0; k < c.pieces.size(); ++k) {
    EXPECT_EQ(a->fragments[k].status, b->fragments[k].status);
    EXPECT_EQ(a->fragments[k].transform.ToMatrix4(), b->fragments[k].transform.ToMatrix4()) << k;
    EXPECT_EQ(a->fragments[k].hypotheses_tested, b->fragments[k].hypotheses_tested);
  }
  EXPECT_EQ(a->template_result.mirrored_to_fractured.ToMatrix4(), b->template_result.mirrored_to_fractured.ToMatrix4());
}

TEST(Solve, RejectsMalformedInput) {
  const auto c = CutSyntheticBone(Bone(), 3, 31);
  SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 8), 1);
  in.fragments[0].outer_faces.pop_back();
  EXPECT_EQ(Solve(in).error().code, ErrorCode::kInvalidArgument);
  in = MakeSolveInput(c, MakeIntact(Bone(), 8), 1);
  in.fragments[1].fix_pose = true;  // without a pose
  EXPECT_EQ(Solve(in).error().code, ErrorCode::kInvalidArgument);
  in = MakeSolveInput(c, MakeIntact(Bone(), 8), 1);
  in.fix_template_pose = true;  // without a template pose
  EXPECT_EQ(Solve(in).error().code, ErrorCode::kInvalidArgument);
  in = MakeSolveInput(c, Mesh{}, 1);
  EXPECT_FALSE(Solve(in).ok());
}

TEST(Solve, DeformedNoisyContralateralTemplateStillPlacesWithinTolerance) {
  const auto c = CutSyntheticBone(Bone(), 4, 23);
  const SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 4, /*deform_mm=*/0.6, /*noise_mm=*/0.3), 6);
  const auto r = Solve(in);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  // A template that is not the bone makes some pieces of this round, bumpy
  // bone fit in two poses; those must be refused, never placed wrong. Every
  // fragment placed is within tolerance, and most are placed.
  int placed = 0;
  for (size_t k = 0; k < c.pieces.size(); ++k) {
    const FragmentSolveResult& f = r->fragments[k];
    SCOPED_TRACE("fragment " + f.id);
    if (f.status != FragmentStatus::kPlaced) {
      EXPECT_FALSE(f.why_unplaced.empty());
      EXPECT_TRUE(f.transform.rotation.isIdentity());
      continue;
    }
    ++placed;
    EXPECT_LT(MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth), 1.5);
    EXPECT_LT(AngleBetween(f.transform, c.pieces[k].truth) * kDeg, 5.0);
  }
  EXPECT_GE(placed, 3) << "of " << c.pieces.size();
  EXPECT_GT(r->template_result.residual_mean_mm, 0.05);  // the template is not the bone
}

// The synthetic pieces' non-outer faces are a stand-in shell 3 mm under their
// outer surface (synthetic_fracture.h), not faces that meet a neighbour's
// across the break: fracture mating (decision 0082) would pair the shells of
// pieces facing each other across the canal. The tests of the ambiguity
// machinery on this case run without it.
SolveOptions WithoutMating() {
  SolveOptions o;
  o.fracture_mating_weight = 0.0;
  return o;
}

TEST(Solve, AmbiguousFitsAreRefusedNotPlacedWrong) {
  // Without the ambiguity refusal this case places pieces 100+ degrees wrong
  // (bench_solve 5 5 5 0: 7 of 24 placements beyond 5 mm TRE); with it, none.
  int wrong = 0, refused = 0;
  for (int s = 1; s <= 2; ++s) {
    const auto c = CutSyntheticBone(Bone(), 5, 100 + s);
    const auto r = Solve(MakeSolveInput(c, MakeIntact(Bone(), 200 + s, 0.6, 0.3), s), WithoutMating());
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    for (size_t k = 0; k < c.pieces.size(); ++k) {
      const FragmentSolveResult& f = r->fragments[k];
      if (f.status == FragmentStatus::kUnplaced && f.why_unplaced.rfind("ambiguous", 0) == 0) {
        ++refused;
        // The poses it was torn between come back, for a person to choose
        // from, and they are apart (the refusal's distance is 3γ, ~4 mm).
        ASSERT_GE(f.candidate_transforms.size(), 2u) << f.id;
        EXPECT_GT(MeanTre(c.pieces[k].mesh, f.candidate_transforms[0], f.candidate_transforms[1]), 2.0)
            << f.id;
      }
      if (f.status != FragmentStatus::kPlaced) continue;
      EXPECT_TRUE(f.candidate_transforms.empty()) << f.id;
      // A piece refused at first and placed when tried again carries no
      // reason from the refused try.
      EXPECT_EQ(f.why_unplaced, "") << f.id;
      if (MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth) > 5.0) ++wrong;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(refused, 0);  // the refusal is what made the difference here
}

// Residual-scaled thresholds (docs/decisions/0012): an exact-mirror template
// keeps the paper's 4γ, 2γ, γ; a deformed, noisy template gets thresholds
// k · r (capped at 2 × γ) — and still nothing is placed beyond 5 mm TRE.
TEST(Solve, StagedThresholdsScaleWithTheTemplateResidualAndNothingIsPlacedWrong) {
  const auto c = CutSyntheticBone(Bone(), 4, 23);
  const auto exact = Solve(MakeSolveInput(c, MakeIntact(Bone(), 4), 6));
  ASSERT_TRUE(exact.ok()) << exact.error().ToString();
  const double g = exact->template_result.gamma_mm;
  EXPECT_DOUBLE_EQ(exact->template_result.threshold_scale, 1.0);
  EXPECT_NEAR(exact->template_result.stage_thresholds_mm[2], g, 1e-12);
  EXPECT_NEAR(exact->template_result.stage_thresholds_mm[0], 4 * g, 1e-12);

  // k is raised so that this template's residual (~0.3 mm against γ 1.35 mm)
  // loosens the thresholds by about a third.
  const SolveOptions options{.residual_threshold_scale = 6.0};
  const auto r =
      Solve(MakeSolveInput(c, MakeIntact(Bone(), 4, /*deform_mm=*/1.5, /*noise_mm=*/0.6), 6), options);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const TemplateSolveResult& t = r->template_result;
  EXPECT_TRUE(t.distal_fit) << t.distal_note;
  EXPECT_TRUE(t.ambiguity_note.empty()) << t.ambiguity_note;
  const double gd = t.gamma_mm;  // of the deformed template
  std::printf("  deformed template: distal residual %.3f mm, γ %.3f mm, thresholds x%.2f\n",
              t.distal_residual_mean_mm, gd, t.threshold_scale);
  const double expected = std::clamp(options.residual_threshold_scale * t.distal_residual_mean_mm / gd, 1.0,
                                     options.max_threshold_scale);
  EXPECT_GT(expected, 1.0);  // the deformation is large enough to matter
  EXPECT_NEAR(t.threshold_scale, expected, 1e-12);
  EXPECT_NEAR(t.stage_thresholds_mm[2], expected * gd, 1e-12);
  EXPECT_NEAR(t.stage_thresholds_mm[1], 2 * expected * gd, 1e-12);
  for (size_t k = 0; k < c.pieces.size(); ++k) {
    const FragmentSolveResult& f = r->fragments[k];
    if (f.status != FragmentStatus::kPlaced) continue;
    EXPECT_LT(MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth), 5.0) << f.id;
  }
}

// A fragment refused as ambiguous is searched again once the others are in
// place (and again after the assembly check removes pieces). On these two
// deformed-template cases the retry used to place pieces 10-28 mm wrong at a
// third pose, neither of the two that had made the piece ambiguous (decision
// 0055); held to those two, nothing is placed wrong.
TEST(Solve, ARetriedFragmentIsPlacedOnlyAtOneOfItsAmbiguousPoses) {
  for (const bool within : {false, true}) {
    SCOPED_TRACE(within ? "retry within the ambiguous poses" : "any pose on the retry");
    int wrong = 0, third_pose = 0;
    for (const int s : {13, 25}) {
      const auto c = CutSyntheticBone(Bone(), 5, 100 + s);
      SolveOptions options;
      options.retry_within_ambiguous_poses = within;
      const auto r = Solve(MakeSolveInput(c, MakeIntact(Bone(), 200 + s, 0.6, 0.3), s), options);
      ASSERT_TRUE(r.ok()) << r.error().ToString();
      for (size_t k = 0; k < c.pieces.size(); ++k) {
        const FragmentSolveResult& f = r->fragments[k];
        if (f.why_unplaced.find("a third pose won") != std::string::npos) ++third_pose;
        if (f.status != FragmentStatus::kPlaced) continue;
        EXPECT_EQ(f.why_unplaced, "") << f.id;  // no reason left over from a refused try
        if (MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth) > 5.0) ++wrong;
      }
    }
    EXPECT_EQ(wrong > 0, !within);
    EXPECT_EQ(third_pose > 0, within);
  }
}

// A piece of a comminuted fracture meets several neighbours, each over part
// of its fracture surface. On these exact-mirror cases one piece (seed 1) and
// two (seed 6) touch each neighbour over 0.23-0.25 of their fracture samples,
// under the bound, and were refused though placed right when the check took
// one neighbour at a time (decision 0055); taken together they are joined.
TEST(Solve, APieceMeetingSeveralNeighboursIsJoinedByThemTogether) {
  for (const int s : {1, 6}) {
    SCOPED_TRACE("seed " + std::to_string(s));
    const auto c = CutSyntheticBone(Bone(), 5, 100 + s);
    const auto r = Solve(MakeSolveInput(c, MakeIntact(Bone(), 200 + s), s));
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    ExpectRecovered(c, *r, 0.5, 2.0);
    for (const FragmentSolveResult& f : r->fragments) {
      EXPECT_TRUE(f.connected_to_base) << f.id;
      EXPECT_GE(f.assembly_contact_fraction, SolveOptions{}.connection_contact_fraction) << f.id;
    }
  }
}

// A manual initial pose is a person's answer to the ambiguity (decision
// 0056): the pieces that the deformed template leaves ambiguous are placed
// at the initial pose they are given, not refused again because the rival the
// descriptor search finds still fits.
TEST(Solve, AnInitialPoseThatFitsSettlesAnAmbiguousPiece) {
  int given = 0;
  for (int s = 1; s <= 2; ++s) {
    SCOPED_TRACE("seed " + std::to_string(s));
    const auto c = CutSyntheticBone(Bone(), 5, 100 + s);
    SolveInput in = MakeSolveInput(c, MakeIntact(Bone(), 200 + s, 0.6, 0.3), s);
    const auto first = Solve(in, WithoutMating());
    ASSERT_TRUE(first.ok()) << first.error().ToString();
    std::vector<size_t> ambiguous;
    for (size_t k = 0; k < c.pieces.size(); ++k) {
      if (first->fragments[k].why_unplaced.rfind("ambiguous", 0) != 0) continue;
      ambiguous.push_back(k);
      in.fragments[k].initial_pose = c.pieces[k].truth;
    }
    given += static_cast<int>(ambiguous.size());
    const auto second = Solve(in, WithoutMating());
    ASSERT_TRUE(second.ok()) << second.error().ToString();
    for (const size_t k : ambiguous) {
      const FragmentSolveResult& f = second->fragments[k];
      ASSERT_EQ(f.status, FragmentStatus::kPlaced) << f.id << ": " << f.why_unplaced;
      EXPECT_TRUE(f.from_initial_pose) << f.id;
      // Not wrong (the solver's 5 mm): from the truth the staged ICP slides
      // seed 1's F3 4.4 mm on this deformed template, and the global
      // alignment leaves it at 3.9 mm (decision 0056).
      EXPECT_LT(MeanTre(c.pieces[k].mesh, f.transform, c.pieces[k].truth), 5.0) << f.id;
    }
  }
  EXPECT_GT(given, 0);  // the seeds do have ambiguous pieces
}

}  // namespace
}  // namespace fracrecon::solve
