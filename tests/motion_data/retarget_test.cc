// BVH reading, the whole-body IK and the retargeter (motion_data/retarget/).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <sstream>

#include "envs/common/files.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_config.h"
#include "motion_data/motion_check.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_kinematics.h"
#include "motion_data/retarget/body_ik.h"
#include "motion_data/retarget/bvh.h"
#include "motion_data/retarget/retargeter.h"
#include "motion_data/retarget/skeleton_map.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using testing::ErrorOf;
using testing::RunCommand;
using testing::TempDir;
using testing::WriteFile;

std::shared_ptr<const Robot> G1() {
  static const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(testing::DefaultRobotConfig()));
  return robot;
}

void ExpectNear3(const double* p, double x, double y, double z, double tol = 1e-9) {
  EXPECT_NEAR(p[0], x, tol);
  EXPECT_NEAR(p[1], y, tol);
  EXPECT_NEAR(p[2], z, tol);
}

// ---- BVH parsing and forward kinematics ----

// Root (6 channels) -> child (3 channels, order given) -> End Site.
std::string TwoJointBvh(const std::string& child_channels, const std::string& frames) {
  return "HIERARCHY\nROOT Root\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
         "Yrotation\n"
         "  JOINT Child\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 " +
         child_channels +
         "\n"
         "    End Site\n    {\n      OFFSET 0 0 5\n    }\n  }\n}\nMOTION\n" +
         frames;
}

