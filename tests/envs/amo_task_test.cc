// The "amo" task (envs/tasks/amo/): its observation layout with and without the AMO module, the curriculum's
// schedules, command sampling per curriculum stage, arm targets played from motion data, exact state
// save/load, and refusal of bad inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/tasks/amo/amo_config.h"
#include "envs/tasks/amo/amo_module.h"
#include "envs/tasks/task.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::TempDir;

// Files the task reads: an arm-motion dataset (the arms swinging) and a small AMO module (random weights).
struct AmoFiles {
  TempDir dir;
  std::string arms, empty, module;
  AmoFiles() {
    const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
    MotionDataset ds;
    ds.robot = rc.name;
    ds.joint_names = rc.joint_names;
    MotionClip c;
    c.name = "arms";
    c.fps = 50;
    for (int f = 0; f < 200; ++f) {
      c.root_pos.insert(c.root_pos.end(), {0, 0, 0.78});
      c.root_quat.insert(c.root_quat.end(), {1, 0, 0, 0});
      std::vector<double> q = rc.default_pose;
      q[15] += 0.8 * std::sin(0.05 * f);  // left shoulder pitch
      c.joint_pos.insert(c.joint_pos.end(), q.begin(), q.end());
    }
    ds.clips.push_back(c);
    arms = dir.Path("arms.h5");
    WriteDataset(arms, ds);
    ds.clips.clear();
    empty = dir.Path("empty.h5");
    WriteDataset(empty, ds);
    module = dir.Path("module.h5");
    MakeModule(rc, rc.joint_names).Save(module);
  }
  static AmoModule MakeModule(const RobotConfig& rc, std::vector<std::string> outputs) {
    AmoModuleParams p;
    p.robot = rc.name;
    p.input_names.assign(kAmoInputNames.begin(), kAmoInputNames.end());
    outputs.resize(kAmoOutputs);
    p.output_names = outputs;
    p.input_mean.assign(kAmoInputs, 0.0);
    p.input_std.assign(kAmoInputs, 1.0);
    p.output_mean.assign(rc.default_pose.begin(), rc.default_pose.begin() + kAmoOutputs);
    p.output_std.assign(kAmoOutputs, 0.1);
    p.input_min.assign(kAmoInputs, -2.0);
    p.input_max.assign(kAmoInputs, 2.0);
    std::mt19937_64 rng(1);
    std::normal_distribution<double> n(0, 0.3);
    for (auto [in, out] : {std::pair{kAmoInputs, 8}, std::pair{8, kAmoOutputs}}) {
      AmoModuleParams::Layer l;
      l.inputs = in;
      l.outputs = out;
      for (int k = 0; k < in * out; ++k) l.weight.push_back(n(rng));
      l.bias.assign(out, 0.0);
      p.layers.push_back(l);
    }
    return AmoModule(p);
  }
  Config Task(std::vector<std::string> overrides = {}) const {
    Config c = Config::Load(ResolveDataPath("configs/tasks/amo_g1.toml"));
    overrides.insert(overrides.begin(), {"task.module=\"" + module + "\"", "task.arm_motions=[\"" + arms + "\"]"});
    c.ApplyOverrides(overrides);
    return c;
  }
};

