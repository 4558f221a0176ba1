// JobStore on one SQLite database file: WAL journal, synchronous=FULL (a write
// is on disk when Update returns), schema version in PRAGMA user_version with
// forward migrations in Open. One connection behind a mutex: the service's
// write rate (a few updates per stage) is far below what that serialises.
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>

#include "server/core/job_store.h"

struct sqlite3;

namespace fracrecon::server {

class SqliteJobStore final : public JobStore {
 public:
  static constexpr int kSchemaVersion = 2;

  // Opens or creates the database; migrates an older schema; refuses a newer one
  // (kFailedPrecondition) so an old binary never writes a newer database.
  static ApiResult<std::unique_ptr<SqliteJobStore>> Open(const std::filesystem::path& file);
  ~SqliteJobStore() override;

  ApiResult<CreateOutcome> Create(const JobRecord& job) override;
  ApiResult<JobRecord> Get(const std::string& id) override;
  ApiStatus Update(const JobRecord& job) override;
  ApiResult<ListPage> List(const ListQuery& query) override;
  ApiStatus Delete(const std::string& id) override;

  // PRAGMA integrity_check == "ok".
  ApiStatus CheckIntegrity();

 private:
  explicit SqliteJobStore(sqlite3* db) : db_(db) {}
  ApiResult<JobRecord> GetLocked(const std::string& id);
  sqlite3* db_;
  std::mutex mutex_;
};

}  // namespace fracrecon::server
