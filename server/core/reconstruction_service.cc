#include "server/core/reconstruction_service.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/core/rigid_transform.h"
#include "engine/io/dicom_series.h"
#include "engine/pipeline/reconstruct.h"
#include "server/core/sha256.h"
#include "server/core/status_table.h"

namespace fracrecon::server {
namespace {

ApiStatus ValidateRequestId(const std::string& id) {
  if (id.size() > 128) return MakeApiError(ApiCode::kInvalidArgument, "request_id: at most 128 characters");
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-' || c == ':';
    if (!ok) return MakeApiError(ApiCode::kInvalidArgument, "request_id: only [A-Za-z0-9._:-] are allowed");
  }
  return {};
}


namespace fs = std::filesystem;

// Result revisions (docs/decisions/0026): the top of the result directory is
// always the latest revision; revision.json there names it (absent = 1, the
// pipeline's own result). Once a job has been adjusted, every revision n is
// also kept whole under revisions/<n>/.
constexpr char kRevisionFile[] = "revision.json";
constexpr char kRevisionsDir[] = "revisions";

ApiResult<int> LatestRevision(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir / kRevisionFile, ec)) return 1;
  std::ifstream in(dir / kRevisionFile);
  const nlohmann::json doc = nlohmann::json::parse(in, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("revision") || !doc["revision"].is_number_integer() ||
      doc["revision"].get<int>() < 1) {
    return MakeApiError(ApiCode::kDataLoss, "revision.json of the result directory is corrupted");
  }
  return doc["revision"].get<int>();
}

// Through a temporary file and a rename: a reader sees the old or the new file.
ApiStatus WriteFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp-adjust";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) return MakeApiError(ApiCode::kInternal, "adjust: cannot write " + path.filename().string());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return MakeApiError(ApiCode::kInternal, "adjust: cannot replace " + path.filename().string());
  return {};
}

// Copies `from` (a file or a directory tree) to `to`, replacing what is there.
ApiStatus CopyInto(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_directories(to.parent_path(), ec);
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
  if (ec) {
    return MakeApiError(ApiCode::kInternal, "adjust: cannot copy " + from.filename().string() + ": " + ec.message());
  }
  return {};
}

// The files that make up one revision (the rest of the result directory,
// labels, segmentation and classes, is shared by all revisions).
constexpr std::array<const char*, 6> kRevisionEntries = {"result.json",  "report.html", "solve.json",
                                                          "template.stl", "fragments",   "reduced"};

// Keeps revision 1 (the pipeline's result) under revisions/1/ before the
// first adjustment replaces the top of the result directory.
ApiStatus ArchiveFirstRevision(const fs::path& dir) {
  const fs::path target = dir / kRevisionsDir / "1";
  std::error_code ec;
  if (fs::exists(target / "result.json", ec)) return {};
  const fs::path staging = dir / kRevisionsDir / "1-staging";
  fs::remove_all(staging, ec);
  for (const char* entry : kRevisionEntries) {
    if (fs::exists(dir / entry, ec)) FRACRECON_API_RETURN_IF_ERROR(CopyInto(dir / entry, staging / entry));
  }
  fs::remove_all(target, ec);
  fs::rename(staging, target, ec);
  if (ec) return MakeApiError(ApiCode::kInternal, "adjust: cannot keep revision 1: " + ec.message());
  return {};
}

// Every file of a finished revision directory over the top of the result
// directory, one rename per file.
ApiStatus Publish(const fs::path& revision_dir, const fs::path& dir) {
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(revision_dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const fs::path rel = fs::relative(it->path(), revision_dir, ec);
    if (ec) break;
    if (rel == "adjust.json") continue;
    fs::create_directories((dir / rel).parent_path(), ec);
    const fs::path tmp = (dir / rel).string() + ".tmp-adjust";
    fs::copy_file(it->path(), tmp, fs::copy_options::overwrite_existing, ec);
    if (!ec) fs::rename(tmp, dir / rel, ec);
    if (ec) return MakeApiError(ApiCode::kInternal, "adjust: cannot publish " + rel.string() + ": " + ec.message());
  }
  if (ec) return MakeApiError(ApiCode::kInternal, "adjust: cannot read the new revision: " + ec.message());
  return {};
}

