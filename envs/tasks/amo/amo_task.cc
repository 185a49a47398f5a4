#include "envs/tasks/amo/amo_task.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <optional>
#include <random>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/common/seed.h"
#include "envs/common/state_archive.h"
#include "envs/mujoco/quat.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/foot_motion.h"
#include "envs/robot/robot_sim.h"
#include "envs/tasks/amo/amo_config.h"
#include "envs/tasks/amo/amo_module.h"
#include "envs/tasks/amo/amo_observations.h"
#include "envs/tasks/episode_record.h"
#include "envs/tasks/fall_terms.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {
namespace {

// Arm targets played from motion datasets: every frame's arm joints (15..), clip by clip.
struct ArmFrames {
  std::vector<double> q;                  // frames x arms (rad)
  std::vector<int> clip_begin, clip_end;  // frame ranges of the clips
  std::vector<double> fps;
  int arms = 0;
  int frames() const { return arms ? static_cast<int>(q.size() / arms) : 0; }
};

// Info slots of the step's and the evaluation's errors.
struct AmoInfo {
  int step_height, step_pitch, step_vel;
  int eval_walking, eval_yaw, eval_pitch, eval_roll, eval_height, eval_vel;
};

struct AmoShared {
  AmoTaskConfig config;
  std::shared_ptr<const Robot> robot;
  std::unique_ptr<Randomizer> randomizer;
  std::optional<AmoModule> module;
  std::vector<int> arm_inputs;  // the robot joints of the module's 8 arm inputs
  ArmFrames arms;
  ObsWriters<AmoSource> obs;
  EnvSpec spec;
  EpisodeSlots episode;
  AmoInfo info;
  int proprio_dim = 0;
  bool evaluation = false;
  bool time_parts = false;
};

// The info row: the episode's figures, the step's errors, the terms, the evaluation's errors.
std::vector<std::string> MakeInfoNames(EpisodeSlots* episode, AmoInfo* slots) {
  InfoNames info;
  episode->AddEpisode(&info);
  episode->AddPhysicsReset(&info);
  slots->step_height = info.Add("step/e_height_m");
  slots->step_pitch = info.Add("step/e_torso_pitch_rad");
  slots->step_vel = info.Add("step/e_vel_mps");
  episode->AddRewards(TermNames(AmoRewardTable()), &info);
  episode->AddFailures(FailureNames(FallTerminations()), &info);
  slots->eval_walking = info.Add("eval/walking");
  slots->eval_yaw = info.Add("eval/e_yaw_rad");
  slots->eval_pitch = info.Add("eval/e_pitch_rad");
  slots->eval_roll = info.Add("eval/e_roll_rad");
  slots->eval_height = info.Add("eval/e_height_m");
  slots->eval_vel = info.Add("eval/e_vel_mps");
  return info.names;
}

double WrapAngle(double a) { return std::remainder(a, 2 * M_PI); }

class AmoEnv : public TaskEnv {
 public:
  AmoEnv(std::shared_ptr<const AmoShared> shared, uint64_t seed, int env_index)
      : shared_(std::move(shared)),
        cfg_(shared_->config),
        robot_(*shared_->robot),
        env_index_(env_index),
        rng_(MixSeed(seed, static_cast<uint64_t>(env_index))),
        sim_(robot_, SimOptionsFor(cfg_.dr, 1e9)) {  // the lower actions are clipped in AMO's units
    const int nj = robot_.num_joints();
    sim_.SizeState(&state_);
    action_.assign(nj, 0.0);
    raw_.assign(nj, 0.f);
    lower_prev_.assign(kLower, 0.0);
    lower_now_.assign(kLower, 0.0);
    targets_.assign(cfg_.robot.default_pose.begin(), cfg_.robot.default_pose.end());
    arm_target_.assign(cfg_.robot.default_pose.begin() + kLower, cfg_.robot.default_pose.end());
    lower_ref_.assign(cfg_.robot.default_pose.begin(), cfg_.robot.default_pose.begin() + kLower);
    history_.assign(static_cast<size_t>(cfg_.history) * shared_->proprio_dim, 0.0);
    feet_.Size(robot_.feet().size());
    src_ = {&cfg_, &state_, command_, &phase_, &lower_ref_, &targets_, &history_, torso_rpy_};
    student_ = shared_->spec.GroupIndex("student");
    if (student_ >= 0) {
      const ObsGroup& g = shared_->obs.layout.groups[student_];
      history_term_ = static_cast<int>(g.terms.size()) - 1;
      proprio_offset_ = g.Offset("base_ang_vel");
    }
    int widest = 0;
    for (const ObsGroup& g : shared_->obs.layout.groups)
      for (const ObsTerm& t : g.terms) widest = std::max(widest, t.dim);
    scratch_.assign(widest, 0.0);
    shared_->randomizer->InitPushes(rng_, cfg_.robot.control_dt(), &pushes_);
  }
  const mjModel* model() const override { return sim_.model(); }
  const mjData* data() const override { return sim_.data(); }

