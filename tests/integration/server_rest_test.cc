// The REST adapter end to end on 127.0.0.1 (ephemeral port, plaintext, bearer
// tokens): create (idempotent), list, get, raw DICOM upload with its SHA-256,
// resumable-upload query, commit, start, progress as server-sent events,
// RFC 7807 errors, the OpenAPI document, metrics and delete. The pipeline is
// an ingest stage of the test's own (it reads the fractured series) and a note stage
// that writes one artifact, so that this tests the REST adapter and the job
// machinery, not the later engine stages (server_grpc_test runs those).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "engine/io/dicom_writer.h"
#include "engine/pipeline/ct_input.h"
#include "server/api/rest_server.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::TubePhantom;
using fracrecon::testing::ReadFile;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using nlohmann::json;

// int64 fields are strings in the Protobuf JSON mapping.
int64_t Int(const json& value) {
  return value.is_string() ? std::stoll(value.get<std::string>()) : value.get<int64_t>();
}

struct Answer {
  int status = 0;
  std::string content_type, location, body;
  json Json() const { return json::parse(body); }
};

struct SseEvent {
  std::string id, event, data;
};

class ServerRestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("rest");
    tokens_ = std::move(TokenStore::Open(dir_->path() / "tokens.db")).value();
    token_ = tokens_->Create("web", false)->token;
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path());
    // The adapter is under test, not the engine: an "ingest" that reads the
    // fractured series (the engine's own needs both series), then a note.
    std::vector<StageDefinition> pipeline;
    pipeline.push_back({.name = "ingest",
                        .run = [](StageContext& context) -> ApiStatus {
                          FRACRECON_API_ASSIGN_OR_RETURN(
                              std::filesystem::path dir,
                              context.artifacts.SeriesDirectory(context.job.id, SeriesRole::kFractured));
                          auto ct = pipeline::LoadCt(dir);
                          if (!ct.ok()) return FromEngine(ct.error());
                          std::ofstream(context.result_dir / "ingest.json")
                              << R"({"slices":)" << ct->volume.geometry.size.z() << "}";
                          return {};
                        },
                        .unavailable_reason = ""});
    pipeline.push_back({.name = "note",
                        .run = [](StageContext& context) -> ApiStatus {
                          std::ofstream(context.result_dir / "note.json")
                              << R"({"note":"written by the test stage"})";
                          context.progress.Report(1.0, "noted");
                          return {};
                        },
                        .unavailable_reason = ""});
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, std::move(pipeline),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_);
    auto rest = RestServer::Start(*service_, {.address = "127.0.0.1", .port = 0, .tokens = tokens_.get()});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    rest_ = std::move(rest).value();
  }
  void TearDown() override {
    if (rest_) rest_->Stop();
    if (manager_) manager_->Shutdown();
  }

  tcp::endpoint Endpoint() const {
    return tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port()));
  }

  Answer Call(http::verb method, const std::string& target, const std::string& body = "",
              const std::string& content_type = "application/json") {
    asio::io_context io;
    tcp::socket socket(io);
    socket.connect(Endpoint());
    http::request<http::string_body> req{method, target, 11};
    req.set(http::field::host, "127.0.0.1");
    req.set(http::field::authorization, "Bearer " + token_);
    if (!body.empty()) req.set(http::field::content_type, content_type);
    req.body() = body;
    req.prepare_payload();
    http::write(socket, req);
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    http::read(socket, buffer, res);
    return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]),
            std::string(res[http::field::location]), res.body()};
  }

  // Opens /v1/jobs/{id}/events and returns the connected socket (the request sent).
  std::unique_ptr<tcp::socket> OpenEvents(asio::io_context& io, const std::string& job_id) {
    auto socket = std::make_unique<tcp::socket>(io);
    socket->connect(Endpoint());
    const std::string request = "GET /v1/jobs/" + job_id +
                                "/events HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                "Authorization: Bearer " +
                                token_ + "\r\nAccept: text/event-stream\r\n\r\n";
    asio::write(*socket, asio::buffer(request));
    return socket;
  }

  // Reads the stream to its end (the server closes it when the job ends).
  static std::pair<std::string, std::vector<SseEvent>> ReadEvents(tcp::socket& socket) {
    std::string raw;
    boost::system::error_code ec;
    asio::read(socket, asio::dynamic_buffer(raw), ec);  // until EOF
    const size_t header_end = raw.find("\r\n\r\n");
    if (header_end == std::string::npos) return {raw, {}};
    const std::string head = raw.substr(0, header_end);
    std::vector<SseEvent> events;
    std::istringstream body(raw.substr(header_end + 4));
    SseEvent current;
    for (std::string line; std::getline(body, line);) {
      if (line.empty()) {
        if (!current.data.empty()) events.push_back(current);
        current = {};
      } else if (line.rfind("id: ", 0) == 0) {
        current.id = line.substr(4);
      } else if (line.rfind("event: ", 0) == 0) {
        current.event = line.substr(7);
      } else if (line.rfind("data: ", 0) == 0) {
        current.data = line.substr(6);
      }
    }
    return {head, events};
  }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<TokenStore> tokens_;
  std::string token_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<RestServer> rest_;
};

