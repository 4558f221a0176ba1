// The DICOM C-STORE receiver on 127.0.0.1 with a real DICOM client: DCMTK's
// storescu pushes two series the test writes with the project's DICOM writer;
// the series are listed by study and series UID once the quiet period passed,
// and a job is made of them through gRPC (fractured + intact, committed).
// Calling AE titles not on the allow-list and a wrong called AE are refused.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "engine/io/dicom_writer.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/api/grpc_service.h"
#include "server/core/audit_log.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/received_series_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/dicom/dicom_receiver.h"
#include "tests/integration/hostile_dicom.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::TubePhantom;
using fracrecon::testing::ReadFile;
using namespace std::chrono_literals;

constexpr char kPatientMarker[] = "LEAKMARKER^Secret";

// A port the kernel just handed out on loopback (closed again for the receiver;
// DCMTK cannot report an ephemeral port it bound itself).
int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address);
  socklen_t length = sizeof address;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  ::close(fd);
  return ntohs(address.sin_port);
}

std::string StoreScu() {
  for (const char* candidate : {"/usr/bin/storescu", "/usr/local/bin/storescu"}) {
    if (::access(candidate, X_OK) == 0) return candidate;
  }
  return {};
}

class ServerDicomTest : public ::testing::Test {
 protected:
  void SetUp() override {
    storescu_ = StoreScu();
    if (storescu_.empty())
      GTEST_SKIP() << "DCMTK's storescu is not installed (script/bootstrap installs dcmtk)";
    dir_ = std::make_unique<testing::TempDir>("dicom");
    // The receiver's view: a long quiet period, so what it just received is not complete yet.
    receiving_ = std::make_unique<ReceivedSeriesStore>(dir_->path() / "received", 3600s);
    port_ = FreePort();
    audit_ = std::move(AuditLog::Open(dir_->path() / "audit.log")).value();
    auto receiver = DicomReceiver::Start(*receiving_, {.ae_title = "FRACRECON",
                                                       .port = port_,
                                                       .allowed_calling_ae_titles = {"TESTPACS", "OTHER"},
                                                       .audit = audit_.get()});
    ASSERT_TRUE(receiver.ok()) << receiver.error().message;
    receiver_ = std::move(receiver).value();

    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path() / "jobs");
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
  }
  void TearDown() override {
    stub_.reset();
    if (grpc_) grpc_->Shutdown();
    if (receiver_) receiver_->Stop();
    if (manager_) manager_->Shutdown();
  }

  // The service and its gRPC server over a view of the received series with the given quiet period.
  void StartService(std::chrono::milliseconds quiet) {
    stub_.reset();
    if (grpc_) grpc_->Shutdown();
    grpc_.reset();
    service_.reset();
    service_store_ = std::make_unique<ReceivedSeriesStore>(dir_->path() / "received", quiet);
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_,
                                                       audit_.get(), service_store_.get());
    auto grpc = GrpcServer::Start(*service_, {.listen = "127.0.0.1:0", .enable_reflection = false});
    ASSERT_TRUE(grpc.ok()) << grpc.error().message;
    grpc_ = std::move(grpc).value();
    stub_ = v1::Reconstruction::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(grpc_->port()),
                                                            grpc::InsecureChannelCredentials()));
  }

  io::WrittenSeries WriteSeries(const fs::path& dir, int series_number) {
    io::CtSeriesMetadata metadata;
    metadata.uid_seed = 31;
    metadata.series_number = series_number;
    metadata.patient_name = kPatientMarker;
    metadata.patient_id = "LEAKMARKER-ID";
    fs::create_directories(dir);
    auto written = io::WriteCtSeries(TubePhantom(), dir, metadata);
    EXPECT_TRUE(written.ok()) << written.error().ToString();
    return written.ok() ? written.value() : io::WrittenSeries{};
  }

  // storescu's exit status for pushing every file of `dir`.
  int Push(const fs::path& dir, const std::string& calling_ae, const std::string& called_ae = "FRACRECON") {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    std::string command =
        storescu_ + " -q -aet " + calling_ae + " -aec " + called_ae + " 127.0.0.1 " + std::to_string(port_);
    for (const std::string& f : files) command += " " + f;
    command += " > " + (dir_->path() / "storescu.log").string() + " 2>&1";
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  std::unique_ptr<grpc::ClientContext> Context() {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + 30s);
    return context;
  }

  std::string storescu_;
  std::unique_ptr<testing::TempDir> dir_;
  int port_ = 0;
  std::unique_ptr<ReceivedSeriesStore> receiving_, service_store_;
  std::unique_ptr<DicomReceiver> receiver_;
  std::unique_ptr<AuditLog> audit_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<GrpcServer> grpc_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
};

