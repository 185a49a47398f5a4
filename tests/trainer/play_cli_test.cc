// `mimicpool play` through the binary: a tiny trained teacher's rollout of one clip as a contact sheet and an
// MP4, the same figures as `eval` for that clip, and errors that name what is wrong.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <regex>
#include <sstream>

#include "envs/common/files.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::RunCommand;

class PlayCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("play_cli");
    data_ = root_ + "/stand.h5";
    std::string out;
    ASSERT_EQ(RunCommand(Bin() + " motion synth --kinds stand --clips-per-kind 2 --no-infeasible --out " + data_, &out),
              0)
        << out;
    // One iteration is enough: play only has to replay what the policy does.
    ASSERT_EQ(RunCommand(Bin() + " train --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                             " --runs-root " + root_ + " --run tiny 'motion.datasets=[\"" + data_ +
                             "\"]' ppo.num_envs=8 ppo.steps_per_env=8 run.iterations=1",
                         &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Bin() { return std::string(MIMICPOOL_BINARY) + " -j2"; }
  static std::string Play() { return Bin() + " play --policy " + root_ + "/tiny --motions " + data_; }
  static std::string root_, data_;
};
std::string PlayCli::root_, PlayCli::data_;

TEST_F(PlayCli, WritesAContactSheetAndAVideoWithEvalsFigures) {
  std::string out;
  const std::string sheet = root_ + "/out/sheet.png", video = root_ + "/out/stand.mp4";
  ASSERT_EQ(RunCommand(Play() + " --clip stand_000 --width 160 --height 120 --fps 10 --video " + video +
                           " --frames 4 --sheet " + sheet,
                       &out),
            0)
      << out;
  // The sheet: 4 cells of 160x120 in one row (PNG signature, then IHDR's width and height).
  const std::string png = ReadFile(sheet);
  ASSERT_GT(png.size(), 24u) << out;
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  auto be32 = [&](size_t at) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(png[at])) << 24) |
           (static_cast<uint32_t>(static_cast<uint8_t>(png[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(png[at + 2])) << 8) | static_cast<uint8_t>(png[at + 3]);
  };
  EXPECT_EQ(be32(16), 4u * 160);
  EXPECT_EQ(be32(20), 120u);
  // The video has the frames the summary reports, at the size asked for.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("encoded (\\d+) frames at 10 fps"))) << out;
  const std::string frames = m[1];
  std::string probe;
  ASSERT_EQ(RunCommand("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                       "stream=width,height,nb_read_frames -of csv=p=0 " +
                           video,
                       &probe),
            0)
      << probe;
  EXPECT_EQ(probe, "160,120," + frames + "\n");
  EXPECT_NE(out.find("rendered "), std::string::npos) << out;
  for (const auto& e : fs::directory_iterator(root_ + "/out"))
    EXPECT_TRUE(e.path().extension() == ".png" || e.path().extension() == ".mp4") << e.path() << " left behind";
  // The rollout is eval's: the same E_mpjpe for the clip (DR off, deterministic actions).
  ASSERT_EQ(
      RunCommand(Bin() + " eval --policy " + root_ + "/tiny --motions " + data_ + " --out " + root_ + "/eval", &probe),
      0)
      << probe;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("E_mpjpe ([0-9.]+) mm"))) << out;
  const std::string csv = ReadFile(root_ + "/eval/eval.csv");
  std::smatch row;
  ASSERT_TRUE(std::regex_search(csv, row, std::regex("\nstand_000,([^\n]*)"))) << csv;
  // e_mpjpe_mm is the 9th column after the name.
  std::vector<std::string> cells;
  std::string cells_text = row[1];
  for (size_t start = 0, end; start <= cells_text.size(); start = end + 1) {
    end = cells_text.find(',', start);
    if (end == std::string::npos) end = cells_text.size();
    cells.push_back(cells_text.substr(start, end - start));
  }
  ASSERT_GT(cells.size(), 8u) << csv;
  EXPECT_NEAR(std::stod(m[1]), std::stod(cells[8]), 0.051) << out << "\n" << csv;
}

