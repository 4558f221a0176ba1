#include "engine/pipeline/reconstruct.h"

#include <algorithm>
#include <chrono>
#include <fstream>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/analyze/result_directory.h"
#include "engine/io/mesh_io.h"
#include "engine/solve/mirror.h"

namespace fracrecon::pipeline {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using nlohmann::json;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

Status CreateDirectory(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, dir.string() + ": cannot create directory: " + ec.message());
  return {};
}

// Writes `doc` through a temporary file and a rename, so a reader (or a
// resumed job) never sees half a file.
Status WriteJson(const json& doc, const fs::path& path) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp);
    out << doc.dump(2) << "\n";
    if (!out) return MakeError(ErrorCode::kIo, tmp.string() + ": write failed");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return MakeError(ErrorCode::kIo, path.string() + ": rename failed: " + ec.message());
  return {};
}

Result<json> ReadJson(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, path.string() + ": not found");
  json doc = json::parse(in, nullptr, false);
  if (doc.is_discarded()) return MakeError(ErrorCode::kFormat, path.string() + ": not valid JSON");
  return doc;
}

json Matrix(const Eigen::Matrix4d& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

segment::Bone BoneFromName(std::string_view name) {
  for (segment::Bone b : {segment::Bone::kTibia, segment::Bone::kFibula, segment::Bone::kTalus}) {
    if (segment::BoneName(b) == name) return b;
  }
  return segment::Bone::kOther;
}

io::FragmentBone ToResultBone(segment::Bone bone) {
  switch (bone) {
    case segment::Bone::kTibia: return io::FragmentBone::kTibia;
    case segment::Bone::kFibula: return io::FragmentBone::kFibula;
    case segment::Bone::kTalus: return io::FragmentBone::kTalus;
    case segment::Bone::kOther: break;
  }
  return io::FragmentBone::kOther;
}

// The intact scan's tibia: its base region (the segmentation's proximal
// tibial piece), else its largest tibial region.
const RegionSurface* IntactTibia(const SegmentStageResult& intact) {
  const RegionSurface* best = nullptr;
  for (const RegionSurface& r : intact.regions) {
    if (r.region.bone != segment::Bone::kTibia) continue;
    if (r.region.base) return &r;
    if (best == nullptr || r.region.volume_mm3 > best->region.volume_mm3) best = &r;
  }
  return best;
}

// The intact scan's fibula: its largest fibular region (null when none).
const RegionSurface* IntactFibula(const SegmentStageResult& intact) {
  const RegionSurface* best = nullptr;
  for (const RegionSurface& r : intact.regions) {
    if (r.region.bone != segment::Bone::kFibula) continue;
    if (best == nullptr || r.region.volume_mm3 > best->region.volume_mm3) best = &r;
  }
  return best;
}

// The fractured scan's fibula: its largest fibular fragment (null when none).
const CaseFragment* FracturedFibula(const CaseState& state) {
  const CaseFragment* best = nullptr;
  for (const CaseFragment& f : state.fragments) {
    if (f.bone != segment::Bone::kFibula) continue;
    if (best == nullptr || f.volume_mm3 > best->volume_mm3) best = &f;
  }
  return best;
}

void AddTimings(CaseState& state, const std::vector<std::pair<std::string, double>>& timings,
                std::string_view prefix) {
  for (const auto& [name, s] : timings) state.timings_s[std::string(prefix) + name] += s;
}

// Index into state.fragments of the solver's base: the requested id, else
// the segmentation's base.
Result<int> BaseIndex(const ReconstructOptions& options, const CaseState& state) {
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    const CaseFragment& f = state.fragments[i];
    if (options.base_fragment.empty() ? f.base : f.id == options.base_fragment) {
      if (f.bone != segment::Bone::kTibia) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "base fragment " + f.id + " is the " + std::string(segment::BoneName(f.bone)) +
                             ", not a tibial fragment");
      }
      return static_cast<int>(i);
    }
  }
  if (!options.base_fragment.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "base fragment " + options.base_fragment + " is not among the segmented fragments");
  }
  return MakeError(ErrorCode::kNotFound, "the segmentation found no base (proximal tibial) fragment");
}

std::vector<uint8_t> OuterFacesOf(const CaseState& state, int index) {
  if (!state.classes || index >= static_cast<int>(state.classes->fragments.size())) return {};
  return state.classes->fragments[index].OuterFaces();
}

// The solver's input: the base (state.base_index) and every other tibial
// fragment, in segment order; fills state.solved_fragments.
solve::SolveInput SolveInputOf(const ReconstructOptions& options, CaseState& state) {
  solve::SolveInput input;
  input.intact = *state.intact_tibia;
  input.mirror_intact = options.mirror_intact;
  input.seed = options.seed;
  input.template_pose = options.template_pose;
  input.fix_template_pose = options.fix_template_pose;
  if (state.intact_fibula) {
    const CaseFragment* fibula = FracturedFibula(state);
    if (fibula != nullptr) {
      input.intact_fibula = *state.intact_fibula;
      input.fibula = fibula->mesh;
    }
  }
  const CaseFragment& base = state.fragments[state.base_index];
  input.base.id = base.id;
  input.base.mesh = base.mesh;
  input.base.outer_faces = OuterFacesOf(state, state.base_index);
  state.solved_fragments.clear();
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    const CaseFragment& f = state.fragments[i];
    // Fibula and talus are whole, unmoved bones: not pieces of the puzzle.
    if (static_cast<int>(i) == state.base_index || f.bone != segment::Bone::kTibia) continue;
    solve::FragmentInput& in = input.fragments.emplace_back();
    in.id = f.id;
    in.mesh = f.mesh;
    in.outer_faces = OuterFacesOf(state, static_cast<int>(i));
    if (auto pose = options.initial_poses.find(f.id); pose != options.initial_poses.end()) {
      in.initial_pose = pose->second.pose;
      in.fix_pose = pose->second.fix_pose;
    }
    state.solved_fragments.push_back(static_cast<int>(i));
  }
  return input;
}

