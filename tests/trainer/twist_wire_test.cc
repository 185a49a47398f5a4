// TWIST's and TWIST2's wire forms (trainer/deploy/twist_mimic.h), the reference guard (reference_guard.h) and
// the state keys serve publishes (state_publisher.h), checked value by value against formulas computed by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "envs/robot/robot_config.h"
#include "envs/tasks/tracking/reference_frame.h"
#include "test_util.h"
#include "trainer/deploy/reference_guard.h"
#include "trainer/deploy/state_publisher.h"
#include "trainer/deploy/twist_mimic.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;

// A frame with a value of its own in every field.
ReferenceFrame SomeFrame(const RobotConfig& rc) {
  ReferenceFrame f;
  f.root_height = 0.7;
  f.rpy[0] = 0.1;
  f.rpy[1] = -0.2;
  f.rpy[2] = 3.0;
  f.lin_vel_b[0] = 0.5;
  f.lin_vel_b[1] = -0.1;
  f.lin_vel_b[2] = 0.05;
  f.yaw_rate_b = -0.3;
  for (int j = 0; j < rc.num_joints(); ++j) f.q.push_back(0.01 * (j + 1));
  return f;
}

TEST(TwistWire, TheYawRateIsTheRootFramesZAsTwistComputesIt) {
  // TWIST (g1_mimic_distill.py, server_high_level_motion_lib.py): yaw rate = quat_rotate_inverse(root_rot,
  // root_ang_vel)[2]. By hand: pitched 30 degrees about y and turning at 1 rad/s about the world z, the root
  // frame's z sees cos(30 deg) = 0.8660254 rad/s; the world z is 1.
  const double half = 0.5 * M_PI / 6;
  const double quat[4] = {std::cos(half), 0, std::sin(half), 0};  // w first
  const double pos[3] = {0, 0, 0.7}, lin[3] = {0, 0, 0}, ang_w[3] = {0, 0, 1};
  ReferenceFrame f;
  ToReferenceFrame(pos, quat, lin, ang_w, std::vector<double>(29, 0.0), &f);
  EXPECT_NEAR(f.yaw_rate_b, 0.8660254, 1e-7);
  EXPECT_NEAR(f.yaw_rate_w, 1.0, 1e-12);
  EXPECT_NEAR(f.rpy[1], M_PI / 6, 1e-12);
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  const MimicCodec codec(rc.joint_names, rc.default_pose);
  f.q = rc.default_pose;
  EXPECT_NEAR(codec.FromFrame(f, MimicForm::kTwist)[7], 0.8660254, 1e-7);   // entry 7 of TWIST's 33
  EXPECT_NEAR(codec.FromFrame(f, MimicForm::kTwist2)[5], 0.8660254, 1e-7);  // entry 5 of TWIST2's 35
  // Read back, the world z is estimated as cos(roll) cos(pitch) x the root z (the wire has no x, y rates).
  ReferenceFrame back;
  codec.ToFrame(codec.FromFrame(f, MimicForm::kTwist), false, "k", &back);
  EXPECT_NEAR(back.yaw_rate_b, 0.8660254, 1e-7);
  EXPECT_NEAR(back.yaw_rate_w, 0.75, 1e-7);
  // The observation feeds the frame the policy was trained on.
  std::vector<double> obs(8 + 29);
  ObsOut root_frame{obs.data(), 37};
  PutReferenceFrame(back, 0.0, true, root_frame);
  EXPECT_DOUBLE_EQ(obs[7], back.yaw_rate_b);
  ObsOut world{obs.data(), 37};
  PutReferenceFrame(back, 0.0, false, world);
  EXPECT_DOUBLE_EQ(obs[7], back.yaw_rate_w);
}