bool IsFragmentId(const std::string& id) {
  if (id.size() < 2 || id.size() > 12 || id[0] != 'F') return false;
  return std::all_of(id.begin() + 1, id.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// The pose the input gives, or nullopt when it names a candidate pose
// (read once the revision it comes from is known).
ApiResult<std::optional<RigidTransform>> ValidateAdjustment(const AdjustFragmentInput& input) {
  if (input.fragment_id.empty()) return MakeApiError(ApiCode::kInvalidArgument, "fragment_id: required (e.g. F2)");
  if (!IsFragmentId(input.fragment_id)) {
    return MakeApiError(ApiCode::kInvalidArgument, "fragment_id: '" + input.fragment_id.substr(0, 32) +
                                                       "' is not a fragment id (F1, F2, ... as in result.json)");
  }
  if (input.candidate < 0) {
    return MakeApiError(ApiCode::kInvalidArgument, "candidate: " + std::to_string(input.candidate) +
                                                       " is not a candidate number (1, 2, ...)");
  }
  if (input.candidate > 0) {
    if (!input.transform.empty()) {
      return MakeApiError(ApiCode::kInvalidArgument, "give either transform or candidate, not both");
    }
    return std::optional<RigidTransform>();
  }
  if (input.transform.size() != 16) {
    return MakeApiError(ApiCode::kInvalidArgument,
                        "transform: a row-major 4x4 rigid matrix of 16 values is needed, got " +
                            std::to_string(input.transform.size()) + " values (or give candidate: N)");
  }
  Eigen::Matrix4d m;
  for (int k = 0; k < 16; ++k) {
    if (!std::isfinite(input.transform[static_cast<size_t>(k)])) {
      return MakeApiError(ApiCode::kInvalidArgument, "transform: value " + std::to_string(k) + " is not finite");
    }
    m(k / 4, k % 4) = input.transform[static_cast<size_t>(k)];
  }
  auto pose = RigidTransform::FromMatrix4(m, 1e-6);
  if (!pose.ok()) return MakeApiError(ApiCode::kInvalidArgument, "transform: " + pose.error().message);
  return std::optional<RigidTransform>(std::move(pose).value());
}

// Engine messages name server paths; the caller sees them relative to the job.
ApiError WithoutPaths(ApiError error, const fs::path& dir) {
  const std::string prefix = dir.string() + "/";
  for (size_t at = error.message.find(prefix); at != std::string::npos; at = error.message.find(prefix)) {
    error.message.erase(at, prefix.size());
  }
  return error;
}

}  // namespace

std::string NewJobId() {
  std::random_device device;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id = "j-";
  for (int i = 0; i < 24; ++i) id.push_back(kHex[device() & 0xF]);
  return id;
}

ReconstructionService::ReconstructionService(JobStore& store, ArtifactStore& artifacts, JobManager& manager,
                                             Metrics& metrics, AuditLog* audit, ReceivedSeriesStore* received)
    : store_(store),
      artifacts_(artifacts),
      manager_(manager),
      metrics_(metrics),
      audit_(audit),
      received_(received) {
  metrics_.Describe("fracrecon_jobs", "gauge", "jobs by state");
  metrics_.Describe("fracrecon_jobs_created_total", "counter", "jobs created");
  metrics_.Describe("fracrecon_upload_bytes_total", "counter", "upload bytes received");
  metrics_.Describe("fracrecon_upload_files_total", "counter", "upload files verified and stored");
  metrics_.Describe("fracrecon_upload_rejected_total", "counter", "upload files refused (checksum, limits)");
  metrics_.Describe("fracrecon_api_errors_total", "counter", "API errors by canonical code");
  metrics_.Describe("fracrecon_stage_seconds_total", "counter", "wall seconds spent per stage");
  metrics_.Describe("fracrecon_stage_runs_total", "counter", "stage runs");
  metrics_.Describe("fracrecon_stage_failures_total", "counter", "stage failures by code");
}

void ReconstructionService::CountError(ApiCode code, std::string_view api) {
  metrics_.Add("fracrecon_api_errors_total", 1,
               "code=\"" + std::string(ApiCodeName(code)) + "\",api=\"" + std::string(api) + "\"");
}

void ReconstructionService::Audit(const Caller& caller, std::string_view action, std::string_view job_id,
                                  const ApiStatus& status, std::string_view detail) {
  if (audit_ != nullptr) {
    audit_->Record(caller, action, job_id, status.ok() ? ApiCode::kOk : status.error().code, detail);
  }
}

void ReconstructionService::AuditRefused(const Caller& caller, std::string_view action) {
  if (audit_ != nullptr) audit_->Record(caller, action, "", ApiCode::kUnauthenticated);
}

ApiResult<JobRecord> ReconstructionService::OwnedJob(const Caller& caller, const std::string& job_id) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, store_.Get(job_id));
  // Another owner's job is answered exactly like a missing one.
  if (!MayAccess(caller, job.owner))
    return MakeApiError(ApiCode::kNotFound, "job " + job_id + " does not exist");
  return job;
}

