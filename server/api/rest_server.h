// REST/JSON adapter over ReconstructionService on Boost.Beast (HTTP/1.1).
// Bodies use the Protobuf JSON mapping of the fracrecon.v1 messages, errors are
// RFC 7807 problem details, progress is server-sent events. See
// server/README.md for the resources; /v1/openapi.json describes them.
//
// One thread per connection (bounded by max_connections; further connections
// get 503), synchronous Beast I/O with socket timeouts; TLS (OpenSSL through
// Boost.Asio, TLS 1.2 or newer) when a certificate and key are given. Every
// resource except /healthz and /v1/openapi.json needs a bearer token when a
// TokenStore is given. DICOM arrives as raw bodies, as multipart/form-data
// (several files per request) or through DICOMweb STOW-RS (multipart/related),
// the last into the received-series store a job can be created from.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "server/core/api_error.h"
#include "server/core/received_series_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/token_store.h"

namespace fracrecon::server {

struct RestServerOptions {
  std::string address = "127.0.0.1";
  int port = 8080;  // 0 = ephemeral
  int max_connections = 64;
  int64_t max_body_bytes = 256LL << 20;  // one uploaded file
  // A multipart body (form-data upload, STOW-RS): several files in one request,
  // held in memory while it is parsed.
  int64_t max_multipart_bytes = 1LL << 30;
  int max_multipart_parts = 10000;
  int idle_timeout_s = 30;
  // PEM files; both empty = plaintext (main allows that on loopback only).
  std::string tls_cert_file = {};  // certificate chain
  std::string tls_key_file = {};
  // PEM CA bundle for client certificates (mTLS; principal = subject CN); "" = tokens only.
  std::string tls_client_ca_file = {};
  TokenStore* tokens = nullptr;  // nullptr = no authentication (main: --no-auth, loopback only)
  // Where DICOMweb STOW-RS (POST /dicomweb/studies) stores instances: the same
  // store the C-STORE receiver fills. nullptr = STOW-RS answers FAILED_PRECONDITION.
  ReceivedSeriesStore* received = nullptr;
};

class RestServer {
 public:
  static ApiResult<std::unique_ptr<RestServer>> Start(ReconstructionService& core, const RestServerOptions& options);
  ~RestServer();
  int port() const { return port_; }
  // Connections whose thread is still serving (an event stream counts until
  // its client goes away); 0 once every client has been answered.
  int open_connections() const;
  void Stop();

  struct Impl;

 private:
  RestServer() = default;
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
};

// The OpenAPI 3 document served at /v1/openapi.json.
const std::string& OpenApiDocument();

}  // namespace fracrecon::server