void ExpectProblem(const Answer& answer, int status, const std::string& code,
                   const std::string& detail_part = "") {
  EXPECT_EQ(answer.status, status) << answer.body;
  EXPECT_EQ(answer.content_type, "application/problem+json");
  const json problem = json::parse(answer.body, nullptr, false);
  ASSERT_TRUE(problem.is_object()) << answer.body;
  EXPECT_EQ(problem["code"], code);
  EXPECT_EQ(problem["status"], status);
  EXPECT_TRUE(problem["title"].is_string());
  EXPECT_TRUE(problem["type"].is_string());
  if (!detail_part.empty()) {
    EXPECT_NE(problem["detail"].get<std::string>().find(detail_part), std::string::npos) << problem["detail"];
  }
}

TEST_F(ServerRestTest, FullJobThroughRest) {
  testing::TempDir series_dir("series");
  io::CtSeriesMetadata metadata;
  metadata.uid_seed = 11;
  auto written = io::WriteCtSeries(TubePhantom(), series_dir.path(), metadata);
  ASSERT_TRUE(written.ok()) << written.error().ToString();
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(series_dir.path())) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_EQ(files.size(), 24u);

  // Create: 201 with a Location, then 200 with the same job for the same request id.
  const Answer created =
      Call(http::verb::post, "/v1/jobs", R"({"request_id":"rest-1","display_name":"tube"})");
  ASSERT_EQ(created.status, 201) << created.body;
  const json job = created.Json();
  const std::string id = job["job_id"];
  EXPECT_EQ(created.location, "/v1/jobs/" + id);
  EXPECT_EQ(job["state"], "JOB_STATE_CREATED");
  EXPECT_EQ(job["owner"], "web");
  EXPECT_EQ(job["display_name"], "tube");
  const Answer again = Call(http::verb::post, "/v1/jobs", R"({"request_id":"rest-1"})");
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.Json()["job_id"], id);

  // List and get.
  const Answer listed = Call(http::verb::get, "/v1/jobs?page_size=10&state=created");
  ASSERT_EQ(listed.status, 200);
  ASSERT_EQ(listed.Json()["jobs"].size(), 1u);
  EXPECT_EQ(listed.Json()["jobs"][0]["job_id"], id);
  EXPECT_EQ(Call(http::verb::get, "/v1/jobs?state=failed").Json()["jobs"].size(), 0u);
  const Answer got = Call(http::verb::get, "/v1/jobs/" + id);
  ASSERT_EQ(got.status, 200);
  EXPECT_EQ(got.Json()["stages"].size(), job["stages"].size());

  // Upload every file raw, the digest in the query (and once in the header).
  const std::string base = "/v1/jobs/" + id + "/series/fractured";
  for (size_t i = 0; i < files.size(); ++i) {
    const std::string data = ReadFile(files[i]);
    const std::string name = files[i].filename().string();
    Answer put;
    if (i == 0) {
      asio::io_context io;
      tcp::socket socket(io);
      socket.connect(Endpoint());
      http::request<http::string_body> req{http::verb::put, base + "/files/" + name, 11};
      req.set(http::field::host, "127.0.0.1");
      req.set(http::field::authorization, "Bearer " + token_);
      req.set("X-Content-SHA256", Sha256Hex(data));
      req.body() = data;
      req.prepare_payload();
      http::write(socket, req);
      beast::flat_buffer buffer;
      http::response<http::string_body> res;
      http::read(socket, buffer, res);
      put = {static_cast<int>(res.result_int()), "", "", res.body()};
    } else {
      put = Call(http::verb::put, base + "/files/" + name + "?sha256=" + Sha256Hex(data), data,
                 "application/dicom");
    }
    ASSERT_EQ(put.status, 201) << name << ": " << put.body;
    EXPECT_EQ(Int(put.Json()["size"]), static_cast<int64_t>(data.size()));
    EXPECT_EQ(put.Json()["sha256"], Sha256Hex(data));
  }
  // A file whose digest does not match is refused, naming the file, and not kept.
  ExpectProblem(Call(http::verb::put, base + "/files/bad.dcm?sha256=" + Sha256Hex("other"), "not that"), 400,
                "INVALID_ARGUMENT", "bad.dcm");
  const Answer bad_state = Call(http::verb::get, base + "/files/bad.dcm");
  ASSERT_EQ(bad_state.status, 200) << bad_state.body;
  EXPECT_EQ(Int(bad_state.Json()["committed_size"]), 0);
  EXPECT_FALSE(bad_state.Json()["complete"].get<bool>());
  const Answer stored = Call(http::verb::get, base + "/files/" + files[3].filename().string());
  ASSERT_EQ(stored.status, 200);
  EXPECT_TRUE(stored.Json()["complete"].get<bool>());
  EXPECT_EQ(Int(stored.Json()["committed_size"]), static_cast<int64_t>(fs::file_size(files[3])));

  // Commit: the server reads the series and reports what it found.
  const Answer committed = Call(http::verb::post, base + ":commit");
  ASSERT_EQ(committed.status, 200) << committed.body;
  const json series = committed.Json();
  EXPECT_TRUE(series["committed"].get<bool>());
  EXPECT_EQ(series["files"], 24);
  EXPECT_EQ(series["dimensions"], json::array({40, 40, 24}));
  EXPECT_EQ(series["series_instance_uid"], written->series_instance_uid);
  // Uploads are closed once committed.
  ExpectProblem(Call(http::verb::put, base + "/files/late.dcm?sha256=" + Sha256Hex("x"), "x"), 409,
                "FAILED_PRECONDITION");

  // Events: opened before the start, read to the end of the job.
  asio::io_context io;
  auto events_socket = OpenEvents(io, id);
  const Answer started = Call(http::verb::post, "/v1/jobs/" + id + ":start");
  ASSERT_EQ(started.status, 200) << started.body;
  EXPECT_EQ(started.Json()["state"], "JOB_STATE_QUEUED");
  const auto [head, events] = ReadEvents(*events_socket);
  EXPECT_NE(head.find("200 OK"), std::string::npos) << head;
  EXPECT_NE(head.find("text/event-stream"), std::string::npos);
  ASSERT_GE(events.size(), 3u);
  const json first = json::parse(events.front().data);
  EXPECT_TRUE(first["snapshot"].get<bool>());
  int64_t last_id = -1;
  bool ingest_done = false;
  for (size_t i = 0; i < events.size(); ++i) {
    EXPECT_EQ(events[i].event, "job");
    const json e = json::parse(events[i].data);
    EXPECT_EQ(e["job_id"], id);
    if (i > 0) {
      EXPECT_GT(std::stoll(events[i].id), last_id);
      last_id = std::stoll(events[i].id);
    }
    if (e["stage"] == "ingest" && e["stage_state"] == "STAGE_STATE_DONE") ingest_done = true;
  }
  EXPECT_TRUE(ingest_done);
  EXPECT_EQ(json::parse(events.back().data)["state"], "JOB_STATE_SUCCEEDED") << events.back().data;
  const Answer finished = Call(http::verb::get, "/v1/jobs/" + id);
  EXPECT_EQ(finished.Json()["state"], "JOB_STATE_SUCCEEDED");
  // Events of a finished job: the snapshot alone, then the stream ends.
  auto late = OpenEvents(io, id);
  const auto late_events = ReadEvents(*late).second;
  ASSERT_EQ(late_events.size(), 1u);
  EXPECT_EQ(json::parse(late_events[0].data)["state"], "JOB_STATE_SUCCEEDED");

  // Result and one artifact's bytes.
  const Answer result = Call(http::verb::get, "/v1/jobs/" + id + "/result");
  ASSERT_EQ(result.status, 200) << result.body;
  std::set<std::string> paths;
  const json result_body = result.Json();
  for (const json& a : result_body["artifacts"]) paths.insert(a["path"].get<std::string>());
  EXPECT_TRUE(paths.count("ingest.json"));
  EXPECT_TRUE(paths.count("note.json"));
  const Answer note = Call(http::verb::get, "/v1/jobs/" + id + "/artifacts/note.json");
  ASSERT_EQ(note.status, 200);
  EXPECT_EQ(note.content_type, "application/octet-stream");
  EXPECT_EQ(json::parse(note.body)["note"], "written by the test stage");
  const Answer ingest = Call(http::verb::get, "/v1/jobs/" + id + "/artifacts/ingest.json");
  ASSERT_EQ(ingest.status, 200);
  EXPECT_TRUE(json::parse(ingest.body, nullptr, false).is_object());
  ExpectProblem(Call(http::verb::get, "/v1/jobs/" + id + "/artifacts/../jobs.db"), 400, "INVALID_ARGUMENT");

  // A finished job can be deleted; then it is gone.
  const Answer deleted = Call(http::verb::delete_, "/v1/jobs/" + id);
  EXPECT_EQ(deleted.status, 204) << deleted.body;
  ExpectProblem(Call(http::verb::get, "/v1/jobs/" + id), 404, "NOT_FOUND", id);
}

