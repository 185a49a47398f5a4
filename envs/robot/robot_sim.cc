#include "envs/robot/robot_sim.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"
#include "envs/common/state_archive.h"
#include "envs/mujoco/quat.h"

namespace mimicpool {

RobotSim::RobotSim(const Robot& robot, const RobotSimOptions& options) : robot_(robot), options_(options) {
  if (options.own_model) {
    own_model_ = CopyModel(robot.model());
    model_ = own_model_.get();
  } else {
    model_ = robot.model();
  }
  data_ = MakeData(model_);
  gains_ = NominalGains(robot.config());
  const int nj = robot.num_joints();
  fixed_.assign(nj, 0);
  for (const auto& name : options.fixed_joints) {
    const auto& names = robot.config().joint_names;
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw Error("fixed joint \"" + name + "\" is not in robot.joints");
    fixed_[it - names.begin()] = 1;
  }
  const mjModel* m = model_;
  root_qpos_ = m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
  root_dof_ = m->jnt_dofadr[m->body_jntadr[robot.root_body()]];
  const RobotConfig& rc = robot.config();
  const int max_delay_steps = static_cast<int>(std::ceil(options.max_delay_s / rc.timestep / rc.decimation)) + 1;
  past_actions_.assign(std::max(1, max_delay_steps + 1), std::vector<double>(nj, 0.0));
  target_.assign(nj, 0.0);
}

void RobotSim::ProcessAction(const float* raw, std::vector<double>* out) const {
  const int nj = robot_.num_joints();
  out->resize(nj);
  for (int j = 0; j < nj; ++j) {
    const double v = std::isfinite(raw[j]) ? raw[j] : 0.0;
    (*out)[j] = fixed_[j] ? 0.0 : std::clamp(v, -options_.action_clip, options_.action_clip);
  }
}

bool RobotSim::Step(const std::vector<double>& action, const double* torque_noise, double* mj_step_s) {
  const RobotConfig& rc = robot_.config();
  const int nj = robot_.num_joints();
  mjData* d = data_.get();
  // Shift the action history (for the control delay) and store the new action.
  std::rotate(past_actions_.rbegin(), past_actions_.rbegin() + 1, past_actions_.rend());
  std::copy(action.begin(), action.begin() + nj, past_actions_[0].begin());
  std::string err;
  for (int sub = 0; sub < rc.decimation; ++sub) {
    // The action in force at this substep is the newest one issued at least `delay` substeps ago.
    const int lag = delay_substeps_ > sub ? (delay_substeps_ - sub + rc.decimation - 1) / rc.decimation : 0;
    const std::vector<double>& a = past_actions_[std::min<size_t>(lag, past_actions_.size() - 1)];
    for (int j = 0; j < nj; ++j) target_[j] = rc.default_pose[j] + rc.action_scale * a[j];
    ApplyPd(robot_, gains_, target_.data(), torque_noise, d);
    const auto t0 = mj_step_s ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point();
    const bool ok = Guarded([&] { mj_step(model_, d); }, &err);
    if (mj_step_s) *mj_step_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!ok) return false;
  }
  if (PhysicsDiverged(model_, d)) return false;
  // Positions at the end of the step (mj_step leaves xpos one substep behind qpos).
  mj_kinematics(model_, d);
  return true;
}

void RobotSim::StartAt(const double root_pos[3], const double root_quat[4], const double root_lin_vel_w[3],
                       const double root_ang_vel_w[3], const std::vector<double>& q, const std::vector<double>& qd,
                       const std::function<double()>* joint_noise) {
  mjData* d = data_.get();
  mj_resetData(model_, d);
  for (int k = 0; k < 3; ++k) d->qpos[root_qpos_ + k] = root_pos[k];
  for (int k = 0; k < 4; ++k) d->qpos[root_qpos_ + 3 + k] = root_quat[k];
  // Free joint: linear velocity in the world frame, angular velocity in the body frame.
  for (int k = 0; k < 3; ++k) d->qvel[root_dof_ + k] = root_lin_vel_w[k];
  quat::RotateInverse(root_quat, root_ang_vel_w, d->qvel + root_dof_ + 3);
  const RobotConfig& rc = robot_.config();
  for (int j = 0; j < robot_.num_joints(); ++j) {
    const bool fixed = fixed_[j] != 0;
    const double noise = fixed || !joint_noise ? 0.0 : (*joint_noise)();
    const double angle = fixed ? rc.default_pose[j] : q[j] + noise;
    d->qpos[robot_.qpos_adr()[j]] = std::clamp(angle, robot_.range_low()[j], robot_.range_high()[j]);
    d->qvel[robot_.dof_adr()[j]] = fixed ? 0.0 : qd[j];
  }
  FinishReset();
}

