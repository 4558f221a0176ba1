// Who is calling: the principal an adapter authenticated (a token's name), or
// "anonymous" when authentication is switched off (main allows that only on
// loopback). Jobs are owned by the caller that created them.
#pragma once

#include <string>

namespace fracrecon::server {

struct Caller {
  std::string name = "anonymous";
  bool admin = false;     // sees and manages every owner's jobs
  std::string peer = {};  // transport address, for the audit log only ("ipv4:127.0.0.1:5123")
};

// May `caller` see a job owned by `owner`?
inline bool MayAccess(const Caller& caller, const std::string& owner) {
  return caller.admin || caller.name == owner;
}

}  // namespace fracrecon::server
