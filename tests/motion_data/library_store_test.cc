// The motion library's storage: clip records, the streaming dataset read, the shared library file of a machine,
// and the flattened forward kinematics of the reference bodies.
#include "motion_data/library_store.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "envs/common/error.h"
#include "envs/mujoco/mj_util.h"
#include "motion_data/body_chain.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_library.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::TempDir;

std::shared_ptr<const Robot> G1() {
  static auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  return robot;
}

// A clip whose joints swing (amplitude `amp` rad) and whose root walks and turns, at 30 fps.
MotionClip SwingClip(const std::string& name, int frames, double amp, const std::string& split = "train") {
  MotionClip c;
  c.name = name;
  c.split = split;
  c.fps = 30;
  c.tags = {"swing", name};
  const auto& pose = G1()->config().default_pose;
  for (int f = 0; f < frames; ++f) {
    const double t = f / 30.0;
    c.root_pos.insert(c.root_pos.end(), {0.3 * t, 0.05 * std::sin(t), 0.78 + 0.01 * std::sin(3 * t)});
    c.root_quat.insert(c.root_quat.end(), {std::cos(0.2 * t), 0.0, 0.0, std::sin(0.2 * t)});
    for (size_t j = 0; j < pose.size(); ++j) c.joint_pos.push_back(pose[j] + amp * std::sin(2 * t + 0.3 * j));
  }
  return c;
}

std::string WriteSwingDataset(const std::string& dir, int clips) {
  MotionDataset ds;
  ds.robot = G1()->config().name;
  ds.joint_names = G1()->config().joint_names;
  for (int c = 0; c < clips; ++c)
    ds.clips.push_back(SwingClip("clip_" + std::to_string(c), 40 + 7 * c, 0.1 + 0.05 * c, c % 3 ? "train" : "test"));
  const std::string path = dir + "/swing.h5";
  WriteDataset(path, ds);
  return path;
}

size_t LibraryFiles(const std::string& dir) {
  size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    n += e.path().extension() == ".bin" && e.path().filename().string().rfind("mimicpool-library-", 0) == 0;
  return n;
}

// Every field of every clip at a few times, exactly.
void ExpectSameQueries(const MotionLibrary& a, const MotionLibrary& b) {
  ASSERT_EQ(a.num_clips(), b.num_clips());
  MotionFrame fa = a.MakeFrame(), fb = b.MakeFrame();
  for (int c = 0; c < a.num_clips(); ++c) {
    EXPECT_EQ(a.info(c).name, b.info(c).name);
    EXPECT_EQ(a.info(c).tags, b.info(c).tags);
    EXPECT_EQ(a.info(c).num_frames, b.info(c).num_frames);
    for (double t : {0.0, 0.013, 0.5, 1.0, 9.0}) {
      a.Query(c, t, &fa);
      b.Query(c, t, &fb);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(fa.root_pos[k], fb.root_pos[k]);
      EXPECT_EQ(fa.joint_pos, fb.joint_pos);
      EXPECT_EQ(fa.joint_vel, fb.joint_vel);
      EXPECT_EQ(fa.body_pos_w, fb.body_pos_w);
      EXPECT_EQ(fa.point_pos_w, fb.point_pos_w);
      EXPECT_EQ(fa.foot_lowest_z, fb.foot_lowest_z);
    }
  }
}

TEST(MotionDataset, ReadingClipByClipGivesTheWholeDataset) {
  TempDir dir;
  const std::string path = WriteSwingDataset(dir.path().string(), 4);
  const MotionDataset whole = ReadDataset(path);
  size_t announced = 0;
  std::vector<MotionClip> clips;
  ReadDatasetClips(
      path,
      [&](const MotionDataset& header, size_t n) {
        EXPECT_EQ(header.joint_names, whole.joint_names);
        EXPECT_TRUE(header.clips.empty());
        announced = n;
      },
      [&](MotionClip&& c) { clips.push_back(std::move(c)); });
  EXPECT_EQ(announced, 4u);
  ASSERT_EQ(clips.size(), whole.clips.size());
  for (size_t c = 0; c < clips.size(); ++c) {
    EXPECT_EQ(clips[c].name, whole.clips[c].name);
    EXPECT_EQ(clips[c].joint_pos, whole.clips[c].joint_pos);
  }
}

