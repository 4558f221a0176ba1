// Placement hypotheses: groups of mutually consistent correspondences give a
// coarse pose (least-squares point + normal alignment); each pose is refined
// by ICP in three stages with error thresholds 4γ, 2γ, γ, rejected at the
// first stage it fails. Hypotheses are tried in score order and the first one
// that passes all three stages is taken.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/core/progress.h"
#include "engine/core/rigid_transform.h"
#include "engine/solve/icp.h"
#include "engine/solve/matching.h"
#include "engine/solve/pose_validation.h"
#include "engine/solve/surface_points.h"

namespace fracrecon::solve {

// Least-squares rigid motion taking src onto dst (Kabsch / Horn) with the
// normals as extra direction constraints, weighted by `normal_weight_mm2`
// (< 0: the mean squared spread of src about its centroid). Needs >= 2 pairs
// with normals, >= 3 without; returns identity when underdetermined.
RigidTransform PointNormalAlignment(const Vertices& src_points, const Vertices& src_normals,
                                    const Vertices& dst_points, const Vertices& dst_normals,
                                    double normal_weight_mm2 = -1.0);

struct Hypothesis {
  RigidTransform pose;       // fragment (fractured frame) → template
  std::vector<int> members;  // indices into L_candidate
  double score = 0.0;        // sum of the members' similarities
  int seed = -1;             // the L_candidate entry it grew from
};

struct HypothesisOptions {
  double consistency_distance_mm = 2.0;  // D_gc, as in the filtering; (0, inf)
  int min_group_size = 3;                // [3, inf)
  int max_group_size = 40;               // [3, inf)
  int max_hypotheses = 256;              // [1, inf)
  // Two poses closer than this (at the fragment's points) count as one.
  double duplicate_distance_mm = 1.0;
};

// One hypothesis per L_candidate seed, in L_candidate order: the seed plus the
// following correspondences consistent with every member so far. Groups
// smaller than min_group_size and duplicates of an earlier pose are dropped;
// the rest are ordered by score (descending), ties by seed. Parallel over seeds.
std::vector<Hypothesis> GenerateHypotheses(const std::vector<Correspondence>& candidates,
                                           const OrientedPoints& fragment, const OrientedPoints& target,
                                           const HypothesisOptions& options);

struct StagedTestOptions {
  std::array<double, 3> thresholds_mm = {4.0, 2.0, 1.0};  // 4γ, 2γ, γ
  // At each stage, at least this fraction of the fragment's points must have a
  // template point within twice the stage threshold. (0, 1]
  double min_inlier_fraction = 0.8;
  std::array<int, 3> icp_iterations = {10, 15, 40};
  double trim_fraction = 0.1;
  double max_normal_angle_deg = 60.0;
  // At each stage, at most this fraction of the fragment's points may land on
  // occupied template points (a correct placement touches its neighbours'
  // 2γ bands only along its border). [0, 1]
  double max_occupied_fraction = 0.5;
  // Hypotheses are tested in parallel batches of this size. Of the passing
  // hypotheses in the first batch with any, the one with the smallest final
  // error wins (see docs/decisions/0010-solve-hypotheses.md). [1, inf)
  int batch_size = 16;
  // Never a confident wrong answer: when another passing pose, at least
  // ambiguity_distance_mm away from the winner (mean displacement of the
  // fragment's samples between the two poses), fits almost as well (its final
  // error <= ambiguity_error_ratio x the winner's), the fragment is left
  // unplaced as ambiguous. Rivals are looked for among the passing poses of the
  // winner's batch and of ambiguity_extra_batches batches after it; negative =
  // every hypothesis after it (decision 0057: a rival ranked past the 80th
  // hypothesis was missed and the piece placed 26.9 mm wrong).
  // ambiguity_distance_mm <= 0 disables the check. ratio [1, inf), batches any
  double ambiguity_distance_mm = 0.0;
  double ambiguity_error_ratio = 1.25;
  int ambiguity_extra_batches = -1;
  // Diagnostics: once the winner's batch is ambiguous the remaining far
  // hypotheses are normally not tested (the verdict cannot change); with
  // this they are, so that HypothesisSearch::passing holds every passing
  // pose. The result is the same; only the time and `passing` differ.
  bool test_every_far_pose = false;
  // Two such poses are told apart by their fracture contact
  // (PoseValidation::contact_fraction: the share of the fragment's fracture
  // samples touching the placed pieces) when one touches more by at least
  // ambiguity_contact_margin AND by the factor ambiguity_contact_ratio: the
  // one touching less is no rival (or, being the winner, gives way to the
  // rival). A piece of one bone fits against its neighbours' fracture faces;
  // a mirror-symmetric wrong pose fits the template as well but floats.
  // Measured unreliable on contralateral templates (decision 0072): off by
  // default. margin <= 0 disables it. margin [0, 1], ratio [1, inf)
  double ambiguity_contact_margin = 0.0;
  double ambiguity_contact_ratio = 1.5;
  // The same tie-break on the mated fraction (HypothesisOutcome::mated_fraction,
  // with fracture mating on): the share of the fragment's fracture samples
  // that, after the mated refinement, face a placed piece's fracture sample
  // within mating_allowance_mm + γ (thresholds_mm[2]) with normals within 60°
  // of opposed. Finer than contact, which counts any surface within 2γ in
  // any orientation (decision 0083). margin <= 0 disables it. margin [0, 1], ratio [1, inf)
  double ambiguity_mating_margin = 0.0;
  double ambiguity_mating_ratio = 1.5;
  // Symmetry probe (with the ambiguity check on): the winner spun 180° about
  // the mean normal of its outer samples, through their centroid, is tested
  // too and counts as a rival when it passes — the spin that maps a patch of
  // a near-cylindrical shaft onto itself, which the descriptors need not have
  // proposed.
  bool symmetry_probe = false;
  // With the symmetry probe: also the winner stepped both ways along the
  // least constrained motion of its fit (WeakestFitMode), by two and four
  // times ambiguity_distance_mm; a probe that stays away and passes is a rival
  // (a slide or spin along a near-cylindrical shaft).
  bool weakest_mode_probes = true;
  // Fracture mating (decision 0082): at every stage the fragment's fracture
  // samples (mating_source, fragment frame) are also pulled onto the placed
  // pieces' fracture surfaces (mating_target: their fracture samples in the
  // template frame, normals reversed so that facing surfaces agree), each pair
  // weighing mating_weight against an outer sample's 1. A contralateral
  // template is not the patient's bone and lets a piece slide along it; the
  // fracture faces of the pieces around it are the patient's own. Only the
  // outer samples' fit is judged (the stage errors and fractions). Pairs are
  // made within mating_distance_mm only (tighter than a loose stage's gate,
  // which on a poorly fitting template reaches 20 mm: there it dragged pieces
  // onto surfaces that were not their partners), so a pose away from every
  // placed piece finds no partner and is refined as before. Null or
  // mating_weight <= 0: off. Not owned.
  const OrientedPoints* mating_source = nullptr;
  const IcpTarget* mating_target = nullptr;
  double mating_weight = 0.0;
  double mating_distance_mm = 2.0;  // (0, inf)
  // Faces apart by at most this are not pulled closer (IcpTerm::separation_allowance_mm). [0, inf)
  double mating_allowance_mm = 0.0;
  // Pose validation of every pose that passes the three stages (null: none;
  // not owned). A pose it rejects counts as rejected at stage 4.
  const PoseValidationInput* validation = nullptr;
  PoseValidationOptions validation_options;
};

struct HypothesisOutcome {
  bool passed = false;
  // Stage that rejected it: 0 the coarse pose (no overlap at all), 1..3 the
  // ICP stages, 4 the pose validation; -1 when passed.
  int rejected_at_stage = -1;
  std::array<double, 3> stage_errors_mm = {-1, -1, -1};  // mean point-to-plane after each stage (-1: not reached)
  std::array<double, 3> stage_inlier_fractions = {-1, -1, -1};
  RigidTransform pose;
  IcpResult icp;  // the last ICP run
  int iterations = 0;  // ICP iterations over all stages
  PoseValidation validation;  // checked when the three stages passed and a validation was given
  // With fracture mating, when the three stages passed: the share of the
  // mating source's samples facing a mating target sample (see
  // StagedTestOptions::ambiguity_mating_margin); -1 without mating.
  double mated_fraction = -1.0;
};

// Whether figure `a` clearly exceeds `b`: by `margin` (> 0; <= 0 never) and
// by the factor `ratio` (the ambiguity tie-breaks' rule).
bool ClearlyMore(double a, double b, double margin, double ratio);

// The share of `source` samples (moved by `pose`) whose nearest `target`
// sample lies within gate_mm with its normal within max_angle_deg of the
// moved sample's (the mating target's normals are reversed, so this means
// facing). 0 for an empty source or target.
double MatedFraction(const RigidTransform& pose, const OrientedPoints& source, const IcpTarget& target,
                     double gate_mm, double max_angle_deg = 60.0);

// Whether `options` turn fracture mating on (a weight, a source and a target, neither empty).
bool FractureMatingOn(const StagedTestOptions& options);

// HypothesisOutcome::mated_fraction of `pose` under `options`: the mating
// source against the mating target, gate mating_allowance_mm + γ
// (thresholds_mm[2]), the ICP's normal angle; -1 when mating is off.
double MatedFraction(const RigidTransform& pose, const StagedTestOptions& options);

// `occupied` (#target or null): template points already taken.
HypothesisOutcome TestHypothesis(const RigidTransform& coarse, const OrientedPoints& fragment_samples,
                                 const IcpTarget& target, const std::vector<uint8_t>* occupied,
                                 const StagedTestOptions& options);

// A pose that passed the staged test (and the pose validation) during a
// search, with the figures the choice reads: kept for diagnostics (what the
// search saw, e.g. whether the truth was among the passing poses).
struct PassingPose {
  RigidTransform pose;
  double error_mm = 0.0;          // final stage error
  double mated_fraction = -1.0;   // HypothesisOutcome::mated_fraction
  double contact_fraction = 0.0;  // PoseValidation::contact_fraction
};

struct HypothesisSearch {
  bool placed = false;
  int winner = -1;   // index into the hypotheses
  int tested = 0;    // hypotheses examined in order up to and including the winner (all when none)
  std::array<int, 4> rejected_at_stage = {0, 0, 0, 0};
  // Passed the three stages but failed the pose validation, in all and by
  // check (overlap, outside, slide).
  int rejected_by_validation = 0;
  std::array<int, 3> rejected_by_check = {0, 0, 0};
  HypothesisOutcome outcome;  // the winner's, or the best-scoring failure's (most stages passed)
  std::string why;            // when not placed
  // Set when a passing winner was refused as ambiguous (placed is then false,
  // outcome is the refused winner's).
  bool ambiguous = false;
  double rival_distance_mm = 0.0;
  RigidTransform rival_pose;  // the rival's pose, when ambiguous
  double rival_error_mm = 0.0;
  double rival_contact_fraction = 0.0;  // PoseValidation::contact_fraction of the rival (0 without validation)
  double rival_mated_fraction = -1.0;   // HypothesisOutcome::mated_fraction of the rival
  bool rival_from_symmetry_probe = false;
  int rival_probe = 0;  // 0 none / a tested hypothesis, 1 the 180° spin, 2 a weakest-mode step
  // The last far passing pose set aside by its lower fracture contact or
  // mated fraction (ambiguity_contact_margin, ambiguity_mating_margin), for
  // the report; empty when none.
  std::string dismissed_rival_note;
  // Every passing pose the search met (the winner's batch, the far
  // hypotheses after it and the probes), in the order met.
  std::vector<PassingPose> passing;
};

// The symmetry probe of `pose` (see StagedTestOptions::symmetry_probe).
RigidTransform SpunAboutMeanNormal(const OrientedPoints& samples, const RigidTransform& pose);

// Mean distance between the fragment's samples moved by `a` and by `b`.
double MeanPoseDistance(const OrientedPoints& samples, const RigidTransform& a, const RigidTransform& b);

// Tests the poses in order (in parallel batches; the result does not depend on
// the batch size or thread count) and returns the first that passes.
HypothesisSearch TestHypothesesInOrder(const std::vector<RigidTransform>& poses,
                                       const OrientedPoints& fragment_samples, const IcpTarget& target,
                                       const std::vector<uint8_t>* occupied, const StagedTestOptions& options,
                                       const Progress& progress = {});

}  // namespace fracrecon::solve
