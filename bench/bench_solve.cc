// Puzzle-solving benchmark on synthetic fractures: per-step times, points and
// accuracy over several seeds, for an exact-mirror template and for a
// deformed, noisy one. Usage:
//   bench_solve [subdivisions=5] [seeds=5] [pieces=5] [ambiguity_ratio=default] [validation=1]
//               [retry_within=1] [assembly_check=1] [mating_margin=default] [mating_weight=default]
// (ambiguity_ratio 0 disables the ambiguity refusal; validation 0 turns off the
// pose validation and the symmetry probe, docs/decisions/0011; retry_within 0
// lets a retried ambiguous fragment take any pose, docs/decisions/0055;
// assembly_check 0 keeps fragments that touch nothing joined to the base, 0054;
// mating_margin 0 turns off the mated-fraction tie-break, 0083; mating_weight 0
// turns off fracture mating, 0082).
//
// Second mode, the solver alone on a reconstructed phantom case's segmented
// and classified surfaces (no segmentation re-run):
//   bench_solve --resolve CASE_DIR RESULT_DIR OUT_DIR [--no-validation] [--whole-base] [--fixed-thresholds]
//               [--distal MM] [--threshold-scale K] [--max-threshold-scale C]
//               [--refuse-ambiguous-template | --keep-ambiguous-template]
//               [--template-ambiguity-ratio R] [--template-max-rotation DEG] [--fragment-ambiguity-ratio R]
//               [--no-fibula] [--no-assembly-check] [--oracle] [--true-template] [--no-global]
//               [--overlap-weight W] [--overlap-tolerance G] [--ambiguity-batches N] [--seed S]
//               [--ambiguity-contact-margin M] [--fracture-mating W] [--mating-distance G]
//               [--mating-allowance G] [--ambiguity-mating-margin M] [--passing]
//               [--matches-per-point N] [--max-hypotheses N] [--split-fraction F] [--min-gamma MM]
// copies RESULT_DIR (a `fracrecon reconstruct` output) to OUT_DIR, re-runs the
// solve and analyze stages there from its artifacts, scores OUT_DIR against
// CASE_DIR's truth and prints one line per true fragment and a summary line
// ("summary ... le1 le2 wrong unplaced notfound ... template_rot_err_deg
// truth_from_mirror_deg": the template's rotation error against the truth).
// --oracle gives every segmented fragment that RESULT_DIR's evaluation matches
// to a non-base true fragment that fragment's true pose as its initial pose:
// what the staged test, the checks and the refinement make of the segmented
// surface at the truth (a placement the search missed or a refusal there).
// --true-template keeps the template at the phantom's true pose instead of
// registering it on the base: with --oracle, the floor the contralateral
// shape difference alone leaves. --ambiguity-batches N sets how many batches
// of hypotheses after the winner's are searched for a rival
// (SolveOptions::ambiguity_extra_batches); --seed S the solver's seed (bench/run
// passes each case's seed to reconstruct, bench/solve_cases the default 1).
//
// Third mode, the solver alone on a phantom case's TRUE fragment surfaces and
// classes (no segmentation or classification error; docs/decisions/0012):
//   bench_solve --truth CASE_DIR INTACT_STL [--oracle] [--no-validation] [--whole-base]
//               [--fixed-thresholds] [--keep-bias] [--distal MM] [--threshold-scale K]
//               [--refuse-ambiguous-template] [--template-ambiguity-ratio R] [--template-max-rotation DEG]
//               [--fragment-ambiguity-ratio R] [--no-fibula] [--no-assembly-check]
// INTACT_STL is the intact tibia in the intact scan frame (a reconstruct's
// intact/tibia.stl). --oracle gives every fragment its true pose as the
// initial pose (the oracle floor: what the staged test and the refinement
// reach from the truth). --whole-base and --fixed-thresholds switch off the
// distal template fit and the residual-scaled thresholds (the pre-0012 solver).
// The intact surface's segmentation bias against the truth surfaces is taken
// off it first (--keep-bias: not). Prints one line per fragment, the
// template's residuals and its distance from the phantom's own distal mirror
// fit, and a "summary" line. The fibulae join the template fit when
// INTACT_STL has a fibula.stl beside it (--no-fibula: not).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>
#include <optional>
#include <string>

#include "engine/evaluate/evaluate.h"
#include "engine/evaluate/fragment_metrics.h"
#include "engine/io/mesh_io.h"
#include "engine/io/truth_io.h"
#include "engine/pipeline/reconstruct.h"
#include "engine/solve/kd_tree.h"
#include "engine/solve/mirror.h"
#include "engine/solve/solve.h"
#include "tests/unit/solve/synthetic_fracture.h"

using namespace fracrecon;

