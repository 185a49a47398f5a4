// Import of the G1 CSV layout (Unitree's retargeted LAFAN1 and others): no header, one row per frame,
// 36 numbers: root x y z (m, z up), root quaternion x y z w (**w last**), 29 joint angles (rad) in the
// G1 joint order. Converted to mimicpool's w-first convention here, at the file boundary.
#pragma once

#include <string>
#include <vector>

#include "motion_data/motion_clip.h"

namespace mimicpool {

// Reads one CSV file. Errors name the file, the line and what was wrong (column count, text where a
// number should be, an empty file, non-finite values are kept for `motion check` to report).
MotionClip ReadG1Csv(const std::string& path, double fps, int num_joints);

// Expands files and folders (recursively, sorted) into the files with the given extension.
std::vector<std::string> ExpandInputs(const std::vector<std::string>& inputs, const std::string& extension);

}  // namespace mimicpool
