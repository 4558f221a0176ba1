#include "client/remote_client.h"

#include <openssl/evp.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <vector>

namespace fracrecon::cli {
namespace {

namespace fs = std::filesystem;

constexpr size_t kChunkBytes = 1 << 20;  // the server takes at most 4 MiB per message

Result<std::string> ReadWholeFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kIo, path.string() + ": cannot open");
  std::ostringstream data;
  data << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, path.string() + ": read failed");
  return data.str();
}

bool ValidComponent(std::string_view name) {
  if (name.empty() || name.size() > 255 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == '-';
  });
}

// An artifact path the server sent, as a path under the output directory;
// anything that could leave it (absolute, "..", odd characters) is refused.
bool SafeRelativePath(const std::string& path) {
  if (path.empty()) return false;
  size_t begin = 0;
  while (begin <= path.size()) {
    const size_t end = std::min(path.find('/', begin), path.size());
    if (!ValidComponent(std::string_view(path).substr(begin, end - begin))) return false;
    begin = end + 1;
  }
  return true;
}

// Upload names are one path component of [A-Za-z0-9._-]; other characters
// become '_' and a clash gets a numeric suffix.
std::string UploadName(const std::string& local, std::set<std::string>& used) {
  std::string name;
  for (char c : local) name.push_back(ValidComponent(std::string(1, c)) || c == '.' ? c : '_');
  if (name.size() > 200) name = name.substr(0, 200);
  std::string unique = name;
  for (int k = 2; used.count(unique) != 0; ++k) unique = name + "-" + std::to_string(k);
  used.insert(unique);
  return unique;
}

std::string_view RoleText(v1::SeriesRole role) {
  return role == v1::SERIES_ROLE_FRACTURED ? "fractured" : role == v1::SERIES_ROLE_INTACT ? "intact" : "unknown";
}

}  // namespace

std::string Sha256Hex(std::string_view data) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  EVP_Digest(data.data(), data.size(), digest, &size, EVP_sha256(), nullptr);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < size; ++i) {
    hex.push_back(kHex[digest[i] >> 4]);
    hex.push_back(kHex[digest[i] & 0xF]);
  }
  return hex;
}

std::string_view JobStateText(v1::JobState state) {
  switch (state) {
    case v1::JOB_STATE_CREATED: return "created";
    case v1::JOB_STATE_QUEUED: return "queued";
    case v1::JOB_STATE_RUNNING: return "running";
    case v1::JOB_STATE_SUCCEEDED: return "succeeded";
    case v1::JOB_STATE_FAILED: return "failed";
    case v1::JOB_STATE_CANCELLED: return "cancelled";
    default: return "unknown";
  }
}

void AddRemoteOptions(CLI::App* command, RemoteOptions& options) {
  if (const char* env = std::getenv("FRACRECON_SERVER"); env != nullptr && *env != '\0') options.server = env;
  if (const char* env = std::getenv("FRACRECON_TOKEN"); env != nullptr) options.token = env;
  command->add_option("--server", options.server, "fracrecond's gRPC address host:port (env FRACRECON_SERVER)")
      ->capture_default_str();
  command->add_option("--token", options.token, "bearer token (default: env FRACRECON_TOKEN)");
  command->add_flag("--tls", options.tls, "use TLS, trusting the system's CA certificates");
  command->add_option("--tls-ca", options.tls_ca, "use TLS, trusting this CA certificate (PEM file)")
      ->check(CLI::ExistingFile);
  command->add_option("--connect-timeout", options.connect_timeout_s, "seconds to wait for the connection")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

Result<std::unique_ptr<RemoteClient>> RemoteClient::Connect(const RemoteOptions& options) {
  std::unique_ptr<RemoteClient> client(new RemoteClient());
  client->options_ = options;
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (!options.tls_ca.empty() || options.tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.tls_ca.empty()) {
      FRACRECON_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadWholeFile(options.tls_ca));
    }
    credentials = grpc::SslCredentials(ssl);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(8 << 20);
  client->channel_ = grpc::CreateCustomChannel(options.server, credentials, arguments);
  const auto deadline =
      std::chrono::system_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(options.connect_timeout_s * 1000));
  if (!client->channel_->WaitForConnected(deadline)) {
    return MakeError(ErrorCode::kIo,
                     "server " + options.server + " unreachable (no connection within " +
                         std::to_string(static_cast<int>(options.connect_timeout_s)) + " s): is fracrecond running there" +
                         (options.tls || !options.tls_ca.empty()
                              ? ", with TLS, under a certificate the CA given signs?"
                              : "? If it uses TLS, give --tls-ca PEM (or --tls)."));
  }
  client->stub_ = v1::Reconstruction::NewStub(client->channel_);
  return client;
}

