// No patient data leaks from the real fracrecond (a child process on
// loopback): the phantom case's files get marker values in PatientName and
// PatientID, are uploaded over gRPC, and (when DCMTK's storescu is installed)
// also pushed to the C-STORE receiver; a job runs from each. Then none of the
// markers may appear in the server's log output, the audit log, /metrics, the
// job records (over the API and in the SQLite files on disk), the received
// series listing, the result JSON or any other file the server wrote outside
// the stored DICOM instances themselves. As a control, the markers are found
// in those stored instances, so the search can see them.
#include <netinet/in.h>
#include <sys/socket.h>

#include <fstream>
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/core/sha256.h"
#include "tests/integration/server_process.h"
#include "tests/integration/server_grpc_upload.h"
#include "tests/integration/server_phantom_case.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using namespace std::chrono_literals;
using fracrecon::testing::ReadFile;
using fracrecon::testing::ServerProcess;
using fracrecon::testing::TempDir;
using nlohmann::json;

// PatientName = family^given; each component and the ID are searched alone.
constexpr char kFamily[] = "XYZZYFAMILYMARK";
constexpr char kGiven[] = "PLUGHGIVENMARK";
constexpr char kPatientId[] = "PID31415926MARK";
const std::vector<std::string> kMarkers = {kFamily, kGiven, kPatientId};

std::vector<fs::path> SortedFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

void MarkPatient(const fs::path& file) {
  DcmFileFormat format;
  ASSERT_TRUE(format.loadFile(file.string().c_str()).good()) << file;
  format.loadAllDataIntoMemory();
  const E_TransferSyntax xfer = format.getDataset()->getOriginalXfer();
  DcmDataset& d = *format.getDataset();
  ASSERT_TRUE(d.putAndInsertString(DCM_PatientName, (std::string(kFamily) + "^" + kGiven).c_str()).good());
  ASSERT_TRUE(d.putAndInsertString(DCM_PatientID, kPatientId).good());
  ASSERT_TRUE(format.saveFile(file.string().c_str(), xfer).good()) << file;
}

// The markers found in `text` (case-insensitively), named with `where`.
std::vector<std::string> Leaks(const std::string& where, const std::string& text) {
  std::string lower(text.size(), '\0');
  std::transform(text.begin(), text.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  std::vector<std::string> found;
  for (const std::string& marker : kMarkers) {
    std::string m(marker.size(), '\0');
    std::transform(marker.begin(), marker.end(), m.begin(), [](unsigned char c) { return std::tolower(c); });
    if (lower.find(m) != std::string::npos) found.push_back(marker + " in " + where);
  }
  return found;
}

std::string Http(int port, http::verb method, const std::string& target, const std::string& body = "") {
  asio::io_context io;
  tcp::socket socket(io);
  socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)));
  http::request<http::string_body> req{method, target, 11};
  req.set(http::field::host, "127.0.0.1");
  if (!body.empty()) req.set(http::field::content_type, "application/json");
  req.body() = body;
  req.prepare_payload();
  http::write(socket, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  http::read(socket, buffer, res);
  EXPECT_LT(res.result_int(), 300u) << target << ": " << res.body();
  return res.body();
}

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address);
  socklen_t length = sizeof address;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  ::close(fd);
  return ntohs(address.sin_port);
}

std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = 60s) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + timeout);
  return context;
}


// Starts the job and watches it to its end: the last event.
v1::JobEvent RunJob(v1::Reconstruction::Stub& stub, const std::string& job_id) {
  v1::StartJobRequest start;
  start.set_job_id(job_id);
  v1::Job started;
  const grpc::Status status = stub.StartJob(Context().get(), start, &started);
  EXPECT_TRUE(status.ok()) << status.error_message();
  v1::WatchJobRequest watch;
  watch.set_job_id(job_id);
  auto context = Context(600s);
  auto reader = stub.WatchJob(context.get(), watch);
  v1::JobEvent event, last;
  while (reader->Read(&event)) last = event;
  EXPECT_TRUE(reader->Finish().ok());
  return last;
}

