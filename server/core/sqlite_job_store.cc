#include "server/core/sqlite_job_store.h"

#include <sqlite3.h>

#include <string>

namespace fracrecon::server {
namespace {

// A prepared statement that finalizes itself.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) { rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  bool ok() const { return rc_ == SQLITE_OK; }
  sqlite3_stmt* get() { return stmt_; }
  void Bind(int i, const std::string& text) {
    sqlite3_bind_text(stmt_, i, text.data(), static_cast<int>(text.size()), SQLITE_TRANSIENT);
  }
  void Bind(int i, int64_t value) { sqlite3_bind_int64(stmt_, i, value); }
  void BindNullIfEmpty(int i, const std::string& text) {
    if (text.empty()) {
      sqlite3_bind_null(stmt_, i);
    } else {
      Bind(i, text);
    }
  }
  int Step() { return sqlite3_step(stmt_); }
  std::string Text(int column) {
    const unsigned char* text = sqlite3_column_text(stmt_, column);
    return text == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(text));
  }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

ApiError SqlError(sqlite3* db, const std::string& what) {
  return MakeApiError(ApiCode::kInternal, "job store: " + what + ": " + sqlite3_errmsg(db));
}

ApiStatus Exec(sqlite3* db, const char* sql) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
    std::string text = message != nullptr ? message : "unknown error";
    sqlite3_free(message);
    return MakeApiError(ApiCode::kInternal, std::string("job store: ") + text);
  }
  return {};
}

// Migration i takes the schema from version i to i + 1.
constexpr const char* kMigrations[] = {
    "CREATE TABLE jobs ("
    "  id TEXT PRIMARY KEY,"
    "  request_id TEXT UNIQUE,"
    "  state TEXT NOT NULL,"
    "  create_ms INTEGER NOT NULL,"
    "  update_ms INTEGER NOT NULL,"
    "  record TEXT NOT NULL);"
    "CREATE INDEX jobs_by_state ON jobs(state, create_ms, id);"
    "CREATE INDEX jobs_by_time ON jobs(create_ms, id);",
    // 2: jobs have an owner; request ids are unique per owner (a rebuild, since
    // SQLite cannot drop the column's UNIQUE constraint). Older jobs get owner ''.
    "CREATE TABLE jobs_v2 ("
    "  id TEXT PRIMARY KEY,"
    "  owner TEXT NOT NULL DEFAULT '',"
    "  request_id TEXT,"
    "  state TEXT NOT NULL,"
    "  create_ms INTEGER NOT NULL,"
    "  update_ms INTEGER NOT NULL,"
    "  record TEXT NOT NULL,"
    "  UNIQUE(owner, request_id));"
    "INSERT INTO jobs_v2(id, owner, request_id, state, create_ms, update_ms, record)"
    "  SELECT id, '', request_id, state, create_ms, update_ms, record FROM jobs;"
    "DROP TABLE jobs;"
    "ALTER TABLE jobs_v2 RENAME TO jobs;"
    "CREATE INDEX jobs_by_state ON jobs(state, create_ms, id);"
    "CREATE INDEX jobs_by_time ON jobs(create_ms, id);"
    "CREATE INDEX jobs_by_owner ON jobs(owner, create_ms, id);",
};
static_assert(std::size(kMigrations) == SqliteJobStore::kSchemaVersion);

// Page token: "<create_ms>:<id>" of the last job of the previous page.
bool ParseToken(const std::string& token, int64_t& create_ms, std::string& id) {
  const size_t colon = token.find(':');
  if (colon == std::string::npos || colon == 0) return false;
  try {
    size_t used = 0;
    create_ms = std::stoll(token.substr(0, colon), &used);
    if (used != colon) return false;
  } catch (const std::exception&) {
    return false;
  }
  id = token.substr(colon + 1);
  return !id.empty();
}

}  // namespace

