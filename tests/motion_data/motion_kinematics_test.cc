// Kinematics, resampling, interpolation and sampling of the motion library; G1 CSV import.
#include "motion_data/motion_kinematics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "envs/common/error.h"
#include "envs/mujoco/mj_util.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_checks.h"
#include "motion_data/g1_csv.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_library.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::TempDir;
using ::mimicpool::testing::WriteFile;

std::shared_ptr<const Robot> G1() {
  static auto robot = Robot::Load(LoadRobotConfig(::mimicpool::testing::DefaultRobotConfig()));
  return robot;
}

// A clip that yaws the root through `yaw_total` rad and moves one joint linearly, at `fps`.
MotionClip TestClip(int frames, double fps, double yaw_total = 1.0) {
  MotionClip c;
  c.name = "test";
  c.fps = fps;
  const auto& pose = G1()->config().default_pose;
  for (int f = 0; f < frames; ++f) {
    const double s = f / double(frames - 1);
    c.root_pos.insert(c.root_pos.end(), {0.1 * s, 0.0, 0.78});
    const double yaw = yaw_total * s;
    c.root_quat.insert(c.root_quat.end(), {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)});
    for (size_t j = 0; j < pose.size(); ++j) c.joint_pos.push_back(pose[j] + (j == 18 ? 0.5 * s : 0.0));
  }
  return c;
}

// ---- G1 CSV ----

std::string CsvRow(const std::vector<double>& v) {
  std::ostringstream os;
  os.precision(17);
  for (size_t i = 0; i < v.size(); ++i) os << (i ? "," : "") << v[i];
  return os.str() + "\n";
}

TEST(G1Csv, ReadsRowsAndConvertsTheQuaternionToWFirst) {
  TempDir dir;
  std::vector<double> row(36, 0.0);
  row[0] = 1;
  row[1] = 2;
  row[2] = 0.8;
  // x y z w in the file
  row[3] = 0.1;
  row[4] = 0.2;
  row[5] = 0.3;
  row[6] = 0.9;
  for (int j = 0; j < 29; ++j) row[7 + j] = 0.01 * j;
  WriteFile(dir.Path("a.csv"), CsvRow(row) + CsvRow(row));
  const MotionClip c = ReadG1Csv(dir.Path("a.csv"), 30, 29);
  ASSERT_EQ(c.num_frames(), 2);
  EXPECT_EQ(c.name, "a");
  EXPECT_DOUBLE_EQ(c.fps, 30);
  EXPECT_DOUBLE_EQ(c.root_quat[0], 0.9);  // w first
  EXPECT_DOUBLE_EQ(c.root_quat[1], 0.1);
  EXPECT_DOUBLE_EQ(c.root_quat[3], 0.3);
  EXPECT_DOUBLE_EQ(c.joint_pos[28], 0.28);
  EXPECT_DOUBLE_EQ(c.root_pos[1], 2);
}

TEST(G1Csv, BadFilesGiveErrorsNamingFileAndLine) {
  TempDir dir;
  const std::vector<double> good(36, 0.5);
  WriteFile(dir.Path("cols.csv"), CsvRow(good) + CsvRow(std::vector<double>(35, 0.5)));
  EXPECT_NE(ErrorOf([&] { ReadG1Csv(dir.Path("cols.csv"), 30, 29); }).find("cols.csv:2: expected 36 comma-separated numbers"),
            std::string::npos);
  std::string text_row = CsvRow(good);
  text_row.replace(text_row.find("0.5"), 3, "abc");
  WriteFile(dir.Path("text.csv"), CsvRow(good) + text_row);
  EXPECT_NE(ErrorOf([&] { ReadG1Csv(dir.Path("text.csv"), 30, 29); }).find("text.csv:2: column 1: expected a number, got 'abc'"),
            std::string::npos);
  // Found by fuzzing (tests/fuzz/regressions/g1_csv): a value beyond a double read as inf and was kept.
  for (const char* bad : {"1e400", "nan", "-inf"}) {
    std::string row = CsvRow(good);
    row.replace(row.find("0.5"), 3, bad);
    WriteFile(dir.Path("inf.csv"), CsvRow(good) + row);
    EXPECT_NE(ErrorOf([&] { ReadG1Csv(dir.Path("inf.csv"), 30, 29); }).find("inf.csv:2: column 1: not a finite number"),
              std::string::npos)
        << bad;
  }
  WriteFile(dir.Path("empty.csv"), "");
  EXPECT_NE(ErrorOf([&] { ReadG1Csv(dir.Path("empty.csv"), 30, 29); }).find("empty.csv: empty file"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadG1Csv(dir.Path("missing.csv"), 30, 29); }).find("missing.csv: cannot open"), std::string::npos);
}

