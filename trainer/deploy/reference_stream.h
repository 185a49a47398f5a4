// The live reference of `serve`: each control step, the newest frame of a teleoperation stream in Redis
// (TWIST's or TWIST2's keys, trainer/deploy/twist_mimic.h), checked (trainer/deploy/reference_guard.h) and
// turned into the policy's reference frame, with what to do when the stream stops or sends bad values:
// - A value that has not changed is a held pose (TWIST's publishers hold a pose by resending it), unless
//   `unchanged_timeout_s` > 0 says how long an unchanged value may stand before it counts as a stopped stream.
//   With TWIST2's `t_action` (ms), a frame is new when its time stamp moves.
// - No acceptable frame for `hold_s` (key missing, bad or refused values, server lost): the default standing
//   pose, until the stream sends again (its heading then measured anew).
#pragma once

#include <string>
#include <vector>

#include "envs/robot/robot_config.h"
#include "trainer/deploy/redis_link.h"
#include "trainer/deploy/reference_guard.h"
#include "trainer/deploy/serve_warnings.h"
#include "trainer/deploy/twist_mimic.h"

namespace mimicpool {

struct StreamSettings {
  bool twist2 = false;  // TWIST2's keys (body, t_action, hands, neck) instead of TWIST's one key
  std::string key;      // the body key
  std::string robot_suffix = "unitree_g1_with_hands";  // TWIST2's keys end in it
  double hold_s = 0.5;               // s without an acceptable frame before the default pose
  double unchanged_timeout_s = 0;    // s an unchanged value may stand (0: held for as long as it stands)
  bool align_yaw = true;             // the stream's heading is measured from its first frame's
  ReferenceLimits limits;
};

class ReferenceStream {
 public:
  ReferenceStream(RedisLink* redis, const MimicCodec& codec, const RobotConfig& robot, StreamSettings settings);
  // One control step at `now_s` (a monotonic clock, s) with the robot's yaw: fills `ref` with the frame to
  // track (the newest good one, or the default pose) and returns the status: "tracking", "holding" or
  // "default_pose".
  const char* Next(double now_s, double robot_yaw, ReferenceFrame* ref, Warnings* warn);
  // After a physics reset: the reference is dropped, and the value in Redis, changed or not, is read as a new
  // first frame (its heading measured anew against the robot's).
  void Realign() {
    realign_ = true;
    have_ref_ = false;
    last_raw_.clear();
    last_stamp_.clear();
  }
  // TWIST2's hand (7 + 7) and neck (2) commands as last received (empty: none yet).
  const std::vector<double>& hand_left() const { return hand_[0]; }
  const std::vector<double>& hand_right() const { return hand_[1]; }
  const std::vector<double>& neck() const { return hand_[2]; }
  long frames_received() const { return frames_; }
  long hold_steps() const { return hold_steps_; }
  long default_steps() const { return default_steps_; }
  long refused_frames() const { return refused_; }

 private:
  bool Accept(const std::string& body, const std::string& stamp, double now_s, double robot_yaw, Warnings* warn);
  void ReadExtras(const std::vector<std::optional<std::string>>& values, Warnings* warn);

  RedisLink* redis_;
  const MimicCodec& codec_;
  const RobotConfig& robot_;
  StreamSettings s_;
  std::vector<std::string> keys_;  // body [, t_action, hand left, hand right, neck]
  std::string last_raw_, last_stamp_;
  bool last_raw_ok_ = false, have_ref_ = false, realign_ = true;
  bool absent_ = false;  // the key was missing (or the server lost) since the last value read
  ReferenceFrame last_good_;
  double yaw_offset_ = 0, yaw_ = 0;  // rad: TWIST: stream -> robot heading; TWIST2: the integrated yaw
  double last_live_s_ = 0, last_change_s_ = 0, last_accept_s_ = 0, last_stamp_ms_ = 0;
  std::vector<double> hand_[3];
  long frames_ = 0, hold_steps_ = 0, default_steps_ = 0, refused_ = 0;
};

// The standing reference the robot falls back to: default pose at the nominal height, level, facing where
// it faces, at rest.
ReferenceFrame DefaultFrame(const RobotConfig& rc, double robot_yaw);

}  // namespace mimicpool
