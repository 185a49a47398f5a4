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

// File mode's clip (none in Redis mode), and how many control steps the session runs (0: until stopped).
struct ClipSource {
  std::shared_ptr<MotionLibrary> lib;
  int clip = -1;
  long steps = 0;
};

ClipSource OpenClip(const ServeOptions& o, const Served& v) {
  ClipSource c;
  if (o.redis.empty()) {
    c.lib = LoadClips(v.robot, o.motions, v.tc.velocity_smoothing);
    c.clip = FindClipByName(*c.lib, o.clip, "serve --clip '" + o.clip + "'", o.motions);
    c.steps = c.lib->info(c.clip).num_frames - 1;
  }
  if (o.duration_s > 0) {
    const long d = std::lround(o.duration_s / v.robot->config().control_dt());
    c.steps = c.steps > 0 ? std::min(c.steps, d) : d;
  }
  return c;
}

// Redis mode's connection, the reference stream read from it and the state published to it (none in file
// mode). The stream keeps `codec` by reference.
struct RedisSide {
  std::unique_ptr<RedisLink> redis;
  std::unique_ptr<ReferenceStream> stream;
  std::unique_ptr<StatePublisher> publisher;
};

RedisSide ConnectRedis(const ServeOptions& o, const Robot& robot, const PolicySpec& spec, const MimicCodec& codec) {
  RedisSide r;
  if (!o.redis.empty()) {
    r.redis = std::make_unique<RedisLink>(o.redis, ReadRedisAuth(o.redis_auth_file));
    r.stream = std::make_unique<ReferenceStream>(r.redis.get(), codec, robot.config(), StreamSettingsFor(o, robot));
    r.publisher = std::make_unique<StatePublisher>(o.wire, o.key_prefix, o.twist2_robot, spec.joint_names,
                                                   spec.default_pose);
  }
  return r;
}

// Start: on the clip's first frame (as eval does), or standing in the default pose. Returns the frame buffer
// the loop queries the clip into.
MotionFrame PlaceAtStart(const MotionLibrary* lib, int clip, const Robot& robot, RobotSim* sim, PolicyRuntime* rt) {
  MotionFrame mf = lib ? lib->MakeFrame() : MotionFrame{};
  if (lib) {
    lib->Query(clip, 0.0, &mf);
    sim->StartAt(mf.root_pos, mf.root_quat, mf.root_lin_vel_w, mf.root_ang_vel_w, mf.joint_pos, mf.joint_vel,
                 nullptr);
  } else {
    robot.SetDefaultState(sim->data());
    sim->FinishReset();
  }
  rt->Reset();
  return mf;
}

RobotState ReadStartState(const RobotSim& sim) {
  RobotState s;
  sim.SizeState(&s);
  sim.ReadState(&s);
  return s;
}

H2oMetrics StartMetrics(bool scored, const RobotState& s, const MotionFrame& mf, const Robot& robot) {
  H2oMetrics metrics;
  if (scored) metrics.Start(s.body_w, mf.body_pos_w, static_cast<size_t>(robot.root_body() - 1));
  return metrics;
}

// The control loop of one session and its state, from the robot's start to the summary.
class ServeLoop {
 public:
  // Places the robot at the start; `o`, `v`, `clip` and `io` must outlive the loop.
  ServeLoop(const ServeOptions& o, Served& v, const ClipSource& clip, RedisSide& io);
  // Until the clip's end, --duration or a stop signal; then the trace and the summary.
  void Run();

 private:
  struct StepErrors {
    double joint_sum;  // rad, summed over the joints
    double height;     // m, the root's
  };

  void Step(long k);
  const char* ReadReference(double t, Clock::time_point step_start);  // returns the step's status
  double RunPolicy();                                                 // returns its time (s)
  void StepPhysics(double t);
  StepErrors Score(double t, const char* status);
  void Publish(double t, const char* status);
  void TraceStep(long k, double t, const char* status, const StepErrors& e, double act_s, double step_ms);
  void OnFall(double t);
  void WaitForTick(long k);
  void StandUp();

  // Initialised in this order, which is the order the session is set up in.
  const ServeOptions& o_;
  const Served& v_;
  PolicyRuntime& rt_;
  RobotSim& sim_;
  const Robot& robot_;
  const RobotConfig& rc_;
  const PolicySpec& spec_;
  const double dt_;
  const int nj_;
  const bool file_mode_;
  const MotionLibrary* const lib_;  // null in Redis mode
  const int clip_;
  const long steps_;  // 0: unbounded
  RedisLink* const redis_;  // these three: null in file mode
  ReferenceStream* const stream_;
  const StatePublisher* const publisher_;
  MotionFrame mf_;
  RobotState s_;
  H2oMetrics metrics_;
  bool failed_ = false;
  std::string trace_;
  Warnings warn_;
  Tally tally_;
  StepTimes times_;
  ReferenceFrame ref_;
  std::vector<double> prev_action_, sim_action_, targets_, prev_targets_;
  SessionMonitor monitor_;
  Clock::time_point start_, next_tick_;
};