TEST(ServerPhi, MarkedPatientNameAndIdAppearInNoLogMetricRecordOrResult) {
  TempDir dir("phi");
  const fs::path case_dir = dir / "case";
  const auto generated = testing::WriteSmallPhantomCase(case_dir, 3, 4);
  ASSERT_TRUE(generated);
  for (const char* role : {"fractured", "intact"}) {
    for (const fs::path& f : SortedFiles(case_dir / role)) ASSERT_NO_FATAL_FAILURE(MarkPatient(f));
  }
  ASSERT_FALSE(Leaks("a marked slice", ReadFile(SortedFiles(case_dir / "fractured").front())).empty())
      << "the markers did not go into the files";

  const bool have_storescu = std::system("command -v storescu > /dev/null 2>&1") == 0;
  const int dicom_port = FreePort();
  const fs::path data = dir / "data";
  const fs::path log = dir / "server.log";
  // JSON logs (--log-format json): what a log shipper would index is searched too.
  std::vector<std::string> extra = {"--log-format", "json"};
  if (have_storescu) {
    for (std::string arg : {"--dicom-port", "", "--dicom-allow", "PHITEST", "--dicom-quiet-s", "1"})
      extra.push_back(arg.empty() ? std::to_string(dicom_port) : arg);
  }
  std::string why;
  auto server = ServerProcess::Start({.data_dir = data, .log_file = log, .extra_args = extra}, &why);
  ASSERT_TRUE(server) << why;
  auto stub = v1::Reconstruction::NewStub(
      grpc::CreateChannel(server->grpc_address(), grpc::InsecureChannelCredentials()));

  // A job from uploads.
  v1::CreateJobRequest create;
  create.set_request_id("phi-upload");
  create.set_display_name("phi test");
  v1::Job job;
  ASSERT_TRUE(stub->CreateJob(Context().get(), create, &job).ok());
  std::vector<std::string> job_ids = {job.job_id()};
  ASSERT_NO_FATAL_FAILURE(
      fracrecon::testing::UploadWholeFiles(*stub, job.job_id(), v1::SERIES_ROLE_FRACTURED, SortedFiles(case_dir / "fractured")));
  ASSERT_NO_FATAL_FAILURE(
      fracrecon::testing::UploadWholeFiles(*stub, job.job_id(), v1::SERIES_ROLE_INTACT, SortedFiles(case_dir / "intact")));
  for (v1::SeriesRole role : {v1::SERIES_ROLE_FRACTURED, v1::SERIES_ROLE_INTACT}) {
    v1::CommitSeriesRequest commit;
    commit.set_job_id(job.job_id());
    commit.set_role(role);
    v1::Series series;
    const grpc::Status committed = stub->CommitSeries(Context().get(), commit, &series);
    ASSERT_TRUE(committed.ok()) << committed.error_message();
  }
  const v1::JobEvent uploaded_end = RunJob(*stub, job.job_id());
  EXPECT_EQ(uploaded_end.state(), v1::JOB_STATE_SUCCEEDED) << uploaded_end.error().message();

  // A job from a C-STORE push of the same (marked) series.
  if (have_storescu) {
    const std::string push = "storescu -aet PHITEST -aec FRACRECON 127.0.0.1 " + std::to_string(dicom_port) +
                             " +sd " + (case_dir / "fractured").string() + " " +
                             (case_dir / "intact").string() + " >> " + (dir / "storescu.log").string() +
                             " 2>&1";
    ASSERT_EQ(std::system(push.c_str()), 0) << "storescu failed; see " << (dir / "storescu.log");
    json listed;
    for (int i = 0; i < 100; ++i) {
      std::this_thread::sleep_for(200ms);
      listed =
          json::parse(Http(server->http_port(), http::verb::get, "/v1/received-series?complete_only=true"));
      if (listed.value("series", json::array()).size() == 2) break;
    }
    ASSERT_EQ(listed.value("series", json::array()).size(), 2u) << listed.dump();
    v1::CreateJobRequest from_pacs;
    from_pacs.set_request_id("phi-cstore");
    const json& series = listed["series"];
    // Which is which: the fractured series has as many files as the case's fractured folder.
    const auto files = [](const json& s) { return s.value("files", 0); };
    const bool first_is_fractured =
        files(series[0]) == static_cast<int>(SortedFiles(case_dir / "fractured").size());
    from_pacs.set_fractured_series_instance_uid(
        series[first_is_fractured ? 0 : 1].value("series_instance_uid", ""));
    from_pacs.set_intact_series_instance_uid(
        series[first_is_fractured ? 1 : 0].value("series_instance_uid", ""));
    v1::Job pacs_job;
    const grpc::Status created = stub->CreateJob(Context().get(), from_pacs, &pacs_job);
    ASSERT_TRUE(created.ok()) << created.error_message();
    job_ids.push_back(pacs_job.job_id());
    const v1::JobEvent pushed_end = RunJob(*stub, pacs_job.job_id());
    EXPECT_EQ(pushed_end.state(), v1::JOB_STATE_SUCCEEDED) << pushed_end.error().message();
  } else {
    std::cout << "storescu not installed: the C-STORE part is skipped (script/bootstrap installs dcmtk)\n";
  }

  // Everything the server says about the jobs, over both APIs.
  std::vector<std::string> leaks;
  const auto search = [&](const std::string& where, const std::string& text) {
    for (std::string& l : Leaks(where, text)) leaks.push_back(std::move(l));
  };
  const int port = server->http_port();
  search("/metrics", Http(port, http::verb::get, "/metrics"));
  search("GET /v1/jobs", Http(port, http::verb::get, "/v1/jobs"));
  if (have_storescu) search("GET /v1/received-series", Http(port, http::verb::get, "/v1/received-series"));
  for (const std::string& id : job_ids) {
    search("GET /v1/jobs/" + id, Http(port, http::verb::get, "/v1/jobs/" + id));
    const std::string result = Http(port, http::verb::get, "/v1/jobs/" + id + "/result");
    EXPECT_NE(result.find("fragments"), std::string::npos) << result.substr(0, 400);
    search("GET /v1/jobs/" + id + "/result", result);
    v1::GetJobRequest get;
    get.set_job_id(id);
    v1::Job record;
    ASSERT_TRUE(stub->GetJob(Context().get(), get, &record).ok());
    search("GetJob " + id, record.DebugString());
    v1::GetResultRequest get_result;
    get_result.set_job_id(id);
    v1::JobResult result_message;
    ASSERT_TRUE(stub->GetResult(Context().get(), get_result, &result_message).ok());
    search("GetResult " + id, result_message.DebugString());
  }
  server->Stop();  // flushes the logs, checkpoints SQLite's WAL

  // Every file the server wrote, except the DICOM instances it stores: the
  // logs, the audit log, jobs.db (and -wal), tokens.db, digests, manifests,
  // and every artifact of the result directories (result.json, report.html...).
  search("the server's log output", ReadFile(log));
  // Every log line is one JSON object; the only other line is the "listening"
  // line on stdout that scripts read (the log file holds both streams).
  int json_lines = 0;
  {
    std::ifstream in(log);
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("fracrecond listening ", 0) == 0) continue;
      const nlohmann::json entry = nlohmann::json::parse(line, nullptr, false);
      EXPECT_TRUE(entry.is_object() && entry.contains("msg") && entry.contains("level")) << "not a JSON log line: "
                                                                                         << line;
      ++json_lines;
    }
  }
  EXPECT_GT(json_lines, 5);
  int stored_instances_with_markers = 0;
  int searched = 0;
  for (const auto& entry : fs::recursive_directory_iterator(data)) {
    if (!entry.is_regular_file()) continue;
    const std::string rel = fs::relative(entry.path(), data).generic_string();
    const bool instance = rel.find("/uploads/") != std::string::npos || rel.rfind("received/", 0) == 0;
    const std::string bytes = ReadFile(entry.path());
    if (instance) {
      if (!Leaks(rel, bytes).empty()) ++stored_instances_with_markers;
      continue;
    }
    ++searched;
    search(rel, bytes);
  }
  EXPECT_GT(searched, 10) << "too few server files to search";
  EXPECT_GT(stored_instances_with_markers, 100)
      << "the control failed: no marker found in the stored instances";
  EXPECT_TRUE(leaks.empty()) << [&] {
    std::string s = "patient data leaked:";
    for (const std::string& l : leaks) s += "\n  " + l;
    return s;
  }();
  std::cout << "searched " << searched << " server files, the log, /metrics and the API answers for "
            << job_ids.size() << " jobs; markers only in the " << stored_instances_with_markers
            << " stored instances\n";
}

}  // namespace
}  // namespace fracrecon::server
