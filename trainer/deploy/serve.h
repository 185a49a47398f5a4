// `mimicpool serve`: TWIST's low-level server in C++ on MuJoCo. Each control step it takes the newest
// teleoperation reference (TWIST's Redis key `action_mimic_g1`, TWIST2's `action_body_unitree_g1_with_hands`
// with `t_action`: trainer/deploy/twist_mimic.h; or a clip of a motion file), runs the exported student
// through the deployment runtime, steps the robot in MuJoCo (in real time or as fast as possible) and
// publishes the robot's state and joint targets back to Redis in mimicpool's keys and the served stack's
// (trainer/deploy/state_publisher.h). What the stream may send and what happens when it stops:
// trainer/deploy/reference_stream.h and reference_guard.h. `mimicpool stream` is the other side: a clip
// published as TWIST's or TWIST2's high-level motion server does, one control step ahead.
#pragma once

#include <string>

#include "trainer/deploy/session_monitor.h"

namespace mimicpool {

struct ServeOptions {
  std::string policy;        // exported policy.pt (a student: the runtime feeds proprioception + reference)
  std::string robot_config;  // run on this robot instead of the trained one (sim2sim)
  std::string redis;         // HOST:PORT; empty: read --motions/--clip instead
  std::string redis_auth_file;  // credentials (trainer/deploy/redis_link.h: ReadRedisAuth)
  std::string wire = "twist";   // "twist" (TWIST's keys) or "twist2" (TWIST2's)
  std::string key_in;           // the reference key; empty: the wire's (action_mimic_g1, action_body_<robot>)
  std::string twist2_robot = "unitree_g1_with_hands";  // the suffix of TWIST2's keys
  std::string key_prefix = "mimicpool_g1";  // publishes state_<p>, targets_<p>, status_<p>
  std::string motions, clip;                // file mode (also what the tracking error is scored against)
  bool realtime = true;
  double duration_s = 0;            // 0: until Ctrl-C (Redis) or the clip's end (file)
  double hold_s = 0.5;              // s without an acceptable frame before the default pose takes over
  double unchanged_timeout_s = 0;   // s an unchanged value stands as a held pose (0: as long as it stands)
  bool align_yaw = true;            // the stream's heading is measured from its first frame's
  double joint_margin = 0.1;        // rad a reference joint may lie outside the robot's range
  double max_joint_speed = 25.0;    // rad/s a reference joint may move between frames (0: no check)
  double max_target_step = 0.5;     // rad a joint target may change per control step (0: no bound)
  FallCriterion fall;     // falls are counted (and with fall.stand_up the robot stood up again: session_monitor.h)
  std::string trace;      // per-step CSV (optional)
  std::string summary;    // summary JSON (optional)
};
int Serve(const ServeOptions& options);

struct StreamOptions {
  std::string motions, clip, redis, redis_auth_file;
  std::string key;             // empty: the form's (action_mimic_g1; action_body_<robot> for twist2)
  std::string form = "twist";  // twist, twist-no-wrist-roll, twist2 or full (twist_mimic.h)
  std::string twist2_robot = "unitree_g1_with_hands";
  bool loop = false;
  long frames = 0;             // publish at most this many frames (0: the clip, or forever with --loop)
  double start_delay_s = 0;    // publish nothing for this long first
  bool wait_start_signal = false;  // publish once motion_start_signal is "1"; stop on motion_exit_signal "1"
  int velocity_smoothing = 3;  // frames of moving average on derived velocities (as the task configs)
};
int Stream(const StreamOptions& options);

}  // namespace mimicpool