ServeLoop::ServeLoop(const ServeOptions& o, Served& v, const ClipSource& clip, RedisSide& io)
    : o_(o),
      v_(v),
      rt_(*v.rt),
      sim_(*v.sim),
      robot_(*v.robot),
      rc_(robot_.config()),
      spec_(rt_.spec()),
      dt_(rc_.control_dt()),
      nj_(robot_.num_joints()),
      file_mode_(o.redis.empty()),
      lib_(clip.lib.get()),
      clip_(clip.clip),
      steps_(clip.steps),
      redis_(io.redis.get()),
      stream_(io.stream.get()),
      publisher_(io.publisher.get()),
      mf_(PlaceAtStart(lib_, clip_, robot_, &sim_, &rt_)),
      s_(ReadStartState(sim_)),
      metrics_(StartMetrics(lib_ != nullptr, s_, mf_, robot_)),
      trace_(o.trace.empty()
                 ? ""
                 : "step,time_s,status,joint_error_rad,height_error_m,body_error_m,fallen,act_ms,step_ms\n"),
      prev_action_(nj_, 0.0),
      sim_action_(nj_, 0.0),
      targets_(spec_.default_pose),
      prev_targets_(spec_.default_pose),
      monitor_(robot_, o.fall, dt_) {}

void ServeLoop::Run() {
  std::printf("serve: %s on %s, %s, control %.0f Hz%s\n", o_.policy.c_str(), rc_.mjcf_path.c_str(),
              file_mode_ ? ("clip " + o_.clip + " of " + o_.motions).c_str()
                         : ("reading " + o_.wire + "'s stream from redis " + o_.redis).c_str(),
              1.0 / dt_, o_.realtime ? ", real time" : ", as fast as possible");
  std::fflush(stdout);
  if (redis_ && publisher_ && !publisher_->Signals(true).empty() && !redis_->Set(publisher_->Signals(true)))
    warn_.Warn("redis", "publishing the start signal: " + redis_->error());

  StopOnSignal stop_on_signal;
  start_ = Clock::now();
  next_tick_ = start_;
  long k = 0;
  for (; (steps_ == 0 || k < steps_) && !StopOnSignal::requested(); ++k) Step(k);
  tally_.steps = k;
  if (redis_ && publisher_ && !publisher_->Signals(false).empty() && !redis_->Set(publisher_->Signals(false)))
    warn_.Warn("redis", "publishing the exit signal: " + redis_->error());
  if (!o_.trace.empty()) WriteTextAtomically(o_.trace, trace_);
  WriteSummary(o_, v_, stream_, warn_, tally_, times_, Seconds(Clock::now() - start_), lib_ ? &metrics_ : nullptr,
               monitor_);
}

void ServeLoop::Step(long k) {
  const Clock::time_point step_start = Clock::now();
  const double t = k * dt_;
  const char* status = ReadReference(t, step_start);
  const double act_s = RunPolicy();
  StepPhysics(t);
  sim_.ReadState(&s_);
  const bool fell = monitor_.Step(t + dt_, s_, ref_);
  const StepErrors e = Score(t, status);
  if (publisher_) Publish(t, status);
  const double step_ms = 1e3 * Seconds(Clock::now() - step_start);
  times_.Add(step_ms);
  if (!trace_.empty()) TraceStep(k, t, status, e, act_s, step_ms);
  if (fell) OnFall(t);
  if (o_.realtime) WaitForTick(k);
}

const char* ServeLoop::ReadReference(double t, Clock::time_point step_start) {
  if (file_mode_) {
    lib_->Query(clip_, t + dt_, &mf_, kRoot | kJoints);
    ToReferenceFrame(mf_.root_pos, mf_.root_quat, mf_.root_lin_vel_w, mf_.root_ang_vel_w, mf_.joint_pos, &ref_);
    return "tracking";
  }
  return stream_->Next(Seconds(step_start - start_), s_.rpy[2], &ref_, &warn_);
}

double ServeLoop::RunPolicy() {
  Proprioception p;
  std::copy(s_.root_quat, s_.root_quat + 4, p.root_quat);
  std::copy(s_.ang_vel_b, s_.ang_vel_b + 3, p.ang_vel_b);
  p.q = s_.q;
  p.qd = s_.qd;
  prev_action_ = rt_.action();
  const Clock::time_point act_start = Clock::now();
  try {
    targets_ = rt_.Act(p, ref_);
  } catch (const Error& e) {
    warn_.Warn("policy input", std::string(e.what()) + " (keeping the previous action)");
  }
  const double act_s = Seconds(Clock::now() - act_start);
  tally_.act_s += act_s;
  tally_.act_s_max = std::max(tally_.act_s_max, act_s);
  return act_s;
}