TEST(TwistWire, EveryFormMapsItsJointsAndRoundTrips) {
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  const MimicCodec codec(rc.joint_names, rc.default_pose);
  const ReferenceFrame f = SomeFrame(rc);
  const std::vector<double> twist = codec.FromFrame(f, MimicForm::kTwist), no_roll =
                                                                             codec.FromFrame(f, MimicForm::kTwistNoWristRoll),
                            twist2 = codec.FromFrame(f, MimicForm::kTwist2), full = codec.FromFrame(f, MimicForm::kFull);
  ASSERT_EQ(twist.size(), 33u);
  ASSERT_EQ(no_roll.size(), 31u);
  ASSERT_EQ(twist2.size(), 35u);
  ASSERT_EQ(full.size(), 37u);
  // TWIST's order: 12 legs, 3 waist, left shoulder pitch/roll/yaw, elbow, wrist roll, then the right arm.
  EXPECT_DOUBLE_EQ(twist[8 + 19], f.q[19]);  // left_wrist_roll_joint
  EXPECT_DOUBLE_EQ(twist[8 + 20], f.q[22]);  // right_shoulder_pitch_joint
  // Without wrist roll: the left elbow (18) is followed by the right shoulder pitch (22).
  EXPECT_DOUBLE_EQ(no_roll[8 + 18], f.q[18]);
  EXPECT_DOUBLE_EQ(no_roll[8 + 19], f.q[22]);
  EXPECT_DOUBLE_EQ(no_roll[30], f.q[25]);  // right_elbow_joint last
  // TWIST2: vx, vy, z, roll, pitch, yaw rate, the 29 joints.
  EXPECT_DOUBLE_EQ(twist2[0], 0.5);
  EXPECT_DOUBLE_EQ(twist2[1], -0.1);
  EXPECT_DOUBLE_EQ(twist2[2], 0.7);
  EXPECT_DOUBLE_EQ(twist2[3], 0.1);
  EXPECT_DOUBLE_EQ(twist2[4], -0.2);
  EXPECT_DOUBLE_EQ(twist2[5], -0.3);
  for (int j = 0; j < 29; ++j) EXPECT_DOUBLE_EQ(twist2[6 + j], f.q[j]);

  ReferenceFrame back;
  EXPECT_EQ(codec.ToFrame(twist, false, "k", &back), MimicForm::kTwist);
  for (int j = 0; j < rc.num_joints(); ++j) {
    const bool sent = rc.joint_names[j].find("wrist_pitch") == std::string::npos &&
                      rc.joint_names[j].find("wrist_yaw") == std::string::npos;
    EXPECT_DOUBLE_EQ(back.q[j], sent ? f.q[j] : rc.default_pose[j]) << rc.joint_names[j];
  }
  EXPECT_DOUBLE_EQ(back.rpy[2], 3.0);
  EXPECT_EQ(codec.ToFrame(no_roll, false, "k", &back), MimicForm::kTwistNoWristRoll);
  for (int j = 0; j < rc.num_joints(); ++j) {
    const bool sent = rc.joint_names[j].find("wrist") == std::string::npos;
    EXPECT_DOUBLE_EQ(back.q[j], sent ? f.q[j] : rc.default_pose[j]) << rc.joint_names[j];
  }
  EXPECT_EQ(codec.ToFrame(full, false, "k", &back), MimicForm::kFull);
  EXPECT_EQ(back.q, f.q);
  back.rpy[2] = 1.25;  // TWIST2 sends no yaw: the frame keeps the caller's
  EXPECT_EQ(codec.ToFrame(twist2, true, "k", &back), MimicForm::kTwist2);
  EXPECT_EQ(back.q, f.q);
  EXPECT_DOUBLE_EQ(back.rpy[2], 1.25);
  EXPECT_DOUBLE_EQ(back.lin_vel_b[2], 0.0);
  EXPECT_DOUBLE_EQ(back.root_height, 0.7);

  EXPECT_NE(ErrorOf([&] { codec.ToFrame(std::vector<double>(32, 0.0), false, "redis key action_mimic_g1", &back); })
                .find("redis key action_mimic_g1: 32 values, expected 33 (TWIST's action_mimic_g1), 31 (TWIST's "
                      "g1_without_wrist_roll) or 37"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { codec.ToFrame(twist, true, "redis key action_body_x", &back); })
                .find("redis key action_body_x: 33 values, expected 35 (TWIST2's body stream"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { ParseMimicForm("twist3", "stream --format"); }).find("'twist3' is not a stream form"),
            std::string::npos);
  // A policy of TWIST's 25 joints in another order: its full form would be read as TWIST's 33.
  std::vector<std::string> twist25 = TwistMimicJointNames();
  std::swap(twist25[0], twist25[6]);
  EXPECT_NE(ErrorOf([&] { MimicCodec(twist25, std::vector<double>(25, 0.0)); })
                .find("the policy's 25 joints give its full reference form as many values as one of TWIST's"),
            std::string::npos);
  std::vector<std::string> names = rc.joint_names;
  names.erase(names.begin() + 3);
  EXPECT_NE(ErrorOf([&] { MimicCodec(names, std::vector<double>(names.size(), 0.0)); }).find("'left_knee_joint'"),
            std::string::npos);
}