TEST(Bvh, ForwardKinematicsMatchesHandComputedPoses) {
  // Root at (1, 2, 3) turned 90 deg about z; the child turned 90 deg about x.
  const BvhClip clip = ParseBvh(
      TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 0.02\n1 2 3 90 0 0 90 0 0\n"), "t.bvh");
  ASSERT_EQ(clip.joints.size(), 3u);
  EXPECT_EQ(clip.joints[2].name, "Child_end");
  EXPECT_TRUE(clip.joints[2].end_site);
  EXPECT_EQ(clip.num_channels, 9);
  EXPECT_DOUBLE_EQ(clip.fps(), 50.0);
  BvhPose pose;
  BvhForward(clip, clip.values.data(), &pose);
  ExpectNear3(&pose.pos[0], 1, 2, 3);
  // Child: root + Rz(90) (0, 10, 0) = (1 - 10, 2, 3).
  ExpectNear3(&pose.pos[3], -9, 2, 3);
  // End: child + Rz(90) Rx(90) (0, 0, 5) = child + Rz(90) (0, -5, 0) = child + (5, 0, 0).
  ExpectNear3(&pose.pos[6], -4, 2, 3);
}

TEST(Bvh, RotationChannelsComposeInTheirListedOrder) {
  // Child rotations z = 90, x = 90 in two orders; End Site offset (0, 0, 5).
  const std::string zx =
      TwoJointBvh("Zrotation Xrotation Yrotation", "Frames: 1\nFrame Time: 0.01\n0 0 0 0 0 0 90 90 0\n");
  const std::string xz =
      TwoJointBvh("Xrotation Zrotation Yrotation", "Frames: 1\nFrame Time: 0.01\n0 0 0 0 0 0 90 90 0\n");
  BvhPose a, b;
  const BvhClip ca = ParseBvh(zx, "zx.bvh"), cb = ParseBvh(xz, "xz.bvh");
  BvhForward(ca, ca.values.data(), &a);
  BvhForward(cb, cb.values.data(), &b);
  // Rz Rx (0,0,5) = Rz (0,-5,0) = (5,0,0);  Rx Rz (0,0,5) = Rx (0,0,5) = (0,-5,0). Child at (0, 10, 0).
  ExpectNear3(&a.pos[6], 5, 10, 0);
  ExpectNear3(&b.pos[6], 0, 5, 0);
}

TEST(Bvh, PositionChannelsReplaceTheOffsetAndManyFramesAreRead) {
  const std::string text =
      "HIERARCHY\nROOT Root\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
      "Yrotation\n"
      " JOINT Six\n {\n  OFFSET 7 7 7\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "  End Site\n  {\n   OFFSET 1 0 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n"
      "0 0 0 0 0 0 0 2 0 0 0 0\n\n1 0 0 0 0 0 0 2 0 0 0 0\r\n2 0 0 0 0 0 0 2 0 0 0 0\n";
  const BvhClip clip = ParseBvh(text, "six.bvh");
  ASSERT_EQ(clip.num_frames, 3);
  ASSERT_EQ(clip.values.size(), 36u);
  BvhPose pose;
  BvhForward(clip, clip.values.data() + 2 * 12, &pose);
  ExpectNear3(&pose.pos[0], 2, 0, 0);
  ExpectNear3(&pose.pos[3], 2, 2, 0);  // the channels' (0, 2, 0), not the OFFSET (7, 7, 7)
  ExpectNear3(&pose.pos[6], 3, 2, 0);
}

TEST(Bvh, BadInputIsACleanErrorNamingFileAndLine) {
  const std::string frames1 = "Frames: 1\nFrame Time: 0.02\n0 0 0 0 0 0 0 0 0\n";
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {"", "empty file"},
      {"HIERARCHY\nMOTION\nFrames: 1\n", "t.bvh:2: expected 'ROOT', got 'MOTION'"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 3\nFrame Time: 0.02\n0 0 0 0 0 0 0 0 0\n"),
       "truncated MOTION block: expected 3 frames (Frames:), got 1"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 0.02\n0 0 0 0 0 0 0 0\n"),
       "t.bvh:19: frame 1 has 8 values, expected 9"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 0\n0 0 0 0 0 0 0 0 0\n"),
       "t.bvh:18: expected a frame time in (0, 10] s"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: -0.1\n0 0 0 0 0 0 0 0 0\n"),
       "expected a frame time in (0, 10] s"},
      // Found by fuzzing (tests/fuzz/regressions/bvh): a frame count beyond an int was cast (undefined).
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 5555555555555555555555\nFrame Time: 0.02\n0\n"),
       "expected a whole frame count in [1, 10000000]"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 1e9\n0 0 0 0 0 0 0 0 0\n"),
       "expected a frame time in (0, 10] s"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 0.02\n0 0 0 0 nan 0 0 0 0\n"),
       "t.bvh:19: frame 1, value 5 is not finite"},
      {TwoJointBvh("Xrotation Wrotation Zrotation", frames1), "t.bvh:9: expected a channel"},
      {[&] {
         std::string t = TwoJointBvh("Xrotation Yrotation Zrotation", frames1);
         return t.insert(t.find("  JOINT Child"), "  JIONT Typo\n");
       }(),
       "t.bvh:6: unknown keyword 'JIONT' in joint 'Root'"},
      {TwoJointBvh("Xrotation Yrotation Zrotation", "Frames: 1\nFrame Time: 0.02\n0 0 0 0 0 0 0 0 x\n"),
       "value 9: expected a number, got 'x'"},
      {TwoJointBvh("Xrotation Yrotation Zrotation",
                   "Frames: 1\nFrame Time: 0.02\n0 0 0 0 0 0 0 0 0\n1 1 1 1 1 1 1 1 1\n"),
       "more frame data than Frames: 1 announces"},
      {"HIERARCHY\nROOT R\n{\n OFFSET 0 0\n", "t.bvh:5: expected OFFSET value 3, got the end of the file"},
  };
  for (const Case& c : cases) {
    const std::string err = ErrorOf([&] { ParseBvh(c.text, "t.bvh"); });
    EXPECT_NE(err.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in: " << err;
    EXPECT_EQ(err.rfind("t.bvh", 0), 0u) << err;
  }
  EXPECT_NE(ErrorOf([] { ReadBvh("/no/such/file.bvh"); }).find("/no/such/file.bvh: cannot open"), std::string::npos);
}

// ---- whole-body IK ----

TEST(BodyIk, ReachesAReachableTargetSetAndRespectsJointLimitsOnAnUnreachableOne) {
  const auto robot = G1();
  const mjModel* m = robot->model();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  // Targets: the key points of a pose within the ranges, with the root moved and turned.
  robot->SetDefaultState(d);
  std::mt19937 rng(3);
  for (int j = 0; j < robot->num_joints(); ++j) {
    const double lo = robot->range_low()[j], hi = robot->range_high()[j];
    d->qpos[robot->qpos_adr()[j]] =
        std::uniform_real_distribution<double>(0.7 * lo + 0.3 * hi, 0.3 * lo + 0.7 * hi)(rng);
  }
  const int root = m->jnt_qposadr[m->body_jntadr[robot->root_body()]];
  d->qpos[root] = 0.3;
  const double yaw = 0.4;
  d->qpos[root + 3] = std::cos(yaw / 2), d->qpos[root + 6] = std::sin(yaw / 2);
  mj_kinematics(m, d);
  std::vector<IkPoint> points;
  std::vector<IkOrientation> orientations;
  for (int b = 1; b < m->nbody; ++b) {  // every body origin, and the pelvis orientation
    IkPoint p;
    p.body = b;
    std::copy(d->xpos + 3 * b, d->xpos + 3 * b + 3, p.target);
    points.push_back(p);
  }
  IkOrientation o;
  o.body = robot->root_body();
  std::copy(d->xquat + 4 * o.body, d->xquat + 4 * o.body + 4, o.target);
  orientations.push_back(o);

  robot->SetDefaultState(d);
  BodyIk ik(*robot);
  IkOptions opt;
  opt.posture_weight = 0;
  opt.iterations = 400;
  opt.tolerance = 1e-9;
  ik.Solve(d, points, orientations, opt);
  double worst = 0;
  for (const IkPoint& p : points)
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(d->xpos[3 * p.body + c] - p.target[c]));
  EXPECT_LT(worst, 1e-3) << "largest body position error (m)";

  // Unreachable: the left palm 2 m in front of the robot. Joints stay within their ranges (and within a
  // narrowed range where one is set), and the palm gets closer than it was.
  robot->SetDefaultState(d);
  mj_kinematics(m, d);
  const PointRef& palm = robot->key_points()[0];
  ASSERT_EQ(palm.name, "left_palm");
  IkPoint far;
  far.body = m->site_bodyid[palm.id];
  far.site = palm.id;
  far.target[0] = 2.0, far.target[1] = 0.2, far.target[2] = 1.0;
  const double before = std::hypot(std::hypot(d->site_xpos[3 * palm.id] - 2.0, d->site_xpos[3 * palm.id + 1] - 0.2),
                                   d->site_xpos[3 * palm.id + 2] - 1.0);
  IkPoint feet_stay;  // keep the pelvis in place so that the arm must stretch
  feet_stay.body = robot->root_body();
  std::copy(d->xpos + 3 * feet_stay.body, d->xpos + 3 * feet_stay.body + 3, feet_stay.target);
  feet_stay.weight = 10;
  BodyIk narrowed(*robot);
  const int elbow = 18;
  ASSERT_EQ(robot->config().joint_names[elbow], "left_elbow_joint");
  narrowed.Restrict(elbow, 0.2, 0.5);
  opt.iterations = 200;
  narrowed.Solve(d, {far, feet_stay}, {}, opt);
  for (int j = 0; j < robot->num_joints(); ++j) {
    const double q = d->qpos[robot->qpos_adr()[j]];
    EXPECT_GE(q, robot->range_low()[j] - 1e-12) << robot->config().joint_names[j];
    EXPECT_LE(q, robot->range_high()[j] + 1e-12) << robot->config().joint_names[j];
  }
  EXPECT_GE(d->qpos[robot->qpos_adr()[elbow]], 0.2 - 1e-12);
  EXPECT_LE(d->qpos[robot->qpos_adr()[elbow]], 0.5 + 1e-12);
  const double after = std::hypot(std::hypot(d->site_xpos[3 * palm.id] - 2.0, d->site_xpos[3 * palm.id + 1] - 0.2),
                                  d->site_xpos[3 * palm.id + 2] - 1.0);
  EXPECT_LT(after, before - 0.1);
  EXPECT_GT(after, 1.0);  // and it is indeed out of reach
}

