// The offscreen renderer on the shipped G1, PNG files, contact sheets and the ffmpeg video writer.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "envs/common/error.h"
#include "envs/render/image_io.h"
#include "envs/render/offscreen_renderer.h"
#include "envs/render/video_writer.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_config.h"
#include "test_util.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::DefaultRobotConfig;
using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::ReadFile;
using ::mimicpool::testing::RunCommand;
using ::mimicpool::testing::TempDir;

// Pixels whose colour differs by more than `tolerance` in some channel.
long DifferingPixels(const Image& a, const Image& b, int tolerance = 8) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  long n = 0;
  for (size_t i = 0; i + 2 < a.rgb.size() && i + 2 < b.rgb.size(); i += 3)
    for (int k = 0; k < 3; ++k)
      if (std::abs(a.rgb[i + k] - b.rgb[i + k]) > tolerance) {
        ++n;
        break;
      }
  return n;
}

class Render : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { robot_ = Robot::Load(LoadRobotConfig(DefaultRobotConfig())); }
  static void TearDownTestSuite() { robot_.reset(); }
  // The model standing at its rest pose (pelvis at the origin's x, y), moved by (dx, dy).
  static DataPtr Standing(double dx = 0, double dy = 0) {
    const mjModel* m = robot_->model();
    DataPtr d = MakeData(m);
    d->qpos[0] += dx;
    d->qpos[1] += dy;
    mj_forward(m, d.get());
    return d;
  }
  static std::shared_ptr<const Robot> robot_;
};
std::shared_ptr<const Robot> Render::robot_;

TEST_F(Render, DrawsTheRobotAtTheRequestedSize) {
  RenderOptions o;
  o.width = 320;
  o.height = 240;
  o.camera.body = 0;  // a fixed camera (the world body), so that moving the robot away leaves the background
  OffscreenRenderer r(robot_->model(), o);
  const DataPtr here = Standing(), away = Standing(100, 0);
  Image with, without;
  r.Render(RenderFrame(here.get()), &with);
  r.Render(RenderFrame(away.get()), &without);
  ASSERT_EQ(with.width, 320);
  ASSERT_EQ(with.height, 240);
  ASSERT_EQ(with.rgb.size(), 320u * 240 * 3);
  // The robot covers a good part of the frame; the floor alone is not one flat colour either (checker).
  const long robot = DifferingPixels(with, without);
  EXPECT_GT(robot, 320 * 240 / 50) << "the robot's pixels should differ from the background";
  EXPECT_LT(robot, 320 * 240 / 2);
  EXPECT_GT(DifferingPixels(without, Image(320, 240, without.rgb[0])), 320 * 240 / 4) << "blank image";
}

TEST_F(Render, LargerThanTheModelsOffscreenBufferAndTheGhostShows) {
  // 800x600 exceeds the model's default <global offwidth offheight> (640x480): the renderer sizes its copy.
  RenderOptions o;
  o.width = 800;
  o.height = 600;
  OffscreenRenderer r(robot_->model(), o);
  const DataPtr robot = Standing(), shifted = Standing(0, 0.8);
  Image alone, ghost_on_robot, ghost_beside, text;
  r.Render(RenderFrame(robot.get()), &alone);
  r.Render(RenderFrame(robot.get(), robot->qpos), &ghost_on_robot);
  r.Render(RenderFrame(robot.get(), shifted->qpos), &ghost_beside);
  ASSERT_EQ(alone.width, 800);
  ASSERT_EQ(alone.height, 600);
  const long beside = DifferingPixels(alone, ghost_beside);
  EXPECT_GT(beside, 800 * 600 / 100) << "a ghost 0.8 m to the side should change many pixels";
  // On the robot, the translucent ghost tints the robot's pixels (a perfect tracker still shows its reference).
  EXPECT_GT(DifferingPixels(alone, ghost_on_robot), 800 * 600 / 100);
  // The overlay writes text.
  RenderFrame f(robot.get());
  f.labels = "clip\ntime";
  f.values = "walk_000\n1.00 s";
  f.alert = "FAILED at t=1.00 s";
  r.Render(f, &text);
  EXPECT_GT(DifferingPixels(alone, text), 500);
}

