#include "trainer/deploy/serve.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/stop_signal.h"
#include "envs/robot/robot_compare.h"
#include "envs/robot/robot_sim.h"
#include "envs/tasks/h2o_metrics.h"
#include "envs/tasks/tracking/rewards.h"
#include "envs/tasks/tracking/tracking_config.h"
#include "motion_data/clip_lookup.h"
#include "motion_data/motion_library.h"
#include "trainer/deploy/policy_runtime.h"
#include "trainer/deploy/redis_link.h"
#include "trainer/deploy/twist_mimic.h"

namespace mimicpool {
namespace {

using Clock = std::chrono::steady_clock;

// Warnings to stderr: the first three of a kind, then every 100th with its count (a broken stream at 50 Hz
// must not flood the log).
class Warnings {
 public:
  void Warn(const std::string& kind, const std::string& message) {
    const long n = ++count_[kind];
    if (n <= 3 || n % 100 == 0)
      std::fprintf(stderr, "serve: warning (%s, #%ld): %s\n", kind.c_str(), n, message.c_str());
  }
  long count(const std::string& kind) const {
    const auto it = count_.find(kind);
    return it == count_.end() ? 0 : it->second;
  }

 private:
  std::map<std::string, long> count_;
};

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::shared_ptr<MotionLibrary> LoadClips(std::shared_ptr<const Robot> robot, const std::string& path,
                                         int velocity_smoothing) {
  MotionLibraryOptions mo;
  mo.kinematics.fps = 1.0 / robot->config().control_dt();
  mo.kinematics.velocity_smoothing = velocity_smoothing;
  return MotionLibrary::Load(std::move(robot), {path}, mo);
}

// The standing reference the robot falls back to: default pose at the nominal height, level, facing where
// it faces, at rest.
ReferenceFrame DefaultFrame(const RobotConfig& rc, double robot_yaw) {
  ReferenceFrame f;
  f.root_height = rc.root_height;
  f.rpy[2] = robot_yaw;
  f.q = rc.default_pose;
  return f;
}

std::string StateJson(double t, const char* status, const RobotState& s) {
  nlohmann::json j;
  j["t"] = t;
  j["status"] = status;
  j["root_pos"] = std::vector<double>(s.root_pos, s.root_pos + 3);
  j["root_quat_wxyz"] = std::vector<double>(s.root_quat, s.root_quat + 4);
  j["rpy"] = std::vector<double>(s.rpy, s.rpy + 3);
  j["q"] = s.q;
  j["qd"] = s.qd;
  return j.dump();
}

}  // namespace

int Serve(const ServeOptions& o) {
  const bool file_mode = o.redis.empty();
  if (file_mode == o.motions.empty())
    throw Error("serve: give --redis HOST:PORT (a live reference stream) or --motions D.h5 --clip NAME (a file)");
  if (file_mode && o.clip.empty()) throw Error("serve --motions: --clip NAME is required");
  if (!(o.hold_s > 0)) throw Error("serve --hold: expected > 0 s");
  if (o.duration_s < 0) throw Error("serve --duration: expected >= 0 s");
  std::unique_ptr<PolicyRuntime> rt = PolicyRuntime::Load(o.policy, 1);
  const PolicySpec& spec = rt->spec();
  if (spec.task != "tracking")
    throw Error(o.policy + ": a policy of the " + spec.task + " task; serve runs motion-tracking students");
  Config cfg = Config::FromString(spec.config_toml, o.policy + " (training config)");
  if (!o.robot_config.empty()) SwitchRobot(&cfg, o.robot_config, o.policy);
  const TrackingConfig tc = ParseTrackingConfig(cfg);
  const std::shared_ptr<const Robot> robot = Robot::Load(tc.robot);
  const RobotConfig& rc = robot->config();
  if (rc.joint_names != spec.joint_names)
    throw Error(o.policy + ": the robot's joints are not the policy's (names or order differ)");
  const double dt = rc.control_dt();
  if (std::abs(dt - spec.control_period_s) > 1e-9)
    throw Error(o.policy + ": control period " + std::to_string(spec.control_period_s) + " s, the robot's is " +
                std::to_string(dt) + " s");
  RobotSimOptions so;
  so.action_clip = spec.action_clip > 0 ? spec.action_clip : 1e9;
  so.fixed_joints = spec.fixed_joints;
  RobotSim sim(*robot, so);
  const MimicCodec codec(spec.joint_names, spec.default_pose);
  const int nj = robot->num_joints();

  std::shared_ptr<MotionLibrary> lib;
  int clip = -1;
  long steps = 0;  // 0: unbounded
  if (file_mode) {
    lib = LoadClips(robot, o.motions, tc.velocity_smoothing);
    clip = FindClipByName(*lib, o.clip, "serve --clip '" + o.clip + "'", o.motions);
    steps = lib->info(clip).num_frames - 1;
  }
  if (o.duration_s > 0) {
    const long d = std::lround(o.duration_s / dt);
    steps = steps > 0 ? std::min(steps, d) : d;
  }
  std::unique_ptr<RedisLink> redis;
  if (!file_mode) redis = std::make_unique<RedisLink>(o.redis);

  // Start: on the clip's first frame (as eval does), or standing in the default pose.
  MotionFrame mf = lib ? lib->MakeFrame() : MotionFrame{};
  if (lib) {
    lib->Query(clip, 0.0, &mf);
    sim.StartAt(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, mf.joint_vel, nullptr);
  } else {
    robot->SetDefaultState(sim.data());
    sim.FinishReset();
  }
  rt->Reset();
  RobotState s;
  sim.SizeState(&s);
  sim.ReadState(&s);
  H2oMetrics metrics;
  bool failed = false;
  if (lib) metrics.Start(s.body_w, mf.body_pos_w, static_cast<size_t>(robot->root_body() - 1));

  std::string trace = o.trace.empty() ? "" : "step,time_s,status,joint_error_rad,height_error_m,act_ms\n";
  Warnings warn;
  ReferenceFrame ref, last_good, incoming;
  std::string last_raw;
  bool have_ref = false, realign = true;
  double yaw_offset = 0;
  Clock::time_point last_fresh = Clock::now();
  std::vector<double> prev_action(nj, 0.0);
  long frames_received = 0, default_steps = 0, hold_steps = 0, resets = 0, overruns = 0;
  double joint_err_sum = 0, height_err_sum = 0, act_s_sum = 0, act_s_max = 0;
  double tracking_err_sum = 0;  // joint error over the steps that follow a live reference
  long tracking_steps = 0;
  const std::string state_key = "state_" + o.key_prefix, targets_key = "targets_" + o.key_prefix,
                    status_key = "status_" + o.key_prefix;
  std::printf("serve: %s on %s, %s, control %.0f Hz%s\n", o.policy.c_str(), rc.mjcf_path.c_str(),
              file_mode ? ("clip " + o.clip + " of " + o.motions).c_str()
                        : ("reading " + o.key_in + " from redis " + o.redis).c_str(),
              1.0 / dt, o.realtime ? ", real time" : ", as fast as possible");
  std::fflush(stdout);

  StopOnSignal stop_on_signal;
  const Clock::time_point start = Clock::now();
  Clock::time_point next_tick = start;
  long k = 0;
  for (; (steps == 0 || k < steps) && !StopOnSignal::requested(); ++k) {
    const double t = k * dt;
    const char* status = "tracking";
    if (file_mode) {
      lib->Query(clip, t + dt, &mf, kRoot | kJoints);
      ToReferenceFrame(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, &ref);
    } else {
      const std::optional<std::string> value = redis->Get(o.key_in);
      if (!value && !redis->error().empty()) warn.Warn("redis", redis->address() + ": " + redis->error());
      // A stopped publisher leaves its last value in Redis: only a changed value is a new frame.
      if (value && *value != last_raw) {
        last_raw = *value;
        try {
          codec.ToFrame(ParseMimicJson(*value, "redis key " + o.key_in), "redis key " + o.key_in, &incoming);
          ++frames_received;
          if (realign) yaw_offset = o.align_yaw ? s.rpy[2] - incoming.rpy[2] : 0.0;
          realign = false;
          incoming.rpy[2] += yaw_offset;
          last_good = incoming;
          have_ref = true;
          last_fresh = Clock::now();
        } catch (const Error& e) {
          warn.Warn("bad reference", std::string(e.what()) + " (keeping the last good frame)");
        }
      }
      const double age_s = Seconds(Clock::now() - last_fresh);
      if (have_ref && age_s > o.hold_s) {
        warn.Warn("stream stopped", "no new frame for " + std::to_string(age_s) +
                                        " s: bringing the robot to the default pose until the stream resumes");
        have_ref = false;
        realign = true;
      }
      if (have_ref) {
        ref = last_good;
        if (age_s > 1.5 * dt) {
          status = "holding";
          ++hold_steps;
        }
      } else {
        ref = DefaultFrame(rc, s.rpy[2]);
        status = "default_pose";
        ++default_steps;
      }
    }
    Proprioception p;
    std::copy(s.root_quat, s.root_quat + 4, p.root_quat);
    std::copy(s.ang_vel_b, s.ang_vel_b + 3, p.ang_vel_b);
    p.q = s.q;
    p.qd = s.qd;
    prev_action = rt->action();
    const Clock::time_point act_start = Clock::now();
    try {
      rt->Act(p, ref);
    } catch (const Error& e) {
      warn.Warn("policy input", std::string(e.what()) + " (keeping the previous action)");
    }
    const double act_s = Seconds(Clock::now() - act_start);
    act_s_sum += act_s;
    act_s_max = std::max(act_s_max, act_s);
    if (!sim.Step(rt->action(), nullptr, nullptr)) {
      ++resets;
      warn.Warn("physics", "the simulation diverged at t = " + std::to_string(t) + " s: reset to the default pose");
      robot->SetDefaultState(sim.data());
      sim.FinishReset();
      rt->Reset();
      realign = true;
    }
    sim.ReadState(&s);
    double je = 0;
    for (int j = 0; j < nj; ++j) je += std::abs(s.q[j] - ref.q[j]);
    const double he = std::abs(s.root_pos[2] - ref.root_height);
    joint_err_sum += je / nj;
    if (std::string(status) == "tracking") {
      tracking_err_sum += je / nj;
      ++tracking_steps;
    }
    height_err_sum += he;
    if (lib && !failed) {
      lib->Query(clip, t + dt, &mf, kBodies);
      failed = MeanBodyError(s.body_w, mf.body_pos_w) > tc.termination.eval_body_error;
      metrics.AddFrame(s.body_w, mf.body_pos_w, rt->action(), prev_action, spec.action_scale, failed);
    }
    if (redis && !redis->Set({{state_key, StateJson(t + dt, status, s)},
                              {targets_key, JsonArray(rt->targets().data(), rt->targets().size())},
                              {status_key, status}}))
      warn.Warn("redis", "publishing the state: " + redis->error());
    if (!trace.empty()) {
      char line[160];
      std::snprintf(line, sizeof line, "%ld,%.3f,%s,%.5f,%.5f,%.4f\n", k + 1, t + dt, status, je / nj, he, 1e3 * act_s);
      trace += line;
    }
    if (o.realtime) {
      next_tick += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
      const Clock::time_point now = Clock::now();
      if (now > next_tick + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt))) {
        ++overruns;  // more than a step late: do not try to catch up
        next_tick = now;
      } else {
        std::this_thread::sleep_until(next_tick);
      }
    }
  }
  const double wall_s = Seconds(Clock::now() - start);

  nlohmann::json sum;
  sum["policy"] = o.policy;
  sum["robot"] = o.robot_config.empty() ? "as trained" : o.robot_config;
  sum["source"] = file_mode ? o.motions + ":" + o.clip : "redis " + o.redis + " key " + o.key_in;
  sum["steps"] = k;
  sum["sim_time_s"] = k * dt;
  sum["wall_time_s"] = wall_s;
  sum["mean_joint_error_rad"] = k ? joint_err_sum / k : 0.0;
  sum["mean_root_height_error_m"] = k ? height_err_sum / k : 0.0;
  sum["tracking_steps"] = tracking_steps;
  sum["tracking_joint_error_rad"] = tracking_steps ? tracking_err_sum / tracking_steps : 0.0;
  sum["act_ms_mean"] = k ? 1e3 * act_s_sum / k : 0.0;
  sum["act_ms_max"] = 1e3 * act_s_max;
  sum["overruns"] = overruns;
  sum["physics_resets"] = resets;
  sum["policy_input_errors"] = warn.count("policy input");
  if (!file_mode) {
    sum["frames_received"] = frames_received;
    sum["bad_frames"] = warn.count("bad reference");
    sum["stream_stops"] = warn.count("stream stopped");
    sum["hold_steps"] = hold_steps;
    sum["default_pose_steps"] = default_steps;
    sum["redis_errors"] = warn.count("redis");
  } else {
    const ClipMetrics cm = SummarizeClip(metrics.sums(), dt);
    sum["success"] = cm.success;
    sum["fail_time_s"] = cm.fail_time_s;
    sum["e_g_mpjpe_mm"] = cm.e_g_mpjpe_mm;
    sum["e_mpjpe_mm"] = cm.e_mpjpe_mm;
  }
  if (!o.trace.empty()) WriteTextAtomically(o.trace, trace);
  if (!o.summary.empty()) WriteTextAtomically(o.summary, sum.dump(2) + "\n");
  std::printf(
      "serve: %ld steps (%.1f s simulated) in %.1f s; mean joint error %.4f rad, root height error %.4f m; "
      "policy %.3f ms per step (max %.3f); %ld overruns, %ld physics resets",
      k, k * dt, wall_s, sum["mean_joint_error_rad"].get<double>(), sum["mean_root_height_error_m"].get<double>(),
      sum["act_ms_mean"].get<double>(), 1e3 * act_s_max, overruns, resets);
  if (file_mode)
    std::printf("; clip %s, E_mpjpe %.1f mm", sum["success"].get<bool>() ? "tracked" : "failed",
                sum["e_mpjpe_mm"].get<double>());
  else
    std::printf("; %ld frames received, %ld bad, %ld stream stops, %ld steps in the default pose", frames_received,
                warn.count("bad reference"), warn.count("stream stopped"), default_steps);
  std::printf("\n");
  return 0;
}