TEST(G1Csv, CsvToHdf5RoundTripKeepsTheValues) {
  REQUIRE_REFERENCE(csv, "motions/g1moves/csv/M_ShortMove14.csv");
  const MotionClip c = ReadG1Csv(csv, 60, 29);
  TempDir dir;
  MotionDataset ds;
  ds.robot = "g1";
  ds.joint_names = G1()->config().joint_names;
  ds.clips.push_back(c);
  WriteDataset(dir.Path("d.h5"), ds);
  const MotionDataset back = ReadDataset(dir.Path("d.h5"));
  ASSERT_EQ(back.clips.size(), 1u);
  EXPECT_EQ(back.clips[0].root_pos, c.root_pos);
  EXPECT_EQ(back.clips[0].root_quat, c.root_quat);
  EXPECT_EQ(back.clips[0].joint_pos, c.joint_pos);
  // And the values are the file's: parse the first row by hand.
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  std::vector<double> v;
  std::stringstream ss(line);
  for (std::string tok; std::getline(ss, tok, ',');) v.push_back(std::stod(tok));
  ASSERT_EQ(v.size(), 36u);
  EXPECT_DOUBLE_EQ(back.clips[0].root_quat[0], v[6]);  // w
  EXPECT_DOUBLE_EQ(back.clips[0].root_quat[1], v[3]);  // x
  EXPECT_DOUBLE_EQ(back.clips[0].joint_pos[5], v[12]);
}

TEST(G1Csv, ImportCommandReadsAFolderAndInfoAndCheckReadTheDataset) {
  REQUIRE_REFERENCE(dir, "motions/g1moves/csv");
  TempDir tmp;
  const std::string bin = MIMICPOOL_BINARY, out = tmp.Path("g1moves.h5");
  std::string log;
  ASSERT_EQ(::mimicpool::testing::RunCommand(bin + " motion import --format g1csv --fps 60 " + dir + " --out " + out, &log), 0) << log;
  EXPECT_NE(log.find("12 clips"), std::string::npos) << log;
  ASSERT_EQ(::mimicpool::testing::RunCommand(bin + " motion info " + out, &log), 0) << log;
  EXPECT_NE(log.find("B_SpinKarate"), std::string::npos) << log;
  // Real clips may warn (fast spins) but none is broken: exit 0.
  EXPECT_EQ(::mimicpool::testing::RunCommand(bin + " motion check " + out, &log), 0) << log;
  // A text file where a dataset is expected: a clear error, exit 1, no output written.
  WriteFile(tmp.Path("bad.csv"), "1,2,3\n");
  EXPECT_EQ(::mimicpool::testing::RunCommand(bin + " motion import --format g1csv --fps 30 " + tmp.Path("bad.csv") + " --out " + tmp.Path("bad.h5"), &log), 1);
  EXPECT_NE(log.find("bad.csv:1: expected 36 comma-separated numbers"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(tmp.Path("bad.h5")));
}

// ---- kinematics against the dataset authors' body positions ----

std::vector<std::vector<double>> ReadBodyPos(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> r;
    std::stringstream ss(line);
    for (std::string tok; std::getline(ss, tok, ',');) r.push_back(std::stod(tok));
    rows.push_back(r);
  }
  return rows;
}

