// fracrecon submit / status / watch / list / cancel / fetch / adjust: the remote
// commands, over fracrecond's gRPC API (client/remote_client.h). Progress goes
// to stderr (rewritten in place on a terminal), results to stdout.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "client/commands.h"
#include "client/remote_client.h"

namespace fracrecon::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int Fail(std::string_view command, const Error& error) {
  std::cerr << "fracrecon " << command << ": " << error.message << "\n";
  return 1;
}

std::string Mib(int64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f MiB", static_cast<double>(bytes) / (1 << 20));
  return text;
}

std::string TimeText(const google::protobuf::Timestamp& t) {
  if (t.seconds() == 0) return "-";
  const std::time_t seconds = static_cast<std::time_t>(t.seconds());
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%d %H:%M:%S UTC", &tm);
  return text;
}

std::string_view StageStateText(v1::StageState s) {
  switch (s) {
    case v1::STAGE_STATE_PENDING: return "pending";
    case v1::STAGE_STATE_RUNNING: return "running";
    case v1::STAGE_STATE_DONE: return "done";
    case v1::STAGE_STATE_FAILED: return "failed";
    case v1::STAGE_STATE_CANCELLED: return "cancelled";
    default: return "-";
  }
}

// One line per new stage or message, or per 10 % of overall progress.
class EventPrinter {
 public:
  EventPrinter() : tty_(isatty(fileno(stderr)) != 0), start_(Clock::now()) {}
  void operator()(const v1::JobEvent& e) {
    const int percent = static_cast<int>(std::floor(100.0 * std::clamp(e.progress(), 0.0, 1.0)));
    std::string text = std::string(JobStateText(e.state()));
    if (!e.stage().empty()) text += "  " + e.stage();
    if (!e.message().empty()) text += ": " + e.message();
    if (text == last_ && percent < last_percent_ + 10) return;
    last_ = text;
    last_percent_ = percent;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    std::fprintf(stderr, tty_ ? "\r\033[K[%6.1f s] %3d%%  %s" : "[%6.1f s] %3d%%  %s\n", elapsed, percent, text.c_str());
    std::fflush(stderr);
  }
  void Finish() {
    if (tty_) std::fputc('\n', stderr);
  }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

 private:
  bool tty_;
  Clock::time_point start_;
  std::string last_;
  int last_percent_ = -100;
};

void PrintSeries(const v1::Series& s) {
  std::string dims;
  for (int d : s.dimensions()) dims += (dims.empty() ? "" : " x ") + std::to_string(d);
  std::printf("%s: %d files (%s), %s voxels, spacing %.2f x %.2f x %.2f mm, series %s\n",
              s.role() == v1::SERIES_ROLE_FRACTURED ? "fractured" : "intact", s.files(), Mib(s.bytes()).c_str(),
              dims.c_str(), s.spacing_mm().x(), s.spacing_mm().y(), s.spacing_mm().z(),
              s.series_instance_uid().c_str());
  for (const std::string& w : s.warnings()) std::printf("  warning: %s\n", w.c_str());
}

// The last event of a watch as an exit code, with the failure spelled out.
int Outcome(std::string_view command, const std::string& job_id, const v1::JobEvent& last, double seconds) {
  if (last.state() == v1::JOB_STATE_SUCCEEDED) {
    std::printf("job %s succeeded (%.1f s)\n", job_id.c_str(), seconds);
    return 0;
  }
  std::string why = std::string(JobStateText(last.state()));
  if (!last.error().code().empty()) {
    why += " at stage " + last.error().stage() + ": " + last.error().code() + ": " + last.error().message();
  }
  std::cerr << "fracrecon " << command << ": job " << job_id << " " << why << "\n";
  return 1;
}

int PrintFetched(const FetchSummary& s, const fs::path& out) {
  std::printf("downloaded %d files (%s) of revision %d into %s\n", s.files, Mib(s.bytes).c_str(), s.revision,
              out.string().c_str());
  return 0;
}

struct SubmitArgs {
  RemoteOptions remote;
  std::string fractured, intact, out, name;
  std::string resume = {};  // job id of an interrupted submit
};