json CandidateMatrices(const solve::FragmentSolveResult& f) {
  json out = json::array();
  for (const RigidTransform& t : f.candidate_transforms) out.push_back(Matrix(t.ToMatrix4()));
  return out;
}

json SolveFragmentJson(const solve::FragmentSolveResult& f) {
  return {{"id", f.id},
          {"status", std::string(solve::FragmentStatusName(f.status))},
          {"transform", Matrix(f.transform.ToMatrix4())},
          {"why_unplaced", f.why_unplaced},
          {"candidate_transforms", CandidateMatrices(f)},
          {"fixed", f.fixed},
          {"from_initial_pose", f.from_initial_pose},
          {"placement_rank", f.placement_rank},
          {"alignment_error_mm", f.alignment_error_mm},
          {"points",
           {{"outer_vertices", f.outer_vertices},
            {"sampled", f.sampled_points},
            {"descriptors", f.descriptor_points},
            {"matched", f.matched_points},
            {"unmatched", f.unmatched_points}}},
          {"search",
           {{"initial_correspondences", f.initial_correspondences},
            {"candidate_correspondences", f.candidate_correspondences},
            {"hypotheses", f.hypotheses},
            {"hypotheses_tested", f.hypotheses_tested},
            {"rejected_at_stage", f.rejected_at_stage},
            {"stage_errors_mm", f.stage_errors_mm}}},
          {"icp", {{"iterations", f.icp_iterations}, {"stop_reason", f.icp_stop_reason}}},
          {"validation",
           {{"rejected", f.rejected_by_validation},
            {"rejected_by_check",
             {{"overlap", f.rejected_by_check[0]},
              {"outside", f.rejected_by_check[1]},
              {"slide", f.rejected_by_check[2]}}},
            {"overlap_fraction", f.overlap_fraction},
            {"outside_fraction", f.outside_fraction},
            {"slide_mm", f.slide_mm},
            {"contact_fraction", f.contact_fraction},
            {"note", f.validation_note}}},
          {"assembly",
           {{"contact_fraction", f.assembly_contact_fraction}, {"connected_to_base", f.connected_to_base}}},
          {"timings_s",
           {{"matching", f.matching_seconds},
            {"filtering", f.filtering_seconds},
            {"hypotheses", f.hypotheses_seconds},
            {"testing", f.testing_seconds}}},
          {"seconds", f.seconds}};
}

Status WriteSolveJson(const solve::SolveResult& s, const fs::path& path) {
  const solve::TemplateSolveResult& t = s.template_result;
  json fragments = json::array();
  for (const auto& f : s.fragments) fragments.push_back(SolveFragmentJson(f));
  json timings = json::object();
  for (const auto& step : s.timings) timings[step.step] = step.seconds;
  const json doc = {
      {"schema", "fracrecon.solve/v1"},
      {"template",
       {{"gamma_mm", t.gamma_mm},
        {"points", {{"vertices", t.points}, {"samples", t.samples}, {"spin_images", t.spin_images}}},
        {"coarse_method", t.coarse_method}, {"passed_staged_test", t.passed_staged_test},
        {"residual_mean_mm", t.residual_mean_mm}, {"residual_rms_mm", t.residual_rms_mm},
        {"residual_inlier_fraction", t.residual_inlier_fraction},
        {"intact_to_fractured", Matrix(t.intact_to_fractured)}, {"mirror", Matrix(t.mirror)},
        {"mirrored_to_fractured", Matrix(t.mirrored_to_fractured.ToMatrix4())},
        {"residual_point_mean_mm", t.residual_point_mean_mm}, {"icp_iterations", t.icp_iterations},
        {"icp_stop_reason", t.icp_stop_reason},
        // The distal fit and the thresholds it set (decision 0012).
        {"distal_fit", t.distal_fit}, {"distal_points", t.distal_points}, {"distal_note", t.distal_note},
        {"distal_residual_mean_mm", t.distal_residual_mean_mm},
        {"whole_base_residual_mean_mm", t.whole_base_residual_mean_mm}, {"ambiguity_note", t.ambiguity_note},
        {"rotation_deg", t.rotation_deg}, {"candidates_beyond_prior", t.candidates_beyond_prior},
        {"prior_note", t.prior_note},
        // The fibula in the fit (decision 0054).
        {"fibula_fit", t.fibula_fit}, {"fibula_points", t.fibula_points},
        {"fibula_residual_mm", t.fibula_residual_mm}, {"fibula_shift_mm", t.fibula_shift_mm},
        {"fibula_note", t.fibula_note},
        {"stage_thresholds_mm", t.stage_thresholds_mm}, {"threshold_scale", t.threshold_scale}}},
      {"base", SolveFragmentJson(s.base)},
      {"fragments", fragments},
      {"global_alignment",
       {{"ran", s.global.ran}, {"iterations", s.global.iterations}, {"stop_reason", s.global.stop_reason},
        {"error_before_mm", s.global.error_before_mm}, {"error_mm", s.global.error_mm},
        {"penetrating_points_before", s.global.penetrating_points_before},
        {"penetrating_points_after", s.global.penetrating_points_after}}},
      {"global_alignment_error_mm", s.global_alignment_error_mm},
      {"timings_s", timings},
      {"total_s", s.total_seconds}};
  return WriteJson(doc, path);
}