ApiResult<CreateOutcome> ReconstructionService::CreateJob(const Caller& caller, const CreateJobInput& input) {
  auto outcome = [&]() -> ApiResult<CreateOutcome> {
    FRACRECON_API_RETURN_IF_ERROR(ValidateRequestId(input.request_id));
    FRACRECON_API_RETURN_IF_ERROR(ValidateParameters(input.parameters));
    if (input.display_name.size() > 256) {
      return MakeApiError(ApiCode::kInvalidArgument, "display_name: at most 256 characters");
    }
    // Received series must exist and be complete before a job is made of them.
    const std::vector<std::pair<SeriesRole, std::string>> received = [&] {
      std::vector<std::pair<SeriesRole, std::string>> out;
      if (!input.fractured_series_instance_uid.empty()) {
        out.emplace_back(SeriesRole::kFractured, input.fractured_series_instance_uid);
      }
      if (!input.intact_series_instance_uid.empty()) {
        out.emplace_back(SeriesRole::kIntact, input.intact_series_instance_uid);
      }
      return out;
    }();
    if (!received.empty() && received_ == nullptr) {
      return MakeApiError(ApiCode::kFailedPrecondition,
                          "this server has no DICOM receiver; upload the series instead");
    }
    if (received.size() == 2 && received[0].second == received[1].second) {
      return MakeApiError(ApiCode::kInvalidArgument, "the fractured and intact series must differ");
    }
    for (const auto& [role, uid] : received) {
      FRACRECON_API_ASSIGN_OR_RETURN(ReceivedSeries found, received_->Find(uid, NowMs()));
      if (!found.complete) {
        return MakeApiError(ApiCode::kFailedPrecondition,
                            "received series " + uid + " is still arriving (no instance for " +
                                std::to_string(received_->quiet_period().count() / 1000) +
                                " s counts as complete); try again later");
      }
    }
    JobRecord job;
    job.id = NewJobId();
    job.owner = caller.name;
    job.request_id = input.request_id;
    job.display_name = input.display_name;
    job.parameters = input.parameters;
    job.stages = manager_.InitialStages();
    job.create_ms = job.update_ms = NowMs();
    FRACRECON_API_ASSIGN_OR_RETURN(CreateOutcome outcome, store_.Create(job));
    if (outcome.created) {
      metrics_.Add("fracrecon_jobs_created_total", 1);
      spdlog::info("job_id={} created by {}", outcome.job.id, caller.name);
      for (const auto& [role, uid] : received) {
        auto imported = ImportReceived(caller, outcome.job.id, role, uid);
        if (!imported.ok()) {
          // No half-made job: the caller retries the whole create.
          (void)store_.Delete(outcome.job.id);
          (void)artifacts_.DeleteJob(outcome.job.id);
          return imported.error();
        }
      }
      if (!received.empty()) {
        FRACRECON_API_ASSIGN_OR_RETURN(outcome.job, store_.Get(outcome.job.id));
      }
    }
    return outcome;
  }();
  Audit(caller, "job.create", outcome.ok() ? outcome->job.id : "",
        outcome.ok() ? ApiStatus() : outcome.error(),
        outcome.ok() && !outcome->created ? "existing request_id" : "");
  return outcome;
}

ApiStatus ReconstructionService::CheckUploadable(const Caller& caller, const std::string& job_id,
                                                 SeriesRole role) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, OwnedJob(caller, job_id));
  if (job.state != JobState::kCreated) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "job " + job_id + " is " + std::string(JobStateName(job.state)) + "; uploads are closed");
  }
  const SeriesRecord* series = job.FindSeries(role);
  if (series != nullptr && series->committed) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "series " + std::string(SeriesRoleName(role)) + " of job " + job_id + " is committed");
  }
  return {};
}

UploadSession::~UploadSession() {
  if (job_id_.empty() && last_error_ == ApiCode::kOk) return;  // nothing was attempted
  int64_t bytes = 0;
  for (const UploadFileState& f : completed_) bytes += f.size;
  const std::string detail = std::string(SeriesRoleName(role_)) + ": " + std::to_string(completed_.size()) +
                             " files, " + std::to_string(bytes) + " bytes verified";
  service_.Audit(caller_, "series.upload", job_id_,
                 last_error_ == ApiCode::kOk ? ApiStatus() : ApiStatus(ApiError{last_error_, ""}), detail);
}

ApiStatus UploadSession::Write(const UploadChunk& chunk) {
  ApiStatus status = WriteUnaudited(chunk);
  if (!status.ok()) {
    last_error_ = status.error().code;
    if (job_id_.empty()) job_id_ = chunk.job_id.substr(0, 64);
  }
  return status;
}

