// The CLI's remote commands against a real server: fracrecond's service runs
// in this process on 127.0.0.1 (ephemeral port, bearer tokens) and the built
// `fracrecon` binary is run as a child process: `submit` on a phantom case
// (upload with SHA-256, commit, start, progress, download), then `list`,
// `status`, `fetch`, `adjust` and `cancel`; refused tokens, an unreachable server, an
// unknown job and a series that is not DICOM each fail naming the problem.
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "server/api/grpc_service.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "tests/integration/server_phantom_case.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::ReadFile;

struct CliRun {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

// Runs the CLI with `args` (shell words, already quoted where needed).
CliRun Cli(const std::string& args, const std::string& token) {
  const std::string binary = std::string(FRACRECON_BINARY_DIR) + "/bin/fracrecon";
  const std::string command = "FRACRECON_TOKEN='" + token + "' " + binary + " " + args + " 2>&1";
  CliRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  std::array<char, 4096> buffer;
  size_t n = 0;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) run.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

class ServerCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(std::string(FRACRECON_BINARY_DIR) + "/bin/fracrecon")) << "build the fracrecon target";
    dir_ = std::make_unique<testing::TempDir>("cli");
    tokens_ = std::move(TokenStore::Open(dir_->path() / "tokens.db")).value();
    token_ = tokens_->Create("cli", false)->token;
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path());
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_);
    auto server = GrpcServer::Start(
        *service_, {.listen = "127.0.0.1:0", .enable_reflection = false, .tokens = tokens_.get()});
    ASSERT_TRUE(server.ok()) << server.error().message;
    server_ = std::move(server).value();
    address_ = "127.0.0.1:" + std::to_string(server_->port());
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
    if (manager_) manager_->Shutdown();
  }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<TokenStore> tokens_;
  std::string token_, address_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<GrpcServer> server_;
};

