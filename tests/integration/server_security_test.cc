// Security of both APIs on 127.0.0.1 (ephemeral ports): TLS with a self-signed
// certificate the test makes with OpenSSL, bearer tokens (refused without one
// and with a wrong one, on gRPC and REST), per-owner access to jobs and the
// audit log of who did what.
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>

#include <chrono>
#include <fstream>
#include <sstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/api/grpc_service.h"
#include "server/api/rest_server.h"
#include "server/core/audit_log.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "server/core/token_store.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
using fracrecon::testing::ReadFile;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using namespace std::chrono_literals;

struct CertificatePem {
  std::string cert, key;
};

std::string ToPem(int (*write)(BIO*, const void*), const void* object) {
  BIO* bio = BIO_new(BIO_s_mem());
  write(bio, object);
  char* data = nullptr;
  const long size = BIO_get_mem_data(bio, &data);
  std::string pem(data, static_cast<size_t>(size));
  BIO_free(bio);
  return pem;
}

// A P-256 certificate for subject CN `cn`, valid for a day: with no `issuer`
// the server's own, self-signed, a CA for localhost / 127.0.0.1 (it also signs
// the test's client certificates); with one, a client certificate it signs.
CertificatePem MakeCertificate(const std::string& cn, const CertificatePem* issuer = nullptr) {
  static long serial = 1;
  EVP_PKEY* key = EVP_EC_gen("P-256");
  X509* cert = X509_new();
  X509* issuer_cert = nullptr;
  EVP_PKEY* issuer_key = key;
  if (issuer != nullptr) {
    BIO* bio = BIO_new_mem_buf(issuer->cert.data(), static_cast<int>(issuer->cert.size()));
    issuer_cert = PEM_read_bio_X509(bio, nullptr, nullptr, nullptr);
    BIO_free(bio);
    bio = BIO_new_mem_buf(issuer->key.data(), static_cast<int>(issuer->key.size()));
    issuer_key = PEM_read_bio_PrivateKey(bio, nullptr, nullptr, nullptr);
    BIO_free(bio);
  }
  X509_set_version(cert, 2);
  ASN1_INTEGER_set(X509_get_serialNumber(cert), serial++);
  X509_gmtime_adj(X509_getm_notBefore(cert), -3600);
  X509_gmtime_adj(X509_getm_notAfter(cert), 24 * 3600);
  X509_set_pubkey(cert, key);
  X509_NAME* name = X509_get_subject_name(cert);
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC, reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1,
                             0);
  X509_set_issuer_name(cert, issuer_cert != nullptr ? X509_get_subject_name(issuer_cert) : name);
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer_cert != nullptr ? issuer_cert : cert, cert, nullptr, nullptr, 0);
  const std::vector<std::pair<int, const char*>> extensions =
      issuer == nullptr ? std::vector<std::pair<int, const char*>>{{NID_subject_alt_name, "DNS:localhost,IP:127.0.0.1"},
                                                                   {NID_basic_constraints, "critical,CA:TRUE"}}
                        : std::vector<std::pair<int, const char*>>{{NID_basic_constraints, "critical,CA:FALSE"},
                                                                   {NID_ext_key_usage, "clientAuth"}};
  for (const auto& [nid, value] : extensions) {
    X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value);
    EXPECT_NE(ext, nullptr);
    X509_add_ext(cert, ext, -1);
    X509_EXTENSION_free(ext);
  }
  EXPECT_GT(X509_sign(cert, issuer_key, EVP_sha256()), 0);
  CertificatePem pem{
      ToPem([](BIO* bio, const void* x) { return PEM_write_bio_X509(bio, static_cast<X509*>(const_cast<void*>(x))); },
            cert),
      ToPem(
          [](BIO* bio, const void* k) {
            return PEM_write_bio_PrivateKey(bio, static_cast<EVP_PKEY*>(const_cast<void*>(k)), nullptr, nullptr, 0,
                                            nullptr, nullptr);
          },
          key)};
  if (issuer_key != key) EVP_PKEY_free(issuer_key);
  X509_free(issuer_cert);
  X509_free(cert);
  EVP_PKEY_free(key);
  return pem;
}

struct HttpAnswer {
  int status = 0;
  std::string content_type, www_authenticate, body;
};

class ServerSecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("security");
    server_ = MakeCertificate("localhost");
    std::ofstream(dir_->path() / "cert.pem") << server_.cert;
    std::ofstream(dir_->path() / "key.pem") << server_.key;
    cert_pem_ = server_.cert;
    tokens_ = std::move(TokenStore::Open(dir_->path() / "tokens.db")).value();
    alice_ = tokens_->Create("alice", false)->token;
    bob_ = tokens_->Create("bob", false)->token;
    root_ = tokens_->Create("root", true)->token;
    audit_ = std::move(AuditLog::Open(dir_->path() / "audit.log")).value();
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path());
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    service_ =
        std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_, audit_.get());
    const std::string cert = (dir_->path() / "cert.pem").string(), key = (dir_->path() / "key.pem").string();
    auto grpc = GrpcServer::Start(*service_, {.listen = "127.0.0.1:0",
                                              .enable_reflection = false,
                                              .tls_cert_file = cert,
                                              .tls_key_file = key,
                                              .tls_client_ca_file = cert,
                                              .tokens = tokens_.get()});
    ASSERT_TRUE(grpc.ok()) << grpc.error().message;
    grpc_ = std::move(grpc).value();
    auto rest = RestServer::Start(*service_, {.address = "127.0.0.1",
                                              .port = 0,
                                              .tls_cert_file = cert,
                                              .tls_key_file = key,
                                              .tls_client_ca_file = cert,
                                              .tokens = tokens_.get()});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    rest_ = std::move(rest).value();

    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = cert_pem_;
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    stub_ = v1::Reconstruction::NewStub(grpc::CreateCustomChannel(
        "127.0.0.1:" + std::to_string(grpc_->port()), grpc::SslCredentials(ssl), args));
  }
  void TearDown() override {
    stub_.reset();
    if (rest_) rest_->Stop();
    if (grpc_) grpc_->Shutdown();
    if (manager_) manager_->Shutdown();
  }

  std::unique_ptr<grpc::ClientContext> Context(const std::string& token) {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + 20s);
    if (!token.empty()) context->AddMetadata("authorization", "Bearer " + token);
    return context;
  }

  grpc::Status Create(const std::string& token, const std::string& request_id, v1::Job* job) {
    v1::CreateJobRequest request;
    request.set_request_id(request_id);
    return stub_->CreateJob(Context(token).get(), request, job);
  }

  grpc::Status Get(const std::string& token, const std::string& job_id, v1::Job* job) {
    v1::GetJobRequest request;
    request.set_job_id(job_id);
    return stub_->GetJob(Context(token).get(), request, job);
  }

  // One HTTPS request over TLS, verifying the server's certificate for localhost.
  // One HTTPS request over TLS, verifying the server's certificate for
  // localhost, presenting `client`'s certificate when given. Status -1 when
  // the connection fails (a refused client certificate: with TLS 1.3 the
  // server's alert arrives after the client's side of the handshake).
  HttpAnswer Https(http::verb method, const std::string& target, const std::string& token,
                   const std::string& body = "", const CertificatePem* client = nullptr) {
    asio::io_context io;
    asio::ssl::context tls(asio::ssl::context::tls_client);
    tls.add_certificate_authority(asio::buffer(cert_pem_));
    tls.set_verify_mode(asio::ssl::verify_peer);
    if (client != nullptr) {
      tls.use_certificate(asio::buffer(client->cert), asio::ssl::context::pem);
      tls.use_private_key(asio::buffer(client->key), asio::ssl::context::pem);
    }
    asio::ssl::stream<tcp::socket> stream(io, tls);
    stream.set_verify_callback(asio::ssl::host_name_verification("localhost"));
    stream.next_layer().connect(
        tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port())));
    boost::system::error_code ec;
    stream.handshake(asio::ssl::stream_base::client, ec);
    if (ec) return {-1, "", "", ec.message()};
    http::request<http::string_body> req{method, target, 11};
    req.set(http::field::host, "localhost");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    req.body() = body;
    req.prepare_payload();
    http::write(stream, req, ec);
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    if (!ec) http::read(stream, buffer, res, ec);
    if (ec) return {-1, "", "", ec.message()};
    return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]),
            std::string(res[http::field::www_authenticate]), res.body()};
  }

  // A stub over TLS presenting `client`'s certificate (mTLS).
  std::unique_ptr<v1::Reconstruction::Stub> StubWithCertificate(const CertificatePem& client) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = cert_pem_;
    ssl.pem_private_key = client.key;
    ssl.pem_cert_chain = client.cert;
    grpc::ChannelArguments args;
    args.SetSslTargetNameOverride("localhost");
    return v1::Reconstruction::NewStub(grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(grpc_->port()),
                                                                 grpc::SslCredentials(ssl), args));
  }

  std::vector<nlohmann::json> AuditLines() {
    std::ifstream in(dir_->path() / "audit.log");
    std::vector<nlohmann::json> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
    return lines;
  }

  std::unique_ptr<testing::TempDir> dir_;
  CertificatePem server_;  // also the CA of client certificates (--tls-client-ca)
  std::string cert_pem_, alice_, bob_, root_;
  std::unique_ptr<TokenStore> tokens_;
  std::unique_ptr<AuditLog> audit_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<GrpcServer> grpc_;
  std::unique_ptr<RestServer> rest_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
};

