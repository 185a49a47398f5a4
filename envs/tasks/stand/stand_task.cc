#include "envs/tasks/stand/stand_task.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/common/seed.h"
#include "envs/common/state_archive.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/robot_sim.h"
#include "envs/tasks/episode_record.h"
#include "envs/tasks/fall_terms.h"
#include "envs/tasks/terms.h"

namespace mimicpool {
namespace {

struct StandInputs;

// Parameters of the reward terms: exp(-scale x error).
struct StandRewardParams {
  double pose_scale = 2.0;      // sum of squared joint errors (rad^2)
  double upright_scale = 10.0;  // roll^2 + pitch^2 (rad^2)
  double height_scale = 100.0;  // (root z - robot.root_height)^2 (m^2)
};

struct StandConfig {
  RobotConfig robot;
  double max_episode_s = 10.0, action_clip = 10.0;
  double reset_joint_noise = 0.05;  // rad, uniform +-
  StandRewardParams rewards;
  std::vector<WeightedTerm<StandInputs>> reward_terms;
  double min_height = 0.5;  // m: the episode ends (fell) below it
  DrConfig dr;
};

// What the terms read of one env after a control step.
struct StandInputs {
  const RobotState& s;
  const StandConfig& c;
  const std::vector<double>& action;  // as applied
  const std::vector<double>& action_prev;
};

double PoseErrorSq(const RobotState& s, const RobotConfig& rc) {
  double pose = 0;
  for (size_t j = 0; j < s.q.size(); ++j) pose += std::pow(s.q[j] - rc.default_pose[j], 2);
  return pose;
}
double Pose(const StandInputs& in) { return std::exp(-in.c.rewards.pose_scale * PoseErrorSq(in.s, in.c.robot)); }
double Upright(const StandInputs& in) {
  return std::exp(-in.c.rewards.upright_scale * (in.s.rpy[0] * in.s.rpy[0] + in.s.rpy[1] * in.s.rpy[1]));
}
double Height(const StandInputs& in) {
  return std::exp(-in.c.rewards.height_scale * std::pow(in.s.root_pos[2] - in.c.robot.root_height, 2));
}
double ActionRate(const StandInputs& in) {
  double rate = 0;
  for (size_t j = 0; j < in.action.size(); ++j) rate += std::pow(in.action[j] - in.action_prev[j], 2);
  return rate;
}
// The rew/ names in this order.
const std::vector<RewardTerm<StandInputs, StandRewardParams>> kStandRewards = {
    {"pose", Pose, 1.0, {{"pose_scale", &StandRewardParams::pose_scale}}},
    {"upright", Upright, 0.5, {{"upright_scale", &StandRewardParams::upright_scale}}},
    {"height", Height, 0.5, {{"height_scale", &StandRewardParams::height_scale}}},
    {"action_rate", ActionRate, -0.01, {}},
};


StandConfig ParseStandConfig(const Config& config) {
  StandConfig c;
  c.robot = ParseRobotConfig(config);
  const ConfigSection t = config.Section("task");
  c.max_episode_s = t.GetDouble("max_episode_s", c.max_episode_s);
  c.action_clip = t.GetDouble("action_clip", c.action_clip);
  if (!(c.action_clip > 0) || !std::isfinite(c.action_clip))
    throw Error(t.Where("action_clip") + ": expected a finite value > 0 (policy units)");
  c.reset_joint_noise = t.GetDouble("reset_joint_noise", c.reset_joint_noise);
  if (!(c.max_episode_s > 0)) throw Error(t.Where("max_episode_s") + ": expected seconds > 0");
  c.reward_terms = ReadRewardTerms(kStandRewards, config.Section("rewards"), &c.rewards);
  c.min_height = config.Section("termination").GetDouble("min_height", c.min_height);
  c.dr = ParseDrConfig(config.Section("domain_randomization"));
  if (c.dr.scheduled())
    throw Error(config.Section("domain_randomization").Where("scale") +
                ": the stand task has no training clock for a randomisation curriculum; expected [1, 1, 0, 0]");
  return c;
}

// What the observation writers read of one env.
struct StandSource {
  const RobotConfig* robot = nullptr;
  const RobotState* state = nullptr;
  const std::vector<double>* action = nullptr;  // as applied
};
void BaseAngVel(const StandSource& s, ObsOut& out) {
  for (double v : s.state->ang_vel_b) out.Put(v);
}
void BaseRollPitch(const StandSource& s, ObsOut& out) {
  out.Put(s.state->rpy[0]);
  out.Put(s.state->rpy[1]);
}
void JointPos(const StandSource& s, ObsOut& out) {
  for (size_t j = 0; j < s.state->q.size(); ++j) out.Put(s.state->q[j] - s.robot->default_pose[j]);
}
void JointVel(const StandSource& s, ObsOut& out) {
  for (double v : s.state->qd) out.Put(v);
}
void LastAction(const StandSource& s, ObsOut& out) {
  for (double v : *s.action) out.Put(v);
}

struct StandShared {
  StandConfig config;
  ObsWriters<StandSource> obs;
  std::shared_ptr<const Robot> robot;
  std::unique_ptr<Randomizer> randomizer;
  EnvSpec spec;
  EpisodeSlots episode;  // info slots
  int info_pose_error = -1;
  bool time_parts = false;
};

class StandEnv : public TaskEnv {
 public:
  StandEnv(std::shared_ptr<const StandShared> shared, uint64_t seed, int env_index)
      : shared_(std::move(shared)),
        cfg_(shared_->config),
        env_index_(env_index),
        rng_(MixSeed(seed, static_cast<uint64_t>(env_index))),
        sim_(*shared_->robot, SimOptionsFor(cfg_.dr, cfg_.action_clip)) {
    sim_.SizeState(&state_);
    prev_action_.assign(shared_->robot->num_joints(), 0.0);
    src_ = {&cfg_.robot, &state_, &action_};
    shared_->randomizer->InitPushes(rng_, cfg_.robot.control_dt(), &pushes_);
  }
  const mjModel* model() const override { return sim_.model(); }
  const mjData* data() const override { return sim_.data(); }
  void Reset(const StepSlot& slot) override {
    StartEpisode();
    *slot.reward = 0;
    *slot.terminated = *slot.truncated = 0;
    std::fill(slot.info, slot.info + shared_->spec.info_names.size(), 0.f);
    WriteObservation(slot.obs[0]);
  }
  void Step(const float* raw, const StepSlot& slot) override {
    const double dt = cfg_.robot.control_dt();
    prev_action_ = action_;
    sim_.ProcessAction(raw, &action_);
    shared_->randomizer->StepPushes(rng_, dt, sim_.root_dof(), sim_.data(), &pushes_);
    const bool ok = sim_.Step(action_, nullptr, nullptr);
    Randomizer::EndPushStep(&pushes_);
    ++record_.steps;
    float* info = slot.info;
    std::fill(info, info + shared_->spec.info_names.size(), 0.f);
    double reward = 0;
    StepEnd end;
    if (ok) {
      sim_.ReadState(&state_);
      const StandInputs in{state_, cfg_, action_, prev_action_};
      reward = AddRewardTerms(cfg_.reward_terms, in, dt, &record_.terms);
      info[shared_->info_pose_error] = static_cast<float>(std::sqrt(PoseErrorSq(state_, cfg_.robot) / state_.q.size()));
      const FallInputs fall{state_.root_pos[2], state_.torso_contact, cfg_.min_height, record_.steps, dt,
                            cfg_.max_episode_s};
      end = CheckTerminations(FallTerminations(), fall, false);
    }
    if (record_.EndStep(shared_->episode, ok, end, reward, &physics_resets_, slot).ended()) StartEpisode();
    WriteObservation(slot.obs[0]);
  }
  std::string SaveState() const override {
    return SaveEnvState(rng_, [this](StateArchive& ar) { const_cast<StandEnv*>(this)->Serialize(ar); });
  }
  void LoadState(const std::string& state) override {
    LoadEnvState(state, env_index_, &rng_, [this](StateArchive& ar) { Serialize(ar); });
    const size_t nj = shared_->robot->num_joints();
    if (action_.size() != nj || prev_action_.size() != nj || dr_.kp_scale.size() != nj)
      throw Error("env " + std::to_string(env_index_) +
                  " state: sizes differ from this task config (saved with another config?)");
    shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
    sim_.set_delay_substeps(dr_.delay_substeps);
    sim_.RestoreDerived();
    sim_.ReadState(&state_);
  }