// ---- retargeting constructed clips (the LAFAN1 skeleton: Y up, centimetres) ----

struct SkJoint {
  std::string name, parent;
  double x, y, z;  // offset (cm), file axes: x left, y up, z forward
};

const std::vector<SkJoint>& Lafan1Skeleton() {
  static const std::vector<SkJoint> joints = {
      {"Hips", "", 0, 0, 0},
      {"LeftUpLeg", "Hips", 9, -5, 0},
      {"LeftLeg", "LeftUpLeg", 0, -42, 0},
      {"LeftFoot", "LeftLeg", 0, -42, 0},
      {"LeftToe", "LeftFoot", 0, -6, 13},
      {"RightUpLeg", "Hips", -9, -5, 0},
      {"RightLeg", "RightUpLeg", 0, -42, 0},
      {"RightFoot", "RightLeg", 0, -42, 0},
      {"RightToe", "RightFoot", 0, -6, 13},
      {"Spine", "Hips", 0, 10, 0},
      {"Spine1", "Spine", 0, 12, 0},
      {"Spine2", "Spine1", 0, 12, 0},
      {"Neck", "Spine2", 0, 14, 0},
      {"Head", "Neck", 0, 10, 0},
      {"LeftShoulder", "Spine2", 3, 10, 0},
      {"LeftArm", "LeftShoulder", 14, 0, 0},
      {"LeftForeArm", "LeftArm", 28, 0, 0},
      {"LeftHand", "LeftForeArm", 25, 0, 0},
      {"RightShoulder", "Spine2", -3, 10, 0},
      {"RightArm", "RightShoulder", -14, 0, 0},
      {"RightForeArm", "RightArm", -28, 0, 0},
      {"RightHand", "RightForeArm", -25, 0, 0},
  };
  return joints;
}

