#include "motion_data/motion_synth.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "motion_data/motion_check.h"
#include "motion_data/motion_kinematics.h"
#include "test_util.h"

namespace mimicpool {
namespace {

const std::vector<std::string> kKinds = {
    "stand",         "arm_raise_one", "arm_raise_both", "wave",         "arm_circles",   "reach_one",
    "reach_both",    "torso_bend",    "torso_twist",    "squat",        "crouch",        "weight_shift",
    "step_in_place", "walk_forward",  "walk_backward",  "walk_sideways", "turn_in_place"};
const std::vector<std::string> kDefects = {"levitation", "too_fast", "lean", "flip", "teleport"};

// Lowest world z of one foot's collision geoms (boxes on the G1), after mj_kinematics.
double FootLowestZ(const Robot& robot, const mjData* d, int foot_body) {
  const mjModel* m = robot.model();
  double z = 1e9;
  for (int g : robot.foot_geoms()) {
    if (m->geom_bodyid[g] != foot_body) continue;
    const mjtNum* p = d->geom_xpos + 3 * g;
    const mjtNum* r = d->geom_xmat + 9 * g;
    const mjtNum* s = m->geom_size + 3 * g;
    const double low = m->geom_type[g] == mjGEOM_BOX
                           ? p[2] - std::abs(r[6]) * s[0] - std::abs(r[7]) * s[1] - std::abs(r[8]) * s[2]
                           : p[2] - m->geom_rbound[g];
    z = std::min(z, low);
  }
  return z;
}

// Per-frame quantities of a clip that the checks below need.
struct ClipStats {
  double min_lowest = 1e9;           // lowest foot point over all frames
  double max_support_gap = 0;        // max over frames of the lower foot's lowest point
  double max_slip = 0;               // horizontal travel of a foot body within one stance phase
  double max_joint_speed = 0, max_root_speed = 0, max_root_jump = 0;
  double max_range_excess = 0;       // rad beyond the model's joint range
  double roll_turn = 0;              // accumulated root rotation about its own x axis (rad)
  double max_lean = 0;               // horizontal distance pelvis - midpoint of the feet
  double max_tilt = 0;               // angle of the pelvis z axis from vertical
  // How far (m) the centre of mass, and the ZMP of a point mass there (com - com'' z / g), get outside the
  // bounding box of the soles on the floor (negative: inside).
  double com_outside = -1e9, zmp_outside = -1e9;
};

ClipStats Measure(const Robot& robot, const MotionClip& clip) {
  const mjModel* m = robot.model();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  const int n = clip.num_frames(), nj = robot.num_joints();
  const std::vector<int>& feet = robot.feet();
  ClipStats s;
  std::vector<bool> in_stance(feet.size(), false);
  std::vector<double> com(3 * n);
  std::vector<std::array<double, 4>> support(n);  // x min, x max, y min, y max
  std::vector<std::array<double, 2>> stance_start(feet.size());
  for (int f = 0; f < n; ++f) {
    SetClipPose(robot, clip, f, d);
    mj_kinematics(m, d);
    mj_comPos(m, d);
    std::copy(d->subtree_com + 3 * robot.root_body(), d->subtree_com + 3 * robot.root_body() + 3, &com[3 * f]);
    support[f] = {1e9, -1e9, 1e9, -1e9};
    for (int g : robot.foot_geoms()) {
      const mjtNum* p = d->geom_xpos + 3 * g;
      const mjtNum* r = d->geom_xmat + 9 * g;
      const mjtNum* size = m->geom_size + 3 * g;
      if (p[2] - std::abs(r[6]) * size[0] - std::abs(r[7]) * size[1] - std::abs(r[8]) * size[2] > 0.002) continue;
      const double ex = std::abs(r[0]) * size[0] + std::abs(r[1]) * size[1];
      const double ey = std::abs(r[3]) * size[0] + std::abs(r[4]) * size[1];
      support[f] = {std::min(support[f][0], p[0] - ex), std::max(support[f][1], p[0] + ex),
                    std::min(support[f][2], p[1] - ey), std::max(support[f][3], p[1] + ey)};
    }
    double lower = 1e9;
    double mid[2] = {0, 0};
    for (size_t k = 0; k < feet.size(); ++k) {
      const double z = FootLowestZ(robot, d, feet[k]);
      lower = std::min(lower, z);
      const double* x = d->xpos + 3 * feet[k];
      mid[0] += x[0] / feet.size();
      mid[1] += x[1] / feet.size();
      if (z < 0.01) {
        if (!in_stance[k]) stance_start[k] = {x[0], x[1]};
        in_stance[k] = true;
        s.max_slip = std::max(s.max_slip, std::hypot(x[0] - stance_start[k][0], x[1] - stance_start[k][1]));
      } else {
        in_stance[k] = false;
      }
    }
    s.min_lowest = std::min(s.min_lowest, lower);
    s.max_support_gap = std::max(s.max_support_gap, lower);
    const double* root = &clip.root_pos[3 * f];
    s.max_lean = std::max(s.max_lean, std::hypot(root[0] - mid[0], root[1] - mid[1]));
    const double* q = &clip.root_quat[4 * f];
    s.max_tilt = std::max(s.max_tilt, std::acos(std::clamp(1 - 2 * (q[1] * q[1] + q[2] * q[2]), -1.0, 1.0)));
    for (int i = 0; i < nj; ++i) {
      const double v = clip.joint_pos[nj * f + i];
      s.max_range_excess = std::max({s.max_range_excess, robot.range_low()[i] - v, v - robot.range_high()[i]});
    }
    if (f + 1 < n) {
      double jump = 0;
      for (int k = 0; k < 3; ++k) jump += std::pow(clip.root_pos[3 * f + 3 + k] - root[k], 2);
      jump = std::sqrt(jump);
      s.max_root_jump = std::max(s.max_root_jump, jump);
      s.max_root_speed = std::max(s.max_root_speed, jump * clip.fps);
      for (int i = 0; i < nj; ++i)
        s.max_joint_speed = std::max(
            s.max_joint_speed, std::abs(clip.joint_pos[nj * (f + 1) + i] - clip.joint_pos[nj * f + i]) * clip.fps);
      // Rotation from this frame to the next, in this frame's axes.
      double inv[4], rel[4], rot[3];
      mju_negQuat(inv, q);
      mju_mulQuat(rel, inv, q + 4);
      mju_quat2Vel(rot, rel, 1);
      s.roll_turn += rot[0];
    }
  }
  auto outside = [&](int f, double x, double y) {
    const auto& b = support[f];
    return std::max({b[0] - x, x - b[1], b[2] - y, y - b[3]});
  };
  for (int f = 0; f < n; ++f) {
    if (support[f][0] > support[f][1]) continue;  // nothing on the floor
    s.com_outside = std::max(s.com_outside, outside(f, com[3 * f], com[3 * f + 1]));
    if (f == 0 || f == n - 1) continue;
    double zmp[2];
    for (int k = 0; k < 2; ++k) {
      const double acc = (com[3 * (f + 1) + k] - 2 * com[3 * f + k] + com[3 * (f - 1) + k]) * clip.fps * clip.fps;
      zmp[k] = com[3 * f + k] - acc * com[3 * f + 2] / 9.81;
    }
    s.zmp_outside = std::max(s.zmp_outside, outside(f, zmp[0], zmp[1]));
  }
  return s;
}

bool IsGait(const std::string& kind) {
  return kind == "step_in_place" || kind.rfind("walk_", 0) == 0 || kind == "turn_in_place";
}

class SynthTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    robot_ = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
    const auto start = std::chrono::steady_clock::now();
    dataset_ = new MotionDataset(SynthesizeDataset(*robot_, SynthOptions{}));
    seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    double total = 0;
    for (const MotionClip& clip : dataset_->clips) total += clip.duration();
    std::printf("[ synth    ] %zu clips, %.1f s of motion, generated in %.2f s\n", dataset_->clips.size(), total,
                seconds_);
  }
  static void TearDownTestSuite() {
    delete dataset_;
    dataset_ = nullptr;
    robot_.reset();
  }
  static std::vector<const MotionClip*> Clips(const std::string& label) {
    std::vector<const MotionClip*> out;
    for (const MotionClip& clip : dataset_->clips)
      if (clip.label == label) out.push_back(&clip);
    return out;
  }