ReferenceLimits Limits(const RobotConfig& rc) {
  ReferenceLimits l;
  l.joint_names = rc.joint_names;
  l.q_low.assign(rc.num_joints(), -1.0);
  l.q_high.assign(rc.num_joints(), 1.0);
  return l;
}

TEST(ReferenceGuard, RefusesValuesOutsideTheRobotsRangesAndJumpsNamingTheField) {
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  const ReferenceLimits l = Limits(rc);
  const ReferenceFrame good = SomeFrame(rc);
  EXPECT_EQ(CheckReference(good, nullptr, 0.02, l), "");
  ReferenceFrame f = good;
  f.root_height = 3.0;
  EXPECT_EQ(CheckReference(f, nullptr, 0.02, l), "root height 3.000 m is outside [0.20, 1.50] m");
  f = good;
  f.rpy[1] = -1.5;
  EXPECT_EQ(CheckReference(f, nullptr, 0.02, l), "pitch -1.500 rad exceeds +-1.20 rad");
  f = good;
  f.lin_vel_b[1] = 9;
  EXPECT_EQ(CheckReference(f, nullptr, 0.02, l), "root velocity y 9.000 m/s exceeds +-5.00 m/s");
  f = good;
  f.q[3] = 1.2;  // 0.2 outside [-1, 1], past the 0.1 margin
  EXPECT_EQ(CheckReference(f, nullptr, 0.02, l),
            "joint left_knee_joint 1.200 rad is outside its range [-1.000, 1.000] rad (+-0.10 rad margin)");
  f.q[3] = 1.05;  // within the margin
  EXPECT_EQ(CheckReference(f, nullptr, 0.02, l), "");
  // Jumps: 0.6 rad in one 20 ms step is 30 rad/s (over 25); the same over 0.1 s is 6 rad/s.
  f = good;
  f.q[0] += 0.6;
  EXPECT_EQ(CheckReference(f, &good, 0.02, l),
            "joint left_hip_pitch_joint jumps 0.600 rad in 0.020 s (more than 25.0 rad/s)");
  EXPECT_EQ(CheckReference(f, &good, 0.1, l), "");
  f = good;
  f.root_height += 0.1;
  EXPECT_EQ(CheckReference(f, &good, 0.02, l), "root height jumps 0.100 m in 0.020 s (more than 3.00 m/s)");
  ReferenceLimits off = l;
  off.max_height_speed = 0;
  EXPECT_EQ(CheckReference(f, &good, 0.02, off), "");
}

TEST(ReferenceGuard, TargetsMoveAtMostTheBoundPerStep) {
  const std::vector<double> prev = {0.0, 0.0, 1.0};
  std::vector<double> t = {0.1, -0.9, 1.2};
  EXPECT_EQ(LimitTargetStep(prev, 0.5, &t), 1);
  EXPECT_EQ(t, (std::vector<double>{0.1, -0.5, 1.2}));
  t = {3.0, -3.0, 0.0};
  EXPECT_EQ(LimitTargetStep(prev, 0.0, &t), 0);  // no bound
  EXPECT_EQ(t, (std::vector<double>{3.0, -3.0, 0.0}));
}

