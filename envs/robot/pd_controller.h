// Joint PD control: tau = Kp (q* - q) - Kd qdot, clipped to the torque limits, written to mjData::ctrl.
#pragma once

#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

// Effective gains of one env (nominal x randomised multipliers), per joint in config order.
struct PdGains {
  std::vector<double> kp, kd, torque_limit;
};

PdGains NominalGains(const RobotConfig& config);

// One substep of PD control towards `target` (rad, config joint order). With PdDamping::kImplicit the
// Kd term is left to the model's joint damping (integrated implicitly by MuJoCo) and only Kp e is clipped.
// `extra_torque` (nullable) is added before clipping (torque noise).
void ApplyPd(const Robot& robot, const PdGains& gains, const double* target, const double* extra_torque,
             mjData* d);

}  // namespace mimicpool