TEST(LibraryStore, TheSharedFileAnswersExactlyAsADerivedLibraryAndIsMappedByTheNextProcess) {
  TempDir dir;
  const std::string data = WriteSwingDataset(dir.path().string(), 5);
  const std::string shm = dir.path().string() + "/shm";
  std::filesystem::create_directories(shm);
  MotionLibraryOptions own;
  own.kinematics.fps = 50;
  own.kinematics.velocity_smoothing = 3;
  own.splits = {"train"};
  MotionLibraryOptions shared = own;
  shared.share_dir = shm;
  auto derived = MotionLibrary::Load(G1(), {data}, own);
  EXPECT_EQ(derived->num_clips(), 3);  // clips 1, 2, 4: the train split
  {
    auto first = MotionLibrary::Load(G1(), {data}, shared);
    EXPECT_TRUE(first->derived_here());
    EXPECT_EQ(LibraryFiles(shm), 1u);
    auto second = MotionLibrary::Load(G1(), {data}, shared);  // as another rank of the machine
    EXPECT_FALSE(second->derived_here()) << "the second load should map the first one's file";
    EXPECT_EQ(LibraryFiles(shm), 1u);
    ExpectSameQueries(*derived, *first);
    ExpectSameQueries(*derived, *second);
    first.reset();
    EXPECT_EQ(LibraryFiles(shm), 1u) << "still mapped by the second";
    ExpectSameQueries(*derived, *second);
  }
  EXPECT_EQ(LibraryFiles(shm), 0u) << "the last holder removes the file";
  EXPECT_TRUE(std::filesystem::is_empty(shm)) << "and no lock file is left behind";

  // Another split is another library: its own file.
  MotionLibraryOptions test = shared;
  test.splits = {"test"};
  auto a = MotionLibrary::Load(G1(), {data}, shared);
  auto b = MotionLibrary::Load(G1(), {data}, test);
  EXPECT_TRUE(b->derived_here());
  EXPECT_EQ(b->num_clips(), 2);
  EXPECT_EQ(LibraryFiles(shm), 2u);
}

TEST(LibraryStore, FilesNoProcessHoldsAreSweptAndADamagedFileIsDerivedAgain) {
  TempDir dir;
  const std::string data = WriteSwingDataset(dir.path().string(), 3);
  const std::string shm = dir.path().string() + "/shm";
  std::filesystem::create_directories(shm);
  std::ofstream(shm + "/mimicpool-library-00000000deadbeef.bin") << "left by a killed run";
  std::ofstream(shm + "/unrelated.bin") << "not ours";
  MotionLibraryOptions o;
  o.share_dir = shm;
  auto lib = MotionLibrary::Load(G1(), {data}, o);
  EXPECT_FALSE(std::filesystem::exists(shm + "/mimicpool-library-00000000deadbeef.bin"));
  EXPECT_TRUE(std::filesystem::exists(shm + "/unrelated.bin"));
  ASSERT_EQ(LibraryFiles(shm), 1u);
  std::string name;
  for (const auto& e : std::filesystem::directory_iterator(shm))
    if (e.path().extension() == ".bin" && e.path().filename().string().rfind("mimicpool-library-", 0) == 0)
      name = e.path().string();
  const auto size = std::filesystem::file_size(name);
  lib.reset();
  ASSERT_FALSE(std::filesystem::exists(name));
  // A file cut short under the right name (a full disk): reported and derived again.
  {
    auto keep = MotionLibrary::Load(G1(), {data}, o);
    std::filesystem::copy_file(name, name + ".copy");
  }
  std::filesystem::rename(name + ".copy", name);
  std::filesystem::resize_file(name, size / 2);
  auto again = MotionLibrary::Load(G1(), {data}, o);
  EXPECT_TRUE(again->derived_here());
  EXPECT_EQ(again->num_clips(), 3);
}

TEST(LibraryStore, ADatasetRewrittenIsDerivedAgainAndABadFolderIsNamed) {
  TempDir dir;
  const std::string data = WriteSwingDataset(dir.path().string(), 2);
  const std::string shm = dir.path().string() + "/shm";
  std::filesystem::create_directories(shm);
  MotionLibraryOptions o;
  o.share_dir = shm;
  auto a = MotionLibrary::Load(G1(), {data}, o);
  WriteSwingDataset(dir.path().string(), 3);  // same file name, new contents
  auto b = MotionLibrary::Load(G1(), {data}, o);
  EXPECT_TRUE(b->derived_here());
  EXPECT_EQ(b->num_clips(), 3);
  o.share_dir = dir.path().string() + "/no/such/folder";
  const std::string e = ErrorOf([&] { MotionLibrary::Load(G1(), {data}, o); });
  EXPECT_NE(e.find("motion.share_dir '" + o.share_dir + "': cannot create files there"), std::string::npos) << e;
  EXPECT_EQ(ResolveShareDir("/x"), "/x");
  EXPECT_EQ(ResolveShareDir(""), "");
}

