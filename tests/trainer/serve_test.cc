// `mimicpool serve` and `stream` through the binary, against a real redis-server on loopback started by the
// fixture: the file mode scores a clip as eval does, a stream in TWIST's format is tracked, and bad values
// or a stopped stream give warnings and the default pose, never a crash. Also sim2sim's robot check.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "envs/common/files.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::RunCommand;

std::string Bin() { return MIMICPOOL_BINARY; }

class Serve : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("serve");
    dataset_ = root_ + "/motions.h5";
    std::string out;
    const std::string data = "'motion.datasets=[\"" + dataset_ + "\"]' ppo.num_envs=8 ppo.steps_per_env=8";
    ASSERT_EQ(RunCommand(Bin() + " motion synth --clips-per-kind 1 --out " + dataset_, &out), 0) << out;
    ASSERT_EQ(RunCommand(Bin() + " train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                             " --runs-root " + root_ + " --run teacher run.iterations=1 " + data,
                         &out),
              0)
        << out;
    ASSERT_EQ(RunCommand(Bin() + " distill --teacher " + root_ + "/teacher --config " +
                             ResolveDataPath("tests/testdata/student_smoke.toml") + " --method rlkl --runs-root " +
                             root_ + " --run student run.iterations=1 " + data,
                         &out),
              0)
        << out;
    ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/student", &out), 0) << out;
    ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/teacher", &out), 0) << out;
    // The first clip (eval.csv lists clips in library order) and its duration.
    ASSERT_EQ(RunCommand(Bin() + " eval --policy " + Student() + " --motions " + dataset_ + " --out " + root_ + "/eval",
                         &out),
              0)
        << out;
    std::istringstream csv(ReadText(root_ + "/eval/eval.csv"));
    std::string header, row;
    std::getline(csv, header);
    std::getline(csv, row);
    eval_row_ = row;
    clip_ = row.substr(0, row.find(','));
    // The clip played by serve from the file (what the stream test compares with, too).
    ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --motions " + dataset_ + " --clip " + clip_ +
                             " --no-realtime --summary " + root_ + "/file.json --trace " + root_ + "/file.csv",
                         &out),
              0)
        << out;
    // A Redis server of our own on loopback.
    port_ = 20000 + getpid() % 20000;
    ASSERT_EQ(RunCommand("redis-server --port " + std::to_string(port_) +
                             " --bind 127.0.0.1 --save '' --appendonly no --daemonize yes --dir " + root_ +
                             " --pidfile " + root_ + "/redis.pid --logfile " + root_ + "/redis.log",
                         &out),
              0)
        << "redis-server (scripts/install_deps.sh installs it): " << out;
    for (int i = 0; i < 100 && RunCommand(Cli() + " ping", &out) != 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_NE(out.find("PONG"), std::string::npos) << out;
  }
  static void TearDownTestSuite() {
    std::string out;
    RunCommand(Cli() + " shutdown nosave", &out);
    fs::remove_all(root_);
  }
  static std::string Student() { return root_ + "/student/policy.pt"; }
  static std::string Cli() { return "redis-cli -p " + std::to_string(port_); }
  static std::string Redis() { return "127.0.0.1:" + std::to_string(port_); }
  static nlohmann::json Summary(const std::string& path) { return nlohmann::json::parse(ReadText(path)); }
  // Runs serve on the stream with `serve_args` while a shell writer runs `writes` (redis-cli commands), started
  // once serve publishes (its status key) so that serve sees every value; returns serve's summary.
  static nlohmann::json ServeWhileWriting(const std::string& name, const std::string& writes,
                                          const std::string& serve_args, std::string* out) {
    EXPECT_EQ(RunCommand(Cli() + " del action_mimic_g1 status_mimicpool_g1", out), 0) << *out;
    const std::string writer = root_ + "/" + name + ".sh", summary = root_ + "/" + name + ".json";
    std::ofstream(writer) << "until [ \"$(" + Cli() + " exists status_mimicpool_g1)\" = 1 ]; do sleep 0.05; done; "
                          << writes << "\n";
    EXPECT_EQ(RunCommand("(bash " + writer + " &) ; " + Bin() + " serve --policy " + Student() + " --redis " +
                             Redis() + " " + serve_args + " --summary " + summary + " 2>&1",
                         out),
              0)
        << *out;
    return Summary(summary);
  }
  static std::string root_, dataset_, clip_, eval_row_;
  static int port_;
};
std::string Serve::root_, Serve::dataset_, Serve::clip_, Serve::eval_row_;
int Serve::port_ = 0;

