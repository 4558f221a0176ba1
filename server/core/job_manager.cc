#include "server/core/job_manager.h"

#include <algorithm>
#include <exception>

#include <spdlog/spdlog.h>

#include "server/core/status_table.h"

namespace fracrecon::server {
namespace {

std::shared_ptr<spdlog::logger> Log() {
  static const std::shared_ptr<spdlog::logger> logger = [] {
    auto existing = spdlog::get("jobs");
    return existing ? existing : spdlog::default_logger()->clone("jobs");
  }();
  return logger;
}

JobFailure FailureOf(const ApiError& error, const std::string& stage) {
  return JobFailure{std::string(ApiCodeName(error.code)), stage, error.message};
}

}  // namespace

JobManager::JobManager(JobStore& store, ArtifactStore& artifacts, std::vector<StageDefinition> stages,
                       JobManagerOptions options, Metrics* metrics)
    : store_(store), artifacts_(artifacts), stages_(std::move(stages)), options_(options), metrics_(metrics) {
  options_.max_concurrent_jobs = std::max(1, options_.max_concurrent_jobs);
  const int threads = std::max(static_cast<int>(std::thread::hardware_concurrency()), options_.max_concurrent_jobs);
  arena_ = std::make_unique<tbb::task_arena>(threads);
}

JobManager::~JobManager() { Shutdown(); }

std::vector<StageRecord> JobManager::InitialStages() const {
  std::vector<StageRecord> records;
  for (const StageDefinition& stage : stages_) records.push_back(StageRecord{.name = stage.name});
  return records;
}

ApiStatus JobManager::Start() {
  std::vector<std::pair<std::string, int64_t>> resume;  // id, memory estimate
  ListQuery query{.states = {JobState::kQueued, JobState::kRunning}, .page_size = 1000, .page_token = ""};
  while (true) {
    FRACRECON_API_ASSIGN_OR_RETURN(ListPage page, store_.List(query));
    for (const JobRecord& job : page.jobs) {
      resume.emplace_back(job.id, options_.memory_budget_bytes > 0
                                      ? std::min(EstimateJobMemory(job, options_.bytes_per_voxel),
                                                 options_.memory_budget_bytes)
                                      : 0);
    }
    if (page.next_page_token.empty()) break;
    query.page_token = page.next_page_token;
  }
  {
    std::lock_guard lock(queue_mutex_);
    stopping_ = false;
    for (const auto& [id, memory_bytes] : resume) {
      if (active_.count(id) == 0) {
        active_[id] = Active{.token = {}, .user_cancel = false, .memory_bytes = memory_bytes};
        queue_.push_back(id);
        Log()->info("job_id={} resuming after restart", id);
      }
    }
    for (int i = 0; i < options_.max_concurrent_jobs; ++i) slots_.emplace_back([this] { SlotLoop(); });
  }
  queue_cv_.notify_all();
  return {};
}

void JobManager::Shutdown() {
  {
    std::lock_guard lock(queue_mutex_);
    if (slots_.empty()) return;
    stopping_ = true;
    for (auto& [id, active] : active_) active.token.Cancel();
  }
  queue_cv_.notify_all();
  for (std::thread& slot : slots_) slot.join();
  slots_.clear();
  std::lock_guard lock(queue_mutex_);
  queue_.clear();
  active_.clear();
}

ApiResult<JobRecord> JobManager::Mutate(const std::string& job_id, const std::function<ApiStatus(JobRecord&)>& change) {
  JobRecord job;
  JobState before;
  {
    std::lock_guard lock(records_mutex_);
    FRACRECON_API_ASSIGN_OR_RETURN(job, store_.Get(job_id));
    before = job.state;
    FRACRECON_API_RETURN_IF_ERROR(change(job));
    job.update_ms = NowMs();
    FRACRECON_API_RETURN_IF_ERROR(store_.Update(job));
    // Under the lock: a reader who sees the stored state also finds its event.
    if (job.state != before) Publish(job, job.CurrentStage(), StageState::kPending, 0.0, "");
  }
  return job;
}

int64_t EstimateJobMemory(const JobRecord& job, double bytes_per_voxel) {
  double voxels = 0;
  for (const SeriesRecord& s : job.series) {
    if (s.committed) voxels += double(s.dimensions[0]) * double(s.dimensions[1]) * double(s.dimensions[2]);
  }
  return static_cast<int64_t>(voxels * bytes_per_voxel);
}

int64_t JobManager::memory_reserved() const {
  std::lock_guard lock(queue_mutex_);
  return memory_reserved_;
}

bool JobManager::Fits(const std::string& job_id) const {
  if (options_.memory_budget_bytes <= 0 || running_ == 0) return true;
  const auto it = active_.find(job_id);
  const int64_t need = it == active_.end() ? 0 : it->second.memory_bytes;
  return memory_reserved_ + need <= options_.memory_budget_bytes;
}

ApiResult<JobRecord> JobManager::Submit(const std::string& job_id) {
  int64_t need = 0;
  if (options_.memory_budget_bytes > 0) {
    FRACRECON_API_ASSIGN_OR_RETURN(JobRecord record, store_.Get(job_id));
    need = EstimateJobMemory(record, options_.bytes_per_voxel);
    if (need > options_.memory_budget_bytes) {
      return MakeApiError(ApiCode::kResourceExhausted,
                          "job " + job_id + " needs about " + std::to_string(need >> 20) +
                              " MiB, more than the server's memory budget of " +
                              std::to_string(options_.memory_budget_bytes >> 20) + " MiB");
    }
  }
  FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, Mutate(job_id, [](JobRecord& j) -> ApiStatus {
    if (j.state != JobState::kCreated) {
      return MakeApiError(ApiCode::kFailedPrecondition,
                          "job " + j.id + " is " + std::string(JobStateName(j.state)) + "; only a created job starts");
    }
    j.state = JobState::kQueued;
    return {};
  }));
  {
    std::lock_guard lock(queue_mutex_);
    active_[job_id] = Active{.token = {}, .user_cancel = false, .memory_bytes = need};
    queue_.push_back(job_id);
  }
  queue_cv_.notify_all();
  if (metrics_ != nullptr) metrics_->Add("fracrecon_jobs_started_total", 1);
  return job;
}

