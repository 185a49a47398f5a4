#include "motion_data/motion_check.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "envs/robot/robot_checks.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::DefaultRobotConfig;

const Robot& G1() {
  static const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(DefaultRobotConfig()));
  return *robot;
}

int JointIndex(const Robot& robot, const std::string& name) {
  const auto& names = robot.config().joint_names;
  return static_cast<int>(std::find(names.begin(), names.end(), name) - names.begin());
}

// Pelvis height at which the default pose has its lowest foot point exactly on the floor.
double StandingRootHeight(const Robot& robot) {
  const mjModel* m = robot.model();
  DataPtr d = MakeData(m);
  PlaceOnFloor(robot, d.get());
  return d->qpos[m->jnt_qposadr[m->body_jntadr[robot.root_body()]] + 2];
}

// The default pose standing still on the floor for `frames` frames.
MotionClip StandingClip(const Robot& robot, const std::string& name, int frames = 51, double fps = 50) {
  MotionClip clip;
  clip.name = name;
  clip.fps = fps;
  const double h = StandingRootHeight(robot);
  for (int f = 0; f < frames; ++f) {
    clip.root_pos.insert(clip.root_pos.end(), {0.0, 0.0, h});
    clip.root_quat.insert(clip.root_quat.end(), {1.0, 0.0, 0.0, 0.0});
    clip.joint_pos.insert(clip.joint_pos.end(), robot.config().default_pose.begin(), robot.config().default_pose.end());
  }
  return clip;
}

double& Joint(const Robot& robot, MotionClip& clip, int frame, int joint) {
  return clip.joint_pos[static_cast<size_t>(robot.num_joints()) * frame + joint];
}

