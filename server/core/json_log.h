// --log-format json: every spdlog line becomes one JSON object
// {"time":"2026-12-13T18:00:00.123Z","level":"info","logger":"dicom","thread":123,"msg":"..."}
// for log shippers (Loki, Elasticsearch, Cloud Logging). The message is
// escaped as a JSON string (quotes, control characters; invalid UTF-8 is
// replaced by U+FFFD rather than breaking the line).
#pragma once

#include <string_view>

#include <spdlog/logger.h>

namespace fracrecon::server {

enum class LogFormat { kText, kJson };

// "text" or "json" into `format`; false (format untouched) for anything else.
bool ParseLogFormat(std::string_view name, LogFormat& format);

// Sets the formatter of `logger`'s sinks (JSON lines or spdlog's default text).
void ApplyLogFormat(spdlog::logger& logger, LogFormat format);

// Sets it on every registered logger and on those registered later
// (spdlog::set_formatter); loggers cloned from the default share its sinks.
void ApplyLogFormatEverywhere(LogFormat format);

}  // namespace fracrecon::server