namespace {

struct ModeFlags {
  bool oracle = false;
  bool validation = true;
  bool whole_base = false;
  bool fixed_thresholds = false;
  bool keep_bias = false;
  double distal_mm = -1.0;        // --distal MM (default: SolveOptions')
  double threshold_scale = -1.0;  // --threshold-scale K
  double max_threshold_scale = -1.0;  // --max-threshold-scale C (SolveOptions::max_threshold_scale)
  double min_gamma = -1.0;            // --min-gamma MM (SolveOptions::min_gamma_mm)
  std::optional<bool>
      refuse_ambiguous;  // --refuse-ambiguous-template / --keep-ambiguous-template (default: the solver's)
  double ambiguity_ratio = -1.0;  // --template-ambiguity-ratio R
  double template_max_rotation = -1.0;  // --template-max-rotation DEG (0 = no patient-frame prior)
  double fragment_ambiguity_ratio = -1.0;  // --fragment-ambiguity-ratio R (0 = no ambiguity refusal)
  std::optional<int>
      ambiguity_batches;  // --ambiguity-batches N (SolveOptions::ambiguity_extra_batches; -1 all)
  uint64_t seed = 1;      // --seed S (ReconstructOptions::seed; bench/run passes the case's)
  bool fibula = true;                      // --no-fibula: the template fitted on the base alone (decision 0054)
  bool assembly_check = true;              // --no-assembly-check: floating fragments stay placed (decision 0054)
  bool true_template = false;              // --true-template: the template kept at the phantom's true pose
  bool global = true;                      // --no-global: no final global alignment
  double overlap_weight = -1.0;            // --overlap-weight W: the global alignment's overlap penalty
  double overlap_tolerance = -1.0;         // --overlap-tolerance G: its contact depth, in γ
  double contact_margin = -1.0;  // --ambiguity-contact-margin M (0 = rivals not told apart by contact)
  double mating_margin = -1.0;   // --ambiguity-mating-margin M (0: no mated-fraction tie-break)
  double mating_weight = -1.0;   // --fracture-mating W (SolveOptions::fracture_mating_weight; 0 = off)
  double mating_distance = -1.0;   // --mating-distance G (SolveOptions::mating_distance_gamma)
  double mating_allowance = -1.0;  // --mating-allowance G (SolveOptions::mating_allowance_gamma)
  int matches_per_point = 0;       // --matches-per-point N (SolveOptions::matches_per_point; 0 = default)
  int max_hypotheses = 0;          // --max-hypotheses N (SolveOptions::max_hypotheses; 0 = default)
  double split_fraction = -1.0;    // --split-fraction F (SolveOptions::candidate_split_fraction)
  bool passing = false;  // --passing: what the fragment's search saw (FragmentSolveResult::passing_poses)
};

void ApplyFlags(const ModeFlags& flags, solve::SolveOptions& options) {
  if (!flags.validation) {
    options.pose_validation = false;
    options.symmetry_probe = false;
  }
  if (flags.distal_mm >= 0) options.template_distal_length_mm = flags.distal_mm;
  if (flags.threshold_scale >= 0) options.residual_threshold_scale = flags.threshold_scale;
  if (flags.max_threshold_scale >= 1) options.max_threshold_scale = flags.max_threshold_scale;
  if (flags.min_gamma >= 0) options.min_gamma_mm = flags.min_gamma;
  if (flags.whole_base) options.template_distal_length_mm = 0.0;
  if (flags.fixed_thresholds) options.residual_threshold_scale = 0.0;
  if (flags.refuse_ambiguous) options.refuse_on_ambiguous_template = *flags.refuse_ambiguous;
  if (flags.ambiguity_ratio >= 1.0) options.template_ambiguity_ratio = flags.ambiguity_ratio;
  if (flags.template_max_rotation >= 0) options.template_max_rotation_deg = flags.template_max_rotation;
  if (flags.fragment_ambiguity_ratio == 0) options.ambiguity_distance_gamma = 0.0;
  if (flags.fragment_ambiguity_ratio >= 1.0) options.ambiguity_error_ratio = flags.fragment_ambiguity_ratio;
  if (flags.ambiguity_batches) options.ambiguity_extra_batches = *flags.ambiguity_batches;
  if (flags.contact_margin >= 0) options.ambiguity_contact_margin = flags.contact_margin;
  if (flags.mating_margin >= 0) options.ambiguity_mating_margin = flags.mating_margin;
  if (flags.mating_weight >= 0) options.fracture_mating_weight = flags.mating_weight;
  if (flags.mating_distance > 0) options.mating_distance_gamma = flags.mating_distance;
  if (flags.mating_allowance >= 0) options.mating_allowance_gamma = flags.mating_allowance;
  options.test_every_far_pose = flags.passing;
  if (flags.matches_per_point > 0) options.matches_per_point = flags.matches_per_point;
  if (flags.max_hypotheses > 0) options.max_hypotheses = flags.max_hypotheses;
  if (flags.split_fraction > 0) options.candidate_split_fraction = flags.split_fraction;
  options.template_fibula = flags.fibula;
  options.require_connected = flags.assembly_check;
  options.global_alignment = flags.global;
  if (flags.overlap_weight >= 0) options.overlap_weight = flags.overlap_weight;
  if (flags.overlap_tolerance >= 0) options.overlap_tolerance_gamma = flags.overlap_tolerance;
}

// --resolve --oracle: the true pose of each segmented fragment that the
// evaluation of `result_dir` matches to a non-base true fragment, as its
// initial pose. Only non-base tibial fragments take one (the solver's rule).
bool SetOraclePoses(const std::filesystem::path& case_dir, const std::filesystem::path& result_dir,
                    const pipeline::CaseState& state, pipeline::ReconstructOptions& options) {
  const auto truth = io::ReadTruth(case_dir / "truth.json");
  const auto evaluation = evaluate::EvaluateCase(case_dir, result_dir);
  if (!truth.ok() || !evaluation.ok()) {
    std::fprintf(stderr, "--oracle: %s\n",
                 (!truth.ok() ? truth.error() : evaluation.error()).ToString().c_str());
    return false;
  }
  std::map<std::string, RigidTransform> true_pose;
  for (const io::TruthFragment& t : truth->fragments) true_pose[t.id] = t.transform;
  for (const auto& f : evaluation->fragments) {
    if (f.truth_is_base || !f.predicted_id || !f.predicted_status) continue;
    const auto it = std::find_if(state.fragments.begin(), state.fragments.end(),
                                 [&](const pipeline::CaseFragment& c) { return c.id == *f.predicted_id; });
    if (it == state.fragments.end() || it->base || it->bone != segment::Bone::kTibia) continue;
    options.initial_poses[*f.predicted_id] = {.pose = true_pose.at(f.truth_id), .fix_pose = false};
  }
  return true;
}

// --resolve --true-template: the template kept at the phantom's true pose
// (truth.json's intact_to_fractured after the solver's own mirror), so that
// what is left of the TRE is the contralateral shape difference, not the
// template's registration on the base.
bool SetTrueTemplatePose(const std::filesystem::path& case_dir, const pipeline::CaseState& state,
                         pipeline::ReconstructOptions& options) {
  const auto truth = io::ReadTruth(case_dir / "truth.json");
  if (!truth.ok() || !state.intact_tibia) {
    std::fprintf(stderr, "--true-template: %s\n",
                 !truth.ok() ? truth.error().ToString().c_str() : "no intact tibia in the result directory");
    return false;
  }
  Eigen::Matrix4d intact_to_template = Eigen::Matrix4d::Identity();
  if (options.mirror_intact) {
    intact_to_template = solve::MirrorMatrix(solve::SagittalPlaneThroughCentroid(*state.intact_tibia));
  }
  const auto pose = RigidTransform::FromMatrix4(truth->intact_to_fractured * intact_to_template.inverse());
  if (!pose.ok()) {
    std::fprintf(stderr, "--true-template: %s\n", pose.error().ToString().c_str());
    return false;
  }
  options.template_pose = *pose;
  options.fix_template_pose = true;
  return true;
}

// --passing: what a fragment's last search saw (FragmentSolveResult::
// passing_poses, every far hypothesis tested): how many poses passed; the one
// nearest the truth (its TRE, final error, mated fraction, and how many
// passing poses fit the template better); then every passing pose as
// TRE/error/mated/distance from the most mated one/distance from the
// best-fitting one (mean vertex displacements, mm), for studying a choice
// rule offline (decision 0084).
std::string PassingSummary(const std::vector<solve::PassingPose>& passing, const Vertices& truth_surface,
                           const RigidTransform& truth_pose) {
  if (passing.empty()) return "  passing 0";
  const auto distance = [&](const RigidTransform& a, const RigidTransform& b) {
    return evaluate::TargetRegistrationError(truth_surface, a, b).mean_mm;
  };
  size_t nearest = 0, most_mated = 0, fittest = 0;
  std::vector<double> tre(passing.size());
  for (size_t j = 0; j < passing.size(); ++j) {
    tre[j] = distance(passing[j].pose, truth_pose);
    if (tre[j] < tre[nearest]) nearest = j;
    if (passing[j].mated_fraction > passing[most_mated].mated_fraction) most_mated = j;
    if (passing[j].error_mm < passing[fittest].error_mm) fittest = j;
  }
  const auto better_fits = std::count_if(passing.begin(), passing.end(), [&](const solve::PassingPose& q) {
    return q.error_mm < passing[nearest].error_mm;
  });
  char line[256];
  std::snprintf(line, sizeof line,
                "  passing %zu nearest tre %.2f error %.2f mated %.2f rank %td; min error %.2f max mated "
                "%.2f\n      poses",
                passing.size(), tre[nearest], passing[nearest].error_mm, passing[nearest].mated_fraction,
                better_fits, passing[fittest].error_mm, passing[most_mated].mated_fraction);
  std::string text = line;
  for (size_t j = 0; j < passing.size(); ++j) {
    std::snprintf(line, sizeof line, " %.2f/%.2f/%.2f/%.1f/%.1f", tre[j], passing[j].error_mm,
                  passing[j].mated_fraction, distance(passing[j].pose, passing[most_mated].pose),
                  distance(passing[j].pose, passing[fittest].pose));
    text += line;
  }
  return text;
}

int Resolve(const std::filesystem::path& case_dir, const std::filesystem::path& source,
            const std::filesystem::path& out, const ModeFlags& flags) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::absolute(source) != fs::absolute(out)) {
    fs::remove_all(out, ec);
    fs::copy(source, out, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
    if (ec) {
      std::fprintf(stderr, "copy %s -> %s: %s\n", source.c_str(), out.c_str(), ec.message().c_str());
      return 1;
    }
  }
  pipeline::CaseState state;
  pipeline::ReconstructOptions options;
  options.engine_version = "bench_solve";
  options.seed = flags.seed;
  ApplyFlags(flags, options.solve);
  for (const Status& st :
       {pipeline::LoadSegmentArtifacts(out, state), pipeline::LoadClassifyArtifacts(out, state)}) {
    if (!st.ok()) {
      std::fprintf(stderr, "%s\n", st.error().ToString().c_str());
      return 1;
    }
  }
  if (flags.oracle && !SetOraclePoses(case_dir, source, state, options)) return 1;
  if (flags.true_template && !SetTrueTemplatePose(case_dir, state, options)) return 1;
  for (const Status& st :
       {pipeline::RunSolveStage(options, state, out), pipeline::RunAnalyzeStage(options, state, out)}) {
    if (!st.ok()) {
      std::fprintf(stderr, "%s\n", st.error().ToString().c_str());
      return 1;
    }
  }
  // Loaded once: scored here, and its truth poses and surfaces give the
  // candidates' TRE below.
  const auto data = evaluate::LoadEvaluationData(case_dir, out);
  const auto evaluation =
      data.ok() ? evaluate::Evaluate(*data) : Result<evaluate::CaseEvaluation>(data.error());
  if (!evaluation.ok()) {
    std::fprintf(stderr, "%s\n", evaluation.error().ToString().c_str());
    return 1;
  }
  std::map<std::string, const solve::FragmentSolveResult*> by_id;
  for (const auto& f : state.solution->fragments) by_id[f.id] = &f;
  // The TRE of each pose an ambiguous fragment was torn between (the refused
  // winner first): which of them was the truth.
  const auto candidate_tres = [&](const evaluate::FragmentEvaluation& f,
                                  const solve::FragmentSolveResult* s) {
    std::string text;
    if (s == nullptr || s->candidate_transforms.empty()) return text;
    const auto& truth = data->truth.fragments;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (truth[i].id != f.truth_id) continue;
      text = "  candidates tre";
      for (const RigidTransform& c : s->candidate_transforms) {
        text += " " +
                std::to_string(
                    evaluate::TargetRegistrationError(data->truth_surfaces[i], c, truth[i].transform).mean_mm)
                    .substr(0, 6);
      }
    }
    return text;
  };
  const auto passing_summary = [&](const evaluate::FragmentEvaluation& f,
                                   const solve::FragmentSolveResult* s) {
    if (!flags.passing || s == nullptr) return std::string();
    const auto& truth = data->truth.fragments;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (truth[i].id == f.truth_id)
        return PassingSummary(s->passing_poses, data->truth_surfaces[i], truth[i].transform);
    }
    return std::string();
  };
  int le1 = 0, le2 = 0, wrong = 0, unplaced = 0, notfound = 0, mid = 0;
  for (const auto& f : evaluation->fragments) {
    if (f.truth_is_base) continue;
    const solve::FragmentSolveResult* s = f.predicted_id && by_id.count(*f.predicted_id) ? by_id[*f.predicted_id] : nullptr;
    std::printf("  %-4s -> %-4s %-9s tre %8s rot %7s  %s%s%s%s\n", f.truth_id.c_str(),
                f.predicted_id.value_or("-").c_str(),
                f.predicted_status ? std::string(io::ToString(*f.predicted_status)).c_str() : "not-found",
                f.tre_mm ? std::to_string(*f.tre_mm).substr(0, 7).c_str() : "-",
                f.rotation_error_deg ? std::to_string(*f.rotation_error_deg).substr(0, 6).c_str() : "-",
                s != nullptr ? s->why_unplaced.c_str() : "",
                s != nullptr ? ("  [" + s->validation_note + "]").c_str() : "", candidate_tres(f, s).c_str(),
                passing_summary(f, s).c_str());
    if (!f.predicted_id) {
      ++notfound;
    } else if (!f.tre_mm) {
      ++unplaced;
    } else if (*f.tre_mm <= 1.0) {
      ++le1;
    } else if (*f.tre_mm <= 2.0) {
      ++le2;
    } else if (*f.tre_mm > 5.0) {
      ++wrong;
    } else {
      ++mid;
    }
  }
  const solve::TemplateSolveResult& tr = state.solution->template_result;
  // The template's rotation error against the truth, and the truth's own
  // rotation from the plain sagittal mirror (x -> -x): both maps include the
  // mirror, so each product below is a proper rotation (decision 0013).
  double template_rotation_error_deg = -1.0, truth_from_mirror_deg = -1.0;
  if (const auto truth = io::ReadTruth(case_dir / "truth.json"); truth.ok()) {
    const Eigen::Matrix3d a = truth->intact_to_fractured.topLeftCorner<3, 3>();
    const Eigen::Matrix3d b = tr.intact_to_fractured.topLeftCorner<3, 3>();
    const auto degrees = [](const Eigen::Matrix3d& r) {
      return RigidTransform{.rotation = r}.AngleRad() * 180.0 / std::numbers::pi;
    };
    template_rotation_error_deg = degrees(a.inverse() * b);
    truth_from_mirror_deg = degrees(Eigen::Vector3d(-1, 1, 1).asDiagonal() * a);
  }
  std::printf(
      "summary %s le1 %d le2 %d mid %d wrong %d unplaced %d notfound %d residual %.3f distal %.3f "
      "thresholds %.2f/%.2f/%.2f solve_s %.2f template_rot_err_deg %.1f truth_from_mirror_deg %.1f "
      "fibula_fit %d fibula_points %d fibula_residual %.3f fibula_shift %.1f\n",
      case_dir.filename().c_str(), le1, le1 + le2, mid, wrong, unplaced, notfound, tr.residual_mean_mm,
      tr.distal_residual_mean_mm, tr.stage_thresholds_mm[0], tr.stage_thresholds_mm[1],
      tr.stage_thresholds_mm[2], state.solution->total_seconds, template_rotation_error_deg, truth_from_mirror_deg,
      tr.fibula_fit ? 1 : 0, tr.fibula_points, tr.fibula_residual_mm, tr.fibula_shift_mm);
  if (!tr.fibula_note.empty()) std::printf("  template: %s\n", tr.fibula_note.c_str());
  return 0;
}