ApiStatus UploadSession::WriteUnaudited(const UploadChunk& chunk) {
  const bool same_file =
      writer_ && chunk.job_id == job_id_ && chunk.role == role_ && chunk.file_name == file_name_;
  if (!same_file) {
    if (writer_) {
      return MakeApiError(ApiCode::kInvalidArgument,
                          file_name_ + ": a new file began before this one's last chunk (finish_file)");
    }
    FRACRECON_API_RETURN_IF_ERROR(ValidateFileName(chunk.file_name));
    FRACRECON_API_RETURN_IF_ERROR(service_.CheckUploadable(caller_, chunk.job_id, chunk.role));
    FRACRECON_API_ASSIGN_OR_RETURN(writer_,
                                   service_.artifacts_.OpenUpload(chunk.job_id, chunk.role, chunk.file_name, chunk.offset));
    job_id_ = chunk.job_id;
    role_ = chunk.role;
    file_name_ = chunk.file_name;
  } else if (chunk.offset != writer_->size()) {
    return MakeApiError(ApiCode::kOutOfRange, file_name_ + ": chunk offset " + std::to_string(chunk.offset) +
                                                  " but " + std::to_string(writer_->size()) + " bytes are stored");
  }
  if (chunk.finish_file && !IsSha256Hex(chunk.sha256)) {
    writer_.reset();
    return MakeApiError(ApiCode::kInvalidArgument,
                        chunk.file_name + ": the last chunk must carry the file's SHA-256 as 64 hex digits");
  }
  const ApiStatus written = writer_->Write(chunk.data);
  if (!written.ok()) {
    writer_.reset();
    return written;
  }
  bytes_received_ += static_cast<int64_t>(chunk.data.size());
  service_.metrics_.Add("fracrecon_upload_bytes_total", static_cast<double>(chunk.data.size()));
  if (chunk.finish_file) {
    auto finished = writer_->Finish(chunk.sha256);
    writer_.reset();
    if (!finished.ok()) {
      service_.metrics_.Add("fracrecon_upload_rejected_total", 1);
      return finished.error();
    }
    service_.metrics_.Add("fracrecon_upload_files_total", 1);
    completed_.push_back(std::move(finished).value());
  }
  return {};
}

ApiResult<UploadFileState> ReconstructionService::QueryUpload(const Caller& caller, const std::string& job_id,
                                                              SeriesRole role, const std::string& file_name) {
  FRACRECON_API_RETURN_IF_ERROR(OwnedJob(caller, job_id));
  return artifacts_.QueryUpload(job_id, role, file_name);
}

ApiResult<SeriesRecord> ReconstructionService::CommitSeries(const Caller& caller, const std::string& job_id,
                                                            SeriesRole role) {
  return Audited(caller, "series.commit", job_id, CommitSeriesUnaudited(caller, job_id, role));
}

ApiResult<SeriesRecord> ReconstructionService::CommitSeriesUnaudited(const Caller& caller,
                                                                     const std::string& job_id,
                                                                     SeriesRole role) {
  FRACRECON_API_RETURN_IF_ERROR(CheckUploadable(caller, job_id, role));
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<UploadFileState> files, artifacts_.ListUploads(job_id, role));
  const std::string r(SeriesRoleName(role));
  SeriesRecord series{.role = role};
  for (const UploadFileState& f : files) {
    if (!f.complete) {
      return MakeApiError(ApiCode::kFailedPrecondition, "series " + r + ": " + f.name + " is incomplete (" +
                                                            std::to_string(f.size) +
                                                            " bytes stored); finish or restart its upload");
    }
    series.files += 1;
    series.bytes += f.size;
  }
  if (series.files == 0) return MakeApiError(ApiCode::kFailedPrecondition, "series " + r + ": no file uploaded");
  FRACRECON_API_ASSIGN_OR_RETURN(std::filesystem::path dir, artifacts_.SeriesDirectory(job_id, role));
  // The series must load as a CT volume: ReadDicomSeries reads every header and
  // the pixel data, and names the file and problem when it cannot.
  // Every uploaded file was sent as a slice: one that is not a DICOM image is
  // refused (naming it), not skipped.
  auto loaded = io::ReadDicomSeries(dir, {.reject_other_files = true});
  if (!loaded.ok()) {
    ApiError error = FromEngine(loaded.error());
    // Report file names relative to the series, not server paths.
    const std::string prefix = dir.string() + "/";
    for (size_t at = error.message.find(prefix); at != std::string::npos; at = error.message.find(prefix)) {
      error.message.erase(at, prefix.size());
    }
    // Series-level messages name the directory itself ("DIR: no CT series"):
    // the server's path is not the client's business (server_hostile_input_test).
    for (size_t at = error.message.find(dir.string()); at != std::string::npos; at = error.message.find(dir.string())) {
      error.message.replace(at, dir.string().size(), "the uploaded files");
    }
    error.message = "series " + r + " is not a usable CT volume: " + error.message;
    return error;
  }
  const io::SeriesSummary& summary = loaded->summary;
  series.committed = true;
  series.series_instance_uid = summary.series_instance_uid;
  series.dimensions = summary.dimensions;
  const Eigen::Vector3d& spacing = loaded->volume.geometry.spacing_mm;
  series.spacing_mm = {spacing.x(), spacing.y(), spacing.z()};
  series.warnings = loaded->warnings;
  FRACRECON_API_RETURN_IF_ERROR(manager_.Mutate(job_id, [&](JobRecord& job) -> ApiStatus {
    if (job.state != JobState::kCreated) return MakeApiError(ApiCode::kFailedPrecondition, "job left created");
    job.SeriesFor(role) = series;
    return {};
  }));
  spdlog::info("job_id={} series {} committed: {} files, {}x{}x{}", job_id, r, series.files, series.dimensions[0],
               series.dimensions[1], series.dimensions[2]);
  return series;
}