TEST(StatePublisher, WritesTwistsAndTwist2sStateKeysEntryByEntry) {
  const RobotConfig rc = LoadRobotConfig(kDefaultRobotConfig);
  const int nj = rc.num_joints();
  RobotState s;
  for (int k = 0; k < 3; ++k) {
    s.root_pos[k] = 0.1 * k;
    s.ang_vel_b[k] = 0.4 * (k + 1);
    s.rpy[k] = 0.05 * (k + 1);
  }
  s.root_quat[0] = 1;
  s.root_quat[1] = s.root_quat[2] = s.root_quat[3] = 0;
  for (int j = 0; j < nj; ++j) {
    s.q.push_back(0.02 * j);
    s.qd.push_back(1.0 + j);
  }
  std::vector<double> targets(nj, 0.3), action(nj, -0.2), hand(7, 0.5);
  PublishedState p;
  p.t_s = 1.5;
  p.status = "tracking";
  p.robot = &s;
  p.targets = &targets;
  p.last_action = &action;
  p.hands[0] = &hand;
  const auto value = [](const std::vector<std::pair<std::string, std::string>>& kv, const std::string& key) {
    for (const auto& [k, v] : kv)
      if (k == key) return nlohmann::json::parse(v);
    ADD_FAILURE() << "no key " << key;
    return nlohmann::json();
  };
  // TWIST: gyro x 0.25, roll, pitch, q - default, qd x 0.05 (ankles 0), last action.
  const StatePublisher twist("twist", "p", "", rc.joint_names, rc.default_pose);
  const auto kv = twist.Step(p);
  const nlohmann::json body = value(kv, "state_body_g1");
  ASSERT_EQ(body.size(), static_cast<size_t>(5 + 3 * nj));
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(body[k].get<double>(), 0.25 * 0.4 * (k + 1));
  EXPECT_DOUBLE_EQ(body[3].get<double>(), 0.05);
  EXPECT_DOUBLE_EQ(body[4].get<double>(), 0.10);
  for (int j = 0; j < nj; ++j) {
    EXPECT_DOUBLE_EQ(body[5 + j].get<double>(), 0.02 * j - rc.default_pose[j]) << rc.joint_names[j];
    const bool ankle = rc.joint_names[j].find("ankle") != std::string::npos;
    EXPECT_DOUBLE_EQ(body[5 + nj + j].get<double>(), ankle ? 0.0 : 0.05 * (1.0 + j)) << rc.joint_names[j];
    EXPECT_DOUBLE_EQ(body[5 + 2 * nj + j].get<double>(), -0.2);
  }
  EXPECT_EQ(value(kv, "state_p")["status"], "tracking");
  EXPECT_EQ(value(kv, "targets_p").size(), static_cast<size_t>(nj));
  EXPECT_TRUE(twist.Signals(true).empty());
  // TWIST2: ang vel (3), roll, pitch, the 29 joints; hands echo the command (zeros without one); t_state.
  const StatePublisher twist2("twist2", "p", "unitree_g1_with_hands", rc.joint_names, rc.default_pose);
  const auto kv2 = twist2.Step(p);
  const nlohmann::json body2 = value(kv2, "state_body_unitree_g1_with_hands");
  ASSERT_EQ(body2.size(), 34u);
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(body2[k].get<double>(), 0.4 * (k + 1));
  EXPECT_DOUBLE_EQ(body2[3].get<double>(), 0.05);
  EXPECT_DOUBLE_EQ(body2[4].get<double>(), 0.10);
  for (int j = 0; j < 29; ++j) EXPECT_DOUBLE_EQ(body2[5 + j].get<double>(), 0.02 * j);
  EXPECT_EQ(value(kv2, "state_hand_left_unitree_g1_with_hands"), nlohmann::json(hand));
  EXPECT_EQ(value(kv2, "state_hand_right_unitree_g1_with_hands"), nlohmann::json(std::vector<double>(7, 0.0)));
  EXPECT_EQ(value(kv2, "state_neck_unitree_g1_with_hands").size(), 2u);
  EXPECT_GT(value(kv2, "t_state").get<double>(), 1.7e12);  // ms since the epoch
  const auto start = twist2.Signals(true), stop = twist2.Signals(false);
  ASSERT_EQ(start.size(), 2u);
  EXPECT_EQ(start[0], (std::pair<std::string, std::string>{"motion_start_signal", "1"}));
  EXPECT_EQ(stop[1], (std::pair<std::string, std::string>{"motion_exit_signal", "1"}));
  EXPECT_NE(ErrorOf([&] { StatePublisher("ros", "p", "", rc.joint_names, rc.default_pose); })
                .find("'ros' is not a stack (expected twist or twist2)"),
            std::string::npos);
}

}  // namespace
}  // namespace mimicpool
