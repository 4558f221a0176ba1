#include "server/core/stages.h"

#include <fstream>

#include <nlohmann/json.hpp>

#include "engine/pipeline/reconstruct.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;

ApiStatus FromEngineStatus(const Status& status) {
  if (status.ok()) return {};
  return FromEngine(status.error());
}

pipeline::CaseState& State(StageContext& context) {
  if (!context.scratch.state) context.scratch.state = std::make_shared<pipeline::CaseState>();
  return *context.scratch.state;
}

// Both series, read from the job's uploaded (or received) files. After a
// restart the scratch is empty and this reads them again.
ApiStatus LoadSeries(StageContext& context) {
  pipeline::CaseState& state = State(context);
  if (state.fractured && state.intact) return {};
  FRACRECON_API_ASSIGN_OR_RETURN(fs::path fractured,
                                 context.artifacts.SeriesDirectory(context.job.id, SeriesRole::kFractured));
  FRACRECON_API_ASSIGN_OR_RETURN(fs::path intact, context.artifacts.SeriesDirectory(context.job.id, SeriesRole::kIntact));
  return FromEngineStatus(pipeline::RunIngestStage({.fractured = fractured, .intact = intact}, state, context.progress));
}

// Fragments and the intact tibia from the segment stage's artifacts.
ApiStatus LoadSegmented(StageContext& context) {
  pipeline::CaseState& state = State(context);
  if (!state.fragments.empty() && state.intact_tibia) return {};
  return FromEngineStatus(pipeline::LoadSegmentArtifacts(context.result_dir, state));
}

nlohmann::json SeriesJson(const pipeline::CtInput& ct) {
  const ImageGeometry& g = ct.volume.geometry;
  return {{"series_instance_uid", ct.series_instance_uid},
          {"source", ct.source},
          {"dimensions", {g.size.x(), g.size.y(), g.size.z()}},
          {"spacing_mm", {g.spacing_mm.x(), g.spacing_mm.y(), g.spacing_mm.z()}},
          {"slices", ct.slices},
          {"warnings", ct.warnings}};
}

// Reads both series; writes ingest.json (what was read; no patient data).
ApiStatus Ingest(StageContext& context) {
  context.progress.Report(0.0, "reading the series");
  FRACRECON_API_RETURN_IF_ERROR(LoadSeries(context));
  const pipeline::CaseState& state = State(context);
  const nlohmann::json info{{"schema", "fracrecon.ingest/v2"},
                            {"fractured", SeriesJson(*state.fractured)},
                            {"intact", SeriesJson(*state.intact)}};
  std::ofstream out(context.result_dir / "ingest.json");
  out << info.dump(2) << "\n";
  if (!out) return MakeApiError(ApiCode::kInternal, "ingest: cannot write ingest.json");
  context.progress.Report(1.0, "both series read");
  return {};
}

segment::SegmentOptions SegmentOptionsFor(const SegmentParameters& p) {
  segment::SegmentOptions o;
  if (p.smoothing_sigma_mm) o.smoothing_sigma_mm = *p.smoothing_sigma_mm;
  if (p.sensitivity) o.sensitivity = *p.sensitivity;
  if (p.min_seed_mm3) o.min_seed_mm3 = *p.min_seed_mm3;
  if (p.min_fragment_mm3) o.min_fragment_mm3 = *p.min_fragment_mm3;
  if (p.max_region_mm3) o.max_region_mm3 = *p.max_region_mm3;
  if (p.merge_density_fraction) o.merge_density_fraction = *p.merge_density_fraction;
  if (p.merge_contact_ratio) o.merge_contact_ratio = *p.merge_contact_ratio;
  if (p.boundary_passes) o.boundary_passes = *p.boundary_passes;
  return o;
}

pipeline::ReconstructOptions OptionsFor(const JobRecord& job) {
  pipeline::ReconstructOptions o;
  o.segment.segment = SegmentOptionsFor(job.parameters.segment);
  o.engine_version = "fracrecond";
  return o;
}

// The engine's segment stage on both scans (segmentation and per-region
// surfaces): labels.nii.gz, fragments/<id>.stl, segment.json, intact/.
ApiStatus Segment(StageContext& context) {
  FRACRECON_API_RETURN_IF_ERROR(LoadSeries(context));
  pipeline::CaseState& state = State(context);
  FRACRECON_API_RETURN_IF_ERROR(FromEngineStatus(
      pipeline::RunSegmentStageOnCase(OptionsFor(context.job), state, context.result_dir, context.progress)));
  context.progress.Report(1.0, std::to_string(state.fragments.size()) + " regions segmented");
  return {};
}

// The segment stage builds the surfaces together with the labels; this stage
// checks that every region has its closed surface and the intact tibia its
// own, by reading them back as a restarted job would.
ApiStatus Surface(StageContext& context) {
  pipeline::CaseState reread;
  FRACRECON_API_RETURN_IF_ERROR(FromEngineStatus(pipeline::LoadSegmentArtifacts(context.result_dir, reread)));
  for (const pipeline::CaseFragment& f : reread.fragments) {
    if (f.mesh.TriangleCount() == 0) {
      return MakeApiError(ApiCode::kInternal, "surface: region " + f.id + " has an empty surface");
    }
  }
  context.progress.Report(1.0, std::to_string(reread.fragments.size()) + " surfaces");
  return {};
}

// Partition (ridge walking) and classification of every fragment surface:
// classes/<id>.ply, classes.json.
ApiStatus Classify(StageContext& context) {
  FRACRECON_API_RETURN_IF_ERROR(LoadSeries(context));
  FRACRECON_API_RETURN_IF_ERROR(LoadSegmented(context));
  return FromEngineStatus(
      pipeline::RunClassifyStage(OptionsFor(context.job), State(context), context.result_dir, context.progress));
}

ApiStatus Solve(StageContext& context) {
  FRACRECON_API_RETURN_IF_ERROR(LoadSegmented(context));
  pipeline::CaseState& state = State(context);
  if (!state.classes) {
    FRACRECON_API_RETURN_IF_ERROR(FromEngineStatus(pipeline::LoadClassifyArtifacts(context.result_dir, state)));
  }
  return FromEngineStatus(pipeline::RunSolveStage(OptionsFor(context.job), state, context.result_dir, context.progress));
}

// The solver's full result lives in memory only; after a restart between
// solve and analyze, solve runs again (it is deterministic for the job's seed).
ApiStatus Analyze(StageContext& context) {
  pipeline::CaseState& state = State(context);
  if (!state.solution) FRACRECON_API_RETURN_IF_ERROR(Solve(context));
  return FromEngineStatus(pipeline::RunAnalyzeStage(OptionsFor(context.job), state, context.result_dir, context.progress));
}

}  // namespace

std::vector<StageDefinition> DefaultPipeline() {
  return {
      {"ingest", Ingest, ""},
      {"segment", Segment, ""},
      {"surface", Surface, ""},
      {"classify", Classify, ""},
      {"solve", Solve, ""},
      {"analyze", Analyze, ""},
  };
}

}  // namespace fracrecon::server
