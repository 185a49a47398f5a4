// The description written beside an exported policy (policy.json, format "mimicpool-policy" version 1), written
// and read here without LibTorch: what a deployment, `eval --policy policy.pt` and a sim2sim check need to know
// before they run the module. trainer/torch/export.cc fills it (README: export).
#pragma once

#include <string>
#include <vector>

#include "envs/tasks/policy_fields.h"

namespace mimicpool {

// The task's fields (inherited) plus the robot's and the export's. Files of older exports lack some task
// fields: action_base reads "default", yaw_rate_frame "world" (TaskPolicyFields' defaults).
struct PolicySpec : TaskPolicyFields {
  std::string format = "mimicpool-policy";
  int format_version = 1;
  std::string task, robot, observation_group;
  int iteration = 0;  // the training iteration exported
  std::vector<std::string> joint_names;
  std::vector<double> default_pose;  // rad, robot joint order
  double action_scale = 0;
  std::vector<double> kp, kd, torque_limit;  // N m/rad, N m s/rad, N m; one per joint
  // The Gaussian policy's std per action (policy units): what a student's KL term needs of an exported
  // teacher; empty in files of older exports.
  std::vector<double> action_std;
  double control_period_s = 0, physics_timestep_s = 0;
  std::string quaternion_convention;  // "wxyz" (MuJoCo's, w first)
  std::string config_toml;      // the resolved training config (rebuilds the task)
  std::string module_checksum;  // FNV-1a 64 of the module's bytes (hex); "" in files of older exports

  int Offset(const std::string& term) const;  // of an observation term; -1 if absent
};

// Parses and checks policy.json text. Every problem is an Error naming `source`, the field and what was
// expected (a missing key, a wrong type, per-joint arrays of another length, terms that do not tile the
// observation, non-positive periods).
PolicySpec ParsePolicySpec(const std::string& text, const std::string& source);

PolicySpec ReadPolicySpec(const std::string& path);

// policy.json's text for `spec` (what ParsePolicySpec reads back): keys sorted, two-space indent. Optional task
// fields are written only when set (the six of `tracks_reference` only with it).
std::string PolicyJson(const PolicySpec& spec);

}  // namespace mimicpool
