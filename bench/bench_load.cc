// The service under load, in one process on loopback: fracrecond's composition
// (SQLite job store, directory artifact store, job manager with the full
// pipeline, gRPC with bearer tokens) started on 127.0.0.1, then
//   1. jobs/hour: a few small phantom cases, each created, uploaded (gRPC
//      streaming, SHA-256 per file), committed, started and watched to the end,
//      back to back (phantom generation is not counted);
//   2. GetJob latency: N concurrent clients (one channel = one HTTP/2
//      connection each), each calling GetJob on the finished jobs in a closed
//      loop for a while; p50/p95/p99 latency and requests/s.
// Prints figures; not a test. Timings are noisy on a shared machine: the load
// average is printed beside them.
//   bench_load [--clients 50] [--seconds 10] [--jobs 3] [--fragments 4] [--max-jobs 1] [--no-auth]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/api/grpc_service.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = fracrecon::v1;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::string ReadFile(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

double LoadAverage() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : -1;
}

struct Client {
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Reconstruction::Stub> stub;
  std::string token;

  Client(const std::string& target, std::string bearer) : token(std::move(bearer)) {
    grpc::ChannelArguments arguments;
    arguments.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);  // a connection of its own
    channel = grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), arguments);
    stub = v1::Reconstruction::NewStub(channel);
  }
  std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = 60s) const {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + timeout);
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    return context;
  }
};

// Create, upload both series, commit, start, watch to the end. Returns the job id ("" on failure).
std::string RunJob(const Client& client, const fs::path& case_dir, int index, std::string& failure) {
  auto fail = [&failure](std::string why) {
    failure = std::move(why);
    return std::string();
  };
  v1::CreateJobRequest create;
  create.set_request_id("bench-load-" + std::to_string(index));
  v1::Job job;
  grpc::Status status = client.stub->CreateJob(client.Context().get(), create, &job);
  if (!status.ok()) return fail("create: " + status.error_message());
  for (const auto& [role, name] : {std::pair{v1::SERIES_ROLE_FRACTURED, "fractured"},
                                   std::pair{v1::SERIES_ROLE_INTACT, "intact"}}) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(case_dir / name)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    v1::UploadSeriesResponse uploaded;
    auto context = client.Context(300s);
    auto writer = client.stub->UploadSeries(context.get(), &uploaded);
    for (const fs::path& file : files) {
      const std::string data = ReadFile(file);
      v1::UploadSeriesRequest request;
      request.set_job_id(job.job_id());
      request.set_role(role);
      request.set_file_name(file.filename().string());
      request.set_data(data);
      request.set_finish_file(true);
      request.set_sha256(fracrecon::server::Sha256Hex(data));
      if (!writer->Write(request)) break;
    }
    writer->WritesDone();
    status = writer->Finish();
    if (!status.ok()) return fail(std::string(name) + " upload: " + status.error_message());
    v1::CommitSeriesRequest commit;
    commit.set_job_id(job.job_id());
    commit.set_role(role);
    v1::Series series;
    status = client.stub->CommitSeries(client.Context(300s).get(), commit, &series);
    if (!status.ok()) return fail(std::string(name) + " commit: " + status.error_message());
  }
  v1::StartJobRequest start;
  start.set_job_id(job.job_id());
  status = client.stub->StartJob(client.Context().get(), start, &job);
  if (!status.ok()) return fail("start: " + status.error_message());
  v1::WatchJobRequest watch;
  watch.set_job_id(job.job_id());
  auto context = client.Context(3600s);
  auto reader = client.stub->WatchJob(context.get(), watch);
  v1::JobEvent event, last;
  while (reader->Read(&event)) last = event;
  reader->Finish();
  if (last.state() != v1::JOB_STATE_SUCCEEDED) {
    return fail("ended " + v1::JobState_Name(last.state()) + ": " + last.error().stage() + " " +
                last.error().message());
  }
  return job.job_id();
}