TEST_F(PlayCli, WritesAPerStepTraceWithoutRendering) {
  std::string out;
  const std::string trace = root_ + "/trace/stand.csv";
  fs::create_directories(root_ + "/trace");
  ASSERT_EQ(RunCommand(Play() + " --clip stand_001 --trace " + trace, &out), 0) << out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex("play stand_001: (\\d+) steps"))) << out;
  const int steps = std::stoi(m[1]);
  EXPECT_EQ(out.find("rendered "), std::string::npos) << "a trace alone draws nothing: " << out;
  EXPECT_NE(out.find("trace: " + trace + " (" + std::to_string(steps) + " steps)"), std::string::npos) << out;
  std::istringstream csv(ReadFile(trace));
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const std::string header =
      "time_s,body_error_m,robot_x_m,robot_y_m,robot_z_m,robot_yaw_rad,ref_x_m,ref_y_m,ref_z_m,ref_yaw_rad,"
      "lag_forward_m,lag_left_m,robot_sole_z_m:left_ankle_roll_link,robot_sole_z_m:right_ankle_roll_link,"
      "ref_sole_z_m:left_ankle_roll_link,ref_sole_z_m:right_ankle_roll_link";
  ASSERT_EQ(line, header);
  int rows = 0;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    std::istringstream cells(line);
    for (std::string c; std::getline(cells, c, ',');) v.push_back(std::stod(c));
    ASSERT_EQ(v.size(), 16u) << line;
    EXPECT_NEAR(v[0], rows * 0.02, 1e-4) << "one row per 50 Hz control step";
    for (double x : v) ASSERT_TRUE(std::isfinite(x)) << line;
    // The reference stands: its soles on the floor, its root where the lead is measured from.
    EXPECT_LT(std::abs(v[14]), 0.01) << line;
    EXPECT_LT(std::abs(v[15]), 0.01) << line;
    const double dx = v[6] - v[2], dy = v[7] - v[3];
    EXPECT_NEAR(v[10] * v[10] + v[11] * v[11], dx * dx + dy * dy, 1e-3) << "the lead is the root offset, rotated";
    if (rows == 0) {
      EXPECT_EQ(v[1], 0.0) << "the first frame starts on the reference";
      EXPECT_NEAR(v[2], v[6], 1e-3);
      EXPECT_NEAR(v[3], v[7], 1e-3);
    }
    ++rows;
  }
  EXPECT_EQ(rows, steps);
  // A path that cannot be written (its parent is a file) is an error naming it.
  EXPECT_EQ(RunCommand(Play() + " --clip stand_001 --trace " + data_ + "/t.csv", &out), 1) << out;
  EXPECT_NE(out.find(data_ + "/t.csv: cannot open for writing"), std::string::npos) << out;
}

TEST_F(PlayCli, ABadClipOrOptionIsAnErrorNamingIt) {
  std::string out;
  EXPECT_EQ(RunCommand(Play() + " --clip no_such_clip --sheet " + root_ + "/x.png", &out), 1) << out;
  EXPECT_NE(out.find("play --clip 'no_such_clip': no such clip in " + data_), std::string::npos) << out;
  EXPECT_NE(out.find("stand_000"), std::string::npos) << "the error lists available clips: " << out;
  EXPECT_EQ(RunCommand(Play() + " --clip stand_000 --dr maybe --sheet " + root_ + "/x.png", &out), 1) << out;
  EXPECT_NE(out.find("play --dr: expected on or off, got 'maybe'"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Play() + " --clip stand_000", &out), 1) << out;
  EXPECT_NE(out.find("nothing to write"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(root_ + "/x.png"));
}

}  // namespace
}  // namespace mimicpool
