// The REST adapter's multi-file DICOM ingests on 127.0.0.1 (ephemeral port,
// bearer tokens): DICOMweb STOW-RS (POST /dicomweb/studies, multipart/related)
// into the received-series store the C-STORE receiver uses, answered with the
// Store Instances Response Module (DICOM JSON) and 200/202/409, then a job
// made of two STOW-RS series; multipart/form-data upload into a job's series;
// hostile multipart bodies refused as 400 problem details (413 past the size
// limit); the OpenAPI document lists both routes.
#include <algorithm>
#include <fstream>

#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "engine/io/dicom_writer.h"
#include "server/api/rest_server.h"
#include "server/core/audit_log.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/received_series_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"
#include "tests/integration/hostile_dicom.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::ReadFile;
using fracrecon::testing::TubePhantom;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr char kCtImageStorage[] = "1.2.840.10008.5.1.4.1.1.2";
constexpr char kMrImageStorage[] = "1.2.840.10008.5.1.4.1.1.4";  // same length as kCtImageStorage
constexpr char kBoundary[] = "fracrecon-test-7d3f";
constexpr int kMaxParts = 64;
constexpr int64_t kMaxMultipartBytes = 4 << 20;

struct Answer {
  int status = 0;
  std::string content_type, body;
  json Json() const { return json::parse(body, nullptr, false); }
};

struct Series {
  io::WrittenSeries written;
  std::vector<fs::path> files;  // sorted
};

// multipart/related (STOW-RS) body: one application/dicom part per payload.
std::string RelatedBody(const std::vector<std::string>& payloads, const std::string& part_type = "application/dicom") {
  std::string body;
  for (const std::string& payload : payloads) {
    body += std::string("--") + kBoundary + "\r\nContent-Type: " + part_type + "\r\n\r\n";
    body += payload;
    body += "\r\n";
  }
  return body + "--" + kBoundary + "--\r\n";
}

std::string RelatedType() {
  return std::string("multipart/related; type=\"application/dicom\"; boundary=") + kBoundary;
}

class ServerStowTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("stow");
    tokens_ = std::move(TokenStore::Open(dir_->path() / "tokens.db")).value();
    token_ = tokens_->Create("pacs-bridge", false)->token;
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path() / "jobs");
    // No quiet period: a stored series is complete at once (the C-STORE test covers the wait).
    received_ = std::make_unique<ReceivedSeriesStore>(dir_->path() / "received", 0ms);
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    audit_ = std::move(AuditLog::Open(dir_->path() / "audit.log")).value();
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_, audit_.get(),
                                                       received_.get());
    auto rest = RestServer::Start(*service_, {.address = "127.0.0.1",
                                              .port = 0,
                                              .max_multipart_bytes = kMaxMultipartBytes,
                                              .max_multipart_parts = kMaxParts,
                                              .tokens = tokens_.get(),
                                              .received = received_.get()});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    rest_ = std::move(rest).value();
  }
  void TearDown() override {
    if (rest_) rest_->Stop();
    if (manager_) manager_->Shutdown();
  }

  Answer Call(http::verb method, const std::string& target, const std::string& body = "",
              const std::string& content_type = "application/json", bool with_token = true) {
    asio::io_context io;
    tcp::socket socket(io);
    socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port())));
    http::request<http::string_body> req{method, target, 11};
    req.set(http::field::host, "127.0.0.1");
    if (with_token) req.set(http::field::authorization, "Bearer " + token_);
    if (!content_type.empty()) req.set(http::field::content_type, content_type);
    req.set(http::field::accept, "application/dicom+json");
    req.body() = body;
    req.prepare_payload();
    http::write(socket, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64 << 20);
    boost::system::error_code ec;
    http::read(socket, buffer, parser, ec);
    if (ec) return {-1, "", ec.message()};
    const auto& res = parser.get();
    return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]), res.body()};
  }

  // Sends `head` (request line and headers, no body) and reads the answer.
  Answer HeadersOnly(const std::string& head) {
    asio::io_context io;
    tcp::socket socket(io);
    socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port())));
    asio::write(socket, asio::buffer(head));
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    boost::system::error_code ec;
    http::read(socket, buffer, res, ec);
    if (ec) return {-1, "", ec.message()};
    return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]), res.body()};
  }

  Series Write(const std::string& name, int series_number) {
    Series s;
    io::CtSeriesMetadata metadata;
    metadata.uid_seed = 47;
    metadata.series_number = series_number;
    metadata.patient_name = "LEAKMARKER^Secret";
    metadata.patient_id = "LEAKMARKER-ID";
    auto written = io::WriteCtSeries(TubePhantom(), dir_->path() / name, metadata);
    EXPECT_TRUE(written.ok()) << written.error().ToString();
    if (written.ok()) s.written = written.value();
    for (const auto& e : fs::directory_iterator(dir_->path() / name)) s.files.push_back(e.path());
    std::sort(s.files.begin(), s.files.end());
    return s;
  }

  static std::vector<std::string> Payloads(const std::vector<fs::path>& files) {
    std::vector<std::string> out;
    for (const fs::path& f : files) out.push_back(ReadFile(f));
    return out;
  }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<TokenStore> tokens_;
  std::string token_;
  std::unique_ptr<AuditLog> audit_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  std::unique_ptr<ReceivedSeriesStore> received_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<RestServer> rest_;
};