// Creates the job, or with --resume finds the one an interrupted submit made.
Result<v1::Job> SubmitJob(RemoteClient& c, const SubmitArgs& args) {
  v1::Job job;
  if (!args.resume.empty()) {
    v1::GetJobRequest get;
    get.set_job_id(args.resume);
    const grpc::Status found = c.stub().GetJob(c.Context().get(), get, &job);
    if (!found.ok()) return c.Describe(found, "resuming job " + args.resume);
    std::printf("job %s resumed on %s (%s)\n", job.job_id().c_str(), args.remote.server.c_str(),
                std::string(JobStateText(job.state())).c_str());
    return job;
  }
  v1::CreateJobRequest create;
  std::random_device device;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id = "cli-";
  for (int i = 0; i < 24; ++i) id.push_back(kHex[device() & 0xF]);
  create.set_request_id(id);
  create.set_display_name(args.name);
  const grpc::Status created = c.stub().CreateJob(c.Context().get(), create, &job);
  if (!created.ok()) return c.Describe(created, "creating the job");
  std::printf("job %s created on %s\n", job.job_id().c_str(), args.remote.server.c_str());
  return job;
}

bool Committed(const v1::Job& job, v1::SeriesRole role) {
  for (const v1::Series& s : job.series()) {
    if (s.role() == role && s.committed()) return true;
  }
  return false;
}

int RunSubmit(const SubmitArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("submit", client.error());
  RemoteClient& c = **client;
  auto submitted = SubmitJob(c, args);
  if (!submitted.ok()) return Fail("submit", submitted.error());
  const v1::Job job = std::move(submitted).value();
  const std::string& id = job.job_id();
  std::fflush(stdout);
  // A resumed job that was started already is only watched and fetched.
  const bool uploading = job.state() == v1::JOB_STATE_CREATED;

  const bool tty = isatty(fileno(stderr)) != 0;
  for (const auto& [role, dir] : {std::pair{v1::SERIES_ROLE_FRACTURED, args.fractured},
                                  std::pair{v1::SERIES_ROLE_INTACT, args.intact}}) {
    if (!uploading) break;
    const char* r = role == v1::SERIES_ROLE_FRACTURED ? "fractured" : "intact";
    if (Committed(job, role)) {
      std::printf("%s: committed already\n", r);
      continue;
    }
    int last_tenth = -1;
    UploadProgress last{};
    const Status uploaded = c.UploadSeries(
        id, role, dir,
        [&](const UploadProgress& p) {
          last = p;
          const int tenth = p.files_total > 0 ? 10 * p.files_done / p.files_total : 10;
          if (!tty && tenth == last_tenth) return;
          last_tenth = tenth;
          std::fprintf(stderr, tty ? "\r\033[Kuploading %s: %d/%d files, %s" : "uploading %s: %d/%d files, %s\n", r,
                       p.files_done, p.files_total, Mib(p.bytes_sent).c_str());
          std::fflush(stderr);
        },
        !args.resume.empty());
    if (tty) std::fputc('\n', stderr);
    if (!uploaded.ok()) {
      Fail("submit", uploaded.error());
      std::cerr << "(job " << id << " keeps what was stored: `fracrecon submit --resume " << id
                << "` with the same --fractured and --intact continues it; `fracrecon cancel " << id
                << "` discards it)\n";
      return 1;
    }
    if (!args.resume.empty()) {
      std::printf("%s: %d of %d files were on the server already (and %s of partial files)\n", r,
                  last.files_already_stored, last.files_total, Mib(last.bytes_already_stored).c_str());
    }
    auto series = c.CommitSeries(id, role);
    if (!series.ok()) return Fail("submit", series.error());
    PrintSeries(*series);
  }
  if (uploading) {
    v1::StartJobRequest start;
    start.set_job_id(id);
    v1::Job started;
    const grpc::Status start_status = c.stub().StartJob(c.Context().get(), start, &started);
    if (!start_status.ok()) return Fail("submit", c.Describe(start_status, "starting job " + id));
    std::printf("job %s %s\n", id.c_str(), std::string(JobStateText(started.state())).c_str());
    std::fflush(stdout);
  }

  EventPrinter printer;
  auto last = c.Watch(id, [&](const v1::JobEvent& e) { printer(e); });
  printer.Finish();
  if (!last.ok()) return Fail("submit", last.error());
  if (const int code = Outcome("submit", id, *last, printer.seconds()); code != 0) return code;
  const fs::path out = args.out.empty() ? fs::path(id) : fs::path(args.out);
  auto fetched = c.Fetch(id, out, 0, false);
  if (!fetched.ok()) return Fail("submit", fetched.error());
  return PrintFetched(*fetched, out);
}