TEST_F(ServerRestTest, ErrorsAreProblemDetails) {
  ExpectProblem(Call(http::verb::get, "/v1/jobs/j-000000000000000000000000"), 404, "NOT_FOUND");
  ExpectProblem(Call(http::verb::get, "/v2/nothing"), 404, "NOT_FOUND");
  ExpectProblem(Call(http::verb::post, "/v1/jobs", "{not json"), 400, "INVALID_ARGUMENT");
  ExpectProblem(Call(http::verb::post, "/v1/jobs", R"({"request_id":"has space"})"), 400, "INVALID_ARGUMENT",
                "request_id");
  ExpectProblem(Call(http::verb::post, "/v1/jobs", R"({"parameters":{"segment":{"sensitivity":3}}})"), 400,
                "INVALID_ARGUMENT", "sensitivity");
  ExpectProblem(Call(http::verb::get, "/v1/jobs?page_size=abc"), 400, "INVALID_ARGUMENT", "page_size");
  ExpectProblem(Call(http::verb::get, "/v1/jobs?state=bogus"), 400, "INVALID_ARGUMENT", "state");
  const std::string id = Call(http::verb::post, "/v1/jobs", "{}").Json()["job_id"];
  ExpectProblem(Call(http::verb::post, "/v1/jobs/" + id + ":start"), 409, "FAILED_PRECONDITION", "commit");
  ExpectProblem(Call(http::verb::post, "/v1/jobs/" + id + "/series/fractured:commit"), 409,
                "FAILED_PRECONDITION", "no file");
  ExpectProblem(Call(http::verb::post, "/v1/jobs/" + id + "/series/sideways:commit"), 400, "INVALID_ARGUMENT",
                "sideways");
  ExpectProblem(Call(http::verb::put, "/v1/jobs/" + id + "/series/fractured/files/a.dcm?sha256=xyz", "data"),
                400, "INVALID_ARGUMENT", "SHA-256");
  ExpectProblem(
      Call(http::verb::put, "/v1/jobs/" + id + "/series/fractured/files/.hidden?sha256=" + Sha256Hex("data"),
           "data"),
      400, "INVALID_ARGUMENT");
  ExpectProblem(Call(http::verb::post, "/v1/jobs/" + id + ":explode"), 404, "NOT_FOUND", "explode");
  // Errors are counted by canonical code.
  const Answer metrics = Call(http::verb::get, "/metrics");
  ASSERT_EQ(metrics.status, 200);
  EXPECT_NE(metrics.body.find("fracrecon_api_errors_total{code=\"INVALID_ARGUMENT\",api=\"rest\"}"),
            std::string::npos)
      << metrics.body;
  EXPECT_NE(metrics.body.find("fracrecon_jobs{state=\"created\"} 1"), std::string::npos) << metrics.body;
}