ApiResult<JobRecord> ReconstructionService::StartJob(const Caller& caller, const std::string& job_id) {
  return Audited(caller, "job.start", job_id, StartJobUnaudited(caller, job_id));
}

ApiResult<JobRecord> ReconstructionService::StartJobUnaudited(const Caller& caller,
                                                              const std::string& job_id) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, OwnedJob(caller, job_id));
  const SeriesRecord* fractured = job.FindSeries(SeriesRole::kFractured);
  if (job.state == JobState::kCreated && (fractured == nullptr || !fractured->committed)) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "job " + job_id + ": commit the fractured series before starting the job");
  }
  return manager_.Submit(job_id);
}

ApiResult<JobRecord> ReconstructionService::GetJob(const Caller& caller, const std::string& job_id) {
  return Audited(caller, "job.read", job_id, OwnedJob(caller, job_id));
}

ApiResult<ListPage> ReconstructionService::ListJobs(const Caller& caller, ListQuery query) {
  if (!caller.admin) query.owner = caller.name;
  return Audited(caller, "job.list", "", store_.List(query));
}

ApiResult<JobRecord> ReconstructionService::CancelJob(const Caller& caller, const std::string& job_id) {
  auto owned = OwnedJob(caller, job_id);
  return Audited(caller, "job.cancel", job_id, owned.ok() ? manager_.Cancel(job_id) : owned);
}

ApiResult<JobResultInfo> ReconstructionService::GetResult(const Caller& caller, const std::string& job_id,
                                                          int revision) {
  return Audited(caller, "result.read", job_id, GetResultUnaudited(caller, job_id, revision));
}

ApiResult<JobResultInfo> ReconstructionService::GetResultUnaudited(const Caller& caller, const std::string& job_id,
                                                                   int revision) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, OwnedJob(caller, job_id));
  if (revision < 0) return MakeApiError(ApiCode::kInvalidArgument, "revision: 0 (the latest) or a revision number");
  FRACRECON_API_ASSIGN_OR_RETURN(fs::path dir, artifacts_.ResultDirectory(job_id));
  FRACRECON_API_ASSIGN_OR_RETURN(const int latest, LatestRevision(dir));
  if (revision > latest) {
    return MakeApiError(ApiCode::kNotFound, "job " + job_id + " has no revision " + std::to_string(revision) +
                                                " (it has 1.." + std::to_string(latest) + ")");
  }
  if (revision == 0) revision = latest;
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<ArtifactInfo> artifacts, artifacts_.ListArtifacts(job_id));
  // The latest revision is the top of the result directory (with every
  // revision's copy under revisions/); an earlier one is its own folder.
  const std::string kept = std::string(kRevisionsDir) + "/" + std::to_string(revision) + "/";
  if (revision != latest) {
    std::erase_if(artifacts, [&](const ArtifactInfo& a) { return a.path.rfind(kept, 0) != 0; });
  }
  // Of the latest, revisions/<latest>/result.json is written whole before the
  // top is replaced: read that one where it exists.
  std::string result_path;
  for (const std::string& candidate : {kept + "result.json", std::string(revision == latest ? "result.json" : "")}) {
    if (candidate.empty() || !result_path.empty()) continue;
    for (const ArtifactInfo& a : artifacts) {
      if (a.path == candidate) result_path = candidate;
    }
  }
  JobResultInfo info{.job = std::move(job),
                     .revision = revision,
                     .latest_revision = latest,
                     .artifacts = std::move(artifacts),
                     .result_json = ""};
  if (!result_path.empty()) {
    FRACRECON_API_ASSIGN_OR_RETURN(auto reader, artifacts_.OpenArtifact(job_id, result_path));
    FRACRECON_API_ASSIGN_OR_RETURN(info.result_json, reader->Read(0, reader->size()));
  } else if (revision != latest) {
    return MakeApiError(ApiCode::kDataLoss, "job " + job_id + ": revision " + std::to_string(revision) +
                                                " has no result.json");
  }
  return info;
}

