// The description written beside an exported policy (policy.json, format "mimicpool-policy" version 1), read
// and checked without LibTorch: what a deployment, `eval --policy policy.pt` and a sim2sim check need to know
// before they run the module. The fields are those trainer/torch/export.cc writes (README: export).
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

struct PolicyObsTerm {
  std::string name;
  int offset = 0, size = 0;  // floats, within the observation vector
  double scale = 1.0;
};

struct PolicySpec {
  int format_version = 0;
  std::string task, robot, observation_group;
  std::vector<std::string> joint_names;
  std::vector<double> default_pose;  // rad, robot joint order
  double action_scale = 0;
  // "default": q* = default_pose + action_scale * action; "reference": q* = the fed reference frame's joint
  // angles + action_scale * action (files of older exports have no field: "default").
  std::string action_base = "default";
  // The reference yaw rate the policy was trained on: "root" (the root frame's z, TWIST's) or "world" (files
  // of older exports have no field: "world").
  std::string yaw_rate_frame = "world";
  double action_lead_s = 0;  // s: the reference frame of the action base is this much after the step's end
  double action_clip = 0;                    // actions are clipped to +-action_clip (policy units); 0 = no clip
  std::vector<std::string> fixed_joints;     // held at the default pose: their actions are zeroed
  std::vector<double> kp, kd, torque_limit;  // N m/rad, N m s/rad, N m; one per joint
  // The Gaussian policy's std per action (policy units): what a student's KL term needs of an exported
  // teacher; empty in files of older exports.
  std::vector<double> action_std;
  double control_period_s = 0, physics_timestep_s = 0;
  std::string quaternion_convention;  // "wxyz" (MuJoCo's, w first)
  int obs_dim = 0;                    // floats the module reads per row
  std::vector<PolicyObsTerm> obs_terms;
  int Offset(const std::string& term) const;  // -1 if absent
  std::string config_toml;      // the resolved training config (rebuilds the task)
  std::string module_checksum;  // FNV-1a 64 of the module's bytes (hex); "" in files of older exports
};

// Parses and checks policy.json text. Every problem is an Error naming `source`, the field and what was
// expected (a missing key, a wrong type, per-joint arrays of another length, terms that do not tile the
// observation, non-positive periods).
PolicySpec ParsePolicySpec(const std::string& text, const std::string& source);

PolicySpec ReadPolicySpec(const std::string& path);

}  // namespace mimicpool
