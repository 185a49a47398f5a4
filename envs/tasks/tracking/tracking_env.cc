#include "envs/tasks/tracking/tracking_env.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"
#include "envs/common/seed.h"
#include "envs/core/env_pool.h"
#include "envs/mujoco/quat.h"

namespace mimicpool {
namespace {

inline double U01(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }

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

double WrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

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
    motions = MotionLibrary::Load(s->robot, config.datasets, mo);
  }
  if (std::abs(motions->fps() * config.robot.control_dt() - 1.0) > 1e-9)
    throw Error("motion library rate " + std::to_string(motions->fps()) + " Hz differs from the control rate " +
                std::to_string(1.0 / config.robot.control_dt()) + " Hz");
  s->motions = std::move(motions);
  s->randomizer = std::make_unique<Randomizer>(config.dr, *s->robot);
  const int nj = s->robot->num_joints();
  s->layout = MakeObsLayout(config, static_cast<int>(s->robot->key_points().size()), DrObservationDim(nj));
  for (const auto& g : s->layout.groups) s->spec.obs_groups.push_back({g.name, g.dim});
  s->spec.action_dim = nj;
  s->reward_weights = RewardWeightVector(config.rewards);
  s->fixed_joint.assign(nj, 0);
  for (const auto& name : config.fixed_joints)
    for (int j = 0; j < nj; ++j)
      if (config.robot.joint_names[j] == name) s->fixed_joint[j] = 1;
  auto& info = s->spec.info_names;
  auto add = [&](const std::string& n) {
    info.push_back(n);
    return static_cast<int>(info.size()) - 1;
  };
  s->info_done = add("done");
  s->info_time_out = add("time_out");
  s->info_length = add("episode_length");
  s->info_return = add("episode_return");
  s->info_progress = add("episode_progress");
  s->info_clip = add("clip");
  s->info_physics = add("physics_reset");
  s->info_body_error = add("mean_body_error");
  s->info_hand_push = add("hand_push_active");
  s->info_rew0 = static_cast<int>(info.size());
  for (int t = 0; t < kNumRewardTerms; ++t) add(std::string("rew/") + RewardTermName(t));
  s->info_term0 = static_cast<int>(info.size());
  for (int t = 0; t < kNumTerminationReasons; ++t) add(std::string("term/") + TerminationName(t));
  s->info_eval0 = static_cast<int>(info.size());
  for (const char* n : EvalSums::kNames) add(std::string("eval/") + n);
  s->info_eval_body0 = static_cast<int>(info.size());
  const mjModel* m = s->robot->model();
  for (int b = 1; b < m->nbody; ++b) {
    const char* name = mj_id2name(m, mjOBJ_BODY, b);
    add(std::string("eval_body/") + (name ? name : "body" + std::to_string(b)));
  }
  return s;
}

