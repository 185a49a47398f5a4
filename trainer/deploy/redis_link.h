// A Redis connection for the control loop (hiredis): short timeouts, and failures reported as text instead
// of thrown, so that a lost server costs a warning and a reconnection attempt, never the robot's control.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

struct redisContext;

namespace mimicpool {

class RedisLink {
 public:
  // "HOST:PORT" (port 6379 when omitted). Connects at once; an unreachable server is an Error naming it.
  explicit RedisLink(const std::string& address, double timeout_s = 0.05);
  ~RedisLink();
  RedisLink(const RedisLink&) = delete;
  RedisLink& operator=(const RedisLink&) = delete;

  // GET: the value, nullopt when the key is absent or the call failed (then `error()` says why).
  std::optional<std::string> Get(const std::string& key);
  // MSET of all pairs in one round trip; false on failure (see `error()`).
  bool Set(const std::vector<std::pair<std::string, std::string>>& pairs);
  const std::string& error() const { return error_; }
  const std::string& address() const { return address_; }

 private:
  bool Connected();  // reconnects (at most once a second) after a failure
  std::string host_, address_, error_;
  int port_ = 6379;
  double timeout_s_;
  redisContext* ctx_ = nullptr;
  double last_attempt_s_ = -1e9;
};

}  // namespace mimicpool
