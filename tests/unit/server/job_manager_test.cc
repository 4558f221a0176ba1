#include "server/core/job_manager.h"

#include <atomic>
#include <chrono>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/core/local_artifact_store.h"
#include "server/core/sqlite_job_store.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

using namespace std::chrono_literals;

// A stage that blocks until released (or cancelled), counting its runs.
struct Gate {
  std::atomic<int> runs{0};
  std::atomic<bool> open{false};
  StageFunction Function() {
    return [this](StageContext& context) -> ApiStatus {
      ++runs;
      for (int i = 0; i < 2000 && !open; ++i) {  // bounded: at most 20 s
        if (context.progress.cancelled()) return MakeApiError(ApiCode::kCancelled, "cancelled");
        std::this_thread::sleep_for(10ms);
      }
      context.progress.Report(1.0, "gate passed");
      return {};
    };
  }
};

struct Counter {
  std::atomic<int> runs{0};
  StageFunction Function() {
    return [this](StageContext& context) -> ApiStatus {
      ++runs;
      std::ofstream(context.result_dir / ("out" + std::to_string(runs.load()) + ".txt")) << "x";
      return {};
    };
  }
};

class JobManagerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("jobs");
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path() / "data");
  }

  std::string NewJob(JobManager& manager, const std::string& id) {
    JobRecord job;
    job.id = id;
    job.stages = manager.InitialStages();
    job.create_ms = job.update_ms = NowMs();
    EXPECT_TRUE(store_->Create(job).ok());
    return id;
  }

  JobRecord WaitFor(const std::string& id, const std::function<bool(const JobRecord&)>& done) {
    JobRecord job;
    for (int i = 0; i < 1000; ++i) {  // at most 10 s
      job = store_->Get(id).value();
      if (done(job)) return job;
      std::this_thread::sleep_for(10ms);
    }
    ADD_FAILURE() << "job " << id << " stuck in " << JobStateName(job.state);
    return job;
  }
  static bool Ended(const JobRecord& j) { return IsTerminal(j.state); }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
};

TEST_F(JobManagerTest, RunsStagesInOrderAndFailsAnUnimplementedStageByName) {
  Counter a, b;
  JobManager manager(*store_, *artifacts_,
                     {{"ingest", a.Function(), ""}, {"segment", b.Function(), ""}, {"solve", {}, "no solver yet"}});
  ASSERT_TRUE(manager.Start().ok());
  const std::string id = NewJob(manager, "j-1");
  ASSERT_TRUE(manager.Submit(id).ok());
  const JobRecord job = WaitFor(id, Ended);
  EXPECT_EQ(job.state, JobState::kFailed);
  EXPECT_EQ(job.error.code, "UNIMPLEMENTED");
  EXPECT_EQ(job.error.stage, "solve");
  EXPECT_NE(job.error.message.find("no solver yet"), std::string::npos);
  EXPECT_EQ(job.stages[0].state, StageState::kDone);
  EXPECT_EQ(job.stages[1].state, StageState::kDone);
  EXPECT_EQ(job.stages[2].state, StageState::kFailed);
  EXPECT_EQ(a.runs, 1);
  EXPECT_EQ(b.runs, 1);
  // Artifacts are attributed to the stage that wrote them.
  auto artifacts = artifacts_->ListArtifacts(id);
  ASSERT_TRUE(artifacts.ok());
  ASSERT_EQ(artifacts->size(), 1u);
  EXPECT_EQ((*artifacts)[0].stage, "ingest");
  // The event log tells the same story, ending in the failed state.
  // The store is updated just before the event is published (both under the
  // manager's lock, which this reader does not take): wait for the last event.
  EventBatch events = manager.WaitEvents(id, 0, 0ms);
  for (int i = 0; i < 100 && !events.ended; ++i) {
    const int64_t after = events.events.empty() ? 0 : events.events.back().sequence;
    const EventBatch more = manager.WaitEvents(id, after, 100ms);
    events.events.insert(events.events.end(), more.events.begin(), more.events.end());
    events.ended = more.ended;
  }
  ASSERT_FALSE(events.events.empty());
  EXPECT_TRUE(events.ended);
  EXPECT_EQ(events.events.back().state, JobState::kFailed);
  int64_t last = 0;
  for (const JobEvent& e : events.events) {
    EXPECT_GT(e.sequence, last);
    last = e.sequence;
  }
}

