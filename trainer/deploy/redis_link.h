// A Redis connection for the control loop (hiredis): short timeouts, and failures reported as text instead
// of thrown, so that a lost server costs a warning and a reconnection attempt, never the robot's control.
// A server with a password (`requirepass`, or ACL users) is logged into on every (re)connection; the
// credentials come from the environment or a file, never from the command line, so they stay out of `ps`.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

struct redisContext;
struct redisReply;

namespace mimicpool {

struct RedisAuth {
  std::string user;      // empty: the default user (AUTH password)
  std::string password;  // empty: no AUTH
  std::string source;    // where it was read (for messages)
};

// The credentials: from `auth_file` when given (its first line: "PASSWORD" or "USER PASSWORD"; an Error
// names the file when it cannot be read or is empty), else from MIMICPOOL_REDIS_PASSWORD (and
// MIMICPOOL_REDIS_USER), else from REDISCLI_AUTH (redis-cli's own variable), else none.
RedisAuth ReadRedisAuth(const std::string& auth_file);

class RedisLink {
 public:
  // "HOST:PORT" (port 6379 when omitted). Connects and logs in at once: an unreachable server, refused
  // credentials, or a server that asks for a password none was given for is an Error naming the server.
  explicit RedisLink(const std::string& address, const RedisAuth& auth = {}, double timeout_s = 0.05);
  ~RedisLink();
  RedisLink(const RedisLink&) = delete;
  RedisLink& operator=(const RedisLink&) = delete;

  // GET; nullopt when the key is missing, holds no string, or the server cannot be reached (then `error()` says
  // why; it is empty for a missing key).
  std::optional<std::string> Get(const std::string& key);
  // MGET in one round trip: per key its string, or nullopt (missing, or every one on a failure: see `error()`).
  std::vector<std::optional<std::string>> Get(const std::vector<std::string>& keys);
  // MSET of all pairs in one round trip; false on failure (see `error()`).
  bool Set(const std::vector<std::pair<std::string, std::string>>& pairs);
  const std::string& error() const { return error_; }
  const std::string& address() const { return address_; }

 private:
  bool Connected();  // reconnects (at most once a second) after a failure
  bool LogIn();      // AUTH (or a PING that shows none is needed); false with `error_` set
  redisReply* Command(const std::vector<std::string>& args);  // null with `error_` set on a lost connection
  std::string host_, address_, error_;
  int port_ = 6379;
  RedisAuth auth_;
  double timeout_s_;
  redisContext* ctx_ = nullptr;
  double last_attempt_s_ = -1e9;
};

}  // namespace mimicpool