TEST_F(ServerCliTest, SubmitRunsAPhantomJobAndDownloadsTheResultTheServerHolds) {
  const auto t0 = std::chrono::steady_clock::now();
  testing::TempDir case_dir("case");
  const auto generated = testing::WriteSmallPhantomCase(case_dir.path(), 3, 4);
  ASSERT_TRUE(generated);
  testing::TempDir out_root("out");
  const fs::path out = out_root / "result";

  const CliRun submit = Cli("submit --server " + address_ + " --fractured " + (case_dir / "fractured").string() +
                             " --intact " + (case_dir / "intact").string() + " --out " + out.string() +
                             " --name cli-phantom",
                         token_);
  ASSERT_EQ(submit.exit_code, 0) << submit.output;
  std::smatch match;
  ASSERT_TRUE(std::regex_search(submit.output, match, std::regex("job (j-[0-9a-f]{24}) created"))) << submit.output;
  const std::string id = match[1];
  EXPECT_NE(submit.output.find("fractured: " + std::to_string(generated->fractured_ct.geometry.size.z()) + " files"),
            std::string::npos)
      << submit.output;
  EXPECT_NE(submit.output.find("intact: "), std::string::npos) << submit.output;
  EXPECT_NE(submit.output.find("segment"), std::string::npos) << "no progress shown:\n" << submit.output;
  EXPECT_NE(submit.output.find("job " + id + " succeeded"), std::string::npos) << submit.output;
  EXPECT_NE(submit.output.find("downloaded"), std::string::npos) << submit.output;

  // The downloaded result.json is the server's, byte for byte; so is every
  // other artifact of the result directory.
  const fs::path served = dir_->path() / "jobs" / id / "result";
  ASSERT_TRUE(fs::exists(served / "result.json"));
  ASSERT_TRUE(fs::exists(out / "result.json")) << submit.output;
  EXPECT_EQ(ReadFile(out / "result.json"), ReadFile(served / "result.json"));
  auto listed = artifacts_->ListArtifacts(id);
  ASSERT_TRUE(listed.ok());
  int compared = 0;
  for (const ArtifactInfo& a : listed.value()) {
    ASSERT_TRUE(fs::exists(out / a.path)) << a.path;
    EXPECT_EQ(Sha256Hex(ReadFile(out / a.path)), Sha256Hex(ReadFile(served / a.path))) << a.path;
    ++compared;
  }
  EXPECT_GT(compared, 5);
  EXPECT_TRUE(fs::exists(out / "labels.nii.gz"));
  EXPECT_TRUE(fs::exists(out / "report.html"));
  // The uploads arrived verified: the job's stored files are the case's files.
  for (const auto& e : fs::directory_iterator(case_dir / "fractured")) {
    const fs::path stored = dir_->path() / "jobs" / id / "uploads" / "fractured" / e.path().filename();
    ASSERT_TRUE(fs::exists(stored)) << stored;
    EXPECT_EQ(Sha256Hex(ReadFile(stored)), Sha256Hex(ReadFile(e.path())));
  }

  const CliRun list = Cli("list --server " + address_, token_);
  ASSERT_EQ(list.exit_code, 0) << list.output;
  EXPECT_TRUE(std::regex_search(list.output, std::regex(id + " +succeeded +100%"))) << list.output;
  EXPECT_NE(list.output.find("cli-phantom"), std::string::npos) << list.output;
  EXPECT_NE(list.output.find("1 jobs"), std::string::npos) << list.output;

  const CliRun status = Cli("status " + id + " --server " + address_, token_);
  ASSERT_EQ(status.exit_code, 0) << status.output;
  EXPECT_NE(status.output.find("job " + id + "  succeeded"), std::string::npos) << status.output;
  EXPECT_TRUE(std::regex_search(status.output, std::regex("analyze +done +100%"))) << status.output;
  EXPECT_NE(status.output.find("owner cli"), std::string::npos) << status.output;

  const fs::path again = out_root / "again";
  const CliRun fetch = Cli("fetch " + id + " --out " + again.string() + " --server " + address_, token_);
  ASSERT_EQ(fetch.exit_code, 0) << fetch.output;
  EXPECT_EQ(ReadFile(again / "result.json"), ReadFile(served / "result.json"));
  EXPECT_NE(fetch.output.find("of revision 1"), std::string::npos) << fetch.output;

  // adjust: a fragment fixed at a pose given as 16 numbers makes revision 2
  // (here its own pose moved 1 mm along x); asking for a candidate pose a
  // placed fragment never kept, or for no pose at all, is refused.
  const nlohmann::json first = nlohmann::json::parse(ReadFile(out / "result.json"));
  std::string movable;
  nlohmann::json pose;
  for (const nlohmann::json& f : first["fragments"]) {
    if (f["bone"] == "tibia" && f["status"] != "base") {
      movable = f["id"];
      pose = f["transform"];
      break;
    }
  }
  ASSERT_FALSE(movable.empty()) << "the phantom needs a non-base tibial fragment";
  pose[0][3] = pose[0][3].get<double>() + 1.0;
  std::string numbers;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      char text[32];
      std::snprintf(text, sizeof text, " %.17g", pose[r][c].get<double>());
      numbers += text;
    }
  const CliRun adjust = Cli(
      "adjust " + id + " --fragment " + movable + " --transform" + numbers + " --fix --server " + address_,
      token_);
  ASSERT_EQ(adjust.exit_code, 0) << adjust.output;
  EXPECT_NE(adjust.output.find("revision 2 made"), std::string::npos) << adjust.output;
  EXPECT_NE(adjust.output.find("--revision 2"), std::string::npos) << adjust.output;
  const fs::path adjusted = out_root / "adjusted";
  ASSERT_EQ(Cli("fetch " + id + " --out " + adjusted.string() + " --revision 2 --server " + address_, token_)
                .exit_code,
            0);
  for (const nlohmann::json& f : nlohmann::json::parse(ReadFile(adjusted / "result.json"))["fragments"]) {
    if (f["id"] != movable) continue;
    EXPECT_EQ(f["status"], "placed");
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c)
        EXPECT_NEAR(f["transform"][r][c].get<double>(), pose[r][c].get<double>(), 1e-9);
  }
  const CliRun no_candidate =
      Cli("adjust " + id + " --fragment " + movable + " --candidate 1 --server " + address_, token_);
  EXPECT_EQ(no_candidate.exit_code, 1) << no_candidate.output;
  EXPECT_NE(no_candidate.output.find("kept 0 candidate"), std::string::npos) << no_candidate.output;
  const CliRun no_pose = Cli("adjust " + id + " --fragment " + movable + " --server " + address_, token_);
  EXPECT_EQ(no_pose.exit_code, 2) << no_pose.output;
  EXPECT_NE(no_pose.output.find("--candidate"), std::string::npos) << no_pose.output;

  // Watching a finished job answers at once with its outcome.
  const CliRun watch = Cli("watch " + id + " --server " + address_, token_);
  EXPECT_EQ(watch.exit_code, 0) << watch.output;
  EXPECT_NE(watch.output.find("succeeded"), std::string::npos) << watch.output;
  std::cout << "[ measure ] fracrecon submit + list/status/fetch "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n";
}