bool HasWarning(const ClipCheck& c, const std::string& text) {
  for (const std::string& w : c.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

std::string Joined(const std::vector<std::string>& messages) {
  std::string s;
  for (const std::string& m : messages) s += m + "\n";
  return s;
}

TEST(MotionCheck, CleanStandingClipIsOk) {
  const ClipCheck c = CheckClip(G1(), StandingClip(G1(), "stand"));
  EXPECT_FALSE(c.broken) << Joined(c.errors);
  EXPECT_TRUE(c.errors.empty());
  EXPECT_TRUE(c.warnings.empty()) << Joined(c.warnings);
  EXPECT_EQ(c.name, "stand");
  EXPECT_EQ(c.frames, 51);
  EXPECT_EQ(c.non_finite, 0);
  EXPECT_EQ(c.bad_quat_frames, 0);
  EXPECT_EQ(c.limit_violations, 0);
  EXPECT_NEAR(c.foot_min, 0, 1e-9);
  EXPECT_NEAR(c.foot_mean, 0, 1e-9);
  EXPECT_NEAR(c.foot_max, 0, 1e-9);
  EXPECT_EQ(c.below_floor_frames, 0);
  EXPECT_EQ(c.max_root_speed, 0);
  EXPECT_EQ(c.max_joint_speed, 0);
  EXPECT_EQ(c.max_slide, 0);
}

TEST(MotionCheck, NanInJointPosIsBroken) {
  MotionClip clip = StandingClip(G1(), "nan_clip");
  Joint(G1(), clip, 10, 3) = std::numeric_limits<double>::quiet_NaN();
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_TRUE(c.broken);
  EXPECT_EQ(c.non_finite, 1);
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_NE(c.errors[0].find("joint_pos[10, 3]"), std::string::npos) << c.errors[0];
}

TEST(MotionCheck, InfiniteRootIsBroken) {
  MotionClip clip = StandingClip(G1(), "inf_clip");
  clip.root_pos[3 * 5] = std::numeric_limits<double>::infinity();
  clip.root_quat[4 * 6 + 1] = -std::numeric_limits<double>::infinity();
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_TRUE(c.broken);
  EXPECT_EQ(c.non_finite, 2);
}

TEST(MotionCheck, WrongJointPosSizeIsBrokenAndNamesTheClip) {
  MotionClip clip = StandingClip(G1(), "short_joints");
  clip.joint_pos.pop_back();
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_TRUE(c.broken);
  ASSERT_EQ(c.errors.size(), 1u);
  EXPECT_NE(c.errors[0].find("short_joints"), std::string::npos) << c.errors[0];
  EXPECT_NE(c.errors[0].find("joint_pos"), std::string::npos) << c.errors[0];
}

TEST(MotionCheck, EmptyClipZeroFpsAndMismatchedSizesAreShapeErrors) {
  MotionClip empty;
  empty.name = "empty";
  empty.fps = 50;
  MotionClip zero_fps = StandingClip(G1(), "zero_fps");
  zero_fps.fps = 0;
  MotionClip short_quat = StandingClip(G1(), "short_quat");
  short_quat.root_quat.resize(short_quat.root_quat.size() - 4);
  MotionClip ragged_root = StandingClip(G1(), "ragged_root");
  ragged_root.root_pos.pop_back();
  for (const MotionClip* clip : {&empty, &zero_fps, &short_quat, &ragged_root}) {
    const ClipCheck c = CheckClip(G1(), *clip);
    EXPECT_TRUE(c.broken) << clip->name;
    ASSERT_EQ(c.errors.size(), 1u) << clip->name;
    EXPECT_NE(c.errors[0].find(clip->name), std::string::npos) << c.errors[0];
  }
}

TEST(MotionCheck, ZeroQuaternionIsBroken) {
  MotionClip clip = StandingClip(G1(), "zero_quat");
  for (int k = 0; k < 4; ++k) clip.root_quat[4 * 7 + k] = 0;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_TRUE(c.broken);
  EXPECT_EQ(c.bad_quat_frames, 1);
}

TEST(MotionCheck, NonUnitQuaternionWarnsAndIsNormalised) {
  MotionClip clip = StandingClip(G1(), "long_quat");
  for (int f = 5; f < 10; ++f) clip.root_quat[4 * f] = 1.1;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_FALSE(c.broken);
  EXPECT_EQ(c.bad_quat_frames, 5);
  EXPECT_TRUE(HasWarning(c, "quaternion")) << Joined(c.warnings);
  EXPECT_EQ(c.warnings.size(), 1u) << Joined(c.warnings);
  // The kinematics saw the normalised (identity) orientation: the feet stay on the floor.
  EXPECT_NEAR(c.foot_min, 0, 1e-9);
  EXPECT_NEAR(c.foot_max, 0, 1e-9);
}

TEST(MotionCheck, JointBeyondItsRangeIsCountedWithTheExcess) {
  const Robot& robot = G1();
  const int elbow = JointIndex(robot, "left_elbow_joint");
  ASSERT_LT(elbow, robot.num_joints());
  MotionClip clip = StandingClip(robot, "elbow_over");
  for (int f = 10; f < 20; ++f) Joint(robot, clip, f, elbow) = robot.range_high()[elbow] + 0.2;
  Joint(robot, clip, 30, elbow) = robot.range_high()[elbow] + 0.1;
  const ClipCheck c = CheckClip(robot, clip);
  EXPECT_FALSE(c.broken);
  EXPECT_EQ(c.limit_violations, 11);
  EXPECT_NEAR(c.max_limit_excess, 0.2, 1e-9);
  EXPECT_EQ(c.worst_limit_joint, "left_elbow_joint");
  EXPECT_TRUE(HasWarning(c, "joint limits")) << Joined(c.warnings);
}

TEST(MotionCheck, JointWithinTheMarginIsNotAViolation) {
  const Robot& robot = G1();
  const int elbow = JointIndex(robot, "left_elbow_joint");
  MotionClip clip = StandingClip(robot, "elbow_at_limit");
  for (int f = 0; f < clip.num_frames(); ++f) Joint(robot, clip, f, elbow) = robot.range_low()[elbow] - 0.0005;
  const ClipCheck c = CheckClip(robot, clip);
  EXPECT_EQ(c.limit_violations, 0);
  EXPECT_FALSE(HasWarning(c, "joint limits")) << Joined(c.warnings);
}

TEST(MotionCheck, RootLoweredPutsTheFeetBelowTheFloor) {
  MotionClip clip = StandingClip(G1(), "sunk");
  for (int f = 20; f < 30; ++f) clip.root_pos[3 * f + 2] -= 0.03;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_FALSE(c.broken);
  EXPECT_EQ(c.below_floor_frames, 10);
  EXPECT_NEAR(c.foot_min, -0.03, 1e-9);
  EXPECT_NEAR(c.foot_max, 0, 1e-9);
  EXPECT_NEAR(c.foot_mean, -0.03 * 10 / 51, 1e-9);
  EXPECT_TRUE(HasWarning(c, "feet below the floor: 10 frames, lowest -0.030 m")) << Joined(c.warnings);
  EXPECT_FALSE(HasWarning(c, "floating"));
}

TEST(MotionCheck, RootRaisedEverywhereIsFloating) {
  MotionClip clip = StandingClip(G1(), "levitating");
  for (int f = 0; f < clip.num_frames(); ++f) clip.root_pos[3 * f + 2] += 0.4;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_FALSE(c.broken);
  EXPECT_NEAR(c.foot_min, 0.4, 1e-9);
  EXPECT_TRUE(HasWarning(c, "floating")) << Joined(c.warnings);
  EXPECT_EQ(c.below_floor_frames, 0);
}

TEST(MotionCheck, AJumpIsNotFloating) {
  // Raised in some frames only (a jump): the feet touch the floor elsewhere.
  MotionClip clip = StandingClip(G1(), "jump");
  for (int f = 10; f < 20; ++f) clip.root_pos[3 * f + 2] += 0.4;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_NEAR(c.foot_max, 0.4, 1e-9);
  EXPECT_FALSE(HasWarning(c, "floating")) << Joined(c.warnings);
}

TEST(MotionCheck, RootJumpIsASpeedOutlier) {
  MotionClip clip = StandingClip(G1(), "teleport");
  for (int f = 26; f < clip.num_frames(); ++f) clip.root_pos[3 * f] += 1.0;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_FALSE(c.broken);
  EXPECT_NEAR(c.max_root_speed, 50.0, 1e-9);
  EXPECT_EQ(c.root_speed_outliers, 1);
  EXPECT_TRUE(HasWarning(c, "root speed")) << Joined(c.warnings);
}

TEST(MotionCheck, FastJointIsASpeedOutlier) {
  const Robot& robot = G1();
  const int waist = JointIndex(robot, "waist_yaw_joint");
  ASSERT_LT(waist, robot.num_joints());
  MotionClip clip = StandingClip(robot, "whip");
  for (int f = 30; f < clip.num_frames(); ++f) Joint(robot, clip, f, waist) += 2.0;
  const ClipCheck c = CheckClip(robot, clip);
  EXPECT_FALSE(c.broken);
  EXPECT_NEAR(c.max_joint_speed, 100.0, 1e-9);
  EXPECT_EQ(c.fastest_joint, "waist_yaw_joint");
  EXPECT_EQ(c.joint_speed_outliers, 1);
  EXPECT_TRUE(HasWarning(c, "joint speed")) << Joined(c.warnings);
  EXPECT_EQ(c.limit_violations, 0) << "2 rad of waist yaw is within its range";
}

TEST(MotionCheck, FeetSlidingOnTheFloorWarns) {
  // The whole standing pose glides at 0.2 m/s for 1 s: both feet stay in stance and travel 0.2 m.
  MotionClip clip = StandingClip(G1(), "glide");
  for (int f = 0; f < clip.num_frames(); ++f) clip.root_pos[3 * f] += 0.2 * f / clip.fps;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_FALSE(c.broken);
  EXPECT_NEAR(c.max_slide, 0.2, 0.02);
  EXPECT_TRUE(HasWarning(c, "sliding")) << Joined(c.warnings);
  EXPECT_NEAR(c.max_root_speed, 0.2, 1e-9);
  EXPECT_EQ(c.root_speed_outliers, 0);
}

TEST(MotionCheck, LiftingTheFeetEndsAStancePhase) {
  // The same glide with the robot lifted off the floor in frames 20..30: two stance phases (frames 0..19
  // and 31..50) of 19 frame steps each, 0.076 m, not one of 0.2 m.
  MotionClip clip = StandingClip(G1(), "glide_hop");
  for (int f = 0; f < clip.num_frames(); ++f) clip.root_pos[3 * f] += 0.2 * f / clip.fps;
  for (int f = 20; f <= 30; ++f) clip.root_pos[3 * f + 2] += 0.1;
  const ClipCheck c = CheckClip(G1(), clip);
  EXPECT_NEAR(c.max_slide, 0.076, 1e-6);
}

TEST(MotionCheck, DatasetCountsAndReport) {
  MotionDataset dataset;
  dataset.clips.push_back(StandingClip(G1(), "clean_standing_clip"));
  MotionClip broken = StandingClip(G1(), "broken_clip");
  broken.joint_pos[0] = std::numeric_limits<double>::quiet_NaN();
  dataset.clips.push_back(broken);
  MotionClip warned = StandingClip(G1(), "a_rather_long_warned_clip_name_that_gets_cut", 101);
  for (int f = 0; f < warned.num_frames(); ++f) warned.root_pos[3 * f + 2] += 0.4;
  dataset.clips.push_back(warned);

  const DatasetCheck check = CheckDataset(G1(), dataset);
  ASSERT_EQ(check.clips.size(), 3u);
  EXPECT_EQ(check.broken, 1);
  EXPECT_EQ(check.warned, 1);
  EXPECT_EQ(check.total_frames, 51 + 51 + 101);
  EXPECT_NEAR(check.total_seconds, 1.0 + 1.0 + 2.0, 1e-12);

  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  PrintCheckReport(check, f);
  std::rewind(f);
  std::string text;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  std::fclose(f);

  // Each clip's table row carries its status.
  auto row_status = [&](const std::string& prefix) {
    std::istringstream lines(text);
    for (std::string line; std::getline(lines, line);)
      if (line.rfind(prefix, 0) == 0 && line.find(':') == std::string::npos) {
        std::istringstream fields(line);
        std::string field;
        for (int i = 0; i < 4; ++i) fields >> field;  // name, frames, seconds, status
        return field;
      }
    return std::string("(no row)");
  };
  EXPECT_EQ(row_status("clean_standing_clip "), "OK") << text;
  EXPECT_EQ(row_status("broken_clip "), "BROKEN") << text;
  EXPECT_EQ(row_status("a_rather_long_warned_clip..."), "WARN") << text;
  for (const char* s : {"clean_standing_clip", "broken_clip", "(mm)", "3 clips", "203 frames",
                        "1 broken", "1 warned", "floating", "non-finite"})
    EXPECT_NE(text.find(s), std::string::npos) << "missing '" << s << "' in:\n" << text;
  // The table row is cut to its column; the messages give the full name.
  EXPECT_NE(text.find("a_rather_long_warned_clip..."), std::string::npos) << text;
  EXPECT_NE(text.find("a_rather_long_warned_clip_name_that_gets_cut (WARN):"), std::string::npos) << text;
  // The clean clip has no message block.
  EXPECT_EQ(text.find("clean_standing_clip ("), std::string::npos) << text;
}

}  // namespace
}  // namespace mimicpool

namespace mimicpool {
namespace {

TEST(MotionCheck, WarningSharesCountClipsPerKindMostCommonFirst) {
  std::vector<ClipCheck> clips(4);
  clips[0].warnings = {"joint speed outlier: 3 (frame pair, joint) above 25.0 rad/s", "feet below the floor: 2 frames"};
  clips[1].warnings = {"joint speed outlier: 1 (frame pair, joint) above 25.0 rad/s"};
  clips[2].warnings = {};
  // Two warnings of one kind in a clip count the clip once.
  clips[3].warnings = {"joint speed outlier: 1", "joint speed outlier: 2"};
  EXPECT_EQ(WarningShares(clips),
            "  joint speed outlier: 3 of 4 clips (75.0%)\n  feet below the floor: 1 of 4 clips (25.0%)\n");
  EXPECT_EQ(WarningShares({clips[2]}), "");
}

}  // namespace
}  // namespace mimicpool