struct JobArgs {
  RemoteOptions remote;
  std::string job_id, out;
  int revision = 0;
  bool all_revisions = false;
  std::vector<std::string> states;
};

int RunStatus(const JobArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("status", client.error());
  RemoteClient& c = **client;
  v1::GetJobRequest request;
  request.set_job_id(args.job_id);
  v1::Job job;
  const grpc::Status status = c.stub().GetJob(c.Context().get(), request, &job);
  if (!status.ok()) return Fail("status", c.Describe(status, "job " + args.job_id));
  std::printf("job %s  %s  %.0f%%%s\n", job.job_id().c_str(), std::string(JobStateText(job.state())).c_str(),
              100.0 * job.progress(), job.current_stage().empty() ? "" : ("  stage " + job.current_stage()).c_str());
  std::printf("created %s  updated %s  owner %s%s\n", TimeText(job.create_time()).c_str(),
              TimeText(job.update_time()).c_str(), job.owner().c_str(),
              job.display_name().empty() ? "" : ("  name " + job.display_name()).c_str());
  for (const v1::Series& s : job.series()) {
    std::printf("series %s: %s, %d files (%s)\n", s.role() == v1::SERIES_ROLE_FRACTURED ? "fractured" : "intact",
                s.committed() ? "committed" : "uploading", s.files(), Mib(s.bytes()).c_str());
  }
  std::printf("%-10s %-10s %8s %9s  %s\n", "stage", "state", "progress", "seconds", "message");
  for (const v1::Stage& s : job.stages()) {
    std::printf("%-10s %-10s %7.0f%% %9.1f  %s\n", s.name().c_str(), std::string(StageStateText(s.state())).c_str(),
                100.0 * s.progress(), s.duration_s(), s.message().c_str());
  }
  if (!job.error().code().empty()) {
    std::printf("error at stage %s: %s: %s\n", job.error().stage().c_str(), job.error().code().c_str(),
                job.error().message().c_str());
  }
  if (job.cancel_requested() && job.state() == v1::JOB_STATE_RUNNING) std::printf("cancel requested\n");
  return 0;
}

int RunWatch(const JobArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("watch", client.error());
  EventPrinter printer;
  auto last = (*client)->Watch(args.job_id, [&](const v1::JobEvent& e) { printer(e); });
  printer.Finish();
  if (!last.ok()) return Fail("watch", last.error());
  return Outcome("watch", args.job_id, *last, printer.seconds());
}

int RunList(const JobArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("list", client.error());
  RemoteClient& c = **client;
  v1::ListJobsRequest request;
  request.set_page_size(200);
  for (const std::string& name : args.states) {
    bool known = false;
    for (int s = v1::JOB_STATE_CREATED; s <= v1::JOB_STATE_CANCELLED; ++s) {
      if (JobStateText(static_cast<v1::JobState>(s)) == name) {
        request.add_states(static_cast<v1::JobState>(s));
        known = true;
      }
    }
    if (!known) {
      std::cerr << "fracrecon list: --state " << name << ": created, queued, running, succeeded, failed or cancelled\n";
      return 2;
    }
  }
  std::printf("%-26s %-10s %8s  %-23s  %s\n", "job_id", "state", "progress", "created", "name");
  int count = 0;
  while (true) {
    v1::ListJobsResponse page;
    const grpc::Status status = c.stub().ListJobs(c.Context().get(), request, &page);
    if (!status.ok()) return Fail("list", c.Describe(status, "listing jobs"));
    for (const v1::Job& job : page.jobs()) {
      std::printf("%-26s %-10s %7.0f%%  %-23s  %s\n", job.job_id().c_str(),
                  std::string(JobStateText(job.state())).c_str(), 100.0 * job.progress(),
                  TimeText(job.create_time()).c_str(), job.display_name().c_str());
      ++count;
    }
    if (page.next_page_token().empty()) break;
    request.set_page_token(page.next_page_token());
  }
  std::printf("%d jobs\n", count);
  return 0;
}

