// `mimicpool serve`: TWIST's low-level server in C++ on MuJoCo. Each control step it takes the newest
// teleoperation reference (Redis key `action_mimic_g1`, trainer/deploy/twist_mimic.h, or a clip of a motion
// file), runs the exported student through the deployment runtime, steps the robot in MuJoCo (in real time
// or as fast as possible) and publishes the robot's state and joint targets back to Redis. A stream that
// stops or sends bad values costs a warning and a safe behaviour: the last good reference is kept for
// `hold_s`, then the robot is brought to the default standing pose. `mimicpool stream` is the other side: a
// clip published in TWIST's format, as TWIST's high-level motion server does.
#pragma once

#include <string>

namespace mimicpool {

struct ServeOptions {
  std::string policy;        // exported policy.pt (a student: the runtime feeds proprioception + reference)
  std::string robot_config;  // run on this robot instead of the trained one (sim2sim)
  std::string redis;         // HOST:PORT; empty: read --motions/--clip instead
  std::string key_in = "action_mimic_g1";
  std::string key_prefix = "mimicpool_g1";  // publishes state_<p>, targets_<p>, status_<p>
  std::string motions, clip;                // file mode (also what the tracking error is scored against)
  bool realtime = true;
  double duration_s = 0;  // 0: until Ctrl-C (Redis) or the clip's end (file)
  double hold_s = 0.5;    // s without a new frame before the default pose takes over
  bool align_yaw = true;  // the stream's heading is measured from its first frame's
  std::string trace;      // per-step CSV (optional)
  std::string summary;    // summary JSON (optional)
};
int Serve(const ServeOptions& options);

struct StreamOptions {
  std::string motions, clip, redis;
  std::string key = "action_mimic_g1";
  bool all_joints = false;  // 8 + J values instead of TWIST's 33
  bool loop = false;
  double start_delay_s = 0;    // publish nothing for this long first
  int velocity_smoothing = 3;  // frames of moving average on derived velocities (as the task configs)
};
int Stream(const StreamOptions& options);

}  // namespace mimicpool