TEST(ImageIo, PngRoundTripsWithItsSizeInTheHeader) {
  TempDir dir;
  Image img(37, 21);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      uint8_t* p = img.pixel(x, y);
      p[0] = static_cast<uint8_t>(7 * x);
      p[1] = static_cast<uint8_t>(11 * y);
      p[2] = static_cast<uint8_t>(x ^ y);
    }
  const std::string path = dir.Path("sub/a.png");  // the missing folder is made
  WritePng(path, img);
  const std::string bytes = ReadFile(path);
  ASSERT_GT(bytes.size(), 33u);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(bytes.substr(12, 4), "IHDR");
  auto be32 = [&](size_t at) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at])) << 24) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(bytes[at + 2])) << 8) | static_cast<uint8_t>(bytes[at + 3]);
  };
  EXPECT_EQ(be32(16), 37u);
  EXPECT_EQ(be32(20), 21u);
  const Image back = ReadPng(path);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 21);
  EXPECT_EQ(back.rgb, img.rgb);
  for (const auto& e : fs::directory_iterator(dir.Path("sub")))
    EXPECT_EQ(e.path().filename(), "a.png") << "a temporary file was left";
}

TEST(ImageIo, ContactSheetTilesFramesRowByRow) {
  std::vector<Image> frames;
  for (int i = 0; i < 5; ++i) frames.emplace_back(40, 30, static_cast<uint8_t>(100 + 20 * i));
  const Image sheet = ContactSheet(frames);  // 5 frames: 3 columns, 2 rows
  EXPECT_EQ(sheet.width, 120);
  EXPECT_EQ(sheet.height, 60);
  EXPECT_EQ(sheet.pixel(0, 0)[0], 100);
  EXPECT_EQ(sheet.pixel(119, 29)[0], 140);  // frame 2: top right
  EXPECT_EQ(sheet.pixel(40, 59)[0], 180);   // frame 4: bottom middle
  EXPECT_EQ(sheet.pixel(119, 59)[0], 40);   // no frame 5: dark grey
  EXPECT_EQ(ContactSheet(frames, 5).width, 200);
  EXPECT_EQ(SheetColumns(4, 0), 4);
  EXPECT_EQ(SheetColumns(6, 0), 3);
  frames.emplace_back(41, 30);
  EXPECT_NE(ErrorOf([&] { ContactSheet(frames); }).find("frame 5 is 41x30"), std::string::npos);
}

TEST(ImageIo, AnUnwritablePathIsAnErrorNamingIt) {
  TempDir dir;
  std::ofstream(dir.Path("file")) << "x";  // a file where a folder is expected
  const std::string path = dir.Path("file/sheet.png");
  EXPECT_NE(ErrorOf([&] { WritePng(path, Image(4, 4)); }).find(path), std::string::npos);
  const std::string video = dir.Path("file/out.mp4");
  VideoOptions o;
  o.width = 64;
  o.height = 48;
  const std::string e = ErrorOf([&] { VideoWriter w(video, o); });
  EXPECT_NE(e.find(video), std::string::npos) << e;
}

TEST(Video, FfmpegWritesTheFramesAtTheSize) {
  TempDir dir;
  const std::string path = dir.Path("v/out.mp4");
  VideoOptions o;
  o.width = 64;
  o.height = 48;
  o.fps = 25;
  {
    VideoWriter w(path, o);
    for (int i = 0; i < 12; ++i) w.Write(Image(64, 48, static_cast<uint8_t>(20 * i)));
    w.Close();
    EXPECT_EQ(w.frames(), 12);
  }
  ASSERT_TRUE(fs::exists(path));
  EXPECT_GT(fs::file_size(path), 100u);
  for (const auto& e : fs::directory_iterator(dir.Path("v")))
    EXPECT_EQ(e.path().filename(), "out.mp4") << "a temporary file was left";
  std::string out;
  ASSERT_EQ(RunCommand("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                       "stream=width,height,nb_read_frames,codec_name -of csv=p=0 " +
                           path,
                       &out),
            0)
      << out;
  EXPECT_EQ(out, "h264,64,48,12\n");
}

TEST(Video, AMissingOrFailingEncoderIsAnError) {
  TempDir dir;
  VideoOptions o;
  o.width = 64;
  o.height = 48;
  o.program = "mimicpool-no-such-encoder";
  const std::string path = dir.Path("out.mp4");
  std::string e = ErrorOf([&] { VideoWriter w(path, o); });
  EXPECT_NE(e.find("cannot run the video encoder 'mimicpool-no-such-encoder'"), std::string::npos) << e;
  EXPECT_NE(e.find("install ffmpeg"), std::string::npos) << e;
  // An encoder that exits at once with status 1: the writes or the close say so, and nothing is left.
  o.program = "false";
  e = ErrorOf([&] {
    VideoWriter w(path, o);
    for (int i = 0; i < 200; ++i) w.Write(Image(64, 48));
    w.Close();
  });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("exit status 1"), std::string::npos) << e;
  EXPECT_TRUE(fs::is_empty(dir.path()));
  o.program = "ffmpeg";
  o.width = 63;
  EXPECT_NE(ErrorOf([&] { VideoWriter w(path, o); }).find("even"), std::string::npos);
}

}  // namespace
}  // namespace mimicpool