io::SeriesInfo SeriesInfoOf(const CtInput& ct) {
  const ImageGeometry& g = ct.volume.geometry;
  io::SeriesInfo info;
  if (!ct.series_instance_uid.empty()) info.series_instance_uid = ct.series_instance_uid;
  info.dimensions = std::array<int64_t, 3>{g.size.x(), g.size.y(), g.size.z()};
  info.spacing_mm = g.spacing_mm;
  info.slices = ct.slices > 0 ? ct.slices : g.size.z();
  return info;
}


Result<Eigen::Matrix4d> MatrixFromJson(const json& rows, const std::string& what) {
  if (!rows.is_array() || rows.size() != 4) return MakeError(ErrorCode::kFormat, what + ": not a 4x4 matrix");
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!rows[r].is_array() || rows[r].size() != 4) return MakeError(ErrorCode::kFormat, what + ": not a 4x4 matrix");
    for (int c = 0; c < 4; ++c) {
      if (!rows[r][c].is_number()) return MakeError(ErrorCode::kFormat, what + ": a non-number entry");
      m(r, c) = rows[r][c].get<double>();
    }
  }
  return m;
}

Result<RigidTransform> RigidFromJson(const json& rows, const std::string& what) {
  FRACRECON_ASSIGN_OR_RETURN(Eigen::Matrix4d m, MatrixFromJson(rows, what));
  auto t = RigidTransform::FromMatrix4(m);
  if (!t.ok()) return MakeError(ErrorCode::kFormat, what + ": " + t.error().message);
  return std::move(t).value();
}

Result<solve::FragmentStatus> StatusFromName(const std::string& name, const std::string& what) {
  for (solve::FragmentStatus s :
       {solve::FragmentStatus::kBase, solve::FragmentStatus::kPlaced, solve::FragmentStatus::kUnplaced}) {
    if (solve::FragmentStatusName(s) == name) return s;
  }
  return MakeError(ErrorCode::kFormat, what + ": unknown status '" + name + "'");
}

// One fragment of solve.json back as the solver wrote it (the per-vertex
// distances are not stored; SolveGlobalOnly computes them again).
Result<solve::FragmentSolveResult> SolveFragmentFromJson(const json& j, const std::string& what) {
  if (!j.is_object()) return MakeError(ErrorCode::kFormat, what + ": not an object");
  solve::FragmentSolveResult f;
  f.id = j.value("id", "");
  FRACRECON_ASSIGN_OR_RETURN(f.status, StatusFromName(j.value("status", ""), what + " " + f.id));
  if (!j.contains("transform")) return MakeError(ErrorCode::kFormat, what + " " + f.id + ": no transform");
  FRACRECON_ASSIGN_OR_RETURN(f.transform, RigidFromJson(j["transform"], what + " " + f.id + " transform"));
  f.why_unplaced = j.value("why_unplaced", "");
  for (const json& c : j.value("candidate_transforms", json::array())) {
    FRACRECON_ASSIGN_OR_RETURN(RigidTransform t,
                               RigidFromJson(c, what + " " + f.id + " candidate_transforms"));
    f.candidate_transforms.push_back(t);
  }
  f.fixed = j.value("fixed", false);
  f.from_initial_pose = j.value("from_initial_pose", false);
  f.placement_rank = j.value("placement_rank", -1);
  f.alignment_error_mm = j.value("alignment_error_mm", 0.0);
  const json points = j.value("points", json::object());
  f.outer_vertices = points.value("outer_vertices", 0);
  f.sampled_points = points.value("sampled", 0);
  f.descriptor_points = points.value("descriptors", 0);
  f.matched_points = points.value("matched", 0);
  f.unmatched_points = points.value("unmatched", 0);
  const json search = j.value("search", json::object());
  f.initial_correspondences = search.value("initial_correspondences", 0);
  f.candidate_correspondences = search.value("candidate_correspondences", 0);
  f.hypotheses = search.value("hypotheses", 0);
  f.hypotheses_tested = search.value("hypotheses_tested", 0);
  f.rejected_at_stage = search.value("rejected_at_stage", std::array<int, 4>{0, 0, 0, 0});
  f.stage_errors_mm = search.value("stage_errors_mm", std::array<double, 3>{-1, -1, -1});
  const json icp = j.value("icp", json::object());
  f.icp_iterations = icp.value("iterations", 0);
  f.icp_stop_reason = icp.value("stop_reason", "");
  f.seconds = j.value("seconds", 0.0);
  return f;
}