TrackingEnv::TrackingEnv(std::shared_ptr<TrackingShared> shared, uint64_t seed, int env_index)
    : shared_(std::move(shared)), robot_(*shared_->robot), cfg_(shared_->config), env_index_(env_index),
      rng_(MixSeed(seed, static_cast<uint64_t>(env_index))) {
  if (cfg_.dr.ModifiesModel()) {
    own_model_ = CopyModel(robot_.model());
    model_ = own_model_.get();
  } else {
    model_ = robot_.model();
  }
  data_ = MakeData(model_);
  const mjModel* m = model_;
  if (robot_.num_joints() > 64) throw Error("tracking task: at most 64 joints are supported");
  root_qpos_ = m->jnt_qposadr[m->body_jntadr[robot_.root_body()]];
  root_dof_ = m->jnt_dofadr[m->body_jntadr[robot_.root_body()]];
  const int nj = robot_.num_joints(), np = static_cast<int>(robot_.key_points().size()), nf = static_cast<int>(robot_.feet().size());
  frame_ = shared_->motions->MakeFrame();
  for (TrackedState* s : {&state_}) {
    s->q.assign(nj, 0);
    s->qd.assign(nj, 0);
    s->qd_prev.assign(nj, 0);
    s->tau.assign(nj, 0);
    s->action.assign(nj, 0);
    s->action_prev.assign(nj, 0);
    s->foot_contact.assign(nf, 0);
    s->foot_force_n.assign(nf, 0);
    s->foot_force_t.assign(nf, 0);
    s->foot_speed_xy.assign(nf, 0);
    s->foot_air_time_at_touchdown.assign(nf, 0);
    s->point_w.assign(3 * np, 0);
    s->body_w.assign(3 * (m->nbody - 1), 0);
  }
  const int max_delay_steps = static_cast<int>(std::ceil(cfg_.dr.control_delay.high / cfg_.robot.timestep / cfg_.robot.decimation)) + 1;
  past_actions_.assign(std::max(1, max_delay_steps + 1), std::vector<double>(nj, 0.0));
  history_.assign(static_cast<size_t>(cfg_.obs.history) * shared_->layout.proprio_dim, 0.0);
  prev_foot_xy_.assign(2 * nf, 0);
  air_time_.assign(nf, 0);
  hand_force_.assign(3 * shared_->randomizer->hand_bodies().size(), 0);
  torque_noise_.assign(nj, 0);
  // First push times are drawn per env so that pushes do not hit every env on the same step.
  const double dt = cfg_.robot.control_dt();
  base_push_countdown_ = static_cast<int>(UniformRange(rng_, cfg_.dr.push_interval.low, cfg_.dr.push_interval.high) / dt);
  hand_push_countdown_ = static_cast<int>(UniformRange(rng_, cfg_.dr.hand_push_interval.low, cfg_.dr.hand_push_interval.high) / dt);
}

double TrackingEnv::Noise(double amplitude) { return amplitude * (2 * U01(rng_) - 1); }

void TrackingEnv::ReadReference(double t, ReferenceState* r, unsigned fields) const {
  const MotionLibrary& lib = *shared_->motions;
  lib.Query(clip_, t, &frame_, fields);
  if (fields & kRoot) {
    std::memcpy(r->root_pos, frame_.root_pos, sizeof r->root_pos);
    std::memcpy(r->root_quat, frame_.root_quat, sizeof r->root_quat);
    quat::RotateInverse(r->root_quat, frame_.root_lin_vel_w, r->lin_vel_b);
    quat::RotateInverse(r->root_quat, frame_.root_ang_vel_w, r->ang_vel_b);
  }
  if (fields & kJoints) {
    r->q = frame_.joint_pos;
    r->qd = frame_.joint_vel;
  }
  if (fields & kPoints) {
    r->point_w = frame_.point_pos_w;
    RelativeToHeading(r->root_pos, r->root_quat, r->point_w, &r->point_rel);
  }
  if (fields & kBodies) r->body_w = frame_.body_pos_w;
}

