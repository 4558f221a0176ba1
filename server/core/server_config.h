// fracrecond's settings in one aggregate, with the embedded defaults. A JSON
// config file (--config FILE or FRACRECON_CONFIG) sets them first; environment
// variables FRACRECON_* override the file and flags override both (main.cc
// binds each field to its flag). Keys are the flag names without "--", with
// '-' or '_' (e.g. {"grpc-port": 50051, "dicom_allow": ["PACS1"]}).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "server/core/api_error.h"

namespace fracrecon::server {

struct ServerConfig {
  std::string data_dir = "fracrecon-data";
  std::string grpc_host = "127.0.0.1";
  int grpc_port = 50051;
  std::string http_host = "127.0.0.1";
  int http_port = 8080;  // -1 = no REST
  int max_jobs = 1;
  int64_t memory_budget_mib = 0;  // over running jobs; 0 = none
  int64_t max_file_mib = 256;
  bool allow_plaintext_remote = false;
  bool no_auth = false;
  std::string tls_cert = {};
  std::string tls_key = {};
  std::string tls_client_ca = {};  // PEM CA for client certificates (mTLS); "" = tokens only
  std::string log_format = "text";  // or "json" (one JSON object per line)
  std::string audit_log = {};  // "" = DATA_DIR/audit.log
  int dicom_port = -1;         // -1 = no DICOM receiver
  std::string dicom_ae_title = "FRACRECON";
  std::vector<std::string> dicom_allow = {};
  int dicom_quiet_s = 30;
  int retention_days = 0;  // finished jobs older than this are deleted; 0 = keep all
};

// Reads `file` into `config`, leaving absent keys as they are. kInvalidArgument
// naming the key for an unknown key or a value of the wrong type;
// kNotFound / kInvalidArgument when the file is missing or not JSON.
ApiStatus LoadConfigFile(const std::filesystem::path& file, ServerConfig& config);

}  // namespace fracrecon::server
