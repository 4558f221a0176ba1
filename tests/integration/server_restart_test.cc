// Crash safety of the real fracrecond (a child process on loopback, its data
// directory kept across restarts): SIGKILL at seeded random moments while the
// two series of a phantom case are uploading and while its job runs, then a
// restart, at least 20 times. After every kill:
//   - the job store passes SQLite's PRAGMA integrity_check;
//   - every file the server acknowledged (an UploadSeries answer, or
//     QueryUpload saying complete) is stored with the SHA-256 it was sent with;
// after every restart:
//   - an interrupted upload continues from the size QueryUpload reports (and
//     some kills must land inside a file, or the test proves nothing);
//   - the job is still queued or running, with no finished stage lost;
// at the end the job completes with the transforms a local, uninterrupted
// reconstruction of the same files gives.
// The seed is fixed (FRACRECON_RESTART_SEED overrides it, e.g. to reproduce a
// failure seen with another); the kill times follow from it.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/reconstruct.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "tests/integration/server_process.h"
#include "tests/integration/server_phantom_case.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using fracrecon::testing::ReadFile;
using fracrecon::testing::ServerProcess;
using fracrecon::testing::TempDir;

constexpr uint32_t kDefaultSeed = 20261213;
constexpr int kMinIngestKills = 12;
constexpr int kJobKills = 8;
constexpr int kMaxIngestCycles = 60;  // a bound on the loop, never reached in practice
constexpr size_t kChunk = 8 * 1024;  // small: most files take many chunks, so kills land inside them

struct Upload {
  v1::SeriesRole role;
  std::string role_name;
  std::string name;
  std::string data;
  std::string sha256;
};

// What the client was told, shared with the upload thread.
struct Ledger {
  std::mutex mutex;
  std::set<size_t> acknowledged;  // indices into the uploads
  int resumed_inside_a_file = 0;  // QueryUpload said 0 < size < total, not complete
  int64_t bytes_resent_avoided = 0;
  // Chunks written by the upload thread: the kills are placed by upload
  // progress, not by wall time, so they land inside the ingest however fast
  // the machine is.
  std::atomic<int64_t> chunks_written{0};
  std::atomic<bool> uploader_done{false};
};

std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = 20s) {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + timeout);
  return context;
}

// Uploads every file not yet acknowledged, one stream per file, each from the
// size the server says it holds. Returns at the first failed call (the server
// was killed) or when all are acknowledged.
void UploadRemaining(v1::Reconstruction::Stub& stub, const std::string& job_id,
                     const std::vector<Upload>& uploads, Ledger& ledger, std::atomic<bool>& failed_check,
                     std::string& check_message) {
  for (size_t i = 0; i < uploads.size(); ++i) {
    {
      std::lock_guard lock(ledger.mutex);
      if (ledger.acknowledged.count(i)) continue;
    }
    const Upload& u = uploads[i];
    v1::QueryUploadRequest query;
    query.set_job_id(job_id);
    query.set_role(u.role);
    query.set_file_name(u.name);
    v1::QueryUploadResponse state;
    if (!stub.QueryUpload(Context().get(), query, &state).ok()) return;
    if (state.complete()) {
      std::lock_guard lock(ledger.mutex);
      if (state.sha256() != u.sha256 || state.committed_size() != static_cast<int64_t>(u.data.size())) {
        failed_check = true;
        check_message = u.name + ": the server holds it complete with sha256 " + state.sha256() + " and " +
                        std::to_string(state.committed_size()) + " bytes, not what was sent";
      }
      ledger.acknowledged.insert(i);
      continue;
    }
    const int64_t from = state.committed_size();
    if (from < 0 || from > static_cast<int64_t>(u.data.size())) {
      failed_check = true;
      check_message = u.name + ": the server says " + std::to_string(from) + " bytes arrived of " +
                      std::to_string(u.data.size());
      return;
    }
    if (from > 0) {
      std::lock_guard lock(ledger.mutex);
      ++ledger.resumed_inside_a_file;
      ledger.bytes_resent_avoided += from;
    }
    v1::UploadSeriesResponse response;
    auto context = Context();
    auto writer = stub.UploadSeries(context.get(), &response);
    bool written = true;
    for (size_t at = static_cast<size_t>(from); written; at += kChunk) {
      v1::UploadSeriesRequest request;
      request.set_job_id(job_id);
      request.set_role(u.role);
      request.set_file_name(u.name);
      request.set_offset(static_cast<int64_t>(at));
      request.set_data(u.data.substr(std::min(at, u.data.size()), kChunk));
      const bool last = at + kChunk >= u.data.size();
      if (last) {
        request.set_finish_file(true);
        request.set_sha256(u.sha256);
      }
      written = writer->Write(request);
      ++ledger.chunks_written;
      if (last) break;
    }
    writer->WritesDone();
    const grpc::Status status = writer->Finish();
    if (!status.ok()) return;
    std::lock_guard lock(ledger.mutex);
    for (const v1::UploadedFile& f : response.files()) {
      if (f.file_name() == u.name && f.sha256() == u.sha256) ledger.acknowledged.insert(i);
    }
    if (!ledger.acknowledged.count(i)) {
      failed_check = true;
      check_message = u.name + ": the upload stream ended OK without acknowledging the file";
      return;
    }
  }
}

