#include "server/core/token_store.h"

#include <cctype>

#include <openssl/rand.h>
#include <sqlite3.h>

#include "server/core/job.h"
#include "server/core/sha256.h"

namespace fracrecon::server {
namespace {

class Stmt {
 public:
  Stmt(sqlite3* db, const char* sql) { ok_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) == SQLITE_OK; }
  ~Stmt() { sqlite3_finalize(stmt_); }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  bool ok() const { return ok_; }
  void Bind(int i, std::string_view text) {
    sqlite3_bind_text(stmt_, i, text.data(), static_cast<int>(text.size()), SQLITE_TRANSIENT);
  }
  void Bind(int i, int64_t value) { sqlite3_bind_int64(stmt_, i, value); }
  int Step() { return sqlite3_step(stmt_); }
  std::string Text(int column) {
    const unsigned char* text = sqlite3_column_text(stmt_, column);
    return text == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(text));
  }
  int64_t Int(int column) { return sqlite3_column_int64(stmt_, column); }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  bool ok_ = false;
};

ApiError SqlError(sqlite3* db, const std::string& what) {
  return MakeApiError(ApiCode::kInternal, "token store: " + what + ": " + sqlite3_errmsg(db));
}

ApiStatus ValidateName(const std::string& name) {
  if (!IsPrincipalName(name))
    return MakeApiError(ApiCode::kInvalidArgument, "token name: 1..64 characters of [A-Za-z0-9._-]");
  return {};
}

constexpr char kSchema[] =
    "CREATE TABLE IF NOT EXISTS tokens ("
    "  name TEXT NOT NULL,"
    "  sha256 TEXT NOT NULL UNIQUE,"
    "  admin INTEGER NOT NULL DEFAULT 0,"
    "  create_ms INTEGER NOT NULL,"
    "  revoked_ms INTEGER NOT NULL DEFAULT 0);"
    "CREATE UNIQUE INDEX IF NOT EXISTS tokens_live_name ON tokens(name) WHERE revoked_ms = 0;";

}  // namespace

std::string NewToken() {
  unsigned char bytes[32];
  if (RAND_bytes(bytes, sizeof bytes) != 1) return {};  // Create refuses an empty token
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  std::string out = "frt_";
  uint32_t acc = 0;
  int bits = 0;
  for (unsigned char b : bytes) {
    acc = (acc << 8) | b;
    bits += 8;
    while (bits >= 6) {
      out.push_back(kAlphabet[(acc >> (bits - 6)) & 0x3F]);
      bits -= 6;
    }
  }
  if (bits > 0) out.push_back(kAlphabet[(acc << (6 - bits)) & 0x3F]);
  return out;
}

ApiResult<std::unique_ptr<TokenStore>> TokenStore::Open(const std::filesystem::path& file) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(file.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                      nullptr) != SQLITE_OK) {
    ApiError error = MakeApiError(ApiCode::kUnavailable, "token store: cannot open " + file.string() + ": " +
                                                             (db ? sqlite3_errmsg(db) : "out of memory"));
    sqlite3_close(db);
    return error;
  }
  std::unique_ptr<TokenStore> store(new TokenStore(db));
  sqlite3_busy_timeout(db, 5000);
  char* message = nullptr;
  const std::string sql = std::string("PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL;") + kSchema;
  if (sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &message) != SQLITE_OK) {
    const std::string text = message != nullptr ? message : "unknown error";
    sqlite3_free(message);
    return MakeApiError(ApiCode::kInternal, "token store " + file.string() + ": " + text);
  }
  return store;
}

TokenStore::~TokenStore() { sqlite3_close(db_); }