ApiResult<std::unique_ptr<SqliteJobStore>> SqliteJobStore::Open(const std::filesystem::path& file) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    ApiError error = MakeApiError(ApiCode::kUnavailable, "job store: cannot open " + file.string() + ": " +
                                                             (db ? sqlite3_errmsg(db) : "out of memory"));
    sqlite3_close(db);
    return error;
  }
  std::unique_ptr<SqliteJobStore> store(new SqliteJobStore(db));
  sqlite3_busy_timeout(db, 5000);
  FRACRECON_API_RETURN_IF_ERROR(Exec(db, "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL; PRAGMA foreign_keys=ON;"));
  int version = 0;
  {
    Statement stmt(db, "PRAGMA user_version;");
    if (!stmt.ok() || stmt.Step() != SQLITE_ROW) return SqlError(db, "reading schema version");
    version = sqlite3_column_int(stmt.get(), 0);
  }
  if (version > kSchemaVersion) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "job store " + file.string() + " has schema version " + std::to_string(version) +
                            ", newer than this server's " + std::to_string(kSchemaVersion) + "; upgrade fracrecond");
  }
  for (int v = version; v < kSchemaVersion; ++v) {
    FRACRECON_API_RETURN_IF_ERROR(Exec(db, "BEGIN IMMEDIATE;"));
    ApiStatus status = Exec(db, kMigrations[v]);
    if (status.ok()) {
      const std::string set = "PRAGMA user_version=" + std::to_string(v + 1) + ";";
      status = Exec(db, set.c_str());
    }
    if (!status.ok()) {
      (void)Exec(db, "ROLLBACK;");
      return status.error();
    }
    FRACRECON_API_RETURN_IF_ERROR(Exec(db, "COMMIT;"));
  }
  return store;
}

SqliteJobStore::~SqliteJobStore() { sqlite3_close(db_); }

ApiResult<CreateOutcome> SqliteJobStore::Create(const JobRecord& job) {
  std::lock_guard lock(mutex_);
  if (!job.request_id.empty()) {
    Statement find(db_, "SELECT id FROM jobs WHERE owner = ?1 AND request_id = ?2;");
    find.Bind(1, job.owner);
    find.Bind(2, job.request_id);
    if (find.Step() == SQLITE_ROW) {
      FRACRECON_API_ASSIGN_OR_RETURN(JobRecord existing, GetLocked(find.Text(0)));
      return CreateOutcome{std::move(existing), false};
    }
  }
  Statement insert(db_,
                   "INSERT INTO jobs(id, request_id, state, create_ms, update_ms, record, owner) "
                   "VALUES(?1,?2,?3,?4,?5,?6,?7);");
  if (!insert.ok()) return SqlError(db_, "preparing insert");
  insert.Bind(1, job.id);
  insert.BindNullIfEmpty(2, job.request_id);
  insert.Bind(3, std::string(JobStateName(job.state)));
  insert.Bind(4, job.create_ms);
  insert.Bind(5, job.update_ms);
  insert.Bind(6, JobToJson(job));
  insert.Bind(7, job.owner);
  const int rc = insert.Step();
  if (rc == SQLITE_CONSTRAINT) return MakeApiError(ApiCode::kAlreadyExists, "job " + job.id + " already exists");
  if (rc != SQLITE_DONE) return SqlError(db_, "inserting job " + job.id);
  return CreateOutcome{job, true};
}

ApiResult<JobRecord> SqliteJobStore::GetLocked(const std::string& id) {
  Statement stmt(db_, "SELECT record FROM jobs WHERE id = ?1;");
  if (!stmt.ok()) return SqlError(db_, "preparing get");
  stmt.Bind(1, id);
  const int rc = stmt.Step();
  if (rc == SQLITE_DONE) return MakeApiError(ApiCode::kNotFound, "job " + id + " does not exist");
  if (rc != SQLITE_ROW) return SqlError(db_, "reading job " + id);
  return JobFromJson(stmt.Text(0));
}

ApiResult<JobRecord> SqliteJobStore::Get(const std::string& id) {
  std::lock_guard lock(mutex_);
  return GetLocked(id);
}

