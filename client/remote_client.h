// The CLI's side of fracrecon.v1.Reconstruction (server/README.md): a channel
// to fracrecond with the bearer token on every call, and the steps the remote
// commands are made of (upload a series with SHA-256 per file in chunks,
// commit, watch, download the result directory). Every error names the
// server, the file or the step and what to check.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>

#include "engine/core/result.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"

namespace fracrecon::cli {

struct RemoteOptions {
  std::string server = "127.0.0.1:50051";  // host:port of fracrecond's gRPC API
  std::string token = {};                  // bearer token; default env FRACRECON_TOKEN
  std::string tls_ca = {};                 // PEM file of the CA that signed the server's certificate
  bool tls = false;                        // TLS with the system's CA roots
  double connect_timeout_s = 10.0;
};

// --server, --token, --tls, --tls-ca on a remote subcommand.
void AddRemoteOptions(CLI::App* command, RemoteOptions& options);

struct UploadProgress {
  int files_done = 0;
  int files_total = 0;
  int64_t bytes_sent = 0;
  // Resuming: files the server already held complete (and counted in
  // files_done), and bytes of partial files it held (not sent again).
  int files_already_stored = 0;
  int64_t bytes_already_stored = 0;
};

struct FetchSummary {
  int files = 0;
  int64_t bytes = 0;
  int revision = 0;
};

class RemoteClient {
 public:
  // Opens the channel and waits until it is connected: an unreachable server
  // (or a TLS handshake that fails) is reported here, naming the address.
  static Result<std::unique_ptr<RemoteClient>> Connect(const RemoteOptions& options);

  v1::Reconstruction::Stub& stub() { return *stub_; }
  // A call context with the token and a deadline.
  std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = std::chrono::seconds(60)) const;
  // "what: <why>", with a hint for refused authentication and unreachable servers.
  Error Describe(const grpc::Status& status, std::string_view what) const;

  // Every regular file of `dir` (not hidden; not recursive) in one stream,
  // 1 MiB per message, each file's SHA-256 with its last chunk. With `resume`
  // (an upload interrupted earlier), each file is first asked about
  // (QueryUpload): one the server holds complete with the same SHA-256 is
  // skipped, a partial one continues from where it stopped; a file whose
  // digest differs from the server's copy is an error (it changed meanwhile).
  Status UploadSeries(const std::string& job_id, v1::SeriesRole role, const std::filesystem::path& dir,
                      const std::function<void(const UploadProgress&)>& progress = {}, bool resume = false);
  Result<v1::QueryUploadResponse> QueryUpload(const std::string& job_id, v1::SeriesRole role,
                                              const std::string& name);
  Result<v1::Series> CommitSeries(const std::string& job_id, v1::SeriesRole role);
  // Streams the job's events to `on_event` until the job ends; the last event.
  Result<v1::JobEvent> Watch(const std::string& job_id, const std::function<void(const v1::JobEvent&)>& on_event);
  // Downloads every artifact of the job's result (revision 0 = latest) into
  // `out_dir`, checking each one's size and SHA-256. Earlier revisions'
  // copies (revisions/) only with `all_revisions`.
  Result<FetchSummary> Fetch(const std::string& job_id, const std::filesystem::path& out_dir, int revision,
                             bool all_revisions);

 private:
  RemoteClient() = default;
  RemoteOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
};

// Lower-case hex SHA-256 (OpenSSL EVP).
std::string Sha256Hex(std::string_view data);
std::string_view JobStateText(v1::JobState state);  // "succeeded", ...

}  // namespace fracrecon::cli