int SolveTruth(const std::filesystem::path& case_dir, const std::filesystem::path& intact_stl,
               const ModeFlags& flags) {
  const auto truth = io::ReadTruth(case_dir / "truth.json");
  if (!truth.ok()) {
    std::fprintf(stderr, "%s\n", truth.error().ToString().c_str());
    return 1;
  }
  const auto intact = io::ReadStl(intact_stl);
  if (!intact.ok()) {
    std::fprintf(stderr, "%s\n", intact.error().ToString().c_str());
    return 1;
  }
  solve::SolveInput input;
  input.intact = *intact;
  input.seed = 1;
  std::vector<const io::TruthFragment*> truth_of;  // per input.fragments entry
  for (const io::TruthFragment& t : truth->fragments) {
    if (t.missing) continue;
    const auto ply = io::ReadPly(case_dir / t.classes);
    if (!ply.ok()) {
      std::fprintf(stderr, "%s\n", ply.error().ToString().c_str());
      return 1;
    }
    solve::FragmentInput f;
    f.id = t.id;
    f.mesh = ply->mesh;
    f.outer_faces.resize(ply->face_values.size());
    // Truth classes: 0 periosteal, 1 fracture, 2 articular; outer = not fracture.
    for (size_t i = 0; i < ply->face_values.size(); ++i) f.outer_faces[i] = ply->face_values[i] != 1 ? 1 : 0;
    if (t.id == truth->base_fragment) {
      input.base = std::move(f);
      continue;
    }
    if (flags.oracle) f.initial_pose = t.transform;
    input.fragments.push_back(std::move(f));
    truth_of.push_back(&t);
  }
  // The intact surface is segmented from CT, the fragments here are the exact
  // truth surfaces: a segmentation that puts the surface a little outside (or
  // inside) the true one would look like a thicker contralateral bone and
  // pull the template along the tapering shaft. In the pipeline both sides are
  // segmented alike, so that bias cancels; here it is measured on the base at
  // the truth's template pose (mean signed distance of the base's outer
  // vertices along their normals) and taken off the intact surface, along its
  // normals, unless --keep-bias.
  // Both maps below include the mirror (a reflection), so they are matrices.
  const Eigen::Matrix4d& truth_m = truth->intact_to_fractured;
  const auto apply = [](const Eigen::Matrix4d& m, const Eigen::Vector3d& p) -> Eigen::Vector3d {
    return m.topLeftCorner<3, 3>() * p + m.topRightCorner<3, 1>();
  };
  const auto base_offset = [&](const Eigen::Matrix4d& m) {
    const Mesh outer = solve::SubmeshOfFaces(input.base.mesh, input.base.outer_faces);
    const Vertices normals = VertexNormals(outer);
    Vertices placed(input.intact.VertexCount(), 3);
    for (int v = 0; v < input.intact.VertexCount(); ++v) {
      placed.row(v) = apply(m, input.intact.vertices.row(v).transpose()).transpose();
    }
    const solve::KdTree tree(placed);
    double sum = 0.0, signed_sum = 0.0;
    for (int v = 0; v < outer.VertexCount(); ++v) {
      const Eigen::Vector3d p = outer.vertices.row(v).transpose();
      const auto [j, d2] = tree.Nearest(p);
      sum += std::sqrt(d2);
      signed_sum += (p - placed.row(j).transpose()).dot(normals.row(v).transpose());
    }
    return std::pair<double, double>{sum / outer.VertexCount(), signed_sum / outer.VertexCount()};
  };
  const double template_bias_mm = base_offset(truth_m).second;
  // The same segmentation's bias on the fractured side, where the truth is
  // exact: the reconstruct's own base surface (RESULT_DIR/fragments/<base>.stl
  // beside RESULT_DIR/intact/) against the true base. When present, this is
  // what is taken off: the rest of template_bias_mm is the two legs' own
  // difference in thickness, which the solver must live with.
  double bias_mm = template_bias_mm;
  const std::filesystem::path segmented_base =
      intact_stl.parent_path().parent_path() / "fragments" / (truth->base_fragment + ".stl");
  if (std::filesystem::exists(segmented_base)) {
    const auto seg = io::ReadStl(segmented_base);
    if (seg.ok()) {
      const Mesh outer = solve::SubmeshOfFaces(input.base.mesh, input.base.outer_faces);
      const Vertices normals = VertexNormals(outer);
      const solve::KdTree tree(seg->vertices);
      double signed_sum = 0.0;
      for (int v = 0; v < outer.VertexCount(); ++v) {
        const Eigen::Vector3d p = outer.vertices.row(v).transpose();
        signed_sum +=
            (p - seg->vertices.row(tree.Nearest(p).first).transpose()).dot(normals.row(v).transpose());
      }
      bias_mm = signed_sum / outer.VertexCount();
    }
  }
  std::printf("truth base vs template at the truth pose %+.3f mm, vs the segmented base %+.3f mm\n",
              template_bias_mm, bias_mm);
  if (!flags.keep_bias) {
    const Vertices n = VertexNormals(input.intact);
    input.intact.vertices += bias_mm * n;
  }
  std::printf("intact surface bias against the truth surfaces %+.3f mm (%s)\n", bias_mm,
              flags.keep_bias ? "kept" : "taken off");
  // The fibulae (decision 0054): the segmented intact one beside INTACT_STL
  // (fibula.stl) and the phantom's true fractured one.
  if (flags.fibula) {
    const auto intact_fibula = io::ReadStl(intact_stl.parent_path() / "fibula.stl");
    const auto fibula = io::ReadStl(case_dir / "truth" / "bones" / "fibula.stl");
    if (intact_fibula.ok() && fibula.ok()) {
      input.intact_fibula = *intact_fibula;
      input.fibula = *fibula;
      if (!flags.keep_bias) {
        const Vertices n = VertexNormals(input.intact_fibula);
        input.intact_fibula.vertices += bias_mm * n;
      }
    } else {
      std::printf("no fibula pair (%s beside the intact tibia, truth/bones/fibula.stl): the template is fitted on the base alone\n",
                  "fibula.stl");
    }
  }
  solve::SolveOptions options;
  ApplyFlags(flags, options);
  const auto r = solve::Solve(input, options);
  if (!r.ok()) {
    std::fprintf(stderr, "%s\n", r.error().ToString().c_str());
    return 1;
  }
  const solve::TemplateSolveResult& tr = r->template_result;
  // The template against the phantom's own mirror fit (its distal 25-90 mm),
  // over the template vertices in the distal 60 mm of the fractured frame:
  // how far the solver's template sits from where the truth put it there.
  const Eigen::Matrix4d& solver_m = tr.intact_to_fractured;
  double z_min = 1e300;
  for (int v = 0; v < input.intact.VertexCount(); ++v) {
    z_min = std::min(z_min, apply(truth_m, input.intact.vertices.row(v).transpose()).z());
  }
  double distal_sum = 0.0;
  Eigen::Vector3d distal_shift = Eigen::Vector3d::Zero();
  int distal_n = 0;
  for (int v = 0; v < input.intact.VertexCount(); ++v) {
    const Eigen::Vector3d p = input.intact.vertices.row(v).transpose();
    const Eigen::Vector3d q = apply(truth_m, p);
    if (q.z() > z_min + 60.0) continue;
    distal_sum += (apply(solver_m, p) - q).norm();
    distal_shift += apply(solver_m, p) - q;
    ++distal_n;
  }
  if (distal_n > 0) distal_shift /= distal_n;
  std::printf(
      "template displacement from the truth's (distal 60 mm, fractured frame LPS): %+.2f %+.2f %+.2f mm\n",
      distal_shift.x(), distal_shift.y(), distal_shift.z());
  const double template_distal_mm = distal_n > 0 ? distal_sum / distal_n : -1.0;
  std::printf(
      "template: %s, residual %.3f mm (whole-base fit %.3f mm; distal set %.3f mm, %d points, fit %s%s), "
      "whole-base nearest %.3f mm, γ %.3f mm, stage thresholds %.2f/%.2f/%.2f mm; vs the phantom's distal "
      "mirror fit %.3f mm\n",
      tr.coarse_method.c_str(), tr.residual_mean_mm, tr.whole_base_residual_mean_mm,
      tr.distal_residual_mean_mm, tr.distal_points, tr.distal_fit ? "kept" : "not kept",
      tr.distal_note.c_str(), tr.residual_point_mean_mm, tr.gamma_mm, tr.stage_thresholds_mm[0],
      tr.stage_thresholds_mm[1], tr.stage_thresholds_mm[2], template_distal_mm);
  // The base against the template at the truth's pose and at the solver's: a
  // fit better at the solver's pose than at the truth's is limited by the
  // data (asymmetry), not by the search.
  for (const auto& [name, m] :
       {std::pair<const char*, const Eigen::Matrix4d*>{"truth", &truth_m}, {"solver", &solver_m}}) {
    const auto [nearest, signed_mm] = base_offset(*m);
    std::printf("  base outer vs template at the %s pose: nearest %.3f mm, signed %+.3f mm\n", name, nearest,
                signed_mm);
  }
  for (const solve::TemplateCandidateFit& c : tr.candidates) {
    std::printf(
        "  template candidate %-15s stage %d error %.3f mm, distal RMS %.3f mm, %.1f mm from the chosen\n",
        c.method.c_str(), c.rank, c.staged_error_mm, c.distal_rms_mm, c.distance_mm);
  }
  if (!tr.ambiguity_note.empty()) std::printf("  template ambiguous: %s\n", tr.ambiguity_note.c_str());
  int n = 0, le1 = 0, le2 = 0, le5 = 0, wrong = 0, unplaced = 0, small = 0;
  for (size_t k = 0; k < input.fragments.size(); ++k) {
    const solve::FragmentSolveResult& f = r->fragments[k];
    const io::TruthFragment& t = *truth_of[k];
    const bool tiny = t.volume_mm3 < 200.0;
    small += tiny ? 1 : 0;
    ++n;
    if (f.status != solve::FragmentStatus::kPlaced) {
      ++unplaced;
      std::printf("  %-4s %8.0f mm3 unplaced  %s\n", t.id.c_str(), t.volume_mm3, f.why_unplaced.c_str());
      continue;
    }
    const double tre =
        evaluate::TargetRegistrationError(input.fragments[k].mesh.vertices, f.transform, t.transform).mean_mm;
    const double rot = evaluate::RotationErrorDeg(f.transform, t.transform);
    le1 += tre <= 1.0 ? 1 : 0;
    le2 += tre <= 2.0 ? 1 : 0;
    le5 += tre <= 5.0 ? 1 : 0;
    wrong += tre > 5.0 ? 1 : 0;
    std::printf("  %-4s %8.0f mm3 placed    tre %7.3f rot %6.2f  stage errors %.2f/%.2f/%.2f%s  [%s]\n",
                t.id.c_str(), t.volume_mm3, tre, rot, f.stage_errors_mm[0], f.stage_errors_mm[1],
                f.stage_errors_mm[2], f.from_initial_pose ? " (initial pose)" : "",
                f.validation_note.c_str());
  }
  std::printf(
      "summary %s%s n %d le1 %d le2 %d le5 %d wrong %d unplaced %d small %d residual %.3f distal %.3f "
      "template_vs_truth %.3f solve_s %.2f global_err %.3f\n",
      case_dir.filename().c_str(), flags.oracle ? " oracle" : "", n, le1, le2, le5, wrong, unplaced, small,
      tr.residual_mean_mm, tr.distal_residual_mean_mm, template_distal_mm, r->total_seconds,
      r->global_alignment_error_mm);
  return 0;
}