// One env stepped directly, with its own rows.
struct EnvRig {
  std::shared_ptr<Task> task;
  std::unique_ptr<TaskEnv> env;
  std::vector<std::vector<float>> obs;
  std::vector<float> info;
  float reward = 0;
  uint8_t terminated = 0, truncated = 0;
  StepSlot slot;
  EnvRig(std::shared_ptr<Task> t, uint64_t seed = 1) : task(std::move(t)), env(task->MakeEnv(seed, 0)) {
    for (const auto& g : task->spec().obs_groups) obs.emplace_back(g.dim);
    info.resize(task->spec().info_names.size());
    for (auto& o : obs) slot.obs.push_back(o.data());
    slot.reward = &reward;
    slot.terminated = &terminated;
    slot.truncated = &truncated;
    slot.info = info.data();
    env->Reset(slot);
  }
  void Step() {
    std::vector<float> zero(task->spec().action_dim, 0.f);
    env->Step(zero.data(), slot);
  }
  // Term `name` of the teacher group (no noise, scale 1 for the terms read here).
  std::vector<float> Teacher(const std::string& name) const {
    const ObsGroup& g = task->layout().group("teacher");
    const int off = g.Offset(name);
    for (const ObsTerm& t : g.terms)
      if (t.name == name) return {obs[1].begin() + off, obs[1].begin() + off + t.dim};
    return {};
  }
};

TEST(AmoTask, LayoutWithAndWithoutTheModule) {
  const AmoFiles f;
  const std::shared_ptr<Task> amo = MakeTask(f.Task());
  EXPECT_EQ(amo->name(), "amo");
  EXPECT_EQ(amo->spec().action_dim, 15);
  const ObsGroup& s = amo->layout().group("student");
  const ObsGroup& t = amo->layout().group("teacher");
  const int proprio = 3 + 2 + 29 + 29 + 29;  // ang vel, roll-pitch, q, qd, targets
  EXPECT_EQ(s.Offset("amo_ref"), 7 + proprio + 2);
  EXPECT_EQ(s.dim, 7 + proprio + 2 + 15 + 25 * proprio);
  EXPECT_TRUE(s.noisy);
  EXPECT_EQ(t.dim, 7 + proprio + 2 + 15 + 3 + 3 + 1 + 2);
  EXPECT_FALSE(t.noisy);
  EXPECT_EQ(t.Offset("proprio_history"), -1);
  TaskOptions layout_only;
  layout_only.load_motions = false;
  const std::shared_ptr<Task> without = MakeTask(f.Task({"task.module=\"\""}), layout_only);
  EXPECT_EQ(without->layout().group("teacher").Offset("amo_ref"), -1);
  EXPECT_EQ(without->layout().group("teacher").dim, t.dim - 15);
}

TEST(AmoTask, CurriculumSchedulesAtChosenSteps) {
  const AmoTaskConfig c = ParseAmoTaskConfig(Config::Load(ResolveDataPath("configs/tasks/amo_g1.toml")));
  // AMO Table VI: gait frequency 1.3 -> 1.0 Hz over steps 5000..10000, stance rate 0.2 -> 0.5 over 1000..2000.
  EXPECT_DOUBLE_EQ(c.gait_frequency.At(0), 1.3);
  EXPECT_DOUBLE_EQ(c.gait_frequency.At(5000), 1.3);
  EXPECT_DOUBLE_EQ(c.gait_frequency.At(7500), 1.15);
  EXPECT_DOUBLE_EQ(c.gait_frequency.At(20000), 1.0);
  EXPECT_DOUBLE_EQ(c.stance_rate.At(500), 0.2);
  EXPECT_DOUBLE_EQ(c.stance_rate.At(1500), 0.35);
  EXPECT_DOUBLE_EQ(c.stance_rate.At(3000), 0.5);
  // Table V: height from 100 env steps, torso from 2000, arms from 4000.
  EXPECT_EQ(c.height_from, 100);
  EXPECT_EQ(c.torso_from, 2000);
  EXPECT_EQ(c.arms_from, 4000);
}

