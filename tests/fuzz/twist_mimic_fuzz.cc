// Fuzz target: the teleoperation reference read from Redis 50 times a second (trainer/deploy/twist_mimic.h):
// the flat-array reader and the mapping to a reference frame (TWIST's forms, or TWIST2's for odd-sized inputs).
#include <cmath>
#include <cstdint>

#include "tests/fuzz/fuzz_util.h"
#include "trainer/deploy/twist_mimic.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  const std::string text(reinterpret_cast<const char*>(data), size);
  static const std::vector<std::string> names(kG1BodyJointNames, kG1BodyJointNames + kG1BodyJoints);
  static const MimicCodec codec(names, std::vector<double>(names.size(), 0.0));
  fuzz::ExpectCleanError(
      [&] {
        const std::vector<double> v = ParseMimicJson(text, "redis key action_mimic_g1");
        for (double x : v) fuzz::Expect(std::isfinite(x), "an accepted reference holds a non-finite value");
        ReferenceFrame f;
        const MimicForm form = codec.ToFrame(v, size % 2 == 1, "redis key action_mimic_g1", &f);
        fuzz::Expect(f.q.size() == names.size(), "a decoded frame has another joint count");
        fuzz::Expect(codec.FromFrame(f, form).size() == v.size(), "a frame encodes to another size");
      },
      "redis key action_mimic_g1");
  return 0;
}