ApiResult<JobRecord> JobManager::Cancel(const std::string& job_id) {
  bool running = false;
  {
    std::lock_guard lock(queue_mutex_);
    const auto it = std::find(queue_.begin(), queue_.end(), job_id);
    if (it != queue_.end()) {
      queue_.erase(it);
      active_.erase(job_id);
      queue_cv_.notify_all();  // the head may have changed
    } else {
      running = active_.count(job_id) != 0;
    }
  }
  // Record the request before signalling a running job: signalled first, its
  // stage could end the job as cancelled before this record is written, and
  // the caller whose request succeeded would be told the job "already ended".
  auto recorded = Mutate(job_id, [running](JobRecord& j) -> ApiStatus {
    if (IsTerminal(j.state)) {
      return MakeApiError(ApiCode::kFailedPrecondition,
                          "job " + j.id + " already ended (" + std::string(JobStateName(j.state)) + ")");
    }
    j.cancel_requested = true;
    if (!running) j.state = JobState::kCancelled;
    return {};
  });
  if (recorded.ok() && running) {
    std::lock_guard lock(queue_mutex_);
    if (auto active = active_.find(job_id); active != active_.end()) {
      active->second.user_cancel = true;
      active->second.token.Cancel();
    }
  }
  return recorded;
}

bool JobManager::IsActive(const std::string& job_id) const {
  std::lock_guard lock(queue_mutex_);
  return active_.count(job_id) != 0;
}

void JobManager::Forget(const std::string& job_id) {
  std::lock_guard lock(events_mutex_);
  events_.erase(job_id);
}

void JobManager::SlotLoop() {
  while (true) {
    std::string job_id;
    CancelToken token;
    int64_t memory_bytes = 0;
    {
      std::unique_lock lock(queue_mutex_);
      // FIFO: only the head may start, once its memory estimate fits.
      queue_cv_.wait(lock, [this] { return stopping_ || (!queue_.empty() && Fits(queue_.front())); });
      if (stopping_) return;
      job_id = queue_.front();
      queue_.pop_front();
      token = active_[job_id].token;
      memory_bytes = active_[job_id].memory_bytes;
      memory_reserved_ += memory_bytes;
      ++running_;
    }
    arena_->execute([&] { RunJob(job_id, token); });
    {
      std::lock_guard lock(queue_mutex_);
      active_.erase(job_id);
      memory_reserved_ -= memory_bytes;
      --running_;
    }
    queue_cv_.notify_all();  // the next job may fit now
  }
}