int FragmentIndex(const CaseState& state, std::string_view id) {
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    if (state.fragments[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

Status RunIngestStage(const ReconstructRequest& request, CaseState& state, const Progress& progress) {
  const auto t0 = Clock::now();
  progress.Report(0.0, "reading the fractured series");
  auto fractured = LoadCt(request.fractured, {.series_instance_uid = request.fractured_series_uid});
  if (!fractured.ok()) {
    return MakeError(fractured.error().code, "fractured series: " + fractured.error().message);
  }
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("ingest"));
  progress.Report(0.5, "reading the intact series");
  auto intact = LoadCt(request.intact, {.series_instance_uid = request.intact_series_uid});
  if (!intact.ok()) return MakeError(intact.error().code, "intact series: " + intact.error().message);
  for (const auto& w : fractured->warnings) state.warnings.push_back("fractured series: " + w);
  for (const auto& w : intact->warnings) state.warnings.push_back("intact series: " + w);
  state.fractured = std::move(fractured).value();
  state.intact = std::move(intact).value();
  state.timings_s["ingest"] = SecondsSince(t0);
  progress.Report(1.0, "both series read");
  return {};
}

Status RunSegmentStageOnCase(const ReconstructOptions& options, CaseState& state, const fs::path& out_dir,
                             const Progress& progress) {
  if (!state.fractured || !state.intact) {
    return MakeError(ErrorCode::kInternal, "segment: the series were not read (run ingest first)");
  }
  FRACRECON_ASSIGN_OR_RETURN(SegmentStageResult fractured,
                             RunSegmentStage(state.fractured->volume, options.segment, progress.Sub(0.0, 0.65)));
  AddTimings(state, fractured.timings_s, "");
  for (const auto& w : fractured.segmentation.warnings) state.warnings.push_back("fractured segmentation: " + w);
  FRACRECON_RETURN_IF_ERROR(WriteSegmentStage(
      fractured, state.fractured->volume,
      {.path = "", .source = state.fractured->source, .series_instance_uid = state.fractured->series_instance_uid},
      out_dir));
  state.fragments.clear();
  for (RegionSurface& r : fractured.regions) {
    state.fragments.push_back({.id = r.id, .label = r.region.label, .bone = r.region.bone, .base = r.region.base,
                               .volume_mm3 = r.region.volume_mm3, .mesh = std::move(r.surface.mesh)});
  }
  const bool has_tibia = std::any_of(state.fragments.begin(), state.fragments.end(),
                                     [](const CaseFragment& f) { return f.bone == segment::Bone::kTibia; });
  if (!has_tibia) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "fractured series: the segmentation found no tibial bone (is this a CT of the ankle?)");
  }
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("segment"));

  FRACRECON_ASSIGN_OR_RETURN(SegmentStageResult intact,
                             RunSegmentStage(state.intact->volume, options.segment, progress.Sub(0.65, 0.98)));
  AddTimings(state, intact.timings_s, "intact_");
  const RegionSurface* tibia = IntactTibia(intact);
  if (tibia == nullptr) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "intact series: the segmentation found no tibia (is this the contralateral ankle?)");
  }
  FRACRECON_RETURN_IF_ERROR(CreateDirectory(out_dir / "intact"));
  FRACRECON_RETURN_IF_ERROR(io::WriteStl(tibia->surface.mesh, out_dir / "intact" / "tibia.stl"));
  // The intact fibula helps pin the template's roll (decision 0054).
  const RegionSurface* fibula = IntactFibula(intact);
  const fs::path fibula_path = out_dir / "intact" / "fibula.stl";
  std::error_code ignored;
  fs::remove(fibula_path, ignored);  // a resumed job must not keep a stale one
  if (fibula != nullptr) FRACRECON_RETURN_IF_ERROR(io::WriteStl(fibula->surface.mesh, fibula_path));
  json intact_doc = {{"schema", "fracrecon.intact/v1"},
                           {"series_instance_uid", state.intact->series_instance_uid},
                           {"tibia",
                            {{"label", tibia->region.label},
                             {"volume_mm3", tibia->region.volume_mm3},
                             {"mesh_volume_mm3", tibia->surface.volume_mm3},
                             {"area_mm2", tibia->surface.area_mm2},
                             {"closed", tibia->surface.closed},
                             {"surface", "intact/tibia.stl"}}},
                           {"regions", intact.regions.size()}};
  if (fibula != nullptr) {
    intact_doc["fibula"] = {{"label", fibula->region.label},
                            {"volume_mm3", fibula->region.volume_mm3},
                            {"mesh_volume_mm3", fibula->surface.volume_mm3},
                            {"surface", "intact/fibula.stl"}};
  }
  FRACRECON_RETURN_IF_ERROR(WriteJson(intact_doc, out_dir / "intact" / "segment.json"));
  state.intact_tibia = tibia->surface.mesh;
  // The later stages start from the meshes as persisted, not as computed: STL
  // stores float coordinates and is welded again on reading, so a job resumed
  // from these artifacts after a restart would otherwise see slightly
  // different surfaces than an uninterrupted run, and the solver's discrete
  // choices (samples, hypotheses) could differ. Reading them back makes both
  // paths see the same bytes and give the same result.
  FRACRECON_RETURN_IF_ERROR(LoadSegmentArtifacts(out_dir, state));
  progress.Report(1.0, std::to_string(state.fragments.size()) + " regions segmented");
  return {};
}

