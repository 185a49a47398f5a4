#include "motion_data/motion_clip.h"

#include "envs/common/error.h"

namespace mimicpool {

void ValidateClipShape(const MotionClip& clip, int num_joints, const std::string& where) {
  const std::string w = where + ": clip '" + clip.name + "': ";
  const size_t n = clip.root_pos.size() / 3;
  if (clip.root_pos.size() % 3 != 0) throw Error(w + "root_pos must have 3 columns");
  if (n < 2) throw Error(w + "expected at least 2 frames, got " + std::to_string(n));
  if (clip.root_quat.size() != 4 * n)
    throw Error(w + "root_quat has " + std::to_string(clip.root_quat.size() / 4) + " rows, root_pos has " +
                std::to_string(n));
  if (clip.joint_pos.size() != static_cast<size_t>(num_joints) * n)
    throw Error(w + "joint_pos must be (" + std::to_string(n) + ", " + std::to_string(num_joints) + "), got " +
                std::to_string(clip.joint_pos.size()) + " values");
  if (!(clip.fps > 0)) throw Error(w + "fps must be > 0, got " + std::to_string(clip.fps));
  if (!(clip.weight >= 0)) throw Error(w + "weight must be >= 0, got " + std::to_string(clip.weight));
}

void CheckDatasetRobot(const MotionDataset& dataset, const std::string& robot_name,
                       const std::vector<std::string>& joint_names, const std::string& where) {
  if (dataset.robot != robot_name)
    throw Error(where + ": the dataset is for robot '" + dataset.robot + "', not '" + robot_name + "'");
  if (dataset.joint_names != joint_names) {
    std::string detail = "expected " + std::to_string(joint_names.size()) + " joints, dataset has " +
                         std::to_string(dataset.joint_names.size());
    for (size_t i = 0; i < std::min(joint_names.size(), dataset.joint_names.size()); ++i)
      if (joint_names[i] != dataset.joint_names[i]) {
        detail = "joint " + std::to_string(i) + " is '" + dataset.joint_names[i] + "', expected '" + joint_names[i] + "'";
        break;
      }
    throw Error(where + ": the dataset's joint order differs from the robot's (" + detail + ")");
  }
}

}  // namespace mimicpool
