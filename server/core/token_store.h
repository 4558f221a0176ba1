// Bearer tokens: issued once, stored only as their SHA-256 (a token is 32
// random bytes, so an unsalted fast hash is enough: there is nothing to
// brute-force), in one SQLite file beside the job store (tokens.db).
// `fracrecond token create|list|revoke` is the admin path; adapters call
// Authenticate with the Authorization header they received.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "server/core/api_error.h"
#include "server/core/caller.h"

struct sqlite3;

namespace fracrecon::server {

struct TokenInfo {
  std::string name = {};
  bool admin = false;
  int64_t create_ms = 0;
  int64_t revoked_ms = 0;  // 0 = valid
};

struct IssuedToken {
  TokenInfo info = {};
  std::string token = {};  // shown once; never stored
};

class TokenStore {
 public:
  static ApiResult<std::unique_ptr<TokenStore>> Open(const std::filesystem::path& file);
  ~TokenStore();
  TokenStore(const TokenStore&) = delete;
  TokenStore& operator=(const TokenStore&) = delete;

  // A new token for `name` ([A-Za-z0-9._-], 1..64 characters); kAlreadyExists
  // when the name holds a token that is not revoked.
  ApiResult<IssuedToken> Create(const std::string& name, bool admin);
  ApiStatus Revoke(const std::string& name);
  ApiResult<std::vector<TokenInfo>> List();

  // `authorization` is the header value: "Bearer <token>". kUnauthenticated when
  // it is missing, malformed, unknown or revoked (one message for all: a caller
  // learns nothing about which).
  ApiResult<Caller> Authenticate(std::string_view authorization);

 private:
  explicit TokenStore(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  std::mutex mutex_;
};

// The caller of one request, from what the adapter's transport gave: the
// Authorization header when there is one (a bearer token, which must be
// valid), else the subject CN of a client certificate the TLS layer verified
// against --tls-client-ca (mTLS; never an admin: use an admin token for that),
// else kUnauthenticated. `tokens` null = authentication off: "anonymous".
ApiResult<Caller> AuthenticateCaller(TokenStore* tokens, std::string_view authorization,
                                     std::string_view certificate_cn, const std::string& peer);

// "frt_" + 43 base64url characters of 32 bytes from OpenSSL's RAND_bytes.
std::string NewToken();

}  // namespace fracrecon::server
