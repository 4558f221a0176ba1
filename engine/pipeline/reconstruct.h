// The whole reconstruction of one case as a sequence of stages over a
// CaseState: ingest -> segment (+ surfaces) -> classify (partition +
// classification) -> solve -> analyze. Each stage fills its part of the
// state and writes its artifacts into the result directory (ARCHITECTURE §4);
// `Reconstruct` runs them all. The service runs the same stage functions one
// job step at a time (server/core/stages.cc), so the CLI and a job produce the
// same directory.
//
// Artifacts beyond the contract's files, for resuming and for people:
//   segment.json, classes.json, classes/<id>.ply (face attribute "class"),
//   intact/segment.json and intact/tibia.stl (the intact tibia, intact frame),
//   solve.json (per fragment: status, transform, why unplaced, search figures;
//   the template registration), enough to re-solve from global alignment
//   (RunAdjustStage) without searching again.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "engine/analyze/analyze.h"
#include "engine/classify/classify.h"
#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/rigid_transform.h"
#include "engine/io/result_io.h"
#include "engine/pipeline/ct_input.h"
#include "engine/pipeline/segment_stage.h"
#include "engine/solve/solve.h"

namespace fracrecon::pipeline {

struct ReconstructRequest {
  std::filesystem::path fractured = {};   // DICOM directory or NIfTI file
  std::filesystem::path intact = {};      // the contralateral limb
  std::string fractured_series_uid = {};  // DICOM: which series when a directory holds several
  std::string intact_series_uid = {};
};

struct ReconstructOptions {
  SegmentStageOptions segment;  // both scans
  classify::ClassifyOptions classify;
  solve::SolveOptions solve;
  analyze::AnalyzeOptions analyze;
  // The intact scan is the other side and is mirrored; false only when it is
  // already the fractured side's shape (exact-mirror phantoms, tests).
  bool mirror_intact = true;
  uint64_t seed = 1;  // the solver's random choices
  // Manual hook: the base fragment's id ("F3"); empty = the segmentation's
  // choice (the proximal tibial shaft piece, F1).
  std::string base_fragment;
  // Manual hooks of the full solve, per fragment id ("F3"): a pose (fractured
  // -> reduced, LPS mm) tried before any descriptor hypothesis, or kept
  // exactly when fix_pose. An id that is not a non-base tibial fragment of the
  // case fails the solve stage (kNotFound).
  struct InitialPose {
    RigidTransform pose = {};
    bool fix_pose = false;
  };
  std::map<std::string, InitialPose> initial_poses = {};
  // Manual hook of the template: its pose (mirrored intact frame -> fractured
  // frame, solve::SolveInput::template_pose), refined on the base unless
  // fix_template_pose.
  std::optional<RigidTransform> template_pose = {};
  bool fix_template_pose = false;
  std::string engine_version;
};

// One region of the fractured scan as the later stages see it.
struct CaseFragment {
  std::string id;  // "F1".. as in segment.json (F1 = segmentation's base)
  int label = 0;   // value in labels.nii.gz
  segment::Bone bone = segment::Bone::kOther;
  bool base = false;
  double volume_mm3 = 0.0;  // from voxels
  Mesh mesh;                // fractured position, LPS mm
};

struct CaseState {
  std::optional<CtInput> fractured;
  std::optional<CtInput> intact;
  std::vector<CaseFragment> fragments;  // segment order (label order)
  std::optional<Mesh> intact_tibia;     // intact scan frame
  std::optional<Mesh> intact_fibula;    // intact scan frame; unset when the intact scan shows none
  std::optional<classify::ClassifyResult> classes;  // per fragment, same order as `fragments`
  std::optional<solve::SolveResult> solution;
  std::vector<int> solved_fragments;    // indices into `fragments` of SolveResult::fragments, in order
  int base_index = -1;                  // index into `fragments` of the solver's base
  std::optional<io::ReconstructionResult> result;
  // The series' summary from an earlier result.json, for analyze when the
  // series themselves are not loaded (an adjustment re-uses artifacts only).
  std::optional<io::ResultInputs> result_inputs;
  std::map<std::string, double> timings_s;  // per stage (ingest, segment, surface, partition, ...)
  std::vector<std::string> warnings;        // for the report and the terminal
};

// Reads both series.
Status RunIngestStage(const ReconstructRequest& request, CaseState& state, const Progress& progress = {});
// Segments both scans; writes labels.nii.gz, fragments/<id>.stl, segment.json
// and intact/. Fails when the fractured scan has no tibia or the intact scan none.
Status RunSegmentStageOnCase(const ReconstructOptions& options, CaseState& state,
                             const std::filesystem::path& out_dir, const Progress& progress = {});
// Partitions and classifies every fragment surface; writes classes/ and classes.json.
Status RunClassifyStage(const ReconstructOptions& options, CaseState& state, const std::filesystem::path& out_dir,
                        const Progress& progress = {});
// Puzzle solving of the tibial fragments on the mirrored intact tibia; writes
// template.stl and solve.json.
Status RunSolveStage(const ReconstructOptions& options, CaseState& state, const std::filesystem::path& out_dir,
                     const Progress& progress = {});
// Severity analysis; writes reduced/<id>.stl, result.json and report.html.
Status RunAnalyzeStage(const ReconstructOptions& options, CaseState& state, const std::filesystem::path& out_dir,
                       const Progress& progress = {});

// Rebuilds the state a later stage needs from an earlier run's artifacts
// (after a restart): fragments and the intact tibia from segment.json and the
// STL files; classes from classes/*.ply. kNotFound when the artifacts are absent.
Status LoadSegmentArtifacts(const std::filesystem::path& out_dir, CaseState& state);
Status LoadClassifyArtifacts(const std::filesystem::path& out_dir, CaseState& state);

// The solve stage's state from an earlier run's (or revision's) solve.json and
// template.stl in `dir`: state.solution (template registration, per fragment
// status, transform and whether it was fixed), base_index and
// solved_fragments. Needs the fragments (LoadSegmentArtifacts) first.
// kNotFound when absent; kFormat / kInconsistent when solve.json does not
// match the fragments.
Status LoadSolveArtifacts(const std::filesystem::path& dir, const ReconstructOptions& options, CaseState& state);
// Candidate pose `number` (1-based, in the order listed: the refused winner
// first) that an earlier run in `dir` kept for a fragment it refused as
// ambiguous (solve.json candidate_transforms, decision 0076), fractured ->
// reduced: a person's pick, to give as that fragment's initial pose.
// kNotFound without solve.json or the fragment; kInvalidArgument when the
// fragment kept fewer candidates; kFormat for a malformed solve.json.
Result<RigidTransform> CandidatePose(const std::filesystem::path& dir, const std::string& fragment_id,
                                     int number);
// The series' summary (state.result_inputs) and the stage timings up to solve
// from an earlier result.json in `dir`. kNotFound when absent.
Status LoadAnalyzeArtifacts(const std::filesystem::path& dir, CaseState& state);

// A user's pose for one fragment.
struct FragmentAdjustment {
  std::string fragment_id = {};  // "F3": a tibial fragment other than the base
  RigidTransform pose = {};      // fractured -> reduced, LPS mm
  // true: the fragment stays exactly at `pose` (solve's fix_pose); false: the
  // global alignment starts from `pose` and may move it.
  bool fix_pose = false;
};

// Puts one fragment at a user's pose and re-solves from global alignment only
// (solve::SolveGlobalOnly) on state.solution: the template registration and
// the other fragments' placements are kept, and fragments fixed by earlier
// adjustments stay fixed. Writes template.stl and solve.json into `out_dir`;
// RunAnalyzeStage follows. kNotFound for an unknown fragment id,
// kInvalidArgument for the base, a non-tibial fragment, or a fragment whose
// outer surface is too small to place.
Status RunAdjustStage(const ReconstructOptions& options, const FragmentAdjustment& adjustment, CaseState& state,
                      const std::filesystem::path& out_dir, const Progress& progress = {});

// All stages in order. The CT must fit in memory; `out_dir` is created.
Result<io::ReconstructionResult> Reconstruct(const ReconstructRequest& request, const ReconstructOptions& options,
                                             const std::filesystem::path& out_dir, const Progress& progress = {},
                                             CaseState* state_out = nullptr);

}  // namespace fracrecon::pipeline