TEST(MotionKinematics, BodyPositionsAgreeWithTheAuthorsWithin1cm) {
  REQUIRE_REFERENCE(dir, "motions/g1moves");
  for (const char* name : {"B_HandsUp", "M_ShortMove12", "M_ShortMove14"}) {
    const MotionClip c = ReadG1Csv(dir + "/csv/" + name + ".csv", 60, 29);
    const auto rows = ReadBodyPos(dir + "/body_pos/" + name + ".csv");
    const std::vector<double> ours = BodyPositions(*G1(), c);
    ASSERT_GE(c.num_frames(), static_cast<int>(rows.size()));
    double worst = 0;
    for (size_t f = 0; f < rows.size(); ++f) {
      ASSERT_EQ(rows[f].size(), 90u);
      for (int k = 0; k < 90; ++k) worst = std::max(worst, std::abs(rows[f][k] - ours[90 * f + k]));
    }
    EXPECT_LT(worst, 0.01) << name << ": largest coordinate difference " << worst << " m";
  }
}

TEST(MotionKinematics, ResamplingKeepsDurationAndEndpoints) {
  const MotionClip c = TestClip(61, 60.0);  // 1 s at 60 fps
  const MotionClip r = ResampleClip(c, 50.0);
  EXPECT_EQ(r.num_frames(), 51);
  EXPECT_NEAR(r.duration(), 1.0, 1e-12);
  EXPECT_NEAR(r.root_pos[0], 0.0, 1e-12);
  EXPECT_NEAR(r.root_pos[3 * 50], 0.1, 1e-12);
  // A length that is not a multiple of 1/50 s keeps its final frame, held to the next frame time.
  const MotionClip c2 = TestClip(71, 60.0);  // 7/6 s
  const MotionClip r2 = ResampleClip(c2, 50.0);
  EXPECT_EQ(r2.num_frames(), 60);  // ceil(58.33) + 1
  EXPECT_NEAR(r2.duration(), 1.18, 1e-12);
  EXPECT_NEAR(r2.root_pos[3 * 59], 0.1, 1e-12);
  EXPECT_NEAR(r2.root_pos[3 * 58], 0.1 * (58 / 50.0) / (70 / 60.0), 1e-12);
}

TEST(MotionKinematics, VelocitiesMatchTheMotion) {
  const MotionClip c = TestClip(101, 50.0, 1.0);  // 2 s: 0.05 m/s forward, yaw rate 0.5 rad/s, elbow 0.25 rad/s
  const ClipKinematics k = DeriveKinematics(*G1(), c, KinematicsOptions{});
  std::vector<double> qd(29);
  for (int f = 0; f < k.num_frames; ++f) {
    EXPECT_NEAR(k.root_lin_vel_w[3 * f], 0.05, 1e-5);
    EXPECT_NEAR(k.root_ang_vel_w[3 * f + 2], 0.5, 1e-4);
    // Derived from the stored angles when asked: their int16 steps (0.5 rad / 65534 here) differentiated over
    // 40 ms give up to 2e-4 rad/s.
    k.JointVelocity(f, qd.data());
    EXPECT_NEAR(qd[18], 0.25, 3e-4);
  }
  // In the root frame the forward velocity turns with the yaw.
  const int f = 60;
  const double yaw = 1.0 * f / 100.0;
  const double q[4] = {k.root_quat[4 * f], k.root_quat[4 * f + 1], k.root_quat[4 * f + 2], k.root_quat[4 * f + 3]};
  const double v[3] = {k.root_lin_vel_w[3 * f], k.root_lin_vel_w[3 * f + 1], k.root_lin_vel_w[3 * f + 2]};
  double vb[3];
  quat::RotateInverse(q, v, vb);
  EXPECT_NEAR(vb[0], 0.05 * std::cos(yaw), 1e-4);
  EXPECT_NEAR(vb[1], -0.05 * std::sin(yaw), 1e-4);
}

// ---- the library: interpolation and sampling ----