// Per frame: root position (cm) and Z, Y, X rotations (deg) per joint (absent: 0).
struct SkFrame {
  double root[3] = {0, 95, 0};
  std::map<std::string, std::array<double, 3>> zyx;
};

// A BVH of the LAFAN1 skeleton (root: 6 channels, others Zrotation Yrotation Xrotation), depth-first.
// `unit` scales lengths (1 = cm); `z_up` writes the same motion in Z-up axes: a Y-up file's (x, y, z) is
// (y, z, x) there, so its Z/Y/X rotations become rotations about X/Z/Y, with the same values.
std::string Lafan1Bvh(const std::vector<SkFrame>& frames, double frame_time, double unit = 1, bool z_up = false) {
  auto vec = [&](double x, double y, double z) {
    std::ostringstream v;
    if (z_up)
      v << unit * z << " " << unit * x << " " << unit * y;
    else
      v << unit * x << " " << unit * y << " " << unit * z;
    return v.str();
  };
  const std::string rot = z_up ? "Xrotation Zrotation Yrotation" : "Zrotation Yrotation Xrotation";
  const auto& joints = Lafan1Skeleton();
  std::ostringstream out;
  std::vector<std::string> order;
  std::function<void(const SkJoint&, int)> write = [&](const SkJoint& j, int depth) {
    const std::string ind(depth * 2, ' ');
    out << ind << (j.parent.empty() ? "ROOT " : "JOINT ") << j.name << "\n" << ind << "{\n";
    out << ind << "  OFFSET " << vec(j.x, j.y, j.z) << "\n";
    out << ind << "  CHANNELS " << (j.parent.empty() ? "6 Xposition Yposition Zposition " : "3 ") << rot << "\n";
    order.push_back(j.name);
    bool leaf = true;
    for (const SkJoint& c : joints)
      if (c.parent == j.name) write(c, depth + 1), leaf = false;
    if (leaf)
      out << ind << "  End Site\n" << ind << "  {\n" << ind << "    OFFSET " << vec(0, 5, 0) << "\n" << ind << "  }\n";
    out << ind << "}\n";
  };
  out << "HIERARCHY\n";
  write(joints[0], 0);
  out << "MOTION\nFrames: " << frames.size() << "\nFrame Time: " << frame_time << "\n";
  for (const SkFrame& f : frames) {
    out << vec(f.root[0], f.root[1], f.root[2]);
    for (const std::string& name : order) {
      const auto it = f.zyx.find(name);
      const std::array<double, 3> r = it == f.zyx.end() ? std::array<double, 3>{0, 0, 0} : it->second;
      out << " " << r[0] << " " << r[1] << " " << r[2];
    }
    out << "\n";
  }
  return out.str();
}

