// libFuzzer target: REST request parsing. The input is the raw bytes of one
// HTTP/1.1 exchange, sent over loopback to an in-process RestServer over the
// real service core (SQLite job store, local artifact store, job manager with
// a no-op stage), so Beast's parser with the server's limits, headers and
// bearer tokens, path routing, query strings, Protobuf-JSON bodies, uploads
// and commits all see fuzzed bytes. Before sending, "@TOKEN@" becomes a valid
// token and "@JOB@" the id of an existing job (re-created when an input
// deletes or starts it), so the fuzzer reaches past authentication and into
// job resources. A crash or sanitizer report in any server thread is a
// finding, as is a response that is not HTTP.
//
// FRACRECON_FUZZ_WRITE_SEEDS=DIR: writes the seed corpus (one request per
// resource) into DIR and exits.
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "server/api/rest_server.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/token_store.h"

namespace {

namespace fs = std::filesystem;
using namespace fracrecon::server;

struct World {
  fs::path dir;
  std::unique_ptr<TokenStore> tokens;
  std::string token;
  std::unique_ptr<SqliteJobStore> store;
  std::unique_ptr<LocalArtifactStore> artifacts;
  Metrics metrics;
  std::unique_ptr<JobManager> manager;
  std::unique_ptr<ReceivedSeriesStore> received;
  std::unique_ptr<ReconstructionService> service;
  std::unique_ptr<RestServer> rest;
  Caller caller;
  std::string job_id;
};

World* world = nullptr;

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz_rest_request: set-up failed: %s\n", what);
    std::abort();
  }
}

// A job in state created that inputs can upload to, commit, start...
void EnsureJob() {
  auto job = world->store->Get(world->job_id);
  if (!world->job_id.empty() && job.ok() && job->state == JobState::kCreated) return;
  auto created = world->service->CreateJob(world->caller, {});
  Require(created.ok(), "CreateJob");
  world->job_id = created->job.id;
}

void SetUp() {
  world = new World();
  const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
  world->dir = base / ("fracrecon-fuzz-rest-" + std::to_string(::getpid()));
  fs::remove_all(world->dir);
  fs::create_directories(world->dir);
  spdlog::set_level(spdlog::level::off);  // thousands of requests a second
  auto tokens = TokenStore::Open(world->dir / "tokens.db");
  Require(tokens.ok(), "TokenStore::Open");
  world->tokens = std::move(tokens).value();
  auto issued = world->tokens->Create("fuzz", false);
  Require(issued.ok(), "token");
  world->token = issued->token;
  auto caller = world->tokens->Authenticate("Bearer " + world->token);
  Require(caller.ok(), "Authenticate");
  world->caller = caller.value();
  auto store = SqliteJobStore::Open(world->dir / "jobs.db");
  Require(store.ok(), "SqliteJobStore::Open");
  world->store = std::move(store).value();
  world->artifacts = std::make_unique<LocalArtifactStore>(
      world->dir, UploadLimits{.max_file_bytes = 1 << 20, .max_files_per_series = 64});
  std::vector<StageDefinition> pipeline;
  pipeline.push_back({.name = "note",
                      .run = [](StageContext& context) -> ApiStatus {
                        std::ofstream(context.result_dir / "note.json") << R"({"note":"fuzz"})";
                        return {};
                      },
                      .unavailable_reason = ""});
  world->manager = std::make_unique<JobManager>(*world->store, *world->artifacts, std::move(pipeline),
                                                JobManagerOptions{.max_concurrent_jobs = 1}, &world->metrics);
  Require(world->manager->Start().ok(), "JobManager::Start");
  world->received = std::make_unique<ReceivedSeriesStore>(world->dir / "received", std::chrono::seconds(0));
  world->service = std::make_unique<ReconstructionService>(*world->store, *world->artifacts, *world->manager,
                                                           world->metrics, nullptr, world->received.get());
  auto rest = RestServer::Start(*world->service, {.address = "127.0.0.1",
                                                  .port = 0,
                                                  .max_connections = 64,
                                                  .max_body_bytes = 1 << 20,
                                                  .max_multipart_bytes = 4 << 20,
                                                  .max_multipart_parts = 64,
                                                  .idle_timeout_s = 2,
                                                  .tokens = world->tokens.get(),
                                                  .received = world->received.get()});
  Require(rest.ok(), "RestServer::Start");
  world->rest = std::move(rest).value();
  EnsureJob();
}

void Replace(std::string& s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
}

