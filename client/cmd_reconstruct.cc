// fracrecon reconstruct: the whole pipeline on a fractured / intact CT pair,
// writing the result directory of ARCHITECTURE §4.
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "client/commands.h"
#include "engine/pipeline/reconstruct.h"

namespace fracrecon::cli {
namespace {

struct ReconstructArgs {
  std::string fractured;
  std::string intact;
  std::string out;
  std::string fractured_series;
  std::string intact_series;
  std::string base;
  uint64_t seed = 1;
  bool no_mirror = false;
  bool reuse_artifacts = false;
  bool no_curvature_acceleration = false;
  std::string initial_poses;  // JSON file, fracrecon.poses/v1
  std::vector<std::string> candidates;  // "F3=2": candidate pose 2 of F3 from --out's solve.json
  double sensitivity = segment::SegmentOptions{}.sensitivity;
  double surface_edge_voxels = surface::LabelSurfaceOptions{}.target_edge_voxels;
};

// Terminal progress: one line per new message (or per 10 % step), with the
// overall percentage and the elapsed time. On a terminal the line is
// rewritten in place. Reports may come from several TBB threads.
class TerminalProgress {
 public:
  TerminalProgress() : tty_(isatty(fileno(stderr)) != 0), start_(std::chrono::steady_clock::now()) {}

  void operator()(double fraction, std::string_view message) {
    std::lock_guard lock(mutex_);
    const int percent = static_cast<int>(std::floor(100.0 * std::clamp(fraction, 0.0, 1.0)));
    const bool new_message = !message.empty() && message != last_message_;
    if (!new_message && percent < last_percent_ + 10) return;
    if (!message.empty()) last_message_ = std::string(message);
    last_percent_ = percent;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::fprintf(stderr, tty_ ? "\r\033[K[%6.1f s] %3d%%  %s" : "[%6.1f s] %3d%%  %s\n", elapsed, percent,
                 last_message_.c_str());
    std::fflush(stderr);
  }

  void Finish() {
    if (tty_) std::fputc('\n', stderr);
  }

