#include "server/api/rest_server.h"

#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>

#include <algorithm>
#include <chrono>
#include <map>

#include <spdlog/spdlog.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "server/api/proto_convert.h"
#include "server/api/rest_ingest.h"
#include "server/core/status_table.h"

namespace fracrecon::server {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

Response Json(const Request& req, http::status status, std::string body) {
  Response res{status, req.version()};
  res.set(http::field::content_type, "application/json");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

// RFC 7807 problem details.
Response Problem(const Request& req, const ApiError& error) {
  const StatusRow& row = StatusFor(error.code);
  nlohmann::json body{{"type", "https://fracrecon.example/problems/" + std::string(row.name)},
                      {"title", row.title},
                      {"status", row.http_status},
                      {"detail", error.message},
                      {"code", row.name}};
  Response res{static_cast<http::status>(row.http_status), req.version()};
  res.set(http::field::content_type, "application/problem+json");
  res.keep_alive(req.keep_alive());
  // The detail may quote request bytes that are not UTF-8: replace them, since
  // dump() would throw and end the connection thread (found by fuzz_rest_request).
  res.body() = body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  res.prepare_payload();
  return res;
}

std::string_view View(beast::string_view text) { return {text.data(), text.size()}; }

Response FromIngest(const Request& req, IngestAnswer answer) {
  Response res{static_cast<http::status>(answer.http_status), req.version()};
  res.set(http::field::content_type, answer.content_type);
  res.keep_alive(req.keep_alive());
  res.body() = std::move(answer.body);
  res.prepare_payload();
  return res;
}

std::vector<std::string> Split(std::string_view path) {
  std::vector<std::string> parts;
  size_t begin = 0;
  while (begin < path.size()) {
    size_t end = path.find('/', begin);
    if (end == std::string_view::npos) end = path.size();
    if (end > begin) parts.emplace_back(path.substr(begin, end - begin));
    begin = end + 1;
  }
  return parts;
}

std::map<std::string, std::string> Query(std::string_view query) {
  std::map<std::string, std::string> out;
  size_t begin = 0;
  while (begin < query.size()) {
    size_t end = query.find('&', begin);
    if (end == std::string_view::npos) end = query.size();
    const std::string_view item = query.substr(begin, end - begin);
    const size_t eq = item.find('=');
    if (eq != std::string_view::npos) out[std::string(item.substr(0, eq))] = std::string(item.substr(eq + 1));
    begin = end + 1;
  }
  return out;
}

// "name:verb" in the last path segment (Google API style custom methods).
std::pair<std::string, std::string> Verb(const std::string& segment) {
  const size_t colon = segment.rfind(':');
  if (colon == std::string::npos) return {segment, ""};
  return {segment.substr(0, colon), segment.substr(colon + 1)};
}

ApiResult<SeriesRole> Role(const std::string& name) {
  auto role = SeriesRoleFromName(name);
  if (!role) return MakeApiError(ApiCode::kInvalidArgument, "series role '" + name + "': fractured or intact");
  return *role;
}

// The subject CN of the client certificate OpenSSL verified against the
// client CA in this handshake; "" when none was presented (or no CA is set:
// then none is requested) or it has no CN.
std::string VerifiedClientName(SSL* ssl) {
  X509* certificate = SSL_get1_peer_certificate(ssl);
  if (certificate == nullptr) return "";
  std::string name;
  if (SSL_get_verify_result(ssl) == X509_V_OK) {
    char text[256] = {};
    const int length = X509_NAME_get_text_by_NID(X509_get_subject_name(certificate), NID_commonName, text,
                                                 static_cast<int>(sizeof text));
    if (length > 0 && length < static_cast<int>(sizeof text)) name.assign(text, static_cast<size_t>(length));
  }
  X509_free(certificate);
  return name;
}

}  // namespace

struct RestServer::Impl {
  ReconstructionService& core;
  RestServerOptions options;
  asio::io_context io;
  tcp::acceptor acceptor{io};
  std::unique_ptr<asio::ssl::context> tls;  // null = plaintext
  std::thread accept_thread;
  std::mutex mutex;
  std::map<int, std::thread> connections;  // by native socket handle
  std::vector<int> finished;
  std::atomic<bool> stopping{false};

  Impl(ReconstructionService& c, RestServerOptions o) : core(c), options(std::move(o)) {}

