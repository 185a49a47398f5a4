// The teleoperation reference on the wire, in the forms TWIST's and TWIST2's high-level servers write to Redis
// every control step (REFERENCE.md, "TWIST's wire format in detail"), and mimicpool's own:
// - "twist" (33 floats, key `action_mimic_g1`, TWIST's deploy_real/server_high_level_motion_lib.py): root
//   height (m), roll, pitch, yaw (rad, ZYX; yaw absolute in the world), root linear velocity in the root frame
//   (3, m/s), yaw rate (rad/s: the z of the root's angular velocity in the root frame), 25 joint angles (rad:
//   12 legs, 3 waist, per arm shoulder pitch/roll/yaw, elbow, wrist roll).
// - "twist-no-wrist-roll" (31 floats: TWIST's `g1_without_wrist_roll`): the same 8, then the 23 joints
//   without the two wrist rolls.
// - "twist2" (35 floats, key `action_body_unitree_g1_with_hands`, TWIST2's server_motion_lib.py): root
//   velocity x, y in the root frame (m/s), root height (m), roll, pitch, yaw rate (root frame), the 29 joints
//   in the G1's order. No yaw and no vertical velocity: the caller supplies the yaw (serve integrates the yaw
//   rate), the vertical velocity is 0.
// - "full" (8 + J floats): the 8 root values of "twist", then every joint of the policy in its order (carries
//   the wrist pitch and yaw TWIST leaves out).
// Joints a form does not send take the default pose.
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/tracking/reference_frame.h"

namespace mimicpool {

constexpr int kMimicRootDim = 8;
constexpr int kTwistMimicJoints = 25;
constexpr int kG1BodyJoints = 29;
// The G1's 29 body joints in Unitree's order (TWIST2's body stream).
extern const char* const kG1BodyJointNames[kG1BodyJoints];
// The G1 joints TWIST sends, in its order: the 29 without the wrist pitch and yaw.
const std::vector<std::string>& TwistMimicJointNames();

enum class MimicForm { kTwist, kTwistNoWristRoll, kTwist2, kFull };
const char* MimicFormName(MimicForm form);
// "twist", "twist-no-wrist-roll", "twist2" or "full"; an Error names `source` and the choices.
MimicForm ParseMimicForm(const std::string& name, const std::string& source);

// Parses a flat JSON array of numbers (what json.dumps of a list of floats writes). An Error names
// `source` and what is wrong: not an array, a value that is not a number, NaN or infinity, too many values.
std::vector<double> ParseMimicJson(const std::string& text, const std::string& source);

// Between mimic vectors and the policy's reference frames.
class MimicCodec {
 public:
  // `joint_names` and `default_pose` of the policy (policy.json); every TWIST joint must be among them.
  MimicCodec(const std::vector<std::string>& joint_names, const std::vector<double>& default_pose);
  // A frame from TWIST's stream (`twist2` false: 33, 31 or 8 + J values, told apart by their count) or from
  // TWIST2's body stream (`twist2`: 35 values; the frame's yaw is left as it was). The world-frame yaw rate
  // the wire does not carry is estimated as cos(roll) cos(pitch) x the root-frame one (exact for a rotation
  // about the root's z). Returns the form read; an Error names `source` when the count fits no form.
  MimicForm ToFrame(const std::vector<double>& values, bool twist2, const std::string& source,
                    ReferenceFrame* frame) const;
  std::vector<double> FromFrame(const ReferenceFrame& frame, MimicForm form) const;
  int Size(MimicForm form) const;

 private:
  std::vector<double> default_pose_;
  std::vector<int> twist_to_policy_;  // per TWIST joint, its index in the policy's joints
  std::vector<int> g1_to_policy_;     // per G1 body joint, its index (empty: the policy lacks one)
};

// A JSON array of numbers (shortest round-trip form), as the serve command publishes vectors.
std::string JsonArray(const double* v, size_t n);

}  // namespace mimicpool
