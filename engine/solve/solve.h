// The solve stage: mirror the intact tibia into a template, register it on the
// base fragment, place every other fragment on the free template (largest
// first), then refine all placed fragments together. See README.md here for
// the steps and docs/decisions/0010-solve-*.md for where we differ from the
// paper (Thomas et al., Clin Biomech 2011).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/rigid_transform.h"
#include "engine/solve/icp.h"
#include "engine/solve/mirror.h"
#include "engine/solve/template_alignment.h"

namespace fracrecon::solve {

struct FragmentInput {
  std::string id;               // for messages (e.g. "F3")
  Mesh mesh;                    // the fragment surface in its fractured position (LPS mm)
  // Per face: non-zero = outer (periosteal / native) surface, the only part
  // matched to the template. Empty = every face is outer. #F entries otherwise.
  std::vector<uint8_t> outer_faces;
  // Manual hooks. initial_pose: a reduced pose (fractured → reduced) tried
  // before any descriptor hypothesis; when it passes the staged test and the
  // pose validation it is placed, with no search and no ambiguity refusal
  // (decision 0056). fix_pose: place at initial_pose as is
  // (no search, not moved by global alignment); requires initial_pose.
  std::optional<RigidTransform> initial_pose;
  bool fix_pose = false;
};

struct SolveInput {
  Mesh intact;                           // intact contralateral tibia, intact scan frame, NOT mirrored
  bool mirror_intact = true;             // false when `intact` is already the same side (tests, exact-mirror phantoms)
  std::optional<MirrorPlane> mirror_plane;  // default: SagittalPlaneThroughCentroid(intact)
  FragmentInput base;                    // the base fragment: its transform is the identity
  std::vector<FragmentInput> fragments;  // the others, any order (placed largest first)
  // Manual coarse pose of the template: mirrored intact frame → fractured frame.
  std::optional<RigidTransform> template_pose;
  // With template_pose: keep it exactly instead of refining it on the base
  // (a registration the user made; bench_solve --true-template). Without
  // template_pose, Solve refuses the input (kInvalidArgument).
  bool fix_template_pose = false;
  // The fibulae, to pin the template's roll about the shaft (decision 0054):
  // the intact scan's fibula (intact frame, mirrored with the tibia) and the
  // fractured scan's (fractured frame). Either empty = the base alone.
  Mesh intact_fibula;
  Mesh fibula;
  uint64_t seed = 1;
};

struct SolveOptions {
  // Descriptors (γ = mean edge length of the intact mesh, but at least
  // min_gamma_mm: every γ-scaled quantity then as on a coarser template;
  // bench_solve --min-gamma. 0 = the mesh's own. On clinical-size phantoms,
  // γ 0.65 mm, a floor of 1.33 mm (the small size's γ) placed 3 asymmetric
  // pieces 2.3-4.1 mm off and 1 wrong, where the default places none: not
  // used. [0, inf)
  double min_gamma_mm = 0.0;
  double sampling_distance_gamma = 1.5;   // Δs (the paper: 1.5 γ)
  double spin_bin_size_gamma = 1.0;       // spin-image bin size
  int spin_image_width_bins = 10;         // W: W α bins by W β bins
  double spin_support_angle_deg = 60.0;
  double normal_radius_gamma = 2.0;       // plane-scale normals for descriptors and ICP
  double curvature_radius_gamma = 3.0;
  int curvature_bins = 8;                 // mean-curvature histogram bins for the biased selection
  int max_descriptors_per_fragment = 400;
  // Pairs are compared only when their mean curvatures differ by at most this
  // fraction of the template's (2%..98%) mean-curvature range. (0, inf)
  double curvature_pair_tolerance_fraction = 0.2;
  // Matching.
  int matches_per_point = 3;
  int min_overlap_bins = 10;
  double lambda_scale = 0.5;              // λ = half the mean non-empty bin count (the paper)
  // Filtering and hypotheses.
  double consistency_distance_gamma = 2.0;  // D_gc = 2γ (the paper)
  double candidate_split_fraction = 0.5;    // L_initial split at its midpoint (the paper)
  double min_support_fraction = 0.25;
  int max_hypotheses = 256;
  int max_group_size = 40;
  // Staged test.
  std::array<double, 3> stage_thresholds_gamma = {4.0, 2.0, 1.0};  // 4γ, 2γ, γ (the paper)
  double min_inlier_fraction = 0.8;
  double max_occupied_fraction = 0.5;     // of a fragment's points on already occupied template
  int hypothesis_batch_size = 16;
  // Ambiguity: a fragment with two passing poses this far apart (mean sample
  // displacement) whose errors are within the ratio is left unplaced rather
  // than placed maybe wrong (see docs/decisions/0010-solve-hypotheses.md).
  // 0 disables. ratio [1, inf)
  double ambiguity_distance_gamma = 3.0;
  double ambiguity_error_ratio = 1.25;
  // A fragment refused as ambiguous is searched once more after every other
  // fragment has had its turn, against the occupancy and solids they add.
  bool retry_ambiguous = true;
  // A retried fragment (after an ambiguity refusal, or in the assembly
  // check's second search) is placed only at one of the poses that made it
  // ambiguous; a third pose winning leaves it unplaced, unless its fracture
  // faces clearly meet the placed pieces' more (ambiguity_mating_margin).
  bool retry_within_ambiguous_poses = true;
  // Batches after the winner's searched for a rival; negative = all the
  // remaining hypotheses (StagedTestOptions::ambiguity_extra_batches).
  int ambiguity_extra_batches = -1;
  // Diagnostics (StagedTestOptions::test_every_far_pose): every far
  // hypothesis is tested even after an ambiguous batch, so that
  // FragmentSolveResult::passing_poses lists them all. Same result, more time.
  bool test_every_far_pose = false;
  // Two such poses are told apart by fracture contact when one touches the
  // placed pieces' fracture surfaces more by this margin and this factor
  // (StagedTestOptions::ambiguity_contact_margin). 0 disables. Off: at 0.1
  // it placed 4 more pieces more than 5 mm wrong over bench/solve_cases'
  // 26 cases, for 2 more within 2 mm (decision 0072).
  double ambiguity_contact_margin = 0.0;
  double ambiguity_contact_ratio = 1.5;
  // The same by the mated fraction, with fracture mating on: the share of a
  // pose's fracture samples facing a placed piece's fracture samples within
  // (mating_allowance_gamma + 1)·γ after the mated refinement
  // (StagedTestOptions::ambiguity_mating_margin). The retry's third pose
  // (retry_within_ambiguous_poses) is accepted by the same rule against
  // every pose it was torn between. 0 disables. At 0.2, over
  // bench/solve_cases' 26 cases at seeds 1-5: within 2 mm 249 -> 285 of 590,
  // wrong > 5 mm 3 -> 3 (the same pieces); lower margins placed more wrong
  // (decision 0083).
  double ambiguity_mating_margin = 0.2;
  double ambiguity_mating_ratio = 1.5;
  // Template alignment: a contralateral bone is not the patient's own, so its
  // staged thresholds are looser (see docs/decisions/0010-solve-template.md).
  TemplateCoarse template_coarse = TemplateCoarse::kAuto;
  std::array<double, 3> template_stage_thresholds_gamma = {8.0, 4.0, 2.0};
  double template_min_inlier_fraction = 0.6;
  double template_icp_distance_gamma = 3.0;
  // Distal template fit: after the whole-base ICP, the template is fitted
  // again on the base's outer surface within this distance of its fracture
  // surface, where the fragments belong (docs/decisions/0012). 0 = whole base. [0, inf)
  double template_distal_length_mm = 25.0;
  // The template's pose is ambiguous when another coarse candidate ends more
  // than this far away (mean displacement of the distal samples) and fits them
  // within the ratio of the chosen one's RMS (reported; see below). (0, inf), [1, inf)
  double template_ambiguity_distance_mm = 5.0;
  double template_ambiguity_ratio = 1.1;
  // Patient-frame prior of the template alignment (TemplateAlignmentOptions::
  // max_rotation_deg; used only when the intact tibia is mirrored, i.e. both
  // are scans in patient coordinates). 0 = off. [0, 180] Decision 0013 left
  // it off (then it cost two exact-mirror placements); with the fibula in the
  // template fit it undoes every half-turn template of bench/solve_cases, and
  // the placements within 2 mm (44 / 43 / 44 -> 46 / 43 / 43 of 118 at solver
  // seeds 1 / 2 / 3) move within the solver's seed spread (decision 0079).
  double template_max_rotation_deg = 60.0;
  // The fibula in the template fit (TemplateAlignmentOptions::fibula_points;
  // used when SolveInput has both fibulae). Its residual bound is
  // fibula_max_residual_gamma · γ. (0, inf), [1, inf)
  bool template_fibula = true;
  double fibula_max_residual_gamma = 1.5;
  double fibula_base_ratio = 1.5;
  // Residual-scaled staged thresholds: the fragments' thresholds are
  // stage_thresholds_gamma · γ_eff with γ_eff = max(γ, k · r / t_3), where r is
  // the template's residual on the distal fit samples (mean |point-to-plane|),
  // k = residual_threshold_scale and t_3 = stage_thresholds_gamma[2]: a
  // fragment may fit the template k times worse than the base does. γ_eff is
  // capped at max_threshold_scale · γ. k = 0 keeps the fixed thresholds.
  // k [0, inf), cap [1, inf)
  // Not loosened when the template's pose is ambiguous (another coarse
  // candidate far away fits the distal base about as well): then the fit is
  // not known to be right, and looser thresholds only help a wrong one.
  double residual_threshold_scale = 3.0;
  double max_threshold_scale = 2.0;
  // true: every fragment is left unplaced ("template pose ambiguous") when the
  // template's pose is ambiguous although the fibula took part in the fit
  // (TemplateSolveResult::fibula_fit); false, or without the fibula: reported
  // only (TemplateSolveResult::ambiguity_note, a warning in the report). On
  // since decision 0057: bench/run --quick's seed-3 case placed a piece 61 mm
  // wrong on a template flipped 178 degrees that the fibula fit still found
  // ambiguous. Without the fibula the distal-base test also flags right
  // templates (0012; den-s7 at solver seed 3), so it does not refuse there.
  bool refuse_on_ambiguous_template = true;
  // Fracture mating (decision 0082): in the staged test and in the global
  // alignment, a fragment's fracture samples are also pulled onto the facing
  // fracture surfaces of the pieces already in place (base and placed
  // fragments), each pair weighing fracture_mating_weight against an outer
  // sample's 1; only the outer samples' fit is judged. The template is another
  // bone and lets a piece slide along it; its neighbours' fracture faces are
  // the patient's own. Pairs are made within mating_distance_gamma · γ (and
  // within the stage's gate): with the stages' gates alone (up to 2 · 4γ_eff,
  // 21 mm on a poorly fitting template) pieces were pulled onto faces that were
  // not their partners and 15 instead of 5 were placed more than 5 mm wrong
  // over bench/solve_cases at solver seeds 1-5; at 2γ it gained nothing. At
  // 4γ with the allowance below and weight 0.5: within 2 mm 218 -> 249 of
  // 590, within 1 mm 116 -> 137, wrong 5 -> 3 (weight 1: 252, 140, 4, and
  // 26 exact-mirror pieces refused as ambiguous against 17; 0.5: 21).
  // 0 = off. [0, inf), (0, inf)
  double fracture_mating_weight = 0.5;
  double mating_distance_gamma = 4.0;
  // Faces apart by at most this (×γ) are not pulled closer: at the truth two
  // segmented faces of one break are apart by the lucent line and their
  // surface errors, and pulling them shut moved exact-mirror pieces 1.0-1.4 mm
  // off (ReconstructPhantom.ExactMirrorCasePlacesItsFragments). [0, inf)
  double mating_allowance_gamma = 1.0;
  // Occupied regions.
  double occupancy_radius_gamma = 2.0;    // 2γ (the paper): template descriptors this near are not matched
  // Template points this near a placed fragment are "claimed": ICP ignores
  // them and a hypothesis may put at most max_occupied_fraction of its points
  // on them (see docs/decisions/0010-solve-occupancy.md).
  double claimed_radius_gamma = 0.5;
  // Global alignment.
  bool global_alignment = true;
  int global_iterations = 30;
  double global_distance_gamma = 2.0;
  double overlap_weight = 1.0;
  // Penetration shallower than this (×γ) is contact, not overlap, for the
  // global alignment's penalty: the pose validation's contact_tolerance_gamma.
  // Two segmented surfaces that touch at the truth interpenetrate by about
  // their two surface errors (a few tenths of a mm each); at 0.25γ the
  // penalty pushed exact-mirror pieces off their true poses (decision 0056).
  double overlap_tolerance_gamma = 1.0;
  // Matched points: outer samples within this of the template after reduction.
  double matched_distance_gamma = 2.0;
  // Pose validation of every pose that passes the staged test (see
  // engine/solve/pose_validation.h and docs/decisions/0011-solve-pose-validation.md):
  // a fragment whose body lies inside the base or a placed fragment (deeper
  // than contact_tolerance_gamma, counted to max_penetration_depth_gamma), or
  // whose fracture faces lie beyond the template surface, is not placed there;
  // the next hypothesis is tried. max_slide_gamma > 0 also refuses poses the
  // fit does not pin (weakest-direction slide per residual RMS); 0 reports it only.
  bool pose_validation = true;
  double contact_tolerance_gamma = 1.0;       // (0, inf)
  double max_penetration_depth_gamma = 8.0;   // (0, inf)
  double max_overlap_fraction = 0.05;         // of the fragment's surface samples; [0, 1]
  double outside_tolerance_gamma = 2.0;       // (0, inf)
  double max_outside_fraction = 0.25;         // of its fracture-surface samples; [0, 1]
  double max_slide_gamma = 0.0;               // [0, inf)
  // A fracture-surface sample touches a placed piece within this distance
  // (PoseValidation::contact_fraction). (0, inf)
  double contact_distance_gamma = 2.0;
  // The winner spun 180° about its mean outer normal is tested as a rival
  // (with the ambiguity check; see StagedTestOptions::symmetry_probe).
  // The assembly check (decision 0054): after every fragment has had its
  // turn, a placed fragment must be joined to the base through placed pieces
  // whose fracture surfaces touch: at least connection_contact_fraction of
  // its fracture samples within contact_distance_gamma·γ of the pieces
  // already joined, taken together, or that share of one joined piece's
  // fracture samples within that distance of it. One that floats free is placed by
  // its outer surface alone, which a contralateral template does not pin; it
  // is reported unplaced. Fragments at a manual initial or fixed pose count
  // as joined. [0, 1]
  bool require_connected = true;
  double connection_contact_fraction = 0.25;
  bool symmetry_probe = true;
  bool weakest_mode_probes = true;  // with it: steps both ways along the fit's weakest mode (StagedTestOptions)
};

enum class FragmentStatus { kBase, kPlaced, kUnplaced };
std::string_view FragmentStatusName(FragmentStatus status);

struct FragmentSolveResult {
  std::string id;
  FragmentStatus status = FragmentStatus::kUnplaced;
  RigidTransform transform;   // fractured → reduced; identity for base and unplaced
  std::string why_unplaced;   // empty unless unplaced
  // Unplaced as ambiguous: the poses (fractured → reduced, like `transform`)
  // it was torn between, the refused winner first; a person can give one as
  // its initial or fixed pose. Empty otherwise.
  std::vector<RigidTransform> candidate_transforms;
  // Diagnostics, not written to solve.json: every pose that passed the staged
  // test in this fragment's last descriptor search (PassingPose; `pose` here
  // fractured → reduced, like `transform`), e.g. for bench_solve to tell
  // whether the truth was among them.
  std::vector<PassingPose> passing_poses;
  bool fixed = false;         // placed at a manual fixed pose
  bool from_initial_pose = false;  // the manual initial pose passed the staged test
  int placement_rank = -1;    // 0 = placed first after the base
  // Points.
  int outer_vertices = 0;     // vertices of the outer surface
  int sampled_points = 0;     // outer samples at Δs
  int descriptor_points = 0;  // samples that got a spin image
  int matched_points = 0;     // samples within matched_distance_gamma·γ of the template after reduction
  int unmatched_points = 0;   // sampled − matched
  // Search.
  int initial_correspondences = 0, candidate_correspondences = 0, hypotheses = 0, hypotheses_tested = 0;
  std::array<int, 4> rejected_at_stage = {0, 0, 0, 0};
  std::array<double, 3> stage_errors_mm = {-1, -1, -1};
  int icp_iterations = 0;
  std::string icp_stop_reason;
  // Pose validation: hypotheses that passed the staged test but were refused
  // (in all; by overlap, outside, slide), and the figures of the placed pose
  // (or of the refused best failure) before global alignment; -1 = not checked.
  int rejected_by_validation = 0;
  std::array<int, 3> rejected_by_check = {0, 0, 0};
  double overlap_fraction = -1.0;   // of surface samples inside the base or placed fragments
  double outside_fraction = -1.0;   // of fracture-surface samples beyond the template surface
  double slide_mm = -1.0;           // weakest-direction slide per residual RMS (large = the fit does not pin the pose)
  double contact_fraction = -1.0;   // of fracture-surface samples touching the base or a placed fragment
  // The assembly check, with every fragment in place (-1 = not checked): the
  // share of this fragment's fracture samples touching the pieces joined to
  // the base, taken together, or the largest share of one joined piece's
  // touching this one; and whether it is joined to the base.
  double assembly_contact_fraction = -1.0;
  bool connected_to_base = false;
  std::string validation_note;      // the figures in words
  // Per-step search time (s): spin-image matching, consistency filtering,
  // hypothesis grouping, staged testing (with validation and rivals).
  double matching_seconds = 0.0, filtering_seconds = 0.0, hypotheses_seconds = 0.0, testing_seconds = 0.0;
  // Accuracy after global alignment: mean |point-to-plane| of the outer-surface
  // vertices to the template, and per outer vertex (in outer_vertex_indices order).
  double alignment_error_mm = 0.0;
  std::vector<int> outer_vertex_indices;  // into mesh.vertices
  Eigen::VectorXd vertex_distances_mm;    // signed point-to-plane distance per outer vertex
  double seconds = 0.0;
};

struct TemplateSolveResult {
  Mesh mesh;                           // mirrored intact tibia in the fractured frame
  Eigen::Matrix4d mirror = Eigen::Matrix4d::Identity();  // intact frame → mirrored (a reflection, or I)
  RigidTransform mirrored_to_fractured;  // the registration
  Eigen::Matrix4d intact_to_fractured = Eigen::Matrix4d::Identity();  // registration · mirror
  double gamma_mm = 0.0;               // mean edge length of the intact mesh
  int points = 0;                      // template vertices (ICP targets)
  int samples = 0;                     // of those, samples at Δs
  int spin_images = 0;                 // descriptor points with a spin image (matched against)
  std::string coarse_method;
  bool passed_staged_test = false;
  double residual_mean_mm = 0.0;       // base outer vertices, point-to-plane
  double residual_rms_mm = 0.0;
  double residual_inlier_fraction = 0.0;
  double residual_point_mean_mm = 0.0; // nearest-vertex, all base outer vertices
  // The distal fit (SolveOptions::template_distal_length_mm): whether it was
  // kept, its samples, their residual at the final pose (the r of the
  // residual-scaled thresholds), and the whole base's residual at the
  // whole-base pose (for comparison).
  bool distal_fit = false;
  int distal_points = 0;
  std::string distal_note;
  double distal_residual_mean_mm = 0.0;
  double whole_base_residual_mean_mm = 0.0;
  std::vector<TemplateCandidateFit> candidates;  // the refined coarse candidates (distal fit)
  std::string ambiguity_note;                    // another coarse candidate fits about as well, far away
  // The patient-frame prior (SolveOptions::template_max_rotation_deg): the
  // template pose's rotation from the patient frame, the coarse candidates it
  // set aside, and a note when it could not hold (decision 0013).
  double rotation_deg = 0.0;
  int candidates_beyond_prior = 0;
  std::string prior_note;
  // The fibula in the fit (decision 0054): kept or not, its samples beside the
  // base, its residual (mean |point-to-plane|), how far it moved the template
  // from the base-only fit, and why it was not used.
  bool fibula_fit = false;
  int fibula_points = 0;
  double fibula_residual_mm = 0.0;
  double fibula_shift_mm = 0.0;
  std::string fibula_note;
  // The fragments' staged thresholds (mm) and γ_eff / γ.
  std::array<double, 3> stage_thresholds_mm = {0, 0, 0};
  double threshold_scale = 1.0;
  int icp_iterations = 0;
  std::string icp_stop_reason;
};

struct GlobalAlignmentSummary {
  bool ran = false;
  int iterations = 0;
  std::string stop_reason;
  double error_before_mm = 0.0;
  double error_mm = 0.0;               // mean |point-to-plane| over all placed outer samples (unique pairs)
  int penetrating_points_before = 0;
  int penetrating_points_after = 0;
};

struct StepTiming {
  std::string step;
  double seconds = 0.0;
};

struct SolveResult {
  TemplateSolveResult template_result;
  FragmentSolveResult base;
  std::vector<FragmentSolveResult> fragments;  // same order as SolveInput::fragments
  std::vector<int> placement_order;            // indices into fragments, largest first
  GlobalAlignmentSummary global;
  double global_alignment_error_mm = 0.0;      // mean alignment error over the outer vertices of base + placed
  std::vector<StepTiming> timings;
  double total_seconds = 0.0;
};

Result<SolveResult> Solve(const SolveInput& input, const SolveOptions& options = {},
                          const Progress& progress = {});

// Re-runs only the global alignment (and the errors) from `previous`, whose
// fragment statuses and transforms may have been edited (AdjustFragment:
// set a fragment kPlaced with a transform; set input.fragments[k].fix_pose to
// keep it there). The template registration of `previous` is kept.
Result<SolveResult> SolveGlobalOnly(const SolveInput& input, const SolveResult& previous,
                                    const SolveOptions& options = {}, const Progress& progress = {});

}  // namespace fracrecon::solve