Status RunClassifyStage(const ReconstructOptions& options, CaseState& state, const fs::path& out_dir,
                        const Progress& progress) {
  if (!state.fractured || state.fragments.empty()) {
    return MakeError(ErrorCode::kInternal, "classify: no fragments (run segment first)");
  }
  const auto t0 = Clock::now();
  classify::ClassifyInput input;
  input.fractured_ct = &state.fractured->volume;
  for (const CaseFragment& f : state.fragments) input.fragments.push_back(&f.mesh);
  if (state.intact && state.intact_tibia) {
    input.intact_ct = &state.intact->volume;
    input.intact_surface = &*state.intact_tibia;
  }
  FRACRECON_ASSIGN_OR_RETURN(classify::ClassifyResult classes,
                             classify::ClassifyFragments(input, options.classify, progress.Sub(0.0, 0.9)));
  if (classes.fragments.size() != state.fragments.size()) {
    return MakeError(ErrorCode::kInternal, "classify: result count differs from the fragment count");
  }
  FRACRECON_RETURN_IF_ERROR(CreateDirectory(out_dir / "classes"));
  json fragments = json::array();
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    const CaseFragment& f = state.fragments[i];
    const classify::FragmentClasses& c = classes.fragments[i];
    std::vector<int> values;
    values.reserve(c.face_class.size());
    for (SurfaceClass k : c.face_class) values.push_back(static_cast<int>(k));
    FRACRECON_RETURN_IF_ERROR(io::WritePly(f.mesh, values, out_dir / "classes" / (f.id + ".ply")));
    const int patches = c.face_patch.empty() ? 0 : *std::max_element(c.face_patch.begin(), c.face_patch.end()) + 1;
    fragments.push_back({{"id", f.id},
                         {"patches", patches},
                         {"area_mm2",
                          {{"periosteal", c.periosteal_mm2}, {"fracture", c.fracture_mm2},
                           {"articular", c.articular_mm2}, {"total", c.total_mm2}}},
                         {"classes", "classes/" + f.id + ".ply"}});
  }
  FRACRECON_RETURN_IF_ERROR(
      WriteJson({{"schema", "fracrecon.classes/v1"}, {"fragments", fragments}}, out_dir / "classes.json"));
  AddTimings(state, classes.timings_s, "");
  const double seconds = SecondsSince(t0);
  if (state.timings_s.count("classify") == 0) state.timings_s["classify"] = seconds;
  state.classes = std::move(classes);
  progress.Report(1.0, "surfaces classified");
  return {};
}

Status RunSolveStage(const ReconstructOptions& options, CaseState& state, const fs::path& out_dir,
                     const Progress& progress) {
  if (!state.intact_tibia || state.fragments.empty()) {
    return MakeError(ErrorCode::kInternal, "solve: no fragments or no intact tibia (run segment first)");
  }
  const auto t0 = Clock::now();
  FRACRECON_ASSIGN_OR_RETURN(state.base_index, BaseIndex(options, state));
  const solve::SolveInput input = SolveInputOf(options, state);
  for (const auto& [id, pose] : options.initial_poses) {
    const bool known = std::any_of(input.fragments.begin(), input.fragments.end(),
                                   [&id](const solve::FragmentInput& f) { return f.id == id; });
    if (!known) {
      return MakeError(ErrorCode::kNotFound, "solve: an initial pose is given for " + id +
                                                 ", which is not a tibial fragment of this case other than the base");
    }
  }
  FRACRECON_ASSIGN_OR_RETURN(solve::SolveResult solution,
                             solve::Solve(input, options.solve, progress.Sub(0.0, 0.95)));
  FRACRECON_RETURN_IF_ERROR(io::WriteStl(solution.template_result.mesh, out_dir / "template.stl"));
  FRACRECON_RETURN_IF_ERROR(WriteSolveJson(solution, out_dir / "solve.json"));
  state.solution = std::move(solution);
  state.timings_s["solve"] = SecondsSince(t0);
  progress.Report(1.0, "fragments placed");
  return {};
}

Status RunAnalyzeStage(const ReconstructOptions& options, CaseState& state, const fs::path& out_dir,
                       const Progress& progress) {
  if (!state.solution) return MakeError(ErrorCode::kInternal, "analyze: nothing solved (run solve first)");
  const auto t0 = Clock::now();
  const solve::SolveResult& solution = *state.solution;
  analyze::AnalyzeInput input;
  input.solve = &solution;
  input.engine_version = options.engine_version;
  if (state.fractured && state.intact) {
    input.inputs = io::ResultInputs{.fractured = SeriesInfoOf(*state.fractured), .intact = SeriesInfoOf(*state.intact)};
  } else if (state.result_inputs) {
    input.inputs = *state.result_inputs;
  }
  std::vector<const solve::FragmentSolveResult*> solved(state.fragments.size(), nullptr);
  solved[state.base_index] = &solution.base;
  for (size_t k = 0; k < state.solved_fragments.size(); ++k) solved[state.solved_fragments[k]] = &solution.fragments[k];
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    const CaseFragment& f = state.fragments[i];
    analyze::AnalyzeFragment a;
    a.id = f.id;
    a.label = f.label;
    a.bone = ToResultBone(f.bone);
    a.mesh = &f.mesh;
    if (state.classes) a.face_class = state.classes->fragments[i].face_class;
    a.solve = solved[i];
    input.fragments.push_back(std::move(a));
  }
  input.timings_s = state.timings_s;
  FRACRECON_ASSIGN_OR_RETURN(io::ReconstructionResult result, analyze::Analyze(input, options.analyze));

  FRACRECON_RETURN_IF_ERROR(analyze::WriteResultDirectory(
      input, result, out_dir, {.title = "fracrecon reconstruction", .extra_warnings = state.warnings}));
  state.timings_s["analyze"] = SecondsSince(t0);
  state.result = std::move(result);
  progress.Report(1.0, "analysis written");
  return {};
}

