// A small motion library and task configs for the env tests: clips built in code, no dataset file.
#pragma once

#include <cmath>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "envs/core/env_pool.h"
#include "envs/robot/robot_checks.h"
#include "envs/tasks/tracking/tracking_env.h"
#include "envs/tasks/tracking/tracking_task.h"
#include "test_util.h"

namespace mimicpool::testing {

// DR and pushes off, RSI noise off: a deterministic starting state for comparisons.
inline const std::vector<std::string> kQuiet = {"domain_randomization.friction.enabled=false",
                                                "domain_randomization.base_mass.enabled=false",
                                                "domain_randomization.link_mass.enabled=false",
                                                "domain_randomization.base_com.enabled=false",
                                                "domain_randomization.kp.enabled=false",
                                                "domain_randomization.kd.enabled=false",
                                                "domain_randomization.motor_strength.enabled=false",
                                                "domain_randomization.gravity.enabled=false",
                                                "domain_randomization.torque_noise.enabled=false",
                                                "domain_randomization.control_delay.enabled=false",
                                                "domain_randomization.push_interval.enabled=false",
                                                "domain_randomization.hand_push_interval.enabled=false",
                                                "motion.rsi_joint_noise=0.0",
                                                "observations.noise_ang_vel=0.0",
                                                "observations.noise_gravity=0.0",
                                                "observations.noise_joint_pos=0.0",
                                                "observations.noise_joint_vel=0.0"};

inline TrackingConfig TestTaskConfig(const std::vector<std::string>& overrides = {}) {
  return LoadTrackingConfig(ResolveDataPath("configs/tasks/tracking_g1.toml"), overrides);
}

// Two 4 s clips at the control rate: standing still on the floor, and an arm wave with a squat.
inline std::shared_ptr<MotionLibrary> TestMotions(std::shared_ptr<const Robot> robot) {
  DataPtr d = MakeData(robot->model());
  PlaceOnFloor(*robot, d.get());
  const double z0 = d->qpos[2];
  MotionDataset ds;
  ds.robot = robot->config().name;
  ds.joint_names = robot->config().joint_names;
  for (int c = 0; c < 2; ++c) {
    MotionClip clip;
    clip.name = c == 0 ? "stand" : "wave";
    clip.fps = 1.0 / robot->config().control_dt();
    for (int f = 0; f < 200; ++f) {
      const double s = c == 0 ? 0.0 : std::sin(f * 0.05);
      clip.root_pos.insert(clip.root_pos.end(), {0.0, 0.0, z0 - 0.02 * s * s});
      clip.root_quat.insert(clip.root_quat.end(), {1, 0, 0, 0});
      for (int j = 0; j < robot->num_joints(); ++j)
        clip.joint_pos.push_back(robot->config().default_pose[j] + (j == 16 ? 0.6 * s * s : 0.0));
    }
    ds.clips.push_back(clip);
  }
  MotionLibraryOptions o;
  o.kinematics.fps = 1.0 / robot->config().control_dt();
  return std::make_shared<MotionLibrary>(robot, std::vector<MotionDataset>{ds}, o);
}

inline std::shared_ptr<TrackingShared> TestShared(const std::vector<std::string>& overrides = {}) {
  const TrackingConfig c = TestTaskConfig(overrides);
  auto robot = Robot::Load(c.robot);
  return MakeTrackingShared(c, TestMotions(robot));
}

// A pool of tracking envs over `shared` (env i seeds from (seed, i)).
inline std::unique_ptr<EnvPool> MakeTrackingPool(std::shared_ptr<TrackingShared> shared, int num_envs, int threads,
                                                 uint64_t seed) {
  return MakeTaskPool(std::make_shared<TrackingTask>(std::move(shared)), num_envs, threads, seed).pool;
}

// 4 envs, a constant action for 30 steps, then (reload: the state saved and loaded into a fresh pool of another
// seed and thread count) 40 more; returns the teacher observations at the end.
inline std::vector<float> RunWithOptionalReload(const std::vector<std::string>& overrides, bool reload) {
  auto shared = TestShared(overrides);
  auto pool = MakeTrackingPool(shared, 4, 2, 21);
  pool->Reset();
  std::vector<float> act(4 * 29, 0.1f);
  for (int s = 0; s < 30; ++s) pool->Step(act.data());
  if (reload) {
    const std::string state = pool->SaveState();
    auto shared2 = TestShared(overrides);
    auto pool2 = MakeTrackingPool(shared2, 4, 1, 999);  // another seed: everything must come from the state
    pool2->LoadState(state);
    shared2->motions->set_difficulty(shared->motions->difficulty());
    pool = std::move(pool2);
  }
  for (int s = 0; s < 40; ++s) pool->Step(act.data());
  const BatchView v = pool->view();
  return std::vector<float>(v.obs[0], v.obs[0] + 4 * v.obs_dim[0]);
}

// A run resumed from its saved state after 30 steps ends with the observations of the run straight through.
inline ::testing::AssertionResult ResumesExactly(const std::vector<std::string>& overrides) {
  const auto straight = RunWithOptionalReload(overrides, false), resumed = RunWithOptionalReload(overrides, true);
  if (straight.size() != resumed.size()) return ::testing::AssertionFailure() << "observation sizes differ";
  if (std::memcmp(straight.data(), resumed.data(), straight.size() * sizeof(float)) != 0)
    return ::testing::AssertionFailure() << "the resumed run's observations differ";
  return ::testing::AssertionSuccess();
}

// Slot over caller-owned buffers, for driving one env directly.
struct SlotBuffers {
  explicit SlotBuffers(const EnvSpec& spec) {
    for (const auto& g : spec.obs_groups) obs.emplace_back(g.dim, 0.f);
    info.assign(spec.info_names.size(), 0.f);
    for (auto& o : obs) slot.obs.push_back(o.data());
    slot.reward = &reward;
    slot.terminated = &terminated;
    slot.truncated = &truncated;
    slot.info = info.data();
  }
  std::vector<std::vector<float>> obs;
  std::vector<float> info;
  float reward = 0;
  uint8_t terminated = 0, truncated = 0;
  StepSlot slot;
};

}  // namespace mimicpool::testing
