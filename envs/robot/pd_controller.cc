#include "envs/robot/pd_controller.h"

#include <algorithm>

namespace mimicpool {

PdGains NominalGains(const RobotConfig& config) { return PdGains{config.kp, config.kd, config.torque_limit}; }

void ApplyPd(const Robot& robot, const PdGains& gains, const double* target, const double* extra_torque,
             mjData* d) {
  const bool explicit_damping = robot.config().damping == PdDamping::kExplicit;
  const int n = robot.num_joints();
  const int* qa = robot.qpos_adr().data();
  const int* va = robot.dof_adr().data();
  const int* act = robot.actuator().data();
  for (int i = 0; i < n; ++i) {
    double tau = gains.kp[i] * (target[i] - d->qpos[qa[i]]);
    if (explicit_damping) tau -= gains.kd[i] * d->qvel[va[i]];
    if (extra_torque) tau += extra_torque[i];
    const double lim = gains.torque_limit[i];
    d->ctrl[act[i]] = std::clamp(tau, -lim, lim);
  }
}

}  // namespace mimicpool
