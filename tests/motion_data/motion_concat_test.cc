// Clips back to back (motion_data/motion_concat.h): each starts where the previous ended, joined by a blend.
#include "motion_data/motion_concat.h"

#include <gtest/gtest.h>

#include <cmath>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"

namespace mimicpool {
namespace {

// A clip walking along its heading `yaw` at 1 m/s from (x0, y0), joints at `q` rising by 0.1 rad/s.
MotionClip Walk(const std::string& name, double x0, double y0, double yaw, double q, int frames, double fps = 50) {
  MotionClip c;
  c.name = name;
  c.fps = fps;
  for (int f = 0; f < frames; ++f) {
    const double s = f / fps;
    c.root_pos.insert(c.root_pos.end(), {x0 + s * std::cos(yaw), y0 + s * std::sin(yaw), 0.78});
    c.root_quat.insert(c.root_quat.end(), {std::cos(yaw / 2), 0.0, 0.0, std::sin(yaw / 2)});
    c.joint_pos.insert(c.joint_pos.end(), {q + 0.1 * s, -q});
  }
  return c;
}

double YawAt(const MotionClip& c, int f) {
  double rpy[3];
  quat::ToRollPitchYaw(&c.root_quat[4 * f], rpy);
  return rpy[2];
}

TEST(MotionConcat, EachClipStartsWhereThePreviousEndedWithASmoothBlend) {
  const MotionClip a = Walk("a", 0, 0, 0.0, 0.0, 51);         // 1 s along +x: ends at (1, 0)
  const MotionClip b = Walk("b", 5, 5, M_PI / 2, 0.5, 26);    // elsewhere, facing +y
  const MotionClip s = ConcatenateClips({a, b}, 0.2, "session");
  const int blend = 10;
  ASSERT_EQ(s.num_frames(), 51 + blend + 26);
  EXPECT_EQ(s.name, "session");
  EXPECT_EQ(s.source, "concat:a,b");
  // The first clip as it was.
  for (int f = 0; f < 51; ++f) EXPECT_DOUBLE_EQ(s.root_pos[3 * f], a.root_pos[3 * f]);
  // b starts at a's end, facing a's heading (+x), and walks on along it.
  const int b0 = 51 + blend;
  EXPECT_NEAR(s.root_pos[3 * b0], 1.0, 1e-12);
  EXPECT_NEAR(s.root_pos[3 * b0 + 1], 0.0, 1e-12);
  EXPECT_NEAR(YawAt(s, b0), 0.0, 1e-12);
  EXPECT_NEAR(s.root_pos[3 * (b0 + 25)], 1.5, 1e-12);
  EXPECT_NEAR(s.root_pos[3 * (b0 + 25) + 1], 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.root_pos[3 * b0 + 2], 0.78);
  // The blend goes from a's last joints to b's first without a step larger than the whole change's share.
  const double from = a.joint_pos[2 * 50], to = b.joint_pos[0];
  double prev = from;
  for (int f = 51; f <= b0; ++f) {
    const double q = s.joint_pos[2 * f];
    EXPECT_GE(q, prev - 1e-12) << f;  // monotone from one to the other
    EXPECT_LT(q - prev, 0.25 * (to - from)) << f;
    prev = q;
  }
  EXPECT_DOUBLE_EQ(s.joint_pos[2 * b0], to);
  // No blend: b's first frame follows a's last directly.
  EXPECT_EQ(ConcatenateClips({a, b}, 0.0, "x").num_frames(), 51 + 26);
}

TEST(MotionConcat, OtherRatesAreResampledAndMismatchedJointsRefused) {
  const MotionClip a = Walk("a", 0, 0, 0.0, 0.0, 51);
  const MotionClip b30 = Walk("b", 0, 0, 0.0, 0.0, 31, 30);  // 1 s at 30 fps -> 51 frames at 50
  EXPECT_EQ(ConcatenateClips({a, b30}, 0.0, "s").num_frames(), 51 + 51);
  MotionClip three = a;
  three.name = "three";
  three.joint_pos.assign(3 * a.num_frames(), 0.0);
  try {
    ConcatenateClips({a, three}, 0.1, "s");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("clip 'three' has 3 joints, 'a' 2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ConcatenateClips({}, 0.1, "s"), Error);
  EXPECT_THROW(ConcatenateClips({a}, -1, "s"), Error);
}

}  // namespace
}  // namespace mimicpool
