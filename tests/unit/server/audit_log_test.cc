#include "server/core/audit_log.h"

#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

std::vector<nlohmann::json> ReadLines(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

TEST(AuditLog, AppendsOneJsonLinePerRecordAcrossReopen) {
  testing::TempDir dir("audit");
  const auto file = dir / "audit.log";
  {
    auto log = AuditLog::Open(file);
    ASSERT_TRUE(log.ok()) << log.error().message;
    (*log)->Record(Caller{.name = "alice", .admin = false, .peer = "ipv4:127.0.0.1:1"}, "job.create", "j-1",
                   ApiCode::kOk);
    (*log)->Record(Caller{.name = "bob", .admin = false, .peer = ""}, "job.read", "j-1", ApiCode::kNotFound);
  }
  {
    auto log = AuditLog::Open(file);
    ASSERT_TRUE(log.ok());
    (*log)->Record(Caller{}, "job.delete", "j-\xff", ApiCode::kOk, "detail");  // invalid UTF-8 is replaced
  }
  const auto lines = ReadLines(file);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0]["principal"], "alice");
  EXPECT_EQ(lines[0]["action"], "job.create");
  EXPECT_EQ(lines[0]["job_id"], "j-1");
  EXPECT_EQ(lines[0]["outcome"], "OK");
  EXPECT_EQ(lines[0]["peer"], "ipv4:127.0.0.1:1");
  EXPECT_EQ(lines[1]["principal"], "bob");
  EXPECT_EQ(lines[1]["outcome"], "NOT_FOUND");
  EXPECT_FALSE(lines[1].contains("peer"));
  EXPECT_EQ(lines[2]["principal"], "anonymous");
  EXPECT_EQ(lines[2]["detail"], "detail");
  EXPECT_LE(lines[0]["time_ms"].get<int64_t>(), lines[2]["time_ms"].get<int64_t>());
}

}  // namespace
}  // namespace fracrecon::server