  void Reset(const StepSlot& slot) override {
    StartEpisode();
    *slot.reward = 0;
    *slot.terminated = *slot.truncated = 0;
    std::fill(slot.info, slot.info + shared_->spec.info_names.size(), 0.f);
    WriteObservations(slot);
  }

  void Step(const float* raw, const StepSlot& slot) override {
    const double dt = cfg_.robot.control_dt();
    ++global_steps_;
    if (time_ >= next_command_s_) SampleCommand();
    AdvanceArms(dt);
    UpdateReference();
    // The policy's 15 actions (AMO's scale) and the arm targets, as the robot's actions (its scale).
    const double to_robot = cfg_.action_scale / cfg_.robot.action_scale;
    lower_prev_ = lower_now_;
    for (int j = 0; j < kLower; ++j) {
      const double a = std::isfinite(raw[j]) ? std::clamp<double>(raw[j], -cfg_.action_clip, cfg_.action_clip) : 0.0;
      lower_now_[j] = a;
      raw_[j] = static_cast<float>(a * to_robot);
    }
    for (size_t k = 0; k < arm_target_.size(); ++k)
      raw_[kLower + k] =
          static_cast<float>((arm_target_[k] - cfg_.robot.default_pose[kLower + k]) / cfg_.robot.action_scale);
    sim_.ProcessAction(raw_.data(), &action_);
    for (size_t j = 0; j < action_.size(); ++j)
      targets_[j] = cfg_.robot.default_pose[j] + cfg_.robot.action_scale * action_[j];
    shared_->randomizer->StepPushes(rng_, dt, sim_.root_dof(), sim_.data(), &pushes_, DrShare());
    const bool ok = sim_.Step(action_, nullptr, nullptr);
    Randomizer::EndPushStep(&pushes_);
    ++record_.steps;
    time_ += dt;
    if (moving_) phase_ = std::fmod(phase_ + Stage().gait_frequency * dt, 1.0);

    float* info = slot.info;
    std::fill(info, info + shared_->spec.info_names.size(), 0.f);
    double reward = 0;
    StepEnd end;
    if (ok) {
      ReadState(dt);
      reward = Rewards(dt, info);
      const FallInputs fall{state_.root_pos[2], state_.torso_contact, cfg_.min_height, record_.steps, dt,
                            cfg_.max_episode_s};
      end = CheckTerminations(FallTerminations(), fall, false);
    }
    if (record_.EndStep(shared_->episode, ok, end, reward, &physics_resets_, slot).ended()) StartEpisode();
    WriteObservations(slot);
  }

  std::string SaveState() const override {
    return SaveEnvState(rng_, [this](StateArchive& ar) { const_cast<AmoEnv*>(this)->Serialize(ar); });
  }
  void LoadState(const std::string& state) override {
    LoadEnvState(state, env_index_, &rng_, [this](StateArchive& ar) { Serialize(ar); });
    const size_t nj = robot_.num_joints();
    if (action_.size() != nj || lower_now_.size() != kLower ||
        history_.size() != static_cast<size_t>(cfg_.history) * shared_->proprio_dim || dr_.kp_scale.size() != nj)
      throw Error("env " + std::to_string(env_index_) +
                  " state: sizes differ from this task config (saved with another config?)");
    shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
    sim_.set_delay_substeps(dr_.delay_substeps);
    sim_.RestoreDerived();
    sim_.ReadState(&state_);
    TorsoInHeadingFrame();
  }