ApiStatus SqliteJobStore::Update(const JobRecord& job) {
  std::lock_guard lock(mutex_);
  Statement stmt(db_, "UPDATE jobs SET state = ?2, update_ms = ?3, record = ?4 WHERE id = ?1;");
  if (!stmt.ok()) return SqlError(db_, "preparing update");
  stmt.Bind(1, job.id);
  stmt.Bind(2, std::string(JobStateName(job.state)));
  stmt.Bind(3, job.update_ms);
  stmt.Bind(4, JobToJson(job));
  if (stmt.Step() != SQLITE_DONE) return SqlError(db_, "updating job " + job.id);
  if (sqlite3_changes(db_) == 0) return MakeApiError(ApiCode::kNotFound, "job " + job.id + " does not exist");
  return {};
}

ApiResult<ListPage> SqliteJobStore::List(const ListQuery& query) {
  if (query.page_size < 1 || query.page_size > 1000) {
    return MakeApiError(ApiCode::kInvalidArgument, "page_size: must be in 1..1000");
  }
  int64_t after_ms = -1;
  std::string after_id;
  if (!query.page_token.empty() && !ParseToken(query.page_token, after_ms, after_id)) {
    return MakeApiError(ApiCode::kInvalidArgument, "page_token: not a token this server issued");
  }
  std::string sql = "SELECT record, create_ms, id FROM jobs WHERE (create_ms > ?1 OR (create_ms = ?1 AND id > ?2))";
  if (query.owner) sql += " AND owner = ?4";
  if (!query.states.empty()) {
    sql += " AND state IN (";
    for (size_t i = 0; i < query.states.size(); ++i) sql += (i ? ",?" : "?") + std::to_string(i + 5);
    sql += ")";
  }
  sql += " ORDER BY create_ms, id LIMIT ?3;";
  std::lock_guard lock(mutex_);
  Statement stmt(db_, sql.c_str());
  if (!stmt.ok()) return SqlError(db_, "preparing list");
  stmt.Bind(1, after_ms);
  stmt.Bind(2, after_id);
  stmt.Bind(3, int64_t{query.page_size} + 1);
  if (query.owner) stmt.Bind(4, *query.owner);
  for (size_t i = 0; i < query.states.size(); ++i) {
    stmt.Bind(static_cast<int>(i) + 5, std::string(JobStateName(query.states[i])));
  }
  ListPage page;
  std::string last_token;
  int rc = 0;
  while ((rc = stmt.Step()) == SQLITE_ROW) {
    if (static_cast<int>(page.jobs.size()) == query.page_size) {
      page.next_page_token = last_token;
      break;
    }
    FRACRECON_API_ASSIGN_OR_RETURN(JobRecord job, JobFromJson(stmt.Text(0)));
    last_token = std::to_string(sqlite3_column_int64(stmt.get(), 1)) + ":" + stmt.Text(2);
    page.jobs.push_back(std::move(job));
  }
  if (rc != SQLITE_ROW && rc != SQLITE_DONE) return SqlError(db_, "listing jobs");
  return page;
}

ApiStatus SqliteJobStore::Delete(const std::string& id) {
  std::lock_guard lock(mutex_);
  Statement stmt(db_, "DELETE FROM jobs WHERE id = ?1;");
  stmt.Bind(1, id);
  if (stmt.Step() != SQLITE_DONE) return SqlError(db_, "deleting job " + id);
  if (sqlite3_changes(db_) == 0) return MakeApiError(ApiCode::kNotFound, "job " + id + " does not exist");
  return {};
}

ApiStatus SqliteJobStore::CheckIntegrity() {
  std::lock_guard lock(mutex_);
  Statement stmt(db_, "PRAGMA integrity_check;");
  if (!stmt.ok() || stmt.Step() != SQLITE_ROW) return SqlError(db_, "integrity check");
  const std::string answer = stmt.Text(0);
  if (answer != "ok") return MakeApiError(ApiCode::kDataLoss, "job store integrity check: " + answer);
  return {};
}

}  // namespace fracrecon::server
