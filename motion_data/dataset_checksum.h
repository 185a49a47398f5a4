// The checksum of a motion dataset file: the HDF5 user block (its first 512 bytes, which HDF5 and h5py skip)
// holds one line "mimicpool-motion fnv1a64 <16 hex digits> <size>\n", the FNV-1a 64 checksum and size of every
// byte after it. It is checked before libhdf5 parses anything: libhdf5 1.10 loops or overruns memory on some
// damaged files (docs/reliability.md), so damage must be caught before it reads them.
#pragma once

#include <cstddef>
#include <string>

namespace mimicpool {

constexpr size_t kDatasetUserBlock = 512;

// Writes the checksum line into `file` (a finished HDF5 file made with a kDatasetUserBlock user block);
// errors name `path`, the file's final name.
void WriteDatasetChecksum(const std::string& file, const std::string& path);

// Throws a clear Error if `path` carries a checksum line that is unreadable or does not match its bytes
// (truncated, damaged). Files without one (written by h5py, or by mimicpool before the checksum) pass.
void VerifyDatasetChecksum(const std::string& path);

}  // namespace mimicpool