double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  const size_t index = std::min(sorted.size() - 1, static_cast<size_t>(p * static_cast<double>(sorted.size())));
  return sorted[index];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace fracrecon::server;
  CLI::App app{"bench_load: fracrecond on loopback under concurrent GetJob load, and jobs/hour"};
  int clients = 50, jobs = 3, fragments = 4, max_jobs = 1;
  double seconds = 10;
  bool no_auth = false;
  std::string data_dir = (fs::temp_directory_path() / "fracrecon-bench-load").string();
  app.add_option("--clients", clients, "concurrent GetJob clients")->check(CLI::Range(1, 1000));
  app.add_option("--seconds", seconds, "length of the GetJob load")->check(CLI::Range(0.5, 3600.0));
  app.add_option("--jobs", jobs, "small phantom jobs run back to back")->check(CLI::Range(1, 100));
  app.add_option("--fragments", fragments, "tibial fragments per phantom")->check(CLI::Range(3, 15));
  app.add_option("--max-jobs", max_jobs, "concurrent job slots")->check(CLI::Range(1, 64));
  app.add_option("--data-dir", data_dir, "scratch data directory (emptied first)");
  app.add_flag("--no-auth", no_auth, "no bearer tokens (default: every call carries one)");
  CLI11_PARSE(app, argc, argv);
  spdlog::set_level(spdlog::level::warn);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress lines as they come, also into a file

  std::error_code ec;
  fs::remove_all(data_dir, ec);
  fs::create_directories(data_dir);
  std::unique_ptr<TokenStore> tokens;
  std::string token;
  if (!no_auth) {
    tokens = std::move(TokenStore::Open(fs::path(data_dir) / "tokens.db")).value();
    token = tokens->Create("bench", false)->token;
  }
  auto store = SqliteJobStore::Open(fs::path(data_dir) / "jobs.db");
  if (!store.ok()) {
    std::fprintf(stderr, "bench_load: %s\n", store.error().message.c_str());
    return 1;
  }
  LocalArtifactStore artifacts(fs::path(data_dir), {.max_file_bytes = 256LL << 20, .max_files_per_series = 4096});
  Metrics metrics;
  JobManager manager(**store, artifacts, DefaultPipeline(), {.max_concurrent_jobs = max_jobs}, &metrics);
  ReconstructionService service(**store, artifacts, manager, metrics);
  if (!manager.Start().ok()) return 1;
  auto grpc = GrpcServer::Start(service, {.listen = "127.0.0.1:0", .enable_reflection = false, .tokens = tokens.get()});
  if (!grpc.ok()) {
    std::fprintf(stderr, "bench_load: %s\n", grpc.error().message.c_str());
    return 1;
  }
  const std::string target = "127.0.0.1:" + std::to_string((*grpc)->port());
  std::printf("bench_load: gRPC %s, auth %s, %u hardware threads, job slots %d, load average %.1f\n",
              target.c_str(), no_auth ? "off" : "bearer token", std::thread::hardware_concurrency(), max_jobs,
              LoadAverage());

  // 1. Jobs back to back.
  std::vector<fs::path> cases;
  for (int i = 0; i < jobs; ++i) {
    fracrecon::phantom::PhantomOptions options;
    options.seed = static_cast<uint64_t>(i + 1);
    options.fragments = fragments;
    options.size = fracrecon::phantom::PhantomSize::kSmall;
    auto generated = fracrecon::phantom::GeneratePhantom(options);
    const fs::path dir = fs::path(data_dir) / ("case-" + std::to_string(i + 1));
    if (!generated.ok() || !fracrecon::phantom::WritePhantomCase(*generated, dir).ok()) {
      std::fprintf(stderr, "bench_load: cannot write phantom case %d\n", i + 1);
      return 1;
    }
    cases.push_back(dir);
  }
  Client job_client(target, token);
  std::vector<std::string> job_ids;
  std::vector<double> job_seconds;
  const auto jobs_start = Clock::now();
  for (int i = 0; i < jobs; ++i) {
    const auto t0 = Clock::now();
    std::string failure;
    const std::string id = RunJob(job_client, cases[static_cast<size_t>(i)], i, failure);
    job_seconds.push_back(Seconds(Clock::now() - t0));
    if (id.empty()) {
      std::printf("  job %d (seed %d) FAILED after %.1f s: %s\n", i + 1, i + 1, job_seconds.back(), failure.c_str());
    } else {
      job_ids.push_back(id);
      std::printf("  job %d (seed %d, small, %d fragments): %.1f s create to succeeded (upload included)\n", i + 1,
                  i + 1, fragments, job_seconds.back());
    }
  }
  const double jobs_wall = Seconds(Clock::now() - jobs_start);
  std::printf("jobs: %zu of %d succeeded in %.1f s back to back = %.0f jobs/hour (load average %.1f)\n",
              job_ids.size(), jobs, jobs_wall, static_cast<double>(job_ids.size()) / jobs_wall * 3600.0,
              LoadAverage());
  if (job_ids.empty()) {
    // GetJob still has something to read: a created job.
    v1::CreateJobRequest create;
    create.set_request_id("bench-load-idle");
    v1::Job job;
    if (!job_client.stub->CreateJob(job_client.Context().get(), create, &job).ok()) return 1;
    job_ids.push_back(job.job_id());
  }

  // 2. GetJob under concurrent clients.
  std::vector<std::unique_ptr<Client>> pool;
  for (int i = 0; i < clients; ++i) {
    pool.push_back(std::make_unique<Client>(target, token));
    pool.back()->channel->WaitForConnected(std::chrono::system_clock::now() + 10s);
  }
  std::vector<std::vector<double>> latencies(static_cast<size_t>(clients));
  std::atomic<int64_t> errors{0};
  std::atomic<bool> go{false};
  const auto duration = std::chrono::duration<double>(seconds);
  std::vector<std::thread> threads;
  for (int i = 0; i < clients; ++i) {
    threads.emplace_back([&, i] {
      while (!go) std::this_thread::yield();
      const Client& client = *pool[static_cast<size_t>(i)];
      std::vector<double>& mine = latencies[static_cast<size_t>(i)];
      v1::GetJobRequest request;
      v1::Job job;
      const auto end = Clock::now() + duration;
      for (size_t n = static_cast<size_t>(i); Clock::now() < end; ++n) {
        request.set_job_id(job_ids[n % job_ids.size()]);
        auto context = client.Context(10s);
        const auto t0 = Clock::now();
        const grpc::Status status = client.stub->GetJob(context.get(), request, &job);
        mine.push_back(Seconds(Clock::now() - t0) * 1e3);
        if (!status.ok()) errors += 1;
      }
    });
  }
  const auto load_start = Clock::now();
  go = true;
  for (std::thread& t : threads) t.join();
  const double load_wall = Seconds(Clock::now() - load_start);
  std::vector<double> all;
  for (const auto& v : latencies) all.insert(all.end(), v.begin(), v.end());
  std::sort(all.begin(), all.end());
  std::printf("GetJob: %d clients for %.1f s: %zu calls, %lld errors, %.0f requests/s; latency ms p50 %.2f  "
              "p95 %.2f  p99 %.2f  max %.2f (load average %.1f)\n",
              clients, load_wall, all.size(), static_cast<long long>(errors.load()),
              static_cast<double>(all.size()) / load_wall, Percentile(all, 0.50), Percentile(all, 0.95),
              Percentile(all, 0.99), all.empty() ? 0.0 : all.back(), LoadAverage());

  pool.clear();
  (*grpc)->Shutdown();
  manager.Shutdown();
  fs::remove_all(data_dir, ec);
  return errors.load() == 0 ? 0 : 1;
}