 private:
  struct StageValues {
    bool height, torso, arms;
    double gait_frequency, stance_rate;
  };
  // The curricula at this env's step count (evaluation: their ends).
  long Clock() const { return shared_->evaluation ? LONG_MAX / 2 : global_steps_; }
  double DrShare() const { return cfg_.dr.scale.At(Clock()); }
  StageValues Stage() const {
    const long s = Clock();
    return {s >= cfg_.height_from, s >= cfg_.torso_from, s >= cfg_.arms_from, cfg_.gait_frequency.At(s),
            cfg_.stance_rate.At(s)};
  }
  double Uniform(const double r[2]) { return std::uniform_real_distribution<double>(r[0], r[1])(rng_); }

  void SampleCommand() {
    const StageValues st = Stage();
    moving_ = std::uniform_real_distribution<double>(0, 1)(rng_) >= cfg_.standing_share;
    command_[kVx] = moving_ ? Uniform(cfg_.vx) : 0;
    command_[kVy] = moving_ ? Uniform(cfg_.vy) : 0;
    command_[kYawRate] = moving_ ? Uniform(cfg_.yaw_rate) : 0;
    command_[kHeight] = st.height ? Uniform(cfg_.height) : cfg_.default_height;
    command_[kRoll] = st.torso ? Uniform(cfg_.roll) : 0;
    command_[kPitch] = st.torso ? Uniform(cfg_.pitch) : 0;
    command_[kYaw] = st.torso ? Uniform(cfg_.yaw) : 0;
    arm_playing_ = st.arms && shared_->arms.frames() > 0;
    if (arm_playing_) {
      const ArmFrames& a = shared_->arms;
      arm_clip_ = std::uniform_int_distribution<int>(0, static_cast<int>(a.clip_begin.size()) - 1)(rng_);
      arm_frame_ = std::uniform_real_distribution<double>(a.clip_begin[arm_clip_], a.clip_end[arm_clip_] - 1)(rng_);
    }
    next_command_s_ = time_ + Uniform(cfg_.command_interval_s);
  }
  void AdvanceArms(double dt) {
    const ArmFrames& a = shared_->arms;
    if (!arm_playing_) {
      std::copy(cfg_.robot.default_pose.begin() + kLower, cfg_.robot.default_pose.end(), arm_target_.begin());
      return;
    }
    arm_frame_ = std::min<double>(arm_frame_ + a.fps[arm_clip_] * dt, a.clip_end[arm_clip_] - 1);
    const size_t f = static_cast<size_t>(arm_frame_);
    std::copy(a.q.begin() + f * a.arms, a.q.begin() + (f + 1) * a.arms, arm_target_.begin());
  }
  // AMO's module on the commands and the arm targets (w/o AMO: the default pose), clamped to the joint
  // ranges (outside its training commands the module extrapolates past them). A forward pass costs about
  // 0.09 ms, so it is recomputed only when an input moved by more than kRefTolerance since the last one.
  void UpdateReference() {
    if (!shared_->module) return;
    constexpr double kRefTolerance = 0.005;  // m or rad
    double in[kAmoInputs] = {command_[kHeight], command_[kYaw], command_[kPitch], command_[kRoll]};
    for (int k = 0; k < 8; ++k) in[4 + k] = arm_target_[shared_->arm_inputs[k] - kLower];
    double moved = 0;
    for (int k = 0; k < kAmoInputs; ++k) moved = std::max(moved, std::abs(in[k] - ref_inputs_[k]));
    if (moved <= kRefTolerance) return;
    std::copy(in, in + kAmoInputs, ref_inputs_);
    shared_->module->Evaluate(in, lower_ref_.data());
    for (int j = 0; j < kLower; ++j)
      lower_ref_[j] = std::clamp(lower_ref_[j], robot_.range_low()[j], robot_.range_high()[j]);
  }