std::vector<std::string> Split(const std::string& row) {
  std::vector<std::string> v;
  std::stringstream ss(row);
  std::string cell;
  while (std::getline(ss, cell, ',')) v.push_back(cell);
  return v;
}

TEST_F(Serve, FileModeScoresTheClipAsEvalDoes) {
  const std::string summary = root_ + "/file.json";  // written by SetUpTestSuite's file-mode run
  const nlohmann::json s = Summary(summary);
  // eval.csv: clip,split,label,frames,success,fail_frame,fail_time_s,fail_error_m,e_g_mpjpe_mm,e_mpjpe_mm,...
  const std::vector<std::string> e = Split(eval_row_);
  ASSERT_GE(e.size(), 10u);
  EXPECT_EQ(s["success"].get<bool>(), e[4] == "1") << eval_row_;
  // The same physics and the same observations: the error agrees within 2% (float rounding may grow
  // over the clip once the robot falls).
  const double eval_mpjpe = std::stod(e[9]);
  EXPECT_NEAR(s["e_mpjpe_mm"].get<double>(), eval_mpjpe, 0.02 * eval_mpjpe + 0.5) << eval_row_;
  EXPECT_GT(s["steps"].get<int>(), 50);
  EXPECT_NE(ReadText(root_ + "/file.csv").find("step,time_s,status"), std::string::npos);
}

// A student with residual actions (the quick-start's: targets = the reference's joints + scaled action): the
// servos get the runtime's targets, so the file mode scores the clip as eval does here too.
TEST_F(Serve, FileModeOfAResidualStudentScoresTheClipAsEvalDoes) {
  std::string out;
  const std::string data = "'motion.datasets=[\"" + dataset_ + "\"]' ppo.num_envs=8 ppo.steps_per_env=8";
  const std::string residual = " 'task.action_base=\"reference\"' ";
  ASSERT_EQ(RunCommand(Bin() + " train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                           " --runs-root " + root_ + " --run rteacher run.iterations=1" + residual + data,
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " distill --teacher " + root_ + "/rteacher --config " +
                           ResolveDataPath("tests/testdata/student_smoke.toml") + " --method rlkl --runs-root " +
                           root_ + " --run residual run.iterations=1" + residual + data,
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/residual", &out), 0) << out;
  const std::string pt = root_ + "/residual/policy.pt";
  ASSERT_EQ(nlohmann::json::parse(ReadText(root_ + "/residual/policy.json"))["action_base"], "reference");
  ASSERT_EQ(RunCommand(Bin() + " eval --policy " + pt + " --motions " + dataset_ + " --out " + root_ + "/reval", &out),
            0)
      << out;
  // A clip that moves the arms away from the default pose (the first, a stand, would hide a wrong base).
  std::istringstream csv(ReadText(root_ + "/reval/eval.csv"));
  std::string row;
  while (std::getline(csv, row) && row.rfind("arm_raise_both", 0) != 0) {
  }
  const std::vector<std::string> e = Split(row);
  ASSERT_GE(e.size(), 10u);
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + pt + " --motions " + dataset_ + " --clip " + e[0] +
                           " --no-realtime --summary " + root_ + "/rfile.json",
                       &out),
            0)
      << out;
  const nlohmann::json s = Summary(root_ + "/rfile.json");
  EXPECT_EQ(s["success"].get<bool>(), e[4] == "1") << row;
  const double eval_mpjpe = std::stod(e[9]);
  EXPECT_NEAR(s["e_mpjpe_mm"].get<double>(), eval_mpjpe, 0.02 * eval_mpjpe + 0.5) << row;
}