std::unique_ptr<grpc::ClientContext> RemoteClient::Context(std::chrono::seconds timeout) const {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + timeout);
  if (!options_.token.empty()) context->AddMetadata("authorization", "Bearer " + options_.token);
  return context;
}

Error RemoteClient::Describe(const grpc::Status& status, std::string_view what) const {
  std::string message = std::string(what) + ": " + status.error_message();
  switch (status.error_code()) {
    case grpc::StatusCode::UNAUTHENTICATED:
      message = std::string(what) + ": authentication refused by " + options_.server + " (" +
                status.error_message() + "); " +
                (options_.token.empty() ? "give --token or set FRACRECON_TOKEN"
                                        : "the token is wrong or revoked: `fracrecond token create NAME` issues one");
      return {.code = ErrorCode::kInvalidArgument, .message = message};
    case grpc::StatusCode::UNAVAILABLE:
      message = std::string(what) + ": server " + options_.server + " unavailable (" + status.error_message() + ")";
      return {.code = ErrorCode::kIo, .message = message};
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return {.code = ErrorCode::kIo, .message = std::string(what) + ": no answer from " + options_.server + " in time"};
    default:
      break;
  }
  const std::string code = [&] {
    switch (status.error_code()) {
      case grpc::StatusCode::INVALID_ARGUMENT: return "invalid argument";
      case grpc::StatusCode::NOT_FOUND: return "not found";
      case grpc::StatusCode::FAILED_PRECONDITION: return "not possible now";
      case grpc::StatusCode::RESOURCE_EXHAUSTED: return "too large";
      case grpc::StatusCode::PERMISSION_DENIED: return "permission denied";
      default: return "error";
    }
  }();
  return {.code = ErrorCode::kInvalidArgument, .message = std::string(what) + " (" + code + "): " + status.error_message()};
}