MotionDataset OneClipDataset(const MotionClip& c) {
  MotionDataset ds;
  ds.robot = "g1";
  ds.joint_names = G1()->config().joint_names;
  ds.clips.push_back(c);
  return ds;
}

TEST(MotionKinematics, FootSolesAreTheFeetsLowestPointsAndFollowTheRoot) {
  const MotionClip c = TestClip(26, 50.0);
  MotionClip lifted = c;
  for (int f = 0; f < c.num_frames(); ++f) lifted.root_pos[3 * f + 2] += 0.1;
  const ClipKinematics k = DeriveKinematics(*G1(), c, KinematicsOptions{});
  const ClipKinematics up = DeriveKinematics(*G1(), lifted, KinematicsOptions{});
  const int nf = static_cast<int>(G1()->feet().size());
  ASSERT_EQ(nf, 2);
  ASSERT_EQ(k.foot_lowest_z.values.size(), static_cast<size_t>(nf * k.num_frames));
  DataPtr d = MakeData(G1()->model());
  for (int f : {0, 12, 25}) {
    SetClipPose(*G1(), c, f, d.get());
    mj_kinematics(G1()->model(), d.get());
    for (int foot = 0; foot < nf; ++foot) {
      // int16 over the clip's range of sole heights (QuantizedSeries): within a few micrometres.
      EXPECT_NEAR(k.foot_lowest_z.at(f, foot), G1()->FootLowestZ(d.get(), foot), 5e-6);
      EXPECT_NEAR(up.foot_lowest_z.at(f, foot) - k.foot_lowest_z.at(f, foot), 0.1, 5e-6);
    }
  }
  // The library answers it with the key points, interpolated between frames.
  MotionLibrary lib(G1(), {OneClipDataset(lifted)}, MotionLibraryOptions{});
  MotionFrame q = lib.MakeFrame();
  lib.Query(0, 0.25, &q, kPoints);
  EXPECT_NEAR(q.foot_lowest_z[1], 0.5 * (up.foot_lowest_z.at(12, 1) + up.foot_lowest_z.at(13, 1)), 1e-9);
}

TEST(MotionLibrary, QueriesAreExactAtFrameTimesAndContinuousBetween) {
  const MotionClip clip = TestClip(51, 50.0);
  MotionLibrary lib(G1(), {OneClipDataset(clip)}, MotionLibraryOptions{});
  const ClipKinematics& k = lib.kinematics(0);
  const std::vector<double> bodies = BodyPositions(*G1(), clip);  // at the clip's own 50 fps frames
  MotionFrame f = lib.MakeFrame();
  for (int i : {0, 7, 50}) {
    lib.Query(0, i / 50.0, &f);
    EXPECT_NEAR(f.root_pos[0], k.root_pos[3 * i], 1e-7);
    EXPECT_NEAR(f.joint_pos[18], clip.joint_pos[29 * i + 18], 1e-5);  // int16 over the clip's range
    EXPECT_NEAR(f.body_pos_w[3 * 5 + 2], bodies[3 * (30 * i + 5) + 2], 1e-5);
    for (int q = 0; q < 4; ++q) EXPECT_NEAR(f.root_quat[q], k.root_quat[4 * i + q], 1e-6);
  }
  // Continuity: a fine sweep never jumps.
  MotionFrame prev = lib.MakeFrame();
  lib.Query(0, 0.0, &prev);
  for (double t = 0.001; t <= 1.0; t += 0.001) {
    lib.Query(0, t, &f);
    EXPECT_LT(std::abs(f.root_pos[0] - prev.root_pos[0]), 1e-3);
    EXPECT_LT(quat::AngleBetween(f.root_quat, prev.root_quat), 2e-3);
    prev = f;
  }
  // Times outside the clip clamp to its ends.
  lib.Query(0, 5.0, &f);
  EXPECT_NEAR(f.root_pos[0], k.root_pos[3 * 50], 1e-7);
}

