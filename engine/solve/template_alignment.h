// Registering the mirrored intact template onto the base fragment: a coarse
// pose from spin-image placement of the base on the template and/or from the
// principal axes, then ICP on the base fragment's outer surface only, and
// (with the base's fracture surface given) ICP again on the part of that outer
// surface nearest the fracture: a contralateral bone differs from the patient's
// along the shaft, and the fragments sit below the fracture, so the template
// should fit there rather than on average over the whole shaft
// (docs/decisions/0012-solve-distal-template-fit.md). The residual says how
// well the contralateral bone fits this patient.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/solve/descriptor_model.h"
#include "engine/solve/hypothesis.h"
#include "engine/solve/icp.h"
#include "engine/solve/placement.h"

namespace fracrecon::solve {

enum class TemplateCoarse {
  kAuto,            // descriptors and principal axes both tried; the better refined fit wins
  kDescriptors,     // spin-image placement of the base fragment only
  kPrincipalAxes,   // principal axes (4 proper sign choices) only
};

struct TemplateAlignmentOptions {
  TemplateCoarse coarse = TemplateCoarse::kAuto;
  // A manual coarse pose (base fragment frame → mirrored template frame); when
  // set it is the only coarse pose.
  std::optional<RigidTransform> given_pose;
  // With given_pose: keep it exactly (a registration made elsewhere, or the
  // truth in a benchmark) and only measure its residuals: no ICP, no fibula.
  bool keep_given_pose = false;
  PlacementOptions placement;  // for the descriptor route and the staged checks
  IcpOptions refine;           // the final ICP on the base's outer surface
  // Residual statistics gate (mm): base points farther from the template do not count.
  double residual_gate_mm = 5.0;
  // Distal fit: the base's fracture-surface points (#P by 3, fractured frame;
  // not owned; null or empty = no distal fit) and how far from them (mm) a
  // base outer sample may lie to take part. After the whole-base ICP, ICP is
  // run again from its pose on those samples only. It is kept unless it has
  // fewer than min_distal_points samples or degenerates (a short, near-
  // cylindrical piece of shaft that does not pin the pose): then the
  // whole-base fit stays. distal_length_mm <= 0 disables. [0, inf)
  const Vertices* fracture_points = nullptr;
  double distal_length_mm = 0.0;
  int min_distal_points = 40;  // [12, inf)
  // Reported, not acted on: another coarse candidate of the same rank that
  // ends more than ambiguity_distance_mm from the chosen pose (mean
  // displacement of the distal samples) and fits them within ambiguity_ratio
  // times its RMS makes the template's pose ambiguous. (0, inf), [1, inf)
  double ambiguity_distance_mm = 5.0;
  double ambiguity_ratio = 1.1;
  // Patient-frame prior: both scans are in patient coordinates (LPS) and the
  // template is the intact tibia mirrored across the sagittal plane, so the
  // base → template rotation is the legs' difference in pose: some degrees to
  // a few tens (rotation of the leg), never a half turn about the shaft. Coarse
  // candidates rotated by more than this (degrees) are not chosen while one
  // within it exists, and one more candidate joins the principal axes: the
  // base's long axis laid on the template's with the least rotation (the
  // roll is the patient frame's; docs/decisions/0013). 0 = no prior (frames
  // unrelated, e.g. a synthetic test). [0, 180]
  double max_rotation_deg = 0.0;
  // The fibula (docs/decisions/0054): the fractured leg's fibula samples
  // beside the base (fractured frame; FibulaBesideBase) and the mirrored
  // intact fibula (template frame). A short piece of near-cylindrical shaft
  // does not pin the template's roll and tilt against a contralateral bone
  // that differs by a millimetre; the fibula, some 15-20 mm off the tibial
  // axis and held to it by the syndesmosis and the interosseous membrane,
  // does. When both are given, every coarse candidate is refined on base and
  // fibula together and the best joint fit is kept if its fibula residual
  // (mean |point-to-plane|) is at most fibula_max_residual_mm with at least
  // fibula_min_inlier_fraction of the fibula within the gate, and its base
  // residual (clipped RMS of the distal samples) is at most
  // fibula_base_ratio times the base-only fit's; otherwise (a fibula broken
  // and displaced beside the base, a segmentation that merged it) the
  // base-only fit stays, with a note. Not owned; null or empty = base only.
  const OrientedPoints* fibula_points = nullptr;
  const IcpTarget* template_fibula = nullptr;
  int min_fibula_points = 30;                 // [12, inf)
  // More fibula samples than this are thinned evenly: a few hundred pin the
  // roll, and a fine clinical scan gives thousands (9.4 s of template fit on
  // a 512² case with 3,248 samples, 6.9 s with 361; decision 0054). 0 = all. [0, inf)
  int max_fibula_points = 400;
  double fibula_max_residual_mm = 2.0;        // (0, inf)
  double fibula_min_inlier_fraction = 0.7;    // [0, 1]
  double fibula_base_ratio = 1.5;             // [1, inf)
  // Roll starts: the base-only fit turned about the template's long axis in
  // fibula_roll_steps equal steps; the fibula_roll_starts best (by the joint
  // score before refinement) are refined too. [1, inf), [0, inf)
  int fibula_roll_steps = 24;
  int fibula_roll_starts = 3;
};

// The fibula samples that lie beside the base fragment: those whose
// projection on the base's long axis falls within the axial extent of the
// base's outer samples (the proximal fibula, above the plafond, where a
// pilon fracture seldom moves it).
OrientedPoints FibulaBesideBase(const OrientedPoints& fibula_samples, const OrientedPoints& base_outer);

// One coarse candidate that was refined (distal fit only): its route, how far
// it got in the staged test (4 = passed), its error there, and the clipped RMS
// point-to-plane of the distal samples after refinement (the choice).
struct TemplateCandidateFit {
  std::string method;
  int rank = 0;
  double staged_error_mm = 0.0;
  double distal_rms_mm = 0.0;
  double distance_mm = 0.0;  // mean displacement of the distal samples from the chosen pose
};

struct TemplateAlignment {
  RigidTransform base_to_template;      // base fragment (fractured frame) → mirrored template frame
  std::string coarse_method;            // "descriptors", "principal_axes", "long_axis", "given"
  bool passed_staged_test = false;      // the chosen coarse pose passed the staged ICP test
  IcpResult refine;                     // final ICP
  AlignmentStats residual;              // base outer vertices, point-to-plane, within residual_gate_mm
  double residual_point_mean_mm = 0.0;  // mean nearest-vertex distance of all base outer vertices (no gate)
  double residual_point_rms_mm = 0.0;
  PlacementResult descriptor_search;    // what the descriptor route found (if run)
  // Distal fit (see TemplateAlignmentOptions::distal_length_mm): whether it
  // was kept, its sample count, the final ICP, and the residual (point-to-plane,
  // within residual_gate_mm) of those samples at the final pose; when it did not
  // run, distal_residual is of the same samples at the whole-base pose (or
  // equals `residual` when there are none). whole_base_residual is the whole
  // base's residual at the whole-base pose.
  bool distal_fit = false;
  int distal_points = 0;
  std::string distal_note;  // why the distal fit was not kept, when it ran
  IcpResult distal_refine;
  AlignmentStats distal_residual;
  AlignmentStats whole_base_residual;
  std::vector<TemplateCandidateFit> candidates;  // with the distal fit: every refined coarse candidate
  std::string ambiguity_note;                    // empty unless another candidate fits about as well far away
  // The patient-frame prior (TemplateAlignmentOptions::max_rotation_deg): how
  // many coarse candidates it set aside, and a note when every candidate was
  // beyond it (then they all competed) or the refined pose ended beyond it.
  int candidates_beyond_prior = 0;
  std::string prior_note;
  double rotation_deg = 0.0;  // rotation angle of base_to_template
  // The fibula (TemplateAlignmentOptions::fibula_points): whether the joint
  // fit was kept, its fibula samples, the fibula's residual at the final pose
  // (or at the refused joint pose), how far (mean displacement of the distal
  // samples) the joint fit moved the template from the base-only fit, and why
  // it was not kept.
  bool fibula_fit = false;
  int fibula_points = 0;
  AlignmentStats fibula_residual;
  double fibula_shift_mm = 0.0;
  std::string fibula_note;
};

Result<TemplateAlignment> AlignTemplateToBase(const SurfaceModel& template_model, const SurfaceModel& base,
                                              const TemplateAlignmentOptions& options, const Progress& progress = {});

}  // namespace fracrecon::solve
