#include "server/core/json_log.h"

#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/sink.h>
#include <spdlog/spdlog.h>

namespace fracrecon::server {
namespace {

// The %j flag: the message payload as a quoted JSON string. spdlog's own
// pattern flags do not escape, so one message with a quote would break the line.
class JsonMessageFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& message, const std::tm&, spdlog::memory_buf_t& dest) override {
    const std::string quoted = nlohmann::json(std::string(message.payload.data(), message.payload.size()))
                                   .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    dest.append(quoted.data(), quoted.data() + quoted.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JsonMessageFlag>(); }
};

// Logger names are ours ("dicom", "default"...), level names spdlog's: neither needs escaping.
constexpr char kJsonPattern[] = R"({"time":"%Y-%m-%dT%H:%M:%S.%eZ","level":"%l","logger":"%n","thread":%t,"msg":%j})";

std::unique_ptr<spdlog::formatter> MakeFormatter(LogFormat format) {
  if (format == LogFormat::kText) return std::make_unique<spdlog::pattern_formatter>();
  auto formatter = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
  formatter->add_flag<JsonMessageFlag>('j').set_pattern(kJsonPattern);
  return formatter;
}

}  // namespace

bool ParseLogFormat(std::string_view name, LogFormat& format) {
  if (name == "text") {
    format = LogFormat::kText;
    return true;
  }
  if (name == "json") {
    format = LogFormat::kJson;
    return true;
  }
  return false;
}

void ApplyLogFormat(spdlog::logger& logger, LogFormat format) {
  for (const auto& sink : logger.sinks()) sink->set_formatter(MakeFormatter(format));
}

void ApplyLogFormatEverywhere(LogFormat format) {
  spdlog::set_formatter(MakeFormatter(format));
}

}  // namespace fracrecon::server