// A client that closes an event stream on a job that is still waiting frees
// its connection thread and slot at once, not at the next keep-alive (15 s).
TEST_F(ServerRestTest, EventStreamEndsWhenItsClientHangsUp) {
  const std::string id = Call(http::verb::post, "/v1/jobs", "{}").Json()["job_id"];
  asio::io_context io;
  auto socket = OpenEvents(io, id);
  std::string head;
  boost::system::error_code ec;
  asio::read_until(*socket, asio::dynamic_buffer(head), "\n\n", ec);  // the snapshot event
  ASSERT_FALSE(ec) << ec.message();
  EXPECT_NE(head.find("text/event-stream"), std::string::npos) << head;
  EXPECT_GE(rest_->open_connections(), 1);
  socket->close();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (rest_->open_connections() > 0 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(rest_->open_connections(), 0) << "the stream outlived its client";
  EXPECT_EQ(Call(http::verb::get, "/healthz").Json()["status"], "SERVING");
}

TEST_F(ServerRestTest, OpenApiDocumentParsesAndDescribesTheResources) {
  const Answer answer = Call(http::verb::get, "/v1/openapi.json");
  ASSERT_EQ(answer.status, 200);
  EXPECT_EQ(answer.content_type, "application/json");
  const json doc = json::parse(answer.body, nullptr, false);
  ASSERT_TRUE(doc.is_object()) << "openapi.json does not parse";
  EXPECT_EQ(doc["openapi"].get<std::string>().rfind("3.", 0), 0u);
  for (const char* path : {"/v1/jobs", "/v1/jobs/{job_id}", "/v1/jobs/{job_id}:start",
                           "/v1/jobs/{job_id}/series/{role}/files/{file_name}", "/v1/jobs/{job_id}/events"}) {
    EXPECT_TRUE(doc["paths"].contains(path)) << path;
  }
  EXPECT_EQ(doc["components"]["securitySchemes"]["bearerAuth"]["scheme"], "bearer");
  // Every $ref points at something the document defines.
  std::function<void(const json&)> check = [&](const json& node) {
    if (node.is_object()) {
      for (const auto& [key, value] : node.items()) {
        if (key == "$ref") {
          const json::json_pointer pointer(value.get<std::string>().substr(1));
          EXPECT_TRUE(doc.contains(pointer)) << value;
        } else {
          check(value);
        }
      }
    } else if (node.is_array()) {
      for (const json& item : node) check(item);
    }
  };
  check(doc);
  EXPECT_EQ(Call(http::verb::get, "/healthz").Json()["status"], "SERVING");
}

}  // namespace
}  // namespace fracrecon::server