void ExpectProblem(const Answer& answer, int status, const std::string& code, const std::string& detail_part) {
  EXPECT_EQ(answer.status, status) << answer.body;
  EXPECT_EQ(answer.content_type, "application/problem+json") << answer.body;
  const json problem = json::parse(answer.body, nullptr, false);
  ASSERT_TRUE(problem.is_object()) << answer.body;
  EXPECT_EQ(problem["code"], code);
  EXPECT_EQ(problem["status"], status);
  EXPECT_NE(problem.value("detail", "").find(detail_part), std::string::npos) << problem["detail"];
}

// The items of a DICOM JSON sequence attribute (empty when absent).
std::vector<json> Items(const json& response, const char* tag) {
  if (!response.contains(tag)) return {};
  EXPECT_EQ(response[tag]["vr"], "SQ");
  return response[tag]["Value"].get<std::vector<json>>();
}

std::string Uid(const json& item, const char* tag) {
  if (!item.contains(tag) || !item[tag].contains("Value")) return {};
  return item[tag]["Value"][0].get<std::string>();
}

TEST_F(ServerStowTest, StowRsStoresTwoSeriesAndAJobIsMadeOfThem) {
  const Series fractured = Write("fractured", 1);
  const Series intact = Write("intact", 2);
  ASSERT_EQ(fractured.files.size(), 24u);

  for (const Series* series : {&fractured, &intact}) {
    const Answer answer =
        Call(http::verb::post, "/dicomweb/studies", RelatedBody(Payloads(series->files)), RelatedType());
    ASSERT_EQ(answer.status, 200) << answer.body;
    EXPECT_EQ(answer.content_type, "application/dicom+json");
    const json response = answer.Json();
    ASSERT_TRUE(response.is_object()) << answer.body;
    EXPECT_FALSE(response.contains("00081198")) << "no FailedSOPSequence when all are stored";
    const std::vector<json> stored = Items(response, "00081199");
    ASSERT_EQ(stored.size(), 24u);
    for (const json& item : stored) {
      EXPECT_EQ(Uid(item, "00081150"), kCtImageStorage);
      EXPECT_FALSE(Uid(item, "00081155").empty());
      EXPECT_EQ(item["00081155"]["vr"], "UI");
    }
    // Every file is in the store, byte for byte as sent.
    std::vector<fs::path> kept;
    auto found = received_->Find(series->written.series_instance_uid, NowMs(), &kept);
    ASSERT_TRUE(found.ok()) << found.error().message;
    EXPECT_EQ(found->files, 24);
    EXPECT_EQ(found->study_instance_uid, series->written.study_instance_uid);
    ASSERT_EQ(kept.size(), 24u);
    std::vector<std::string> sent_digests, kept_digests;
    for (const fs::path& f : series->files) sent_digests.push_back(Sha256Hex(ReadFile(f)));
    for (const fs::path& f : kept) kept_digests.push_back(Sha256Hex(ReadFile(f)));
    std::sort(sent_digests.begin(), sent_digests.end());
    std::sort(kept_digests.begin(), kept_digests.end());
    EXPECT_EQ(sent_digests, kept_digests);
    EXPECT_EQ(answer.body.find("LEAKMARKER"), std::string::npos);
  }

  // Listed with the C-STORE series, and a job is made of the two.
  const Answer listed = Call(http::verb::get, "/v1/received-series?complete_only=true", "", "");
  ASSERT_EQ(listed.status, 200) << listed.body;
  ASSERT_EQ(listed.Json()["series"].size(), 2u) << listed.body;
  const json create{{"request_id", "from-stow"},
                    {"fractured_series_instance_uid", fractured.written.series_instance_uid},
                    {"intact_series_instance_uid", intact.written.series_instance_uid}};
  const Answer created = Call(http::verb::post, "/v1/jobs", create.dump());
  ASSERT_EQ(created.status, 201) << created.body;
  const json job = created.Json();
  EXPECT_EQ(job["state"], "JOB_STATE_CREATED");
  ASSERT_EQ(job["series"].size(), 2u);
  for (const json& s : job["series"]) {
    EXPECT_EQ(s["committed"], true);
    EXPECT_EQ(s["files"], 24);
  }
  EXPECT_EQ(created.body.find("LEAKMARKER"), std::string::npos);
  // Stored instances are counted.
  EXPECT_EQ(metrics_.Get("fracrecon_stow_instances_total", "outcome=\"stored\""), 48.0);
}