TEST(ClipRecord, ATruncatedRecordIsAnErrorNotARead) {
  const ClipKinematics k = DeriveKinematics(*G1(), SwingClip("a", 30, 0.2), KinematicsOptions{});
  ByteWriter w;
  WriteClipRecord(*G1(), SwingClip("a", 30, 0.2), KinematicsOptions{}, &w);
  for (size_t cut : {size_t{0}, size_t{8}, w.bytes().size() / 2, w.bytes().size() - 8}) {
    ByteReader in(w.bytes().data(), cut, "clip.bin");
    EXPECT_NE(ErrorOf([&] { ClipKinematics::Read(&in, nullptr); }).find("clip.bin: truncated or damaged at"),
              std::string::npos);
  }
  ByteReader in(w.bytes().data(), w.bytes().size(), "clip.bin");
  const ClipKinematics r = ClipKinematics::Read(&in, nullptr);
  EXPECT_EQ(in.left(), 0u);
  EXPECT_EQ(r.num_frames, k.num_frames);
  EXPECT_EQ(r.bytes(), k.bytes());
}

TEST(ClipKinematics, TheTelescopedJointVelocityEqualsTheWindowedDifferences) {
  for (int window : {1, 3, 5}) {
    KinematicsOptions o;
    o.velocity_smoothing = window;
    const ClipKinematics k = DeriveKinematics(*G1(), SwingClip("a", 60, 0.4), o);
    std::vector<double> fast(k.num_joints), slow(k.num_joints);
    for (int f = 0; f < k.num_frames; ++f) {
      k.JointVelocity(f, fast.data());
      const auto q = [&k](int row, int col) { return k.joint_pos.at(row, col); };
      SmoothedVelocity(q, k.num_frames, k.num_joints, k.fps, window, f, slow.data());
      for (int j = 0; j < k.num_joints; ++j) EXPECT_NEAR(fast[j], slow[j], 1e-9) << "window " << window << " frame " << f;
    }
  }
}

// The flattened chain against mj_kinematics, on the G1, on a G1 whose hinges turn about offset anchors, and on
// one with a ball joint (the generic path).
void ExpectChainMatchesMuJoCo(const Robot& robot) {
  const mjModel* m = robot.model();
  BodyChain chain(robot);
  DataPtr d = MakeData(m);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<double> joints(robot.num_joints()), xpos, xquat;
  for (int trial = 0; trial < 20; ++trial) {
    double root_pos[3] = {u(rng), u(rng), 1 + 0.1 * u(rng)};
    double root_quat[4] = {u(rng), u(rng), u(rng), u(rng)};  // not normalised: the chain normalises
    for (double& q : joints) q = u(rng);
    mju_copy(d->qpos, m->qpos0, m->nq);
    const int rq = m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
    for (int k = 0; k < 3; ++k) d->qpos[rq + k] = root_pos[k];
    for (int k = 0; k < 4; ++k) d->qpos[rq + 3 + k] = root_quat[k];
    for (int j = 0; j < robot.num_joints(); ++j) d->qpos[robot.qpos_adr()[j]] = joints[j];
    mj_kinematics(m, d.get());
    chain.Positions(root_pos, root_quat, joints.data(), &xpos, &xquat);
    for (int b = 0; b < m->nbody; ++b)
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(xpos[3 * b + k], d->xpos[3 * b + k], 1e-6) << "body " << b;
  }
}

TEST(BodyChain, EqualsMujocoKinematics) {
  ExpectChainMatchesMuJoCo(*G1());
  TempDir dir;
  const RobotConfig base = LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig());
  std::ifstream in(base.mjcf_path);
  std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Hinges about offset anchors (the flattened path's anchor terms).
  std::string anchored = xml;
  for (const std::string joint : {"left_knee_joint", "right_elbow_joint", "waist_yaw_joint"}) {
    const size_t at = anchored.find("name=\"" + joint + "\"");
    ASSERT_NE(at, std::string::npos) << joint;
    anchored.insert(at, "pos=\"0.01 -0.02 0.03\" ");
  }
  const std::string path = dir.path().string() + "/g1_anchored.xml";
  std::ofstream(path) << anchored;
  RobotConfig c = base;
  c.mjcf_path = path;
  ExpectChainMatchesMuJoCo(*Robot::Load(c));
  // A ball joint beside a hinge (not one of the robot's joints, at its rest pose): the generic path.
  std::string ball = anchored;
  const std::string hinge = "<joint name=\"left_wrist_yaw_joint\"";
  ASSERT_NE(ball.find(hinge), std::string::npos);
  ball.insert(ball.find("/>", ball.find(hinge)) + 2, "<joint name=\"extra_ball\" type=\"ball\"/>");
  std::ofstream(dir.path().string() + "/g1_ball.xml") << ball;
  c.mjcf_path = dir.path().string() + "/g1_ball.xml";
  ExpectChainMatchesMuJoCo(*Robot::Load(c));
}

}  // namespace
}  // namespace mimicpool
