// The deployment runtime: an exported student (policy.pt + policy.json) turned into a controller that maps
// (proprioception, reference frame) to joint position targets, outside the trainer. It keeps the
// observation's proprioception history and last action exactly as policy.json describes them and links
// LibTorch's TorchScript interpreter and MuJoCo's math only: no env pool, no PPO, no training code.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "envs/tasks/tracking/reference_frame.h"
#include "trainer/deploy/policy_spec.h"

namespace mimicpool {

// What the robot measures at one control step.
struct Proprioception {
  double root_quat[4] = {1, 0, 0, 0};  // root orientation, w first (MuJoCo's order); world frame
  double ang_vel_b[3] = {0, 0, 0};     // rad/s, root angular velocity in the root frame (the IMU's gyro)
  std::vector<double> q, qd;           // rad, rad/s; policy.json's joint order
};

class PolicyRuntime {
 public:
  // Loads `policy_pt` and the policy.json beside it; checks the module against the description (checksum,
  // input and output sizes) and that every observation term is one a deployment can feed.
  static std::unique_ptr<PolicyRuntime> Load(const std::string& policy_pt, int threads = 1);
  ~PolicyRuntime();

  const PolicySpec& spec() const { return spec_; }
  int num_joints() const { return static_cast<int>(spec_.joint_names.size()); }
  // A new episode: the last action is zero and the next Act fills the history with its frame.
  void Reset();
  // One control step: builds the observation, runs the module, processes the action (non-finite -> 0,
  // clipped to +-action_clip, fixed joints 0) and returns the joint targets
  // default_pose (or, with action_base "reference", ref.q) + action_scale * action (rad, policy.json's
  // joint order). Throws an Error when an input has the wrong size or a non-finite value (the caller
  // decides what is safe).
  const std::vector<double>& Act(const Proprioception& p, const ReferenceFrame& ref);
  const std::vector<double>& action() const { return action_; }   // the processed action (policy units)
  const std::vector<float>& observation() const { return obs_; }  // the last observation row fed
  const std::vector<double>& targets() const { return targets_; }

 private:
  struct Module;
  PolicyRuntime() = default;
  void WriteObservation(const Proprioception& p, const ReferenceFrame& ref);

  PolicySpec spec_;
  std::unique_ptr<Module> module_;
  std::vector<float> obs_;
  std::vector<double> action_, targets_, scratch_;
  std::vector<float> history_;  // proprio frames as fed, oldest first
  std::vector<char> fixed_;
  int proprio_offset_ = -1, proprio_dim_ = 0, history_offset_ = -1;
  bool fill_history_ = true;
};

}  // namespace mimicpool