 private:
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  std::mutex mutex_;
  std::string last_message_;
  int last_percent_ = -100;
};

void PrintSummary(const io::ReconstructionResult& r, const pipeline::CaseState& state, const std::string& out) {
  std::printf("id    bone    status    volume_mm3  fracture_mm2  displ_mm  angle_deg  align_mm\n");
  for (const auto& f : r.fragments) {
    std::printf("%-5s %-7s %-9s %10.0f %13.0f %9.2f %10.1f %9.2f\n", f.id.c_str(),
                std::string(io::ToString(f.BoneOrTibia())).c_str(), std::string(io::ToString(f.status)).c_str(),
                f.volume_mm3, f.area_mm2.fracture, f.displacement_mm, f.angular_dislocation_deg,
                f.alignment_error_mm);
  }
  if (state.solution) {
    for (const auto& f : state.solution->fragments) {
      if (f.status != solve::FragmentStatus::kUnplaced) continue;
      std::printf("%s not placed: %s\n", f.id.c_str(), f.why_unplaced.c_str());
      if (const size_t n = f.candidate_transforms.size(); n > 0) {
        std::printf(
            "  %zu candidate poses kept (drawn in the report); to try one: "
            "--reuse-artifacts --candidate %s=N, N in 1..%zu\n",
            n, f.id.c_str(), n);
      }
    }
  }
  std::printf("fragments %lld, total fracture area %.0f mm2, global alignment error %.3f mm, %.1f s\n",
              static_cast<long long>(r.severity.fragment_count), r.severity.total_fracture_area_mm2,
              r.global_alignment_error_mm, r.timings_s.count("total") ? r.timings_s.at("total") : 0.0);
  std::printf("wrote %s/result.json and %s/report.html\n", out.c_str(), out.c_str());
}

// Reads a manual-poses file:
//   {"schema": "fracrecon.poses/v1",
//    "fragments": [{"id": "F3", "transform": [[4 x 4, fractured -> reduced]], "fixed": false}, ...]}
Result<std::map<std::string, pipeline::ReconstructOptions::InitialPose>> ReadInitialPoses(const std::string& path) {
  const auto fail = [&path](const std::string& what) {
    return Error{.code = ErrorCode::kFormat, .message = path + ": " + what};
  };
  std::ifstream in(path);
  if (!in) return Error{.code = ErrorCode::kNotFound, .message = path + ": cannot open the poses file"};
  const nlohmann::json doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return fail("not valid JSON");
  if (doc.value("schema", "") != "fracrecon.poses/v1") return fail("schema is not \"fracrecon.poses/v1\"");
  if (!doc.contains("fragments") || !doc["fragments"].is_array()) return fail("no \"fragments\" array");
  std::map<std::string, pipeline::ReconstructOptions::InitialPose> poses;
  for (const auto& f : doc["fragments"]) {
    const std::string id = f.is_object() ? f.value("id", "") : "";
    if (id.empty()) return fail("a fragment without an \"id\"");
    const auto& rows = f.contains("transform") ? f["transform"] : nlohmann::json();
    Eigen::Matrix4d m;
    bool shape_ok = rows.is_array() && rows.size() == 4;
    for (int r = 0; shape_ok && r < 4; ++r) {
      shape_ok = rows[r].is_array() && rows[r].size() == 4;
      for (int c = 0; shape_ok && c < 4; ++c) {
        shape_ok = rows[r][c].is_number();
        if (shape_ok) m(r, c) = rows[r][c].get<double>();
      }
    }
    if (!shape_ok) return fail(id + ": \"transform\" is not a 4 x 4 array of numbers");
    auto pose = RigidTransform::FromMatrix4(m);
    if (!pose.ok()) return fail(id + ": \"transform\" " + pose.error().message);
    if (!poses.emplace(id, pipeline::ReconstructOptions::InitialPose{.pose = *pose, .fix_pose = f.value("fixed", false)})
             .second) {
      return fail(id + " is given twice");
    }
  }
  return poses;
}

// --candidate ID=N, each: candidate pose N that the run already in `out_dir`
// kept for the ambiguous fragment ID, added to `poses` as its initial pose
// (tried before the search, not fixed). Read before the run overwrites
// solve.json. A fragment given a pose twice is refused.
Status AddCandidatePoses(const std::vector<std::string>& specs, const std::string& out_dir,
                         std::map<std::string, pipeline::ReconstructOptions::InitialPose>& poses) {
  for (const std::string& spec : specs) {
    const size_t eq = spec.find('=');
    const std::string id = spec.substr(0, eq);
    const char* end = spec.data() + spec.size();
    int number = 0;
    const bool parsed =
        eq != std::string::npos && !id.empty() &&
        std::from_chars(spec.data() + eq + 1, end, number) == std::from_chars_result{end, std::errc()};
    if (!parsed) {
      return Error{.code = ErrorCode::kInvalidArgument,
                   .message = "'" + spec + "' is not ID=N (a fragment id and a candidate number, e.g. F3=2)"};
    }
    FRACRECON_ASSIGN_OR_RETURN(const RigidTransform pose, pipeline::CandidatePose(out_dir, id, number));
    if (!poses.emplace(id, pipeline::ReconstructOptions::InitialPose{.pose = pose, .fix_pose = false})
             .second) {
      return Error{.code = ErrorCode::kInvalidArgument,
                   .message = id + " is given a pose twice (--initial-poses or --candidate)"};
    }
  }
  return {};
}

// Solve and analysis again on the segment and classify artifacts an earlier
// run left in `out_dir` (to try other solver settings without segmenting
// again). The series are still read: a missing or changed input fails here.
Result<io::ReconstructionResult> ReconstructFromArtifacts(const pipeline::ReconstructRequest& request,
                                                          const pipeline::ReconstructOptions& options,
                                                          const std::string& out_dir, const Progress& progress,
                                                          pipeline::CaseState& state) {
  FRACRECON_RETURN_IF_ERROR(pipeline::RunIngestStage(request, state, progress.Sub(0.0, 0.05)));
  for (auto* load : {&pipeline::LoadSegmentArtifacts, &pipeline::LoadClassifyArtifacts}) {
    if (auto s = (*load)(out_dir, state); !s.ok()) {
      return Error{.code = s.error().code,
                   .message = "--reuse-artifacts: " + s.error().message + " (run once without it first)"};
    }
  }
  FRACRECON_RETURN_IF_ERROR(pipeline::RunSolveStage(options, state, out_dir, progress.Sub(0.05, 0.95)));
  FRACRECON_RETURN_IF_ERROR(pipeline::RunAnalyzeStage(options, state, out_dir, progress.Sub(0.95, 1.0)));
  return *state.result;
}

int RunReconstruct(const ReconstructArgs& args) {
  pipeline::ReconstructRequest request{.fractured = args.fractured,
                                       .intact = args.intact,
                                       .fractured_series_uid = args.fractured_series,
                                       .intact_series_uid = args.intact_series};
  pipeline::ReconstructOptions options;
  options.segment.segment.sensitivity = args.sensitivity;
  options.segment.surface.target_edge_voxels = args.surface_edge_voxels;
  options.mirror_intact = !args.no_mirror;
  options.seed = args.seed;
  options.base_fragment = args.base;
  options.engine_version = std::string("fracrecon ") + FRACRECON_VERSION;
  if (!args.initial_poses.empty()) {
    auto poses = ReadInitialPoses(args.initial_poses);
    if (!poses.ok()) {
      std::cerr << "fracrecon reconstruct: --initial-poses " << poses.error().ToString() << "\n";
      return 2;
    }
    options.initial_poses = std::move(poses).value();
  }
  if (const Status s = AddCandidatePoses(args.candidates, args.out, options.initial_poses); !s.ok()) {
    std::cerr << "fracrecon reconstruct: --candidate " << s.error().ToString() << "\n";
    return 2;
  }
  if (args.no_curvature_acceleration) {
    // The paper's baseline: one curvature bin (uniform sampling) and every
    // template/fragment pair compared (no curvature gate).
    options.solve.curvature_bins = 1;
    options.solve.curvature_pair_tolerance_fraction = std::numeric_limits<double>::max();
  }
  TerminalProgress terminal;
  const Progress progress([&terminal](double f, std::string_view m) { terminal(f, m); });
  pipeline::CaseState state;
  auto result = args.reuse_artifacts ? ReconstructFromArtifacts(request, options, args.out, progress, state)
                                     : pipeline::Reconstruct(request, options, args.out, progress, &state);
  terminal.Finish();
  for (const auto& w : state.warnings) spdlog::warn("{}", w);
  if (!result.ok()) {
    std::cerr << "fracrecon reconstruct: " << result.error().ToString() << "\n";
    return 1;
  }
  PrintSummary(*result, state, args.out);
  return 0;
}

}  // namespace

void AddReconstructCommand(CLI::App& app, CommandContext& context) {
  auto args = std::make_shared<ReconstructArgs>();
  auto* cmd = app.add_subcommand("reconstruct", "reconstruct a fractured tibial plafond on the mirrored intact side");
  cmd->add_option("--fractured", args->fractured, "fractured-limb CT: DICOM directory or NIfTI file")->required();
  cmd->add_option("--intact", args->intact, "intact (contralateral) limb CT: DICOM directory or NIfTI file")
      ->required();
  cmd->add_option("--out", args->out, "result directory to write")->required();
  cmd->add_option("--fractured-series", args->fractured_series, "SeriesInstanceUID in the fractured directory");
  cmd->add_option("--intact-series", args->intact_series, "SeriesInstanceUID in the intact directory");
  cmd->add_option("--base", args->base, "id of the base fragment (default: the proximal tibial shaft piece, F1)");
  cmd->add_option("--seed", args->seed, "seed of the solver's random choices (same seed, same result)");
  cmd->add_flag("--no-mirror", args->no_mirror,
                "the intact scan already has the fractured side's shape (do not mirror it)");
  cmd->add_flag("--reuse-artifacts", args->reuse_artifacts,
                "reuse the segment and classify artifacts of an earlier run in --out; run solve and analysis only");
  cmd->add_option("--initial-poses", args->initial_poses,
                  "JSON file of manual poses per fragment (schema fracrecon.poses/v1: id, 4x4 transform fractured "
                  "-> reduced, fixed): tried before the search, or kept as is when fixed");
  cmd->add_option(
      "--candidate", args->candidates,
      "ID=N: candidate pose N (1-based, as solve.json and the report list them) that the run already "
      "in --out kept for the ambiguous fragment ID, tried as its initial pose; repeatable. With "
      "--reuse-artifacts only solve and analysis run again");
  cmd->add_flag("--no-curvature-acceleration", args->no_curvature_acceleration,
                "solver without the curvature-histogram biased sampling and pair gate (for timing comparisons)");
  cmd->add_option("--sensitivity", args->sensitivity, "segmentation: how readily uncertain voxels join bone, (0, 1]")
      ->check(CLI::Range(0.01, 1.0));
  // The template's density follows it (and with it the solver's work: the
  // spin-image sampling distance is 1.5 x the template's mean edge), which is
  // how bench/run --scaling sweeps solve time against template points.
  cmd->add_option("--surface-edge-voxels", args->surface_edge_voxels,
                  "surfaces (fragments and template): decimate to this mean edge length, in voxels (finer = more "
                  "template points; below ~0.7 the marching-cubes mesh is kept as it is)")
      ->check(CLI::Range(0.3, 5.0));
  cmd->callback([args, &context] { context.exit_code = RunReconstruct(*args); });
}

}  // namespace fracrecon::cli
