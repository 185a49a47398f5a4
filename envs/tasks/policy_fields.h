// What a task says about a policy exported from it (its part of policy.json, which
// trainer/deploy/policy_spec.h writes and reads): what an action means, how the observation group is fed, the
// criterion its evaluation figures are measured with. Plain data: no JSON, no LibTorch.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace mimicpool {

// A term of the observation vector.
struct PolicyObsTerm {
  std::string name;
  int offset = 0, size = 0;  // floats, within the observation vector
  double scale = 1.0;
  double noise = 0.0;  // sensor noise in training (uniform +-, before scaling); 0 in a group without noise
  std::string what;    // one line on the value
  bool operator==(const PolicyObsTerm& o) const {
    return name == o.name && offset == o.offset && size == o.size && scale == o.scale && noise == o.noise &&
           what == o.what;
  }
};

struct TaskPolicyFields {
  std::string action;      // what an action means, in words
  double action_clip = 0;  // actions are clipped to +-action_clip (policy units); 0 = no clip
  // Tasks that track a reference write the six fields below (`tracks_reference`); a description without them
  // means these defaults.
  bool tracks_reference = false;
  // "default": q* = default_pose + action_scale * action; "reference": q* = the fed reference frame's joint
  // angles + action_scale * action.
  std::string action_base = "default";
  double action_lead_s = 0;  // s: the reference frame of the action base is this much after the step's end
  std::vector<std::string> fixed_joints;  // held at the default pose: their actions are zeroed
  std::vector<int> future_steps;          // policy steps ahead of the fed future reference frames
  // The reference yaw rate's frame: "root" (the root frame's z, TWIST's) or "world".
  std::string yaw_rate_frame = "world";
  std::vector<std::string> key_points;    // the tracked points (body or site names)
  std::optional<std::string> amo_module;  // AMO: the frozen module's file ("" = without one)
  // Evaluation: an episode fails once the mean body-position error exceeds this (m, H2O's criterion).
  std::optional<double> eval_failure_distance_m;
  // The observation group: floats per row, sensor noise on or off, the terms in order, how history is kept.
  int obs_dim = 0;
  bool obs_noisy = false;
  std::vector<PolicyObsTerm> obs_terms;
  std::optional<std::string> obs_history;
};

}  // namespace mimicpool
