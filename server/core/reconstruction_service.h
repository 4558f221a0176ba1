// The service core shared by the gRPC and REST adapters: validates requests in
// domain terms, drives the job store, artifact store and job manager, and
// answers with domain types or an ApiError. No gRPC, Protobuf or HTTP here.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "engine/core/progress.h"
#include "server/core/api_error.h"
#include "server/core/artifact_store.h"
#include "server/core/audit_log.h"
#include "server/core/caller.h"
#include "server/core/job.h"
#include "server/core/job_manager.h"
#include "server/core/job_store.h"
#include "server/core/metrics.h"
#include "server/core/received_series_store.h"

namespace fracrecon::server {

struct CreateJobInput {
  std::string request_id = {};
  std::string display_name = {};
  JobParameters parameters = {};
  // Received series (DICOM C-STORE) to copy in and commit instead of uploads.
  std::string fractured_series_instance_uid = {};
  std::string intact_series_instance_uid = {};
};

struct UploadChunk {
  std::string job_id = {};
  SeriesRole role = SeriesRole::kFractured;
  std::string file_name = {};
  int64_t offset = 0;
  std::string_view data;
  bool finish_file = false;
  std::string sha256;  // with finish_file
};

// One upload stream (a gRPC UploadSeries call, or one REST request). Keeps the
// file being written open between chunks; a stream that ends mid-file leaves
// the stored part as the resume point.
class UploadSession {
 public:
  ~UploadSession();  // records the stream in the audit log
  UploadSession(const UploadSession&) = delete;
  UploadSession& operator=(const UploadSession&) = delete;
  ApiStatus Write(const UploadChunk& chunk);
  // Files completed (verified, stored) by this session.
  const std::vector<UploadFileState>& completed() const { return completed_; }
  int64_t bytes_received() const { return bytes_received_; }

 private:
  friend class ReconstructionService;
  ApiStatus WriteUnaudited(const UploadChunk& chunk);
  UploadSession(class ReconstructionService& service, Caller caller)
      : service_(service), caller_(std::move(caller)) {}
  ReconstructionService& service_;
  Caller caller_;
  std::string job_id_, file_name_;
  SeriesRole role_ = SeriesRole::kFractured;
  std::unique_ptr<UploadWriter> writer_;
  std::vector<UploadFileState> completed_ = {};
  int64_t bytes_received_ = 0;
  ApiCode last_error_ = ApiCode::kOk;
};

struct JobResultInfo {
  JobRecord job = {};
  int revision = 1;         // the revision answered
  int latest_revision = 1;  // 1 = the pipeline's result; each AdjustFragment adds one
  std::vector<ArtifactInfo> artifacts = {};
  std::string result_json = {};  // the revision's result.json when present (analyze stage), else empty
};

// A user's pose for one fragment (AdjustFragment).
struct AdjustFragmentInput {
  std::string job_id = {};
  std::string fragment_id = {};
  std::vector<double> transform = {};  // row-major 4x4, 16 values, rigid; fractured -> reduced
  bool fix_pose = false;               // keep exactly at the pose, else start global alignment from it
  // > 0: instead of `transform` (left empty), the fragment's candidate pose
  // of that number in the latest revision's solve.json (decision 0076).
  int candidate = 0;
};

// Every operation takes the authenticated caller: a job belongs to the caller
// that created it, and any other caller (not admin) is answered NOT_FOUND, the
// same as for a job that does not exist, so ids of others' jobs leak nothing.
// Each operation on a job is recorded in the audit log when one is given.
class ReconstructionService {
 public:
  ReconstructionService(JobStore& store, ArtifactStore& artifacts, JobManager& manager, Metrics& metrics,
                        AuditLog* audit = nullptr, ReceivedSeriesStore* received = nullptr);

