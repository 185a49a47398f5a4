#include "trainer/deploy/redis_link.h"

#include <hiredis/hiredis.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

double NowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

timeval Timeval(double s) {
  timeval tv;
  tv.tv_sec = static_cast<long>(s);
  tv.tv_usec = static_cast<long>((s - std::floor(s)) * 1e6);
  return tv;
}

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

}  // namespace

RedisAuth ReadRedisAuth(const std::string& auth_file) {
  RedisAuth a;
  if (!auth_file.empty()) {
    std::ifstream in(auth_file);
    std::string line;
    if (!in || !std::getline(in, line))
      throw Error(auth_file + ": cannot read the Redis credentials (expected a line 'PASSWORD' or 'USER PASSWORD')");
    std::istringstream words(line);
    std::string first, second, extra;
    words >> first >> second >> extra;
    if (first.empty() || !extra.empty())
      throw Error(auth_file + ": line 1: expected 'PASSWORD' or 'USER PASSWORD'");
    if (second.empty()) {
      a.password = first;
    } else {
      a.user = first;
      a.password = second;
    }
    a.source = auth_file;
    return a;
  }
  if (!Env("MIMICPOOL_REDIS_PASSWORD").empty()) {
    a.password = Env("MIMICPOOL_REDIS_PASSWORD");
    a.user = Env("MIMICPOOL_REDIS_USER");
    a.source = "MIMICPOOL_REDIS_PASSWORD";
  } else if (!Env("REDISCLI_AUTH").empty()) {
    a.password = Env("REDISCLI_AUTH");
    a.source = "REDISCLI_AUTH";
  }
  return a;
}

RedisLink::RedisLink(const std::string& address, const RedisAuth& auth, double timeout_s)
    : address_(address), auth_(auth), timeout_s_(timeout_s) {
  const size_t colon = address.rfind(':');
  host_ = address.substr(0, colon);
  if (colon != std::string::npos) {
    const std::string port = address.substr(colon + 1);
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (port.empty() || *end != '\0' || p < 1 || p > 65535)
      throw Error("--redis " + address + ": expected HOST:PORT with a port in 1..65535");
    port_ = static_cast<int>(p);
  }
  if (host_.empty()) throw Error("--redis " + address + ": expected HOST:PORT");
  if (!Connected()) {
    if (ctx_ == nullptr && error_.rfind("auth:", 0) == 0) throw Error("--redis " + address + ": " + error_.substr(6));
    throw Error("--redis " + address + ": cannot connect (" + error_ + ")");
  }
}

RedisLink::~RedisLink() {
  if (ctx_) redisFree(ctx_);
}

bool RedisLink::Connected() {
  if (ctx_ && ctx_->err == 0) return true;
  if (ctx_) {
    redisFree(ctx_);
    ctx_ = nullptr;
  }
  const double now = NowS();
  if (now - last_attempt_s_ < 1.0) return false;
  last_attempt_s_ = now;
  ctx_ = redisConnectWithTimeout(host_.c_str(), port_, Timeval(std::max(timeout_s_, 0.2)));
  if (!ctx_ || ctx_->err) {
    error_ = ctx_ ? ctx_->errstr : "out of memory";
    if (ctx_) redisFree(ctx_);
    ctx_ = nullptr;
    return false;
  }
  redisSetTimeout(ctx_, Timeval(timeout_s_));
  if (!LogIn()) {
    redisFree(ctx_);
    ctx_ = nullptr;
    return false;
  }
  return true;
}

redisReply* RedisLink::Command(const std::vector<std::string>& args) {
  std::vector<const char*> argv;
  std::vector<size_t> lens;
  for (const std::string& a : args) {
    argv.push_back(a.c_str());
    lens.push_back(a.size());
  }
  redisReply* r =
      static_cast<redisReply*>(redisCommandArgv(ctx_, static_cast<int>(argv.size()), argv.data(), lens.data()));
  if (!r) error_ = ctx_->errstr;
  return r;
}

bool RedisLink::LogIn() {
  std::vector<std::string> args = {"PING"};
  if (!auth_.password.empty()) {
    args = {"AUTH"};
    if (!auth_.user.empty()) args.push_back(auth_.user);
    args.push_back(auth_.password);
  }
  redisReply* r = Command(args);
  if (!r) return false;
  const bool ok = r->type != REDIS_REPLY_ERROR;
  if (!ok) {
    const std::string reply(r->str, r->len);
    // "auth:" marks a refusal that retrying will not cure (the constructor reports it as such).
    if (auth_.password.empty())
      error_ = "auth: the server asks for a password (" + reply +
               "): set MIMICPOOL_REDIS_PASSWORD (and MIMICPOOL_REDIS_USER) or give --redis-auth-file FILE";
    else
      error_ = "auth: the server refused the credentials from " + auth_.source + " (" + reply + ")";
  }
  freeReplyObject(r);
  return ok;
}

std::optional<std::string> RedisLink::Get(const std::string& key) { return Get(std::vector<std::string>{key})[0]; }

std::vector<std::optional<std::string>> RedisLink::Get(const std::vector<std::string>& keys) {
  std::vector<std::optional<std::string>> out(keys.size());
  if (!Connected()) {
    if (error_.empty()) error_ = "not connected";
    return out;
  }
  std::vector<std::string> args = {"MGET"};
  args.insert(args.end(), keys.begin(), keys.end());
  redisReply* r = Command(args);
  if (!r) return out;
  error_.clear();
  if (r->type == REDIS_REPLY_ERROR) {
    error_ = std::string(r->str, r->len);
  } else if (r->type == REDIS_REPLY_ARRAY && r->elements == keys.size()) {
    for (size_t i = 0; i < keys.size(); ++i)
      if (r->element[i]->type == REDIS_REPLY_STRING) out[i] = std::string(r->element[i]->str, r->element[i]->len);
  } else {
    error_ = "MGET: unexpected reply";
  }
  freeReplyObject(r);
  return out;
}

bool RedisLink::Set(const std::vector<std::pair<std::string, std::string>>& pairs) {
  if (!Connected()) return false;
  std::vector<std::string> args = {"MSET"};
  for (const auto& [k, v] : pairs) {
    args.push_back(k);
    args.push_back(v);
  }
  redisReply* r = Command(args);
  if (!r) return false;
  const bool ok = r->type != REDIS_REPLY_ERROR;
  if (!ok) error_ = std::string(r->str, r->len);
  freeReplyObject(r);
  return ok;
}

}  // namespace mimicpool