TEST_F(ServerSecurityTest, GrpcOverTlsRefusesMissingAndWrongTokens) {
  v1::Job job;
  EXPECT_EQ(Create("", "r1", &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Create("frt_not-a-token", "r1", &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Create(alice_ + "x", "r1", &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::ListJobsRequest list;
  v1::ListJobsResponse listed;
  EXPECT_EQ(stub_->ListJobs(Context("").get(), list, &listed).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  // Nothing was created by the refused calls; alice's token works over TLS.
  const grpc::Status created = Create(alice_, "r1", &job);
  ASSERT_TRUE(created.ok()) << created.error_message();
  EXPECT_EQ(job.owner(), "alice");
  ASSERT_TRUE(stub_->ListJobs(Context(alice_).get(), list, &listed).ok());
  EXPECT_EQ(listed.jobs_size(), 1);
  // A revoked token is refused from the next call on.
  ASSERT_TRUE(tokens_->Revoke("alice").ok());
  EXPECT_EQ(Get(alice_, job.job_id(), &job).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(ServerSecurityTest, GrpcPlaintextClientCannotTalkToTheTlsPort) {
  auto plain = v1::Reconstruction::NewStub(
      grpc::CreateChannel("127.0.0.1:" + std::to_string(grpc_->port()), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + 5s);
  context.AddMetadata("authorization", "Bearer " + alice_);
  v1::CreateJobRequest request;
  v1::Job job;
  const grpc::Status status = plain->CreateJob(&context, request, &job);
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.error_code(), grpc::StatusCode::UNAUTHENTICATED);  // it never reached the service
}

TEST_F(ServerSecurityTest, RestOverTlsRefusesMissingAndWrongTokens) {
  EXPECT_EQ(Https(http::verb::get, "/healthz", "").status, 200);  // probes need no token
  EXPECT_EQ(Https(http::verb::get, "/v1/openapi.json", "").status, 200);
  for (const std::string& token : {std::string(), std::string("frt_wrong"), bob_ + "x"}) {
    const HttpAnswer answer = Https(http::verb::get, "/v1/jobs", token);
    EXPECT_EQ(answer.status, 401) << token;
    EXPECT_EQ(answer.content_type, "application/problem+json");
    EXPECT_NE(answer.www_authenticate.find("Bearer"), std::string::npos);
    EXPECT_EQ(nlohmann::json::parse(answer.body)["code"], "UNAUTHENTICATED");
  }
  EXPECT_EQ(Https(http::verb::post, "/v1/jobs", "", R"({"request_id":"x"})").status, 401);
  EXPECT_EQ(Https(http::verb::get, "/metrics", "").status, 401);
  const HttpAnswer created = Https(http::verb::post, "/v1/jobs", bob_, R"({"request_id":"x"})");
  ASSERT_EQ(created.status, 201) << created.body;
  EXPECT_EQ(nlohmann::json::parse(created.body)["owner"], "bob");
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs", bob_).status, 200);
}

// mTLS as the alternative to a token: a client certificate signed by the
// --tls-client-ca authenticates as its subject CN (owner of what it creates,
// never an admin); one from another CA ends the handshake; a CN that is not a
// principal name is refused; a token, when sent, still decides.
TEST_F(ServerSecurityTest, ClientCertificatesSignedByTheClientCaAuthenticateAsTheirCn) {
  const CertificatePem carol = MakeCertificate("carol", &server_);
  const CertificatePem stranger_ca = MakeCertificate("localhost");
  const CertificatePem mallory = MakeCertificate("mallory", &stranger_ca);
  const CertificatePem odd = MakeCertificate("carol smith", &server_);

  auto as_carol = StubWithCertificate(carol);
  v1::CreateJobRequest request;
  request.set_request_id("by-certificate");
  v1::Job job;
  const grpc::Status created = as_carol->CreateJob(Context("").get(), request, &job);
  ASSERT_TRUE(created.ok()) << created.error_message();
  EXPECT_EQ(job.owner(), "carol");
  v1::Job seen;
  EXPECT_EQ(Get(alice_, job.job_id(), &seen).error_code(), grpc::StatusCode::NOT_FOUND);  // carol's, not alice's
  v1::ListJobsRequest list;
  v1::ListJobsResponse listed;
  ASSERT_TRUE(as_carol->ListJobs(Context("").get(), list, &listed).ok());
  EXPECT_EQ(listed.jobs_size(), 1);
  // A token sent beside the certificate decides: a wrong one is refused.
  EXPECT_EQ(as_carol->ListJobs(Context("frt_wrong").get(), list, &listed).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(as_carol->ListJobs(Context(alice_).get(), list, &listed).ok());
  EXPECT_EQ(listed.jobs_size(), 0);  // alice's view: carol's job is not hers

  const grpc::Status stranger = StubWithCertificate(mallory)->CreateJob(Context("").get(), request, &job);
  EXPECT_EQ(stranger.error_code(), grpc::StatusCode::UNAVAILABLE) << stranger.error_message();
  EXPECT_EQ(StubWithCertificate(odd)->CreateJob(Context("").get(), request, &job).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);

  const HttpAnswer rest_listed = Https(http::verb::get, "/v1/jobs", "", "", &carol);
  ASSERT_EQ(rest_listed.status, 200) << rest_listed.body;
  EXPECT_EQ(nlohmann::json::parse(rest_listed.body)["jobs"].size(), 1u);
  const HttpAnswer rest_created = Https(http::verb::post, "/v1/jobs", "", R"({"request_id":"rest-cert"})", &carol);
  ASSERT_EQ(rest_created.status, 201) << rest_created.body;
  EXPECT_EQ(nlohmann::json::parse(rest_created.body)["owner"], "carol");
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs", "", "", &mallory).status, -1);
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs", "", "", &odd).status, 401);
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs", "frt_wrong", "", &carol).status, 401);
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs", "").status, 401);  // neither: refused as before
}

TEST_F(ServerSecurityTest, RestPlaintextRequestToTheTlsPortGetsNoHttpAnswer) {
  asio::io_context io;
  tcp::socket socket(io);
  socket.connect(
      tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port())));
  http::request<http::string_body> req{http::verb::get, "/healthz", 11};
  req.set(http::field::host, "localhost");
  http::write(socket, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  boost::system::error_code ec;
  http::read(socket, buffer, res, ec);
  EXPECT_TRUE(ec) << "a plaintext request was answered: " << res.result_int();
}

TEST_F(ServerSecurityTest, AnotherOwnerCannotSeeOrTouchAJob) {
  v1::Job job;
  ASSERT_TRUE(Create(alice_, "shared-id", &job).ok());
  const std::string id = job.job_id();
  v1::Job seen;
  // bob: the job does not exist, on every call and both APIs.
  EXPECT_EQ(Get(bob_, id, &seen).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::CancelJobRequest cancel;
  cancel.set_job_id(id);
  EXPECT_EQ(stub_->CancelJob(Context(bob_).get(), cancel, &seen).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::DeleteJobRequest del;
  del.set_job_id(id);
  v1::DeleteJobResponse deleted;
  EXPECT_EQ(stub_->DeleteJob(Context(bob_).get(), del, &deleted).error_code(), grpc::StatusCode::NOT_FOUND);
  v1::GetResultRequest result_request;
  result_request.set_job_id(id);
  v1::JobResult result;
  EXPECT_EQ(stub_->GetResult(Context(bob_).get(), result_request, &result).error_code(),
            grpc::StatusCode::NOT_FOUND);
  v1::ListJobsRequest list;
  v1::ListJobsResponse listed;
  ASSERT_TRUE(stub_->ListJobs(Context(bob_).get(), list, &listed).ok());
  EXPECT_EQ(listed.jobs_size(), 0);
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs/" + id, bob_).status, 404);
  EXPECT_EQ(Https(http::verb::delete_, "/v1/jobs/" + id, bob_).status, 404);
  EXPECT_EQ(
      Https(http::verb::put,
            "/v1/jobs/" + id + "/series/fractured/files/a.dcm?sha256=" + std::string(64, '0'), bob_, "data")
          .status,
      404);
  // bob's job with the same request id is his own, not alice's.
  v1::Job bobs;
  ASSERT_TRUE(Create(bob_, "shared-id", &bobs).ok());
  EXPECT_NE(bobs.job_id(), id);
  // alice still has hers; an admin token sees both.
  ASSERT_TRUE(Get(alice_, id, &seen).ok());
  EXPECT_EQ(seen.owner(), "alice");
  ASSERT_TRUE(Get(root_, id, &seen).ok());
  ASSERT_TRUE(stub_->ListJobs(Context(root_).get(), list, &listed).ok());
  EXPECT_EQ(listed.jobs_size(), 2);
  EXPECT_EQ(Https(http::verb::get, "/v1/jobs/" + id, alice_).status, 200);
}

TEST_F(ServerSecurityTest, AuditLogRecordsWhoDidWhatToWhichJob) {
  v1::Job job;
  ASSERT_TRUE(Create(alice_, "audited", &job).ok());
  v1::Job seen;
  ASSERT_TRUE(Get(alice_, job.job_id(), &seen).ok());
  EXPECT_EQ(Get(bob_, job.job_id(), &seen).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(Get("", job.job_id(), &seen).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Https(http::verb::delete_, "/v1/jobs/" + job.job_id(), alice_).status, 204);

  const auto lines = AuditLines();
  auto find = [&](const std::string& principal, const std::string& action, const std::string& outcome) {
    for (const auto& line : lines) {
      if (line["principal"] == principal && line["action"] == action && line["outcome"] == outcome)
        return line;
    }
    return nlohmann::json();
  };
  const auto created = find("alice", "job.create", "OK");
  ASSERT_FALSE(created.is_null());
  EXPECT_EQ(created["job_id"], job.job_id());
  EXPECT_EQ(created["peer"].get<std::string>().find("127.0.0.1") != std::string::npos, true);
  EXPECT_EQ(find("alice", "job.read", "OK")["job_id"], job.job_id());
  EXPECT_EQ(find("bob", "job.read", "NOT_FOUND")["job_id"], job.job_id());
  EXPECT_FALSE(find("anonymous", "GetJob", "UNAUTHENTICATED").is_null());
  EXPECT_EQ(find("alice", "job.delete", "OK")["job_id"], job.job_id());
  // No token ever reaches the log.
  const std::string text = ReadFile(dir_->path() / "audit.log");
  for (const std::string& token : {alice_, bob_, root_}) EXPECT_EQ(text.find(token), std::string::npos);
}

TEST(ServerTlsConfig, RefusesAMissingOrUnpairedCertificate) {
  testing::TempDir dir("tls-config");
  auto store = std::move(SqliteJobStore::Open(dir / "jobs.db")).value();
  LocalArtifactStore artifacts(dir.path());
  Metrics metrics;
  JobManager manager(*store, artifacts, DefaultPipeline(), {.max_concurrent_jobs = 1}, &metrics);
  ReconstructionService service(*store, artifacts, manager, metrics);
  const std::string missing = (dir / "missing.pem").string();
  auto grpc = GrpcServer::Start(service, {.listen = "127.0.0.1:0",
                                          .enable_reflection = false,
                                          .tls_cert_file = missing,
                                          .tls_key_file = missing});
  ASSERT_FALSE(grpc.ok());
  EXPECT_NE(grpc.error().message.find("missing.pem"), std::string::npos);
  EXPECT_FALSE(GrpcServer::Start(
                   service, {.listen = "127.0.0.1:0", .enable_reflection = false, .tls_cert_file = missing})
                   .ok());
  auto rest = RestServer::Start(
      service, {.address = "127.0.0.1", .port = 0, .tls_cert_file = missing, .tls_key_file = missing});
  ASSERT_FALSE(rest.ok());
  EXPECT_NE(rest.error().message.find("missing.pem"), std::string::npos);
}

}  // namespace
}  // namespace fracrecon::server