 private:
  void Serialize(StateArchive& ar) {
    sim_.SerializePhysics(ar);
    sim_.SerializeActions(ar);
    ar.Value(record_.steps);
    ar.Value(record_.episode_return);
    ar.Vector(record_.terms);
    ar.Vector(action_);
    ar.Vector(prev_action_);
    SerializePushState(ar, pushes_);
    SerializeDrSample(ar, dr_, cfg_.dr.foot_geometry.enabled);
    ar.Value(physics_resets_);
  }
  void StartEpisode() {
    const Robot& robot = *shared_->robot;
    dr_ = shared_->randomizer->Sample(rng_);
    shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
    sim_.set_delay_substeps(dr_.delay_substeps);
    mjData* d = sim_.data();
    robot.SetDefaultState(d);
    for (int j = 0; j < robot.num_joints(); ++j)
      d->qpos[robot.qpos_adr()[j]] += UniformNoise(rng_, cfg_.reset_joint_noise);
    sim_.FinishReset();
    shared_->randomizer->ApplyHandForces(pushes_, d);
    sim_.ReadState(&state_);
    action_.assign(robot.num_joints(), 0.0);
    prev_action_ = action_;
    record_.Start(static_cast<int>(kStandRewards.size()));
  }
  void WriteObservation(float* out) {
    shared_->obs.WriteGroup(
        0, src_, false, [](double) { return 0.0; }, [](int) {}, &scratch_, out);
  }

