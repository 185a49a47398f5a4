#include "envs/robot/robot_mirror.h"

#include <algorithm>

namespace mimicpool {
namespace {

std::vector<int> Indices(const std::vector<std::string>& names, const std::vector<std::string>& order) {
  std::vector<int> out;
  for (const auto& n : names) out.push_back(static_cast<int>(std::find(order.begin(), order.end(), n) - order.begin()));
  return out;
}

}  // namespace

RobotMirror MakeRobotMirror(const RobotConfig& c) {
  RobotMirror m;
  if (c.mirror_joints.empty() || !c.mirror_unusable.empty()) return m;
  const std::vector<int> joints = Indices(c.mirror_joints, c.joint_names);
  for (size_t j = 0; j < joints.size(); ++j) m.joints.Append(joints[j], static_cast<float>(c.mirror_signs[j]));
  m.key_points = Indices(c.mirror_key_points, c.key_points);
  m.feet = Indices(c.mirror_feet, c.feet);
  return m;
}

void MirrorPose(const RobotMirror& mirror, double pos[3], double quat[4], double* joints) {
  pos[1] = -pos[1];
  quat[1] = -quat[1];
  quat[3] = -quat[3];
  std::vector<double> q(joints, joints + mirror.joints.size());
  mirror.joints.Apply(q.data(), joints);
}

}  // namespace mimicpool