  void AcceptLoop() {
    while (!stopping) {
      boost::system::error_code ec;
      tcp::socket socket(io);
      acceptor.accept(socket, ec);
      if (ec || stopping) break;
      std::lock_guard lock(mutex);
      for (int fd : finished) {
        auto it = connections.find(fd);
        if (it != connections.end()) {
          it->second.join();
          connections.erase(it);
        }
      }
      finished.clear();
      if (static_cast<int>(connections.size()) >= options.max_connections) {
        static constexpr char kBusy[] = "HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
        asio::write(socket, asio::buffer(kBusy, sizeof kBusy - 1), ec);
        continue;
      }
      const int fd = socket.native_handle();
      timeval timeout{options.idle_timeout_s, 0};
      setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
      setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
      std::string peer;
      const tcp::endpoint remote = socket.remote_endpoint(ec);
      if (!ec) peer = remote.address().to_string() + ":" + std::to_string(remote.port());
      connections[fd] = std::thread([this, s = std::move(socket), fd, peer]() mutable {
        // An exception escaping a handler must end this connection, not the process.
        try {
          if (tls) {
            asio::ssl::stream<tcp::socket&> stream(s, *tls);
            boost::system::error_code handshake_error;
            stream.handshake(asio::ssl::stream_base::server, handshake_error);
            if (!handshake_error) {
              Serve(stream, peer, VerifiedClientName(stream.native_handle()));
              stream.shutdown(handshake_error);  // close_notify; errors from a vanished client do not matter
            }
          } else {
            Serve(s, peer, "");
          }
        } catch (const std::exception& e) {
          spdlog::error("REST connection from {} ended by an exception: {}", peer, e.what());
        }
        boost::system::error_code ignored;
        s.shutdown(tcp::socket::shutdown_both, ignored);
        std::lock_guard done_lock(mutex);
        finished.push_back(fd);
      });
    }
  }

  // `client_name`: the subject CN of a client certificate TLS verified ("" = none).
  template <typename Stream>
  void Serve(Stream& socket, const std::string& peer, const std::string& client_name) {
    beast::flat_buffer buffer;
    while (!stopping) {
      http::request_parser<http::string_body> parser;
      parser.header_limit(16 * 1024);
      // The header first: a multipart body (several files) has its own, larger limit,
      // and a declared Content-Length past it is refused before any body is read
      // (a client that sent Expect: 100-continue then sends nothing).
      parser.body_limit(static_cast<uint64_t>(std::max(options.max_body_bytes, options.max_multipart_bytes)));
      boost::system::error_code ec;
      http::read_header(socket, buffer, parser, ec);
      const bool multipart =
          beast::iequals(parser.get()[http::field::content_type].substr(0, 10), "multipart/");
      const int64_t limit = multipart ? options.max_multipart_bytes : options.max_body_bytes;
      bool too_large = ec == http::error::body_limit ||
                       (!ec && parser.content_length() && *parser.content_length() > static_cast<uint64_t>(limit));
      if (!ec && !too_large) {
        parser.body_limit(static_cast<uint64_t>(limit));  // counts the body bytes still to come (chunked too)
        if (beast::iequals(parser.get()[http::field::expect], "100-continue")) {
          static constexpr char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
          asio::write(socket, asio::buffer(kContinue, sizeof kContinue - 1), ec);
        }
        if (!ec) http::read(socket, buffer, parser, ec);
        too_large = ec == http::error::body_limit;
      }
      if (too_large) {
        Request req;
        Response res = Problem(req, {ApiCode::kResourceExhausted,
                                     "request body larger than " + std::to_string(limit) + " bytes"});
        res.keep_alive(false);
        http::write(socket, res, ec);
        break;
      }
      if (ec) break;
      Request req = parser.release();
      bool streamed = false;
      Response res = Handle(req, socket, peer, client_name, streamed);
      if (streamed) break;  // SSE wrote its own response and closes
      if (res.result_int() >= 400) {
        // The canonical name is the problem's "code" (the HTTP status alone is ambiguous).
        const auto problem = nlohmann::json::parse(res.body(), nullptr, false);
        core.CountError(ApiCodeFromName(problem.is_object() ? problem.value("code", "") : ""), "rest");
      }
      http::write(socket, res, ec);
      if (ec || !res.keep_alive()) break;
    }
  }