// The synthetic mode's positional arguments: a whole number within
// [lo, hi], or nullopt after saying which argument is wrong (a flag such as
// --help, or --resolve with too few paths, lands here too).
std::optional<int> PositionalInt(const char* text, const char* name, int lo, int hi) {
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || v < lo || v > hi) {
    std::fprintf(stderr,
                 "bench_solve: %s must be a whole number in [%d, %d], got '%s'\n"
                 "usage: bench_solve [subdivisions=5] [seeds=5] [pieces=5] [ambiguity_ratio] [validation=1] "
                 "[retry_within=1] [assembly_check=1]\n"
                 "       bench_solve --resolve CASE_DIR RESULT_DIR OUT_DIR [flags]\n"
                 "       bench_solve --truth CASE_DIR INTACT_STL [flags]\n"
                 "(the flags are listed at the top of bench/bench_solve.cc)\n",
                 name, lo, hi, text);
    return std::nullopt;
  }
  return static_cast<int>(v);
}

}  // namespace

int main(int argc, char** argv) {
  const bool resolve = argc >= 5 && std::strcmp(argv[1], "--resolve") == 0;
  const bool truth = argc >= 4 && std::strcmp(argv[1], "--truth") == 0;
  if (resolve || truth) {
    ModeFlags flags;
    for (int i = resolve ? 5 : 4; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--oracle")
        flags.oracle = true;
      else if (a == "--true-template")
        flags.true_template = true;
      else if (a == "--no-global")
        flags.global = false;
      else if (a == "--overlap-weight" && i + 1 < argc)
        flags.overlap_weight = std::atof(argv[++i]);
      else if (a == "--overlap-tolerance" && i + 1 < argc)
        flags.overlap_tolerance = std::atof(argv[++i]);
      else if (a == "--no-validation")
        flags.validation = false;
      else if (a == "--whole-base")
        flags.whole_base = true;
      else if (a == "--fixed-thresholds")
        flags.fixed_thresholds = true;
      else if (a == "--keep-bias" && truth)
        flags.keep_bias = true;
      else if (a == "--distal" && i + 1 < argc)
        flags.distal_mm = std::atof(argv[++i]);
      else if (a == "--threshold-scale" && i + 1 < argc)
        flags.threshold_scale = std::atof(argv[++i]);
      else if (a == "--max-threshold-scale" && i + 1 < argc)
        flags.max_threshold_scale = std::atof(argv[++i]);
      else if (a == "--min-gamma" && i + 1 < argc)
        flags.min_gamma = std::atof(argv[++i]);
      else if (a == "--refuse-ambiguous-template")
        flags.refuse_ambiguous = true;
      else if (a == "--keep-ambiguous-template")
        flags.refuse_ambiguous = false;
      else if (a == "--template-ambiguity-ratio" && i + 1 < argc)
        flags.ambiguity_ratio = std::atof(argv[++i]);
      else if (a == "--template-max-rotation" && i + 1 < argc)
        flags.template_max_rotation = std::atof(argv[++i]);
      else if (a == "--fragment-ambiguity-ratio" && i + 1 < argc)
        flags.fragment_ambiguity_ratio = std::atof(argv[++i]);
      else if (a == "--no-fibula")
        flags.fibula = false;
      else if (a == "--seed" && i + 1 < argc && resolve)
        flags.seed = std::strtoull(argv[++i], nullptr, 10);
      else if (a == "--ambiguity-batches" && i + 1 < argc)
        flags.ambiguity_batches = std::atoi(argv[++i]);
      else if (a == "--no-assembly-check")
        flags.assembly_check = false;
      else if (a == "--ambiguity-contact-margin" && i + 1 < argc)
        flags.contact_margin = std::atof(argv[++i]);
      else if (a == "--ambiguity-mating-margin" && i + 1 < argc)
        flags.mating_margin = std::atof(argv[++i]);
      else if (a == "--fracture-mating" && i + 1 < argc)
        flags.mating_weight = std::atof(argv[++i]);
      else if (a == "--mating-distance" && i + 1 < argc)
        flags.mating_distance = std::atof(argv[++i]);
      else if (a == "--mating-allowance" && i + 1 < argc)
        flags.mating_allowance = std::atof(argv[++i]);
      else if (a == "--matches-per-point" && i + 1 < argc)
        flags.matches_per_point = std::atoi(argv[++i]);
      else if (a == "--max-hypotheses" && i + 1 < argc)
        flags.max_hypotheses = std::atoi(argv[++i]);
      else if (a == "--split-fraction" && i + 1 < argc)
        flags.split_fraction = std::atof(argv[++i]);
      else if (a == "--passing" && resolve)
        flags.passing = true;
      else {
        std::fprintf(stderr, "bench_solve %s: unknown flag %s\n", argv[1], a.c_str());
        return 2;
      }
    }
    return resolve ? Resolve(argv[2], argv[3], argv[4], flags) : SolveTruth(argv[2], argv[3], flags);
  }
  const auto subdivisions = argc > 1 ? PositionalInt(argv[1], "subdivisions", 1, 8) : 5;
  const auto seeds = argc > 2 ? PositionalInt(argv[2], "seeds", 1, 1000) : 5;
  const auto pieces = argc > 3 ? PositionalInt(argv[3], "pieces", 2, 20) : 5;
  if (!subdivisions || !seeds || !pieces) return 2;
  solve::SolveOptions options;
  if (argc > 4) {
    const double ratio = std::atof(argv[4]);
    if (ratio <= 0) options.ambiguity_distance_gamma = 0;
    else options.ambiguity_error_ratio = ratio;
  }
  if (argc > 5 && std::atoi(argv[5]) == 0) {
    options.pose_validation = false;
    options.symmetry_probe = false;
  }
  if (argc > 6 && std::atoi(argv[6]) == 0) options.retry_within_ambiguous_poses = false;
  if (argc > 7 && std::atoi(argv[7]) == 0) options.require_connected = false;
  if (argc > 8) options.ambiguity_mating_margin = std::atof(argv[8]);
  if (argc > 9) options.fracture_mating_weight = std::atof(argv[9]);
  int ambiguous_all = 0;
  const Mesh bone = testing::MakeSyntheticBone(*subdivisions);
  std::printf("template: %d vertices, γ = %.3f mm; %d pieces; %d seeds\n", bone.VertexCount(),
              solve::MeanEdgeLength(bone), *pieces, *seeds);
  for (const bool deformed : {false, true}) {
    std::printf("\n%s template\n", deformed ? "deformed (0.6 mm) + noisy (0.3 mm)" : "exact-mirror");
    std::printf("%4s %8s %8s %8s %8s %8s %8s | %6s %9s %9s %9s %9s\n", "seed", "templ_s", "frag_s", "align_s",
                "place_s", "global_s", "total_s", "placed", "TRE_mean", "TRE_max", "rot_max", "glob_err");
    int placed_all = 0, total_all = 0, wrong_all = 0, within1_all = 0, within2_all = 0, validated_all = 0;
    double matching_s = 0.0;
    int matching_n = 0, spin_images = 0;
    for (int s = 1; s <= *seeds; ++s) {
      const auto c = testing::CutSyntheticBone(bone, *pieces, 100 + s);
      const Mesh intact = deformed ? testing::MakeIntact(bone, 200 + s, 0.6, 0.3) : testing::MakeIntact(bone, 200 + s);
      const auto r = solve::Solve(testing::MakeSolveInput(c, intact, s), options);
      if (!r.ok()) {
        std::printf("%4d error: %s\n", s, r.error().ToString().c_str());
        continue;
      }
      auto step = [&](const char* name) {
        for (const auto& t : r->timings) {
          if (t.step == name) return t.seconds;
        }
        return 0.0;
      };
      int placed = 0;
      double tre_sum = 0, tre_max = 0, rot_max = 0;
      for (size_t k = 0; k < c.pieces.size(); ++k) {
        if (r->fragments[k].status == solve::FragmentStatus::kUnplaced &&
            r->fragments[k].why_unplaced.rfind("ambiguous", 0) == 0) {
          ++ambiguous_all;
        }
        validated_all += r->fragments[k].rejected_by_validation > 0 ? 1 : 0;
        matching_s += r->fragments[k].matching_seconds;
        ++matching_n;
        if (r->fragments[k].status != solve::FragmentStatus::kPlaced) continue;
        ++placed;
        const double tre = testing::MeanTre(c.pieces[k].mesh, r->fragments[k].transform, c.pieces[k].truth);
        tre_sum += tre;
        tre_max = std::max(tre_max, tre);
        rot_max = std::max(rot_max, AngleBetween(r->fragments[k].transform, c.pieces[k].truth) * 180 / std::numbers::pi);
        if (tre > 5.0) ++wrong_all;
        if (tre <= 1.0) ++within1_all;
        if (tre <= 2.0) ++within2_all;
      }
      placed_all += placed;
      spin_images = r->template_result.spin_images;
      total_all += static_cast<int>(c.pieces.size());
      std::printf("%4d %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f | %3d/%-2zu %9.3f %9.3f %9.3f %9.3f\n", s,
                  step("template_descriptors"), step("fragment_descriptors"), step("template_alignment"),
                  step("placement"), step("global_alignment"), r->total_seconds, placed, c.pieces.size(),
                  placed > 0 ? tre_sum / placed : 0.0, tre_max, rot_max, r->global_alignment_error_mm);
    }
    std::printf("placed %d/%d (TRE <= 1 mm: %d, <= 2 mm: %d), placed with TRE > 5 mm: %d, refused as ambiguous: %d, "
                "fragments with a pose refused by validation: %d\n",
                placed_all, total_all, within1_all, within2_all, wrong_all, ambiguous_all, validated_all);
    std::printf("template spin images %d, spin-image matching %.3f s per fragment\n", spin_images,
                matching_n > 0 ? matching_s / matching_n : 0.0);
    ambiguous_all = 0;
  }
  return 0;
}