// Standing with the arms down (T-pose arms turned 80 deg about the forward axis).
SkFrame Standing() {
  SkFrame f;
  f.zyx["LeftArm"] = {-80, 0, 0};
  f.zyx["RightArm"] = {80, 0, 0};
  return f;
}

std::string Lafan1Map() { return ResolveDataPath("configs/retarget/lafan1.toml"); }

TEST(Retarget, StandingLafan1ClipIsCleanAndCloseToTheHuman) {
  std::vector<SkFrame> frames(60, Standing());
  const BvhClip bvh = ParseBvh(Lafan1Bvh(frames, 1.0 / 30), "standing.bvh");
  Retargeter retargeter(G1(), LoadSkeletonMap(Lafan1Map()));
  RetargetReport report;
  const MotionClip clip = retargeter.Retarget(bvh, RetargetOptions{}, &report);
  EXPECT_EQ(clip.num_frames(), 100);  // 59 / 30 s at 50 fps, both ends included
  EXPECT_DOUBLE_EQ(report.unit_m, 0.01) << "detected from the 84 cm legs";
  EXPECT_NEAR(report.height_m, 0.84 / 0.491, 1e-9);
  EXPECT_LT(report.mean_error_m, 0.04);
  EXPECT_EQ(report.stance_frames, 2 * 100);
  const ClipCheck check = CheckClip(*G1(), clip);
  EXPECT_FALSE(check.broken);
  EXPECT_TRUE(check.warnings.empty()) << check.warnings[0];
  EXPECT_NEAR(check.foot_min, 0.0, 2e-3) << "the stance feet stand on the floor";
  EXPECT_GT(clip.root_pos[2], 0.6);
  EXPECT_NE(clip.retarget.find("skeleton=" + Lafan1Map()), std::string::npos);
}

TEST(Retarget, UnitsAndUpAxisGiveTheSameRobotMotion) {
  std::vector<SkFrame> frames;
  for (int f = 0; f < 40; ++f) {  // some motion: an arm raising, the body turning and stepping sideways
    SkFrame s = Standing();
    s.zyx["LeftArm"] = {-80.0 + 2 * f, 0, 0};
    s.zyx["Hips"] = {0, 0.5 * f, 0};
    s.root[0] = 0.3 * f;
    frames.push_back(s);
  }
  Retargeter cm(G1(), LoadSkeletonMap(Lafan1Map()));
  Retargeter zup(G1(), LoadSkeletonMap(Lafan1Map(), {"skeleton.up_axis=\"z\"", "skeleton.unit=\"auto\""}));
  Retargeter inch(G1(), LoadSkeletonMap(Lafan1Map(), {"skeleton.unit=\"inch\""}));
  RetargetReport r_cm, r_m, r_zup, r_inch;
  const MotionClip a = cm.Retarget(ParseBvh(Lafan1Bvh(frames, 1.0 / 30), "cm.bvh"), {}, &r_cm);
  // The map says cm: metres need an override; "auto" detects them.
  Retargeter autodetect(G1(), LoadSkeletonMap(Lafan1Map(), {"skeleton.unit=\"auto\""}));
  const MotionClip b = autodetect.Retarget(ParseBvh(Lafan1Bvh(frames, 1.0 / 30, 0.01), "m.bvh"), {}, &r_m);
  const MotionClip c = zup.Retarget(ParseBvh(Lafan1Bvh(frames, 1.0 / 30, 1, true), "zup.bvh"), {}, &r_zup);
  const MotionClip d = inch.Retarget(ParseBvh(Lafan1Bvh(frames, 1.0 / 30, 1 / 2.54), "inch.bvh"), {}, &r_inch);
  EXPECT_DOUBLE_EQ(r_m.unit_m, 1.0);
  EXPECT_DOUBLE_EQ(r_zup.unit_m, 0.01);
  EXPECT_DOUBLE_EQ(r_inch.unit_m, 0.0254);
  for (const MotionClip* o : {&b, &c, &d}) {
    ASSERT_EQ(o->joint_pos.size(), a.joint_pos.size());
    double worst = 0;
    for (size_t i = 0; i < a.joint_pos.size(); ++i) worst = std::max(worst, std::abs(o->joint_pos[i] - a.joint_pos[i]));
    for (size_t i = 0; i < a.root_pos.size(); ++i) worst = std::max(worst, std::abs(o->root_pos[i] - a.root_pos[i]));
    EXPECT_LT(worst, 1e-6);
  }
}