ApiResult<std::unique_ptr<ArtifactReader>> ReconstructionService::OpenArtifact(const Caller& caller,
                                                                               const std::string& job_id,
                                                                               const std::string& path) {
  auto reader = [&]() -> ApiResult<std::unique_ptr<ArtifactReader>> {
    FRACRECON_API_RETURN_IF_ERROR(OwnedJob(caller, job_id));
    return artifacts_.OpenArtifact(job_id, path);
  }();
  // Artifact paths are ours (labels.nii.gz, fragments/3.stl): safe to record.
  Audit(caller, "artifact.download", job_id, reader.ok() ? ApiStatus() : ApiStatus(reader.error()),
        path.substr(0, 200));
  return reader;
}

ApiStatus ReconstructionService::DeleteJob(const Caller& caller, const std::string& job_id) {
  return Audited(caller, "job.delete", job_id, DeleteJobUnaudited(caller, job_id));
}

ApiStatus ReconstructionService::DeleteJobUnaudited(const Caller& caller, const std::string& job_id) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, OwnedJob(caller, job_id));
  {
    std::lock_guard lock(adjusting_mutex_);
    if (adjusting_.count(job_id) != 0) {
      return MakeApiError(ApiCode::kFailedPrecondition,
                          "job " + job_id + " is being adjusted; delete it when the adjustment has finished");
    }
  }
  // A job in a terminal state is done with its record and artifacts even while
  // its slot is still winding down (it only logs after the last write).
  if (job.state == JobState::kQueued || job.state == JobState::kRunning ||
      (!IsTerminal(job.state) && manager_.IsActive(job_id))) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "job " + job_id + " is " + std::string(JobStateName(job.state)) + "; cancel it first");
  }
  FRACRECON_API_RETURN_IF_ERROR(store_.Delete(job_id));
  FRACRECON_API_RETURN_IF_ERROR(artifacts_.DeleteJob(job_id));
  manager_.Forget(job_id);
  spdlog::info("job_id={} deleted", job_id);
  return {};
}

ApiResult<JobResultInfo> ReconstructionService::AdjustFragment(const Caller& caller,
                                                               const AdjustFragmentInput& input,
                                                               const Progress& progress) {
  auto result = AdjustFragmentUnaudited(caller, input, progress);
  // Fragment ids are ours (F1, F2, ...) once validated: safe to record.
  Audit(caller, "result.adjust", input.job_id, result.ok() ? ApiStatus() : ApiStatus(result.error()),
        IsFragmentId(input.fragment_id) ? input.fragment_id : "");
  return result;
}