TEST_F(Serve, TracksAStreamAsTheFileModeDoesAndPublishesTheState) {
  std::string out;
  const std::string summary = root_ + "/redis.json";
  // The publisher (TWIST's high-level server's role) starts after serve, which waits in the default pose. Its
  // 1.5 s delay covers serve's start-up (loading the policy and the model: 0.4 s once under CI's load, when a
  // 0.5 s delay left serve only 5 steps in the default pose).
  const std::string stream = Bin() + " stream --motions " + dataset_ + " --clip " + clip_ + " --redis " + Redis() +
                             " --all-joints --delay 1.5 > " + root_ + "/stream.log 2>&1 & echo $! > " + root_ +
                             "/stream.pid";
  ASSERT_EQ(RunCommand(Cli() + " del action_mimic_g1 && " + stream, &out), 0) << out;
  ASSERT_EQ(
      RunCommand(Bin() + " serve --policy " + Student() + " --redis " + Redis() + " --duration 4 --summary " + summary,
                 &out),
      0)
      << out;
  const nlohmann::json s = Summary(summary);
  EXPECT_GT(s["frames_received"].get<int>(), 80) << out;  // 2.5 s of a 50 Hz stream
  EXPECT_EQ(s["bad_frames"].get<int>(), 0) << out;
  EXPECT_GT(s["default_pose_steps"].get<int>(), 5) << out;  // before the stream started
  // The stream carries the clip's frames (all 29 joints): while following it, the joint error is the file
  // mode's (same policy, same clip) up to the stream's timing (frames skipped or seen twice) and the start
  // (the default pose instead of the clip's first frame).
  const double file_err = Summary(root_ + "/file.json")["tracking_joint_error_rad"].get<double>();
  const double stream_err = s["tracking_joint_error_rad"].get<double>();
  std::printf("joint error while tracking: file %.4f rad, stream %.4f rad\n", file_err, stream_err);
  EXPECT_NEAR(stream_err, file_err, 0.3 * file_err + 0.02) << out;
  ASSERT_EQ(RunCommand(Cli() + " get state_mimicpool_g1", &out), 0);
  EXPECT_NE(out.find("\"root_quat_wxyz\""), std::string::npos) << out;
  ASSERT_EQ(RunCommand(Cli() + " get targets_mimicpool_g1", &out), 0);
  EXPECT_EQ(std::count(out.begin(), out.end(), ','), 28) << out;                    // 29 joint targets
  RunCommand("kill $(cat " + root_ + "/stream.pid) 2>/dev/null; sleep 0.2", &out);  // the clip may go on
}

TEST_F(Serve, BadValuesAndAStoppedStreamGiveWarningsAndTheDefaultPoseNeverACrash) {
  std::string out;
  std::string good = "[0.75,0,0,0,0,0,0,0";
  for (int i = 0; i < 25; ++i) good += ",0";
  good += "]";
  std::string nan = good;
  nan.replace(1, 4, "NaN");
  // Good frames (each differs, as a live stream does), then three bad ones, then silence.
  const std::string writes = "for i in $(seq 1 20); do " + Cli() + " set action_mimic_g1 \"" + good.substr(0, 5) +
                             "$i" + good.substr(5) + "\" >/dev/null; sleep 0.02; done; " + Cli() +
                             " set action_mimic_g1 '[1,2' >/dev/null; sleep 0.05; " + Cli() +
                             " set action_mimic_g1 '[0.7,0,0]' >/dev/null; sleep 0.05; " + Cli() +
                             " set action_mimic_g1 '" + nan + "' >/dev/null";
  const nlohmann::json s = ServeWhileWriting("bad", writes, "--duration 2.5 --hold 0.3", &out);
  EXPECT_EQ(s["bad_frames"].get<int>(), 3) << out;
  EXPECT_GE(s["stream_stops"].get<int>(), 1) << out;
  EXPECT_GT(s["default_pose_steps"].get<int>(), 20) << out;
  EXPECT_GE(s["frames_received"].get<int>(), 10) << out;
  EXPECT_NE(out.find("value 0 is NaN"), std::string::npos) << out;
  EXPECT_NE(out.find("3 values, expected 33"), std::string::npos) << out;
  EXPECT_NE(out.find("no new frame for"), std::string::npos) << out;
  // An unreachable server is an error naming it.
  EXPECT_NE(RunCommand(Bin() + " serve --policy " + Student() + " --redis 127.0.0.1:1 --duration 1", &out), 0);
  EXPECT_NE(out.find("--redis 127.0.0.1:1: cannot connect"), std::string::npos) << out;
}