void WriteSeeds(const fs::path& out) {
  fs::create_directories(out);
  const std::string auth = "Authorization: Bearer @TOKEN@\r\n";
  const std::string host = "Host: 127.0.0.1\r\n";
  const auto request = [&](const std::string& line, const std::string& body = "",
                           const std::string& type = "application/json") {
    std::string r = line + " HTTP/1.1\r\n" + host + auth;
    if (!body.empty())
      r += "Content-Type: " + type + "\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
    return r + "Connection: close\r\n\r\n" + body;
  };
  const std::vector<std::string> seeds = {
      request("GET /healthz"),
      request("GET /v1/openapi.json"),
      request("GET /metrics"),
      request("POST /v1/jobs", R"({"request_id":"r-1","display_name":"x","parameters":{"seed":"3"}})"),
      request("GET /v1/jobs?state=created&page_size=2&page_token=1:j-1"),
      request("GET /v1/jobs/@JOB@"),
      request("POST /v1/jobs/@JOB@:cancel"),
      request("POST /v1/jobs/@JOB@:start"),
      request("DELETE /v1/jobs/@JOB@"),
      request("GET /v1/jobs/@JOB@/events"),
      request("GET /v1/jobs/@JOB@/result"),
      request("GET /v1/jobs/@JOB@/artifacts/fragments/1.stl"),
      request("GET /v1/jobs/@JOB@/series/fractured/files/IM00001.dcm"),
      request("PUT /v1/jobs/@JOB@/series/intact/files/IM00001.dcm?sha256="
              "2cf24dba5fb0a30e26e83b2ac5b9e29e1b161e5c1fa7425e73043362938b9824&offset=0",
              "hello", "application/dicom"),
      request("POST /v1/jobs/@JOB@/series/fractured:commit"),
      request("GET /v1/received-series?complete_only=true"),
      request("POST /dicomweb/studies", "--b1\r\nContent-Type: application/dicom\r\n\r\nDICM\r\n--b1--\r\n",
              "multipart/related; type=\"application/dicom\"; boundary=b1"),
      request("PUT /v1/jobs/@JOB@/series/fractured/files",
              "--b2\r\nContent-Disposition: form-data; name=\"file\"; "
              "filename=\"IM1.dcm\"\r\n\r\nxyz\r\n--b2--\r\n",
              "multipart/form-data; boundary=b2"),
      "GET /v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer wrong\r\n\r\n",
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\n" + auth +
          "Transfer-Encoding: chunked\r\n\r\n5\r\n{\"a\":\r\n0\r\n\r\n",
  };
  for (size_t i = 0; i < seeds.size(); ++i)
    std::ofstream(out / ("seed-" + std::to_string(i)), std::ios::binary) << seeds[i];
}

// A loopback connection to the server, or -1 (errno says why).
int ConnectOnce() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  Require(fd >= 0, "socket");
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(world->rest->port()));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  // A request the server waits on (an unfinished body, an event stream) is
  // cut after this long; the server's own timeouts end its side.
  timeval timeout{1, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
  // Closing with a reset leaves no TIME_WAIT: at hundreds of inputs a second
  // the loopback's ephemeral ports would otherwise run out within a minute.
  const linger reset{.l_onoff = 1, .l_linger = 0};
  ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &reset, sizeof reset);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0) return fd;
  const int error = errno;
  ::close(fd);
  errno = error;
  return -1;
}

// A refused connection is a finding (the accept loop died); a transient
// shortage of local ports is not, so a few tries first.
int ConnectToServer() {
  for (int attempt = 0; attempt < 20; ++attempt) {
    const int fd = ConnectOnce();
    if (fd >= 0) return fd;
    std::fprintf(stderr, "fuzz_rest_request: connect: %s\n", std::strerror(errno));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  Require(false, "connect");
  return -1;
}

// At exit (libFuzzer's -max_total_time), the server threads stop before
// static destructors run under them.
void TearDown() {
  if (world == nullptr) return;
  if (world->rest) world->rest->Stop();
  if (world->manager) world->manager->Shutdown();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* seeds = std::getenv("FRACRECON_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(seeds);
    std::exit(0);
  }
  SetUp();
  std::atexit(TearDown);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string request(reinterpret_cast<const char*>(data), size);
  Replace(request, "@TOKEN@", world->token);
  Replace(request, "@JOB@", world->job_id);

  const int fd = ConnectToServer();
  size_t sent = 0;
  while (sent < request.size()) {
    const ssize_t n = ::send(fd, request.data() + sent, request.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
  }
  ::shutdown(fd, SHUT_WR);
  std::string response;
  char buffer[4096];
  while (response.size() < (8u << 20)) {
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) break;
    response.append(buffer, static_cast<size_t>(n));
  }
  ::close(fd);
  // Each input ends with the server idle again: a connection thread left
  // running into the next input (an event stream) would have its live buffers
  // counted as leaks of that input by libFuzzer's per-input leak check. The
  // server's idle timeout bounds every connection, so this wait is bounded.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (world->rest->open_connections() > 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  // Whatever came back is an HTTP response (or nothing: a request the parser
  // refused closes the connection).
  if (!response.empty() && response.rfind("HTTP/", 0) != 0) {
    std::fprintf(stderr, "not an HTTP response: %.200s\n", response.c_str());
    std::abort();
  }
  EnsureJob();
  return 0;
}
