// The job's pipeline as data: an ordered list of named stages, each a function
// of the job's inputs and of earlier stages' artifacts. A stage without a
// function is one the engine does not have yet; the job manager fails it as
// UNIMPLEMENTED, naming the stage (never a fake result).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/core/progress.h"
#include "engine/pipeline/reconstruct.h"
#include "server/core/api_error.h"
#include "server/core/artifact_store.h"
#include "server/core/job.h"

namespace fracrecon::server {

// In-memory hand-over between the stages of one run of a job. Empty after a
// restart: a stage that needs an earlier stage's value rebuilds it from that
// stage's artifacts or inputs.
struct StageScratch {
  std::shared_ptr<pipeline::CaseState> state;
};

struct StageContext {
  const JobRecord& job;
  ArtifactStore& artifacts;
  std::filesystem::path result_dir;  // the job's result directory (ARCHITECTURE §4)
  const Progress& progress;
  StageScratch& scratch;
};

using StageFunction = std::function<ApiStatus(StageContext&)>;

struct StageDefinition {
  std::string name = {};
  StageFunction run;               // empty: not implemented
  std::string unavailable_reason = {};  // why `run` is empty
};

// ingest -> segment -> surface -> classify (partition + classification) ->
// solve -> analyze: the engine's pipeline stages (engine/pipeline/reconstruct.h),
// one job step each; see docs/decisions/0060-pipeline-stages-and-resume.md.
std::vector<StageDefinition> DefaultPipeline();

}  // namespace fracrecon::server