Status RemoteClient::UploadSeries(const std::string& job_id, v1::SeriesRole role, const fs::path& dir,
                                  const std::function<void(const UploadProgress&)>& progress, bool resume) {
  const std::string r(RoleText(role));
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return MakeError(ErrorCode::kNotFound, r + " series: " + dir.string() + " is not a directory");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && !name.empty() && name.front() != '.') files.push_back(entry.path());
  }
  if (ec) return MakeError(ErrorCode::kIo, r + " series: cannot list " + dir.string() + ": " + ec.message());
  if (files.empty()) return MakeError(ErrorCode::kNotFound, r + " series: no file in " + dir.string());
  std::sort(files.begin(), files.end());

  std::set<std::string> used;
  std::map<std::string, fs::path> local_of;  // upload name -> local file, for messages
  std::vector<std::string> names;
  for (const fs::path& file : files) {
    names.push_back(UploadName(file.filename().string(), used));
    local_of[names.back()] = file;
  }
  UploadProgress state{.files_done = 0, .files_total = static_cast<int>(files.size()), .bytes_sent = 0};
  v1::UploadSeriesResponse response;
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<grpc::ClientWriter<v1::UploadSeriesRequest>> writer;
  bool broken = false;
  int streamed = 0;
  std::string current;
  for (size_t i = 0; i < files.size() && !broken; ++i) {
    const std::string& name = names[i];
    current = name;
    FRACRECON_ASSIGN_OR_RETURN(std::string data, ReadWholeFile(files[i]));
    const std::string digest = Sha256Hex(data);
    size_t start = 0;
    if (resume) {
      FRACRECON_ASSIGN_OR_RETURN(v1::QueryUploadResponse held, QueryUpload(job_id, role, name));
      if (held.complete()) {
        if (held.sha256() != digest) {
          return MakeError(ErrorCode::kInconsistent,
                           r + " series: " + files[i].string() + " differs from the copy the server already holds " +
                               "(SHA-256 " + held.sha256().substr(0, 12) + "...): it changed since the first upload");
        }
        ++state.files_done;
        ++state.files_already_stored;
        if (progress) progress(state);
        continue;
      }
      if (held.committed_size() > static_cast<int64_t>(data.size())) {
        return MakeError(ErrorCode::kInconsistent, r + " series: the server holds more of " + files[i].string() +
                                                       " than the file has: it changed since the first upload");
      }
      start = static_cast<size_t>(held.committed_size());
      state.bytes_already_stored += held.committed_size();
    }
    if (!writer) {  // opened at the first file to send (a resumed series may have none)
      context = Context(std::chrono::seconds(3600));
      writer = stub_->UploadSeries(context.get(), &response);
    }
    for (size_t at = start; at < data.size() || at == start; at += kChunkBytes) {
      v1::UploadSeriesRequest request;
      request.set_job_id(job_id);
      request.set_role(role);
      request.set_file_name(name);
      request.set_offset(static_cast<int64_t>(at));
      request.set_data(data.substr(at, kChunkBytes));
      if (at + kChunkBytes >= data.size()) {
        request.set_finish_file(true);
        request.set_sha256(digest);
      }
      if (!writer->Write(request)) {
        broken = true;  // the server ended the stream: Finish says why
        break;
      }
      state.bytes_sent += static_cast<int64_t>(request.data().size());
      if (request.finish_file()) break;
    }
    if (broken) break;
    ++streamed;
    ++state.files_done;
    if (progress) progress(state);
  }
  if (!writer) return {};  // everything was on the server already
  if (!broken) writer->WritesDone();
  const grpc::Status status = writer->Finish();
  if (!status.ok()) {
    Error error = Describe(status, "upload of the " + r + " series");
    // The server names the file by its upload name; say which local file that is.
    for (const auto& [name, local] : local_of) {
      if (status.error_message().find(name) != std::string::npos) {
        error.message += " [local file " + local.string() + "]";
        break;
      }
    }
    return error;
  }
  if (broken) return MakeError(ErrorCode::kIo, "upload of the " + r + " series: the server closed the stream at " + current);
  if (response.files_size() != streamed) {
    return MakeError(ErrorCode::kInconsistent, "upload of the " + r + " series: the server stored " +
                                                   std::to_string(response.files_size()) + " of the " +
                                                   std::to_string(streamed) + " files sent");
  }
  return {};
}

Result<v1::QueryUploadResponse> RemoteClient::QueryUpload(const std::string& job_id, v1::SeriesRole role,
                                                          const std::string& name) {
  v1::QueryUploadRequest request;
  request.set_job_id(job_id);
  request.set_role(role);
  request.set_file_name(name);
  v1::QueryUploadResponse response;
  const grpc::Status status = stub_->QueryUpload(Context().get(), request, &response);
  if (!status.ok()) return Describe(status, "asking how much of " + name + " the server holds");
  return response;
}

Result<v1::Series> RemoteClient::CommitSeries(const std::string& job_id, v1::SeriesRole role) {
  v1::CommitSeriesRequest request;
  request.set_job_id(job_id);
  request.set_role(role);
  v1::Series series;
  const grpc::Status status = stub_->CommitSeries(Context(std::chrono::seconds(600)).get(), request, &series);
  if (!status.ok()) return Describe(status, "commit of the " + std::string(RoleText(role)) + " series");
  return series;
}

