#include "server/core/server_config.h"

#include <fstream>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

TEST(ServerConfig, FileSetsTheKeysItNamesAndKeepsTheRest) {
  testing::TempDir dir("config");
  std::ofstream(dir / "c.json") << R"({"grpc-port": 6000, "dicom_allow": ["PACS1", "PACS2"], "no-auth": true,
                                       "tls_cert": "/etc/c.pem", "retention_days": 30, "memory-budget-mib": 4096})";
  ServerConfig config;
  ASSERT_TRUE(LoadConfigFile(dir / "c.json", config).ok());
  EXPECT_EQ(config.grpc_port, 6000);
  EXPECT_EQ(config.dicom_allow, (std::vector<std::string>{"PACS1", "PACS2"}));
  EXPECT_TRUE(config.no_auth);
  EXPECT_EQ(config.tls_cert, "/etc/c.pem");
  EXPECT_EQ(config.retention_days, 30);
  EXPECT_EQ(config.memory_budget_mib, 4096);
  EXPECT_EQ(config.http_port, 8080);  // untouched default
  EXPECT_EQ(config.data_dir, "fracrecon-data");
}

TEST(ServerConfig, RefusesUnknownKeysWrongTypesAndBadFiles) {
  testing::TempDir dir("config");
  ServerConfig config;
  std::ofstream(dir / "unknown.json") << R"({"grpc_prot": 1})";
  auto status = LoadConfigFile(dir / "unknown.json", config);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.error().message.find("grpc_prot"), std::string::npos);
  std::ofstream(dir / "type.json") << R"({"grpc_port": "50051"})";
  status = LoadConfigFile(dir / "type.json", config);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.error().message.find("grpc_port"), std::string::npos);
  std::ofstream(dir / "list.json") << R"({"dicom_allow": ["A", 3]})";
  EXPECT_FALSE(LoadConfigFile(dir / "list.json", config).ok());
  std::ofstream(dir / "bad.json") << "grpc_port = 1";
  EXPECT_EQ(LoadConfigFile(dir / "bad.json", config).error().code, ApiCode::kInvalidArgument);
  EXPECT_EQ(LoadConfigFile(dir / "absent.json", config).error().code, ApiCode::kNotFound);
  EXPECT_EQ(config.grpc_port, 50051);
}

}  // namespace
}  // namespace fracrecon::server