ApiResult<JobResultInfo> ReconstructionService::AdjustFragmentUnaudited(const Caller& caller,
                                                                        const AdjustFragmentInput& input,
                                                                        const Progress& progress) {
  const std::string& job_id = input.job_id;
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, OwnedJob(caller, job_id));
  FRACRECON_API_ASSIGN_OR_RETURN(const std::optional<RigidTransform> given, ValidateAdjustment(input));
  if (job.state != JobState::kSucceeded) {
    return MakeApiError(ApiCode::kFailedPrecondition, "job " + job_id + " is " + std::string(JobStateName(job.state)) +
                                                          "; a fragment can be adjusted once the job has succeeded");
  }
  {
    std::lock_guard lock(adjusting_mutex_);
    if (!adjusting_.insert(job_id).second) {
      return MakeApiError(ApiCode::kAborted,
                          "job " + job_id + ": another adjustment is in progress; retry when it has finished");
    }
  }
  struct Release {
    ReconstructionService& service;
    const std::string& id;
    ~Release() {
      std::lock_guard lock(service.adjusting_mutex_);
      service.adjusting_.erase(id);
    }
  } release{*this, job_id};

  FRACRECON_API_ASSIGN_OR_RETURN(fs::path dir, artifacts_.ResultDirectory(job_id));
  FRACRECON_API_ASSIGN_OR_RETURN(const int latest, LatestRevision(dir));
  const fs::path revisions = dir / kRevisionsDir;
  std::error_code ec;
  const fs::path latest_dir = revisions / std::to_string(latest);
  const fs::path source = latest > 1 && fs::exists(latest_dir / "solve.json", ec) ? latest_dir : dir;
  RigidTransform pose;
  if (given) {
    pose = *given;
  } else {
    auto picked = pipeline::CandidatePose(source, input.fragment_id, input.candidate);
    if (!picked.ok()) {
      ApiError error = WithoutPaths(FromEngine(picked.error()), dir);
      error.message = "job " + job_id + ": candidate: " + error.message;
      return error;
    }
    pose = std::move(picked).value();
  }

  // The job's options as its steps used them (server/core/stages.cc): the
  // solver's defaults, the job's seed and mirroring.
  pipeline::ReconstructOptions options;
  options.engine_version = "fracrecond";
  pipeline::CaseState state;
  auto engine = [&](const Status& status, std::string_view what) -> ApiStatus {
    if (status.ok()) return {};
    ApiError error = WithoutPaths(FromEngine(status.error()), dir);
    if (!what.empty()) {
      // A succeeded job whose artifacts are missing or unreadable cannot be adjusted.
      if (error.code == ApiCode::kNotFound || error.code == ApiCode::kInvalidArgument) {
        error.code = ApiCode::kFailedPrecondition;
      }
      error.message = "job " + job_id + ": " + std::string(what) + ": " + error.message;
    }
    return error;
  };
  constexpr std::string_view kReading = "its artifacts cannot be read for an adjustment";
  FRACRECON_API_RETURN_IF_ERROR(engine(pipeline::LoadSegmentArtifacts(dir, state), kReading));
  FRACRECON_API_RETURN_IF_ERROR(engine(pipeline::LoadClassifyArtifacts(dir, state), kReading));
  FRACRECON_API_RETURN_IF_ERROR(engine(pipeline::LoadSolveArtifacts(source, options, state), kReading));
  FRACRECON_API_RETURN_IF_ERROR(engine(pipeline::LoadAnalyzeArtifacts(source, state), kReading));

  if (latest == 1) FRACRECON_API_RETURN_IF_ERROR(ArchiveFirstRevision(dir));
  const int revision = latest + 1;
  const fs::path staging = revisions / (std::to_string(revision) + "-staging");
  fs::remove_all(staging, ec);
  const auto computed = [&]() -> ApiStatus {
    FRACRECON_API_RETURN_IF_ERROR(engine(
        pipeline::RunAdjustStage(options, {.fragment_id = input.fragment_id, .pose = pose, .fix_pose = input.fix_pose},
                                 state, staging, progress.Sub(0.0, 0.8)),
        ""));
    if (progress.cancelled()) return MakeApiError(ApiCode::kCancelled, "adjustment cancelled by the client");
    FRACRECON_API_RETURN_IF_ERROR(
        engine(pipeline::RunAnalyzeStage(options, state, staging, progress.Sub(0.8, 1.0)), ""));
    // The pose used: the one given, or the candidate's (then `candidate` says which).
    const Eigen::Matrix4d used = pose.ToMatrix4();
    nlohmann::json transform = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) {
      transform.push_back(nlohmann::json::array());
      for (int c = 0; c < 4; ++c) {
        transform.back().push_back(given ? input.transform[static_cast<size_t>(4 * r + c)] : used(r, c));
      }
    }
    const nlohmann::json record{
        {"schema", "fracrecon.adjust/v1"},  {"revision", revision},   {"based_on", latest},
        {"fragment_id", input.fragment_id}, {"transform", transform}, {"candidate", input.candidate},
        {"fix_pose", input.fix_pose},       {"time_ms", NowMs()}};
    return WriteFileAtomically(staging / "adjust.json", record.dump(2) + "\n");
  }();
  if (!computed.ok()) {
    fs::remove_all(staging, ec);
    return computed.error();
  }
  // Commit: the revision's folder, then the top of the result directory, then
  // revision.json (a crash before that leaves the previous revision latest).
  const fs::path target = revisions / std::to_string(revision);
  fs::remove_all(target, ec);  // left by a crash before an earlier commit
  fs::rename(staging, target, ec);
  if (ec) return MakeApiError(ApiCode::kInternal, "adjust: cannot keep revision " + std::to_string(revision));
  FRACRECON_API_RETURN_IF_ERROR(Publish(target, dir));
  FRACRECON_API_RETURN_IF_ERROR(WriteFileAtomically(
      dir / kRevisionFile,
      nlohmann::json{{"schema", "fracrecon.revision/v1"}, {"revision", revision}}.dump() + "\n"));
  FRACRECON_API_RETURN_IF_ERROR(artifacts_.RecordStageArtifacts(job_id, "adjust"));
  spdlog::info("job_id={} stage=adjust revision {}: {} {} (global alignment error {:.3f} mm)", job_id, revision,
               input.fragment_id, input.fix_pose ? "fixed" : "as initial pose",
               state.result ? state.result->global_alignment_error_mm : 0.0);
  return GetResultUnaudited(caller, job_id, 0);
}