TEST_F(ServerDicomTest, PushedSeriesAreListedAndAJobIsMadeOfTwoOfThem) {
  const io::WrittenSeries fractured = WriteSeries(dir_->path() / "push-fractured", 1);
  const io::WrittenSeries intact = WriteSeries(dir_->path() / "push-intact", 2);
  ASSERT_NE(fractured.series_instance_uid, intact.series_instance_uid);
  ASSERT_EQ(Push(dir_->path() / "push-fractured", "TESTPACS"), 0) << ReadFile(dir_->path() / "storescu.log");
  ASSERT_EQ(Push(dir_->path() / "push-intact", "OTHER"), 0) << ReadFile(dir_->path() / "storescu.log");

  // Received, every instance on disk, but within the quiet period: not complete.
  auto listed = receiving_->List(NowMs());
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 2u);
  for (const ReceivedSeries& s : *listed) {
    EXPECT_EQ(s.study_instance_uid, fractured.study_instance_uid);
    EXPECT_EQ(s.files, 24);
    EXPECT_FALSE(s.complete);
  }

  // A job from series still arriving is refused, naming the series.
  StartService(3600s);
  v1::CreateJobRequest create;
  create.set_request_id("from-pacs");
  create.set_fractured_series_instance_uid(fractured.series_instance_uid);
  create.set_intact_series_instance_uid(intact.series_instance_uid);
  v1::Job job;
  grpc::Status status = stub_->CreateJob(Context().get(), create, &job);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(status.error_message().find(fractured.series_instance_uid), std::string::npos)
      << status.error_message();
  v1::ListReceivedSeriesRequest list_request;
  list_request.set_complete_only(true);
  v1::ListReceivedSeriesResponse list;
  ASSERT_TRUE(stub_->ListReceivedSeries(Context().get(), list_request, &list).ok());
  EXPECT_EQ(list.series_size(), 0);

  // Once the quiet period has passed (a view with none), both are complete and a job is made of them.
  StartService(0ms);
  ASSERT_TRUE(stub_->ListReceivedSeries(Context().get(), list_request, &list).ok());
  ASSERT_EQ(list.series_size(), 2);
  for (const auto& s : list.series()) {
    EXPECT_TRUE(s.complete());
    EXPECT_EQ(s.files(), 24);
    EXPECT_EQ(s.study_instance_uid(), fractured.study_instance_uid);
  }
  status = stub_->CreateJob(Context().get(), create, &job);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(job.state(), v1::JOB_STATE_CREATED);
  ASSERT_EQ(job.series_size(), 2);
  for (const v1::Series& s : job.series()) {
    EXPECT_TRUE(s.committed());
    EXPECT_EQ(s.files(), 24);
    ASSERT_EQ(s.dimensions_size(), 3);
    EXPECT_EQ(s.dimensions(2), 24);
    EXPECT_EQ(s.series_instance_uid(), s.role() == v1::SERIES_ROLE_FRACTURED ? fractured.series_instance_uid
                                                                             : intact.series_instance_uid);
  }
  // The same request id answers the same job (nothing imported twice).
  v1::Job again;
  ASSERT_TRUE(stub_->CreateJob(Context().get(), create, &again).ok());
  EXPECT_EQ(again.job_id(), job.job_id());
  v1::CreateJobRequest unknown;
  unknown.set_fractured_series_instance_uid("1.2.3.4.5");
  EXPECT_EQ(stub_->CreateJob(Context().get(), unknown, &again).error_code(), grpc::StatusCode::NOT_FOUND);

  // No patient name or id in the job record, the listing or the audit log.
  v1::GetJobRequest get;
  get.set_job_id(job.job_id());
  v1::Job record;
  ASSERT_TRUE(stub_->GetJob(Context().get(), get, &record).ok());
  for (const std::string& text :
       {record.DebugString(), list.DebugString(), ReadFile(dir_->path() / "audit.log")}) {
    EXPECT_EQ(text.find("LEAKMARKER"), std::string::npos);
  }
}