TEST_F(ServerStowTest, StowRsAnswersPerInstanceFailuresWith202And409) {
  const Series series = Write("mixed", 1);
  const std::string good = ReadFile(series.files[0]);
  std::string mr = ReadFile(series.files[1]);  // the same file claiming MR Image Storage
  for (size_t at = mr.find(kCtImageStorage); at != std::string::npos; at = mr.find(kCtImageStorage, at))
    mr.replace(at, sizeof kCtImageStorage - 1, kMrImageStorage);
  const std::string not_dicom = "just some bytes, not a DICOM file";
  const std::string study = series.written.study_instance_uid;

  // Some stored, some not: 202, each failure with its reason.
  Answer answer = Call(http::verb::post, "/dicomweb/studies/" + study, RelatedBody({good, not_dicom, mr}),
                       RelatedType());
  ASSERT_EQ(answer.status, 202) << answer.body;
  json response = answer.Json();
  ASSERT_EQ(Items(response, "00081199").size(), 1u);
  const std::vector<json> failed = Items(response, "00081198");
  ASSERT_EQ(failed.size(), 2u);
  EXPECT_EQ(failed[0]["00081197"]["Value"][0], 0xC000);  // cannot understand
  EXPECT_EQ(failed[1]["00081197"]["Value"][0], 0x0122);  // SOP class not supported
  EXPECT_EQ(Uid(failed[1], "00081150"), kMrImageStorage);
  EXPECT_EQ(received_->Find(series.written.series_instance_uid, NowMs())->files, 1);

  // None stored: 409. Instances of another study than the URI's fail with 0xC409.
  answer = Call(http::verb::post, "/dicomweb/studies/1.2.3.4", RelatedBody({good, not_dicom}), RelatedType());
  ASSERT_EQ(answer.status, 409) << answer.body;
  response = answer.Json();
  EXPECT_FALSE(response.contains("00081199"));
  ASSERT_EQ(Items(response, "00081198").size(), 2u);
  EXPECT_EQ(Items(response, "00081198")[0]["00081197"]["Value"][0], 0xC409);
  // A part of another media type is not stored either.
  answer = Call(http::verb::post, "/dicomweb/studies", RelatedBody({good}, "application/octet-stream"),
                RelatedType());
  ASSERT_EQ(answer.status, 409) << answer.body;
  EXPECT_EQ(Items(answer.Json(), "00081198")[0]["00081197"]["Value"][0], 0xC000);
  // A truncated file (its header cut short) is refused, never stored.
  answer = Call(http::verb::post, "/dicomweb/studies", RelatedBody({good.substr(0, 200)}), RelatedType());
  ASSERT_EQ(answer.status, 409) << answer.body;
  EXPECT_EQ(received_->Find(series.written.series_instance_uid, NowMs())->files, 1);
  EXPECT_EQ(metrics_.Get("fracrecon_stow_instances_total", "outcome=\"failed\""), 6.0);
}