TEST(Retarget, ContactCleanupRemovesStanceSlidingAndPenetration) {
  // A standing figure that glides forward at 0.15 m/s (feet slide in stance) and bobs 6 cm up and down
  // (its feet go through the floor): the plain IK copies both, the cleanup removes both.
  std::vector<SkFrame> frames;
  for (int f = 0; f < 90; ++f) {
    SkFrame s = Standing();
    s.root[2] = 15.0 * f / 30;                               // cm forward (file z)
    s.root[1] = 95 - 3 + 3 * std::cos(2 * M_PI * f / 45.0);  // cm up, 6 cm down at the bottom
    frames.push_back(s);
  }
  const BvhClip bvh = ParseBvh(Lafan1Bvh(frames, 1.0 / 30), "gliding.bvh");
  Retargeter retargeter(G1(), LoadSkeletonMap(Lafan1Map()));
  RetargetOptions plain;
  plain.contacts = false;
  RetargetReport report;
  const ClipCheck raw = CheckClip(*G1(), retargeter.Retarget(bvh, plain, &report));
  EXPECT_GT(raw.max_slide, 0.05);
  EXPECT_GT(raw.below_floor_frames, 0);
  const ClipCheck clean = CheckClip(*G1(), retargeter.Retarget(bvh, RetargetOptions{}, &report));
  EXPECT_LT(clean.max_slide, 0.02);
  EXPECT_EQ(clean.below_floor_frames, 0);
  EXPECT_TRUE(clean.warnings.empty()) << clean.warnings[0];
  EXPECT_GT(report.stance_frames, 150);
}

TEST(Retarget, SkeletonMapErrorsNameTheFileAndKey) {
  TempDir dir;
  const std::string base = testing::ReadFile(Lafan1Map());
  const std::string bad_key = dir.Path("bad_key.toml");
  WriteFile(bad_key, base + "\n[contact]\nstance_hieght_m = 0.1\n");
  EXPECT_NE(ErrorOf([&] { LoadSkeletonMap(bad_key); }).find("stance_hieght_m"), std::string::npos);
  const std::string bad_axis = dir.Path("bad_axis.toml");
  std::string text = base;
  text.replace(text.find("\"RightUpLeg>LeftUpLeg\""), 22, "\"RightUpLeg\"");
  WriteFile(bad_axis, text);
  EXPECT_NE(ErrorOf([&] { LoadSkeletonMap(bad_axis); }).find("frames.pelvis.y: expected"), std::string::npos);
  // A joint the file does not have: names the BVH, the joint and the map's key.
  std::vector<SkFrame> frames(10, Standing());
  std::string bvh = Lafan1Bvh(frames, 1.0 / 30);
  for (size_t p; (p = bvh.find("LeftToe")) != std::string::npos;) bvh.replace(p, 7, "LeftBigToe");
  Retargeter retargeter(G1(), LoadSkeletonMap(Lafan1Map()));
  const std::string err =
      ErrorOf([&] { retargeter.Retarget(ParseBvh(bvh, "renamed.bvh"), RetargetOptions{}, nullptr); });
  EXPECT_NE(err.find("renamed.bvh: joint 'LeftToe'"), std::string::npos) << err;
  EXPECT_NE(err.find("skeleton.*_foot"), std::string::npos) << err;
}

