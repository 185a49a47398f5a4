// The checksum line in a dataset file's HDF5 user block (docs/motion_format.md).
#include "motion_data/dataset_checksum.h"

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <vector>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {
namespace {

constexpr const char* kChecksumTag = "mimicpool-motion fnv1a64";

// Checksum and size of a file's bytes after the user block; false if it is shorter than the block.
bool BodyChecksum(const std::string& file, const std::string& path, uint64_t* sum, uint64_t* size) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(path + ": cannot open for reading (missing or unreadable)");
  in.seekg(static_cast<std::streamoff>(kDatasetUserBlock));
  if (!in) return false;
  std::vector<char> buf(1 << 20);
  uint64_t h = kChecksumSeed, n = 0;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const std::streamsize got = in.gcount();
    h = ChecksumBytes(buf.data(), static_cast<size_t>(got), h);
    n += static_cast<uint64_t>(got);
  }
  *sum = h;
  *size = n;
  return true;
}

}  // namespace

void WriteDatasetChecksum(const std::string& file, const std::string& path) {
  uint64_t sum = 0, size = 0;
  if (!BodyChecksum(file, path, &sum, &size)) throw Error(path + ": the written file is shorter than its user block");
  char block[kDatasetUserBlock] = {};
  std::snprintf(block, sizeof block, "%s %016" PRIx64 " %" PRIu64 "\n", kChecksumTag, sum, size);
  std::fstream out(file, std::ios::binary | std::ios::in | std::ios::out);
  out.write(block, sizeof block);
  out.close();
  if (!out) throw Error(path + ": cannot write the checksum (disk full?)");
}

void VerifyDatasetChecksum(const std::string& path) {
  char block[kDatasetUserBlock] = {};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(path + ": cannot open for reading (missing or unreadable)");
    in.read(block, sizeof block);
    if (in.gcount() < static_cast<std::streamsize>(std::strlen(kChecksumTag))) return;
  }
  if (std::strncmp(block, kChecksumTag, std::strlen(kChecksumTag)) != 0) {
    // A damaged tag must not turn a mimicpool file into an unchecked one.
    if (std::strncmp(block, "mimicpool", 9) == 0) throw Error(path + ": damaged: its checksum header is unreadable");
    return;
  }
  block[kDatasetUserBlock - 1] = 0;
  uint64_t want_sum = 0, want_size = 0;
  if (std::sscanf(block + std::strlen(kChecksumTag), " %16" SCNx64 " %" SCNu64, &want_sum, &want_size) != 2)
    throw Error(path + ": damaged: its checksum header is unreadable");
  uint64_t sum = 0, size = 0;
  const std::string edited =
      " since mimicpool wrote it (if you edited it with another HDF5 program on purpose, `mimicpool motion "
      "restamp` accepts the edit)";
  if (!BodyChecksum(path, path, &sum, &size) || size < want_size)
    throw Error(path + ": truncated or damaged: " + std::to_string(size) + " bytes after the header, expected " +
                std::to_string(want_size));
  if (size > want_size)
    throw Error(path + ": damaged: " + std::to_string(size) + " bytes after the header, expected " +
                std::to_string(want_size) + ": it grew" + edited);
  if (sum != want_sum) {
    char text[120];
    std::snprintf(text, sizeof text, "checksum %016" PRIx64 ", expected %016" PRIx64, sum, want_sum);
    throw Error(path + ": damaged (" + text + "): some bytes changed" + edited);
  }
}

bool RestampDataset(const std::string& path) {
  char old[kDatasetUserBlock] = {};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error(path + ": cannot open for reading (missing or unreadable)");
    in.read(old, sizeof old);
    if (in.gcount() < static_cast<std::streamsize>(kDatasetUserBlock) ||
        std::strncmp(old, kChecksumTag, std::strlen(kChecksumTag)) != 0)
      return false;
  }
  WriteDatasetChecksum(path, path);
  return true;
}

}  // namespace mimicpool