// The structure guard runs on every STOW-RS part before DCMTK reads it: 20000
// nested sequences after the pixel data would overflow DCMTK's recursive
// parser on the connection thread (and end the server). Each request is one
// line in the audit log.
TEST_F(ServerStowTest, DeeplyNestedInstanceIsRefusedAndTheRequestIsAudited) {
  const Series series = Write("nested", 1);
  const std::string good = ReadFile(series.files[0]);
  const std::string nested = ReadFile(series.files[1]) + testing::hostile_dicom::NestedUndefined(20000);
  Answer answer = Call(http::verb::post, "/dicomweb/studies", RelatedBody({good, nested}), RelatedType());
  ASSERT_EQ(answer.status, 202) << answer.body;
  const std::vector<json> failed = Items(answer.Json(), "00081198");
  ASSERT_EQ(failed.size(), 1u);
  EXPECT_EQ(failed[0]["00081197"]["Value"][0], 0xC000);
  EXPECT_EQ(received_->Find(series.written.series_instance_uid, NowMs())->files, 1);
  EXPECT_EQ(Call(http::verb::get, "/healthz").status, 200);  // still serving

  answer = Call(http::verb::post, "/dicomweb/studies/" + series.written.study_instance_uid, RelatedBody({good}),
                RelatedType());
  ASSERT_EQ(answer.status, 200) << answer.body;
  std::vector<json> stow;
  std::ifstream in(dir_->path() / "audit.log");
  for (std::string line; std::getline(in, line);) {
    const json entry = json::parse(line);
    if (entry["action"] == "stow-rs") stow.push_back(entry);
  }
  ASSERT_EQ(stow.size(), 2u);
  EXPECT_EQ(stow[0]["principal"], "pacs-bridge");
  EXPECT_EQ(stow[0]["outcome"], "INVALID_ARGUMENT");
  EXPECT_EQ(stow[0]["detail"], "1 stored, 1 refused");
  EXPECT_EQ(stow[1]["outcome"], "OK");
  EXPECT_EQ(stow[1]["detail"], "study " + series.written.study_instance_uid + ": 1 stored, 0 refused");
}