void RobotSim::FinishReset() {
  mjData* d = data_.get();
  // No foot starts inside the floor.
  mj_kinematics(model_, d);
  const double lowest = robot_.LowestFootZ(d);
  if (lowest < 0) d->qpos[root_qpos_ + 2] -= lowest;
  std::string err;
  if (!Guarded([&] { mj_forward(model_, d); }, &err)) throw Error("reset: " + err);
  ClearWarnings(d);
  for (auto& a : past_actions_) std::fill(a.begin(), a.end(), 0.0);
}

void RobotSim::SerializePhysics(StateArchive& ar) {
  mjData* d = data_.get();
  const mjModel* m = model_;
  ar.Array(d->qpos, m->nq);
  ar.Array(d->qvel, m->nv);
  ar.Array(d->qacc_warmstart, m->nv);
  ar.Array(d->ctrl, m->nu);
  ar.Array(d->xfrc_applied, 6 * m->nbody);
  ar.Value(d->time);
}

void RobotSim::SerializeActions(StateArchive& ar) {
  uint64_t n = past_actions_.size();
  ar.Value(n);
  if (n != past_actions_.size()) throw Error("env state: action history size differs (config changed?)");
  for (auto& a : past_actions_) {
    ar.Vector(a);
    if (a.size() != static_cast<size_t>(robot_.num_joints()))
      throw Error("env state: action size differs from the robot's joints");
  }
}

void RobotSim::RestoreDerived() {
  // mj_forward rewrites the solver's warm start and renormalises the root quaternion in qpos (a last-bit
  // change), both of which the next mj_step starts from: put the saved values back so the continuation is
  // bitwise exact.
  mjData* d = data_.get();
  const mjModel* m = model_;
  std::vector<double> warmstart(d->qacc_warmstart, d->qacc_warmstart + m->nv);
  std::vector<double> qpos(d->qpos, d->qpos + m->nq);
  mj_forward(m, d);
  std::copy(warmstart.begin(), warmstart.end(), d->qacc_warmstart);
  std::copy(qpos.begin(), qpos.end(), d->qpos);
}

void RobotSim::SizeState(RobotState* s) const {
  const size_t nj = robot_.num_joints(), np = robot_.key_points().size(), nf = robot_.feet().size();
  s->q.assign(nj, 0);
  s->qd.assign(nj, 0);
  s->tau.assign(nj, 0);
  s->point_w.assign(3 * np, 0);
  s->body_w.assign(3 * (model_->nbody - 1), 0);
  s->foot_contact.assign(nf, 0);
  s->foot_force_n.assign(nf, 0);
  s->foot_force_t.assign(nf, 0);
}

void RobotSim::ReadState(RobotState* out) const {
  const mjData* d = data_.get();
  const int nj = robot_.num_joints();
  RobotState& s = *out;
  std::memcpy(s.root_pos, d->qpos + root_qpos_, 3 * sizeof(double));
  std::memcpy(s.root_quat, d->qpos + root_qpos_ + 3, 4 * sizeof(double));
  quat::Normalize(s.root_quat);
  std::memcpy(s.lin_vel_w, d->qvel + root_dof_, 3 * sizeof(double));
  quat::RotateInverse(s.root_quat, s.lin_vel_w, s.lin_vel_b);
  std::memcpy(s.ang_vel_b, d->qvel + root_dof_ + 3, 3 * sizeof(double));
  quat::ToRollPitchYaw(s.root_quat, s.rpy);
  // The PD torque of the last substep: the motor command, plus the joint damping MuJoCo applied itself
  // when Kd is the joints' damping (qfrc_passive holds -Kd qdot; the model has no other passive force).
  const bool kd_in_model = KdIsJointDamping(robot_.config().damping);
  for (int j = 0; j < nj; ++j) {
    s.q[j] = d->qpos[robot_.qpos_adr()[j]];
    s.qd[j] = d->qvel[robot_.dof_adr()[j]];
    s.tau[j] = d->ctrl[robot_.actuator()[j]] + (kd_in_model ? d->qfrc_passive[robot_.dof_adr()[j]] : 0.0);
  }
  const auto& pts = robot_.key_points();
  for (size_t k = 0; k < pts.size(); ++k)
    std::memcpy(&s.point_w[3 * k], Robot::PointPos(d, pts[k]), 3 * sizeof(double));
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

}  // namespace mimicpool