// 8 root values (height 0.75 m, level, at rest) and `joints` zeros: a standing frame in TWIST's layout.
// `knee`: TWIST's joint 3 (the left knee), rad.
std::string StandingFrame(int joints, double height = 0.75, double knee = 0) {
  std::string v = "[" + std::to_string(height) + ",0,0,0,0,0,0,0";
  for (int i = 0; i < joints; ++i) v += i == 3 ? "," + std::to_string(knee) : ",0";
  return v + "]";
}

TEST_F(Serve, HoldsAnUnchangedValueAsAPoseReadsTwistsThirtyOneFloatsAndPublishesStateBodyG1) {
  std::string out;
  ASSERT_EQ(RunCommand(Cli() + " del action_mimic_g1 state_body_g1 && " + Cli() + " set action_mimic_g1 '" +
                           StandingFrame(23) + "'",
                       &out),
            0)
      << out;
  // TWIST's publishers hold a pose by resending the same value: by default it is tracked for as long as it
  // stands, never taken for a stopped stream.
  const std::string summary = root_ + "/held.json";
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --redis " + Redis() + " --duration 1.5 --summary " +
                           summary + " 2>&1",
                       &out),
            0)
      << out;
  nlohmann::json s = Summary(summary);
  EXPECT_EQ(s["frames_received"].get<int>(), 1) << out;
  EXPECT_EQ(s["bad_frames"].get<int>(), 0) << out;
  EXPECT_EQ(s["stream_stops"].get<int>(), 0) << out;
  EXPECT_EQ(s["default_pose_steps"].get<int>(), 0) << out;
  EXPECT_GT(s["hold_steps"].get<int>(), 50) << out;
  // TWIST's state list, entry by entry against the state serve published in the same MSET.
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_body_g1", &out), 0);
  const nlohmann::json body = nlohmann::json::parse(out);
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_mimicpool_g1", &out), 0);
  const nlohmann::json state = nlohmann::json::parse(out);
  const nlohmann::json spec = nlohmann::json::parse(ReadText(root_ + "/student/policy.json"));
  const std::vector<std::string> names = spec["joint_names"];
  const std::vector<double> def = spec["default_pose"];
  const size_t nj = names.size();
  ASSERT_EQ(body.size(), 5 + 3 * nj) << body;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(body[k].get<double>(), 0.25 * state["ang_vel_b"][k].get<double>(), 1e-12);
  EXPECT_NEAR(body[3].get<double>(), state["rpy"][0].get<double>(), 1e-12);
  EXPECT_NEAR(body[4].get<double>(), state["rpy"][1].get<double>(), 1e-12);
  for (size_t j = 0; j < nj; ++j) {
    EXPECT_NEAR(body[5 + j].get<double>(), state["q"][j].get<double>() - def[j], 1e-12) << names[j];
    const double qd = names[j].find("ankle") != std::string::npos ? 0.0 : 0.05 * state["qd"][j].get<double>();
    EXPECT_NEAR(body[5 + nj + j].get<double>(), qd, 1e-12) << names[j];
  }
  // With an unchanged timeout, a value that stands longer is a stopped stream: the default pose.
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --redis " + Redis() +
                           " --duration 1.5 --unchanged-timeout 0.3 --summary " + summary + " 2>&1",
                       &out),
            0)
      << out;
  s = Summary(summary);
  EXPECT_EQ(s["stream_stops"].get<int>(), 1) << out;
  EXPECT_GT(s["default_pose_steps"].get<int>(), 30) << out;
  EXPECT_NE(out.find("has not changed for"), std::string::npos) << out;
  // A held pose whose key goes away for longer than --hold, then comes back with the same value: the default
  // pose meanwhile, then the pose again (a returning value is a new first frame, whether or not it changed).
  const std::string set = Cli() + " set action_mimic_g1 '" + StandingFrame(23) + "' >/dev/null; ";
  s = ServeWhileWriting("back", set + "sleep 0.5; " + Cli() + " del action_mimic_g1 >/dev/null; sleep 0.8; " + set,
                        "--duration 2.5 --hold 0.3", &out);
  EXPECT_EQ(s["frames_received"].get<int>(), 2) << out;
  EXPECT_EQ(s["stream_stops"].get<int>(), 1) << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw get status_mimicpool_g1", &out), 0);
  EXPECT_EQ(out, "holding\n") << out;
}