  void TorsoInHeadingFrame() {
    const mjData* d = sim_.data();
    const double* qt = d->xquat + 4 * robot_.torso_body();
    double heading[4], inv[4], rel[4];
    quat::Heading(state_.root_quat, heading);
    mju_negQuat(inv, heading);
    mju_mulQuat(rel, inv, qt);
    quat::ToRollPitchYaw(rel, torso_rpy_);
  }
  void ReadState(double dt) {
    sim_.ReadState(&state_);
    TorsoInHeadingFrame();
    feet_.Step(robot_, sim_.data(), state_.foot_contact, dt);
  }

  // The step's errors against the commands (and the penalties' values), its reward, and the errors' info.
  double Rewards(double dt, float* info) {
    AmoStepErrors e;
    e.vx = state_.lin_vel_b[0] - command_[kVx], e.vy = state_.lin_vel_b[1] - command_[kVy];
    e.yaw_rate = state_.ang_vel_b[2] - command_[kYawRate];
    e.roll = WrapAngle(torso_rpy_[0] - command_[kRoll]), e.pitch = WrapAngle(torso_rpy_[1] - command_[kPitch]);
    e.yaw = WrapAngle(torso_rpy_[2] - command_[kYaw]), e.height = state_.root_pos[2] - command_[kHeight];
    for (int j = 0; j < kLower; ++j) {
      e.lower_ref += std::pow(state_.q[j] - lower_ref_[j], 2);
      e.action_rate += std::pow(lower_now_[j] - lower_prev_[j], 2);
    }
    for (double t : state_.tau) e.torques += t * t;
    const StageValues st = Stage();
    const size_t nf = robot_.feet().size();
    for (size_t f = 0; f < nf; ++f) {
      const bool down = state_.foot_contact[f] > 0.5;
      const double dx = feet_.dxy[2 * f], dy = feet_.dxy[2 * f + 1];
      e.feet_slip += down * ((dx * dx + dy * dy) / (dt * dt));
      const double pf = std::fmod(phase_ + 0.5 * f, 1.0);
      const bool stance = !moving_ || pf < 0.5 * (1 + st.stance_rate);
      e.contact += (down == stance) / static_cast<double>(nf);
    }
    e.ang_vel_xy = state_.ang_vel_b[0] * state_.ang_vel_b[0] + state_.ang_vel_b[1] * state_.ang_vel_b[1];
    const double reward = AddRewardTerms(cfg_.reward_terms, AmoRewardInputs{e, cfg_.rewards}, dt, &record_.terms);
    const AmoInfo& slots = shared_->info;
    const double e_v = std::hypot(e.vx, e.vy);
    info[slots.step_height] = static_cast<float>(std::abs(e.height));
    info[slots.step_pitch] = static_cast<float>(std::abs(e.pitch));
    info[slots.step_vel] = static_cast<float>(e_v);
    info[slots.eval_walking] = moving_;
    info[slots.eval_yaw] = static_cast<float>(std::abs(e.yaw));
    info[slots.eval_pitch] = static_cast<float>(std::abs(e.pitch));
    info[slots.eval_roll] = static_cast<float>(std::abs(e.roll));
    info[slots.eval_height] = static_cast<float>(std::abs(e.height));
    info[slots.eval_vel] = static_cast<float>(e_v);
    return reward;
  }

  void StartEpisode() {
    dr_ = shared_->randomizer->Sample(rng_, DrShare());
    shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
    sim_.set_delay_substeps(dr_.delay_substeps);
    mjData* d = sim_.data();
    robot_.SetDefaultState(d);
    for (int j = 0; j < robot_.num_joints(); ++j)
      d->qpos[robot_.qpos_adr()[j]] += UniformNoise(rng_, cfg_.reset_joint_noise);
    sim_.FinishReset();
    shared_->randomizer->ApplyHandForces(pushes_, d);
    sim_.ReadState(&state_);
    TorsoInHeadingFrame();
    feet_.Start(robot_, d);
    std::fill(lower_now_.begin(), lower_now_.end(), 0.0);
    lower_prev_ = lower_now_;
    targets_.assign(cfg_.robot.default_pose.begin(), cfg_.robot.default_pose.end());
    record_.Start(static_cast<int>(AmoRewardTable().size()));
    time_ = 0;
    phase_ = 0;
    SampleCommand();
    AdvanceArms(0);
    UpdateReference();
    fill_history_ = true;
  }