TEST(MotionLibrary, SlerpTakesTheShortWay) {
  const double a[4] = {std::cos(0.1), 0, 0, std::sin(0.1)};  // yaw +0.2
  const double b[4] = {-std::cos(-0.1), 0, 0, -std::sin(-0.1)};  // yaw -0.2, written as -q
  double mid[4];
  quat::Slerp(a, b, 0.5, mid);
  EXPECT_NEAR(std::abs(mid[0]), 1.0, 1e-9) << "halfway between +0.2 and -0.2 rad of yaw is 0, not pi";
  EXPECT_NEAR(quat::AngleBetween(a, mid), 0.2, 1e-9);
}

TEST(MotionLibrary, SamplingFollowsWeightTimesDifficultyAndIsDeterministic) {
  MotionClip a = TestClip(51, 50.0), b = TestClip(51, 50.0);
  a.name = "a";
  b.name = "b";
  b.weight = 3.0;
  MotionDataset ds = OneClipDataset(a);
  ds.clips.push_back(b);
  MotionLibrary lib(G1(), {ds}, MotionLibraryOptions{});
  EXPECT_NEAR(lib.SamplingProbability(1), 0.75, 1e-12);
  std::mt19937_64 r1(7), r2(7);
  int count_b = 0;
  for (int i = 0; i < 20000; ++i) {
    const int c = lib.SampleClip(r1);
    EXPECT_EQ(c, lib.SampleClip(r2));
    count_b += c == 1;
  }
  EXPECT_NEAR(count_b / 20000.0, 0.75, 0.02);
  // TWIST's difficulty: x1.01 after a failure (<= 50% done), x0.99 after a success (>= 95%), in [1, 9].
  EXPECT_DOUBLE_EQ(lib.difficulty()[0], 9.0);
  lib.ReportEpisode(0, 0.3);
  EXPECT_DOUBLE_EQ(lib.difficulty()[0], 9.0);  // clamped at the top
  lib.ReportEpisode(0, 1.0);
  EXPECT_DOUBLE_EQ(lib.difficulty()[0], 9.0 * 0.99);
  lib.ReportEpisode(0, 0.7);  // neither: unchanged
  EXPECT_DOUBLE_EQ(lib.difficulty()[0], 9.0 * 0.99);
  lib.ReportEpisode(0, 0.5);
  EXPECT_DOUBLE_EQ(lib.difficulty()[0], 9.0 * 0.99 * 1.01);
  for (int i = 0; i < 1000; ++i) lib.ReportEpisode(1, 1.0);
  EXPECT_DOUBLE_EQ(lib.difficulty()[1], 1.0);
  EXPECT_NEAR(lib.SamplingProbability(1), 3.0 / (3.0 + 9.0 * 0.99 * 1.01), 1e-12);
}

TEST(MotionLibrary, RejectsADatasetForAnotherRobot) {
  MotionDataset ds = OneClipDataset(TestClip(51, 50.0));
  ds.robot = "h1";
  EXPECT_NE(ErrorOf([&] { MotionLibrary(G1(), {ds}, MotionLibraryOptions{}, {"h1.h5"}); })
                .find("h1.h5: the dataset is for robot 'h1', not 'g1'"),
            std::string::npos);
  ds.robot = "g1";
  std::swap(ds.joint_names[0], ds.joint_names[1]);
  EXPECT_NE(ErrorOf([&] { MotionLibrary(G1(), {ds}, MotionLibraryOptions{}, {"x.h5"}); }).find("joint order differs"),
            std::string::npos);
}

TEST(MotionLibrary, SplitFilterSelectsClips) {
  MotionClip a = TestClip(51, 50.0), b = TestClip(51, 50.0);
  a.name = "a";
  b.name = "b";
  b.split = "test";
  MotionDataset ds = OneClipDataset(a);
  ds.clips.push_back(b);
  MotionLibraryOptions o;
  o.splits = {"test"};
  MotionLibrary lib(G1(), {ds}, o);
  ASSERT_EQ(lib.num_clips(), 1);
  EXPECT_EQ(lib.info(0).name, "b");
}

}  // namespace
}  // namespace mimicpool
