#include "server/core/server_config.h"

#include <fstream>
#include <functional>
#include <map>

#include <nlohmann/json.hpp>

namespace fracrecon::server {
namespace {

using nlohmann::json;
using Setter = std::function<bool(const json&)>;

template <typename T>
Setter Set(T& field) {
  return [&field](const json& value) {
    if constexpr (std::is_same_v<T, bool>) {
      if (!value.is_boolean()) return false;
    } else if constexpr (std::is_integral_v<T>) {
      if (!value.is_number_integer()) return false;
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!value.is_string()) return false;
    } else {  // std::vector<std::string>
      if (!value.is_array()) return false;
      for (const json& item : value) {
        if (!item.is_string()) return false;
      }
    }
    field = value.get<T>();
    return true;
  };
}

}  // namespace

ApiStatus LoadConfigFile(const std::filesystem::path& file, ServerConfig& config) {
  std::ifstream in(file);
  if (!in) return MakeApiError(ApiCode::kNotFound, "config file " + file.string() + " cannot be read");
  const json root = json::parse(in, nullptr, false);
  if (root.is_discarded() || !root.is_object()) {
    return MakeApiError(ApiCode::kInvalidArgument, "config file " + file.string() + ": not a JSON object");
  }
  const std::map<std::string, Setter> setters = {
      {"data_dir", Set(config.data_dir)},
      {"grpc_host", Set(config.grpc_host)},
      {"grpc_port", Set(config.grpc_port)},
      {"http_host", Set(config.http_host)},
      {"http_port", Set(config.http_port)},
      {"max_jobs", Set(config.max_jobs)},
      {"memory_budget_mib", Set(config.memory_budget_mib)},
      {"max_file_mib", Set(config.max_file_mib)},
      {"allow_plaintext_remote", Set(config.allow_plaintext_remote)},
      {"no_auth", Set(config.no_auth)},
      {"tls_cert", Set(config.tls_cert)},
      {"tls_key", Set(config.tls_key)},
      {"tls_client_ca", Set(config.tls_client_ca)},
      {"log_format", Set(config.log_format)},
      {"audit_log", Set(config.audit_log)},
      {"dicom_port", Set(config.dicom_port)},
      {"dicom_ae_title", Set(config.dicom_ae_title)},
      {"dicom_allow", Set(config.dicom_allow)},
      {"dicom_quiet_s", Set(config.dicom_quiet_s)},
      {"retention_days", Set(config.retention_days)},
  };
  for (const auto& [key, value] : root.items()) {
    std::string name = key;
    for (char& c : name) c = c == '-' ? '_' : c;
    const auto setter = setters.find(name);
    if (setter == setters.end()) {
      return MakeApiError(ApiCode::kInvalidArgument,
                          "config file " + file.string() + ": unknown key '" + key + "'");
    }
    if (!setter->second(value)) {
      return MakeApiError(ApiCode::kInvalidArgument,
                          "config file " + file.string() + ": '" + key + "' has a value of the wrong type");
    }
  }
  return {};
}

}  // namespace fracrecon::server