TEST_F(JobManagerTest, CancelStopsARunningJobBeforeTheNextStage) {
  Gate gate;
  Counter after;
  JobManager manager(*store_, *artifacts_, {{"ingest", gate.Function(), ""}, {"segment", after.Function(), ""}});
  ASSERT_TRUE(manager.Start().ok());
  const std::string id = NewJob(manager, "j-1");
  ASSERT_TRUE(manager.Submit(id).ok());
  WaitFor(id, [](const JobRecord& j) { return j.stages[0].state == StageState::kRunning; });
  auto cancelled = manager.Cancel(id);
  ASSERT_TRUE(cancelled.ok());
  EXPECT_TRUE(cancelled->cancel_requested);
  const auto t0 = std::chrono::steady_clock::now();
  const JobRecord job = WaitFor(id, Ended);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 2s);  // the "within a second or two"
  EXPECT_EQ(job.state, JobState::kCancelled);
  EXPECT_EQ(job.stages[0].state, StageState::kCancelled);
  EXPECT_EQ(after.runs, 0);
  EXPECT_EQ(manager.Cancel(id).error().code, ApiCode::kFailedPrecondition);
}

TEST_F(JobManagerTest, CancelBetweenStagesSkipsTheRest) {
  Gate gate;
  Counter after;
  JobManager manager(*store_, *artifacts_, {{"ingest", gate.Function(), ""}, {"segment", after.Function(), ""}});
  ASSERT_TRUE(manager.Start().ok());
  const std::string id = NewJob(manager, "j-1");
  ASSERT_TRUE(manager.Submit(id).ok());
  WaitFor(id, [](const JobRecord& j) { return j.stages[0].state == StageState::kRunning; });
  // The stage ignores the cancel and finishes; the job stops at the boundary.
  gate.open = true;
  ASSERT_TRUE(manager.Cancel(id).ok());
  const JobRecord job = WaitFor(id, Ended);
  EXPECT_EQ(job.state, JobState::kCancelled);
  EXPECT_EQ(after.runs, 0);
}

TEST_F(JobManagerTest, JobsBeyondTheLimitQueueInOrder) {
  Gate gate;
  JobManager manager(*store_, *artifacts_, {{"ingest", gate.Function(), ""}}, {.max_concurrent_jobs = 1});
  ASSERT_TRUE(manager.Start().ok());
  const std::string first = NewJob(manager, "j-1");
  const std::string second = NewJob(manager, "j-2");
  const std::string third = NewJob(manager, "j-3");
  for (const auto& id : {first, second, third}) ASSERT_TRUE(manager.Submit(id).ok());
  WaitFor(first, [](const JobRecord& j) { return j.state == JobState::kRunning; });
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(store_->Get(second)->state, JobState::kQueued);
  EXPECT_EQ(gate.runs, 1);
  // A queued job cancels at once.
  EXPECT_EQ(manager.Cancel(third)->state, JobState::kCancelled);
  gate.open = true;
  EXPECT_EQ(WaitFor(first, Ended).state, JobState::kSucceeded);
  EXPECT_EQ(WaitFor(second, Ended).state, JobState::kSucceeded);
  EXPECT_EQ(gate.runs, 2);
}

TEST_F(JobManagerTest, RestartResumesFromTheLastFinishedStage) {
  Counter first_stage;
  Gate blocking;
  std::string id;
  {
    JobManager manager(*store_, *artifacts_,
                       {{"ingest", first_stage.Function(), ""}, {"segment", blocking.Function(), ""}});
    ASSERT_TRUE(manager.Start().ok());
    id = NewJob(manager, "j-1");
    ASSERT_TRUE(manager.Submit(id).ok());
    WaitFor(id, [](const JobRecord& j) { return j.stages[1].state == StageState::kRunning; });
    manager.Shutdown();  // the server stops mid-stage
  }
  JobRecord interrupted = store_->Get(id).value();
  EXPECT_EQ(interrupted.state, JobState::kRunning);
  EXPECT_EQ(interrupted.stages[0].state, StageState::kDone);
  EXPECT_EQ(interrupted.stages[1].state, StageState::kPending);
  EXPECT_EQ(first_stage.runs, 1);

  Counter second_stage;
  JobManager restarted(*store_, *artifacts_,
                       {{"ingest", first_stage.Function(), ""}, {"segment", second_stage.Function(), ""}});
  ASSERT_TRUE(restarted.Start().ok());
  const JobRecord job = WaitFor(id, Ended);
  EXPECT_EQ(job.state, JobState::kSucceeded);
  EXPECT_EQ(first_stage.runs, 1);  // not re-run
  EXPECT_EQ(second_stage.runs, 1);
}

