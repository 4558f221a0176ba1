// End to end through gRPC on 127.0.0.1 (ephemeral port): create, upload a
// phantom case's fractured and intact DICOM series, commit, start, watch the
// whole pipeline, compare the served result with a local reconstruction of the
// same files, download artifacts; plus refused uploads, resumed uploads and
// idempotent create.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <fstream>
#include <map>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "engine/io/dicom_writer.h"
#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/reconstruct.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/api/grpc_service.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "tests/integration/server_phantom_case.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::ReadFile;
using namespace std::chrono_literals;

class ServerGrpcTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("server");
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path());
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_);
    auto server = GrpcServer::Start(*service_, {.listen = "127.0.0.1:0", .enable_reflection = true});
    ASSERT_TRUE(server.ok()) << server.error().message;
    server_ = std::move(server).value();
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials());
    stub_ = v1::Reconstruction::NewStub(channel_);
  }
  void TearDown() override {
    stub_.reset();
    if (server_) server_->Shutdown();
    if (manager_) manager_->Shutdown();
  }

  std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = 30s) {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + timeout);
    return context;
  }

  // Uploads files in one stream, `chunk` bytes per message.
  grpc::Status Upload(const std::string& job_id, v1::SeriesRole role, const std::vector<fs::path>& files,
                      size_t chunk, v1::UploadSeriesResponse* response, const std::string& bad_sha = "") {
    auto context = Context();
    auto writer = stub_->UploadSeries(context.get(), response);
    for (const fs::path& file : files) {
      const std::string data = ReadFile(file);
      for (size_t at = 0; at < data.size() || at == 0; at += chunk) {
        v1::UploadSeriesRequest request;
        request.set_job_id(job_id);
        request.set_role(role);
        request.set_file_name(file.filename().string());
        request.set_offset(static_cast<int64_t>(at));
        request.set_data(data.substr(at, chunk));
        if (at + chunk >= data.size()) {
          request.set_finish_file(true);
          request.set_sha256(bad_sha.empty() ? Sha256Hex(data) : bad_sha);
        }
        if (!writer->Write(request)) break;
        if (data.empty()) break;
      }
    }
    writer->WritesDone();
    return writer->Finish();
  }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<GrpcServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
};

std::vector<fs::path> SortedFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