void TrackingEnv::StartEpisode() {
  MotionLibrary& lib = *shared_->motions;
  const bool eval = cfg_.eval_mode();
  // The clip and start time are drawn even when queued, so a queued episode leaves the RNG stream as
  // a sampled one would.
  const int sampled = lib.SampleClip(rng_);
  const double u = U01(rng_);
  const bool queued = queued_clip_ >= 0;
  clip_ = queued ? queued_clip_ : sampled;
  queued_clip_ = -1;
  const double duration = lib.duration(clip_);
  // Training starts at a random time, leaving at least a second of the clip; evaluation at frame 0.
  start_time_ = queued ? std::clamp(queued_time_, 0.0, duration) : eval ? 0.0 : u * std::max(0.0, duration - 1.0);
  time_ = start_time_;
  steps_ = 0;
  episode_return_ = 0;
  episode_terms_.fill(0.0);

  dr_ = shared_->randomizer->Sample(rng_);
  shared_->randomizer->Apply(dr_, own_model_.get(), &gains_);

  mjData* d = data_.get();
  mj_resetData(model_, d);
  ReadReference(time_, &ref_, kAllFields);
  const int nj = robot_.num_joints();
  for (int k = 0; k < 3; ++k) d->qpos[root_qpos_ + k] = frame_.root_pos[k];
  d->qpos[root_qpos_ + 2] += eval ? 0.0 : cfg_.rsi_height_offset;
  for (int k = 0; k < 4; ++k) d->qpos[root_qpos_ + 3 + k] = frame_.root_quat[k];
  // Free joint: linear velocity in the world frame, angular velocity in the body frame.
  for (int k = 0; k < 3; ++k) d->qvel[root_dof_ + k] = frame_.root_lin_vel_w[k];
  quat::RotateInverse(frame_.root_quat, frame_.root_ang_vel_w, d->qvel + root_dof_ + 3);
  for (int j = 0; j < nj; ++j) {
    const double noise = eval || shared_->fixed_joint[j] ? 0.0 : Noise(cfg_.rsi_joint_noise);
    const double q = shared_->fixed_joint[j] ? cfg_.robot.default_pose[j] : frame_.joint_pos[j] + noise;
    d->qpos[robot_.qpos_adr()[j]] = std::clamp(q, robot_.range_low()[j], robot_.range_high()[j]);
    d->qvel[robot_.dof_adr()[j]] = shared_->fixed_joint[j] ? 0.0 : frame_.joint_vel[j];
  }
  // No foot starts inside the floor.
  mj_kinematics(model_, d);
  const double lowest = robot_.LowestFootZ(d);
  if (lowest < 0) d->qpos[root_qpos_ + 2] -= lowest;
  std::string err;
  if (!Guarded([&] { mj_forward(model_, d); }, &err)) throw Error("reset: " + err);
  ClearWarnings(d);

  for (auto& a : past_actions_) std::fill(a.begin(), a.end(), 0.0);
  std::fill(state_.action.begin(), state_.action.end(), 0.0);
  std::fill(state_.action_prev.begin(), state_.action_prev.end(), 0.0);
  std::fill(air_time_.begin(), air_time_.end(), 0.0);
  ReadState();
  state_.qd_prev = state_.qd;
  if (eval) {
    eval_.Start(state_.body_w, ref_.body_w, static_cast<size_t>(robot_.root_body() - 1));  // body_w starts at body 1
  }
  for (size_t f = 0; f < robot_.feet().size(); ++f) {
    prev_foot_xy_[2 * f] = d->xpos[3 * robot_.feet()[f]];
    prev_foot_xy_[2 * f + 1] = d->xpos[3 * robot_.feet()[f] + 1];
  }
  state_.foot_speed_xy.assign(robot_.feet().size(), 0.0);
  // The history starts filled with the first frame as fed (written by the next WriteObservations, within
  // the same step, so the flag never needs saving).
  fill_history_ = true;
  ApplyPushes();  // an active hand push continues into the new episode
}

void TrackingEnv::ApplyPushes() {
  mjData* d = data_.get();
  const auto& hands = shared_->randomizer->hand_bodies();
  for (size_t h = 0; h < hands.size(); ++h)
    for (int k = 0; k < 3; ++k) d->xfrc_applied[6 * hands[h] + k] = hand_push_left_ > 0 ? hand_force_[3 * h + k] : 0.0;
}

bool TrackingEnv::Simulate(const double* action) {
  const RobotConfig& rc = cfg_.robot;
  const int nj = robot_.num_joints();
  mjData* d = data_.get();
  // Shift the action history (for the control delay) and store the new action.
  std::rotate(past_actions_.rbegin(), past_actions_.rbegin() + 1, past_actions_.rend());
  std::copy(action, action + nj, past_actions_[0].begin());
  if (cfg_.dr.torque_noise.enabled)
    for (int j = 0; j < nj; ++j) torque_noise_[j] = Noise(cfg_.dr.torque_noise.high * gains_.torque_limit[j]);
  double target[64];
  std::string err;
  for (int sub = 0; sub < rc.decimation; ++sub) {
    // The action in force at this substep is the newest one issued at least `delay` substeps ago.
    const int lag = dr_.delay_substeps > sub ? (dr_.delay_substeps - sub + rc.decimation - 1) / rc.decimation : 0;
    const std::vector<double>& a = past_actions_[std::min<size_t>(lag, past_actions_.size() - 1)];
    for (int j = 0; j < nj; ++j) target[j] = rc.default_pose[j] + rc.action_scale * a[j];
    ApplyPd(robot_, gains_, target, cfg_.dr.torque_noise.enabled ? torque_noise_.data() : nullptr, d);
    PartTimer timer(shared_->time_parts, &times_.mj_step);
    if (!Guarded([&] { mj_step(model_, d); }, &err)) return false;
  }
  if (PhysicsDiverged(model_, d)) return false;
  // Positions at the end of the step (mj_step leaves xpos one substep behind qpos).
  mj_kinematics(model_, d);
  return true;
}