  static std::shared_ptr<const Robot> robot_;
  static MotionDataset* dataset_;
  static double seconds_;
};

std::shared_ptr<const Robot> SynthTest::robot_;
MotionDataset* SynthTest::dataset_ = nullptr;
double SynthTest::seconds_ = 0;

bool SameClips(const MotionDataset& a, const MotionDataset& b) {
  if (a.clips.size() != b.clips.size()) return false;
  for (size_t i = 0; i < a.clips.size(); ++i) {
    const MotionClip &x = a.clips[i], &y = b.clips[i];
    if (x.name != y.name || x.root_pos != y.root_pos || x.root_quat != y.root_quat || x.joint_pos != y.joint_pos ||
        x.split != y.split || x.tags != y.tags)
      return false;
  }
  return true;
}

TEST_F(SynthTest, DeterministicForASeed) {
  const MotionDataset again = SynthesizeDataset(*robot_, SynthOptions{});
  EXPECT_TRUE(SameClips(*dataset_, again));
  SynthOptions other;
  other.seed = 2;
  EXPECT_FALSE(SameClips(*dataset_, SynthesizeDataset(*robot_, other)));
}

// (Its generation time is printed above, not asserted: timings are benchmarks, not tests.)
TEST_F(SynthTest, DatasetCarriesTheRobotsNameAndJointOrder) {
  EXPECT_EQ(dataset_->robot, robot_->config().name);
  EXPECT_EQ(dataset_->joint_names, robot_->config().joint_names);
}