TEST_F(Serve, ReadsTwist2sBodyStreamWithItsTimeStampsHandsAndStartAndExitSignals) {
  std::string out;
  const std::string sfx = "unitree_g1_with_hands";
  ASSERT_EQ(RunCommand(Cli() + " del action_body_" + sfx + " t_action motion_start_signal motion_exit_signal && " +
                           Cli() + " set action_hand_left_" + sfx + " '[0.1,0.2,0.3,0.4,0.5,0.6,0.7]'",
                       &out),
            0)
      << out;
  // TWIST2's high level waits for the low level's start signal, sends 100 frames (2 s) and stops: its
  // t_action stops with it, which serve takes for a stopped stream although the body value stays in Redis.
  const std::string stream = Bin() + " stream --motions " + dataset_ + " --clip " + clip_ + " --redis " + Redis() +
                             " --format twist2 --wait-start-signal --frames 100 > " + root_ + "/stream2.log 2>&1 &";
  ASSERT_EQ(RunCommand(stream, &out), 0) << out;
  const std::string summary = root_ + "/twist2.json";
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --redis " + Redis() +
                           " --wire twist2 --duration 4 --summary " + summary + " 2>&1",
                       &out),
            0)
      << out;
  const nlohmann::json s = Summary(summary);
  EXPECT_GE(s["frames_received"].get<int>(), 80) << out;
  EXPECT_LE(s["frames_received"].get<int>(), 100) << out;
  EXPECT_EQ(s["bad_frames"].get<int>(), 0) << out;
  EXPECT_EQ(s["refused_frames"].get<int>(), 0) << out;
  EXPECT_GT(s["tracking_steps"].get<int>(), 70) << out;
  EXPECT_EQ(s["stream_stops"].get<int>(), 1) << out;
  EXPECT_GT(s["default_pose_steps"].get<int>(), 20) << out;
  // TWIST2's state list, entry by entry against the state serve published in the same MSET.
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_body_" + sfx, &out), 0);
  const nlohmann::json body = nlohmann::json::parse(out);
  ASSERT_EQ(body.size(), 34u) << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_mimicpool_g1", &out), 0);
  const nlohmann::json state = nlohmann::json::parse(out);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(body[k].get<double>(), state["ang_vel_b"][k].get<double>(), 1e-12);
  EXPECT_NEAR(body[3].get<double>(), state["rpy"][0].get<double>(), 1e-12);
  EXPECT_NEAR(body[4].get<double>(), state["rpy"][1].get<double>(), 1e-12);
  for (int j = 0; j < 29; ++j) EXPECT_NEAR(body[5 + j].get<double>(), state["q"][j].get<double>(), 1e-12) << j;
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_hand_left_" + sfx, &out), 0);
  EXPECT_EQ(nlohmann::json::parse(out), nlohmann::json::parse("[0.1,0.2,0.3,0.4,0.5,0.6,0.7]")) << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw get state_neck_" + sfx, &out), 0);
  EXPECT_EQ(nlohmann::json::parse(out).size(), 2u) << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw get t_state", &out), 0);
  EXPECT_GT(std::stod(out), 1.7e12) << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw mget motion_start_signal motion_exit_signal", &out), 0);
  EXPECT_EQ(out, "0\n1\n") << out;
  RunCommand("sleep 0.3", &out);
  EXPECT_NE(ReadText(root_ + "/stream2.log").find("stream: 100 frames"), std::string::npos)
      << ReadText(root_ + "/stream2.log");
}