Status LoadSegmentArtifacts(const fs::path& out_dir, CaseState& state) {
  FRACRECON_ASSIGN_OR_RETURN(json doc, ReadJson(out_dir / "segment.json"));
  if (!doc.contains("fragments") || !doc["fragments"].is_array()) {
    return MakeError(ErrorCode::kFormat, (out_dir / "segment.json").string() + ": no fragments array");
  }
  std::vector<CaseFragment> fragments;
  for (const json& r : doc["fragments"]) {
    CaseFragment f;
    f.id = r.value("id", "");
    f.label = r.value("label", 0);
    f.bone = BoneFromName(r.value("bone", "other"));
    f.base = r.value("base", false);
    f.volume_mm3 = r.value("volume_mm3", 0.0);
    FRACRECON_ASSIGN_OR_RETURN(f.mesh, io::ReadStl(out_dir / "fragments" / (f.id + ".stl")));
    fragments.push_back(std::move(f));
  }
  FRACRECON_ASSIGN_OR_RETURN(Mesh tibia, io::ReadStl(out_dir / "intact" / "tibia.stl"));
  state.fragments = std::move(fragments);
  state.intact_tibia = std::move(tibia);
  state.intact_fibula.reset();
  if (fs::is_regular_file(out_dir / "intact" / "fibula.stl")) {
    FRACRECON_ASSIGN_OR_RETURN(Mesh fibula, io::ReadStl(out_dir / "intact" / "fibula.stl"));
    state.intact_fibula = std::move(fibula);
  }
  return {};
}

Status LoadClassifyArtifacts(const fs::path& out_dir, CaseState& state) {
  classify::ClassifyResult classes;
  for (const CaseFragment& f : state.fragments) {
    FRACRECON_ASSIGN_OR_RETURN(io::PlyData ply, io::ReadPly(out_dir / "classes" / (f.id + ".ply")));
    if (ply.face_values.size() != static_cast<size_t>(f.mesh.triangles.rows())) {
      return MakeError(ErrorCode::kInconsistent, (out_dir / "classes" / (f.id + ".ply")).string() +
                                                     ": face count differs from fragments/" + f.id + ".stl");
    }
    classify::FragmentClasses c;
    for (size_t t = 0; t < ply.face_values.size(); ++t) {
      const int v = ply.face_values[t];
      if (v < 0 || v >= kSurfaceClassCount) {
        return MakeError(ErrorCode::kFormat, (out_dir / "classes" / (f.id + ".ply")).string() + ": face " +
                                                 std::to_string(t) + " has class " + std::to_string(v));
      }
      c.face_class.push_back(static_cast<SurfaceClass>(v));
    }
    classify::SumClassAreas(f.mesh, c);
    classes.fragments.push_back(std::move(c));
  }
  state.classes = std::move(classes);
  return {};
}