// An interrupted submit, as the server saw it: the job exists, the first half
// of the fractured files arrived whole and the next one half. `submit
// --resume` sends only what the server lacks (the CLI's counts say so, and the
// stored files are the case's, byte for byte), then the job runs as usual.
TEST_F(ServerCliTest, SubmitResumeSendsOnlyWhatTheServerLacks) {
  testing::TempDir case_dir("resume-case");
  const auto generated = testing::WriteSmallPhantomCase(case_dir.path(), 5, 3);
  ASSERT_TRUE(generated);
  std::vector<fs::path> fractured;
  for (const auto& e : fs::directory_iterator(case_dir / "fractured")) fractured.push_back(e.path());
  std::sort(fractured.begin(), fractured.end());
  const size_t whole = fractured.size() / 2;

  auto stub = v1::Reconstruction::NewStub(grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
  auto context = [&] {
    auto c = std::make_unique<grpc::ClientContext>();
    c->AddMetadata("authorization", "Bearer " + token_);
    c->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return c;
  };
  v1::CreateJobRequest create;
  create.set_request_id("interrupted");
  v1::Job job;
  ASSERT_TRUE(stub->CreateJob(context().get(), create, &job).ok());
  {
    grpc::ClientContext upload_context;
    upload_context.AddMetadata("authorization", "Bearer " + token_);
    v1::UploadSeriesResponse response;
    auto writer = stub->UploadSeries(&upload_context, &response);
    for (size_t i = 0; i <= whole; ++i) {
      const std::string data = ReadFile(fractured[i]);
      v1::UploadSeriesRequest request;
      request.set_job_id(job.job_id());
      request.set_role(v1::SERIES_ROLE_FRACTURED);
      request.set_file_name(fractured[i].filename().string());
      request.set_data(i < whole ? data : data.substr(0, data.size() / 2));
      if (i < whole) {
        request.set_finish_file(true);
        request.set_sha256(Sha256Hex(data));
      }
      ASSERT_TRUE(writer->Write(request));
    }
    writer->WritesDone();
    ASSERT_TRUE(writer->Finish().ok());
    ASSERT_EQ(response.files_size(), static_cast<int>(whole));
  }

  const fs::path out = case_dir / "out";
  const CliRun resumed = Cli("submit --resume " + job.job_id() + " --server " + address_ + " --fractured " +
                                 (case_dir / "fractured").string() + " --intact " + (case_dir / "intact").string() +
                                 " --out " + out.string(),
                             token_);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("job " + job.job_id() + " resumed"), std::string::npos) << resumed.output;
  EXPECT_NE(resumed.output.find("fractured: " + std::to_string(whole) + " of " + std::to_string(fractured.size()) +
                                " files were on the server already"),
            std::string::npos)
      << resumed.output;
  EXPECT_NE(resumed.output.find("intact: 0 of "), std::string::npos) << resumed.output;
  EXPECT_NE(resumed.output.find("job " + job.job_id() + " succeeded"), std::string::npos) << resumed.output;
  EXPECT_TRUE(fs::exists(out / "result.json")) << resumed.output;
  for (const fs::path& local : fractured) {
    const fs::path stored = dir_->path() / "jobs" / job.job_id() / "uploads" / "fractured" / local.filename();
    ASSERT_TRUE(fs::exists(stored)) << stored;
    EXPECT_EQ(Sha256Hex(ReadFile(stored)), Sha256Hex(ReadFile(local))) << local;
  }
  // Resuming a finished job only reports it (and fetches again).
  const CliRun again = Cli("submit --resume " + job.job_id() + " --server " + address_ + " --fractured " +
                               (case_dir / "fractured").string() + " --intact " + (case_dir / "intact").string() +
                               " --out " + (case_dir / "again").string(),
                           token_);
  EXPECT_EQ(again.exit_code, 0) << again.output;
  EXPECT_EQ(again.output.find("uploading"), std::string::npos) << again.output;
}

