#include "envs/robot/pd_controller.h"

#include <algorithm>

namespace mimicpool {

PdGains NominalGains(const RobotConfig& config) { return PdGains{config.kp, config.kd, config.torque_limit}; }

void ApplyPd(const Robot& robot, const PdGains& gains, const double* target, const double* extra_torque,
             mjData* d) {
  const bool explicit_damping = !KdIsJointDamping(robot.config().damping);
  const int n = robot.num_joints();
  const int* qa = robot.qpos_adr().data();
  const int* va = robot.dof_adr().data();
  const int* act = robot.actuator().data();
  for (int i = 0; i < n; ++i) {
    const double damping = gains.kd[i] * d->qvel[va[i]];
    double tau = gains.kp[i] * (target[i] - d->qpos[qa[i]]) - damping;
    if (extra_torque) tau += extra_torque[i];
    const double lim = gains.torque_limit[i];
    tau = std::clamp(tau, -lim, lim);
    // With Kd as joint damping MuJoCo applies -Kd qdot itself (implicitly): the motor command leaves it out,
    // and the limit still bounds the whole PD torque, damping included, as on the real motor.
    d->ctrl[act[i]] = explicit_damping ? tau : tau + damping;
  }
}

}  // namespace mimicpool