ApiStatus JobManager::RunStage(const JobRecord& job, size_t index, const Progress& progress, StageScratch& scratch) {
  const StageDefinition& stage = stages_[index];
  if (!stage.run) {
    return MakeApiError(ApiCode::kUnimplemented, "stage '" + stage.name +
                                                     "' is not implemented in this engine version: " +
                                                     stage.unavailable_reason);
  }
  FRACRECON_API_ASSIGN_OR_RETURN(std::filesystem::path result_dir, artifacts_.ResultDirectory(job.id));
  StageContext context{job, artifacts_, result_dir, progress, scratch};
  try {
    return stage.run(context);
  } catch (const std::exception& e) {
    return MakeApiError(ApiCode::kInternal, "stage '" + stage.name + "' threw: " + e.what());
  } catch (...) {
    return MakeApiError(ApiCode::kInternal, "stage '" + stage.name + "' threw an unknown exception");
  }
}

void JobManager::RunJob(const std::string& job_id, const CancelToken& token) {
  const auto user_cancelled = [&] {
    std::lock_guard lock(queue_mutex_);
    const auto it = active_.find(job_id);
    return it != active_.end() && it->second.user_cancel;
  };
  // queued/running -> running; a stage left running by a crash starts again.
  auto started = Mutate(job_id, [this](JobRecord& j) -> ApiStatus {
    if (j.state != JobState::kQueued && j.state != JobState::kRunning) {
      return MakeApiError(ApiCode::kFailedPrecondition, "job is " + std::string(JobStateName(j.state)));
    }
    if (j.stages.size() != stages_.size()) {
      return MakeApiError(ApiCode::kFailedPrecondition, "job's stages differ from this server's pipeline");
    }
    for (size_t i = 0; i < stages_.size(); ++i) {
      if (j.stages[i].name != stages_[i].name) {
        return MakeApiError(ApiCode::kFailedPrecondition, "job's stages differ from this server's pipeline");
      }
      if (j.stages[i].state == StageState::kRunning) j.stages[i].state = StageState::kPending;
    }
    j.state = JobState::kRunning;
    return {};
  });
  if (!started.ok()) {
    Log()->warn("job_id={} not run: {}", job_id, started.error().message);
    return;
  }
  JobRecord job = std::move(started).value();
  if (job.cancel_requested) token.Cancel();
  StageScratch scratch;
  const auto t_job = std::chrono::steady_clock::now();

  for (size_t i = 0; i < stages_.size(); ++i) {
    const std::string& name = stages_[i].name;
    if (job.stages[i].state == StageState::kDone) continue;
    if (token.cancelled()) break;
    auto running = Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
      j.stages[i].state = StageState::kRunning;
      j.stages[i].progress = 0.0;
      j.stages[i].start_ms = NowMs();
      j.stages[i].error = {};
      return {};
    });
    if (!running.ok()) return;
    job = std::move(running).value();
    Publish(job, name, StageState::kRunning, 0.0, "stage started");
    Log()->info("job_id={} stage={} started", job_id, name);

    // Progress: events throttled to 1% steps, persisted at most once per interval.
    std::mutex progress_mutex;
    double last_fraction = -1.0;
    auto last_persist = std::chrono::steady_clock::now();
    Progress progress(
        [&](double fraction, std::string_view message) {
          std::lock_guard lock(progress_mutex);
          if (fraction - last_fraction < 0.01 && message.empty()) return;
          last_fraction = fraction;
          Publish(job, name, StageState::kRunning, fraction, std::string(message));
          const auto now = std::chrono::steady_clock::now();
          if (now - last_persist >= options_.progress_persist_interval) {
            last_persist = now;
            (void)Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
              j.stages[i].progress = fraction;
              j.stages[i].message = std::string(message);
              return {};
            });
          }
        },
        token);

    const auto t_stage = std::chrono::steady_clock::now();
    const ApiStatus status = RunStage(job, i, progress, scratch);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_stage).count();
    if (metrics_ != nullptr) {
      metrics_->Add("fracrecon_stage_seconds_total", seconds, "stage=\"" + name + "\"");
      metrics_->Add("fracrecon_stage_runs_total", 1, "stage=\"" + name + "\"");
    }

    if (!status.ok() && token.cancelled()) {
      if (!user_cancelled()) {
        // Shutdown: leave the job resumable, this stage pending.
        (void)Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
          j.stages[i].state = StageState::kPending;
          j.stages[i].progress = 0.0;
          return {};
        });
        Log()->info("job_id={} stage={} interrupted by shutdown; resumable", job_id, name);
        return;
      }
      (void)Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
        j.stages[i].state = StageState::kCancelled;
        j.stages[i].end_ms = NowMs();
        j.state = JobState::kCancelled;
        return {};
      });
      Log()->info("job_id={} stage={} cancelled", job_id, name);
      return;
    }
    if (!status.ok()) {
      const JobFailure failure = FailureOf(status.error(), name);
      (void)Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
        j.stages[i].state = StageState::kFailed;
        j.stages[i].end_ms = NowMs();
        j.stages[i].error = failure;
        j.state = JobState::kFailed;
        j.error = failure;
        return {};
      });
      if (metrics_ != nullptr) metrics_->Add("fracrecon_stage_failures_total", 1, "stage=\"" + name + "\",code=\"" + failure.code + "\"");
      Log()->warn("job_id={} stage={} failed: {}: {}", job_id, name, failure.code, failure.message);
      return;
    }
    (void)artifacts_.RecordStageArtifacts(job_id, name);
    auto done = Mutate(job_id, [&](JobRecord& j) -> ApiStatus {
      j.stages[i].state = StageState::kDone;
      j.stages[i].progress = 1.0;
      j.stages[i].end_ms = NowMs();
      return {};
    });
    if (!done.ok()) return;
    job = std::move(done).value();
    Publish(job, name, StageState::kDone, 1.0, "stage done");
    Log()->info("job_id={} stage={} done in {:.2f} s", job_id, name, seconds);
  }

  if (token.cancelled()) {
    if (!user_cancelled()) return;  // shutdown between stages: resumable
    (void)Mutate(job_id, [](JobRecord& j) -> ApiStatus {
      j.state = JobState::kCancelled;
      return {};
    });
    Log()->info("job_id={} cancelled between stages", job_id);
    return;
  }
  (void)Mutate(job_id, [](JobRecord& j) -> ApiStatus {
    j.state = JobState::kSucceeded;
    return {};
  });
  Log()->info("job_id={} succeeded in {:.2f} s", job_id,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t_job).count());
}