void ServeLoop::StepPhysics(double t) {
  // The motors never see a target jump farther than max_target_step (the policy's action stays as it was
  // computed, so its observation is the trained one).
  if (!file_mode_ && LimitTargetStep(prev_targets_, o_.max_target_step, &targets_) > 0)
    ++tally_.target_limited_steps;
  prev_targets_ = targets_;
  // The simulator takes actions in its default-pose form (as the task folds a residual action's reference
  // into it), so the targets computed by the runtime, residual or not, are what the servos get.
  for (int j = 0; j < nj_; ++j) sim_action_[j] = (targets_[j] - rc_.default_pose[j]) / rc_.action_scale;
  if (!sim_.Step(sim_action_, nullptr, nullptr)) {
    ++tally_.resets;
    warn_.Warn("physics", "the simulation diverged at t = " + std::to_string(t) + " s: reset to the default pose");
    StandUp();
  }
}

ServeLoop::StepErrors ServeLoop::Score(double t, const char* status) {
  double je = 0;
  for (int j = 0; j < nj_; ++j) je += std::abs(s_.q[j] - ref_.q[j]);
  const double he = std::abs(s_.root_pos[2] - ref_.root_height);
  tally_.joint_err += je / nj_;
  if (std::string(status) == "tracking") {
    tally_.tracking_err += je / nj_;
    ++tally_.tracking_steps;
  }
  tally_.height_err += he;
  if (lib_ && !failed_) {
    lib_->Query(clip_, t + dt_, &mf_, kBodies);
    // The criterion the policy's evaluation figures were measured with (older exports: its config's).
    const double fail_m = spec_.eval_failure_distance_m.value_or(v_.tc.termination.eval_body_error);
    failed_ = MeanBodyError(s_.body_w, mf_.body_pos_w) > fail_m;
    metrics_.AddFrame(s_.body_w, mf_.body_pos_w, rt_.action(), prev_action_, spec_.action_scale, failed_);
  }
  return {je, he};
}

void ServeLoop::Publish(double t, const char* status) {
  PublishedState ps;
  ps.t_s = t + dt_;
  ps.status = status;
  ps.robot = &s_;
  ps.targets = &targets_;
  ps.last_action = &rt_.action();
  ps.hands[0] = &stream_->hand_left();
  ps.hands[1] = &stream_->hand_right();
  ps.hands[2] = &stream_->neck();
  if (!redis_->Set(publisher_->Step(ps))) warn_.Warn("redis", "publishing the state: " + redis_->error());
}

void ServeLoop::TraceStep(long k, double t, const char* status, const StepErrors& e, double act_s,
                          double step_ms) {
  char line[200];
  std::snprintf(line, sizeof line, "%ld,%.3f,%s,%.5f,%.5f,%.5f,%d,%.4f,%.4f\n", k + 1, t + dt_, status,
                e.joint_sum / nj_, e.height, monitor_.last_body_error_m(), monitor_.down() ? 1 : 0, 1e3 * act_s,
                step_ms);
  trace_ += line;
}

void ServeLoop::OnFall(double t) {
  warn_.Warn("fall", "the robot fell at t = " + std::to_string(t + dt_) + " s" +
                         (o_.fall.stand_up ? ": stood up in the default pose" : ""));
  if (o_.fall.stand_up) {
    StandUp();
    monitor_.StoodUp();
    sim_.ReadState(&s_);
  }
}

void ServeLoop::WaitForTick(long k) {
  next_tick_ += Duration(dt_);
  const Clock::time_point now = Clock::now();
  if (now > next_tick_) {
    ++times_.overruns;
    warn_.Warn("overrun", "control step " + std::to_string(k + 1) + " ended " +
                              std::to_string(1e3 * Seconds(now - next_tick_)) + " ms after its deadline");
    if (now > next_tick_ + Duration(dt_)) next_tick_ = now;  // more than a step late: do not try to catch up
  } else {
    std::this_thread::sleep_until(next_tick_);
  }
}

// After a diverged simulation or a fall: the default pose, standing, and the stream taken up from there.
void ServeLoop::StandUp() {
  robot_.SetDefaultState(sim_.data());
  sim_.FinishReset();
  rt_.Reset();
  prev_targets_ = spec_.default_pose;
  if (stream_) stream_->Realign();
}

}  // namespace

int Serve(const ServeOptions& o) {
  CheckServeOptions(o);
  Served v = LoadServed(o);
  const ClipSource clip = OpenClip(o, v);
  const PolicySpec& spec = v.rt->spec();
  const MimicCodec codec(spec.joint_names, spec.default_pose);
  RedisSide io = ConnectRedis(o, *v.robot, spec, codec);
  ServeLoop loop(o, v, clip, io);
  loop.Run();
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
