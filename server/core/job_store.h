// Where job records live. The embedded default is SQLite (sqlite_job_store.h);
// a scale-out deployment implements this against PostgreSQL with leased claims
// (ARCHITECTURE §7). Implementations are thread-safe.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "server/core/api_error.h"
#include "server/core/job.h"

namespace fracrecon::server {

struct CreateOutcome {
  JobRecord job = {};
  bool created = false;  // false: request_id existed and `job` is the earlier one
};

struct ListQuery {
  std::vector<JobState> states = {};  // empty = all
  std::optional<std::string> owner = {};  // nullopt = every owner's jobs
  int page_size = 50;            // 1..1000
  std::string page_token = {};        // opaque, from ListPage::next_page_token
};

struct ListPage {
  std::vector<JobRecord> jobs = {};  // by creation time, then id
  std::string next_page_token = {};  // empty on the last page
};

class JobStore {
 public:
  virtual ~JobStore() = default;
  // Inserts `job`; when a job of the same owner with the same non-empty
  // request_id exists, returns that one with created = false (idempotent create).
  virtual ApiResult<CreateOutcome> Create(const JobRecord& job) = 0;
  virtual ApiResult<JobRecord> Get(const std::string& id) = 0;
  // Replaces the record; kNotFound if absent. Durable when it returns.
  virtual ApiStatus Update(const JobRecord& job) = 0;
  virtual ApiResult<ListPage> List(const ListQuery& query) = 0;
  virtual ApiStatus Delete(const std::string& id) = 0;
};

}  // namespace fracrecon::server
