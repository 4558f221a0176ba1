// Who is calling: the principal an adapter authenticated (a token's name or a
// verified client certificate's CN), or
// "anonymous" when authentication is switched off (main allows that only on
// loopback). Jobs are owned by the caller that created them.
#pragma once

#include <string>
#include <string_view>

namespace fracrecon::server {

struct Caller {
  std::string name = "anonymous";
  bool admin = false;     // sees and manages every owner's jobs
  std::string peer = {};  // transport address, for the audit log only ("ipv4:127.0.0.1:5123")
};

// A principal's name: a token's name, or the subject CN of a client
// certificate (mTLS); [A-Za-z0-9._-], 1..64 characters.
inline bool IsPrincipalName(std::string_view name) {
  if (name.empty() || name.size() > 64) return false;
  for (char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

// May `caller` see a job owned by `owner`?
inline bool MayAccess(const Caller& caller, const std::string& owner) {
  return caller.admin || caller.name == owner;
}

}  // namespace fracrecon::server
