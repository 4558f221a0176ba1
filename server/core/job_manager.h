// Runs jobs: a FIFO queue, a bounded number of job slots, each job's stages in
// order inside one shared tbb::task_arena (the stages' parallel algorithms run
// on TBB's workers). The job manager is the only writer of a job's record
// while it is queued or running; the service changes records through Mutate,
// which serialises all record updates of this process.
//
// Cancellation is checked between stages and, inside a stage, through the
// Progress it is given. Shutdown interrupts running jobs without failing them:
// their records stay "running" with the finished stages done, so the next
// Start (after a restart) resumes each from its first unfinished stage.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <tbb/task_arena.h>

#include "engine/core/progress.h"
#include "server/core/artifact_store.h"
#include "server/core/job.h"
#include "server/core/job_store.h"
#include "server/core/metrics.h"
#include "server/core/stages.h"

namespace fracrecon::server {

struct JobEvent {
  std::string job_id = {};
  int64_t sequence = 0;
  int64_t time_ms = 0;
  JobState state = JobState::kCreated;
  std::string stage = {};
  StageState stage_state = StageState::kPending;
  double stage_progress = 0.0;
  double progress = 0.0;
  std::string message = {};
  JobFailure error = {};
  bool snapshot = false;
};

struct JobManagerOptions {
  int max_concurrent_jobs = 1;    // job slots, >= 1
  int max_events_per_job = 4096;  // older progress events are dropped first
  // Least time between persisted progress updates of a running stage.
  std::chrono::milliseconds progress_persist_interval{1000};
  // Memory budget over running jobs; 0 = none. A job's need is estimated from
  // its committed series: voxels x bytes_per_voxel (the volumes, smoothed
  // copies, labels and distance fields of the stages). The queue head waits
  // until it fits (or nothing else runs); a job that alone exceeds the budget
  // is refused at Submit.
  int64_t memory_budget_bytes = 0;
  double bytes_per_voxel = 48.0;
};

// The estimate the budget uses, in bytes.
int64_t EstimateJobMemory(const JobRecord& job, double bytes_per_voxel);

struct EventBatch {
  std::vector<JobEvent> events = {};
  bool ended = false;  // the job reached a terminal state (or is gone)
};

class JobManager {
 public:
  JobManager(JobStore& store, ArtifactStore& artifacts, std::vector<StageDefinition> stages,
             JobManagerOptions options = {}, Metrics* metrics = nullptr);
  ~JobManager();
  JobManager(const JobManager&) = delete;
  JobManager& operator=(const JobManager&) = delete;

  // Starts the job slots and re-queues every job the store has as queued or
  // running (oldest first): the resume after a restart.
  ApiStatus Start();
  // Stops the slots; running jobs are interrupted and stay resumable.
  void Shutdown();

  const std::vector<StageDefinition>& stages() const { return stages_; }
  // Fresh stage records for a new job, in pipeline order.
  std::vector<StageRecord> InitialStages() const;

  // Read-modify-write of a record under the manager's lock. `change` returns an
  // error to abandon the write. Publishes an event when the state changed.
  ApiResult<JobRecord> Mutate(const std::string& job_id, const std::function<ApiStatus(JobRecord&)>& change);
  // created -> queued, then waits for a slot.
  ApiResult<JobRecord> Submit(const std::string& job_id);
  // Queued or created: cancelled now. Running: cancel requested, effective at
  // the job's next check. Terminal: kFailedPrecondition.
  ApiResult<JobRecord> Cancel(const std::string& job_id);
  // Bytes of the memory budget held by running jobs (for tests and /metrics).
  int64_t memory_reserved() const;
  bool IsActive(const std::string& job_id) const;  // queued or running here
  void Forget(const std::string& job_id);           // drops a deleted job's events

  // Events with sequence > after_sequence, waiting up to `timeout` for one.
  EventBatch WaitEvents(const std::string& job_id, int64_t after_sequence, std::chrono::milliseconds timeout);
  JobEvent Snapshot(const JobRecord& job) const;

 private:
  struct Active {
    CancelToken token;
    bool user_cancel = false;
    int64_t memory_bytes = 0;  // the estimate, reserved while running
  };
  bool Fits(const std::string& job_id) const;  // with queue_mutex_ held
  struct EventLog {
    std::deque<JobEvent> events = {};
    int64_t next_sequence = 1;
    bool ended = false;
  };

  void SlotLoop();
  void RunJob(const std::string& job_id, const CancelToken& token);
  void Publish(const JobRecord& job, const std::string& stage, StageState stage_state, double stage_progress,
               const std::string& message);
  ApiStatus RunStage(const JobRecord& job, size_t index, const Progress& progress, StageScratch& scratch);

  JobStore& store_;
  ArtifactStore& artifacts_;
  std::vector<StageDefinition> stages_ = {};
  JobManagerOptions options_;
  Metrics* metrics_;
  std::unique_ptr<tbb::task_arena> arena_;

  mutable std::mutex records_mutex_;  // serialises record read-modify-write

  mutable std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::deque<std::string> queue_;
  std::map<std::string, Active> active_;  // queued or running
  bool stopping_ = false;
  int64_t memory_reserved_ = 0;
  int running_ = 0;
  std::vector<std::thread> slots_ = {};

  mutable std::mutex events_mutex_;
  std::condition_variable events_cv_;
  std::map<std::string, EventLog> events_;
};

}  // namespace fracrecon::server