void TrackingEnv::ReadState() {
  const mjData* d = data_.get();
  const int nj = robot_.num_joints();
  TrackedState& s = state_;
  std::memcpy(s.root_pos, d->qpos + root_qpos_, 3 * sizeof(double));
  std::memcpy(s.root_quat, d->qpos + root_qpos_ + 3, 4 * sizeof(double));
  quat::Normalize(s.root_quat);
  std::memcpy(s.lin_vel_w, d->qvel + root_dof_, 3 * sizeof(double));
  quat::RotateInverse(s.root_quat, s.lin_vel_w, s.lin_vel_b);
  std::memcpy(s.ang_vel_b, d->qvel + root_dof_ + 3, 3 * sizeof(double));
  quat::ToRollPitchYaw(s.root_quat, s.rpy);
  for (int j = 0; j < nj; ++j) {
    s.q[j] = d->qpos[robot_.qpos_adr()[j]];
    s.qd[j] = d->qvel[robot_.dof_adr()[j]];
    s.tau[j] = d->ctrl[robot_.actuator()[j]];
  }
  const auto& pts = robot_.key_points();
  for (size_t k = 0; k < pts.size(); ++k) std::memcpy(&s.point_w[3 * k], Robot::PointPos(d, pts[k]), 3 * sizeof(double));
  RelativeToHeading(s.root_pos, s.root_quat, s.point_w, &s.point_rel);
  std::memcpy(s.body_w.data(), d->xpos + 3, s.body_w.size() * sizeof(double));
  // Contacts: per foot, the normal and tangential force with the floor; torso contact.
  const size_t nf = robot_.feet().size();
  std::fill(s.foot_force_n.begin(), s.foot_force_n.end(), 0.0);
  std::fill(s.foot_force_t.begin(), s.foot_force_t.end(), 0.0);
  s.torso_contact = false;
  const int torso = robot_.torso_body();
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    const int b1 = model_->geom_bodyid[con.geom1], b2 = model_->geom_bodyid[con.geom2];
    if (b1 == torso || b2 == torso) s.torso_contact = true;
    for (size_t f = 0; f < nf; ++f) {
      const int fb = robot_.feet()[f];
      if (b1 != fb && b2 != fb) continue;
      mjtNum force[6];
      mj_contactForce(model_, d, c, force);
      s.foot_force_n[f] += std::abs(force[0]);
      s.foot_force_t[f] += std::hypot(force[1], force[2]);
    }
  }
  for (size_t f = 0; f < nf; ++f) s.foot_contact[f] = s.foot_force_n[f] > 1.0 ? 1.0 : 0.0;
}

void TrackingEnv::WriteReferenceFrame(const ReferenceState& r, bool key_points, float* out) const {
  double rpy[3];
  quat::ToRollPitchYaw(r.root_quat, rpy);
  int k = 0;
  out[k++] = static_cast<float>(r.root_pos[2]);
  out[k++] = static_cast<float>(rpy[0]);
  out[k++] = static_cast<float>(rpy[1]);
  out[k++] = static_cast<float>(WrapAngle(rpy[2] - state_.rpy[2]));  // heading relative to the robot's
  for (int i = 0; i < 3; ++i) out[k++] = static_cast<float>(r.lin_vel_b[i]);
  // Yaw rate: the world z component of the angular velocity.
  double ang_w[3];
  mju_rotVecQuat(ang_w, r.ang_vel_b, r.root_quat);
  out[k++] = static_cast<float>(ang_w[2]);
  for (double q : r.q) out[k++] = static_cast<float>(q);
  if (key_points)
    for (double p : r.point_rel) out[k++] = static_cast<float>(p);
}