TEST_F(JobManagerTest, ACrashedRunningStageRunsAgain) {
  // A record as a killed server leaves it: state running, a stage running.
  Counter a, b;
  JobManager manager(*store_, *artifacts_, {{"ingest", a.Function(), ""}, {"segment", b.Function(), ""}});
  JobRecord job;
  job.id = "j-crash";
  job.state = JobState::kRunning;
  job.stages = manager.InitialStages();
  job.stages[0].state = StageState::kDone;
  job.stages[1].state = StageState::kRunning;
  ASSERT_TRUE(store_->Create(job).ok());
  ASSERT_TRUE(manager.Start().ok());
  EXPECT_EQ(WaitFor(job.id, Ended).state, JobState::kSucceeded);
  EXPECT_EQ(a.runs, 0);
  EXPECT_EQ(b.runs, 1);
}

TEST_F(JobManagerTest, AThrowingStageFailsTheJobAsInternal) {
  JobManager manager(*store_, *artifacts_,
                     {{"ingest", [](StageContext&) -> ApiStatus { throw std::runtime_error("boom"); }, ""}});
  ASSERT_TRUE(manager.Start().ok());
  const std::string id = NewJob(manager, "j-1");
  ASSERT_TRUE(manager.Submit(id).ok());
  const JobRecord job = WaitFor(id, Ended);
  EXPECT_EQ(job.state, JobState::kFailed);
  EXPECT_EQ(job.error.code, "INTERNAL");
  EXPECT_NE(job.error.message.find("boom"), std::string::npos);
}

// A job with a committed fractured series of n x n x n voxels.
JobRecord WithSeries(JobRecord job, int n) {
  job.SeriesFor(SeriesRole::kFractured) =
      SeriesRecord{.role = SeriesRole::kFractured, .committed = true, .dimensions = {n, n, n}};
  return job;
}

TEST_F(JobManagerTest, MemoryBudgetQueuesJobsThatDoNotFitAndRefusesOnesThatNeverWill) {
  Gate gate;
  // 100^3 voxels x 1 byte = 1e6 bytes per job; a budget of 1.5e6 fits one at a time.
  JobManager manager(*store_, *artifacts_, {{"ingest", gate.Function(), ""}},
                     {.max_concurrent_jobs = 2, .memory_budget_bytes = 1'500'000, .bytes_per_voxel = 1.0});
  EXPECT_EQ(EstimateJobMemory(WithSeries(JobRecord{}, 100), 1.0), 1'000'000);
  ASSERT_TRUE(manager.Start().ok());
  for (const char* id : {"j-a", "j-b", "j-big"}) {
    JobRecord job;
    job.id = id;
    job.stages = manager.InitialStages();
    job.create_ms = job.update_ms = NowMs();
    ASSERT_TRUE(store_->Create(WithSeries(job, std::string(id) == "j-big" ? 200 : 100)).ok());
  }
  // 8e6 bytes can never fit: refused, and the job stays created.
  auto big = manager.Submit("j-big");
  ASSERT_FALSE(big.ok());
  EXPECT_EQ(big.error().code, ApiCode::kResourceExhausted);
  EXPECT_NE(big.error().message.find("memory budget"), std::string::npos);
  EXPECT_EQ(store_->Get("j-big")->state, JobState::kCreated);

  ASSERT_TRUE(manager.Submit("j-a").ok());
  WaitFor("j-a", [](const JobRecord& j) { return j.state == JobState::kRunning; });
  ASSERT_TRUE(manager.Submit("j-b").ok());
  // A slot is free, but j-b does not fit beside j-a: it waits, queued.
  EXPECT_EQ(manager.memory_reserved(), 1'000'000);
  EXPECT_EQ(store_->Get("j-b")->state, JobState::kQueued);
  gate.open = true;
  EXPECT_EQ(WaitFor("j-a", Ended).state, JobState::kSucceeded);
  EXPECT_EQ(WaitFor("j-b", Ended).state, JobState::kSucceeded);
  EXPECT_EQ(gate.runs, 2);
  manager.Shutdown();  // joins the slots: every reservation is released
  EXPECT_EQ(manager.memory_reserved(), 0);
}

}  // namespace
}  // namespace fracrecon::server
