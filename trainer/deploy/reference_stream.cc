#include "trainer/deploy/reference_stream.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

// A TWIST2 time stamp (ms, an integer or a number); NaN when it is not one.
double StampMs(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0' && std::isfinite(v) ? v : NAN;
}

}  // namespace

ReferenceFrame DefaultFrame(const RobotConfig& rc, double robot_yaw) {
  ReferenceFrame f;
  f.root_height = rc.root_height;
  f.rpy[2] = robot_yaw;
  f.q = rc.default_pose;
  return f;
}

ReferenceStream::ReferenceStream(RedisLink* redis, const MimicCodec& codec, const RobotConfig& robot,
                                 StreamSettings settings)
    : redis_(redis), codec_(codec), robot_(robot), s_(std::move(settings)) {
  keys_ = {s_.key};
  if (s_.twist2)
    for (const char* k : {"t_action", "action_hand_left_", "action_hand_right_", "action_neck_"})
      keys_.push_back(std::string(k) + (std::string(k) == "t_action" ? "" : s_.robot_suffix));
}

const char* ReferenceStream::Next(double now_s, double robot_yaw, ReferenceFrame* ref, Warnings* warn) {
  const std::vector<std::optional<std::string>> values = redis_->Get(keys_);
  if (!values[0] && !redis_->error().empty()) warn->Warn("redis", redis_->address() + ": " + redis_->error());
  if (s_.twist2) ReadExtras(values, warn);
  const std::string stamp = s_.twist2 && values[1] ? *values[1] : "";
  if (!values[0]) absent_ = true;
  if (values[0]) {
    // A value is new when it changed, or when it comes back after the key was gone (or the server lost).
    if (*values[0] != last_raw_ || stamp != last_stamp_ || absent_) {
      absent_ = false;
      last_raw_ok_ = Accept(*values[0], stamp, now_s, robot_yaw, warn);
      last_raw_ = *values[0];
      last_stamp_ = stamp;
    } else if (last_raw_ok_ && have_ref_ && stamp.empty()) {
      // The same value again: a held pose, for as long as the unchanged timeout allows.
      if (s_.unchanged_timeout_s <= 0 || now_s - last_change_s_ <= s_.unchanged_timeout_s) {
        // Still the current reference: the next frame's jump is measured from now, not from when it was sent.
        last_live_s_ = last_accept_s_ = now_s;
      } else {
        warn->Warn("stream stopped", "the reference has not changed for " + std::to_string(now_s - last_change_s_) +
                                         " s (--unchanged-timeout): bringing the robot to the default pose");
        have_ref_ = false;
        realign_ = true;
      }
    }
  }
  if (have_ref_ && now_s - last_live_s_ > s_.hold_s) {
    warn->Warn("stream stopped", "no new frame for " + std::to_string(now_s - last_live_s_) +
                                     " s: bringing the robot to the default pose until the stream resumes");
    have_ref_ = false;
    realign_ = true;
  }
  if (have_ref_) {
    *ref = last_good_;
    if (now_s - last_change_s_ > 1.5 * robot_.control_dt()) {
      ++hold_steps_;
      return "holding";
    }
    return "tracking";
  }
  *ref = DefaultFrame(robot_, robot_yaw);
  ++default_steps_;
  return "default_pose";
}

bool ReferenceStream::Accept(const std::string& body, const std::string& stamp, double now_s, double robot_yaw,
                             Warnings* warn) {
  const std::string source = "redis key " + s_.key;
  ReferenceFrame in;
  try {
    const MimicForm form = codec_.ToFrame(ParseMimicJson(body, source), s_.twist2, source, &in);
    const double dt = robot_.control_dt();
    double yaw = 0;
    if (form == MimicForm::kTwist2) {
      // No yaw on the wire: integrate the yaw rate (ZYX: d yaw/dt = cos(roll)/cos(pitch) x the root z rate,
      // the root's x and y rates unknown) over the time since the last accepted frame.
      double step_s = now_s - last_accept_s_;
      const double ms = StampMs(stamp), last_ms = last_stamp_ms_;
      if (std::isfinite(ms) && std::isfinite(last_ms) && ms > last_ms && ms - last_ms < 1000) step_s = (ms - last_ms) / 1e3;
      step_s = std::clamp(step_s, 0.0, 0.1);
      yaw = realign_ ? robot_yaw
                     : WrapAngle(yaw_ + std::cos(in.rpy[0]) / std::max(std::cos(in.rpy[1]), 0.1) * in.yaw_rate_b * step_s);
      in.rpy[2] = yaw;
    } else {
      if (realign_) yaw_offset_ = s_.align_yaw ? robot_yaw - in.rpy[2] : 0.0;
      in.rpy[2] += yaw_offset_;
    }
    const std::string why =
        CheckReference(in, have_ref_ ? &last_good_ : nullptr, std::max(now_s - last_accept_s_, dt), s_.limits);
    if (!why.empty()) {
      ++refused_;
      warn->Warn("refused reference", source + ": " + why + " (keeping the last good frame)");
      return false;
    }
    yaw_ = yaw;
    last_stamp_ms_ = StampMs(stamp);
  } catch (const Error& e) {
    warn->Warn("bad reference", std::string(e.what()) + " (keeping the last good frame)");
    return false;
  }
  ++frames_;
  realign_ = false;
  last_good_ = in;
  have_ref_ = true;
  last_live_s_ = last_change_s_ = last_accept_s_ = now_s;
  return true;
}

void ReferenceStream::ReadExtras(const std::vector<std::optional<std::string>>& values, Warnings* warn) {
  static const size_t kSizes[3] = {7, 7, 2};  // TWIST2's hands (7 each) and neck (yaw, pitch)
  for (int i = 0; i < 3; ++i) {
    const std::optional<std::string>& v = values[2 + i];
    if (!v) continue;
    try {
      std::vector<double> x = ParseMimicJson(*v, "redis key " + keys_[2 + i]);
      if (x.size() != kSizes[i])
        throw Error("redis key " + keys_[2 + i] + ": " + std::to_string(x.size()) + " values, expected " +
                    std::to_string(kSizes[i]));
      hand_[i] = std::move(x);
    } catch (const Error& e) {
      warn->Warn("bad hand or neck command", e.what());
    }
  }
}

}  // namespace mimicpool