int RunCancel(const JobArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("cancel", client.error());
  RemoteClient& c = **client;
  v1::CancelJobRequest request;
  request.set_job_id(args.job_id);
  v1::Job job;
  const grpc::Status status = c.stub().CancelJob(c.Context().get(), request, &job);
  if (!status.ok()) return Fail("cancel", c.Describe(status, "cancelling job " + args.job_id));
  if (job.state() == v1::JOB_STATE_CANCELLED) {
    std::printf("job %s cancelled\n", job.job_id().c_str());
  } else {
    std::printf("job %s %s; cancel requested (it stops at its next check)\n", job.job_id().c_str(),
                std::string(JobStateText(job.state())).c_str());
  }
  return 0;
}

int RunFetch(const JobArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("fetch", client.error());
  auto fetched = (*client)->Fetch(args.job_id, args.out, args.revision, args.all_revisions);
  if (!fetched.ok()) return Fail("fetch", fetched.error());
  return PrintFetched(*fetched, args.out);
}

struct AdjustArgs {
  RemoteOptions remote;
  std::string job_id, fragment_id;
  std::vector<double> transform;  // 16 values, row-major, fractured -> reduced
  int candidate = 0;
  bool fix = false;
};

// AdjustFragment: the fragment at a pose given as 16 numbers or as one of its
// candidate poses, answered with the new revision (the server re-runs the
// global alignment and the analysis, decision 0026).
int RunAdjust(const AdjustArgs& args) {
  auto client = RemoteClient::Connect(args.remote);
  if (!client.ok()) return Fail("adjust", client.error());
  RemoteClient& c = **client;
  v1::AdjustFragmentRequest request;
  request.set_job_id(args.job_id);
  request.set_fragment_id(args.fragment_id);
  for (double v : args.transform) request.mutable_transform()->add_values(v);
  request.set_candidate(args.candidate);
  request.set_fix_pose(args.fix);
  v1::JobResult result;
  const grpc::Status status =
      c.stub().AdjustFragment(c.Context(std::chrono::seconds(600)).get(), request, &result);
  if (!status.ok()) {
    return Fail("adjust", c.Describe(status, "adjusting " + args.fragment_id + " of job " + args.job_id));
  }
  std::printf("job %s: revision %d made (%s %s)\n", args.job_id.c_str(), result.revision(),
              args.fragment_id.c_str(), args.fix ? "fixed there" : "global alignment started there");
  for (const v1::Fragment& f : result.result().fragments()) {
    if (f.bone() != "tibia") continue;
    std::printf("  %-5s %-9s alignment error %.2f mm\n", f.id().c_str(), f.status().c_str(),
                f.alignment_error_mm());
  }
  std::printf("fetch it with: fracrecon fetch %s --out DIR --revision %d\n", args.job_id.c_str(),
              result.revision());
  return 0;
}

CLI::App* JobCommand(CLI::App& app, const char* name, const char* help, std::shared_ptr<JobArgs> args) {
  auto* cmd = app.add_subcommand(name, help);
  AddRemoteOptions(cmd, args->remote);
  return cmd;
}

}  // namespace