Status LoadSolveArtifacts(const fs::path& dir, const ReconstructOptions& options, CaseState& state) {
  if (state.fragments.empty() || !state.intact_tibia) {
    return MakeError(ErrorCode::kInternal, "solve artifacts: no fragments (LoadSegmentArtifacts first)");
  }
  const std::string where = (dir / "solve.json").string();
  FRACRECON_ASSIGN_OR_RETURN(json doc, ReadJson(dir / "solve.json"));
  if (doc.value("schema", "") != "fracrecon.solve/v1" || !doc.contains("template") || !doc.contains("base") ||
      !doc.contains("fragments") || !doc["fragments"].is_array()) {
    return MakeError(ErrorCode::kFormat, where + ": not a fracrecon.solve/v1 document");
  }
  solve::SolveResult s;
  const json& t = doc["template"];
  solve::TemplateSolveResult& tr = s.template_result;
  FRACRECON_ASSIGN_OR_RETURN(tr.intact_to_fractured,
                             MatrixFromJson(t.value("intact_to_fractured", json()), where + ": intact_to_fractured"));
  if (t.contains("mirror")) {
    FRACRECON_ASSIGN_OR_RETURN(tr.mirror, MatrixFromJson(t["mirror"], where + ": mirror"));
  } else if (options.mirror_intact) {
    // Written before the mirror was recorded: the solver's default plane.
    tr.mirror = solve::MirrorMatrix(solve::SagittalPlaneThroughCentroid(*state.intact_tibia));
  }
  if (t.contains("mirrored_to_fractured")) {
    FRACRECON_ASSIGN_OR_RETURN(tr.mirrored_to_fractured,
                               RigidFromJson(t["mirrored_to_fractured"], where + ": mirrored_to_fractured"));
  } else {
    const Eigen::Matrix4d m = tr.intact_to_fractured * tr.mirror.inverse();
    FRACRECON_ASSIGN_OR_RETURN(tr.mirrored_to_fractured, RigidFromJson(Matrix(m), where + ": intact_to_fractured"));
  }
  tr.gamma_mm = t.value("gamma_mm", 0.0);
  tr.coarse_method = t.value("coarse_method", "");
  tr.passed_staged_test = t.value("passed_staged_test", false);
  tr.residual_mean_mm = t.value("residual_mean_mm", 0.0);
  tr.residual_rms_mm = t.value("residual_rms_mm", 0.0);
  tr.residual_inlier_fraction = t.value("residual_inlier_fraction", 0.0);
  tr.residual_point_mean_mm = t.value("residual_point_mean_mm", 0.0);
  tr.icp_iterations = t.value("icp_iterations", 0);
  tr.icp_stop_reason = t.value("icp_stop_reason", "");
  // Absent before decision 0012 (older result directories): the defaults.
  tr.distal_fit = t.value("distal_fit", false);
  tr.distal_points = t.value("distal_points", 0);
  tr.distal_note = t.value("distal_note", "");
  tr.distal_residual_mean_mm = t.value("distal_residual_mean_mm", 0.0);
  tr.whole_base_residual_mean_mm = t.value("whole_base_residual_mean_mm", 0.0);
  tr.ambiguity_note = t.value("ambiguity_note", "");
  tr.rotation_deg = t.value("rotation_deg", 0.0);
  tr.candidates_beyond_prior = t.value("candidates_beyond_prior", 0);
  tr.prior_note = t.value("prior_note", "");
  tr.threshold_scale = t.value("threshold_scale", 1.0);
  if (t.contains("stage_thresholds_mm") && t["stage_thresholds_mm"].is_array() &&
      t["stage_thresholds_mm"].size() == 3) {
    for (size_t i = 0; i < 3; ++i) tr.stage_thresholds_mm[i] = t["stage_thresholds_mm"][i].is_number()
                                                                     ? t["stage_thresholds_mm"][i].get<double>()
                                                                     : 0.0;
  }
  FRACRECON_ASSIGN_OR_RETURN(tr.mesh, io::ReadStl(dir / "template.stl"));

  FRACRECON_ASSIGN_OR_RETURN(s.base, SolveFragmentFromJson(doc["base"], where + ": base"));
  const int base_index = FragmentIndex(state, s.base.id);
  if (base_index < 0) {
    return MakeError(ErrorCode::kInconsistent, where + ": base " + s.base.id + " is not among the segmented fragments");
  }
  std::vector<int> solved;
  for (const json& j : doc["fragments"]) {
    FRACRECON_ASSIGN_OR_RETURN(solve::FragmentSolveResult f, SolveFragmentFromJson(j, where + ": fragment"));
    const int index = FragmentIndex(state, f.id);
    if (index < 0 || index == base_index) {
      return MakeError(ErrorCode::kInconsistent, where + ": fragment " + f.id + " is not a segmented non-base fragment");
    }
    solved.push_back(index);
    s.fragments.push_back(std::move(f));
  }
  // The solver's fragments are the non-base tibial ones in segment order.
  std::vector<int> expected;
  for (size_t i = 0; i < state.fragments.size(); ++i) {
    if (static_cast<int>(i) != base_index && state.fragments[i].bone == segment::Bone::kTibia) {
      expected.push_back(static_cast<int>(i));
    }
  }
  if (solved != expected) {
    return MakeError(ErrorCode::kInconsistent, where + ": its fragments differ from the segmentation's tibial fragments");
  }
  for (size_t k = 0; k < s.fragments.size(); ++k) {
    if (s.fragments[k].placement_rank >= 0) s.placement_order.push_back(static_cast<int>(k));
  }
  std::sort(s.placement_order.begin(), s.placement_order.end(),
            [&](int a, int b) { return s.fragments[a].placement_rank < s.fragments[b].placement_rank; });
  const json global = doc.value("global_alignment", json::object());
  s.global.ran = global.value("ran", false);
  s.global.iterations = global.value("iterations", 0);
  s.global.stop_reason = global.value("stop_reason", "");
  s.global.error_before_mm = global.value("error_before_mm", 0.0);
  s.global.error_mm = global.value("error_mm", 0.0);
  s.global.penetrating_points_before = global.value("penetrating_points_before", 0);
  s.global.penetrating_points_after = global.value("penetrating_points_after", 0);
  s.global_alignment_error_mm = doc.value("global_alignment_error_mm", 0.0);
  s.total_seconds = doc.value("total_s", 0.0);
  state.base_index = base_index;
  state.solved_fragments = std::move(solved);
  state.solution = std::move(s);
  return {};
}

Result<RigidTransform> CandidatePose(const fs::path& dir, const std::string& fragment_id, int number) {
  const std::string where = (dir / "solve.json").string();
  FRACRECON_ASSIGN_OR_RETURN(json doc, ReadJson(dir / "solve.json"));
  if (doc.value("schema", "") != "fracrecon.solve/v1" || !doc.contains("fragments") ||
      !doc["fragments"].is_array()) {
    return MakeError(ErrorCode::kFormat, where + ": not a fracrecon.solve/v1 document");
  }
  for (const json& j : doc["fragments"]) {
    if (!j.is_object() || j.value("id", "") != fragment_id) continue;
    FRACRECON_ASSIGN_OR_RETURN(const solve::FragmentSolveResult f,
                               SolveFragmentFromJson(j, where + ": fragment"));
    const auto& candidates = f.candidate_transforms;
    if (number < 1 || number > static_cast<int>(candidates.size())) {
      return MakeError(ErrorCode::kInvalidArgument,
                       where + ": " + fragment_id + " kept " + std::to_string(candidates.size()) +
                           " candidate pose(s)" +
                           (candidates.empty() ? " (only a fragment refused as ambiguous keeps any)"
                                               : "; candidate " + std::to_string(number) + " asked, 1.." +
                                                     std::to_string(candidates.size()) + " expected"));
    }
    return candidates[static_cast<size_t>(number - 1)];
  }
  return MakeError(ErrorCode::kNotFound, where + ": no fragment " + fragment_id);
}

