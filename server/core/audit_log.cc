#include "server/core/audit_log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "server/core/job.h"
#include "server/core/status_table.h"

namespace fracrecon::server {

ApiResult<std::unique_ptr<AuditLog>> AuditLog::Open(const std::filesystem::path& file) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
  if (fd < 0) {
    return MakeApiError(ApiCode::kUnavailable,
                        "audit log: cannot open " + file.string() + ": " + std::strerror(errno));
  }
  return std::unique_ptr<AuditLog>(new AuditLog(fd));
}

AuditLog::~AuditLog() { ::close(fd_); }

void AuditLog::Record(const Caller& caller, std::string_view action, std::string_view job_id, ApiCode outcome,
                      std::string_view detail) {
  nlohmann::json line{
      {"time_ms", NowMs()},
      {"principal", caller.name},
      {"action", action},
      {"job_id", job_id},
      {"outcome", outcome == ApiCode::kOk ? std::string_view("OK") : StatusFor(outcome).name}};
  if (!caller.peer.empty()) line["peer"] = caller.peer;
  if (!detail.empty()) line["detail"] = detail;
  // Invalid UTF-8 (a hostile job id) is replaced, never thrown.
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::lock_guard lock(mutex_);
  // One write() per line: with O_APPEND lines never interleave.
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd_, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      spdlog::error("audit log: write failed: {}", std::strerror(errno));
      return;
    }
    done += static_cast<size_t>(n);
  }
  if (::fdatasync(fd_) != 0) spdlog::error("audit log: fdatasync failed: {}", std::strerror(errno));
}

}  // namespace fracrecon::server
