// The "amo" task's observation terms (each defined once: layout entry + writer) and its two groups:
// "student" (deployable, with sensor noise and history) and "teacher" (privileged).
#pragma once

#include <vector>

#include "envs/robot/robot_sim.h"
#include "envs/tasks/amo/amo_config.h"
#include "envs/tasks/obs_layout.h"
#include "motion_data/amo/amo_dataset.h"

namespace mimicpool {

constexpr int kLower = kAmoOutputs;  // the policy's joints: 0..14
enum Command { kVx, kVy, kYawRate, kRoll, kPitch, kYaw, kHeight, kNumCommands };

// What the observation writers read of one env.
struct AmoSource {
  const AmoTaskConfig* cfg = nullptr;
  const RobotState* state = nullptr;
  const double* command = nullptr;                 // kNumCommands
  const double* phase = nullptr;                   // gait phase in [0, 1)
  const std::vector<double>* lower_ref = nullptr;  // 15 (rad)
  const std::vector<double>* targets = nullptr;    // the joint targets in force (rad, every joint)
  const std::vector<double>* history = nullptr;    // proprio frames, oldest first
  const double* torso_rpy = nullptr;               // 3, heading frame (yaw relative to the pelvis)
};

// The layout with its writers; `amo`: the module's output is observed. Sets *proprio_dim (the history unit).
ObsWriters<AmoSource> MakeAmoObs(const AmoTaskConfig& c, int num_joints, int num_feet, bool amo, int* proprio_dim);

}  // namespace mimicpool