  void WriteObservations(const StepSlot& slot) {
    for (size_t g = 0; g < slot.obs.size(); ++g) {
      const ObsGroup& group = shared_->obs.layout.groups[g];
      float* row = slot.obs[g];
      const auto before = [&](int term) {
        if (!fill_history_ || static_cast<int>(g) != student_ || term != history_term_ || cfg_.history == 0) return;
        // The history starts filled with the episode's first proprio frame as fed (written just before).
        const int pd = shared_->proprio_dim;
        for (size_t i = 0; i < history_.size(); ++i) history_[i] = row[proprio_offset_ + i % pd];
      };
      shared_->obs.WriteGroup(
          static_cast<int>(g), src_, group.noisy && cfg_.noise, [this](double a) { return UniformNoise(rng_, a); },
          before, &scratch_, row);
    }
    fill_history_ = false;
    const int h = cfg_.history, pd = shared_->proprio_dim;
    if (h > 0 && student_ >= 0) {
      const float* proprio = slot.obs[student_] + proprio_offset_;
      std::copy(history_.begin() + pd, history_.end(), history_.begin());
      for (int i = 0; i < pd; ++i) history_[(h - 1) * pd + i] = proprio[i];
    }
  }

  void Serialize(StateArchive& ar) {
    sim_.SerializePhysics(ar);
    sim_.SerializeActions(ar);
    ar.Value(global_steps_);
    ar.Value(record_.steps);
    ar.Value(time_);
    ar.Value(next_command_s_);
    ar.Value(phase_);
    ar.Value(moving_);
    ar.Value(command_);
    ar.Value(arm_playing_);
    ar.Value(arm_clip_);
    ar.Value(arm_frame_);
    ar.Vector(arm_target_);
    ar.Vector(lower_ref_);
    ar.Value(ref_inputs_);
    ar.Vector(lower_now_);
    ar.Vector(lower_prev_);
    ar.Vector(targets_);
    ar.Vector(history_);
    ar.Vector(feet_.prev_xy);
    ar.Value(record_.episode_return);
    ar.Vector(record_.terms);
    SerializePushState(ar, pushes_);
    SerializeDrSample(ar, dr_, cfg_.dr.foot_geometry.enabled);
    ar.Value(physics_resets_);
  }

  std::shared_ptr<const AmoShared> shared_;
  const AmoTaskConfig& cfg_;
  const Robot& robot_;
  int env_index_;
  std::mt19937_64 rng_;
  RobotSim sim_;
  RobotState state_;
  PushState pushes_;
  DrSample dr_;
  AmoSource src_;
  std::vector<double> action_;                  // robot units, every joint
  std::vector<float> raw_;                      // robot units before ProcessAction
  std::vector<double> lower_now_, lower_prev_;  // the policy's actions (AMO units)
  std::vector<double> targets_, arm_target_, lower_ref_, history_, scratch_;
  FootMotion feet_;
  long global_steps_ = 0;  // env steps since the env was made (the curriculum's clock; saved)
  double time_ = 0, next_command_s_ = 0, phase_ = 0;
  bool moving_ = false, arm_playing_ = false, fill_history_ = false;
  double command_[kNumCommands] = {};
  int arm_clip_ = 0;
  double arm_frame_ = 0;
  double torso_rpy_[3] = {};
  double ref_inputs_[kAmoInputs] = {1e9};  // the module's inputs when lower_ref_ was computed (saved)
  EpisodeRecord record_;
  int student_ = -1, history_term_ = -1, proprio_offset_ = 0;
};

class AmoTask : public Task {
 public:
  explicit AmoTask(std::shared_ptr<AmoShared> shared) : shared_(std::move(shared)) {
    robot_ = shared_->robot;
    layout_ = shared_->obs.layout;
    spec_ = shared_->spec;
  }
  std::string name() const override { return "amo"; }
  std::unique_ptr<TaskEnv> MakeEnv(uint64_t seed, int env_index) const override {
    return std::make_unique<AmoEnv>(shared_, seed, env_index);
  }
  bool copies_model() const override { return shared_->config.dr.ModifiesModel(); }
  TaskPolicyFields PolicyFields(const std::string& group) const override {
    TaskPolicyFields f;
    f.action = "targets of the 15 lower-body joints (robot joints 0..14): q* = default_pose + " +
               std::to_string(shared_->config.action_scale) +
               " x action, clipped to +-action_clip; the arms are PD-tracked to their own targets";
    f.action_clip = shared_->config.action_clip;
    f.amo_module = shared_->config.module;
    layout_.DescribeGroup(group, &f);
    return f;
  }
  std::string ActionText() const override {
    return "actions: 15 floats, lower-body joint targets q* = default_pose + " +
           std::to_string(shared_->config.action_scale) + " x action (joints 0..14); arms PD-tracked";
  }
  void set_time_parts(bool on) override { shared_->time_parts = on; }

