#include "server/core/token_store.h"

#include <sqlite3.h>

#include <gtest/gtest.h>

#include "server/core/sha256.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

TEST(TokenStore, IssuedTokenAuthenticatesItsNameOnly) {
  testing::TempDir dir("tokens");
  auto store = TokenStore::Open(dir / "tokens.db");
  ASSERT_TRUE(store.ok()) << store.error().message;
  auto alice = (*store)->Create("alice", false);
  ASSERT_TRUE(alice.ok()) << alice.error().message;
  auto root = (*store)->Create("ops.root", true);
  ASSERT_TRUE(root.ok());
  EXPECT_NE(alice->token, root->token);
  EXPECT_EQ(alice->token.rfind("frt_", 0), 0u);
  EXPECT_EQ(alice->token.size(), 4u + 43u);  // 256 bits in base64url

  auto caller = (*store)->Authenticate("Bearer " + alice->token);
  ASSERT_TRUE(caller.ok());
  EXPECT_EQ(caller->name, "alice");
  EXPECT_FALSE(caller->admin);
  EXPECT_TRUE((*store)->Authenticate("bearer " + root->token)->admin);  // scheme is case-insensitive

  for (const std::string& bad : {std::string(), std::string("Bearer "), "Basic " + alice->token, alice->token,
                                 "Bearer " + alice->token + "x", "Bearer " + Sha256Hex(alice->token)}) {
    auto refused = (*store)->Authenticate(bad);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.error().code, ApiCode::kUnauthenticated);
  }
}

TEST(TokenStore, StoresOnlyTheDigestAndSurvivesReopen) {
  testing::TempDir dir("tokens");
  std::string token;
  {
    auto store = TokenStore::Open(dir / "tokens.db");
    ASSERT_TRUE(store.ok());
    token = (*store)->Create("alice", false)->token;
  }
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((dir / "tokens.db").c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "SELECT sha256 FROM tokens;", -1, &stmt, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(stmt), SQLITE_ROW);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0))), Sha256Hex(token));
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  auto reopened = TokenStore::Open(dir / "tokens.db");
  ASSERT_TRUE(reopened.ok());
  EXPECT_EQ((*reopened)->Authenticate("Bearer " + token)->name, "alice");
}

TEST(TokenStore, RevokedTokenIsRefusedAndTheNameCanBeReissued) {
  testing::TempDir dir("tokens");
  auto store = TokenStore::Open(dir / "tokens.db");
  ASSERT_TRUE(store.ok());
  const std::string first = (*store)->Create("alice", false)->token;
  EXPECT_EQ((*store)->Create("alice", false).error().code, ApiCode::kAlreadyExists);
  ASSERT_TRUE((*store)->Revoke("alice").ok());
  EXPECT_EQ((*store)->Authenticate("Bearer " + first).error().code, ApiCode::kUnauthenticated);
  EXPECT_EQ((*store)->Revoke("alice").error().code, ApiCode::kNotFound);
  auto second = (*store)->Create("alice", false);
  ASSERT_TRUE(second.ok());
  EXPECT_EQ((*store)->Authenticate("Bearer " + second->token)->name, "alice");
  auto list = (*store)->List();
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 2u);
  EXPECT_EQ(((*list)[0].revoked_ms != 0) + ((*list)[1].revoked_ms != 0), 1);
}

TEST(TokenStore, RefusesBadNames) {
  testing::TempDir dir("tokens");
  auto store = TokenStore::Open(dir / "tokens.db");
  ASSERT_TRUE(store.ok());
  for (const std::string& name :
       {std::string(), std::string("a b"), std::string("x/y"), std::string(65, 'a')}) {
    EXPECT_EQ((*store)->Create(name, false).error().code, ApiCode::kInvalidArgument) << name;
  }
}

// The adapters' one rule: a bearer token when the request has one, else a
// verified client certificate's CN, else refused; no store = anonymous.
TEST(AuthenticateCaller, TokenFirstThenCertificateNameElseRefused) {
  testing::TempDir dir("authenticate");
  auto store = std::move(TokenStore::Open(dir / "tokens.db")).value();
  const std::string alice = store->Create("alice", true)->token;
  auto by_token = AuthenticateCaller(store.get(), "Bearer " + alice, "carol", "ipv4:127.0.0.1:1");
  ASSERT_TRUE(by_token.ok());
  EXPECT_EQ(by_token->name, "alice");
  EXPECT_TRUE(by_token->admin);
  EXPECT_EQ(by_token->peer, "ipv4:127.0.0.1:1");
  // A wrong token is refused even beside a good certificate.
  EXPECT_EQ(AuthenticateCaller(store.get(), "Bearer frt_wrong", "carol", "").error().code, ApiCode::kUnauthenticated);
  auto by_certificate = AuthenticateCaller(store.get(), "", "carol", "p");
  ASSERT_TRUE(by_certificate.ok());
  EXPECT_EQ(by_certificate->name, "carol");
  EXPECT_FALSE(by_certificate->admin);  // certificates never make an admin
  EXPECT_EQ(by_certificate->peer, "p");
  for (const char* bad : {"carol smith", "a/b", "\xc3\xa9", ""}) {
    EXPECT_FALSE(AuthenticateCaller(store.get(), "", bad, "").ok()) << bad;
  }
  EXPECT_FALSE(AuthenticateCaller(store.get(), "", std::string(65, 'a'), "").ok());
  auto anonymous = AuthenticateCaller(nullptr, "", "", "p");
  ASSERT_TRUE(anonymous.ok());
  EXPECT_EQ(anonymous->name, "anonymous");
}

}  // namespace
}  // namespace fracrecon::server
