// Retention through the service core: finished jobs past the age go with
// their artifacts; younger, unfinished and other jobs stay.
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/core/audit_log.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sqlite_job_store.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

using namespace std::chrono_literals;

TEST(Retention, DeletesOnlyFinishedJobsOlderThanTheAge) {
  testing::TempDir dir("retention");
  auto store = std::move(SqliteJobStore::Open(dir / "jobs.db")).value();
  LocalArtifactStore artifacts(dir / "data");
  Metrics metrics;
  JobManager manager(*store, artifacts,
                     {StageDefinition{.name = "only", .run = {}, .unavailable_reason = "test"}},
                     {.max_concurrent_jobs = 1}, &metrics);
  auto audit = std::move(AuditLog::Open(dir / "audit.log")).value();
  ReconstructionService service(*store, artifacts, manager, metrics, audit.get());
  const int64_t now = 1'000'000'000'000;
  const int64_t day = 24 * 3600 * 1000;
  auto add = [&](const std::string& id, JobState state, int64_t age_days) {
    JobRecord job;
    job.id = id;
    job.owner = "alice";
    job.state = state;
    job.create_ms = job.update_ms = now - age_days * day;
    ASSERT_TRUE(store->Create(job).ok());
    ASSERT_TRUE(artifacts.ResultDirectory(id).ok());
  };
  add("j-old-done", JobState::kSucceeded, 40);
  add("j-old-failed", JobState::kFailed, 31);
  add("j-old-cancelled", JobState::kCancelled, 90);
  add("j-young-done", JobState::kSucceeded, 29);
  add("j-old-created", JobState::kCreated, 100);  // never started: the owner may still upload
  auto deleted = service.DeleteExpired(now, 30 * 24h);
  ASSERT_TRUE(deleted.ok()) << deleted.error().message;
  EXPECT_EQ(deleted.value(), 3);
  for (const char* gone : {"j-old-done", "j-old-failed", "j-old-cancelled"}) {
    EXPECT_EQ(store->Get(gone).error().code, ApiCode::kNotFound) << gone;
  }
  EXPECT_TRUE(store->Get("j-young-done").ok());
  EXPECT_TRUE(store->Get("j-old-created").ok());
  EXPECT_EQ(service.DeleteExpired(now, 30 * 24h).value(), 0);
  std::ifstream in(dir / "audit.log");
  int lines = 0;
  for (std::string line; std::getline(in, line);) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["principal"], "retention");
    EXPECT_EQ(j["action"], "job.delete");
    ++lines;
  }
  EXPECT_EQ(lines, 3);
}

}  // namespace
}  // namespace fracrecon::server