TEST_F(ServerStowTest, HostileMultipartIsRefusedWithProblemDetails) {
  const Series series = Write("hostile", 1);
  const std::string good = ReadFile(series.files[0]);
  const std::string part = std::string("--") + kBoundary + "\r\nContent-Type: application/dicom\r\n\r\n" + good;
  const std::string stow = "/dicomweb/studies";

  ExpectProblem(Call(http::verb::post, stow, RelatedBody({good}), "multipart/related; type=\"application/dicom\""),
                400, "INVALID_ARGUMENT", "no boundary");
  ExpectProblem(Call(http::verb::post, stow, part, RelatedType()), 400, "INVALID_ARGUMENT", "not terminated");
  ExpectProblem(Call(http::verb::post, stow, part + "\r\n--" + kBoundary, RelatedType()), 400,
                "INVALID_ARGUMENT", "close delimiter");
  ExpectProblem(Call(http::verb::post, stow, "no boundary anywhere in here", RelatedType()), 400,
                "INVALID_ARGUMENT", "does not contain the boundary");
  ExpectProblem(Call(http::verb::post, stow, std::string("--") + kBoundary + "--\r\n", RelatedType()), 400,
                "INVALID_ARGUMENT", "no parts");
  const std::string long_boundary(71, 'b');
  ExpectProblem(Call(http::verb::post, stow, "--" + long_boundary + "--",
                     "multipart/related; type=\"application/dicom\"; boundary=" + long_boundary),
                400, "INVALID_ARGUMENT", "1..70");
  ExpectProblem(Call(http::verb::post, stow, "x", "multipart/related; type=\"application/dicom; boundary=x"), 400,
                "INVALID_ARGUMENT", "unterminated quoted");
  // Oversized part headers, too many parts: 400; a body past the limit: 413.
  const std::string huge_header = std::string("--") + kBoundary + "\r\nX-Padding: " + std::string(9000, 'p') +
                                  "\r\n\r\n" + good + "\r\n--" + kBoundary + "--\r\n";
  ExpectProblem(Call(http::verb::post, stow, huge_header, RelatedType()), 400, "INVALID_ARGUMENT",
                "headers larger than");
  ExpectProblem(Call(http::verb::post, stow, RelatedBody(std::vector<std::string>(kMaxParts + 1, "x")),
                     RelatedType()),
                400, "INVALID_ARGUMENT", "more than 64 parts");
  // A declared length past the limit is refused before the body: the client
  // asked for 100-continue and gets the refusal instead.
  ExpectProblem(HeadersOnly("POST /dicomweb/studies HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " +
                            token_ + "\r\nContent-Type: " + RelatedType() +
                            "\r\nExpect: 100-continue\r\nContent-Length: " +
                            std::to_string(kMaxMultipartBytes + 1) + "\r\n\r\n"),
                413, "RESOURCE_EXHAUSTED", "larger than");
  // A raw upload keeps its own (here larger) limit: a 5 MiB PUT is not refused as oversized.
  EXPECT_NE(Call(http::verb::put, "/v1/jobs/j-none/series/fractured/files/a.dcm?sha256=" + Sha256Hex("a"),
                 std::string(kMaxMultipartBytes + (1 << 20), 'z'), "application/dicom")
                .status,
            413);
  ExpectProblem(Call(http::verb::post, stow, part + "\r\n--" + kBoundary + "--\r\n",
                     std::string("multipart/related; type=\"application/dicom\"; boundary=") + kBoundary +
                         "; boundary=other"),
                400, "INVALID_ARGUMENT", "given twice");
  // Not multipart/related, or metadata instead of Part-10 instances: 415.
  ExpectProblem(Call(http::verb::post, stow, good, "application/dicom"), 415, "INVALID_ARGUMENT",
                "multipart/related");
  ExpectProblem(Call(http::verb::post, stow, RelatedBody({"[]"}),
                     std::string("multipart/related; type=\"application/dicom+json\"; boundary=") + kBoundary),
                415, "INVALID_ARGUMENT", "Part-10");
  // A token is needed; the study in the URI must be a UID.
  const Answer anonymous = Call(http::verb::post, stow, RelatedBody({good}), RelatedType(), false);
  EXPECT_EQ(anonymous.status, 401);
  ExpectProblem(Call(http::verb::post, stow + "/not-a-uid", RelatedBody({good}), RelatedType()), 400,
                "INVALID_ARGUMENT", "not a DICOM UID");
  // Nothing of all that was stored; the server still serves.
  EXPECT_TRUE(received_->List(NowMs())->empty());
  EXPECT_EQ(Call(http::verb::post, stow, RelatedBody({good}), RelatedType()).status, 200);
}