TEST(Retarget, FolderWithABrokenFileConvertsTheRestAndExitsNonZero) {
  TempDir dir;
  std::filesystem::create_directories(dir.Path("in"));
  std::vector<SkFrame> frames(45, Standing());
  WriteFile(dir.Path("in/a_good.bvh"), Lafan1Bvh(frames, 1.0 / 30));
  std::string broken = Lafan1Bvh(frames, 1.0 / 30);
  broken.resize(broken.size() - 40);  // cut inside the last frame
  WriteFile(dir.Path("in/b_broken.bvh"), broken);
  const std::string out = dir.Path("out.h5");
  std::string log;
  const int status = RunCommand(std::string(MIMICPOOL_BINARY) + " -j 2 motion retarget --skeleton " + Lafan1Map() +
                                    " " + dir.Path("in") + " --out " + out,
                                &log);
  EXPECT_EQ(status, 1) << log;
  EXPECT_NE(log.find("b_broken.bvh:"), std::string::npos) << log;
  EXPECT_NE(log.find("1 of 2 files failed"), std::string::npos) << log;
  const MotionDataset ds = ReadDataset(out);
  ASSERT_EQ(ds.clips.size(), 1u);
  EXPECT_EQ(ds.clips[0].name, "a_good");
  EXPECT_NE(ds.clips[0].retarget.find("scale="), std::string::npos);
  EXPECT_EQ(ds.clips[0].source, dir.Path("in/a_good.bvh"));
  EXPECT_EQ(RunCommand(std::string(MIMICPOOL_BINARY) + " motion check " + out, &log), 0) << log;
}

