#include "server/core/sqlite_job_store.h"

#include <sqlite3.h>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

JobRecord MakeJob(const std::string& id, const std::string& request_id, int64_t create_ms) {
  JobRecord job;
  job.id = id;
  job.request_id = request_id;
  job.create_ms = job.update_ms = create_ms;
  job.stages = {StageRecord{.name = "ingest"}, StageRecord{.name = "segment"}};
  job.parameters.segment.sensitivity = 0.7;
  return job;
}

TEST(SqliteJobStore, CreateIsIdempotentByRequestId) {
  testing::TempDir dir("store");
  auto store = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(store.ok()) << store.error().message;
  auto first = (*store)->Create(MakeJob("j-1", "req-a", 10));
  ASSERT_TRUE(first.ok());
  EXPECT_TRUE(first->created);
  auto again = (*store)->Create(MakeJob("j-2", "req-a", 11));
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->created);
  EXPECT_EQ(again->job.id, "j-1");
  // Jobs without a request id never collide.
  EXPECT_TRUE((*store)->Create(MakeJob("j-3", "", 12))->created);
  EXPECT_TRUE((*store)->Create(MakeJob("j-4", "", 13))->created);
  auto duplicate = (*store)->Create(MakeJob("j-3", "", 14));
  ASSERT_FALSE(duplicate.ok());
  EXPECT_EQ(duplicate.error().code, ApiCode::kAlreadyExists);
}

TEST(SqliteJobStore, UpdatesPersistAcrossReopen) {
  testing::TempDir dir("store");
  {
    auto store = SqliteJobStore::Open(dir / "jobs.db");
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE((*store)->Create(MakeJob("j-1", "r", 10)).ok());
    JobRecord job = (*store)->Get("j-1").value();
    job.state = JobState::kRunning;
    job.stages[0].state = StageState::kDone;
    job.stages[1].progress = 0.25;
    job.SeriesFor(SeriesRole::kFractured) = SeriesRecord{.role = SeriesRole::kFractured, .committed = true,
                                                         .files = 12, .bytes = 4096,
                                                         .series_instance_uid = "1.2.3",
                                                         .dimensions = {32, 30, 12},
                                                         .spacing_mm = {0.5, 0.5, 1.25}, .warnings = {"w"}};
    ASSERT_TRUE((*store)->Update(job).ok());
  }
  auto reopened = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(reopened.ok());
  auto job = (*reopened)->Get("j-1");
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->state, JobState::kRunning);
  EXPECT_EQ(job->stages[0].state, StageState::kDone);
  EXPECT_DOUBLE_EQ(job->stages[1].progress, 0.25);
  ASSERT_NE(job->FindSeries(SeriesRole::kFractured), nullptr);
  EXPECT_EQ(job->FindSeries(SeriesRole::kFractured)->dimensions[2], 12);
  EXPECT_DOUBLE_EQ(job->FindSeries(SeriesRole::kFractured)->spacing_mm[2], 1.25);
  EXPECT_DOUBLE_EQ(job->parameters.segment.sensitivity.value(), 0.7);
  EXPECT_FALSE(job->parameters.segment.min_seed_mm3.has_value());
  EXPECT_TRUE((*reopened)->CheckIntegrity().ok());
}

TEST(SqliteJobStore, UsesWalAndRecordsSchemaVersion) {
  testing::TempDir dir("store");
  ASSERT_TRUE(SqliteJobStore::Open(dir / "jobs.db").ok());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "jobs.db").c_str(), &db), SQLITE_OK);
  auto query_text = [&](const char* sql) {
    sqlite3_stmt* stmt = nullptr;
    sqlite3_prepare_v2(db, sql, -1, &stmt, nullptr);
    std::string value;
    if (sqlite3_step(stmt) == SQLITE_ROW) value = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
    sqlite3_finalize(stmt);
    return value;
  };
  EXPECT_EQ(query_text("PRAGMA journal_mode;"), "wal");
  EXPECT_EQ(query_text("PRAGMA user_version;"), std::to_string(SqliteJobStore::kSchemaVersion));
  // A database from a newer server is refused, not written.
  sqlite3_exec(db, "PRAGMA user_version=99;", nullptr, nullptr, nullptr);
  sqlite3_close(db);
  auto newer = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_FALSE(newer.ok());
  EXPECT_EQ(newer.error().code, ApiCode::kFailedPrecondition);
}