ApiResult<IssuedToken> TokenStore::Create(const std::string& name, bool admin) {
  FRACRECON_API_RETURN_IF_ERROR(ValidateName(name));
  IssuedToken issued{.info = {.name = name, .admin = admin, .create_ms = NowMs(), .revoked_ms = 0},
                     .token = NewToken()};
  if (issued.token.empty())
    return MakeApiError(ApiCode::kInternal, "token store: no random bytes from OpenSSL");
  std::lock_guard lock(mutex_);
  Stmt insert(db_, "INSERT INTO tokens(name, sha256, admin, create_ms) VALUES(?1, ?2, ?3, ?4);");
  if (!insert.ok()) return SqlError(db_, "preparing insert");
  insert.Bind(1, name);
  insert.Bind(2, Sha256Hex(issued.token));
  insert.Bind(3, int64_t{admin ? 1 : 0});
  insert.Bind(4, issued.info.create_ms);
  const int rc = insert.Step();
  if (rc == SQLITE_CONSTRAINT) {
    return MakeApiError(ApiCode::kAlreadyExists, "token " + name + " exists; revoke it first");
  }
  if (rc != SQLITE_DONE) return SqlError(db_, "inserting token " + name);
  return issued;
}

ApiStatus TokenStore::Revoke(const std::string& name) {
  std::lock_guard lock(mutex_);
  Stmt update(db_, "UPDATE tokens SET revoked_ms = ?2 WHERE name = ?1 AND revoked_ms = 0;");
  if (!update.ok()) return SqlError(db_, "preparing revoke");
  update.Bind(1, name);
  update.Bind(2, NowMs());
  if (update.Step() != SQLITE_DONE) return SqlError(db_, "revoking token " + name);
  if (sqlite3_changes(db_) == 0) return MakeApiError(ApiCode::kNotFound, "no valid token named " + name);
  return {};
}

ApiResult<std::vector<TokenInfo>> TokenStore::List() {
  std::lock_guard lock(mutex_);
  Stmt select(db_, "SELECT name, admin, create_ms, revoked_ms FROM tokens ORDER BY name, create_ms;");
  if (!select.ok()) return SqlError(db_, "preparing list");
  std::vector<TokenInfo> out;
  int rc = 0;
  while ((rc = select.Step()) == SQLITE_ROW) {
    out.push_back({.name = select.Text(0),
                   .admin = select.Int(1) != 0,
                   .create_ms = select.Int(2),
                   .revoked_ms = select.Int(3)});
  }
  if (rc != SQLITE_DONE) return SqlError(db_, "listing tokens");
  return out;
}

ApiResult<Caller> TokenStore::Authenticate(std::string_view authorization) {
  const ApiError refused = MakeApiError(ApiCode::kUnauthenticated,
                                        "a valid bearer token is required (Authorization: Bearer <token>)");
  constexpr std::string_view kScheme = "Bearer ";
  if (authorization.size() <= kScheme.size() || authorization.size() > 256) return refused;
  for (size_t i = 0; i < kScheme.size(); ++i) {  // the scheme is case-insensitive (RFC 7235)
    if (std::tolower(static_cast<unsigned char>(authorization[i])) !=
        std::tolower(static_cast<unsigned char>(kScheme[i]))) {
      return refused;
    }
  }
  const std::string_view token = authorization.substr(kScheme.size());
  // Looked up by digest: timing reveals nothing about a stored token.
  const std::string digest = Sha256Hex(token);
  std::lock_guard lock(mutex_);
  Stmt select(db_, "SELECT name, admin FROM tokens WHERE sha256 = ?1 AND revoked_ms = 0;");
  if (!select.ok()) return SqlError(db_, "preparing lookup");
  select.Bind(1, digest);
  const int rc = select.Step();
  if (rc == SQLITE_DONE) return refused;
  if (rc != SQLITE_ROW) return SqlError(db_, "looking up a token");
  return Caller{.name = select.Text(0), .admin = select.Int(1) != 0, .peer = {}};
}

ApiResult<Caller> AuthenticateCaller(TokenStore* tokens, std::string_view authorization,
                                     std::string_view certificate_cn, const std::string& peer) {
  Caller caller;
  caller.peer = peer;
  if (tokens == nullptr) return caller;  // authentication off (loopback only)
  if (!authorization.empty() || certificate_cn.empty()) {
    FRACRECON_API_ASSIGN_OR_RETURN(caller, tokens->Authenticate(authorization));
    caller.peer = peer;
    return caller;
  }
  if (!IsPrincipalName(certificate_cn)) {
    return MakeApiError(ApiCode::kUnauthenticated,
                        "the client certificate's subject CN is not a principal name ([A-Za-z0-9._-], 1..64)");
  }
  caller.name = std::string(certificate_cn);
  return caller;
}

}  // namespace fracrecon::server
