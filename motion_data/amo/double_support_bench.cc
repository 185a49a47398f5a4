#include "motion_data/amo/double_support_bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "envs/common/error.h"
#include "motion_data/amo/double_support.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {

int BenchDoubleSupport(const std::string& arm_motions, int samples, unsigned long seed) {
  if (samples < 1) throw Error("bench amo --samples: expected at least 1");
  const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(kDefaultRobotConfig));
  const int nj = robot->num_joints();
  const MotionDataset ds = ReadDataset(arm_motions);
  if (ds.joint_names != robot->config().joint_names)
    throw Error(arm_motions + ": its joints are not the robot's (" + std::to_string(ds.joint_names.size()) + ")");
  std::vector<const double*> frames;  // every frame's joint angles
  for (const MotionClip& c : ds.clips)
    for (size_t f = 0; f < c.joint_pos.size() / nj; ++f) frames.push_back(c.joint_pos.data() + f * nj);
  if (frames.empty()) throw Error(arm_motions + ": no frames to take arm poses from");
  DoubleSupportSolver solver(robot, DoubleSupportOptions());
  std::mt19937_64 rng(seed);
  // AMO's training ranges (paper Table V): height 0.5-0.8 m, roll +-0.7, pitch -0.52..1.57, yaw +-1.57 rad.
  std::uniform_real_distribution<double> height(0.5, 0.8), roll(-0.7, 0.7), pitch(-0.52, 1.57), yaw(-1.57, 1.57);
  std::uniform_int_distribution<size_t> frame(0, frames.size() - 1);
  int solved = 0, held = 0;
  double seconds = 0, worst_foot = 0, torso_sum = 0;
  double reach[3][2] = {{1e9, -1e9}, {1e9, -1e9}, {1e9, -1e9}};  // solved roll, pitch, yaw: min, max
  for (int i = 0; i < samples; ++i) {
    DoubleSupportCommand c;
    c.height_m = height(rng);
    c.torso_rpy[0] = roll(rng);
    c.torso_rpy[1] = pitch(rng);
    c.torso_rpy[2] = yaw(rng);
    const double* q = frames[frame(rng)];
    c.arm_q.assign(q + kAmoLowerJoints, q + nj);
    const auto t0 = std::chrono::steady_clock::now();
    const DoubleSupportResult r = solver.Solve(c);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    torso_sum += r.torso_error_rad;
    if (!r.solved) continue;
    ++solved;
    worst_foot = std::max(worst_foot, r.foot_error_m);
    for (int k = 0; k < 3; ++k) {
      reach[k][0] = std::min(reach[k][0], c.torso_rpy[k]);
      reach[k][1] = std::max(reach[k][1], c.torso_rpy[k]);
    }
    held += HoldPose(*robot, r.qpos, 1.0).held;
  }
  std::printf("bench amo: %d commands from AMO's ranges, arms from %zu frames of %s, one thread\n", samples,
              frames.size(), arm_motions.c_str());
  std::printf("solve: %.2f ms per sample; solved %d (%.1f%%); of those held 1 s under PD: %d (%.1f%%)\n",
              1e3 * seconds / samples, solved, 100.0 * solved / samples, held, solved ? 100.0 * held / solved : 0.0);
  std::printf("mean torso error %.3f rad (all samples); worst foot error of solved samples %.4f m\n",
              torso_sum / samples, worst_foot);
  if (solved)
    std::printf("torso commands solved: roll %.2f..%.2f, pitch %.2f..%.2f, yaw %.2f..%.2f rad\n", reach[0][0],
                reach[0][1], reach[1][0], reach[1][1], reach[2][0], reach[2][1]);
  return 0;
}

}  // namespace mimicpool
