// Fuzz target: the BVH parser, and forward kinematics of every frame of a file it accepts (channel columns
// must stay inside each frame row).
#include <cmath>
#include <cstdint>

#include "motion_data/retarget/bvh.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::ExpectCleanError(
      [&] {
        const BvhClip clip = ParseBvh(text, "clip.bvh");
        fuzz::Expect(clip.values.size() == static_cast<size_t>(clip.num_frames) * clip.num_channels,
                     "an accepted BVH's frame values do not fill num_frames x num_channels");
        fuzz::Expect(clip.frame_time > 0 && std::isfinite(clip.frame_time), "an accepted BVH has a bad frame time");
        BvhPose pose;
        for (int f = 0; f < clip.num_frames; ++f)
          BvhForward(clip, clip.values.data() + static_cast<size_t>(f) * clip.num_channels, &pose);
      },
      "clip.bvh");
  return 0;
}