TEST(Retarget, TestTakesAreMarkedByListOrPatternAndAListTypoIsAnError) {
  TempDir dir;
  std::filesystem::create_directories(dir.Path("in"));
  const std::vector<SkFrame> frames(45, Standing());
  for (const char* name : {"walk_001", "walk_002", "run_001"})
    WriteFile(dir.Path(std::string("in/") + name + ".bvh"), Lafan1Bvh(frames, 1.0 / 30));
  const std::string bin = std::string(MIMICPOOL_BINARY) + " motion retarget --skeleton " + Lafan1Map() + " " +
                          dir.Path("in") + " --out " + dir.Path("out.h5");
  auto splits = [&] {
    std::map<std::string, std::string> s;
    for (const MotionClip& c : ReadDataset(dir.Path("out.h5")).clips) s[c.name] = c.split;
    return s;
  };
  WriteFile(dir.Path("test.txt"), "# held-out takes\n\n  walk_002.bvh  # with its extension\n");
  std::string log;
  ASSERT_EQ(RunCommand(bin + " --test-list " + dir.Path("test.txt"), &log), 0) << log;
  EXPECT_EQ(splits(), (std::map<std::string, std::string>{{"walk_001", "train"}, {"walk_002", "test"}, {"run_001", "train"}}));
  EXPECT_NE(log.find("splits: 1 test, 2 train"), std::string::npos) << log;
  ASSERT_EQ(RunCommand(bin + " --test 'run_*' --split fit", &log), 0) << log;
  EXPECT_EQ(splits(), (std::map<std::string, std::string>{{"walk_001", "fit"}, {"walk_002", "fit"}, {"run_001", "test"}}));
  // A listed name that is no input file would put a test take into training: refused, naming the line.
  WriteFile(dir.Path("typo.txt"), "walk_002\nwalk_02\n");
  std::filesystem::remove(dir.Path("out.h5"));
  EXPECT_EQ(RunCommand(bin + " --test-list " + dir.Path("typo.txt"), &log), 1);
  EXPECT_NE(log.find("typo.txt:2: 'walk_02' names none of the input files"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(bin + " --test 'jump_*'", &log), 1);
  EXPECT_NE(log.find("--test 'jump_*': matches none of the 3 input files"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir.Path("out.h5")));
}

// ---- the reference clips ----

TEST(Retarget, Cmu0101IsCleanWithinTheErrorBound) {
  REQUIRE_REFERENCE(path, "motions/cmu/01_01.bvh");
  Retargeter retargeter(G1(), LoadSkeletonMap(ResolveDataPath("configs/retarget/cmu.toml")));
  RetargetReport report;
  const MotionClip clip = retargeter.Retarget(ReadBvh(path), RetargetOptions{}, &report);
  // Measured 22.7 mm mean, 82 mm max (docs/results.md). Bound: half the G1's 0.23 m hip width would
  // mean a limb in the wrong place; 35 mm mean / 120 mm max leave room for solver changes, not for a
  // wrong mapping or a flipped branch (those were 40-270 mm mean while the method was built).
  EXPECT_LT(report.mean_error_m, 0.035);
  EXPECT_LT(report.max_error_m, 0.12);
  EXPECT_TRUE(report.dropped_first_frame) << "01_01 starts with the rest pose";
  const ClipCheck check = CheckClip(*G1(), clip);
  EXPECT_TRUE(check.warnings.empty()) << check.warnings[0];
}

TEST(Retarget, BandaiClipsAreClean) {
  REQUIRE_REFERENCE(dir, "motions/bandai2");
  Retargeter retargeter(G1(), LoadSkeletonMap(ResolveDataPath("configs/retarget/bandai.toml")));
  int clips = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".bvh") continue;
    ++clips;
    RetargetReport report;
    const MotionClip clip = retargeter.Retarget(ReadBvh(e.path().string()), RetargetOptions{}, &report);
    const ClipCheck check = CheckClip(*G1(), clip);
    EXPECT_TRUE(check.warnings.empty()) << e.path() << ": " << check.warnings[0];
    EXPECT_LT(report.mean_error_m, 0.04) << e.path();
  }
  EXPECT_EQ(clips, 9);
}

// The arm raised sideways passes the G1 shoulder's gimbal point (the upper arm along the pitch axis): without
// the IK's rate task the split between shoulder pitch and yaw jumps there, 76.6 rad/s on this clip and a
// joint-speed warning on 46 of the 420 clips (docs/results.md); with it, none.
TEST(Retarget, ArmsRaisedSidewaysPassTheShoulderGimbalPointSmoothly) {
  REQUIRE_REFERENCE(path, "motions/bandai2_420/dataset-2_wave-both-hands_youthful_002.bvh");
  const std::string map = ResolveDataPath("configs/retarget/bandai.toml");
  const BvhClip bvh = ReadBvh(path);
  Retargeter smooth(G1(), LoadSkeletonMap(map));
  RetargetReport report;
  const ClipCheck with = CheckClip(*G1(), smooth.Retarget(bvh, RetargetOptions{}, &report));
  EXPECT_TRUE(with.warnings.empty()) << with.warnings[0];
  EXPECT_LT(with.max_joint_speed, 25.0) << with.fastest_joint;
  EXPECT_LT(report.mean_error_m, 0.045) << "measured 38.1 mm (36.0 without the rate task)";
  Retargeter jumpy(G1(), LoadSkeletonMap(map, {"ik.rate_weight=0"}));
  const ClipCheck without = CheckClip(*G1(), jumpy.Retarget(bvh, RetargetOptions{}, nullptr));
  EXPECT_GT(without.max_joint_speed, 40.0) << "the clip no longer tests the gimbal point";
  EXPECT_NE(without.fastest_joint.find("shoulder_pitch"), std::string::npos) << without.fastest_joint;
}

}  // namespace
}  // namespace mimicpool