  template <typename Stream>
  Response Handle(const Request& req, Stream& socket, const std::string& peer, const std::string& client_name,
                  bool& streamed) {
    const std::string target(req.target());
    const size_t qmark = target.find('?');
    const std::string path = target.substr(0, qmark);
    const auto query = Query(qmark == std::string::npos ? "" : std::string_view(target).substr(qmark + 1));
    const std::vector<std::string> parts = Split(path);
    const http::verb method = req.method();

    if (path == "/healthz" && method == http::verb::get) {
      Response res = Json(req, http::status::ok, R"({"status":"SERVING"})");
      return res;
    }
    if (path == "/v1/openapi.json" && method == http::verb::get)
      return Json(req, http::status::ok, OpenApiDocument());
    const beast::string_view header = req[http::field::authorization];
    auto authenticated =
        AuthenticateCaller(options.tokens, std::string_view(header.data(), header.size()), client_name, peer);
    if (!authenticated.ok()) {
      Caller refused;
      refused.peer = peer;
      core.AuditRefused(refused, "rest");
      Response res = Problem(req, authenticated.error());
      res.set(http::field::www_authenticate, "Bearer realm=\"fracrecon\"");
      return res;
    }
    const Caller caller = std::move(authenticated).value();
    if (path == "/metrics" && method == http::verb::get) {
      core.UpdateStateGauges();
      Response res{http::status::ok, req.version()};
      res.set(http::field::content_type, "text/plain; version=0.0.4");
      res.keep_alive(req.keep_alive());
      res.body() = core.metrics().RenderPrometheus();
      res.prepare_payload();
      return res;
    }
    if (path == "/v1/received-series" && method == http::verb::get) {
      auto series = core.ListReceivedSeries(
          caller, query.count("complete_only") && query.at("complete_only") == "true");
      if (!series.ok()) return Problem(req, series.error());
      return Json(req, http::status::ok, ToJson(ToProto(series.value())));
    }
    // DICOMweb STOW-RS: POST /dicomweb/studies[/{study}] into the received series.
    if (parts.size() >= 2 && parts.size() <= 3 && parts[0] == "dicomweb" && parts[1] == "studies" &&
        method == http::verb::post) {
      auto answer = StoreInstancesStowRs(options.received, core.metrics(), View(req[http::field::content_type]),
                                         req.body(), parts.size() == 3 ? parts[2] : "",
                                         {.max_parts = options.max_multipart_parts});
      const std::string study = parts.size() == 3 ? "study " + parts[2] + ": " : "";
      if (!answer.ok()) {
        core.AuditReceived(caller, "stow-rs", answer.error(), study + "request refused");
        return Problem(req, answer.error());
      }
      core.AuditReceived(caller, "stow-rs",
                         answer->refused == 0 ? ApiStatus() : ApiStatus(ApiError{ApiCode::kInvalidArgument, ""}),
                         study + std::to_string(answer->stored) + " stored, " + std::to_string(answer->refused) +
                             " refused");
      return FromIngest(req, std::move(answer).value());
    }
    if (parts.size() < 2 || parts[0] != "v1" || Verb(parts[1]).first != "jobs") {
      return Problem(req, {ApiCode::kNotFound, "no resource " + path});
    }
    // /v1/jobs
    if (parts.size() == 2) {
      if (method == http::verb::post) {
        v1::CreateJobRequest body;
        if (!req.body().empty()) {
          const ApiStatus parsed = FromJson(req.body(), body);
          if (!parsed.ok()) return Problem(req, parsed.error());
        }
        auto outcome = core.CreateJob(caller, FromProto(body));
        if (!outcome.ok()) return Problem(req, outcome.error());
        Response res = Json(req, outcome->created ? http::status::created : http::status::ok,
                            ToJson(ToProto(outcome->job)));
        res.set(http::field::location, "/v1/jobs/" + outcome->job.id);
        return res;
      }
      if (method == http::verb::get) {
        ListQuery q{.states = {}, .page_size = 50, .page_token = ""};
        if (query.count("page_size")) {
          try {
            q.page_size = std::stoi(query.at("page_size"));
          } catch (const std::exception&) {
            return Problem(req, {ApiCode::kInvalidArgument, "page_size: not a number"});
          }
        }
        if (query.count("page_token")) q.page_token = query.at("page_token");
        if (query.count("state")) {
          auto state = JobStateFromName(query.at("state"));
          if (!state) return Problem(req, {ApiCode::kInvalidArgument, "state: unknown job state"});
          q.states.push_back(*state);
        }
        auto page = core.ListJobs(caller, q);
        if (!page.ok()) return Problem(req, page.error());
        v1::ListJobsResponse out;
        for (const JobRecord& job : page->jobs) *out.add_jobs() = ToProto(job);
        out.set_next_page_token(page->next_page_token);
        return Json(req, http::status::ok, ToJson(out));
      }
      return Problem(req, {ApiCode::kInvalidArgument, "method not allowed on /v1/jobs"});
    }
    const auto [job_id, verb] = Verb(parts[2]);
    if (parts.size() == 3) {
      ApiResult<JobRecord> job = MakeApiError(ApiCode::kInvalidArgument, "method not allowed");
      if (verb == "start" && method == http::verb::post) {
        job = core.StartJob(caller, job_id);
      } else if (verb == "cancel" && method == http::verb::post) {
        job = core.CancelJob(caller, job_id);
      } else if (verb.empty() && method == http::verb::get) {
        job = core.GetJob(caller, job_id);
      } else if (verb.empty() && method == http::verb::delete_) {
        const ApiStatus deleted = core.DeleteJob(caller, job_id);
        if (!deleted.ok()) return Problem(req, deleted.error());
        Response res{http::status::no_content, req.version()};
        res.keep_alive(req.keep_alive());
        res.prepare_payload();
        return res;
      } else if (!verb.empty()) {
        job = MakeApiError(ApiCode::kNotFound, "no method :" + verb);
      }
      if (!job.ok()) return Problem(req, job.error());
      return Json(req, http::status::ok, ToJson(ToProto(job.value())));
    }
    const std::string& resource = parts[3];
    if (resource == "events" && parts.size() == 4 && method == http::verb::get) {
      return Events(req, socket, caller, job_id, streamed);
    }
    if (resource == "result" && parts.size() == 4 && method == http::verb::get) {
      int revision = 0;
      if (query.count("revision")) {
        try {
          revision = std::stoi(query.at("revision"));
        } catch (const std::exception&) {
          return Problem(req, {ApiCode::kInvalidArgument, "revision: not a number"});
        }
      }
      auto result = core.GetResult(caller, job_id, revision);
      if (!result.ok()) return Problem(req, result.error());
      return Json(req, http::status::ok, ToJson(ToProto(result.value())));
    }
    // POST /v1/jobs/{id}/fragments/{fragment_id}:adjust, body AdjustFragmentRequest
    // (transform, fix_pose); the ids come from the path.
    if (resource == "fragments" && parts.size() == 5 && method == http::verb::post) {
      const auto [fragment_id, fragment_verb] = Verb(parts[4]);
      if (fragment_verb != "adjust") return Problem(req, {ApiCode::kNotFound, "no method :" + fragment_verb});
      v1::AdjustFragmentRequest body;
      if (!req.body().empty()) {
        const ApiStatus parsed = FromJson(req.body(), body);
        if (!parsed.ok()) return Problem(req, parsed.error());
      }
      body.set_job_id(job_id);
      body.set_fragment_id(fragment_id);
      auto result = core.AdjustFragment(caller, FromProto(body));
      if (!result.ok()) return Problem(req, result.error());
      return Json(req, http::status::ok, ToJson(ToProto(result.value())));
    }
    if (resource == "artifacts" && parts.size() >= 5 && method == http::verb::get) {
      std::string rel;
      for (size_t i = 4; i < parts.size(); ++i) rel += (i > 4 ? "/" : "") + parts[i];
      auto reader = core.OpenArtifact(caller, job_id, rel);
      if (!reader.ok()) return Problem(req, reader.error());
      auto data = (*reader)->Read(0, (*reader)->size());
      if (!data.ok()) return Problem(req, data.error());
      Response res{http::status::ok, req.version()};
      res.set(http::field::content_type, "application/octet-stream");
      res.keep_alive(req.keep_alive());
      res.body() = std::move(data).value();
      res.prepare_payload();
      return res;
    }
    if (resource == "series" && parts.size() >= 5) {
      const auto [role_name, series_verb] = Verb(parts[4]);
      auto role = Role(role_name);
      if (!role.ok()) return Problem(req, role.error());
      if (parts.size() == 5 && series_verb == "commit" && method == http::verb::post) {
        auto series = core.CommitSeries(caller, job_id, role.value());
        if (!series.ok()) return Problem(req, series.error());
        return Json(req, http::status::ok, ToJson(ToProto(series.value())));
      }
      if (parts.size() == 6 && parts[5] == "files" && method == http::verb::post) {
        // multipart/form-data: several files in one request (rest_ingest.h).
        auto answer = UploadMultipartFiles(core, caller, job_id, role.value(),
                                           View(req[http::field::content_type]), req.body(),
                                           {.max_parts = options.max_multipart_parts});
        if (!answer.ok()) return Problem(req, answer.error());
        return FromIngest(req, std::move(answer).value());
      }
      if (parts.size() == 7 && parts[5] == "files") {
        const std::string& name = parts[6];
        if (method == http::verb::get) {
          auto state = core.QueryUpload(caller, job_id, role.value(), name);
          if (!state.ok()) return Problem(req, state.error());
          v1::QueryUploadResponse out;
          out.set_committed_size(state->size);
          out.set_complete(state->complete);
          out.set_sha256(state->sha256);
          return Json(req, http::status::ok, ToJson(out));
        }
        if (method == http::verb::put) {
          // The whole file in the body; its SHA-256 in the query or a header.
          std::string sha = query.count("sha256") ? query.at("sha256") : std::string(req["X-Content-SHA256"]);
          int64_t offset = 0;
          if (query.count("offset")) {
            try {
              offset = std::stoll(query.at("offset"));
            } catch (const std::exception&) {
              return Problem(req, {ApiCode::kInvalidArgument, "offset: not a number"});
            }
          }
          auto session = core.BeginUpload(caller);
          const ApiStatus status = session->Write({.job_id = job_id, .role = role.value(), .file_name = name,
                                                   .offset = offset, .data = req.body(), .finish_file = true,
                                                   .sha256 = sha});
          if (!status.ok()) return Problem(req, status.error());
          v1::UploadedFile out;
          out.set_role(ToProto(role.value()));
          out.set_file_name(name);
          out.set_size(session->completed().front().size);
          out.set_sha256(session->completed().front().sha256);
          return Json(req, http::status::created, ToJson(out));
        }
      }
    }
    return Problem(req, {ApiCode::kNotFound, "no resource " + path});
  }

