// The motion library's per-env-step queries, compiled against whichever source tree builds it
// (scripts/bench_query_ab.sh builds it against two revisions and runs them in turn): what one tracking env step
// asks of the library (envs/tasks/tracking: the current frame in full, the teacher's six future frames, the root
// and joints of the next frame), for 256 envs at random clips and times, best of 5 repeats.
//   query_ab ROBOT_CONFIG DATASET [ROUNDS]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "envs/robot/robot.h"
#include "envs/robot/robot_config.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_library.h"

using namespace mimicpool;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s ROBOT_CONFIG DATASET [ROUNDS]\n", argv[0]);
    return 2;
  }
  auto robot = Robot::Load(LoadRobotConfig(argv[1]));
  const MotionDataset ds = ReadDataset(argv[2]);
  const int envs = 256, rounds = argc > 3 ? std::atoi(argv[3]) : 200;
  MotionLibraryOptions options;
  options.kinematics.velocity_smoothing = 3;  // the tracking task's
  MotionLibrary lib(robot, {ds}, options, {argv[2]});
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::vector<int> clips(envs);
  std::vector<double> times(envs);
  for (int i = 0; i < envs; ++i) {
    clips[i] = lib.SampleClip(rng);
    times[i] = uniform(rng) * lib.duration(clips[i]);
  }
  std::vector<MotionFrame> frames(envs, lib.MakeFrame());
  const double dt = 1 / lib.fps();
  const char* names[4] = {"current frame, all fields", "6 future frames", "next root + joints", "one env step"};
  double best[4] = {1e30, 1e30, 1e30, 1e30};
  for (int rep = 0; rep < 5; ++rep)
    for (int part = 0; part < 4; ++part) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int r = 0; r < rounds; ++r)
        for (int i = 0; i < envs; ++i) {
          const double t = times[i] = std::fmod(times[i] + dt, lib.duration(clips[i]) + 1e-9);
          if (part == 0 || part == 3) lib.Query(clips[i], t, &frames[i], kAllFields);
          if (part == 1 || part == 3)
            for (int k : {1, 2, 5, 10, 20, 40}) lib.Query(clips[i], t + k * dt, &frames[i], kRoot | kJoints | kPoints);
          if (part == 2 || part == 3) {
            lib.Query(clips[i], t + dt, &frames[i], kRoot);
            lib.Query(clips[i], t + dt, &frames[i], kJoints);
          }
        }
      const double us =
          1e6 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / (envs * rounds);
      best[part] = std::min(best[part], us);
    }
  for (int part = 0; part < 4; ++part) std::printf("%s\t%.3f\n", names[part], best[part]);
  std::printf("bytes per frame\t%.0f\n", static_cast<double>(lib.bytes()) / lib.total_frames());
  return 0;
}