ApiResult<SeriesRecord> ReconstructionService::ImportReceived(const Caller& caller, const std::string& job_id,
                                                              SeriesRole role,
                                                              const std::string& series_uid) {
  std::vector<std::filesystem::path> files;
  FRACRECON_API_RETURN_IF_ERROR(received_->Find(series_uid, NowMs(), &files));
  {
    auto session = BeginUpload(caller);
    for (const std::filesystem::path& file : files) {
      std::ifstream in(file, std::ios::binary);
      const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      if (!in.good() && !in.eof()) {
        return MakeApiError(ApiCode::kInternal,
                            "received series " + series_uid + ": cannot read an instance");
      }
      // File names are SOP Instance UIDs + ".dcm": valid upload names.
      FRACRECON_API_RETURN_IF_ERROR(session->Write({.job_id = job_id,
                                                    .role = role,
                                                    .file_name = file.filename().string(),
                                                    .offset = 0,
                                                    .data = data,
                                                    .finish_file = true,
                                                    .sha256 = Sha256Hex(data)}));
    }
  }
  return CommitSeries(caller, job_id, role);
}

ApiResult<std::vector<ReceivedSeries>> ReconstructionService::ListReceivedSeries(const Caller& caller,
                                                                                 bool complete_only) {
  auto listed = [&]() -> ApiResult<std::vector<ReceivedSeries>> {
    if (received_ == nullptr) {
      return MakeApiError(ApiCode::kFailedPrecondition, "this server has no DICOM receiver (--dicom-port)");
    }
    FRACRECON_API_ASSIGN_OR_RETURN(std::vector<ReceivedSeries> all, received_->List(NowMs()));
    if (complete_only) std::erase_if(all, [](const ReceivedSeries& s) { return !s.complete; });
    return all;
  }();
  return Audited(caller, "received.list", "", std::move(listed));
}

ApiResult<JobEvent> ReconstructionService::WatchSnapshot(const Caller& caller, const std::string& job_id) {
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job,
                                 Audited(caller, "job.watch", job_id, OwnedJob(caller, job_id)));
  return manager_.Snapshot(job);
}

ApiResult<int> ReconstructionService::DeleteExpired(int64_t now_ms, std::chrono::milliseconds max_age) {
  const Caller retention{.name = "retention", .admin = true, .peer = {}};
  const int64_t cutoff = now_ms - max_age.count();
  std::vector<std::string> expired;
  ListQuery query{.states = {JobState::kSucceeded, JobState::kFailed, JobState::kCancelled},
                  .owner = std::nullopt,
                  .page_size = 1000,
                  .page_token = ""};
  while (true) {
    FRACRECON_API_ASSIGN_OR_RETURN(ListPage page, store_.List(query));
    for (const JobRecord& job : page.jobs) {
      if (job.update_ms < cutoff) expired.push_back(job.id);
    }
    if (page.next_page_token.empty()) break;
    query.page_token = page.next_page_token;
  }
  int deleted = 0;
  for (const std::string& id : expired) {
    const ApiStatus status = DeleteJob(retention, id);
    if (status.ok()) {
      ++deleted;
    } else {
      spdlog::warn("job_id={} retention: {}", id, status.error().message);
    }
  }
  if (deleted > 0) spdlog::info("retention deleted {} jobs finished before {} ms", deleted, cutoff);
  return deleted;
}

void ReconstructionService::UpdateStateGauges() {
  for (JobState state : {JobState::kCreated, JobState::kQueued, JobState::kRunning, JobState::kSucceeded,
                         JobState::kFailed, JobState::kCancelled}) {
    int64_t count = 0;
    ListQuery query{.states = {state}, .page_size = 1000, .page_token = ""};
    while (true) {
      auto page = store_.List(query);
      if (!page.ok()) break;
      count += static_cast<int64_t>(page->jobs.size());
      if (page->next_page_token.empty()) break;
      query.page_token = page->next_page_token;
    }
    metrics_.Set("fracrecon_jobs", static_cast<double>(count), "state=\"" + std::string(JobStateName(state)) + "\"");
  }
}

}  // namespace fracrecon::server
