#include "envs/tasks/tracking/root_assist.h"

#include <mujoco/mujoco.h>

#include <cmath>

#include "envs/common/error.h"

namespace mimicpool {

RootAssistConfig ParseRootAssist(const ConfigSection& s) {
  RootAssistConfig c;
  for (auto [key, value] : {std::pair{"kp", &c.kp}, {"kd", &c.kd}, {"rot_kp", &c.rot_kp}, {"rot_kd", &c.rot_kd}}) {
    *value = s.GetDouble(key, *value);
    if (!(std::isfinite(*value) && *value >= 0)) throw Error(s.Where(key) + ": expected a gain >= 0");
  }
  c.scale = GetShareSchedule(s, "scale", c.scale);
  return c;
}

void RootAssistWrench(const RootAssistConfig& c, double scale, const RootMotion& robot, const RootMotion& reference,
                      double wrench[6]) {
  // The orientation error as a rotation vector in the world frame: reference = error * robot.
  double inv[4], error[4], axis_angle[3];
  mju_negQuat(inv, robot.quat);
  mju_mulQuat(error, reference.quat, inv);
  if (error[0] < 0)
    for (double& v : error) v = -v;  // the short way round
  mju_quat2Vel(axis_angle, error, 1.0);
  for (int k = 0; k < 3; ++k) {
    wrench[k] = scale * (c.kp * (reference.pos[k] - robot.pos[k]) + c.kd * (reference.lin_vel[k] - robot.lin_vel[k]));
    wrench[3 + k] = scale * (c.rot_kp * axis_angle[k] + c.rot_kd * (reference.ang_vel[k] - robot.ang_vel[k]));
  }
}

}  // namespace mimicpool
