// fracrecond: the composition root. Builds the concrete stores, the job
// manager and the protocol adapters, and runs until SIGINT/SIGTERM. Running
// jobs are interrupted on shutdown and resume at the next start.
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "server/api/grpc_service.h"
#include "server/api/rest_server.h"
#include "server/core/audit_log.h"
#include "server/core/job_manager.h"
#include "server/core/json_log.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/server_config.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"
#include "server/dicom/dicom_receiver.h"

namespace {

std::atomic<bool> g_stop{false};  // set by the signal handler only
void OnSignal(int) { g_stop = true; }

bool IsLoopback(const std::string& host) {
  return host == "127.0.0.1" || host == "localhost" || host == "::1" || host == "[::1]";
}

// `fracrecond token create|list|revoke`: the admin path for bearer tokens.
int RunTokenCommand(const std::string& data_dir, const std::string& command, const std::string& name,
                    bool admin) {
  using namespace fracrecon::server;
  std::error_code ec;
  std::filesystem::create_directories(data_dir, ec);
  auto tokens = TokenStore::Open(std::filesystem::path(data_dir) / "tokens.db");
  if (!tokens.ok()) {
    std::cerr << tokens.error().message << "\n";
    return 1;
  }
  if (command == "create") {
    auto issued = (*tokens)->Create(name, admin);
    if (!issued.ok()) {
      std::cerr << issued.error().message << "\n";
      return 1;
    }
    // The only time the token is shown: the store keeps its SHA-256.
    std::cout << issued->token << std::endl;
    return 0;
  }
  if (command == "revoke") {
    const ApiStatus revoked = (*tokens)->Revoke(name);
    if (!revoked.ok()) {
      std::cerr << revoked.error().message << "\n";
      return 1;
    }
    return 0;
  }
  auto list = (*tokens)->List();
  if (!list.ok()) {
    std::cerr << list.error().message << "\n";
    return 1;
  }
  for (const TokenInfo& t : *list) {
    std::cout << t.name << (t.admin ? " admin" : " user") << " created_ms=" << t.create_ms
              << (t.revoked_ms != 0 ? " revoked_ms=" + std::to_string(t.revoked_ms) : std::string(" valid"))
              << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace fracrecon::server;
  CLI::App app{"fracrecond: the fracrecon reconstruction service (gRPC + REST)"};
  // Precedence: flags > environment > config file > embedded defaults. The file
  // is read first (its path from --config or FRACRECON_CONFIG) and fills the
  // values that CLI11 then overrides from the environment and the flags.
  ServerConfig config;
  std::string config_file = std::getenv("FRACRECON_CONFIG") != nullptr ? std::getenv("FRACRECON_CONFIG") : "";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--config" && i + 1 < argc) config_file = argv[i + 1];
    if (arg.rfind("--config=", 0) == 0) config_file = arg.substr(9);
  }
  if (!config_file.empty()) {
    const ApiStatus loaded = LoadConfigFile(config_file, config);
    if (!loaded.ok()) {
      spdlog::error("{}", loaded.error().message);
      return 2;
    }
  }
  app.add_option("--config", config_file, "JSON config file; environment and flags override it")
      ->envname("FRACRECON_CONFIG");
  std::string& data_dir = config.data_dir;
  std::string& grpc_host = config.grpc_host;
  int& grpc_port = config.grpc_port;
  std::string& http_host = config.http_host;
  int& http_port = config.http_port;
  int& max_jobs = config.max_jobs;
  int64_t& memory_budget_mib = config.memory_budget_mib;
  int64_t& max_file_mib = config.max_file_mib;
  bool& allow_plaintext_remote = config.allow_plaintext_remote;
  bool& no_auth = config.no_auth;
  std::string& tls_cert = config.tls_cert;
  std::string& tls_key = config.tls_key;
  std::string& tls_client_ca = config.tls_client_ca;
  std::string& log_format = config.log_format;
  std::string& audit_path = config.audit_log;
  int& dicom_port = config.dicom_port;
  std::string& dicom_ae_title = config.dicom_ae_title;
  std::vector<std::string>& dicom_allow = config.dicom_allow;
  int& dicom_quiet_s = config.dicom_quiet_s;
  int& retention_days = config.retention_days;
  app.add_option("--data-dir", data_dir, "job database and artifacts")->envname("FRACRECON_DATA_DIR");
  app.add_option("--grpc-host", grpc_host)->envname("FRACRECON_GRPC_HOST");
  app.add_option("--grpc-port", grpc_port, "0 = ephemeral")->envname("FRACRECON_GRPC_PORT");
  app.add_option("--http-host", http_host)->envname("FRACRECON_HTTP_HOST");
  app.add_option("--http-port", http_port, "0 = ephemeral, -1 = no REST")->envname("FRACRECON_HTTP_PORT");
  app.add_option("--max-jobs", max_jobs, "concurrent jobs")->check(CLI::Range(1, 64))->envname("FRACRECON_MAX_JOBS");
  app.add_option("--memory-budget-mib", memory_budget_mib,
                 "memory for running jobs, estimated per job (0 = none)")
      ->check(CLI::NonNegativeNumber)
      ->envname("FRACRECON_MEMORY_BUDGET_MIB");
  app.add_option("--max-file-mib", max_file_mib, "largest uploaded file")->envname("FRACRECON_MAX_FILE_MIB");
  app.add_option("--tls-cert", tls_cert, "PEM certificate chain for gRPC and REST (TLS 1.2+)")
      ->envname("FRACRECON_TLS_CERT");
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert")->envname("FRACRECON_TLS_KEY");
  app.add_option("--tls-client-ca", tls_client_ca,
                 "PEM CA bundle: clients may authenticate with a certificate it signed instead of a token "
                 "(mTLS; principal = the certificate's subject CN)")
      ->envname("FRACRECON_TLS_CLIENT_CA");
  app.add_option("--log-format", log_format, "text or json (one JSON object per line)")
      ->check(CLI::IsMember({"text", "json"}))
      ->envname("FRACRECON_LOG_FORMAT");
  app.add_option("--audit-log", audit_path, "append-only audit log (default DATA_DIR/audit.log)")
      ->envname("FRACRECON_AUDIT_LOG");
  app.add_flag("--allow-plaintext-remote", allow_plaintext_remote,
               "listen beyond loopback without TLS (only behind a TLS-terminating proxy)")
      ->envname("FRACRECON_ALLOW_PLAINTEXT_REMOTE");
  app.add_flag("--no-auth", no_auth, "accept calls without a bearer token (loopback only; for development)")
      ->envname("FRACRECON_NO_AUTH");
  app.add_option("--retention-days", retention_days, "delete finished jobs this many days old (0 = keep)")
      ->check(CLI::Range(0, 36500))
      ->envname("FRACRECON_RETENTION_DAYS");
  app.add_option("--dicom-port", dicom_port, "DICOM C-STORE SCP port (-1 = no receiver)")
      ->envname("FRACRECON_DICOM_PORT");
  app.add_option("--dicom-ae-title", dicom_ae_title, "our AE title")->envname("FRACRECON_DICOM_AE_TITLE");
  app.add_option("--dicom-allow", dicom_allow, "calling AE titles accepted (comma-separated; required)")
      ->delimiter(',')
      ->envname("FRACRECON_DICOM_ALLOW");
  app.add_option("--dicom-quiet-s", dicom_quiet_s,
                 "a series is complete after this many seconds without an instance")
      ->check(CLI::Range(0, 86400))
      ->envname("FRACRECON_DICOM_QUIET_S");
  app.fallthrough();
  CLI::App* token = app.add_subcommand("token", "manage bearer tokens (stored hashed in DATA_DIR/tokens.db)");
  std::string token_name;
  bool token_admin = false;
  CLI::App* token_create = token->add_subcommand("create", "issue a token for NAME and print it once");
  token_create->add_option("name", token_name, "principal name [A-Za-z0-9._-]")->required();
  token_create->add_flag("--admin", token_admin, "the token may see and manage every owner's jobs");
  CLI::App* token_revoke = token->add_subcommand("revoke", "revoke NAME's token");
  token_revoke->add_option("name", token_name)->required();
  token->add_subcommand("list", "list token names (never the tokens)");
  token->require_subcommand(1);
  CLI11_PARSE(app, argc, argv);
  if (token->parsed()) {
    const std::string command = token_create->parsed()   ? "create"
                                : token_revoke->parsed() ? "revoke"
                                                         : "list";
    return RunTokenCommand(data_dir, command, token_name, token_admin);
  }

  LogFormat format = LogFormat::kText;
  if (!ParseLogFormat(log_format, format)) {
    spdlog::error("log format '{}': text or json", log_format);
    return 2;
  }
  ApplyLogFormatEverywhere(format);
  ConfigureDcmtkLogging(format == LogFormat::kJson);
  const bool tls = !tls_cert.empty() || !tls_key.empty();
  if (!tls_client_ca.empty() && !tls) {
    spdlog::error("--tls-client-ca needs --tls-cert and --tls-key (client certificates are a TLS feature)");
    return 2;
  }
  if (tls && (tls_cert.empty() || tls_key.empty())) {
    spdlog::error("--tls-cert and --tls-key go together");
    return 2;
  }
  const bool loopback = IsLoopback(grpc_host) && (http_port < 0 || IsLoopback(http_host));
  if (!tls && !allow_plaintext_remote && !loopback) {
    spdlog::error(
        "refusing to listen beyond loopback without TLS; give --tls-cert and --tls-key "
        "(or --allow-plaintext-remote behind a TLS-terminating proxy)");
    return 2;
  }
  if (dicom_port >= 0 && dicom_allow.empty()) {
    spdlog::error("--dicom-port needs --dicom-allow with the calling AE titles of the PACS");
    return 2;
  }
  if (no_auth && !loopback) {
    spdlog::error("--no-auth is for loopback only");
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(data_dir, ec);
  auto store = SqliteJobStore::Open(std::filesystem::path(data_dir) / "jobs.db");
  if (!store.ok()) {
    spdlog::error("{}", store.error().message);
    return 1;
  }
  std::unique_ptr<TokenStore> tokens;
  if (!no_auth) {
    auto opened = TokenStore::Open(std::filesystem::path(data_dir) / "tokens.db");
    if (!opened.ok()) {
      spdlog::error("{}", opened.error().message);
      return 1;
    }
    tokens = std::move(opened).value();
    auto list = tokens->List();
    if (list.ok() && list->empty()) {
      spdlog::warn(
          "no bearer tokens yet: every call will be refused; create one with "
          "`fracrecond --data-dir {} token create NAME`",
          data_dir);
    }
  }
  if (audit_path.empty()) audit_path = (std::filesystem::path(data_dir) / "audit.log").string();
  auto audit = AuditLog::Open(audit_path);
  if (!audit.ok()) {
    spdlog::error("{}", audit.error().message);
    return 1;
  }
  LocalArtifactStore artifacts(std::filesystem::path(data_dir), {.max_file_bytes = max_file_mib << 20,
                                                                 .max_files_per_series = 4096});
  Metrics metrics;
  JobManager manager(**store, artifacts, DefaultPipeline(),
                     {.max_concurrent_jobs = max_jobs, .memory_budget_bytes = memory_budget_mib << 20},
                     &metrics);
  // Series pushed over DICOM C-STORE (--dicom-port) or stored through STOW-RS (REST) land here.
  auto received = std::make_unique<ReceivedSeriesStore>(std::filesystem::path(data_dir) / "received",
                                                        std::chrono::seconds(dicom_quiet_s));
  ReconstructionService service(**store, artifacts, manager, metrics, audit->get(), received.get());
  if (auto started = manager.Start(); !started.ok()) {
    spdlog::error("{}", started.error().message);
    return 1;
  }
  auto grpc = GrpcServer::Start(service, {.listen = grpc_host + ":" + std::to_string(grpc_port),
                                          .enable_reflection = true,
                                          .tls_cert_file = tls_cert,
                                          .tls_key_file = tls_key,
                                          .tls_client_ca_file = tls_client_ca,
                                          .tokens = tokens.get()});
  if (!grpc.ok()) {
    spdlog::error("{}", grpc.error().message);
    return 1;
  }
  std::unique_ptr<RestServer> rest;
  if (http_port >= 0) {
    auto started = RestServer::Start(service, {.address = http_host,
                                               .port = http_port,
                                               .max_body_bytes = max_file_mib << 20,
                                               .tls_cert_file = tls_cert,
                                               .tls_key_file = tls_key,
                                               .tls_client_ca_file = tls_client_ca,
                                               .tokens = tokens.get(),
                                               .received = received.get()});
    if (!started.ok()) {
      spdlog::error("{}", started.error().message);
      return 1;
    }
    rest = std::move(started).value();
  }
  if (!tls_client_ca.empty()) spdlog::info("client certificates signed by {} are accepted (mTLS)", tls_client_ca);
  std::unique_ptr<DicomReceiver> dicom;
  if (dicom_port >= 0) {
    // DICOM has no TLS here and DCMTK listens on every interface: the allow-list
    // of calling AE titles is not authentication; keep the port on the PACS network.
    auto started = DicomReceiver::Start(
        *received,
        {.ae_title = dicom_ae_title,
         .port = dicom_port,
         .allowed_calling_ae_titles = dicom_allow,
         .audit = audit->get()});
    if (!started.ok()) {
      spdlog::error("{}", started.error().message);
      return 1;
    }
    dicom = std::move(started).value();
  }
  // One machine-readable line for scripts and tests that start us on port 0.
  // It goes out in one fwrite: spdlog writes to the same stdout buffer, and a
  // job resumed after a crash logs from its slot thread right now; with one
  // `<<` per piece a log line could land inside this one, and a script
  // waiting for the line never saw it (CI of a4e403f, ServerRestart).
  const std::string listening = "fracrecond listening grpc=" + grpc_host + ":" +
                                std::to_string((*grpc)->port()) + " http=" + http_host + ":" +
                                std::to_string(rest ? rest->port() : -1) + " tls=" + (tls ? "on" : "off") +
                                " auth=" + (tokens ? "token" : "off") + "\n";
  std::fwrite(listening.data(), 1, listening.size(), stdout);
  std::fflush(stdout);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  // Retention runs at start and then hourly, from this (otherwise idle) thread.
  auto next_retention = std::chrono::steady_clock::now();
  while (!g_stop) {
    if (retention_days > 0 && std::chrono::steady_clock::now() >= next_retention) {
      auto deleted = service.DeleteExpired(NowMs(), std::chrono::hours(24) * retention_days);
      if (!deleted.ok()) spdlog::error("retention: {}", deleted.error().message);
      next_retention = std::chrono::steady_clock::now() + std::chrono::hours(1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  spdlog::info("shutting down");
  if (dicom) dicom->Stop();
  if (rest) rest->Stop();
  (*grpc)->Shutdown();
  manager.Shutdown();
  return 0;
}