JobEvent JobManager::Snapshot(const JobRecord& job) const {
  JobEvent event;
  event.job_id = job.id;
  event.time_ms = NowMs();
  event.state = job.state;
  event.stage = job.CurrentStage();
  for (const StageRecord& s : job.stages) {
    if (s.name == event.stage) {
      event.stage_state = s.state;
      event.stage_progress = s.progress;
    }
  }
  event.progress = job.Progress();
  event.error = job.error;
  event.snapshot = true;
  std::lock_guard lock(events_mutex_);
  const auto log = events_.find(job.id);
  event.sequence = log == events_.end() ? 0 : log->second.next_sequence - 1;
  return event;
}

void JobManager::Publish(const JobRecord& job, const std::string& stage, StageState stage_state,
                         double stage_progress, const std::string& message) {
  JobEvent event;
  event.job_id = job.id;
  event.time_ms = NowMs();
  event.state = job.state;
  event.stage = stage;
  event.stage_state = stage_state;
  event.stage_progress = stage_progress;
  event.progress = job.Progress();
  if (stage_state == StageState::kRunning && !job.stages.empty()) {
    event.progress += stage_progress / static_cast<double>(job.stages.size());
  }
  event.message = message;
  event.error = job.error;
  {
    std::lock_guard lock(events_mutex_);
    EventLog& log = events_[job.id];
    event.sequence = log.next_sequence++;
    log.events.push_back(event);
    while (static_cast<int>(log.events.size()) > options_.max_events_per_job) log.events.pop_front();
    log.ended = IsTerminal(job.state);
  }
  events_cv_.notify_all();
}

EventBatch JobManager::WaitEvents(const std::string& job_id, int64_t after_sequence,
                                  std::chrono::milliseconds timeout) {
  std::unique_lock lock(events_mutex_);
  const auto has_new = [&] {
    const auto log = events_.find(job_id);
    return log != events_.end() && !log->second.events.empty() &&
           log->second.events.back().sequence > after_sequence;
  };
  events_cv_.wait_for(lock, timeout, has_new);
  EventBatch batch;
  const auto log = events_.find(job_id);
  if (log == events_.end()) return batch;
  for (const JobEvent& e : log->second.events) {
    if (e.sequence > after_sequence) batch.events.push_back(e);
  }
  batch.ended = log->second.ended;
  return batch;
}

}  // namespace fracrecon::server