  std::shared_ptr<const StandShared> shared_;
  const StandConfig& cfg_;
  int env_index_;
  std::mt19937_64 rng_;
  RobotSim sim_;
  RobotState state_;
  PushState pushes_;
  DrSample dr_;
  std::vector<double> action_, prev_action_;
  StandSource src_;
  std::vector<double> scratch_;
  EpisodeRecord record_;
};

class StandTask : public Task {
 public:
  explicit StandTask(std::shared_ptr<StandShared> shared) : shared_(std::move(shared)) {
    robot_ = shared_->robot;
    layout_ = shared_->obs.layout;
    spec_ = shared_->spec;
  }
  std::string name() const override { return "stand"; }
  std::unique_ptr<TaskEnv> MakeEnv(uint64_t seed, int env_index) const override {
    return std::make_unique<StandEnv>(shared_, seed, env_index);
  }
  bool copies_model() const override { return shared_->config.dr.ModifiesModel(); }
  TaskPolicyFields PolicyFields(const std::string& group) const override {
    TaskPolicyFields f;
    f.action = "joint targets q* = default_pose + action_scale * action, robot joint order, clipped to +-action_clip";
    f.action_clip = shared_->config.action_clip;
    layout_.DescribeGroup(group, &f);
    return f;
  }
  std::string ActionText() const override {
    return "actions: " + std::to_string(robot_->num_joints()) + " floats, joint targets q* = default_pose + " +
           std::to_string(shared_->config.robot.action_scale) + " x action";
  }
  void set_time_parts(bool on) override { shared_->time_parts = on; }

 private:
  std::shared_ptr<StandShared> shared_;
};

}  // namespace

std::shared_ptr<Task> MakeStandTask(const Config& config, const TaskOptions& options) {
  auto s = std::make_shared<StandShared>();
  s->config = ParseStandConfig(config);
  if (!options.randomize) s->config.dr.DisableAll();
  s->robot = Robot::Load(s->config.robot);
  s->randomizer = std::make_unique<Randomizer>(s->config.dr, *s->robot);
  s->spec.action_dim = s->robot->num_joints();
  InfoNames info;
  s->episode.AddEpisode(&info);
  s->episode.AddPhysicsReset(&info);
  s->info_pose_error = info.Add("step/pose_error_rad");
  s->episode.AddRewards(TermNames(kStandRewards), &info);
  s->episode.AddFailures(FailureNames(FallTerminations()), &info);
  s->spec.info_names = info.names;
  const int nj = s->robot->num_joints();
  s->obs.AddGroup("policy",
                  {{{"base_ang_vel", 3, 0.25, 0.0, "root angular velocity, root frame (rad/s)"}, BaseAngVel},
                   {{"base_roll_pitch", 2, 1.0, 0.0, "root roll, pitch (rad)"}, BaseRollPitch},
                   {{"joint_pos", nj, 1.0, 0.0, "q - q_default (rad), robot joint order"}, JointPos},
                   {{"joint_vel", nj, 0.05, 0.0, "qdot (rad/s)"}, JointVel},
                   {{"last_action", nj, 1.0, 0.0, "previous action"}, LastAction}},
                  false, "actor and critic");
  for (const ObsGroup& g : s->obs.layout.groups) s->spec.obs_groups.push_back({g.name, g.dim, {}});
  return std::make_shared<StandTask>(s);
}

}  // namespace mimicpool
