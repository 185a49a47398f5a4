// Fuzz target: the HDF5 motion dataset reader, on mutated valid files (the seed corpus holds small datasets
// written by WriteDataset). A dataset it accepts must pass the shape checks its users rely on.
// Inputs that lost mimicpool's checksum header are skipped: the reader hands those to libhdf5 unchecked (as
// it must for h5py's files), and libhdf5 1.10.8 itself loops or overruns memory on some damaged files
// (tests/fuzz/known_third_party/, docs/reliability.md), which no reader above it can prevent.
#include <cstdint>
#include <cstring>

#include "motion_data/motion_clip.h"
#include "motion_data/motion_dataset.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  static const std::string kTag = "mimicpool";  // what makes the reader check the header
  if (size < kTag.size() || std::memcmp(data, kTag.data(), kTag.size()) != 0) return 0;
  const std::string path = fuzz::WriteScratch("motions.h5", reinterpret_cast<const char*>(data), size);
  fuzz::ExpectCleanError(
      [&] {
        const MotionDataset d = ReadDataset(path);
        for (const MotionClip& c : d.clips)
          ValidateClipShape(c, static_cast<int>(d.joint_names.size()), path);  // throws a clean Error if not
      },
      path);
  return 0;
}