Status LoadAnalyzeArtifacts(const fs::path& dir, CaseState& state) {
  FRACRECON_ASSIGN_OR_RETURN(io::ReconstructionResult previous,
                             io::ReadResult(dir / "result.json", {.check_files = false}));
  state.result_inputs = previous.inputs;
  for (const auto& [stage, seconds] : previous.timings_s) {
    // analyze, adjust and total belong to the revision that is made next.
    if (stage != "total" && stage != "analyze" && stage != "adjust") state.timings_s[stage] = seconds;
  }
  return {};
}

Status RunAdjustStage(const ReconstructOptions& options, const FragmentAdjustment& adjustment, CaseState& state,
                      const fs::path& out_dir, const Progress& progress) {
  if (!state.solution || state.base_index < 0 || !state.intact_tibia) {
    return MakeError(ErrorCode::kInternal, "adjust: no solve state (LoadSolveArtifacts first)");
  }
  const auto t0 = Clock::now();
  const int index = FragmentIndex(state, adjustment.fragment_id);
  if (index < 0) {
    std::string ids;
    for (const CaseFragment& f : state.fragments) ids += (ids.empty() ? "" : ", ") + f.id;
    return MakeError(ErrorCode::kNotFound,
                     "fragment " + adjustment.fragment_id + " is not among the segmented fragments (" + ids + ")");
  }
  if (index == state.base_index) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "fragment " + adjustment.fragment_id +
                         " is the base fragment: the others are placed relative to it, so it has no pose to adjust");
  }
  const CaseFragment& fragment = state.fragments[index];
  if (fragment.bone != segment::Bone::kTibia) {
    return MakeError(ErrorCode::kInvalidArgument, "fragment " + fragment.id + " is the " +
                                                      std::string(segment::BoneName(fragment.bone)) +
                                                      ", not a tibial fragment: only tibial fragments are placed");
  }
  const std::vector<int> solved_before = state.solved_fragments;
  solve::SolveInput input = SolveInputOf(options, state);
  if (state.solved_fragments != solved_before || input.fragments.size() != state.solution->fragments.size()) {
    return MakeError(ErrorCode::kInconsistent, "adjust: the solve state does not match the fragments");
  }
  solve::SolveResult previous = *state.solution;
  size_t k = 0;
  int next_rank = 0;
  for (size_t j = 0; j < previous.fragments.size(); ++j) {
    solve::FragmentSolveResult& r = previous.fragments[j];
    next_rank = std::max(next_rank, r.placement_rank + 1);
    if (state.solved_fragments[j] == index) k = j;
    // A pose a user fixed earlier stays where it was put.
    if (r.fixed && r.status == solve::FragmentStatus::kPlaced) {
      input.fragments[j].initial_pose = r.transform;
      input.fragments[j].fix_pose = true;
    }
  }
  solve::FragmentSolveResult& adjusted = previous.fragments[k];
  if (adjusted.status != solve::FragmentStatus::kPlaced) {
    adjusted.status = solve::FragmentStatus::kPlaced;
    adjusted.why_unplaced.clear();
    adjusted.placement_rank = next_rank;
    previous.placement_order.push_back(static_cast<int>(k));
  }
  adjusted.transform = adjustment.pose;
  adjusted.fixed = adjustment.fix_pose;
  input.fragments[k].initial_pose = adjustment.pose;
  input.fragments[k].fix_pose = adjustment.fix_pose;
  progress.Report(0.0, "re-solving from global alignment with " + fragment.id + " at the given pose");
  FRACRECON_ASSIGN_OR_RETURN(solve::SolveResult solution,
                             solve::SolveGlobalOnly(input, previous, options.solve, progress.Sub(0.0, 0.95)));
  if (solution.fragments[k].status != solve::FragmentStatus::kPlaced) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "fragment " + fragment.id + " cannot be placed: " + solution.fragments[k].why_unplaced);
  }
  FRACRECON_RETURN_IF_ERROR(CreateDirectory(out_dir));
  FRACRECON_RETURN_IF_ERROR(io::WriteStl(solution.template_result.mesh, out_dir / "template.stl"));
  FRACRECON_RETURN_IF_ERROR(WriteSolveJson(solution, out_dir / "solve.json"));
  state.solution = std::move(solution);
  state.result.reset();
  state.timings_s["adjust"] = SecondsSince(t0);
  progress.Report(1.0, fragment.id + " adjusted");
  return {};
}

Result<io::ReconstructionResult> Reconstruct(const ReconstructRequest& request, const ReconstructOptions& options,
                                             const fs::path& out_dir, const Progress& progress,
                                             CaseState* state_out) {
  FRACRECON_RETURN_IF_ERROR(CreateDirectory(out_dir));
  CaseState local;
  CaseState& state = state_out != nullptr ? *state_out : local;
  // Stage weights: rough shares of the wall time on a clinical case.
  FRACRECON_RETURN_IF_ERROR(RunIngestStage(request, state, progress.Sub(0.0, 0.05)));
  FRACRECON_RETURN_IF_ERROR(RunSegmentStageOnCase(options, state, out_dir, progress.Sub(0.05, 0.5)));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("reconstruct"));
  FRACRECON_RETURN_IF_ERROR(RunClassifyStage(options, state, out_dir, progress.Sub(0.5, 0.6)));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("reconstruct"));
  FRACRECON_RETURN_IF_ERROR(RunSolveStage(options, state, out_dir, progress.Sub(0.6, 0.95)));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("reconstruct"));
  FRACRECON_RETURN_IF_ERROR(RunAnalyzeStage(options, state, out_dir, progress.Sub(0.95, 1.0)));
  return *state.result;
}

}  // namespace fracrecon::pipeline
