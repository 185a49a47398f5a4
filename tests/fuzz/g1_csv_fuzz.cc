// Fuzz target: the G1 CSV reader (motion import). A clip it accepts must be finite and complete.
#include <cmath>
#include <cstdint>

#include "motion_data/g1_csv.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  const std::string path = fuzz::WriteScratch("clip.csv", reinterpret_cast<const char*>(data), size);
  fuzz::ExpectCleanError(
      [&] {
        const MotionClip clip = ReadG1Csv(path, 30.0, 29);
        fuzz::Expect(clip.num_frames() > 0, "an accepted clip has no frames");
        for (double v : clip.joint_pos) fuzz::Expect(std::isfinite(v), "an accepted clip holds a non-finite angle");
        for (double v : clip.root_quat)
          fuzz::Expect(std::isfinite(v), "an accepted clip holds a non-finite quaternion");
      },
      path);
  return 0;
}
