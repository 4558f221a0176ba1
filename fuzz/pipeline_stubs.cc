// The pipeline entry points the service core calls outside its stages
// (AdjustFragment), for fuzz_rest_request only: that target runs a no-op
// pipeline and is not linked with the engine's stages (ITK, VTK), so these
// answer "unavailable". Keep the signatures in step with
// engine/pipeline/reconstruct.h (the link fails otherwise).
#include "engine/pipeline/reconstruct.h"

namespace fracrecon::pipeline {
namespace {
Status Unavailable() {
  return MakeError(ErrorCode::kUnsupported, "the pipeline is not linked into the fuzz target");
}
}  // namespace

Status RunAnalyzeStage(const ReconstructOptions&, CaseState&, const std::filesystem::path&, const Progress&) {
  return Unavailable();
}
Status LoadSegmentArtifacts(const std::filesystem::path&, CaseState&) { return Unavailable(); }
Status LoadClassifyArtifacts(const std::filesystem::path&, CaseState&) { return Unavailable(); }
Status LoadSolveArtifacts(const std::filesystem::path&, const ReconstructOptions&, CaseState&) {
  return Unavailable();
}
Status LoadAnalyzeArtifacts(const std::filesystem::path&, CaseState&) { return Unavailable(); }
Result<RigidTransform> CandidatePose(const std::filesystem::path&, const std::string&, int) {
  return Unavailable().error();
}
Status RunAdjustStage(const ReconstructOptions&, const FragmentAdjustment&, CaseState&, const std::filesystem::path&,
                      const Progress&) {
  return Unavailable();
}

}  // namespace fracrecon::pipeline