 private:
  std::shared_ptr<AmoShared> shared_;
};

ArmFrames LoadArmFrames(const std::vector<std::string>& paths, const RobotConfig& rc) {
  ArmFrames a;
  const int nj = static_cast<int>(rc.joint_names.size());
  a.arms = nj - kLower;
  for (const std::string& path : paths) {
    const MotionDataset ds = ReadDataset(path);
    if (ds.joint_names != rc.joint_names)
      throw Error(path + ": its joints are not the robot's: arm targets need the robot's joint order");
    for (const MotionClip& c : ds.clips) {
      const int n = static_cast<int>(c.joint_pos.size() / nj);
      if (n == 0) continue;
      a.clip_begin.push_back(a.frames());
      for (int f = 0; f < n; ++f)
        a.q.insert(a.q.end(), c.joint_pos.begin() + f * nj + kLower, c.joint_pos.begin() + (f + 1) * nj);
      a.clip_end.push_back(a.frames());
      a.fps.push_back(c.fps);
    }
    if (a.clip_begin.empty()) throw Error(path + ": no frames to play arm targets from (the dataset is empty)");
  }
  return a;
}

}  // namespace

std::shared_ptr<Task> MakeAmoTask(const Config& config, const TaskOptions& options) {
  auto s = std::make_shared<AmoShared>();
  s->config = ParseAmoTaskConfig(config);
  AmoTaskConfig& c = s->config;
  if (!options.randomize) {
    c.dr.DisableAll();
    c.noise = false;
  }
  s->evaluation = options.evaluation;
  s->robot = Robot::Load(c.robot);
  s->randomizer = std::make_unique<Randomizer>(c.dr, *s->robot);
  const RobotConfig& rc = c.robot;
  for (const char* name : kAmoArmInputJoints) {
    const auto it = std::find(rc.joint_names.begin(), rc.joint_names.end(), name);
    if (it == rc.joint_names.end() || it - rc.joint_names.begin() < kLower)
      throw Error(config.source() + ": AMO's module takes the arm joint " + name + ", which the robot does not have");
    s->arm_inputs.push_back(static_cast<int>(it - rc.joint_names.begin()));
  }
  if (options.load_motions) {
    if (!c.module.empty()) {
      s->module = AmoModule::Load(c.module);
      for (int j = 0; j < kLower; ++j)
        if (s->module->output_names()[j] != rc.joint_names[j])
          throw Error(c.module + ": output " + std::to_string(j) + " is " + s->module->output_names()[j] +
                      ", the robot's joint " + std::to_string(j) + " is " + rc.joint_names[j]);
    }
    s->arms = LoadArmFrames(options.datasets ? *options.datasets : c.arm_motions, rc);
  }
  const int nj = s->robot->num_joints();
  const bool amo = !c.module.empty();
  s->spec.action_dim = kLower;
  s->spec.info_names = MakeInfoNames(&s->episode, &s->info);
  s->obs = MakeAmoObs(c, nj, static_cast<int>(s->robot->feet().size()), amo, &s->proprio_dim);
  for (const ObsGroup& g : s->obs.layout.groups) s->spec.obs_groups.push_back({g.name, g.dim, {}});
  return std::make_shared<AmoTask>(s);
}

}  // namespace mimicpool
