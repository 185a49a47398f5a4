// A 64-bit FNV-1a checksum: detects damaged or truncated files (not an adversary's edits) before a
// third-party parser (libhdf5, LibTorch's zip reader) reads them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace mimicpool {

constexpr uint64_t kChecksumSeed = 0xcbf29ce484222325ull;

// Continues `h` over `size` bytes (start with kChecksumSeed).
inline uint64_t ChecksumBytes(const void* data, size_t size, uint64_t h = kChecksumSeed) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  return h;
}

// The checksum as 16 lowercase hexadecimal digits.
inline std::string ChecksumHex(const void* data, size_t size) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(ChecksumBytes(data, size)));
  return text;
}

}  // namespace mimicpool