TEST_F(ServerStowTest, MultipartFormDataUploadsSeveralFilesIntoAJobSeries) {
  const Series series = Write("form", 1);
  const Answer created = Call(http::verb::post, "/v1/jobs", R"({"request_id":"form-upload"})");
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string job_id = created.Json()["job_id"];
  const std::string target = "/v1/jobs/" + job_id + "/series/fractured/files";
  const std::string form_type = std::string("multipart/form-data; boundary=") + kBoundary;
  auto form = [](const std::vector<std::tuple<std::string, std::string, std::string>>& fields) {
    std::string body;
    for (const auto& [name, filename, value] : fields) {
      body += std::string("--") + kBoundary + "\r\nContent-Disposition: form-data; name=\"" + name + "\"";
      if (!filename.empty()) body += "; filename=\"" + filename + "\"\r\nContent-Type: application/dicom";
      body += "\r\n\r\n" + value + "\r\n";
    }
    return body + "--" + kBoundary + "--\r\n";
  };

  // Refusals first: nothing is stored by them.
  const std::string first = ReadFile(series.files[0]);
  ExpectProblem(Call(http::verb::post, target, form({{"file", "IM00001.dcm", first}}), form_type), 400,
                "INVALID_ARGUMENT", "1 file parts but 0 sha256");
  ExpectProblem(Call(http::verb::post, target,
                     form({{"file", "", first}, {"sha256", "", Sha256Hex(first)}}), form_type),
                400, "INVALID_ARGUMENT", "needs a filename");
  ExpectProblem(Call(http::verb::post, target, form({{"comment", "", "hello"}}), form_type), 400,
                "INVALID_ARGUMENT", "unknown field");
  ExpectProblem(Call(http::verb::post, target,
                     form({{"file", "IM00001.dcm", first}, {"sha256", "", Sha256Hex("other bytes")}}), form_type),
                400, "INVALID_ARGUMENT", "IM00001.dcm");
  ExpectProblem(Call(http::verb::post, target, form({{"file", "../escape.dcm", first}, {"sha256", "", Sha256Hex(first)}}),
                     form_type),
                400, "INVALID_ARGUMENT", "");
  ExpectProblem(Call(http::verb::post, target, "--" + std::string(kBoundary) + "\r\n\r\nunterminated", form_type),
                400, "INVALID_ARGUMENT", "not terminated");

  // The whole series in one request, each file with its SHA-256.
  std::vector<std::tuple<std::string, std::string, std::string>> fields;
  int64_t total = 0;
  for (const fs::path& f : series.files) {
    const std::string data = ReadFile(f);
    total += static_cast<int64_t>(data.size());
    fields.emplace_back("file", f.filename().string(), data);
    fields.emplace_back("sha256", "", Sha256Hex(data));
  }
  const Answer uploaded = Call(http::verb::post, target, form(fields), form_type);
  ASSERT_EQ(uploaded.status, 201) << uploaded.body;
  const json response = uploaded.Json();
  ASSERT_EQ(response["files"].size(), 24u);
  EXPECT_EQ(response["files"][0]["file_name"], "IM00001.dcm");
  EXPECT_EQ(response["files"][0]["sha256"], Sha256Hex(first));
  EXPECT_EQ(std::stoll(response["bytes_received"].get<std::string>()), total);

  const Answer committed = Call(http::verb::post, "/v1/jobs/" + job_id + "/series/fractured:commit");
  ASSERT_EQ(committed.status, 200) << committed.body;
  EXPECT_EQ(committed.Json()["files"], 24);
  EXPECT_EQ(committed.Json()["series_instance_uid"], series.written.series_instance_uid);
}

TEST_F(ServerStowTest, OpenApiDocumentDescribesStowAndMultipartUpload) {
  const Answer answer = Call(http::verb::get, "/v1/openapi.json", "", "");
  ASSERT_EQ(answer.status, 200);
  const json doc = answer.Json();
  ASSERT_TRUE(doc.is_object());
  EXPECT_TRUE(doc["paths"]["/dicomweb/studies"].contains("post"));
  EXPECT_TRUE(doc["paths"]["/dicomweb/studies/{study}"].contains("post"));
  EXPECT_TRUE(doc["paths"]["/v1/jobs/{job_id}/series/{role}/files"]["post"]["requestBody"]["content"].contains(
      "multipart/form-data"));
  for (const char* status : {"200", "202", "409"}) {
    EXPECT_EQ(doc["paths"]["/dicomweb/studies"]["post"]["responses"][status]["$ref"],
              "#/components/responses/StowResponse");
  }
  EXPECT_TRUE(doc["components"]["responses"]["StowResponse"]["content"].contains("application/dicom+json"));
}

}  // namespace
}  // namespace fracrecon::server