TEST_F(ServerDicomTest, CallersOffTheAllowListAndWrongCalledAeAreRefused) {
  WriteSeries(dir_->path() / "push", 1);
  EXPECT_NE(Push(dir_->path() / "push", "INTRUDER"), 0);
  EXPECT_NE(Push(dir_->path() / "push", "TESTPACS", "NOTUS"), 0);
  EXPECT_TRUE(receiving_->List(NowMs())->empty());
  // The receiver still serves allowed callers afterwards.
  ASSERT_EQ(Push(dir_->path() / "push", "TESTPACS"), 0) << ReadFile(dir_->path() / "storescu.log");
  ASSERT_EQ(receiving_->List(NowMs())->size(), 1u);
  EXPECT_EQ(receiving_->List(NowMs())->front().files, 24);
}

// The receiver takes each instance to a file and runs the structure guard on
// it before DCMTK parses it (DCMTK's in-memory receive would parse first):
// one slice with sequences nested 100 deep (storescu's own DCMTK copes with
// that; the guard allows 64) is refused, the rest of the series is stored,
// and the association is one audit line.
TEST_F(ServerDicomTest, AnInstanceNestedTooDeepIsRefusedAndTheAssociationIsAudited) {
  const io::WrittenSeries series = WriteSeries(dir_->path() / "push", 1);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir_->path() / "push")) files.push_back(e.path());
  ASSERT_EQ(files.size(), 24u);
  std::sort(files.begin(), files.end());
  const std::string nested = ReadFile(files.back()) + testing::hostile_dicom::NestedDefined(100);
  std::ofstream(files.back(), std::ios::binary | std::ios::trunc) << nested;
  Push(dir_->path() / "push", "TESTPACS");  // its exit status for a refused instance varies by DCMTK version

  auto listed = receiving_->List(NowMs());
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 1u) << ReadFile(dir_->path() / "storescu.log");
  EXPECT_EQ(listed->front().files, 23);
  std::vector<std::string> c_store;
  std::ifstream in(dir_->path() / "audit.log");
  for (std::string line; std::getline(in, line);) {
    if (line.find("\"c-store\"") != std::string::npos) c_store.push_back(line);
  }
  ASSERT_EQ(c_store.size(), 1u);
  EXPECT_NE(c_store[0].find("\"principal\":\"dicom:TESTPACS\""), std::string::npos) << c_store[0];
  EXPECT_NE(c_store[0].find("\"outcome\":\"INVALID_ARGUMENT\""), std::string::npos) << c_store[0];
  EXPECT_NE(c_store[0].find("23 stored, 1 refused; series " + series.series_instance_uid), std::string::npos)
      << c_store[0];
}

TEST(DicomReceiverOptions, RefusesMalformedSettings) {
  testing::TempDir dir("dicom-options");
  ReceivedSeriesStore store(dir / "received", 0s);
  EXPECT_FALSE(DicomReceiver::Start(store, {.ae_title = "", .port = 11112}).ok());
  EXPECT_FALSE(DicomReceiver::Start(store, {.ae_title = "AN_AE_TITLE_TOO_LONG", .port = 11112}).ok());
  EXPECT_FALSE(DicomReceiver::Start(store, {.ae_title = "FRACRECON", .port = 0}).ok());
  EXPECT_FALSE(DicomReceiver::Start(
                   store, {.ae_title = "FRACRECON", .port = 11112, .allowed_calling_ae_titles = {"A\\B"}})
                   .ok());
}

}  // namespace
}  // namespace fracrecon::server
