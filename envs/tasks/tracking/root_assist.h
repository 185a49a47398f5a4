// A helping hand for early training: a spring-damper wrench on the pelvis toward the reference root that a
// schedule fades out (the "virtual harness" or residual-force curriculum of character animation). The walks'
// failure is a local optimum: a robot that lifts a foot as the reference does falls, so it learns to shuffle
// with both soles on the floor and falls behind (docs/experiments/notebook.md, "Walking, a fourth look"). Held
// up by the wrench at first, lifting costs nothing, and the gait is learned before balance has to be. Training
// only: evaluation, play and deployment never apply it.
#pragma once

#include "envs/common/config.h"
#include "envs/common/linear_schedule.h"

namespace mimicpool {

struct RootAssistConfig {
  double kp = 0, kd = 0;          // N/m, N s/m: on the root position and linear velocity (world)
  double rot_kp = 0, rot_kd = 0;  // N m/rad, N m s/rad: on the root orientation and angular velocity (world)
  // The share of the wrench applied, by the env's training steps (every env steps in lock-step).
  LinearSchedule scale{1.0, 0.0, 0, 0};
  bool enabled() const { return kp > 0 || kd > 0 || rot_kp > 0 || rot_kd > 0; }
};

// [assist] kp, kd, rot_kp, rot_kd, scale = [START, END, FROM_STEP, TO_STEP]. Errors name the key.
RootAssistConfig ParseRootAssist(const ConfigSection& s);

// The root's pose and velocity, all in the world frame; quaternion w-first (MuJoCo's).
struct RootMotion {
  const double* pos;
  const double* quat;
  const double* lin_vel;
  const double* ang_vel;
};

// The wrench (force N, then torque N m, world frame, at the body's centre of mass: MuJoCo's xfrc_applied)
// that pulls `robot` toward `reference`, times `scale`.
void RootAssistWrench(const RootAssistConfig& c, double scale, const RootMotion& robot, const RootMotion& reference,
                      double wrench[6]);

}  // namespace mimicpool
