// --log-format json: each line one JSON object whose "msg" is the message,
// escaped (quotes, newlines, invalid UTF-8), with level, logger name and an
// ISO-8601 UTC time; text format is spdlog's default again.
#include "server/core/json_log.h"

#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

namespace fracrecon::server {
namespace {

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(JsonLog, EveryLineIsOneJsonObjectWithTheMessageEscaped) {
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  spdlog::logger logger("dicom", sink);
  ApplyLogFormat(logger, LogFormat::kJson);
  logger.warn("instance refused: \"quoted\"\nsecond line \\ tab\t");
  logger.error("bytes {}", std::string("\xff\xfe ok"));
  logger.flush();

  const std::vector<std::string> lines = Lines(out.str());
  ASSERT_EQ(lines.size(), 2u) << out.str();
  const nlohmann::json first = nlohmann::json::parse(lines[0]);
  EXPECT_EQ(first["msg"], "instance refused: \"quoted\"\nsecond line \\ tab\t");
  EXPECT_EQ(first["level"], "warning");
  EXPECT_EQ(first["logger"], "dicom");
  EXPECT_TRUE(first["thread"].is_number_integer());
  const std::string time = first["time"];
  ASSERT_EQ(time.size(), 24u) << time;  // 2026-12-13T18:00:00.123Z
  EXPECT_EQ(time[10], 'T');
  EXPECT_EQ(time.back(), 'Z');
  const nlohmann::json second = nlohmann::json::parse(lines[1]);
  EXPECT_EQ(second["level"], "error");
  EXPECT_EQ(second["msg"], "bytes \xEF\xBF\xBD\xEF\xBF\xBD ok");  // invalid bytes replaced by U+FFFD

  out.str("");
  ApplyLogFormat(logger, LogFormat::kText);
  logger.info("plain");
  logger.flush();
  EXPECT_EQ(out.str().find('{'), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("[info] plain"), std::string::npos) << out.str();
}

TEST(JsonLog, ParsesOnlyTheTwoNames) {
  LogFormat format = LogFormat::kText;
  EXPECT_TRUE(ParseLogFormat("json", format));
  EXPECT_EQ(format, LogFormat::kJson);
  EXPECT_TRUE(ParseLogFormat("text", format));
  EXPECT_EQ(format, LogFormat::kText);
  EXPECT_FALSE(ParseLogFormat("JSON ", format));
  EXPECT_EQ(format, LogFormat::kText);
}

}  // namespace
}  // namespace fracrecon::server