TEST_F(ServerGrpcTest, FullJobReconstructsAPhantomCaseAsTheLocalPipelineDoes) {
  const auto t0 = std::chrono::steady_clock::now();
  testing::TempDir case_dir("case");
  const auto generated = testing::WriteSmallPhantomCase(case_dir.path(), 3, 4);
  ASSERT_TRUE(generated);
  const std::vector<fs::path> files = SortedFiles(case_dir / "fractured");
  const std::vector<fs::path> intact_files = SortedFiles(case_dir / "intact");
  const int slices = generated->fractured_ct.geometry.size.z();
  ASSERT_EQ(files.size(), static_cast<size_t>(slices));

  // Create, idempotently.
  v1::CreateJobRequest create;
  create.set_request_id("e2e-grpc-1");
  create.set_display_name("tube");
  v1::Job job, again;
  ASSERT_TRUE(stub_->CreateJob(Context().get(), create, &job).ok());
  ASSERT_TRUE(stub_->CreateJob(Context().get(), create, &again).ok());
  EXPECT_EQ(job.job_id(), again.job_id());
  EXPECT_EQ(job.state(), v1::JOB_STATE_CREATED);
  ASSERT_EQ(job.stages_size(), 6);
  EXPECT_EQ(job.stages(3).name(), "classify");

  // Starting before a series is committed is refused.
  v1::StartJobRequest start;
  start.set_job_id(job.job_id());
  v1::Job started;
  EXPECT_EQ(stub_->StartJob(Context().get(), start, &started).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  // Upload the series in 4 KiB chunks (each file spans several messages).
  v1::UploadSeriesResponse uploaded;
  const grpc::Status upload = Upload(job.job_id(), v1::SERIES_ROLE_FRACTURED, files, 4096, &uploaded);
  ASSERT_TRUE(upload.ok()) << upload.error_message();
  ASSERT_EQ(uploaded.files_size(), slices);
  int64_t total = 0;
  for (const fs::path& f : files) total += static_cast<int64_t>(fs::file_size(f));
  EXPECT_EQ(uploaded.bytes_received(), total);
  EXPECT_EQ(uploaded.files(0).sha256(), Sha256Hex(ReadFile(files[0])));

  // A file whose SHA-256 does not match is refused, naming the file, and not kept.
  {
    testing::TempDir bad("bad");
    std::ofstream(bad / "bad.dcm") << "not what the digest says";
    v1::UploadSeriesResponse response;
    const grpc::Status status = Upload(job.job_id(), v1::SERIES_ROLE_FRACTURED, {bad / "bad.dcm"}, 4096, &response,
                                       Sha256Hex("something else"));
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("bad.dcm"), std::string::npos) << status.error_message();
    EXPECT_NE(status.error_message().find("SHA-256 mismatch"), std::string::npos);
    v1::QueryUploadRequest query;
    query.set_job_id(job.job_id());
    query.set_role(v1::SERIES_ROLE_FRACTURED);
    query.set_file_name("bad.dcm");
    v1::QueryUploadResponse state;
    ASSERT_TRUE(stub_->QueryUpload(Context().get(), query, &state).ok());
    EXPECT_EQ(state.committed_size(), 0);
    EXPECT_FALSE(state.complete());
  }

  // An interrupted upload resumes from what the server says it stored.
  {
    ASSERT_EQ(intact_files.front().filename(), "IM00001.dcm");
    const std::string data = ReadFile(intact_files.front());
    const size_t half = data.size() / 2;
    v1::UploadSeriesResponse response;
    {
      auto context = Context();
      auto writer = stub_->UploadSeries(context.get(), &response);
      v1::UploadSeriesRequest request;
      request.set_job_id(job.job_id());
      request.set_role(v1::SERIES_ROLE_INTACT);
      request.set_file_name("IM00001.dcm");
      request.set_data(data.substr(0, half));
      ASSERT_TRUE(writer->Write(request));
      writer->WritesDone();
      ASSERT_TRUE(writer->Finish().ok());
      EXPECT_EQ(response.files_size(), 0);
    }
    v1::QueryUploadRequest query;
    query.set_job_id(job.job_id());
    query.set_role(v1::SERIES_ROLE_INTACT);
    query.set_file_name("IM00001.dcm");
    v1::QueryUploadResponse state;
    ASSERT_TRUE(stub_->QueryUpload(Context().get(), query, &state).ok());
    ASSERT_EQ(state.committed_size(), static_cast<int64_t>(half));
    auto context = Context();
    auto writer = stub_->UploadSeries(context.get(), &response);
    v1::UploadSeriesRequest request;
    request.set_job_id(job.job_id());
    request.set_role(v1::SERIES_ROLE_INTACT);
    request.set_file_name("IM00001.dcm");
    request.set_offset(state.committed_size());
    request.set_data(data.substr(half));
    request.set_finish_file(true);
    request.set_sha256(Sha256Hex(data));
    ASSERT_TRUE(writer->Write(request));
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
    ASSERT_EQ(response.files_size(), 1);
    EXPECT_EQ(response.files(0).size(), static_cast<int64_t>(data.size()));
    // One slice is not a volume: commit says what is wrong.
    v1::CommitSeriesRequest commit;
    commit.set_job_id(job.job_id());
    commit.set_role(v1::SERIES_ROLE_INTACT);
    v1::Series series;
    const grpc::Status status = stub_->CommitSeries(Context().get(), commit, &series);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("series intact"), std::string::npos) << status.error_message();
  }

  // Commit: the server reads the series and reports what it found.
  v1::CommitSeriesRequest commit;
  commit.set_job_id(job.job_id());
  commit.set_role(v1::SERIES_ROLE_FRACTURED);
  v1::Series series;
  const grpc::Status committed = stub_->CommitSeries(Context().get(), commit, &series);
  ASSERT_TRUE(committed.ok()) << committed.error_message();
  EXPECT_TRUE(series.committed());
  EXPECT_EQ(series.files(), slices);
  ASSERT_EQ(series.dimensions_size(), 3);
  EXPECT_EQ(series.dimensions(0), generated->fractured_ct.geometry.size.x());
  EXPECT_EQ(series.dimensions(2), slices);
  EXPECT_NEAR(series.spacing_mm().z(), generated->fractured_ct.geometry.spacing_mm.z(), 1e-6);
  EXPECT_FALSE(series.series_instance_uid().empty());

  // The rest of the intact series, then its commit.
  {
    const std::vector<fs::path> rest(intact_files.begin() + 1, intact_files.end());
    v1::UploadSeriesResponse response;
    const grpc::Status status = Upload(job.job_id(), v1::SERIES_ROLE_INTACT, rest, 1 << 16, &response);
    ASSERT_TRUE(status.ok()) << status.error_message();
    v1::CommitSeriesRequest intact_commit;
    intact_commit.set_job_id(job.job_id());
    intact_commit.set_role(v1::SERIES_ROLE_INTACT);
    v1::Series intact_series;
    const grpc::Status ok = stub_->CommitSeries(Context().get(), intact_commit, &intact_series);
    ASSERT_TRUE(ok.ok()) << ok.error_message();
    EXPECT_EQ(intact_series.files(), static_cast<int>(intact_files.size()));
  }

  // Start and watch to the end.
  ASSERT_TRUE(stub_->StartJob(Context().get(), start, &started).ok());
  EXPECT_EQ(started.state(), v1::JOB_STATE_QUEUED);
  v1::WatchJobRequest watch;
  watch.set_job_id(job.job_id());
  auto watch_context = Context(600s);
  auto reader = stub_->WatchJob(watch_context.get(), watch);
  v1::JobEvent event;
  std::vector<v1::JobEvent> events;
  while (reader->Read(&event)) events.push_back(event);
  ASSERT_TRUE(reader->Finish().ok());
  ASSERT_GE(events.size(), 3u);
  EXPECT_TRUE(events.front().snapshot());
  std::map<std::string, bool> done;
  int64_t last_sequence = -1;
  for (const v1::JobEvent& e : events) {
    if (!e.snapshot()) {
      EXPECT_GT(e.sequence(), last_sequence);
      last_sequence = e.sequence();
    }
    if (e.stage_state() == v1::STAGE_STATE_DONE) done[e.stage()] = true;
  }
  for (const char* stage : {"ingest", "segment", "surface", "classify", "solve", "analyze"}) {
    EXPECT_TRUE(done[stage]) << stage;
  }
  const v1::JobEvent& last = events.back();
  EXPECT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error().stage() << ": " << last.error().message();

  v1::GetJobRequest get;
  get.set_job_id(job.job_id());
  v1::Job final_job;
  ASSERT_TRUE(stub_->GetJob(Context().get(), get, &final_job).ok());
  EXPECT_EQ(final_job.state(), v1::JOB_STATE_SUCCEEDED);
  EXPECT_GT(final_job.stages(1).duration_s(), 0.0);

  // The artifacts of the stages that ran are listed and downloadable.
  v1::GetResultRequest get_result;
  get_result.set_job_id(job.job_id());
  v1::JobResult result;
  ASSERT_TRUE(stub_->GetResult(Context().get(), get_result, &result).ok());
  std::map<std::string, v1::Artifact> by_path;
  for (const auto& a : result.artifacts()) by_path[a.path()] = a;
  ASSERT_TRUE(by_path.count("labels.nii.gz"));
  ASSERT_TRUE(by_path.count("segment.json"));
  ASSERT_TRUE(by_path.count("ingest.json"));
  EXPECT_EQ(by_path["ingest.json"].stage(), "ingest");
  EXPECT_EQ(by_path["labels.nii.gz"].stage(), "segment");
  ASSERT_TRUE(by_path.count("result.json"));
  ASSERT_TRUE(by_path.count("report.html"));
  ASSERT_TRUE(by_path.count("template.stl"));
  ASSERT_TRUE(result.has_result());

  // The served result is the one the local pipeline computes from the same files.
  testing::TempDir local_out("local");
  auto local = pipeline::Reconstruct({.fractured = case_dir / "fractured", .intact = case_dir / "intact"},
                                     {}, local_out.path());
  ASSERT_TRUE(local.ok()) << local.error().ToString();
  const v1::ReconstructionResult& served = result.result();
  EXPECT_EQ(served.base_fragment(), local->base_fragment);
  ASSERT_EQ(served.fragments_size(), static_cast<int>(local->fragments.size()));
  for (int i = 0; i < served.fragments_size(); ++i) {
    const v1::Fragment& f = served.fragments(i);
    const io::ResultFragment& l = local->fragments[static_cast<size_t>(i)];
    EXPECT_EQ(f.id(), l.id);
    EXPECT_EQ(f.status(), std::string(io::ToString(l.status))) << f.id();
    const Eigen::Matrix4d m = l.transform.ToMatrix4();
    ASSERT_EQ(f.transform().values_size(), 16);
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(f.transform().values(k), m(k / 4, k % 4), 1e-6) << f.id();
  }
  std::vector<std::string> stl;
  for (const auto& [path, a] : by_path) {
    if (path.rfind("fragments/", 0) == 0) stl.push_back(path);
  }
  ASSERT_FALSE(stl.empty()) << "segmentation found no fragment";
  for (const std::string& path : {stl.front(), std::string("labels.nii.gz")}) {
    v1::DownloadArtifactRequest download;
    download.set_job_id(job.job_id());
    download.set_path(path);
    auto context = Context();
    auto chunks = stub_->DownloadArtifact(context.get(), download);
    v1::ArtifactChunk chunk;
    std::string bytes, sha, expected_sha;
    int64_t total_size = -1;
    while (chunks->Read(&chunk)) {
      if (total_size < 0) {
        total_size = chunk.total_size();
        expected_sha = chunk.sha256();
      }
      EXPECT_EQ(chunk.offset(), static_cast<int64_t>(bytes.size()));
      bytes += chunk.data();
    }
    ASSERT_TRUE(chunks->Finish().ok());
    EXPECT_EQ(static_cast<int64_t>(bytes.size()), by_path[path].size());
    EXPECT_EQ(total_size, by_path[path].size());
    EXPECT_EQ(Sha256Hex(bytes), expected_sha);
  }
  // An STL is a binary STL: 80-byte header, triangle count, 50 bytes per triangle.
  {
    v1::DownloadArtifactRequest download;
    download.set_job_id(job.job_id());
    download.set_path(stl.front());
    auto context = Context();
    auto chunks = stub_->DownloadArtifact(context.get(), download);
    v1::ArtifactChunk chunk;
    std::string bytes;
    while (chunks->Read(&chunk)) bytes += chunk.data();
    ASSERT_TRUE(chunks->Finish().ok());
    ASSERT_GE(bytes.size(), 84u);
    uint32_t triangles = 0;
    std::memcpy(&triangles, bytes.data() + 80, 4);
    EXPECT_GT(triangles, 0u);
    EXPECT_EQ(bytes.size(), 84u + 50u * triangles);
  }

  // Paths that leave the result directory are refused.
  {
    v1::DownloadArtifactRequest download;
    download.set_job_id(job.job_id());
    download.set_path("../jobs.db");
    auto context = Context();
    auto chunks = stub_->DownloadArtifact(context.get(), download);
    v1::ArtifactChunk chunk;
    while (chunks->Read(&chunk)) {
    }
    EXPECT_EQ(chunks->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }

  // List with a state filter; AdjustFragment without a pose names the field
  // (server_adjust_test covers adjustments).
  v1::ListJobsRequest list;
  list.add_states(v1::JOB_STATE_SUCCEEDED);
  v1::ListJobsResponse listed;
  ASSERT_TRUE(stub_->ListJobs(Context().get(), list, &listed).ok());
  ASSERT_EQ(listed.jobs_size(), 1);
  EXPECT_EQ(listed.jobs(0).job_id(), job.job_id());
  v1::AdjustFragmentRequest adjust;
  adjust.set_job_id(job.job_id());
  adjust.set_fragment_id("F2");
  v1::JobResult adjusted;
  const grpc::Status no_pose = stub_->AdjustFragment(Context().get(), adjust, &adjusted);
  EXPECT_EQ(no_pose.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(no_pose.error_message().find("transform"), std::string::npos) << no_pose.error_message();

  // Delete removes the job and its files.
  v1::DeleteJobRequest del;
  del.set_job_id(job.job_id());
  v1::DeleteJobResponse deleted;
  ASSERT_TRUE(stub_->DeleteJob(Context().get(), del, &deleted).ok());
  EXPECT_EQ(stub_->GetJob(Context().get(), get, &final_job).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_FALSE(fs::exists(dir_->path() / "jobs" / job.job_id()));
  std::cout << "[ measure ] full gRPC job test " << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
            << " s\n";
}

TEST_F(ServerGrpcTest, CancelAQueuedJobAndMeasureUploadThroughput) {
  v1::CreateJobRequest create;
  v1::Job job;
  ASSERT_TRUE(stub_->CreateJob(Context().get(), create, &job).ok());
  // 64 MiB in 1 MiB messages, verified and fsynced before the acknowledgement.
  testing::TempDir big("big");
  {
    std::ofstream out(big / "big.bin", std::ios::binary);
    std::string block(1 << 20, '\0');
    for (int i = 0; i < 64; ++i) {
      for (size_t b = 0; b < block.size(); ++b) block[b] = static_cast<char>((b * 31 + i) & 0xFF);
      out.write(block.data(), static_cast<std::streamsize>(block.size()));
    }
  }
  v1::UploadSeriesResponse response;
  const auto t0 = std::chrono::steady_clock::now();
  const grpc::Status status = Upload(job.job_id(), v1::SERIES_ROLE_INTACT, {big / "big.bin"}, 1 << 20, &response);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.files_size(), 1);
  EXPECT_EQ(response.files(0).size(), 64 << 20);
  std::cout << "[ measure ] upload 64 MiB over loopback gRPC: " << 64.0 / seconds << " MiB/s\n";
  RecordProperty("upload_mib_per_s", std::to_string(64.0 / seconds));

  v1::CancelJobRequest cancel;
  cancel.set_job_id(job.job_id());
  v1::Job cancelled;
  ASSERT_TRUE(stub_->CancelJob(Context().get(), cancel, &cancelled).ok());
  EXPECT_EQ(cancelled.state(), v1::JOB_STATE_CANCELLED);
  EXPECT_EQ(stub_->CancelJob(Context().get(), cancel, &cancelled).error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  // A deadline in the past is honoured.
  grpc::ClientContext expired;
  expired.set_deadline(std::chrono::system_clock::now() - 1s);
  v1::GetJobRequest get;
  get.set_job_id(job.job_id());
  v1::Job got;
  EXPECT_EQ(stub_->GetJob(&expired, get, &got).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
}

}  // namespace
}  // namespace fracrecon::server