void AddRemoteCommands(CLI::App& app, CommandContext& context) {
  {
    auto args = std::make_shared<SubmitArgs>();
    auto* cmd = app.add_subcommand(
        "submit", "upload a fractured / intact CT pair to fracrecond, run the reconstruction there, show its "
                  "progress and download the result directory");
    AddRemoteOptions(cmd, args->remote);
    cmd->add_option("--fractured", args->fractured, "fractured-limb CT: a directory of DICOM files")
        ->required()
        ->check(CLI::ExistingDirectory);
    cmd->add_option("--intact", args->intact, "intact (contralateral) limb CT: a directory of DICOM files")
        ->required()
        ->check(CLI::ExistingDirectory);
    cmd->add_option("--out", args->out, "where to download the result directory (default: ./JOB_ID)");
    cmd->add_option("--name", args->name, "display name of the job (never a patient name)");
    cmd->add_option("--resume", args->resume,
                    "continue the job an interrupted submit made (j-...): files the server holds are not "
                    "sent again, a partial file continues where it stopped");
    cmd->callback([args, &context] { context.exit_code = RunSubmit(*args); });
  }
  {
    auto args = std::make_shared<JobArgs>();
    auto* cmd = JobCommand(app, "status", "a job's state, stages and error on fracrecond", args);
    cmd->add_option("job", args->job_id, "job id (j-...)")->required();
    cmd->callback([args, &context] { context.exit_code = RunStatus(*args); });
  }
  {
    auto args = std::make_shared<JobArgs>();
    auto* cmd = JobCommand(app, "watch", "follow a job's progress until it ends (exit 0 when it succeeded)", args);
    cmd->add_option("job", args->job_id, "job id (j-...)")->required();
    cmd->callback([args, &context] { context.exit_code = RunWatch(*args); });
  }
  {
    auto args = std::make_shared<JobArgs>();
    auto* cmd = JobCommand(app, "list", "the jobs this token may see on fracrecond, oldest first", args);
    cmd->add_option("--state", args->states, "only jobs in these states (created, queued, running, ...)");
    cmd->callback([args, &context] { context.exit_code = RunList(*args); });
  }
  {
    auto args = std::make_shared<JobArgs>();
    auto* cmd = JobCommand(app, "cancel", "cancel a queued or running job on fracrecond", args);
    cmd->add_option("job", args->job_id, "job id (j-...)")->required();
    cmd->callback([args, &context] { context.exit_code = RunCancel(*args); });
  }
  {
    auto args = std::make_shared<JobArgs>();
    auto* cmd = JobCommand(app, "fetch", "download a succeeded job's result directory (SHA-256 checked)", args);
    cmd->add_option("job", args->job_id, "job id (j-...)")->required();
    cmd->add_option("--out", args->out, "directory to write")->required();
    cmd->add_option("--revision", args->revision, "result revision (0 = latest; see AdjustFragment)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_flag("--all-revisions", args->all_revisions, "also every earlier revision's copy (revisions/)");
    cmd->callback([args, &context] { context.exit_code = RunFetch(*args); });
  }
  {
    auto args = std::make_shared<AdjustArgs>();
    auto* cmd = app.add_subcommand(
        "adjust",
        "put one fragment of a succeeded job at a pose (16 numbers, or one of its candidate poses) and "
        "re-solve from the global alignment on fracrecond: a new result revision");
    AddRemoteOptions(cmd, args->remote);
    cmd->add_option("job", args->job_id, "job id (j-...)")->required();
    cmd->add_option("--fragment", args->fragment_id, "the fragment, e.g. F3 (not the base)")->required();
    auto* transform =
        cmd->add_option("--transform", args->transform,
                        "its pose, fractured -> reduced: 16 numbers, row-major 4x4 (as in result.json)")
            ->expected(16);
    auto* candidate =
        cmd->add_option("--candidate", args->candidate,
                        "its candidate pose N (a fragment refused as ambiguous; the report draws each)")
            ->check(CLI::PositiveNumber);
    transform->excludes(candidate);
    cmd->add_flag("--fix", args->fix, "keep it exactly there (else the global alignment starts there)");
    cmd->callback([args, &context] {
      if (args->transform.empty() && args->candidate == 0) {
        std::cerr << "fracrecon adjust: give --transform (16 numbers) or --candidate N\n";
        context.exit_code = 2;
        return;
      }
      context.exit_code = RunAdjust(*args);
    });
  }
}

}  // namespace fracrecon::cli