// A new command every step: before the height stage the height is the default and the torso 0; after the
// height stage heights vary, the torso still 0; at the end everything is drawn within the ranges, a share
// of commands stand still, and the arm targets follow the arm motions.
TEST(AmoTask, CommandsFollowTheCurriculumAndStayInRange) {
  const AmoFiles f;
  const std::vector<std::string> every_step = {"task.command_interval_s=[0.01, 0.01]",
                                               "curriculum.height_from=50",
                                               "curriculum.torso_from=100",
                                               "curriculum.arms_from=100",
                                               "task.max_episode_s=100.0",
                                               "termination.min_height=-1.0"};
  EnvRig rig(MakeTask(f.Task(every_step)));
  int standing = 0, moving = 0;
  double arm_spread = 0;
  for (int s = 1; s <= 200; ++s) {
    rig.Step();
    const std::vector<float> c = rig.Teacher("commands");  // vx vy wz roll pitch yaw height
    ASSERT_EQ(c.size(), 7u);
    if (s < 50) {
      EXPECT_FLOAT_EQ(c[6], 0.78f) << "step " << s;
    } else {
      EXPECT_GE(c[6], 0.5f);
      EXPECT_LE(c[6], 0.8f);
    }
    if (s < 100) {
      for (int k = 3; k < 6; ++k) EXPECT_EQ(c[k], 0.f) << "step " << s;
    } else {
      EXPECT_GE(c[4], -0.52f);
      EXPECT_LE(c[4], 1.57f);
      EXPECT_LE(std::abs(c[3]), 0.7f);
      EXPECT_LE(std::abs(c[5]), 1.57f);
      arm_spread = std::max<double>(arm_spread, std::abs(rig.Teacher("last_targets")[15]));
    }
    EXPECT_LE(std::abs(c[0]), 0.5f);
    EXPECT_LE(std::abs(c[1]), 0.4f);
    (c[0] == 0 && c[1] == 0 && c[2] == 0 ? standing : moving)++;
  }
  EXPECT_GT(standing, 20);  // 30% of commands stand
  EXPECT_GT(moving, 100);
  EXPECT_GT(arm_spread, 0.2) << "the left shoulder follows the arm motion after arms_from";
}

TEST(AmoTask, SavedStateContinuesExactly) {
  const AmoFiles f;
  const std::shared_ptr<Task> task = MakeTask(f.Task());
  EnvRig a(task, 7), b(task, 99);
  for (int s = 0; s < 30; ++s) a.Step();
  b.env->LoadState(a.env->SaveState());
  for (int s = 0; s < 30; ++s) {
    a.Step();
    b.Step();
    ASSERT_EQ(a.obs[0], b.obs[0]) << "step " << s;
    ASSERT_EQ(a.reward, b.reward);
  }
}

TEST(AmoTask, RefusesBadInputs) {
  const AmoFiles f;
  std::string e = ErrorOf([&] { MakeTask(f.Task({"task.arm_motions=[\"" + f.empty + "\"]"})); });
  EXPECT_NE(e.find("empty.h5: no frames to play arm targets from"), std::string::npos) << e;
  e = ErrorOf([&] { MakeTask(f.Task({"commands.pitch=[1.0, -0.5]"})); });
  EXPECT_NE(e.find("commands.pitch: expected [MIN, MAX] with MIN <= MAX"), std::string::npos) << e;
  e = ErrorOf([&] { MakeTask(f.Task({"curriculum.stance_rate=[0.2, 0.5, 2000, 1000]"})); });
  EXPECT_NE(e.find("curriculum.stance_rate"), std::string::npos) << e;
  e = ErrorOf([&] { MakeTask(f.Task({"task.module=\"" + f.dir.Path("none.h5") + "\""})); });
  EXPECT_NE(e.find("none.h5"), std::string::npos) << e;
  // A module trained for other joints.
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  std::vector<std::string> swapped = rc.joint_names;
  std::swap(swapped[0], swapped[6]);
  const std::string other = f.dir.Path("other.h5");
  AmoFiles::MakeModule(rc, swapped).Save(other);
  e = ErrorOf([&] { MakeTask(f.Task({"task.module=\"" + other + "\""})); });
  EXPECT_NE(e.find("output 0 is right_hip_pitch_joint, the robot's joint 0 is left_hip_pitch_joint"), std::string::npos)
      << e;
}

}  // namespace
}  // namespace mimicpool