TEST_F(Serve, RefusesFramesOutsideTheRobotsRangesOrJumpingAndKeepsTheLastGoodOne) {
  std::string out;
  std::string writes;
  const auto set = [&](const std::string& v) { writes += Cli() + " set action_mimic_g1 '" + v + "' >/dev/null; sleep 0.03; "; };
  for (int i = 0; i < 15; ++i) set(StandingFrame(25, 0.75 + 0.0001 * i));
  set(StandingFrame(25, 0.7514, 2.0));  // the left knee jumps by 2 rad in one frame (40-50 ms; 10 rad/s: 0.2 s)
  set(StandingFrame(25, 0.7515));
  set(StandingFrame(25, 3.0));          // out of range
  for (int i = 0; i < 15; ++i) set(StandingFrame(25, 0.76 + 0.0001 * i));
  const nlohmann::json s = ServeWhileWriting("jumps", writes, "--duration 2.5 --max-joint-speed 10", &out);
  EXPECT_EQ(s["refused_frames"].get<int>(), 2) << out;
  EXPECT_EQ(s["bad_frames"].get<int>(), 0) << out;
  EXPECT_EQ(s["stream_stops"].get<int>(), 0) << out;
  EXPECT_GE(s["frames_received"].get<int>(), 26) << out;
  EXPECT_NE(out.find("root height 3.000 m is outside [0.20, 1.50] m (keeping the last good frame)"), std::string::npos)
      << out;
  EXPECT_NE(out.find("joint left_knee_joint jumps 2.000 rad in"), std::string::npos) << out;
  EXPECT_NE(out.find("(more than 10.0 rad/s)"), std::string::npos) << out;
}

