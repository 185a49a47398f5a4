// Motion datasets as HDF5 files (schema: docs/motion_format.md).
#pragma once

#include <functional>
#include <string>

#include "motion_data/motion_clip.h"

namespace mimicpool {

// Writes the dataset atomically (temporary file renamed at the end): an interrupted write never leaves a
// partial file at `path`. Validates every clip's shape first. Throws Error naming the file on failure.
void WriteDataset(const std::string& path, const MotionDataset& dataset);

// Reads a dataset. Errors name the file and the clip or field: missing file, not an HDF5 file, truncated
// file, missing or mis-shaped datasets, unsupported format version.
MotionDataset ReadDataset(const std::string& path);

// The same, one clip at a time (a large dataset is never all in memory): `on_header` gets the dataset without its
// clips and how many the file holds, then `on_clip` each clip in the file's order.
using DatasetHeaderFn = std::function<void(const MotionDataset& header, size_t num_clips)>;
using DatasetClipFn = std::function<void(MotionClip&& clip)>;
void ReadDatasetClips(const std::string& path, const DatasetHeaderFn& on_header, const DatasetClipFn& on_clip);

// Files mimicpool writes carry a checksum of their bytes (in the HDF5 user block), checked before libhdf5
// parses them. A file edited in place by another HDF5 program (h5py) fails that check; this accepts the
// edit: it writes the checksum of the file as it is now (`motion restamp` then reads it to show it loads).
// A file without mimicpool's user block is left as it is (returns false).
bool RestampDataset(const std::string& path);

}  // namespace mimicpool
