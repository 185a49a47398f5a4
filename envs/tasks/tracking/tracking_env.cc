#include "envs/tasks/tracking/tracking_env.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/common/seed.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_mirror.h"

namespace mimicpool {
namespace {

// Key points relative to the root, rotated into the root's heading (yaw-only) frame.
void RelativeToHeading(const double* root_pos, const double* root_quat, const std::vector<double>& w,
                       std::vector<double>* rel) {
  double heading[4];
  quat::Heading(root_quat, heading);
  rel->resize(w.size());
  for (size_t k = 0; k < w.size() / 3; ++k) {
    const double d[3] = {w[3 * k] - root_pos[0], w[3 * k + 1] - root_pos[1], w[3 * k + 2] - root_pos[2]};
    quat::RotateInverse(heading, d, &(*rel)[3 * k]);
  }
}

// Adds the wall time since `t0` to `*acc` when timing is on.
class PartTimer {
 public:
  PartTimer(bool on, double* acc) : on_(on), acc_(acc) {
    if (on_) t0_ = std::chrono::steady_clock::now();
  }
  ~PartTimer() {
    if (on_) *acc_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

 private:
  bool on_;
  double* acc_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace

std::shared_ptr<TrackingShared> MakeTrackingShared(const TrackingConfig& config, std::shared_ptr<MotionLibrary> motions,
                                                   bool load_motions) {
  auto s = std::make_shared<TrackingShared>();
  s->config = config;
  s->robot = Robot::Load(config.robot);
  if (!motions && !load_motions) {
    MotionLibraryOptions mo;
    mo.kinematics.fps = 1.0 / config.robot.control_dt();
    motions = std::make_shared<MotionLibrary>(s->robot, std::vector<MotionDataset>{}, mo);
  }
  if (!motions) {
    if (config.datasets.empty()) throw Error("task config: motion.datasets is empty; name at least one dataset (.h5)");
    MotionLibraryOptions mo;
    mo.kinematics.fps = 1.0 / config.robot.control_dt();
    mo.kinematics.velocity_smoothing = config.velocity_smoothing;
    mo.splits = config.splits;
    mo.share_dir = ResolveShareDir(config.share_dir);
    motions = MotionLibrary::Load(s->robot, config.datasets, mo);
  }
  if (std::abs(motions->fps() * config.robot.control_dt() - 1.0) > 1e-9)
    throw Error("motion library rate " + std::to_string(motions->fps()) + " Hz differs from the control rate " +
                std::to_string(1.0 / config.robot.control_dt()) + " Hz");
  s->motions = std::move(motions);
  s->motions->ConfigureSegments(config.segments);
  s->randomizer = std::make_unique<Randomizer>(config.dr, *s->robot);
  const int nj = s->robot->num_joints();
  s->obs = MakeTrackingObs(config, static_cast<int>(s->robot->key_points().size()), DrObservationDim(nj));
  for (size_t g = 0; g < s->obs.layout.groups.size(); ++g)
    s->spec.obs_groups.push_back({s->obs.layout.groups[g].name, s->obs.layout.groups[g].dim,
                                  g < s->obs.mirrors.size() ? s->obs.mirrors[g] : SignedPermutation{}});
  s->spec.action_dim = nj;
  // A fixed joint whose mirror is not fixed makes the two sides different robots: no mirror then.
  const RobotMirror mirror = MakeRobotMirror(config.robot);
  std::string& why = s->spec.no_mirror_reason;
  if (mirror.empty())
    why = !config.robot.mirror_unusable.empty() ? config.robot.mirror_unusable
                                                : "the robot config has no robot.mirror_joints, mirror_signs, "
                                                  "mirror_key_points and mirror_feet";
  const auto& names = config.robot.joint_names;
  for (const std::string& j : config.fixed_joints) {
    const int i = static_cast<int>(std::find(names.begin(), names.end(), j) - names.begin());
    const std::string& other = names[mirror.empty() ? i : mirror.joints.index[i]];
    if (why.empty() &&
        std::find(config.fixed_joints.begin(), config.fixed_joints.end(), other) == config.fixed_joints.end())
      why = "task.fixed_joints holds " + j + " but not its mirror " + other;
  }
  if (why.empty()) {
    s->spec.action_mirror = mirror.joints;
  } else {
    for (ObsGroupSpec& g : s->spec.obs_groups) g.mirror = {};
  }
  InfoNames info;
  s->episode.AddEpisode(&info);
  s->info_progress = info.Add("episode_progress");
  s->info_clip = info.Add("clip");
  s->episode.AddPhysicsReset(&info);
  s->info_body_error = info.Add("step/body_error_m");
  s->info_hand_push = info.Add("hand_push_active");
  s->episode.AddRewards(TermNames(RewardTable()), &info);
  s->episode.AddFailures(FailureNames(TerminationTable()), &info);
  s->info_eval0 = static_cast<int>(info.names.size());
  for (const char* n : EvalSums::kNames) info.Add(std::string("eval/") + n);
  s->info_eval_body0 = static_cast<int>(info.names.size());
  const mjModel* m = s->robot->model();
  for (int b = 1; b < m->nbody; ++b) {
    const char* name = mj_id2name(m, mjOBJ_BODY, b);
    info.Add(std::string("eval_body/") + (name ? name : "body" + std::to_string(b)));
  }
  s->spec.info_names = info.names;
  return s;
}

TrackingEnv::TrackingEnv(std::shared_ptr<TrackingShared> shared, uint64_t seed, int env_index)
    : shared_(std::move(shared)),
      robot_(*shared_->robot),
      cfg_(shared_->config),
      env_index_(env_index),
      rng_(MixSeed(seed, static_cast<uint64_t>(env_index))),
      sim_(robot_, SimOptionsFor(cfg_.dr, cfg_.action_clip, cfg_.fixed_joints)) {
  const int nj = robot_.num_joints(), nf = static_cast<int>(robot_.feet().size());
  frame_ = shared_->motions->MakeFrame();
  sim_.SizeState(&state_);
  state_.qd_prev.assign(nj, 0);
  state_.action.assign(nj, 0);
  state_.action_prev.assign(nj, 0);
  state_.foot_speed_xy.assign(nf, 0);
  state_.foot_air_time_at_touchdown.assign(nf, 0);
  state_.foot_lowest_z.assign(nf, 0);
  record_.Start(static_cast<int>(RewardTable().size()));
  history_.assign(static_cast<size_t>(cfg_.obs.history) * shared_->obs.proprio_dim, 0.0);
  feet_.Size(nf);
  torque_noise_.assign(nj, 0);
  // Observation writers read this env's state through obs_src_.
  obs_src_.cfg = &cfg_;
  obs_src_.state = &state_;
  obs_src_.last_action = &state_.action;  // the policy's action (not the residual's full target)
  obs_src_.history = &history_;
  obs_src_.dr = &dr_;
  obs_src_.time = &time_;
  obs_src_.reference = [this](double t, unsigned fields) -> const ReferenceState& {
    return ReadReference(t, &scratch_ref_, fields);
  };
  int widest = 0;
  for (const ObsGroup& g : shared_->obs.layout.groups)
    for (const ObsTerm& t : g.terms) widest = std::max(widest, t.dim);
  obs_scratch_.assign(widest, 0.0);
  student_group_ = shared_->spec.GroupIndex("student");
  if (student_group_ >= 0) {
    const ObsGroup& g = shared_->obs.layout.groups[student_group_];
    for (size_t k = 0; k < g.terms.size(); ++k)
      if (g.terms[k].name == "proprio_history") history_term_ = static_cast<int>(k);
    student_proprio_offset_ = g.Offset("base_ang_vel");
  }
  shared_->randomizer->InitPushes(rng_, cfg_.robot.control_dt(), &pushes_);
}

double TrackingEnv::Noise(double amplitude) { return UniformNoise(rng_, amplitude); }

const ReferenceState& TrackingEnv::ReadReference(double t, ReferenceState* r, unsigned fields) const {
  const MotionLibrary& lib = *shared_->motions;
  lib.Query(clip_, t, &frame_, fields);
  if (fields & kRoot) {
    std::memcpy(r->root_pos, frame_.root_pos, sizeof r->root_pos);
    std::memcpy(r->root_quat, frame_.root_quat, sizeof r->root_quat);
    quat::RotateInverse(r->root_quat, frame_.root_lin_vel_w, r->lin_vel_b);
    quat::RotateInverse(r->root_quat, frame_.root_ang_vel_w, r->ang_vel_b);
  }
  if (fields & kJoints) r->q = frame_.joint_pos;
  if (fields & kJointVel) r->qd = frame_.joint_vel;
  if (fields & kPoints) {
    r->point_w = frame_.point_pos_w;
    RelativeToHeading(r->root_pos, r->root_quat, r->point_w, &r->point_rel);
    r->foot_lowest_z = frame_.foot_lowest_z;
  }
  if (fields & kBodies) r->body_w = frame_.body_pos_w;
  return *r;
}

bool TrackingEnv::ReferenceQpos(std::vector<double>* qpos) const {
  const mjModel* m = sim_.model();
  qpos->assign(m->qpos0, m->qpos0 + m->nq);  // joints outside the robot's list keep their rest pose
  for (int k = 0; k < 3; ++k) (*qpos)[sim_.root_qpos() + k] = ref_.root_pos[k];
  for (int k = 0; k < 4; ++k) (*qpos)[sim_.root_qpos() + 3 + k] = ref_.root_quat[k];
  for (int j = 0; j < robot_.num_joints(); ++j) (*qpos)[robot_.qpos_adr()[j]] = ref_.q[j];
  return true;
}

void TrackingEnv::StartEpisode() {
  MotionLibrary& lib = *shared_->motions;
  const bool eval = cfg_.eval_mode();
  // The clip and start time are drawn even when queued, so a queued episode leaves the RNG stream as
  // a sampled one would.
  const int sampled = lib.SampleClip(rng_);
  const double u = Uniform01(rng_);
  const bool queued = queued_clip_ >= 0;
  clip_ = queued ? queued_clip_ : sampled;
  queued_clip_ = -1;
  const double duration = lib.duration(clip_);
  // Training starts at a sampled time, leaving at least a second of the clip; evaluation at frame 0.
  start_time_ = queued ? std::clamp(queued_time_, 0.0, duration) : eval ? 0.0 : lib.SampleStart(clip_, u);
  time_ = start_time_;
  record_.Start(static_cast<int>(RewardTable().size()));

  dr_ = shared_->randomizer->Sample(rng_, DrShare());
  shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
  sim_.set_delay_substeps(dr_.delay_substeps);

  ReadReference(time_, &ref_, kAllFields);
  double root_pos[3] = {frame_.root_pos[0], frame_.root_pos[1], frame_.root_pos[2]};
  root_pos[2] += eval ? 0.0 : cfg_.rsi_height_offset;
  const std::function<double()> joint_noise = [this] { return Noise(cfg_.rsi_joint_noise); };
  sim_.StartAt(root_pos, frame_.root_quat, frame_.root_lin_vel_w, frame_.root_ang_vel_w, frame_.joint_pos,
               frame_.joint_vel, eval ? nullptr : &joint_noise);
  mjData* d = sim_.data();

  std::fill(state_.action.begin(), state_.action.end(), 0.0);
  std::fill(state_.action_prev.begin(), state_.action_prev.end(), 0.0);
  ReadState();
  state_.qd_prev = state_.qd;
  if (eval) {
    eval_.Start(state_.body_w, ref_.body_w, static_cast<size_t>(robot_.root_body() - 1));  // body_w starts at body 1
  }
  feet_.Start(robot_, d);
  state_.foot_speed_xy.assign(robot_.feet().size(), 0.0);
  // The history starts filled with the first frame as fed (written by the next WriteObservations, within
  // the same step, so the flag never needs saving).
  fill_history_ = true;
  shared_->randomizer->ApplyHandForces(pushes_, d);  // an active hand push continues into the new episode
}

void TrackingEnv::ReadState() {
  sim_.ReadState(&state_);
  RelativeToHeading(state_.root_pos, state_.root_quat, state_.point_w, &state_.point_rel);
}

void TrackingEnv::WriteGroup(int g, float* row) {
  const ObsGroup& group = shared_->obs.layout.groups[g];
  const auto fill_history = [&](int term) {
    if (!fill_history_ || g != student_group_ || term != history_term_) return;
    // The history starts filled with the episode's first proprio frame as fed (written just before).
    const int pd = shared_->obs.proprio_dim;
    for (size_t i = 0; i < history_.size(); ++i) history_[i] = row[student_proprio_offset_ + i % pd];
  };
  shared_->obs.WriteGroup(
      g, obs_src_, group.noisy && cfg_.obs.noise, [this](double amplitude) { return Noise(amplitude); }, fill_history,
      &obs_scratch_, row);
}

void TrackingEnv::WriteObservations(const StepSlot& slot) {
  for (size_t g = 0; g < slot.obs.size(); ++g) WriteGroup(static_cast<int>(g), slot.obs[g]);
  fill_history_ = false;
  // The current frame joins the history for the next step (oldest first).
  const int h = cfg_.obs.history, pd = shared_->obs.proprio_dim;
  if (h > 0 && student_group_ >= 0) {
    const float* proprio = slot.obs[student_group_] + student_proprio_offset_;
    std::copy(history_.begin() + pd, history_.end(), history_.begin());
    for (int i = 0; i < pd; ++i) history_[(h - 1) * pd + i] = proprio[i];
  }
}

// Held over the step's physics: toward the reference root at the step's end, from the state at its start.
void TrackingEnv::ApplyRootAssist(double dt) {
  const double scale = cfg_.assist.scale.At(train_steps_);
  double* wrench = sim_.data()->xfrc_applied + 6 * robot_.root_body();
  if (scale <= 0) {
    std::fill(wrench, wrench + 6, 0.0);
    return;
  }
  ReadReference(time_ + dt, &scratch_ref_, kRoot);  // frame_ keeps the world-frame velocities
  double ang_vel_w[3];
  mju_rotVecQuat(ang_vel_w, state_.ang_vel_b, state_.root_quat);
  const RootMotion robot{state_.root_pos, state_.root_quat, state_.lin_vel_w, ang_vel_w};
  const RootMotion reference{frame_.root_pos, frame_.root_quat, frame_.root_lin_vel_w, frame_.root_ang_vel_w};
  RootAssistWrench(cfg_.assist, scale, robot, reference, wrench);
}

// The randomisation curriculum's share: by the env's training steps; evaluation takes the schedule's end.
double TrackingEnv::DrShare() const { return cfg_.eval_mode() ? cfg_.dr.scale.end : cfg_.dr.scale.At(train_steps_); }

void TrackingEnv::Reset(const StepSlot& slot) {
  StartEpisode();
  *slot.reward = 0;
  *slot.terminated = 0;
  *slot.truncated = 0;
  std::fill(slot.info, slot.info + shared_->spec.info_names.size(), 0.f);
  WriteObservations(slot);
}

// This step's PD target from the policy's action (in residual mode, plus the reference pose it ends at).
void TrackingEnv::ApplyAction(const float* action, double dt) {
  const int nj = robot_.num_joints();
  sim_.ProcessAction(action, &action_);
  state_.action_prev = state_.action;
  state_.action = action_;
  state_.qd_prev = state_.qd;
  if (cfg_.residual_actions()) {
    // The same PD target in the simulator's default-pose form: the reference frame this step ends at is
    // folded into the action, so the control delay holds back the whole target.
    const ReferenceState& next = ReadReference(time_ + dt + cfg_.action_lead_s, &scratch_ref_, kJoints);
    for (int j = 0; j < nj; ++j)
      if (!sim_.fixed(j)) action_[j] += (next.q[j] - cfg_.robot.default_pose[j]) / cfg_.robot.action_scale;
  }
}

// Pushes (the base gets a velocity kick; the hands get a force held over a sampled duration) and the root
// assist. Returns whether a hand push acts during this step's physics.
bool TrackingEnv::ApplyExternalForces(double dt, double share) {
  shared_->randomizer->StepPushes(rng_, dt, sim_.root_dof(), sim_.data(), &pushes_, share);
  const bool hand_pushed = pushes_.hand_active();
  if (cfg_.assist.enabled() && !cfg_.eval_mode()) ApplyRootAssist(dt);
  return hand_pushed;
}

// The physics of one control step, with this step's torque noise; false on a blow-up.
bool TrackingEnv::Simulate(double share) {
  PartTimer timer(shared_->time_parts, &times_.physics);
  const int nj = robot_.num_joints();
  const bool noise = cfg_.dr.torque_noise.enabled;
  if (noise)
    for (int j = 0; j < nj; ++j)
      torque_noise_[j] = Noise(share * cfg_.dr.torque_noise.high * sim_.gains().torque_limit[j]);
  return sim_.Step(action_, noise ? torque_noise_.data() : nullptr, shared_->time_parts ? &times_.mj_step : nullptr);
}

// The robot's state at the step's end (with foot speeds, lowest points and air times) and the reference's.
void TrackingEnv::UpdateState(double dt) {
  ReadState();
  const mjData* d = sim_.data();
  feet_.Step(robot_, d, state_.foot_contact, dt);
  state_.foot_speed_xy = feet_.speed_xy;
  state_.foot_air_time_at_touchdown = feet_.air_time_at_touchdown;
  for (size_t f = 0; f < robot_.feet().size(); ++f) state_.foot_lowest_z[f] = robot_.FootLowestZ(d, static_cast<int>(f));
  ReadReference(time_, &ref_, kAllFields);
}

// This step's reward: the weighted terms of the reward table, each also added to its episode sum.
double TrackingEnv::AddRewardTerms(double dt) {
  const RewardInputs in{
      state_, ref_, cfg_.rewards, robot_.range_low(), robot_.range_high(), sim_.gains().torque_limit, dt};
  return mimicpool::AddRewardTerms(cfg_.reward_terms, in, dt, &record_.terms);
}

// What ends the episode at this step: a failure of the termination table or a time limit (the clip's end, or
// in training its step cap). Evaluation records the frame.
StepEnd TrackingEnv::CheckEnd(double dt) {
  const bool eval = cfg_.eval_mode();
  const TerminationInputs in{state_,
                             ref_,
                             cfg_.termination,
                             eval,
                             time_,
                             shared_->motions->duration(clip_),
                             record_.steps,
                             static_cast<int>(std::lround(cfg_.max_episode_s / dt))};
  const StepEnd end = CheckTerminations(TerminationTable(), in, eval);
  if (eval)
    eval_.AddFrame(state_.body_w, ref_.body_w, state_.action, state_.action_prev, cfg_.robot.action_scale,
                   end.reason >= 0);
  return end;
}

// Writes the ending episode's own figures (the record wrote the common ones) and queues its motion-library
// report for AfterStep. `physics_ok`: the step's physics did not blow up (a non-finite reward ended it).
void TrackingEnv::FinishEpisode(StepEnd end, bool physics_ok, float* info) {
  // Progress through the part of the clip this episode could reach (a step cap on a long clip is not a
  // failure to track it).
  const double max_s = cfg_.eval_mode() ? 1e30 : cfg_.max_episode_s;
  const double reachable = std::min(shared_->motions->duration(clip_), start_time_ + max_s);
  const double fraction = reachable - start_time_ > 1e-9 ? (time_ - start_time_) / (reachable - start_time_) : 1.0;
  info[shared_->info_progress] = static_cast<float>(std::min(1.0, fraction));
  info[shared_->info_clip] = static_cast<float>(clip_);
  if (cfg_.eval_mode()) {
    if (end.reason == shared_->episode.physics_reason())
      eval_.MarkFailed(physics_ok ? eval_.frame() : eval_.frame() + 1);  // a bad reward: that frame was counted
    eval_.sums().Write(info + shared_->info_eval0);
    const std::vector<double>& body = eval_.body_error_sums();
    for (size_t b = 0; b < body.size(); ++b) info[shared_->info_eval_body0 + b] = static_cast<float>(body[b]);
  }
  pending_clip_ = clip_;
  pending_fraction_ = std::min(1.0, fraction);
  pending_fail_time_ = end.reason >= 0 ? time_ : -1.0;
}

void TrackingEnv::Step(const float* action, const StepSlot& slot) {
  const double dt = cfg_.robot.control_dt();
  ApplyAction(action, dt);
  const double share = DrShare();
  const bool hand_pushed = ApplyExternalForces(dt, share);
  if (!cfg_.eval_mode()) ++train_steps_;
  const bool ok = Simulate(share);
  Randomizer::EndPushStep(&pushes_);
  time_ += dt;
  ++record_.steps;

  float* info = slot.info;
  std::fill(info, info + shared_->spec.info_names.size(), 0.f);
  StepEnd end;
  double reward = 0;
  if (ok) {
    PartTimer timer(shared_->time_parts, &times_.rewards);
    UpdateState(dt);
    reward = AddRewardTerms(dt);
    info[shared_->info_body_error] = static_cast<float>(MeanBodyError(state_.body_w, ref_.body_w));
    end = CheckEnd(dt);
  }
  // A blow-up (or a non-finite reward) never reaches the batch: the record counts it and the env restarts.
  end = record_.EndStep(shared_->episode, ok, end, reward, &physics_resets_, slot);
  info[shared_->info_hand_push] = hand_pushed ? 1.f : 0.f;
  if (end.ended()) {
    FinishEpisode(end, ok, info);
    PartTimer timer(shared_->time_parts, &times_.resets);
    StartEpisode();
  }
  PartTimer timer(shared_->time_parts, &times_.observations);
  WriteObservations(slot);
}

void TrackingEnv::AfterStep() {
  if (pending_clip_ >= 0 && !cfg_.eval_mode())
    shared_->motions->ReportEpisode(pending_clip_, pending_fraction_, pending_fail_time_);
  pending_clip_ = -1;
}

}  // namespace mimicpool
