#include "trainer/deploy/serve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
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
#include "trainer/deploy/reference_stream.h"
#include "trainer/deploy/serve_warnings.h"
#include "trainer/deploy/session_monitor.h"
#include "trainer/deploy/state_publisher.h"
#include "trainer/deploy/twist_mimic.h"

namespace mimicpool {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
Clock::duration Duration(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

std::shared_ptr<MotionLibrary> LoadClips(std::shared_ptr<const Robot> robot, const std::string& path,
                                         int velocity_smoothing) {
  MotionLibraryOptions mo;
  mo.kinematics.fps = 1.0 / robot->config().control_dt();
  mo.kinematics.velocity_smoothing = velocity_smoothing;
  return MotionLibrary::Load(std::move(robot), {path}, mo);
}

void CheckServeOptions(const ServeOptions& o) {
  const bool file_mode = o.redis.empty();
  if (file_mode == o.motions.empty())
    throw Error("serve: give --redis HOST:PORT (a live reference stream) or --motions D.h5 --clip NAME (a file)");
  if (file_mode && o.clip.empty()) throw Error("serve --motions: --clip NAME is required");
  if (!(o.hold_s > 0)) throw Error("serve --hold: expected > 0 s");
  if (!(o.unchanged_timeout_s >= 0)) throw Error("serve --unchanged-timeout: expected >= 0 s (0: hold)");
  if (o.duration_s < 0) throw Error("serve --duration: expected >= 0 s");
  if (o.wire != "twist" && o.wire != "twist2")
    throw Error("serve --wire: '" + o.wire + "' is not a stack (expected twist or twist2)");
  if (!(o.fall.height_m >= 0) || !(o.fall.tilt_rad > 0))
    throw Error("serve --fall-height, --fall-tilt: expected a height >= 0 m and an angle > 0 rad");
  if (!(o.joint_margin >= 0) || !(o.max_joint_speed >= 0) || !(o.max_target_step >= 0))
    throw Error("serve --joint-margin, --max-joint-speed, --max-target-step: expected >= 0 (0: no bound)");
}

// What the loop runs: the student, its training config's task settings, the robot and its simulation.
struct Served {
  std::unique_ptr<PolicyRuntime> rt;
  TrackingConfig tc;
  std::shared_ptr<const Robot> robot;
  std::unique_ptr<RobotSim> sim;
};

Served LoadServed(const ServeOptions& o) {
  Served v;
  v.rt = PolicyRuntime::Load(o.policy, 1);
  const PolicySpec& spec = v.rt->spec();
  if (spec.task != "tracking")
    throw Error(o.policy + ": a policy of the " + spec.task + " task; serve runs motion-tracking students");
  Config cfg = Config::FromString(spec.config_toml, o.policy + " (training config)");
  if (!o.robot_config.empty()) SwitchRobot(&cfg, o.robot_config, o.policy);
  v.tc = ParseTrackingConfig(cfg);
  v.robot = Robot::Load(v.tc.robot);
  const RobotConfig& rc = v.robot->config();
  if (rc.joint_names != spec.joint_names)
    throw Error(o.policy + ": the robot's joints are not the policy's (names or order differ)");
  if (std::abs(rc.control_dt() - spec.control_period_s) > 1e-9)
    throw Error(o.policy + ": control period " + std::to_string(spec.control_period_s) + " s, the robot's is " +
                std::to_string(rc.control_dt()) + " s");
  RobotSimOptions so;
  so.action_clip = spec.action_clip > 0 ? spec.action_clip : 1e9;
  so.fixed_joints = spec.fixed_joints;
  v.sim = std::make_unique<RobotSim>(*v.robot, so);
  return v;
}

StreamSettings StreamSettingsFor(const ServeOptions& o, const Robot& robot) {
  StreamSettings st;
  st.twist2 = o.wire == "twist2";
  st.robot_suffix = o.twist2_robot;
  st.key = !o.key_in.empty() ? o.key_in : st.twist2 ? "action_body_" + o.twist2_robot : "action_mimic_g1";
  st.hold_s = o.hold_s;
  st.unchanged_timeout_s = o.unchanged_timeout_s;
  st.align_yaw = o.align_yaw;
  st.limits.joint_names = robot.config().joint_names;
  st.limits.q_low = robot.range_low();
  st.limits.q_high = robot.range_high();
  st.limits.joint_margin = o.joint_margin;
  st.limits.max_joint_speed = o.max_joint_speed;
  return st;
}

// The loop's own time per control step (reading the reference, the policy, the physics, publishing), in
// 0.01 ms bins up to 200 ms (a day at 50 Hz costs no more memory than a minute).
struct StepTimes {
  static constexpr double kBinMs = 0.01;
  std::vector<long> bins = std::vector<long>(20001, 0);  // the last: 200 ms and more
  long count = 0, overruns = 0;  // overruns: steps that ended after their deadline (real time only)
  double max_ms = 0;
  void Add(double ms) {
    ++bins[std::min<size_t>(bins.size() - 1, static_cast<size_t>(ms / kBinMs))];
    ++count;
    max_ms = std::max(max_ms, ms);
  }
  double Percentile(double p) const {  // the upper edge of the bin that holds it (ms)
    if (count == 0) return 0;
    if (p >= 100) return max_ms;
    const long rank = static_cast<long>(std::ceil(p / 100 * count));
    long seen = 0;
    for (size_t b = 0; b < bins.size(); ++b)
      if ((seen += bins[b]) >= rank) return std::min(max_ms, (b + 1) * kBinMs);
    return max_ms;
  }
};

// The running sums of the summary.
struct Tally {
  long steps = 0, resets = 0, tracking_steps = 0, target_limited_steps = 0;
  double joint_err = 0, height_err = 0, tracking_err = 0, act_s = 0, act_s_max = 0;
};

void WriteSummary(const ServeOptions& o, const Served& v, const ReferenceStream* stream, const Warnings& warn,
                  const Tally& t, const StepTimes& times, double wall_s, const H2oMetrics* metrics,
                  const SessionMonitor& monitor) {
  const double dt = v.robot->config().control_dt();
  const long k = t.steps;
  nlohmann::json sum;
  sum["policy"] = o.policy;
  sum["robot"] = o.robot_config.empty() ? "as trained" : o.robot_config;
  sum["source"] = stream ? "redis " + o.redis + " (" + o.wire + ")" : o.motions + ":" + o.clip;
  sum["steps"] = k;
  sum["sim_time_s"] = k * dt;
  sum["wall_time_s"] = wall_s;
  sum["mean_joint_error_rad"] = k ? t.joint_err / k : 0.0;
  sum["mean_root_height_error_m"] = k ? t.height_err / k : 0.0;
  sum["tracking_steps"] = t.tracking_steps;
  sum["tracking_joint_error_rad"] = t.tracking_steps ? t.tracking_err / t.tracking_steps : 0.0;
  sum["act_ms_mean"] = k ? 1e3 * t.act_s / k : 0.0;
  sum["act_ms_max"] = 1e3 * t.act_s_max;
  sum["step_ms_p50"] = times.Percentile(50);
  sum["step_ms_p99"] = times.Percentile(99);
  sum["step_ms_max"] = times.Percentile(100);
  sum["overruns"] = times.overruns;
  sum["physics_resets"] = t.resets;
  sum["target_limited_steps"] = t.target_limited_steps;
  monitor.AddTo(&sum);
  sum["policy_input_errors"] = warn.count("policy input");
  if (stream) {
    sum["frames_received"] = stream->frames_received();
    sum["bad_frames"] = warn.count("bad reference");
    sum["refused_frames"] = stream->refused_frames();
    sum["stream_stops"] = warn.count("stream stopped");
    sum["hold_steps"] = stream->hold_steps();
    sum["default_pose_steps"] = stream->default_steps();
    sum["redis_errors"] = warn.count("redis");
  } else {
    const ClipMetrics cm = SummarizeClip(metrics->sums(), dt);
    sum["success"] = cm.success;
    sum["fail_time_s"] = cm.fail_time_s;
    sum["e_g_mpjpe_mm"] = cm.e_g_mpjpe_mm;
    sum["e_mpjpe_mm"] = cm.e_mpjpe_mm;
  }
  if (!o.summary.empty()) WriteTextAtomically(o.summary, sum.dump(2) + "\n");
  std::printf(
      "serve: %ld steps (%.1f s simulated) in %.1f s; mean joint error %.4f rad, root height error %.4f m; "
      "policy %.3f ms per step (max %.3f); step p50 %.3f ms, p99 %.3f ms, max %.3f ms; %ld overruns, %ld "
      "physics resets, %ld steps with targets held back; %ld falls (%.2f per 10 min), mean body error %.3f m",
      k, k * dt, wall_s, sum["mean_joint_error_rad"].get<double>(), sum["mean_root_height_error_m"].get<double>(),
      sum["act_ms_mean"].get<double>(), 1e3 * t.act_s_max, times.Percentile(50), times.Percentile(99),
      times.Percentile(100), times.overruns, t.resets, t.target_limited_steps, monitor.falls(),
      sum["falls_per_10_min"].get<double>(), sum["mean_body_error_m"].get<double>());
  if (!stream)
    std::printf("; clip %s, E_mpjpe %.1f mm", sum["success"].get<bool>() ? "tracked" : "failed",
                sum["e_mpjpe_mm"].get<double>());
  else
    std::printf("; %ld frames received, %ld bad, %ld refused, %ld stream stops, %ld steps in the default pose",
                stream->frames_received(), warn.count("bad reference"), stream->refused_frames(),
                warn.count("stream stopped"), stream->default_steps());
  std::printf("\n");
}

}  // namespace

int Serve(const ServeOptions& o) {
  CheckServeOptions(o);
  const bool file_mode = o.redis.empty();
  Served v = LoadServed(o);
  PolicyRuntime& rt = *v.rt;
  RobotSim& sim = *v.sim;
  const Robot& robot = *v.robot;
  const RobotConfig& rc = robot.config();
  const PolicySpec& spec = rt.spec();
  const double dt = rc.control_dt();
  const int nj = robot.num_joints();

  std::shared_ptr<MotionLibrary> lib;
  int clip = -1;
  long steps = 0;  // 0: unbounded
  if (file_mode) {
    lib = LoadClips(v.robot, o.motions, v.tc.velocity_smoothing);
    clip = FindClipByName(*lib, o.clip, "serve --clip '" + o.clip + "'", o.motions);
    steps = lib->info(clip).num_frames - 1;
  }
  if (o.duration_s > 0) {
    const long d = std::lround(o.duration_s / dt);
    steps = steps > 0 ? std::min(steps, d) : d;
  }
  const MimicCodec codec(spec.joint_names, spec.default_pose);
  std::unique_ptr<RedisLink> redis;
  std::unique_ptr<ReferenceStream> stream;
  std::unique_ptr<StatePublisher> publisher;
  if (!file_mode) {
    redis = std::make_unique<RedisLink>(o.redis, ReadRedisAuth(o.redis_auth_file));
    stream = std::make_unique<ReferenceStream>(redis.get(), codec, rc, StreamSettingsFor(o, robot));
    publisher = std::make_unique<StatePublisher>(o.wire, o.key_prefix, o.twist2_robot, spec.joint_names,
                                                 spec.default_pose);
  }

  // Start: on the clip's first frame (as eval does), or standing in the default pose.
  MotionFrame mf = lib ? lib->MakeFrame() : MotionFrame{};
  if (lib) {
    lib->Query(clip, 0.0, &mf);
    sim.StartAt(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, mf.joint_vel, nullptr);
  } else {
    robot.SetDefaultState(sim.data());
    sim.FinishReset();
  }
  rt.Reset();
  RobotState s;
  sim.SizeState(&s);
  sim.ReadState(&s);
  H2oMetrics metrics;
  bool failed = false;
  if (lib) metrics.Start(s.body_w, mf.body_pos_w, static_cast<size_t>(robot.root_body() - 1));

  std::string trace =
      o.trace.empty() ? "" : "step,time_s,status,joint_error_rad,height_error_m,body_error_m,fallen,act_ms,step_ms\n";

  Warnings warn;
  Tally tally;
  StepTimes times;
  ReferenceFrame ref;
  std::vector<double> prev_action(nj, 0.0), sim_action(nj, 0.0), targets = spec.default_pose, prev_targets = spec.default_pose;
  SessionMonitor monitor(robot, o.fall, dt);
  // After a diverged simulation or a fall: the default pose, standing, and the stream taken up from there.
  const auto stand_up = [&] {
    robot.SetDefaultState(sim.data());
    sim.FinishReset();
    rt.Reset();
    prev_targets = spec.default_pose;
    if (stream) stream->Realign();
  };
  std::printf("serve: %s on %s, %s, control %.0f Hz%s\n", o.policy.c_str(), rc.mjcf_path.c_str(),
              file_mode ? ("clip " + o.clip + " of " + o.motions).c_str()
                        : ("reading " + o.wire + "'s stream from redis " + o.redis).c_str(),
              1.0 / dt, o.realtime ? ", real time" : ", as fast as possible");
  std::fflush(stdout);
  if (redis && publisher && !publisher->Signals(true).empty() && !redis->Set(publisher->Signals(true)))
    warn.Warn("redis", "publishing the start signal: " + redis->error());

  StopOnSignal stop_on_signal;
  const Clock::time_point start = Clock::now();
  Clock::time_point next_tick = start;
  long k = 0;
  for (; (steps == 0 || k < steps) && !StopOnSignal::requested(); ++k) {
    const Clock::time_point step_start = Clock::now();
    const double t = k * dt;
    const char* status = "tracking";
    if (file_mode) {
      lib->Query(clip, t + dt, &mf, kRoot | kJoints);
      ToReferenceFrame(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, &ref);
    } else {
      status = stream->Next(Seconds(step_start - start), s.rpy[2], &ref, &warn);
    }
    Proprioception p;
    std::copy(s.root_quat, s.root_quat + 4, p.root_quat);
    std::copy(s.ang_vel_b, s.ang_vel_b + 3, p.ang_vel_b);
    p.q = s.q;
    p.qd = s.qd;
    prev_action = rt.action();
    const Clock::time_point act_start = Clock::now();
    try {
      targets = rt.Act(p, ref);
    } catch (const Error& e) {
      warn.Warn("policy input", std::string(e.what()) + " (keeping the previous action)");
    }
    const double act_s = Seconds(Clock::now() - act_start);
    tally.act_s += act_s;
    tally.act_s_max = std::max(tally.act_s_max, act_s);
    // The motors never see a target jump farther than max_target_step (the policy's action stays as it was
    // computed, so its observation is the trained one).
    if (!file_mode && LimitTargetStep(prev_targets, o.max_target_step, &targets) > 0) ++tally.target_limited_steps;
    prev_targets = targets;
    // The simulator takes actions in its default-pose form (as the task folds a residual action's reference
    // into it), so the targets computed by the runtime, residual or not, are what the servos get.
    for (int j = 0; j < nj; ++j) sim_action[j] = (targets[j] - rc.default_pose[j]) / rc.action_scale;
    if (!sim.Step(sim_action, nullptr, nullptr)) {
      ++tally.resets;
      warn.Warn("physics", "the simulation diverged at t = " + std::to_string(t) + " s: reset to the default pose");
      stand_up();
    }
    sim.ReadState(&s);
    const bool fell = monitor.Step(t + dt, s, ref);
    double je = 0;
    for (int j = 0; j < nj; ++j) je += std::abs(s.q[j] - ref.q[j]);
    const double he = std::abs(s.root_pos[2] - ref.root_height);
    tally.joint_err += je / nj;
    if (std::string(status) == "tracking") {
      tally.tracking_err += je / nj;
      ++tally.tracking_steps;
    }
    tally.height_err += he;
    if (lib && !failed) {
      lib->Query(clip, t + dt, &mf, kBodies);
      failed = MeanBodyError(s.body_w, mf.body_pos_w) > v.tc.termination.eval_body_error;
      metrics.AddFrame(s.body_w, mf.body_pos_w, rt.action(), prev_action, spec.action_scale, failed);
    }
    if (publisher) {
      PublishedState ps;
      ps.t_s = t + dt;
      ps.status = status;
      ps.robot = &s;
      ps.targets = &targets;
      ps.last_action = &rt.action();
      ps.hands[0] = &stream->hand_left();
      ps.hands[1] = &stream->hand_right();
      ps.hands[2] = &stream->neck();
      if (!redis->Set(publisher->Step(ps))) warn.Warn("redis", "publishing the state: " + redis->error());
    }
    const double step_ms = 1e3 * Seconds(Clock::now() - step_start);
    times.Add(step_ms);
    if (!trace.empty()) {
      char line[200];
      std::snprintf(line, sizeof line, "%ld,%.3f,%s,%.5f,%.5f,%.5f,%d,%.4f,%.4f\n", k + 1, t + dt, status, je / nj,
                    he, monitor.last_body_error_m(), monitor.down() ? 1 : 0, 1e3 * act_s, step_ms);
      trace += line;
    }
    if (fell) {
      warn.Warn("fall", "the robot fell at t = " + std::to_string(t + dt) + " s" +
                            (o.fall.stand_up ? ": stood up in the default pose" : ""));
      if (o.fall.stand_up) {
        stand_up();
        monitor.StoodUp();
        sim.ReadState(&s);
      }
    }
    if (o.realtime) {
      next_tick += Duration(dt);
      const Clock::time_point now = Clock::now();
      if (now > next_tick) {
        ++times.overruns;
        warn.Warn("overrun", "control step " + std::to_string(k + 1) + " ended " +
                                 std::to_string(1e3 * Seconds(now - next_tick)) + " ms after its deadline");
        if (now > next_tick + Duration(dt)) next_tick = now;  // more than a step late: do not try to catch up
      } else {
        std::this_thread::sleep_until(next_tick);
      }
    }
  }
  tally.steps = k;
  if (redis && publisher && !publisher->Signals(false).empty() && !redis->Set(publisher->Signals(false)))
    warn.Warn("redis", "publishing the exit signal: " + redis->error());
  if (!o.trace.empty()) WriteTextAtomically(o.trace, trace);
  WriteSummary(o, v, stream.get(), warn, tally, times, Seconds(Clock::now() - start), lib ? &metrics : nullptr,
               monitor);
  return 0;
}

int Stream(const StreamOptions& o) {
  if (o.motions.empty() || o.clip.empty() || o.redis.empty())
    throw Error("stream: --motions, --clip and --redis are required");
  if (o.frames < 0) throw Error("stream --frames: expected >= 0 (0: the whole clip)");
  const MimicForm form = ParseMimicForm(o.form, "stream --format");
  const bool twist2 = form == MimicForm::kTwist2;
  const std::string key = !o.key.empty() ? o.key : twist2 ? "action_body_" + o.twist2_robot : "action_mimic_g1";
  const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(kDefaultRobotConfig));
  const RobotConfig& rc = robot->config();
  const std::shared_ptr<MotionLibrary> lib = LoadClips(robot, o.motions, o.velocity_smoothing);
  const int clip = FindClipByName(*lib, o.clip, "stream --clip '" + o.clip + "'", o.motions);
  const MimicCodec codec(rc.joint_names, rc.default_pose);
  RedisLink redis(o.redis, ReadRedisAuth(o.redis_auth_file));
  const double dt = rc.control_dt();
  const long frames = lib->info(clip).num_frames;
  MotionFrame mf = lib->MakeFrame();
  ReferenceFrame f;
  StopOnSignal stop_on_signal;
  std::this_thread::sleep_for(std::chrono::duration<double>(o.start_delay_s));
  // TWIST2's gating: the low level says when to start and when to stop.
  const auto signal = [&](const char* name) {
    const std::optional<std::string> v = redis.Get(name);
    return v && *v == "1";
  };
  if (o.wait_start_signal) {
    std::printf("stream: waiting for motion_start_signal = 1 on %s\n", o.redis.c_str());
    std::fflush(stdout);
    while (!StopOnSignal::requested() && !signal("motion_start_signal"))
      std::this_thread::sleep_for(std::chrono::duration<double>(dt));
  }
  Clock::time_point next_tick = Clock::now();
  long sent = 0;
  // TWIST's server publishes the frame one control step ahead of now ((k + 1) dt), the frame the policy is
  // trained to reach at the end of the step.
  for (long k = 0; !StopOnSignal::requested() && (o.loop || k + 1 < frames) && (o.frames == 0 || k < o.frames);
       ++k) {
    if (o.wait_start_signal && signal("motion_exit_signal")) break;
    lib->Query(clip, ((k + 1) % frames) * dt, &mf, kRoot | kJoints);
    ToReferenceFrame(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, &f);
    const std::vector<double> v = codec.FromFrame(f, form);
    std::vector<std::pair<std::string, std::string>> kv = {{key, JsonArray(v.data(), v.size())}};
    if (twist2)
      kv.emplace_back("t_action", std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(
                                                      std::chrono::system_clock::now().time_since_epoch())
                                                      .count()));
    if (redis.Set(kv))
      ++sent;
    else
      std::fprintf(stderr, "stream: warning: %s\n", redis.error().c_str());
    next_tick += Duration(dt);
    std::this_thread::sleep_until(next_tick);
  }
  std::printf("stream: %ld frames of %s published to %s key %s (%s, %d values)\n", sent, o.clip.c_str(),
              o.redis.c_str(), key.c_str(), MimicFormName(form), codec.Size(form));
  return 0;
}

}  // namespace mimicpool