std::vector<fs::path> SortedFiles(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

// The checks made while the server is dead.
void CheckStoresAfterKill(const fs::path& data, const std::string& job_id, const std::vector<Upload>& uploads,
                          const std::set<size_t>& acknowledged, int cycle) {
  SCOPED_TRACE("after kill " + std::to_string(cycle));
  {
    auto store = SqliteJobStore::Open(data / "jobs.db");
    ASSERT_TRUE(store.ok()) << store.error().message;
    const ApiStatus integrity = (*store)->CheckIntegrity();
    EXPECT_TRUE(integrity.ok()) << integrity.error().message;
  }
  for (size_t i : acknowledged) {
    const Upload& u = uploads[i];
    const fs::path stored = data / "jobs" / job_id / "uploads" / u.role_name / u.name;
    ASSERT_TRUE(fs::is_regular_file(stored))
        << u.role_name << "/" << u.name << " was acknowledged and is gone";
    EXPECT_EQ(Sha256Hex(ReadFile(stored)), u.sha256) << u.role_name << "/" << u.name << " is corrupted";
  }
}

TEST(ServerRestart, SigkillDuringIngestAndJobLosesNothingAndTheJobResumesToTheSameResult) {
  const auto t0 = std::chrono::steady_clock::now();
  uint32_t seed = kDefaultSeed;
  if (const char* s = std::getenv("FRACRECON_RESTART_SEED")) seed = static_cast<uint32_t>(std::stoul(s));
  std::cout << "restart test seed " << seed << "\n";
  std::mt19937 rng(seed);

  // The phantom case of the other server tests.
  TempDir dir("restart");
  const fs::path case_dir = dir / "case";
  const auto generated = testing::WriteSmallPhantomCase(case_dir, 3, 4);
  ASSERT_TRUE(generated);
  std::vector<Upload> uploads;
  for (const auto& [role, role_name] : {std::pair{v1::SERIES_ROLE_FRACTURED, std::string("fractured")},
                                        std::pair{v1::SERIES_ROLE_INTACT, std::string("intact")}}) {
    for (const fs::path& f : SortedFiles(case_dir / role_name)) {
      std::string data = ReadFile(f);
      const std::string sha = Sha256Hex(data);
      uploads.push_back({role, role_name, f.filename().string(), std::move(data), sha});
    }
  }
  ASSERT_GT(uploads.size(), 100u);

  const fs::path data = dir / "data";
  const fs::path log = dir / "server.log";
  std::unique_ptr<ServerProcess> server;
  std::unique_ptr<v1::Reconstruction::Stub> stub;
  const auto restart = [&] {
    std::string why;
    server = ServerProcess::Start({.data_dir = data, .log_file = log}, &why);
    ASSERT_TRUE(server) << why;
    stub = v1::Reconstruction::NewStub(
        grpc::CreateChannel(server->grpc_address(), grpc::InsecureChannelCredentials()));
  };
  ASSERT_NO_FATAL_FAILURE(restart());

  v1::CreateJobRequest create;
  create.set_request_id("restart-1");
  v1::Job job;
  ASSERT_TRUE(stub->CreateJob(Context().get(), create, &job).ok());
  const std::string job_id = job.job_id();

  // ---- ingest: kill at random moments of the uploads --------------------------------
  Ledger ledger;
  std::atomic<bool> failed_check{false};
  std::string check_message;
  int ingest_kills = 0;
  // Kill after a random number of chunks of this cycle's uploads (about 3,300
  // chunks in all: some 25 kills on average), then a few milliseconds more so
  // the server has taken in part of the file being sent.
  std::uniform_int_distribution<int64_t> ingest_chunks(16, 240);
  std::uniform_int_distribution<int> settle_ms(0, 15);
  for (int cycle = 0; cycle < kMaxIngestCycles; ++cycle) {
    {
      std::lock_guard lock(ledger.mutex);
      if (ledger.acknowledged.size() == uploads.size()) break;
    }
    const int64_t kill_at = ledger.chunks_written + ingest_chunks(rng);
    ledger.uploader_done = false;
    std::thread uploader([&] {
      UploadRemaining(*stub, job_id, uploads, ledger, failed_check, check_message);
      ledger.uploader_done = true;
    });
    while (ledger.chunks_written < kill_at && !ledger.uploader_done) std::this_thread::sleep_for(200us);
    std::this_thread::sleep_for(std::chrono::milliseconds(settle_ms(rng)));
    server->Kill();
    ++ingest_kills;
    uploader.join();
    ASSERT_FALSE(failed_check) << check_message;
    std::set<size_t> acknowledged;
    {
      std::lock_guard lock(ledger.mutex);
      acknowledged = ledger.acknowledged;
    }
    ASSERT_NO_FATAL_FAILURE(CheckStoresAfterKill(data, job_id, uploads, acknowledged, ingest_kills));
    ASSERT_NO_FATAL_FAILURE(restart());
  }
  // Whatever is left (when the cycles ran out) goes up without kills.
  UploadRemaining(*stub, job_id, uploads, ledger, failed_check, check_message);
  ASSERT_FALSE(failed_check) << check_message;
  ASSERT_EQ(ledger.acknowledged.size(), uploads.size());
  std::cout << "ingest: " << ingest_kills << " kills, " << ledger.resumed_inside_a_file
            << " uploads resumed inside a file (" << ledger.bytes_resent_avoided
            << " bytes not sent again)\n";
  EXPECT_GE(ingest_kills, kMinIngestKills) << "the uploads finished too soon to be killed often enough";
  EXPECT_GE(ledger.resumed_inside_a_file, 3) << "too few kills landed inside a file to test resuming";

  for (v1::SeriesRole role : {v1::SERIES_ROLE_FRACTURED, v1::SERIES_ROLE_INTACT}) {
    v1::CommitSeriesRequest commit;
    commit.set_job_id(job_id);
    commit.set_role(role);
    v1::Series series;
    const grpc::Status committed = stub->CommitSeries(Context(60s).get(), commit, &series);
    ASSERT_TRUE(committed.ok()) << committed.error_message();
  }
  v1::StartJobRequest start;
  start.set_job_id(job_id);
  v1::Job started;
  ASSERT_TRUE(stub->StartJob(Context().get(), start, &started).ok());

  // ---- the job: kill at random moments while it runs ------------------------------
  const auto get_job = [&](v1::Job& out) {
    v1::GetJobRequest get;
    get.set_job_id(job_id);
    return stub->GetJob(Context().get(), get, &out);
  };
  const auto done_stages = [](const v1::Job& j) {
    std::set<std::string> done;
    for (const auto& s : j.stages()) {
      if (s.state() == v1::STAGE_STATE_DONE) done.insert(s.name());
    }
    return done;
  };
  std::uniform_int_distribution<int> job_delay_ms(300, 1800);
  int job_kills = 0;
  std::set<std::string> done_before;
  bool finished_early = false;
  for (int i = 0; i < kJobKills; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(job_delay_ms(rng)));
    v1::Job before;
    ASSERT_TRUE(get_job(before).ok());
    if (before.state() == v1::JOB_STATE_SUCCEEDED) {
      finished_early = true;
      break;
    }
    ASSERT_TRUE(before.state() == v1::JOB_STATE_QUEUED || before.state() == v1::JOB_STATE_RUNNING)
        << v1::JobState_Name(before.state()) << ": " << before.error().stage() << ": "
        << before.error().message();
    done_before = done_stages(before);
    server->Kill();
    ++job_kills;
    ASSERT_NO_FATAL_FAILURE(
        CheckStoresAfterKill(data, job_id, uploads, ledger.acknowledged, ingest_kills + job_kills));
    ASSERT_NO_FATAL_FAILURE(restart());
    v1::Job after;
    ASSERT_TRUE(get_job(after).ok());
    const std::set<std::string> done_after = done_stages(after);
    EXPECT_TRUE(std::includes(done_after.begin(), done_after.end(), done_before.begin(), done_before.end()))
        << "a finished stage was lost across the restart";
    ASSERT_TRUE(after.state() == v1::JOB_STATE_QUEUED || after.state() == v1::JOB_STATE_RUNNING ||
                after.state() == v1::JOB_STATE_SUCCEEDED)
        << v1::JobState_Name(after.state()) << ": " << after.error().message();
  }
  std::cout << "job: " << job_kills << " kills" << (finished_early ? " (it finished before the last)" : "")
            << ", stages done at the last kill: " << done_before.size() << "\n";
  EXPECT_GE(ingest_kills + job_kills, 20);
  EXPECT_GE(job_kills, 4) << "the job ended before it could be killed often enough";

  // ---- completion: the result of an uninterrupted run --------------------------------
  v1::WatchJobRequest watch;
  watch.set_job_id(job_id);
  auto watch_context = Context(600s);
  auto reader = stub->WatchJob(watch_context.get(), watch);
  v1::JobEvent event, last;
  while (reader->Read(&event)) last = event;
  ASSERT_TRUE(reader->Finish().ok());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error().stage() << ": " << last.error().message();
  v1::GetResultRequest get_result;
  get_result.set_job_id(job_id);
  v1::JobResult result;
  ASSERT_TRUE(stub->GetResult(Context().get(), get_result, &result).ok());
  ASSERT_TRUE(result.has_result());
  server->Stop();
  CheckStoresAfterKill(data, job_id, uploads, ledger.acknowledged, -1);

  TempDir local_out("local");
  auto local = pipeline::Reconstruct({.fractured = case_dir / "fractured", .intact = case_dir / "intact"}, {},
                                     local_out.path());
  ASSERT_TRUE(local.ok()) << local.error().ToString();
  const v1::ReconstructionResult& served = result.result();
  EXPECT_EQ(served.base_fragment(), local->base_fragment);
  ASSERT_EQ(served.fragments_size(), static_cast<int>(local->fragments.size()));
  ASSERT_GT(served.fragments_size(), 1);
  for (int i = 0; i < served.fragments_size(); ++i) {
    const v1::Fragment& f = served.fragments(i);
    const io::ResultFragment& l = local->fragments[static_cast<size_t>(i)];
    EXPECT_EQ(f.id(), l.id);
    EXPECT_EQ(f.status(), std::string(io::ToString(l.status))) << f.id();
    const Eigen::Matrix4d m = l.transform.ToMatrix4();
    ASSERT_EQ(f.transform().values_size(), 16);
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(f.transform().values(k), m(k / 4, k % 4), 1e-6) << f.id();
  }
  std::cout << "restart test: " << ingest_kills + job_kills << " kill/restart cycles in "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n";
}

}  // namespace
}  // namespace fracrecon::server
