// The thin gRPC adapter: fracrecon.v1.Reconstruction over ReconstructionService
// (synchronous gRPC API; streaming handlers poll the core with short waits and
// stop when the client cancels or its deadline passes).
#pragma once

#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/core/api_error.h"
#include "server/core/reconstruction_service.h"
#include "server/core/token_store.h"

namespace fracrecon::server {

grpc::Status ToGrpcStatus(const ApiError& error);

class GrpcReconstructionService final : public v1::Reconstruction::Service {
 public:
  // tokens == nullptr: no authentication, every caller is "anonymous".
  GrpcReconstructionService(ReconstructionService& core, TokenStore* tokens) : core_(core), tokens_(tokens) {}

  grpc::Status CreateJob(grpc::ServerContext*, const v1::CreateJobRequest*, v1::Job*) override;
  grpc::Status UploadSeries(grpc::ServerContext*, grpc::ServerReader<v1::UploadSeriesRequest>*,
                            v1::UploadSeriesResponse*) override;
  grpc::Status QueryUpload(grpc::ServerContext*, const v1::QueryUploadRequest*, v1::QueryUploadResponse*) override;
  grpc::Status CommitSeries(grpc::ServerContext*, const v1::CommitSeriesRequest*, v1::Series*) override;
  grpc::Status StartJob(grpc::ServerContext*, const v1::StartJobRequest*, v1::Job*) override;
  grpc::Status GetJob(grpc::ServerContext*, const v1::GetJobRequest*, v1::Job*) override;
  grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest*, grpc::ServerWriter<v1::JobEvent>*) override;
  grpc::Status ListJobs(grpc::ServerContext*, const v1::ListJobsRequest*, v1::ListJobsResponse*) override;
  grpc::Status CancelJob(grpc::ServerContext*, const v1::CancelJobRequest*, v1::Job*) override;
  grpc::Status GetResult(grpc::ServerContext*, const v1::GetResultRequest*, v1::JobResult*) override;
  grpc::Status DownloadArtifact(grpc::ServerContext*, const v1::DownloadArtifactRequest*,
                                grpc::ServerWriter<v1::ArtifactChunk>*) override;
  grpc::Status AdjustFragment(grpc::ServerContext*, const v1::AdjustFragmentRequest*, v1::JobResult*) override;
  grpc::Status DeleteJob(grpc::ServerContext*, const v1::DeleteJobRequest*, v1::DeleteJobResponse*) override;
  grpc::Status ListReceivedSeries(grpc::ServerContext*, const v1::ListReceivedSeriesRequest*,
                                  v1::ListReceivedSeriesResponse*) override;

 private:
  grpc::Status Fail(const ApiError& error, const char* api);
  // The caller from the "authorization" metadata ("Bearer <token>") or a
  // verified client certificate (AuthenticateCaller).
  ApiResult<Caller> Authenticate(grpc::ServerContext* context, const char* api);
  ReconstructionService& core_;
  TokenStore* tokens_;
};

struct GrpcServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 = ephemeral
  bool enable_reflection = true;
  // PEM files; both empty = plaintext (main allows that on loopback only).
  std::string tls_cert_file = {};  // certificate chain
  std::string tls_key_file = {};
  // PEM CA bundle: clients may authenticate with a certificate it signed (mTLS),
  // as principal = the certificate's subject CN. Empty = tokens only.
  std::string tls_client_ca_file = {};
  TokenStore* tokens = nullptr;  // nullptr = no authentication (main: --no-auth, loopback only)
};

// A running gRPC server with the Reconstruction and health services.
class GrpcServer {
 public:
  static ApiResult<std::unique_ptr<GrpcServer>> Start(ReconstructionService& core, const GrpcServerOptions& options);
  ~GrpcServer();
  int port() const { return port_; }
  void Shutdown();

 private:
  GrpcServer() = default;
  std::unique_ptr<GrpcReconstructionService> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

}  // namespace fracrecon::server
