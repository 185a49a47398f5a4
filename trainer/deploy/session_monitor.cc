#include "trainer/deploy/session_monitor.h"

#include <cmath>

#include "envs/mujoco/quat.h"

namespace mimicpool {

SessionMonitor::SessionMonitor(const Robot& robot, FallCriterion fall, double dt)
    : robot_(robot), fall_(fall), dt_(dt), ref_data_(MakeData(robot.model())) {}

bool SessionMonitor::Step(double t, const RobotState& s, const ReferenceFrame& ref) {
  const mjModel* m = robot_.model();
  mjData* d = ref_data_.get();
  const int root = m->jnt_qposadr[m->body_jntadr[robot_.root_body()]];
  const double rpy[3] = {ref.rpy[0], ref.rpy[1], s.rpy[2]};  // the robot's heading: a local error
  d->qpos[root] = s.root_pos[0];
  d->qpos[root + 1] = s.root_pos[1];
  d->qpos[root + 2] = ref.root_height;
  quat::FromRollPitchYaw(rpy, d->qpos + root + 3);
  for (int j = 0; j < robot_.num_joints(); ++j) d->qpos[robot_.qpos_adr()[j]] = ref.q[j];
  mj_kinematics(m, d);
  const int nb = m->nbody - 1;
  double sum = 0;
  for (int b = 0; b < nb; ++b) {
    const double* r = d->xpos + 3 * (b + 1);
    const double* w = s.body_w.data() + 3 * b;
    sum += std::sqrt((r[0] - w[0]) * (r[0] - w[0]) + (r[1] - w[1]) * (r[1] - w[1]) + (r[2] - w[2]) * (r[2] - w[2]));
  }
  last_error_m_ = sum / nb;
  error_sum_ += last_error_m_;
  minute_sum_ += last_error_m_;
  ++steps_;
  if (++minute_steps_ == std::lround(60 / dt_)) {
    minute_means_m_.push_back(minute_sum_ / minute_steps_);
    minute_sum_ = 0;
    minute_steps_ = 0;
  }
  double up[3];
  const double z[3] = {0, 0, 1};
  mju_rotVecQuat(up, z, s.root_quat);
  const bool fallen = s.root_pos[2] < fall_.height_m || std::acos(std::clamp(up[2], -1.0, 1.0)) > fall_.tilt_rad;
  const bool fell = fallen && !down_;
  down_ = fallen;
  if (fell) fall_times_s_.push_back(t);
  return fell;
}

void SessionMonitor::AddTo(nlohmann::json* summary) const {
  nlohmann::json& j = *summary;
  const double minutes = steps_ * dt_ / 60;
  j["falls"] = falls();
  j["falls_per_10_min"] = minutes > 0 ? 10 * falls() / minutes : 0.0;
  j["fall_times_s"] = fall_times_s_;
  j["fall_height_m"] = fall_.height_m;
  j["fall_tilt_rad"] = fall_.tilt_rad;
  j["mean_body_error_m"] = steps_ ? error_sum_ / steps_ : 0.0;
  std::vector<double> by_minute = minute_means_m_;
  if (minute_steps_ > 0) by_minute.push_back(minute_sum_ / minute_steps_);  // the last, partial minute
  j["body_error_by_minute_m"] = by_minute;
}

}  // namespace mimicpool