  // Whether the client has closed its side. An event stream learns of a
  // vanished client only when a write fails, which the 15 s keep-alive makes
  // late: until then the thread and a connection slot stay taken. A FIN ends
  // the stream, as in Go's net/http (an EventSource never half-closes).
  static bool PeerHungUp(int fd) {
    pollfd entry{.fd = fd, .events = POLLRDHUP, .revents = 0};
    return ::poll(&entry, 1, 0) > 0 && (entry.revents & (POLLRDHUP | POLLHUP | POLLERR)) != 0;
  }

  // Server-sent events: one "data:" line per JobEvent (JSON mapping), until the
  // job ends, the client goes away or the server stops.
  template <typename Stream>
  Response Events(const Request& req, Stream& socket, const Caller& caller, const std::string& job_id,
                  bool& streamed) {
    auto snapshot = core.WatchSnapshot(caller, job_id);
    if (!snapshot.ok()) return Problem(req, snapshot.error());
    streamed = true;
    boost::system::error_code ec;
    static constexpr char kHeader[] =
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n";
    asio::write(socket, asio::buffer(kHeader, sizeof kHeader - 1), ec);
    auto send = [&](const JobEvent& event) {
      const std::string line = "id: " + std::to_string(event.sequence) + "\nevent: job\ndata: " +
                               ToJson(ToProto(event)) + "\n\n";
      asio::write(socket, asio::buffer(line), ec);
      return !ec;
    };
    if (!send(snapshot.value()) || IsTerminal(snapshot->state)) return {};
    int64_t after = snapshot->sequence;
    auto last_write = std::chrono::steady_clock::now();
    const int fd = socket.lowest_layer().native_handle();
    while (!stopping && !PeerHungUp(fd)) {
      const EventBatch batch = core.WaitEvents(job_id, after, std::chrono::milliseconds(250));
      for (const JobEvent& event : batch.events) {
        if (!send(event)) return {};
        after = event.sequence;
        last_write = std::chrono::steady_clock::now();
      }
      if (batch.ended) break;
      if (std::chrono::steady_clock::now() - last_write > std::chrono::seconds(15)) {
        asio::write(socket, asio::buffer(std::string(": keep-alive\n\n")), ec);  // comment line
        if (ec) break;
        last_write = std::chrono::steady_clock::now();
      }
    }
    return {};
  }
};

ApiResult<std::unique_ptr<RestServer>> RestServer::Start(ReconstructionService& core,
                                                         const RestServerOptions& options) {
  std::unique_ptr<RestServer> server(new RestServer());
  server->impl_ = std::make_unique<Impl>(core, options);
  Impl& impl = *server->impl_;
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(options.address, ec);
  if (ec) return MakeApiError(ApiCode::kInvalidArgument, "REST: bad address " + options.address);
  const tcp::endpoint endpoint(address, static_cast<unsigned short>(options.port));
  impl.acceptor.open(endpoint.protocol(), ec);
  if (!ec) impl.acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) impl.acceptor.bind(endpoint, ec);
  if (!ec) impl.acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) {
    return MakeApiError(ApiCode::kUnavailable,
                        "REST: cannot listen on " + options.address + ":" + std::to_string(options.port) + ": " +
                            ec.message());
  }
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    return MakeApiError(ApiCode::kInvalidArgument, "REST TLS: give both a certificate and a key file");
  }
  if (!options.tls_client_ca_file.empty() && options.tls_cert_file.empty()) {
    return MakeApiError(ApiCode::kInvalidArgument, "REST mTLS: a client CA needs the server's own certificate and key");
  }
  if (!options.tls_cert_file.empty()) {
    impl.tls = std::make_unique<asio::ssl::context>(asio::ssl::context::tls_server);
    impl.tls->set_options(asio::ssl::context::default_workarounds | asio::ssl::context::no_sslv2 |
                              asio::ssl::context::no_sslv3 | asio::ssl::context::no_tlsv1 |
                              asio::ssl::context::no_tlsv1_1 | asio::ssl::context::single_dh_use,
                          ec);
    if (!ec) impl.tls->use_certificate_chain_file(options.tls_cert_file, ec);
    if (!ec) impl.tls->use_private_key_file(options.tls_key_file, asio::ssl::context::pem, ec);
    if (!ec && !options.tls_client_ca_file.empty()) {
      // mTLS as an alternative to tokens: a certificate is asked for, not
      // required; one that does not verify against the CA ends the handshake.
      impl.tls->load_verify_file(options.tls_client_ca_file, ec);
      if (!ec) impl.tls->set_verify_mode(asio::ssl::verify_peer, ec);
    }
    if (ec) {
      const std::string ca = options.tls_client_ca_file.empty() ? "" : " / " + options.tls_client_ca_file;
      return MakeApiError(ApiCode::kFailedPrecondition, "REST TLS: cannot load " + options.tls_cert_file + " / " +
                                                            options.tls_key_file + ca + ": " + ec.message());
    }
  }
  server->port_ = impl.acceptor.local_endpoint().port();
  impl.accept_thread = std::thread([&impl] { impl.AcceptLoop(); });
  return server;
}

RestServer::~RestServer() { Stop(); }

int RestServer::open_connections() const {
  std::lock_guard lock(impl_->mutex);
  const auto open = static_cast<int64_t>(impl_->connections.size()) - static_cast<int64_t>(impl_->finished.size());
  return static_cast<int>(std::max<int64_t>(open, 0));  // after Stop, connections is empty
}

void RestServer::Stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  boost::system::error_code ec;
  impl_->acceptor.cancel(ec);
  ::shutdown(impl_->acceptor.native_handle(), SHUT_RDWR);
  impl_->acceptor.close(ec);
  if (impl_->accept_thread.joinable()) impl_->accept_thread.join();
  std::map<int, std::thread> connections;
  {
    std::lock_guard lock(impl_->mutex);
    for (auto& [fd, thread] : impl_->connections) ::shutdown(fd, SHUT_RDWR);
    connections.swap(impl_->connections);
  }
  for (auto& [fd, thread] : connections) thread.join();
}

}  // namespace fracrecon::server
