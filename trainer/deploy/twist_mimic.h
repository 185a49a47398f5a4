// TWIST's teleoperation reference, as its high-level motion server writes it to Redis every control step
// (key `action_mimic_g1`, TWIST's deploy_real/server_high_level_motion_lib.py, `build_mimic_obs`): a JSON
// list of 33 floats [root height (m), roll, pitch, yaw (rad), root linear velocity in the root frame (3,
// m/s), root yaw rate (rad/s), 25 joint angles (rad): 12 legs, 3 waist, per arm shoulder pitch/roll/yaw,
// elbow, wrist roll]. mimicpool also reads the same 8 root values followed by all of the policy's joints
// (8 + J floats, policy.json's order), which carries the wrist pitch and yaw TWIST leaves out.
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/tracking/reference_frame.h"

namespace mimicpool {

constexpr int kMimicRootDim = 8;
constexpr int kTwistMimicJoints = 25;
// The G1 joints TWIST sends, in its order.
extern const char* const kTwistMimicJointNames[kTwistMimicJoints];

// Parses a flat JSON array of numbers (what json.dumps of a list of floats writes). An Error names
// `source` and what is wrong: not an array, a value that is not a number, NaN or infinity, too many values.
std::vector<double> ParseMimicJson(const std::string& text, const std::string& source);

// Between mimic vectors and the policy's reference frames.
class MimicCodec {
 public:
  // `joint_names` and `default_pose` of the policy (policy.json); every TWIST joint must be among them.
  MimicCodec(const std::vector<std::string>& joint_names, const std::vector<double>& default_pose);
  // A frame from 33 (TWIST) or 8 + J (mimicpool) values; joints TWIST does not send take the default pose.
  // An Error names `source` when the count is neither.
  void ToFrame(const std::vector<double>& values, const std::string& source, ReferenceFrame* frame) const;
  // TWIST's 33 values, or with `all_joints` the 8 + J form.
  std::vector<double> FromFrame(const ReferenceFrame& frame, bool all_joints) const;
  int full_size() const { return kMimicRootDim + static_cast<int>(default_pose_.size()); }

 private:
  std::vector<double> default_pose_;
  std::vector<int> twist_to_policy_;  // per TWIST joint, its index in the policy's joints
};

// A JSON array of numbers (shortest round-trip form), as the serve command publishes vectors.
std::string JsonArray(const double* v, size_t n);

}  // namespace mimicpool