TEST_F(SynthTest, EveryKindAndDefectIsPresentWithItsAttributes) {
  std::map<std::string, int> kinds, defects;
  std::set<std::string> names;
  for (const MotionClip& clip : dataset_->clips) {
    EXPECT_TRUE(names.insert(clip.name).second) << "duplicate name " << clip.name;
    ASSERT_EQ(clip.tags.size(), 1u) << clip.name;
    EXPECT_NO_THROW(ValidateClipShape(clip, robot_->num_joints(), "test"));
    EXPECT_DOUBLE_EQ(clip.fps, 50.0);
    EXPECT_EQ(clip.weight, 1.0);
    if (clip.label == kLabelFeasible) {
      ++kinds[clip.tags[0]];
      EXPECT_EQ(clip.source, "synth:" + clip.tags[0]);
      EXPECT_EQ(clip.name.rfind(clip.tags[0] + "_", 0), 0u) << clip.name;
      EXPECT_GE(clip.duration(), 4.0 - 1e-9) << clip.name;
      EXPECT_LE(clip.duration(), 10.0 + 1e-9) << clip.name;
    } else {
      ASSERT_EQ(clip.label, kLabelInfeasible) << clip.name;
      ++defects[clip.tags[0]];
      EXPECT_EQ(clip.source, "synth:infeasible_" + clip.tags[0]);
      EXPECT_EQ(clip.split, "train") << clip.name;
    }
  }
  for (const std::string& kind : kKinds) EXPECT_EQ(kinds[kind], 4) << kind;
  EXPECT_EQ(kinds.size(), kKinds.size());
  for (const std::string& defect : kDefects) EXPECT_EQ(defects[defect], 2) << defect;
  EXPECT_EQ(defects.size(), kDefects.size());
}

TEST_F(SynthTest, AboutAQuarterOfTheFeasibleClipsAreHeldOutAcrossKinds) {
  int test = 0, total = 0;
  std::map<std::string, int> per_kind;
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    ++total;
    ASSERT_TRUE(clip->split == "test" || clip->split == "train") << clip->split;
    if (clip->split == "test") {
      ++test;
      ++per_kind[clip->tags[0]];
    }
  }
  EXPECT_NEAR(static_cast<double>(test) / total, 0.25, 0.03);
  for (const std::string& kind : kKinds) EXPECT_EQ(per_kind[kind], 1) << kind;
}

TEST_F(SynthTest, FeasibleClipsAreKinematicallyValidAndPlausible) {
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    SCOPED_TRACE(clip->name);
    const ClipStats s = Measure(*robot_, *clip);
    EXPECT_LE(s.max_range_excess, 1e-3);
    EXPECT_GE(s.min_lowest, -0.005);
    EXPECT_LE(s.max_support_gap, 0.005) << "a frame with no foot on the floor";
    EXPECT_LT(s.max_slip, 0.01);
    EXPECT_LT(s.max_joint_speed, 10.0);
    EXPECT_LT(s.max_root_speed, 1.5);
  }
}

TEST_F(SynthTest, FeasibleClipsAreBalanced) {
  // Quasi-static kinds keep the centre of mass over the feet; everywhere the ZMP of a point mass at the
  // centre of mass stays on the soles in contact (it leaves out the limbs' angular momentum: a margin).
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    SCOPED_TRACE(clip->name);
    const ClipStats s = Measure(*robot_, *clip);
    if (IsGait(clip->tags[0])) {
      EXPECT_LT(s.zmp_outside, 0.01);
    } else {
      EXPECT_LT(s.com_outside, -0.01);
      EXPECT_LT(s.zmp_outside, 0.005);
    }
  }
}

