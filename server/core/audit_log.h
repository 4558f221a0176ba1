// The append-only audit log: one JSON line per operation on a job (who, what,
// which job, outcome), written with O_APPEND and fdatasync before the call
// returns. It names principals, job ids, actions and artifact paths, never
// patient data nor uploaded file names. Rotation is left to the operator
// (copytruncate is not safe; rename and restart, or logrotate with `create`).
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "server/core/api_error.h"
#include "server/core/caller.h"

namespace fracrecon::server {

class AuditLog {
 public:
  // Opens (creates) the file for appending.
  static ApiResult<std::unique_ptr<AuditLog>> Open(const std::filesystem::path& file);
  ~AuditLog();
  AuditLog(const AuditLog&) = delete;
  AuditLog& operator=(const AuditLog&) = delete;

  // {"time_ms":..,"principal":..,"peer":..,"action":..,"job_id":..,"outcome":"OK"|code,"detail":..}
  void Record(const Caller& caller, std::string_view action, std::string_view job_id, ApiCode outcome,
              std::string_view detail = {});

 private:
  explicit AuditLog(int fd) : fd_(fd) {}
  int fd_;
  std::mutex mutex_;
};

}  // namespace fracrecon::server