void TrackingEnv::WriteProprio(float* out, bool noisy) {
  const ObservationConfig& o = cfg_.obs;
  const int nj = robot_.num_joints();
  auto n = [&](double amp) { return noisy && cfg_.obs.noise ? Noise(amp) : 0.0; };
  int k = 0;
  for (int i = 0; i < 3; ++i) out[k++] = static_cast<float>((state_.ang_vel_b[i] + n(o.noise_ang_vel)) * o.ang_vel_scale);
  if (o.projected_gravity) {
    double g[3];
    quat::ProjectedGravity(state_.root_quat, g);
    for (double v : g) out[k++] = static_cast<float>(v + n(o.noise_gravity));
  } else {
    out[k++] = static_cast<float>(state_.rpy[0] + n(o.noise_gravity));
    out[k++] = static_cast<float>(state_.rpy[1] + n(o.noise_gravity));
  }
  for (int j = 0; j < nj; ++j) out[k++] = static_cast<float>(state_.q[j] - cfg_.robot.default_pose[j] + n(o.noise_joint_pos));
  for (int j = 0; j < nj; ++j) out[k++] = static_cast<float>((state_.qd[j] + n(o.noise_joint_vel)) * o.joint_vel_scale);
  for (int j = 0; j < nj; ++j) out[k++] = static_cast<float>(past_actions_[0][j]);
}

void TrackingEnv::WriteObservations(const StepSlot& slot) {
  const ObsLayout& layout = shared_->layout;
  const int nf = layout.future_frame_dim;
  const int pd = layout.proprio_dim;
  // ---- teacher ----
  float* t = slot.obs[0];
  int k = 0;
  for (int step : cfg_.obs.future_steps) {
    ReadReference(time_ + step * cfg_.robot.control_dt(), &scratch_ref_, kRoot | kJoints | kPoints);
    WriteReferenceFrame(scratch_ref_, true, t + k);
    k += nf;
  }
  WriteProprio(t + k, false);
  k += pd;
  for (double v : state_.lin_vel_b) t[k++] = static_cast<float>(v);
  t[k++] = static_cast<float>(state_.root_pos[2]);
  for (double v : state_.point_rel) t[k++] = static_cast<float>(v);
  for (double v : state_.foot_contact) t[k++] = static_cast<float>(v);
  WriteDrObservation(dr_, cfg_.robot.timestep, t + k);
  k += DrObservationDim(robot_.num_joints());
  if (k != layout.groups[0].dim) throw Error("teacher observation: wrote " + std::to_string(k) + " floats, layout says " + std::to_string(layout.groups[0].dim));
  // ---- student ----
  float* s = slot.obs[1];
  k = 0;
  ReadReference(time_ + cfg_.robot.control_dt(), &scratch_ref_, kRoot | kJoints);
  WriteReferenceFrame(scratch_ref_, false, s);
  k += NextFrameDim(robot_.num_joints());
  float* proprio = s + k;
  WriteProprio(proprio, true);
  k += pd;
  const int h = cfg_.obs.history;
  if (fill_history_) {
    for (int i = 0; i < h * pd; ++i) history_[i] = proprio[i % pd];
    fill_history_ = false;
  }
  for (int i = 0; i < h * pd; ++i) s[k + i] = static_cast<float>(history_[i]);
  k += h * pd;
  if (k != layout.groups[1].dim) throw Error("student observation: wrote " + std::to_string(k) + " floats, layout says " + std::to_string(layout.groups[1].dim));
  // The current frame joins the history for the next step (oldest first).
  if (h > 0) {
    std::copy(history_.begin() + pd, history_.end(), history_.begin());
    for (int i = 0; i < pd; ++i) history_[(h - 1) * pd + i] = proprio[i];
  }
}

void TrackingEnv::Reset(const StepSlot& slot) {
  StartEpisode();
  *slot.reward = 0;
  *slot.terminated = 0;
  *slot.truncated = 0;
  std::fill(slot.info, slot.info + shared_->spec.info_names.size(), 0.f);
  WriteObservations(slot);
}