TEST_F(ServerCliTest, ErrorsNameTheProblem) {
  // A wrong token, and none.
  CliRun run = Cli("list --server " + address_ + " --token not-a-token", token_);
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("authentication refused"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("wrong or revoked"), std::string::npos) << run.output;
  run = Cli("list --server " + address_, "");
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("FRACRECON_TOKEN"), std::string::npos) << run.output;

  // Nobody listens on a port just freed.
  int free_port = 0;
  {
    auto other = GrpcServer::Start(*service_, {.listen = "127.0.0.1:0", .enable_reflection = false,
                                               .tokens = tokens_.get()});
    ASSERT_TRUE(other.ok());
    free_port = (*other)->port();
  }
  run = Cli("status j-000000000000000000000000 --connect-timeout 2 --server 127.0.0.1:" + std::to_string(free_port),
            token_);
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("unreachable"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("127.0.0.1:" + std::to_string(free_port)), std::string::npos) << run.output;

  run = Cli("status j-000000000000000000000000 --server " + address_, token_);
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("not found"), std::string::npos) << run.output;

  // A series that is not DICOM: commit refuses it naming the file.
  testing::TempDir bad("bad");
  fs::create_directories(bad / "fractured");
  fs::create_directories(bad / "intact");
  std::ofstream(bad / "fractured" / "junk.dcm") << "this is not a DICOM file";
  std::ofstream(bad / "intact" / "junk.dcm") << "nor is this";
  run = Cli("submit --server " + address_ + " --fractured " + (bad / "fractured").string() + " --intact " +
                (bad / "intact").string() + " --out " + (bad / "out").string(),
            token_);
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("commit of the fractured series"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("junk.dcm"), std::string::npos) << run.output;
  EXPECT_FALSE(fs::exists(bad / "out"));
  std::smatch match;
  ASSERT_TRUE(std::regex_search(run.output, match, std::regex("job (j-[0-9a-f]{24}) created"))) << run.output;
  const std::string id = match[1];

  // That job can be cancelled, and then shows as such.
  run = Cli("cancel " + id + " --server " + address_, token_);
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("job " + id + " cancelled"), std::string::npos) << run.output;
  run = Cli("list --server " + address_ + " --state cancelled", token_);
  EXPECT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find(id), std::string::npos) << run.output;
  run = Cli("list --server " + address_ + " --state succeeded", token_);
  EXPECT_EQ(run.output.find(id), std::string::npos) << run.output;
  run = Cli("cancel " + id + " --server " + address_, token_);
  EXPECT_EQ(run.exit_code, 1) << run.output;
  EXPECT_NE(run.output.find("already ended"), std::string::npos) << run.output;
}

}  // namespace
}  // namespace fracrecon::server