  ApiResult<CreateOutcome> CreateJob(const Caller& caller, const CreateJobInput& input);
  std::unique_ptr<UploadSession> BeginUpload(const Caller& caller) {
    return std::unique_ptr<UploadSession>(new UploadSession(*this, caller));
  }
  ApiResult<UploadFileState> QueryUpload(const Caller& caller, const std::string& job_id, SeriesRole role,
                                         const std::string& file_name);
  ApiResult<SeriesRecord> CommitSeries(const Caller& caller, const std::string& job_id, SeriesRole role);
  ApiResult<JobRecord> StartJob(const Caller& caller, const std::string& job_id);
  ApiResult<JobRecord> GetJob(const Caller& caller, const std::string& job_id);
  // Lists the caller's jobs (an admin's: every owner's).
  ApiResult<ListPage> ListJobs(const Caller& caller, ListQuery query);
  ApiResult<JobRecord> CancelJob(const Caller& caller, const std::string& job_id);
  // revision 0 = the latest; kNotFound for a revision the job does not have.
  ApiResult<JobResultInfo> GetResult(const Caller& caller, const std::string& job_id, int revision = 0);
  ApiResult<std::unique_ptr<ArtifactReader>> OpenArtifact(const Caller& caller, const std::string& job_id,
                                                          const std::string& path);
  ApiStatus DeleteJob(const Caller& caller, const std::string& job_id);
  // Re-solves a succeeded job from global alignment with one fragment at the
  // caller's pose and analyzes again, as a new result revision (runs on the
  // calling thread; `progress` may cancel it). Answers the new revision.
  // docs/decisions/0026-service-adjust-fragment.md.
  ApiResult<JobResultInfo> AdjustFragment(const Caller& caller, const AdjustFragmentInput& input,
                                          const Progress& progress = {});
  // Series received over DICOM C-STORE (any authenticated caller: a PACS push
  // has no owner); kFailedPrecondition when the receiver is not configured.
  ApiResult<std::vector<ReceivedSeries>> ListReceivedSeries(const Caller& caller, bool complete_only);

  // Watching: the first batch is a snapshot; WaitEvents continues from it.
  ApiResult<JobEvent> WatchSnapshot(const Caller& caller, const std::string& job_id);
  EventBatch WaitEvents(const std::string& job_id, int64_t after_sequence, std::chrono::milliseconds timeout) {
    return manager_.WaitEvents(job_id, after_sequence, timeout);
  }

  // Retention: deletes finished (succeeded, failed, cancelled) jobs whose last
  // update is older than `max_age` at `now_ms`, with their artifacts; recorded
  // in the audit log as principal "retention". Returns how many went.
  ApiResult<int> DeleteExpired(int64_t now_ms, std::chrono::milliseconds max_age);

  Metrics& metrics() { return metrics_; }
  // Refreshes the jobs-by-state gauges (for /metrics).
  void UpdateStateGauges();
  void CountError(ApiCode code, std::string_view api);
  // A refused authentication, for the audit log (the adapters call it).
  void AuditRefused(const Caller& caller, std::string_view action);
  // An ingest outside any job (STOW-RS into the received series), for the audit log.
  void AuditReceived(const Caller& caller, std::string_view action, const ApiStatus& outcome,
                     std::string_view detail) {
    Audit(caller, action, "", outcome, detail);
  }

 private:
  friend class UploadSession;
  // The job when the caller may access it, else kNotFound.
  ApiResult<JobRecord> OwnedJob(const Caller& caller, const std::string& job_id);
  ApiStatus CheckUploadable(const Caller& caller, const std::string& job_id, SeriesRole role);
  ApiResult<SeriesRecord> CommitSeriesUnaudited(const Caller& caller, const std::string& job_id,
                                                SeriesRole role);
  ApiResult<JobRecord> StartJobUnaudited(const Caller& caller, const std::string& job_id);
  ApiResult<JobResultInfo> GetResultUnaudited(const Caller& caller, const std::string& job_id, int revision);
  ApiResult<JobResultInfo> AdjustFragmentUnaudited(const Caller& caller, const AdjustFragmentInput& input,
                                                   const Progress& progress);
  ApiStatus DeleteJobUnaudited(const Caller& caller, const std::string& job_id);
  // Copies a complete received series into the job as `role` (verified like an
  // upload) and commits it.
  ApiResult<SeriesRecord> ImportReceived(const Caller& caller, const std::string& job_id, SeriesRole role,
                                         const std::string& series_uid);
  void Audit(const Caller& caller, std::string_view action, std::string_view job_id, const ApiStatus& status,
             std::string_view detail = {});
  // Records `result`'s outcome and passes it on.
  template <typename R>
  R Audited(const Caller& caller, std::string_view action, std::string_view job_id, R result) {
    Audit(caller, action, job_id, result.ok() ? ApiStatus() : ApiStatus(result.error()));
    return result;
  }

  JobStore& store_;
  ArtifactStore& artifacts_;
  JobManager& manager_;
  Metrics& metrics_;
  AuditLog* audit_;
  ReceivedSeriesStore* received_;
  // Jobs with an AdjustFragment in progress (one at a time per job; not deletable meanwhile).
  std::mutex adjusting_mutex_;
  std::set<std::string> adjusting_;
};

// Job ids: "j-" + 24 random hex digits (std::random_device).
std::string NewJobId();

}  // namespace fracrecon::server