TEST(SqliteJobStore, ListsPagesInCreationOrderWithStateFilter) {
  testing::TempDir dir("store");
  auto store = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(store.ok());
  for (int i = 0; i < 7; ++i) {
    JobRecord job = MakeJob("j-" + std::to_string(i), "", 100 + i / 2);  // ties in create_ms
    job.state = i % 2 == 0 ? JobState::kFailed : JobState::kCreated;
    ASSERT_TRUE((*store)->Create(job).ok());
  }
  std::vector<std::string> seen;
  ListQuery query{.states = {}, .page_size = 3, .page_token = ""};
  for (int pages = 0; pages < 10; ++pages) {
    auto page = (*store)->List(query);
    ASSERT_TRUE(page.ok()) << page.error().message;
    EXPECT_LE(page->jobs.size(), 3u);
    for (const JobRecord& j : page->jobs) seen.push_back(j.id);
    if (page->next_page_token.empty()) break;
    query.page_token = page->next_page_token;
  }
  EXPECT_EQ(seen, (std::vector<std::string>{"j-0", "j-1", "j-2", "j-3", "j-4", "j-5", "j-6"}));
  auto failed = (*store)->List({.states = {JobState::kFailed}, .page_size = 100, .page_token = ""});
  ASSERT_TRUE(failed.ok());
  EXPECT_EQ(failed->jobs.size(), 4u);
  for (const JobRecord& j : failed->jobs) EXPECT_EQ(j.state, JobState::kFailed);
  auto bad = (*store)->List({.states = {}, .page_size = 3, .page_token = "garbage"});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ApiCode::kInvalidArgument);
}

TEST(SqliteJobStore, DeleteRemovesTheJob) {
  testing::TempDir dir("store");
  auto store = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(store.ok());
  ASSERT_TRUE((*store)->Create(MakeJob("j-1", "r", 1)).ok());
  ASSERT_TRUE((*store)->Delete("j-1").ok());
  EXPECT_EQ((*store)->Get("j-1").error().code, ApiCode::kNotFound);
  EXPECT_EQ((*store)->Delete("j-1").error().code, ApiCode::kNotFound);
  // The request id is free again.
  EXPECT_TRUE((*store)->Create(MakeJob("j-2", "r", 2))->created);
}

TEST(SqliteJobStore, RequestIdsAreScopedToTheOwnerAndListsFilterByOwner) {
  testing::TempDir dir("store");
  auto store = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(store.ok());
  JobRecord alice = MakeJob("j-a", "same", 1);
  alice.owner = "alice";
  JobRecord bob = MakeJob("j-b", "same", 2);
  bob.owner = "bob";
  ASSERT_TRUE((*store)->Create(alice)->created);
  // The same request id from another owner is a new job, not alice's.
  auto created = (*store)->Create(bob);
  ASSERT_TRUE(created.ok());
  EXPECT_TRUE(created->created);
  EXPECT_EQ(created->job.id, "j-b");
  JobRecord alice_again = MakeJob("j-c", "same", 3);
  alice_again.owner = "alice";
  EXPECT_EQ((*store)->Create(alice_again)->job.id, "j-a");
  EXPECT_EQ((*store)->Get("j-b")->owner, "bob");
  auto bobs = (*store)->List({.states = {}, .owner = "bob", .page_size = 10, .page_token = ""});
  ASSERT_TRUE(bobs.ok());
  ASSERT_EQ(bobs->jobs.size(), 1u);
  EXPECT_EQ(bobs->jobs[0].id, "j-b");
  auto all = (*store)->List({.states = {}, .owner = std::nullopt, .page_size = 10, .page_token = ""});
  EXPECT_EQ(all->jobs.size(), 2u);
}

TEST(SqliteJobStore, MigratesAVersionOneDatabaseKeepingItsJobs) {
  testing::TempDir dir("store");
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "jobs.db").c_str(), &db), SQLITE_OK);
  // The schema of version 1 with one job in it.
  const std::string record = JobToJson(MakeJob("j-old", "req-old", 5));
  const std::string sql =
      "CREATE TABLE jobs (id TEXT PRIMARY KEY, request_id TEXT UNIQUE, state TEXT NOT NULL,"
      " create_ms INTEGER NOT NULL, update_ms INTEGER NOT NULL, record TEXT NOT NULL);"
      "INSERT INTO jobs VALUES('j-old', 'req-old', 'created', 5, 5, '" +
      record +
      "');"
      "PRAGMA user_version=1;";
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  auto store = SqliteJobStore::Open(dir / "jobs.db");
  ASSERT_TRUE(store.ok()) << store.error().message;
  auto job = (*store)->Get("j-old");
  ASSERT_TRUE(job.ok());
  EXPECT_EQ(job->request_id, "req-old");
  EXPECT_EQ(job->owner, "");
  auto page = (*store)->List({.states = {}, .owner = "", .page_size = 10, .page_token = ""});
  ASSERT_TRUE(page.ok());
  EXPECT_EQ(page->jobs.size(), 1u);
  EXPECT_TRUE((*store)->CheckIntegrity().ok());
}

}  // namespace
}  // namespace fracrecon::server