TEST_F(Serve, LogsIntoAServerWithAPasswordFromTheEnvironmentOrAFileAndNamesARefusal) {
  std::string out;
  const int port = port_ + 1;
  const std::string cli = "redis-cli -p " + std::to_string(port) + " -a s3cret --no-auth-warning";
  ASSERT_EQ(RunCommand("redis-server --port " + std::to_string(port) +
                           " --bind 127.0.0.1 --save '' --appendonly no --daemonize yes --requirepass s3cret --dir " +
                           root_ + " --pidfile " + root_ + "/redis2.pid --logfile " + root_ + "/redis2.log",
                       &out),
            0)
      << out;
  for (int i = 0; i < 100 && RunCommand(cli + " ping", &out) != 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const std::string serve = Bin() + " serve --policy " + Student() + " --redis 127.0.0.1:" + std::to_string(port) +
                            " --duration 0.3";
  EXPECT_EQ(RunCommand("MIMICPOOL_REDIS_PASSWORD=s3cret " + serve + " 2>&1", &out), 0) << out;
  std::ofstream(root_ + "/auth") << "default s3cret\n";
  EXPECT_EQ(RunCommand(serve + " --redis-auth-file " + root_ + "/auth 2>&1", &out), 0) << out;
  EXPECT_NE(RunCommand("MIMICPOOL_REDIS_PASSWORD=wrong " + serve + " 2>&1", &out), 0);
  EXPECT_NE(out.find(": the server refused the credentials from MIMICPOOL_REDIS_PASSWORD (WRONGPASS"),
            std::string::npos)
      << out;
  EXPECT_NE(RunCommand("env -u REDISCLI_AUTH " + serve + " 2>&1", &out), 0);
  EXPECT_NE(out.find("the server asks for a password (NOAUTH"), std::string::npos) << out;
  EXPECT_NE(RunCommand(serve + " --redis-auth-file " + root_ + "/absent 2>&1", &out), 0);
  EXPECT_NE(out.find(root_ + "/absent: cannot read the Redis credentials"), std::string::npos) << out;
  // The publisher logs in the same way.
  EXPECT_EQ(RunCommand("REDISCLI_AUTH=s3cret " + Bin() + " stream --motions " + dataset_ + " --clip " + clip_ +
                           " --redis 127.0.0.1:" + std::to_string(port) + " --frames 2 2>&1",
                       &out),
            0)
      << out;
  RunCommand(cli + " shutdown nosave", &out);
}

TEST_F(Serve, StreamPublishesOneStepAhead) {
  std::string out;
  ASSERT_EQ(RunCommand(Cli() + " del action_mimic_g1 && " + Bin() + " stream --motions " + dataset_ + " --clip " +
                           clip_ + " --redis " + Redis() + " --format full --frames 25",
                       &out),
            0)
      << out;
  ASSERT_EQ(RunCommand(Cli() + " --raw get action_mimic_g1", &out), 0);
  const nlohmann::json sent = nlohmann::json::parse(out);
  // The dataset's rows at 50 frames/s, read by a second reader (h5py): the 25th frame published (k = 24) is
  // row 25, the frame of (k + 1) x 20 ms.
  ASSERT_EQ(RunCommand("/usr/bin/python3 -c \"import h5py, json; c = h5py.File('" + dataset_ + "')['clips']['" +
                           clip_ + "']; print(json.dumps([c['joint_pos'][24].tolist(), c['joint_pos'][25].tolist()]))\"",
                       &out),
            0)
      << out;
  const nlohmann::json rows = nlohmann::json::parse(out);
  ASSERT_EQ(sent.size(), 8 + rows[1].size());
  double d0 = 0, d1 = 0;
  for (size_t j = 0; j < rows[1].size(); ++j) {
    d1 = std::max(d1, std::abs(sent[8 + j].get<double>() - rows[1][j].get<double>()));
    d0 = std::max(d0, std::abs(sent[8 + j].get<double>() - rows[0][j].get<double>()));
  }
  EXPECT_LT(d1, 3e-5);  // the library keeps joint angles in int16 steps of their range / 65534
  EXPECT_GT(d0, 1e-4);  // row 24 is another frame
}

TEST_F(Serve, AFallIsCountedAndTheRobotStoodUpAndTheBodyErrorIsTraced) {
  std::string out;
  // The file-mode run of the fixture starts on the clip's first frame: a small body error at the first step.
  const std::string first = Split(ReadText(root_ + "/file.csv").substr(ReadText(root_ + "/file.csv").find('\n') + 1))[5];
  EXPECT_LT(std::stod(first), 0.05) << "body error at the first step (m)";
  const nlohmann::json standing = Summary(root_ + "/file.json");
  EXPECT_TRUE(standing.contains("falls")) << standing.dump();
  EXPECT_FALSE(standing["body_error_by_minute_m"].empty());
  // The root is always below 5 m: one fall, the robot left where it is, unless stood up after each fall.
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --motions " + dataset_ + " --clip " + clip_ +
                           " --no-realtime --duration 1 --fall-height 5 --summary " + root_ + "/one_fall.json",
                       &out),
            0)
      << out;
  EXPECT_EQ(Summary(root_ + "/one_fall.json")["falls"].get<int>(), 1);
  // Stood up after each: a fall every step, each counted; none crashes.
  const std::string summary = root_ + "/falls.json", trace = root_ + "/falls.csv";
  ASSERT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --motions " + dataset_ + " --clip " + clip_ +
                           " --no-realtime --duration 1 --fall-height 5 --stand-up --summary " + summary +
                           " --trace " + trace,
                       &out),
            0)
      << out;
  const nlohmann::json s = Summary(summary);
  EXPECT_EQ(s["falls"].get<int>(), s["steps"].get<int>()) << s.dump();
  EXPECT_EQ(s["fall_times_s"].size(), s["falls"].get<size_t>());
  EXPECT_NEAR(s["falls_per_10_min"].get<double>(), 600.0 / 0.02, 1e-6);  // one per 20 ms step
  EXPECT_NE(out.find("the robot fell at t = "), std::string::npos) << out;
  EXPECT_NE(ReadText(trace).find(",body_error_m,fallen,"), std::string::npos);
  EXPECT_EQ(RunCommand(Bin() + " serve --policy " + Student() + " --motions " + dataset_ + " --clip " + clip_ +
                           " --no-realtime --fall-tilt 0",
                       &out),
            1);
  EXPECT_NE(out.find("--fall-tilt: expected"), std::string::npos) << out;
}