Result<v1::JobEvent> RemoteClient::Watch(const std::string& job_id,
                                         const std::function<void(const v1::JobEvent&)>& on_event) {
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  auto context = Context(std::chrono::hours(48));
  auto reader = stub_->WatchJob(context.get(), request);
  v1::JobEvent event, last;
  bool any = false;
  while (reader->Read(&event)) {
    any = true;
    last = event;
    if (on_event) on_event(event);
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) return Describe(status, "watching job " + job_id);
  if (!any) return MakeError(ErrorCode::kIo, "watching job " + job_id + ": the server sent no event");
  const v1::JobState s = last.state();
  if (s != v1::JOB_STATE_SUCCEEDED && s != v1::JOB_STATE_FAILED && s != v1::JOB_STATE_CANCELLED) {
    return MakeError(ErrorCode::kIo, "watching job " + job_id + ": the stream ended while the job is " +
                                         std::string(JobStateText(s)) + "; `fracrecon watch " + job_id + "` continues");
  }
  return last;
}

Result<FetchSummary> RemoteClient::Fetch(const std::string& job_id, const fs::path& out_dir, int revision,
                                         bool all_revisions) {
  v1::GetResultRequest request;
  request.set_job_id(job_id);
  request.set_revision(revision);
  v1::JobResult result;
  const grpc::Status status = stub_->GetResult(Context().get(), request, &result);
  if (!status.ok()) return Describe(status, "result of job " + job_id);
  if (result.state() != v1::JOB_STATE_SUCCEEDED) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "job " + job_id + " is " + std::string(JobStateText(result.state())) + "; nothing to fetch yet");
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return MakeError(ErrorCode::kIo, out_dir.string() + ": cannot create: " + ec.message());
  FetchSummary summary{.files = 0, .bytes = 0, .revision = result.revision()};
  // An earlier revision's files lie under revisions/<n>/: OUT gets them as a
  // result directory of its own. The latest's are the top of the listing.
  const bool earlier = result.revision() != result.latest_revision();
  const std::string prefix = earlier ? "revisions/" + std::to_string(result.revision()) + "/" : "";
  for (const v1::Artifact& artifact : result.artifacts()) {
    const std::string& path = artifact.path();
    if (!SafeRelativePath(path)) {
      return MakeError(ErrorCode::kFormat, "job " + job_id + ": the server listed an unsafe artifact path '" +
                                               path.substr(0, 100) + "'; nothing more downloaded");
    }
    if (path.rfind(prefix, 0) != 0) continue;
    if (!earlier && !all_revisions && path.rfind("revisions/", 0) == 0) continue;
    v1::DownloadArtifactRequest download;
    download.set_job_id(job_id);
    download.set_path(path);
    auto context = Context(std::chrono::seconds(3600));
    auto reader = stub_->DownloadArtifact(context.get(), download);
    v1::ArtifactChunk chunk;
    std::string bytes, expected_sha;
    int64_t total = -1;
    while (reader->Read(&chunk)) {
      if (total < 0) {
        total = chunk.total_size();
        expected_sha = chunk.sha256();
      }
      if (chunk.offset() != static_cast<int64_t>(bytes.size())) {
        return MakeError(ErrorCode::kFormat, path + ": chunk at offset " + std::to_string(chunk.offset()) +
                                                 " after " + std::to_string(bytes.size()) + " bytes");
      }
      bytes += chunk.data();
    }
    const grpc::Status done = reader->Finish();
    if (!done.ok()) return Describe(done, "download of " + path);
    if (total >= 0 && static_cast<int64_t>(bytes.size()) != total) {
      return MakeError(ErrorCode::kFormat, path + ": " + std::to_string(bytes.size()) + " bytes arrived, " +
                                               std::to_string(total) + " announced");
    }
    if (!expected_sha.empty() && Sha256Hex(bytes) != expected_sha) {
      return MakeError(ErrorCode::kFormat, path + ": SHA-256 of the downloaded bytes differs from the server's");
    }
    const fs::path target = out_dir / path.substr(prefix.size());
    fs::create_directories(target.parent_path(), ec);
    const fs::path tmp = target.string() + ".part";
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      if (!out) return MakeError(ErrorCode::kIo, tmp.string() + ": write failed");
    }
    fs::rename(tmp, target, ec);
    if (ec) return MakeError(ErrorCode::kIo, target.string() + ": cannot write: " + ec.message());
    ++summary.files;
    summary.bytes += static_cast<int64_t>(bytes.size());
  }
  return summary;
}

}  // namespace fracrecon::cli