TEST_F(SynthTest, FeasibleClipsStartAndEndInTheDefaultPose) {
  const int nj = robot_->num_joints();
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    SCOPED_TRACE(clip->name);
    const int last = clip->num_frames() - 1;
    for (int f : {0, last})
      for (int i = 0; i < nj; ++i) EXPECT_NEAR(clip->joint_pos[nj * f + i], robot_->config().default_pose[i], 0.02);
    EXPECT_NEAR(clip->root_pos[2], robot_->config().root_height, 0.03);
    // Velocities fade out: the first and last frame pairs barely move.
    for (int f : {0, last - 1})
      for (int i = 0; i < nj; ++i)
        EXPECT_LT(std::abs(clip->joint_pos[nj * (f + 1) + i] - clip->joint_pos[nj * f + i]) * clip->fps, 0.05);
  }
}

TEST_F(SynthTest, GaitsStepAndTravel) {
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    const std::string& kind = clip->tags[0];
    const int last = clip->num_frames() - 1;
    const double dx = clip->root_pos[3 * last] - clip->root_pos[0];
    const double dy = clip->root_pos[3 * last + 1] - clip->root_pos[1];
    double rpy[3];
    quat::ToRollPitchYaw(&clip->root_quat[4 * last], rpy);
    if (kind == "walk_forward") {
      EXPECT_GT(dx, 0.2) << clip->name;
    }
    if (kind == "walk_backward") {
      EXPECT_LT(dx, -0.2) << clip->name;
    }
    if (kind == "walk_sideways") {
      EXPECT_GT(std::abs(dy), 0.2) << clip->name;
    }
    if (kind == "turn_in_place") {
      EXPECT_GT(std::abs(rpy[2]), 0.3) << clip->name;
    }
    if (kind == "walk_forward" || kind == "step_in_place" || kind == "turn_in_place") {
      // Some frame has a foot well off the floor.
      DataPtr d = MakeData(robot_->model());
      double highest = 0;
      for (int f = 0; f < clip->num_frames(); ++f) {
        SetClipPose(*robot_, *clip, f, d.get());
        mj_kinematics(robot_->model(), d.get());
        for (int foot : robot_->feet()) highest = std::max(highest, FootLowestZ(*robot_, d.get(), foot));
      }
      EXPECT_GT(highest, 0.04) << clip->name;
    }
  }
}

TEST_F(SynthTest, InfeasibleClipsHaveTheirDefect) {
  for (const MotionClip* clip : Clips(kLabelInfeasible)) {
    SCOPED_TRACE(clip->name);
    const ClipStats s = Measure(*robot_, *clip);
    const std::string& defect = clip->tags[0];
    if (defect == "levitation") {
      EXPECT_GT(s.min_lowest, 0.55);  // above H2O's 0.5 m: the filter's criterion can see it
    }
    if (defect == "too_fast") {
      EXPECT_GT(s.max_joint_speed, 25.0);
    }
    if (defect == "teleport") {
      EXPECT_GT(s.max_root_jump, 0.4);
    }
    if (defect == "flip") {
      EXPECT_GT(std::abs(s.roll_turn), 3.0);
    }
    if (defect == "lean") {
      EXPECT_TRUE(s.max_lean > 0.3 || s.max_tilt > 0.7) << s.max_lean << " " << s.max_tilt;
    }
    if (defect != "too_fast") {
      EXPECT_LE(s.max_range_excess, 1e-3);
    }
  }
}

TEST_F(SynthTest, FeasibleClipsPassTheDatasetCheck) {
  for (const MotionClip* clip : Clips(kLabelFeasible)) {
    const ClipCheck check = CheckClip(*robot_, *clip);
    std::string messages;
    for (const std::string& w : check.warnings) messages += "\n  warning: " + w;
    for (const std::string& e : check.errors) messages += "\n  error: " + e;
    EXPECT_FALSE(check.broken) << clip->name << messages;
    EXPECT_TRUE(check.warnings.empty() && check.errors.empty()) << clip->name << messages;
  }
}

TEST(Synth, OptionsShapeTheDataset) {
  auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  SynthOptions options;
  options.clips_per_kind = 1;
  options.infeasible = false;
  options.test_fraction = 0;
  options.fps = 30;
  options.seed = 7;
  const MotionDataset d = SynthesizeDataset(*robot, options);
  EXPECT_EQ(d.clips.size(), kKinds.size());
  for (const MotionClip& clip : d.clips) {
    EXPECT_EQ(clip.label, kLabelFeasible);
    EXPECT_EQ(clip.split, "train");
    EXPECT_DOUBLE_EQ(clip.fps, 30.0);
  }
  options.fps = 0;
  EXPECT_THROW(SynthesizeDataset(*robot, options), Error);
}

}  // namespace
}  // namespace mimicpool
