#include "server/api/grpc_service.h"

#include <chrono>
#include <fstream>
#include <sstream>

#include <grpc/grpc_security_constants.h>
#include <grpcpp/health_check_service_interface.h>
#ifdef FRACRECON_HAVE_GRPC_REFLECTION
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#endif

#include "server/api/proto_convert.h"
#include "server/core/sha256.h"
#include "server/core/status_table.h"

namespace fracrecon::server {
namespace {

constexpr int64_t kDownloadChunkBytes = 1 << 20;
constexpr size_t kMaxUploadMessageBytes = 4u << 20;

bool Gone(grpc::ServerContext* context) {
  return context->IsCancelled() || context->deadline() < std::chrono::system_clock::now();
}

ApiResult<std::string> ReadPem(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return MakeApiError(ApiCode::kFailedPrecondition, "TLS: cannot read " + file);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

grpc::Status ToGrpcStatus(const ApiError& error) {
  return grpc::Status(static_cast<grpc::StatusCode>(StatusFor(error.code).grpc_code), error.message);
}

grpc::Status GrpcReconstructionService::Fail(const ApiError& error, const char* api) {
  core_.CountError(error.code, api);
  return ToGrpcStatus(error);
}

ApiResult<Caller> GrpcReconstructionService::Authenticate(grpc::ServerContext* context, const char* api) {
  const auto& metadata = context->client_metadata();
  const auto it = metadata.find("authorization");
  const std::string_view header =
      it == metadata.end() ? std::string_view() : std::string_view(it->second.data(), it->second.size());
  // gRPC sets the peer's x509_common_name only from a client certificate it
  // verified against --tls-client-ca (an unverifiable one fails the handshake).
  std::string common_name;
  if (const auto auth = context->auth_context(); auth != nullptr) {
    const auto names = auth->FindPropertyValues(GRPC_X509_CN_PROPERTY_NAME);
    if (names.size() == 1) common_name.assign(names.front().data(), names.front().size());
  }
  auto caller = AuthenticateCaller(tokens_, header, common_name, context->peer());
  if (!caller.ok()) {
    Caller refused;
    refused.peer = context->peer();
    core_.AuditRefused(refused, api);
  }
  return caller;
}

grpc::Status GrpcReconstructionService::CreateJob(grpc::ServerContext* context,
                                                  const v1::CreateJobRequest* request, v1::Job* response) {
  auto caller = Authenticate(context, "CreateJob");
  if (!caller.ok()) return Fail(caller.error(), "CreateJob");
  auto outcome = core_.CreateJob(*caller, FromProto(*request));
  if (!outcome.ok()) return Fail(outcome.error(), "CreateJob");
  *response = ToProto(outcome->job);
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::UploadSeries(grpc::ServerContext* context,
                                                     grpc::ServerReader<v1::UploadSeriesRequest>* reader,
                                                     v1::UploadSeriesResponse* response) {
  auto caller = Authenticate(context, "UploadSeries");
  if (!caller.ok()) return Fail(caller.error(), "UploadSeries");
  auto session = core_.BeginUpload(*caller);
  v1::UploadSeriesRequest request;
  while (reader->Read(&request)) {
    if (Gone(context)) return Fail({ApiCode::kCancelled, "upload cancelled by the client"}, "UploadSeries");
    if (request.data().size() > kMaxUploadMessageBytes) {
      return Fail({ApiCode::kInvalidArgument, request.file_name() + ": chunks must be at most 4 MiB"}, "UploadSeries");
    }
    auto role = FromProto(request.role());
    if (!role.ok()) return Fail(role.error(), "UploadSeries");
    const ApiStatus status = session->Write({.job_id = request.job_id(), .role = role.value(),
                                             .file_name = request.file_name(), .offset = request.offset(),
                                             .data = request.data(), .finish_file = request.finish_file(),
                                             .sha256 = request.sha256()});
    if (!status.ok()) return Fail(status.error(), "UploadSeries");
  }
  for (const UploadFileState& f : session->completed()) {
    v1::UploadedFile* file = response->add_files();
    file->set_role(request.role());
    file->set_file_name(f.name);
    file->set_size(f.size);
    file->set_sha256(f.sha256);
  }
  response->set_bytes_received(session->bytes_received());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::QueryUpload(grpc::ServerContext* context,
                                                    const v1::QueryUploadRequest* request,
                                                    v1::QueryUploadResponse* response) {
  auto caller = Authenticate(context, "QueryUpload");
  if (!caller.ok()) return Fail(caller.error(), "QueryUpload");
  auto role = FromProto(request->role());
  if (!role.ok()) return Fail(role.error(), "QueryUpload");
  auto state = core_.QueryUpload(*caller, request->job_id(), role.value(), request->file_name());
  if (!state.ok()) return Fail(state.error(), "QueryUpload");
  response->set_committed_size(state->size);
  response->set_complete(state->complete);
  response->set_sha256(state->sha256);
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::CommitSeries(grpc::ServerContext* context,
                                                     const v1::CommitSeriesRequest* request,
                                                     v1::Series* response) {
  auto caller = Authenticate(context, "CommitSeries");
  if (!caller.ok()) return Fail(caller.error(), "CommitSeries");
  auto role = FromProto(request->role());
  if (!role.ok()) return Fail(role.error(), "CommitSeries");
  auto series = core_.CommitSeries(*caller, request->job_id(), role.value());
  if (!series.ok()) return Fail(series.error(), "CommitSeries");
  *response = ToProto(series.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::StartJob(grpc::ServerContext* context,
                                                 const v1::StartJobRequest* request, v1::Job* response) {
  auto caller = Authenticate(context, "StartJob");
  if (!caller.ok()) return Fail(caller.error(), "StartJob");
  auto job = core_.StartJob(*caller, request->job_id());
  if (!job.ok()) return Fail(job.error(), "StartJob");
  *response = ToProto(job.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::GetJob(grpc::ServerContext* context, const v1::GetJobRequest* request,
                                               v1::Job* response) {
  auto caller = Authenticate(context, "GetJob");
  if (!caller.ok()) return Fail(caller.error(), "GetJob");
  auto job = core_.GetJob(*caller, request->job_id());
  if (!job.ok()) return Fail(job.error(), "GetJob");
  *response = ToProto(job.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::WatchJob(grpc::ServerContext* context, const v1::WatchJobRequest* request,
                                                 grpc::ServerWriter<v1::JobEvent>* writer) {
  auto caller = Authenticate(context, "WatchJob");
  if (!caller.ok()) return Fail(caller.error(), "WatchJob");
  auto snapshot = core_.WatchSnapshot(*caller, request->job_id());
  if (!snapshot.ok()) return Fail(snapshot.error(), "WatchJob");
  if (!writer->Write(ToProto(snapshot.value()))) return grpc::Status::OK;
  if (IsTerminal(snapshot->state)) return grpc::Status::OK;
  int64_t after = snapshot->sequence;
  while (!Gone(context)) {
    const EventBatch batch = core_.WaitEvents(request->job_id(), after, std::chrono::milliseconds(250));
    for (const JobEvent& event : batch.events) {
      if (!writer->Write(ToProto(event))) return grpc::Status::OK;
      after = event.sequence;
    }
    if (batch.ended) return grpc::Status::OK;
  }
  return context->IsCancelled() ? grpc::Status::CANCELLED
                                : grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "watch deadline reached");
}

grpc::Status GrpcReconstructionService::ListJobs(grpc::ServerContext* context,
                                                 const v1::ListJobsRequest* request,
                                                 v1::ListJobsResponse* response) {
  auto caller = Authenticate(context, "ListJobs");
  if (!caller.ok()) return Fail(caller.error(), "ListJobs");
  ListQuery query{.states = {}, .page_size = request->page_size() == 0 ? 50 : request->page_size(),
                  .page_token = request->page_token()};
  for (int s : request->states()) {
    auto state = FromProto(static_cast<v1::JobState>(s));
    if (!state.ok()) return Fail(state.error(), "ListJobs");
    query.states.push_back(state.value());
  }
  auto page = core_.ListJobs(*caller, query);
  if (!page.ok()) return Fail(page.error(), "ListJobs");
  for (const JobRecord& job : page->jobs) *response->add_jobs() = ToProto(job);
  response->set_next_page_token(page->next_page_token);
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::CancelJob(grpc::ServerContext* context,
                                                  const v1::CancelJobRequest* request, v1::Job* response) {
  auto caller = Authenticate(context, "CancelJob");
  if (!caller.ok()) return Fail(caller.error(), "CancelJob");
  auto job = core_.CancelJob(*caller, request->job_id());
  if (!job.ok()) return Fail(job.error(), "CancelJob");
  *response = ToProto(job.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::GetResult(grpc::ServerContext* context,
                                                  const v1::GetResultRequest* request,
                                                  v1::JobResult* response) {
  auto caller = Authenticate(context, "GetResult");
  if (!caller.ok()) return Fail(caller.error(), "GetResult");
  auto result = core_.GetResult(*caller, request->job_id(), request->revision());
  if (!result.ok()) return Fail(result.error(), "GetResult");
  *response = ToProto(result.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::DownloadArtifact(grpc::ServerContext* context,
                                                         const v1::DownloadArtifactRequest* request,
                                                         grpc::ServerWriter<v1::ArtifactChunk>* writer) {
  auto caller = Authenticate(context, "DownloadArtifact");
  if (!caller.ok()) return Fail(caller.error(), "DownloadArtifact");
  auto reader = core_.OpenArtifact(*caller, request->job_id(), request->path());
  if (!reader.ok()) return Fail(reader.error(), "DownloadArtifact");
  ArtifactReader& artifact = *reader.value();
  if (request->offset() < 0 || request->offset() > artifact.size()) {
    return Fail({ApiCode::kOutOfRange, "offset: past the end of " + request->path()}, "DownloadArtifact");
  }
  // The digest of the whole artifact goes in the first chunk.
  Sha256 sha;
  for (int64_t at = 0; at < artifact.size(); at += kDownloadChunkBytes) {
    auto data = artifact.Read(at, kDownloadChunkBytes);
    if (!data.ok()) return Fail(data.error(), "DownloadArtifact");
    sha.Update(data.value());
  }
  const std::string digest = sha.FinishHex();
  int64_t offset = request->offset();
  bool first = true;
  do {
    if (Gone(context)) return grpc::Status::CANCELLED;
    auto data = artifact.Read(offset, kDownloadChunkBytes);
    if (!data.ok()) return Fail(data.error(), "DownloadArtifact");
    v1::ArtifactChunk chunk;
    chunk.set_offset(offset);
    offset += static_cast<int64_t>(data->size());
    chunk.set_data(std::move(data).value());
    if (first) {
      chunk.set_total_size(artifact.size());
      chunk.set_sha256(digest);
      first = false;
    }
    if (!writer->Write(chunk)) return grpc::Status::CANCELLED;
  } while (offset < artifact.size());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::AdjustFragment(grpc::ServerContext* context,
                                                       const v1::AdjustFragmentRequest* request,
                                                       v1::JobResult* response) {
  auto caller = Authenticate(context, "AdjustFragment");
  if (!caller.ok()) return Fail(caller.error(), "AdjustFragment");
  // The re-solve runs on this thread; a client that goes away (or whose
  // deadline passes) cancels it at the engine's next progress report.
  CancelToken cancel;
  const Progress progress(
      [context, cancel](double, std::string_view) {
        if (Gone(context)) cancel.Cancel();
      },
      cancel);
  auto result = core_.AdjustFragment(*caller, FromProto(*request), progress);
  if (!result.ok()) return Fail(result.error(), "AdjustFragment");
  *response = ToProto(result.value());
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::DeleteJob(grpc::ServerContext* context,
                                                  const v1::DeleteJobRequest* request,
                                                  v1::DeleteJobResponse*) {
  auto caller = Authenticate(context, "DeleteJob");
  if (!caller.ok()) return Fail(caller.error(), "DeleteJob");
  const ApiStatus status = core_.DeleteJob(*caller, request->job_id());
  if (!status.ok()) return Fail(status.error(), "DeleteJob");
  return grpc::Status::OK;
}

grpc::Status GrpcReconstructionService::ListReceivedSeries(grpc::ServerContext* context,
                                                           const v1::ListReceivedSeriesRequest* request,
                                                           v1::ListReceivedSeriesResponse* response) {
  auto caller = Authenticate(context, "ListReceivedSeries");
  if (!caller.ok()) return Fail(caller.error(), "ListReceivedSeries");
  auto series = core_.ListReceivedSeries(*caller, request->complete_only());
  if (!series.ok()) return Fail(series.error(), "ListReceivedSeries");
  *response = ToProto(series.value());
  return grpc::Status::OK;
}

ApiResult<std::unique_ptr<GrpcServer>> GrpcServer::Start(ReconstructionService& core,
                                                         const GrpcServerOptions& options) {
  std::unique_ptr<GrpcServer> server(new GrpcServer());
  server->service_ = std::make_unique<GrpcReconstructionService>(core, options.tokens);
  std::shared_ptr<grpc::ServerCredentials> credentials;
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    return MakeApiError(ApiCode::kInvalidArgument, "gRPC TLS: give both a certificate and a key file");
  }
  if (!options.tls_client_ca_file.empty() && options.tls_cert_file.empty()) {
    return MakeApiError(ApiCode::kInvalidArgument, "gRPC mTLS: a client CA needs the server's own certificate and key");
  }
  if (!options.tls_cert_file.empty()) {
    FRACRECON_API_ASSIGN_OR_RETURN(std::string cert, ReadPem(options.tls_cert_file));
    FRACRECON_API_ASSIGN_OR_RETURN(std::string key, ReadPem(options.tls_key_file));
    // With a client CA, a client may present a certificate instead of a bearer
    // token (mTLS); one that does not verify against the CA ends the handshake.
    grpc::SslServerCredentialsOptions ssl(options.tls_client_ca_file.empty()
                                              ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                              : GRPC_SSL_REQUEST_CLIENT_CERTIFICATE_AND_VERIFY);
    if (!options.tls_client_ca_file.empty()) {
      FRACRECON_API_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadPem(options.tls_client_ca_file));
    }
    ssl.pem_key_cert_pairs.push_back({std::move(key), std::move(cert)});
    credentials = grpc::SslServerCredentials(ssl);
  } else {
    // Plaintext: main allows it only on loopback unless told otherwise.
    credentials = grpc::InsecureServerCredentials();
  }
  grpc::EnableDefaultHealthCheckService(true);
#ifdef FRACRECON_HAVE_GRPC_REFLECTION
  if (options.enable_reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
#endif
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, credentials, &server->port_);
  builder.RegisterService(server->service_.get());
  builder.SetMaxReceiveMessageSize(8 << 20);
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return MakeApiError(ApiCode::kUnavailable, "gRPC: cannot listen on " + options.listen);
  }
  if (auto* health = server->server_->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("fracrecon.v1.Reconstruction", true);
  }
  return server;
}

GrpcServer::~GrpcServer() { Shutdown(); }

void GrpcServer::Shutdown() {
  if (server_) {
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    server_.reset();
  }
}

}  // namespace fracrecon::server