int Stream(const StreamOptions& o) {
  if (o.motions.empty() || o.clip.empty() || o.redis.empty())
    throw Error("stream: --motions, --clip and --redis are required");
  const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(kDefaultRobotConfig));
  const RobotConfig& rc = robot->config();
  const std::shared_ptr<MotionLibrary> lib = LoadClips(robot, o.motions, o.velocity_smoothing);
  const int clip = FindClipByName(*lib, o.clip, "stream --clip '" + o.clip + "'", o.motions);
  const MimicCodec codec(rc.joint_names, rc.default_pose);
  RedisLink redis(o.redis);
  const double dt = rc.control_dt();
  const long frames = lib->info(clip).num_frames;
  MotionFrame mf = lib->MakeFrame();
  ReferenceFrame f;
  StopOnSignal stop_on_signal;
  std::this_thread::sleep_for(std::chrono::duration<double>(o.start_delay_s));
  Clock::time_point next_tick = Clock::now();
  long sent = 0;
  for (long k = 0; !StopOnSignal::requested() && (o.loop || k < frames); ++k) {
    lib->Query(clip, (k % frames) * dt, &mf, kRoot | kJoints);
    ToReferenceFrame(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, &f);
    const std::vector<double> v = codec.FromFrame(f, o.all_joints);
    if (redis.Set({{o.key, JsonArray(v.data(), v.size())}}))
      ++sent;
    else
      std::fprintf(stderr, "stream: warning: %s\n", redis.error().c_str());
    next_tick += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(dt));
    std::this_thread::sleep_until(next_tick);
  }
  std::printf("stream: %ld frames of %s published to %s key %s (%s)\n", sent, o.clip.c_str(), o.redis.c_str(),
              o.key.c_str(), o.all_joints ? "8 + all joints" : "TWIST's 33 values");
  return 0;
}

}  // namespace mimicpool