// scripts/teleop_session.sh: two short takes back to back through stream and serve over its own Redis server.
TEST_F(Serve, TeleopSessionScriptPlaysTakesBackToBackAndReportsFalls) {
  MotionDataset ds = ReadDataset(dataset_);
  MotionDataset two = ds;
  two.clips.clear();
  for (const MotionClip& c : ds.clips) {
    if (c.split != "test" || two.clips.size() == 2) continue;
    MotionClip cut = c;  // 1 s of it
    const int n = static_cast<int>(c.fps) + 1, nj = c.num_joints();
    cut.root_pos.resize(3 * n), cut.root_quat.resize(4 * n), cut.joint_pos.resize(nj * n);
    two.clips.push_back(cut);
  }
  ASSERT_EQ(two.clips.size(), 2u);
  const std::string data = root_ + "/two.h5", dir = root_ + "/session";
  WriteDataset(data, two);
  std::string out;
  ASSERT_EQ(RunCommand("OUT=" + dir + " PORT=" + std::to_string(port_ + 1) + " BLEND=0.2 bash " +
                           ResolveDataPath("scripts/teleop_session.sh") + " " + Student() + " " + data + " test 2>&1",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("joined 2 clips (2.2 s, with 0.20 s blends)"), std::string::npos) << out;
  const nlohmann::json s = Summary(dir + "/summary.json");
  EXPECT_GT(s["frames_received"].get<int>(), 60) << s.dump();  // 111 frames published
  EXPECT_TRUE(s.contains("falls_per_10_min"));
  EXPECT_TRUE(fs::exists(dir + "/session.png"));
  EXPECT_NE(RunCommand("sleep 0.2; redis-cli -p " + std::to_string(port_ + 1) + " ping", &out), 0)
      << "the script's server is stopped";
}

TEST_F(Serve, RefusesATeacherAndARobotWithOtherJoints) {
  std::string out;
  EXPECT_NE(
      RunCommand(Bin() + " serve --policy " + root_ + "/teacher/policy.pt --motions " + dataset_ + " --clip " + clip_,
                 &out),
      0);
  EXPECT_NE(out.find("is not one a deployment can feed"), std::string::npos) << out;
  // A robot config naming the joints in another order.
  const nlohmann::json spec = nlohmann::json::parse(ReadText(root_ + "/student/policy.json"));
  std::vector<std::string> joints = spec["joint_names"];
  std::swap(joints[0], joints[6]);  // left and right hip pitch: same gains
  std::ofstream(root_ + "/swapped.toml") << "base = \"" << ResolveDataPath("configs/robots/g1.toml")
                                         << "\"\n[robot]\njoints = " << nlohmann::json(joints).dump() << "\n";
  EXPECT_NE(RunCommand(Bin() + " eval --policy " + Student() + " --motions " + dataset_ + " --robot " + root_ +
                           "/swapped.toml --out " + root_ + "/e2",
                       &out),
            0);
  EXPECT_NE(out.find("cannot run on " + root_ + "/swapped.toml: joint 0 is 'left_hip_pitch_joint'"), std::string::npos)
      << out;
  // The same robot by another path: nothing differs, and the result is eval's.
  ASSERT_EQ(RunCommand(Bin() + " eval --policy " + Student() + " --motions " + dataset_ + " --robot " +
                           ResolveDataPath("configs/robots/g1.toml") + " --out " + root_ + "/e3",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("armature (kg m^2): same"), std::string::npos) << out;
  EXPECT_EQ(ReadText(root_ + "/e3/eval.csv"), ReadText(root_ + "/eval/eval.csv"));
}

}  // namespace
}  // namespace mimicpool