void TrackingEnv::Step(const float* action, const StepSlot& slot) {
  const int nj = robot_.num_joints();
  const double dt = cfg_.robot.control_dt();
  double a[64];
  for (int j = 0; j < nj; ++j) {
    const double v = std::isfinite(action[j]) ? action[j] : 0.0;
    a[j] = shared_->fixed_joint[j] ? 0.0 : std::clamp(v, -cfg_.action_clip, cfg_.action_clip);
  }
  state_.action_prev = state_.action;
  state_.action.assign(a, a + nj);
  state_.qd_prev = state_.qd;

  // Pushes: the base gets a velocity kick; the hands get a force held over a sampled duration.
  mjData* d = data_.get();
  if (cfg_.dr.push_interval.enabled && --base_push_countdown_ <= 0) {
    d->qvel[root_dof_] += Noise(cfg_.dr.push_max_velocity);
    d->qvel[root_dof_ + 1] += Noise(cfg_.dr.push_max_velocity);
    base_push_countdown_ = static_cast<int>(UniformRange(rng_, cfg_.dr.push_interval.low, cfg_.dr.push_interval.high) / dt);
  }
  if (cfg_.dr.hand_push_interval.enabled && hand_push_left_ <= 0 && --hand_push_countdown_ <= 0) {
    hand_push_left_ = std::max(1, static_cast<int>(UniformRange(rng_, cfg_.dr.hand_push_duration.low, cfg_.dr.hand_push_duration.high) / dt));
    for (size_t h = 0; h < hand_force_.size() / 3; ++h) {
      // A uniformly random direction, a uniformly drawn magnitude.
      double v[3];
      double norm = 0;
      do {
        for (double& x : v) x = 2 * U01(rng_) - 1;
        norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      } while (norm > 1 || norm < 1e-3);
      const double f = UniformRange(rng_, cfg_.dr.hand_push_force.low, cfg_.dr.hand_push_force.high);
      for (int k = 0; k < 3; ++k) hand_force_[3 * h + k] = f * v[k] / norm;
    }
    hand_push_countdown_ = static_cast<int>(UniformRange(rng_, cfg_.dr.hand_push_interval.low, cfg_.dr.hand_push_interval.high) / dt);
  }
  ApplyPushes();
  const bool hand_pushed = hand_push_left_ > 0;  // the force acts during this step's physics

  bool ok;
  {
    PartTimer timer(shared_->time_parts, &times_.physics);
    ok = Simulate(a);
  }
  if (hand_push_left_ > 0) --hand_push_left_;
  time_ += dt;
  ++steps_;
  float* info = slot.info;
  std::fill(info, info + shared_->spec.info_names.size(), 0.f);
  int reason = kTermNone;
  bool time_out = false;
  double reward = 0;
  if (!ok) {
    // A blow-up never reaches the batch: the env restarts and the event is counted.
    ++physics_resets_;
    reason = kTermPhysics;
    info[shared_->info_physics] = 1;
  } else {
    PartTimer timer(shared_->time_parts, &times_.rewards);
    ReadState();
    const size_t nf = robot_.feet().size();
    for (size_t f = 0; f < nf; ++f) {
      const double* p = d->xpos + 3 * robot_.feet()[f];
      state_.foot_speed_xy[f] = std::hypot(p[0] - prev_foot_xy_[2 * f], p[1] - prev_foot_xy_[2 * f + 1]) / dt;
      prev_foot_xy_[2 * f] = p[0];
      prev_foot_xy_[2 * f + 1] = p[1];
      // Air time, reported once at touchdown.
      state_.foot_air_time_at_touchdown[f] = 0;
      if (state_.foot_contact[f] > 0) {
        if (air_time_[f] > 0) state_.foot_air_time_at_touchdown[f] = air_time_[f];
        air_time_[f] = 0;
      } else {
        air_time_[f] += dt;
      }
    }
    ReadReference(time_, &ref_, kAllFields);
    double terms[kNumRewardTerms];
    ComputeRewardTerms(state_, ref_, cfg_.rewards, robot_.range_low(), robot_.range_high(), gains_.torque_limit, dt, terms);
    for (int t = 0; t < kNumRewardTerms; ++t) {
      const double r = shared_->reward_weights[t] * terms[t] * dt;
      reward += r;
      episode_terms_[t] += r;
    }
    info[shared_->info_body_error] = static_cast<float>(MeanBodyError(state_.body_w, ref_.body_w));
    reason = CheckTermination(state_, ref_, cfg_.termination, cfg_.eval_mode());
    if (cfg_.eval_mode())
      eval_.AddFrame(state_.body_w, ref_.body_w, state_.action, state_.action_prev, cfg_.robot.action_scale, reason != kTermNone);
    const double duration = shared_->motions->duration(clip_);
    const int max_steps = static_cast<int>(std::lround(cfg_.max_episode_s / dt));
    time_out = reason == kTermNone && (time_ >= duration - 1e-9 || (!cfg_.eval_mode() && steps_ >= max_steps));
  }
  if (!std::isfinite(reward)) {
    // Treated as a blow-up: terminated (not a time-out), counted.
    reward = 0;
    reason = kTermPhysics;
    time_out = false;
    ++physics_resets_;
    info[shared_->info_physics] = 1;
  }
  episode_return_ += reward;
  *slot.reward = static_cast<float>(reward);
  *slot.terminated = reason != kTermNone;
  *slot.truncated = time_out;
  info[shared_->info_hand_push] = hand_pushed ? 1.f : 0.f;
  if (reason != kTermNone || time_out) {
    // Progress through the part of the clip this episode could reach (a step cap on a long clip is not a
    // failure to track it).
    const double max_s = cfg_.eval_mode() ? 1e30 : cfg_.max_episode_s;
    const double reachable = std::min(shared_->motions->duration(clip_), start_time_ + max_s);
    const double fraction = reachable - start_time_ > 1e-9 ? (time_ - start_time_) / (reachable - start_time_) : 1.0;
    info[shared_->info_done] = 1;
    info[shared_->info_time_out] = time_out;
    info[shared_->info_length] = static_cast<float>(steps_);
    info[shared_->info_return] = static_cast<float>(episode_return_);
    info[shared_->info_progress] = static_cast<float>(std::min(1.0, fraction));
    info[shared_->info_clip] = static_cast<float>(clip_);
    for (int t = 0; t < kNumRewardTerms; ++t) info[shared_->info_rew0 + t] = static_cast<float>(episode_terms_[t]);
    if (reason != kTermNone) info[shared_->info_term0 + reason] = 1;
    if (cfg_.eval_mode()) {
      if (reason == kTermPhysics) eval_.MarkFailed(ok ? eval_.frame() : eval_.frame() + 1);  // a bad reward: that frame was counted
      eval_.sums().Write(info + shared_->info_eval0);
      const std::vector<double>& body = eval_.body_error_sums();
      for (size_t b = 0; b < body.size(); ++b) info[shared_->info_eval_body0 + b] = static_cast<float>(body[b]);
    }
    pending_clip_ = clip_;
    pending_fraction_ = std::min(1.0, fraction);
    PartTimer timer(shared_->time_parts, &times_.resets);
    StartEpisode();
  }
  PartTimer timer(shared_->time_parts, &times_.observations);
  WriteObservations(slot);
}

void TrackingEnv::AfterStep() {
  if (pending_clip_ >= 0 && !cfg_.eval_mode()) shared_->motions->ReportEpisode(pending_clip_, pending_fraction_);
  pending_clip_ = -1;
}

std::unique_ptr<EnvPool> MakeTrackingPool(std::shared_ptr<TrackingShared> shared, int num_envs, int num_threads,
                                          uint64_t seed, int first_env_index) {
  const EnvSpec spec = shared->spec;
  return std::make_unique<EnvPool>(spec, num_envs, num_threads, [shared, seed, first_env_index](int i) {
    return std::make_unique<TrackingEnv>(shared, seed, first_env_index + i);
  });
}

}  // namespace mimicpool
