#include "trainer/deploy/policy_spec.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {
namespace {

using nlohmann::json;

const json& Field(const json& j, const std::string& key, json::value_t type, const char* expected,
                  const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end()) throw Error(where + ": missing field '" + key + "' (" + expected + ")");
  const bool number = type == json::value_t::number_float;
  if (number ? !it->is_number() : it->type() != type)
    throw Error(where + ": field '" + key + "' must be " + expected + ", got " + it->type_name());
  return *it;
}

double Number(const json& j, const std::string& key, const std::string& where, bool positive) {
  const double v = Field(j, key, json::value_t::number_float, "a number", where).get<double>();
  if (!std::isfinite(v) || (positive && v <= 0))
    throw Error(where + ": field '" + key + "' must be a " + (positive ? "positive " : "") + "finite number, got " +
                std::to_string(v));
  return v;
}

std::string Text(const json& j, const std::string& key, const std::string& where) {
  return Field(j, key, json::value_t::string, "a string", where).get<std::string>();
}

int Whole(const json& j, const std::string& key, const std::string& where, int min) {
  const json& v = Field(j, key, json::value_t::number_float, "a whole number", where);
  if (!v.is_number_integer() || v.get<int64_t>() < min || v.get<int64_t>() > (1 << 24))
    throw Error(where + ": field '" + key + "' must be a whole number in [" + std::to_string(min) + ", 2^24], got " +
                v.dump());
  return static_cast<int>(v.get<int64_t>());
}

std::vector<double> Numbers(const json& j, const std::string& key, size_t size, const std::string& where) {
  const json& a = Field(j, key, json::value_t::array, "an array of numbers", where);
  if (a.size() != size)
    throw Error(where + ": field '" + key + "' has " + std::to_string(a.size()) + " values, expected " +
                std::to_string(size) + " (one per joint of joint_names)");
  std::vector<double> out;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number() || !std::isfinite(a[i].get<double>()))
      throw Error(where + ": field '" + key + "'[" + std::to_string(i) + "] must be a finite number, got " +
                  a[i].dump());
    out.push_back(a[i].get<double>());
  }
  return out;
}

// What the file is: its format and version, the task, the robot and the observation group.
void ReadIdentity(const json& j, const std::string& source, PolicySpec* s) {
  const std::string format = Text(j, "format", source);
  if (format != "mimicpool-policy")
    throw Error(source + ": field 'format' is '" + format + "', expected 'mimicpool-policy'");
  s->format_version = Whole(j, "format_version", source, 1);
  if (s->format_version != 1)
    throw Error(source + ": format_version " + std::to_string(s->format_version) +
                " is newer than this mimicpool reads (1)");
  // Exports from before the task interface carry no "task": they are all tracking policies.
  s->task = j.contains("task") ? Text(j, "task", source) : "tracking";
  s->robot = Text(j, "robot", source);
  s->observation_group = Text(j, "observation_group", source);
}

// joint_names: the joint order of every per-joint field.
void ReadJointNames(const json& j, const std::string& source, PolicySpec* s) {
  const json& names = Field(j, "joint_names", json::value_t::array, "an array of joint names", source);
  if (names.empty()) throw Error(source + ": field 'joint_names' is empty");
  for (size_t i = 0; i < names.size(); ++i) {
    if (!names[i].is_string() || names[i].get<std::string>().empty())
      throw Error(source + ": joint_names[" + std::to_string(i) + "] must be a non-empty string, got " +
                  names[i].dump());
    s->joint_names.push_back(names[i].get<std::string>());
  }
}

// How an action becomes joint targets: the default pose, scale, clip, base and lead, the fixed joints (with the
// yaw rate's frame, read among them).
void ReadActions(const json& j, const std::string& source, PolicySpec* s) {
  const size_t n = s->joint_names.size();
  s->default_pose = Numbers(j, "default_pose", n, source);
  s->action_scale = Number(j, "action_scale", source, true);
  if (j.contains("action_clip")) s->action_clip = Number(j, "action_clip", source, true);
  if (j.contains("action_base")) {
    s->action_base = Text(j, "action_base", source);
    if (s->action_base != "default" && s->action_base != "reference")
      throw Error(source + ": field 'action_base' must be \"default\" or \"reference\", got \"" + s->action_base +
                  "\"");
  }
  if (j.contains("yaw_rate_frame")) {
    s->yaw_rate_frame = Text(j, "yaw_rate_frame", source);
    if (s->yaw_rate_frame != "root" && s->yaw_rate_frame != "world")
      throw Error(source + ": field 'yaw_rate_frame' must be \"root\" or \"world\", got \"" + s->yaw_rate_frame +
                  "\"");
  }
  if (j.contains("action_lead_s")) {
    s->action_lead_s = Number(j, "action_lead_s", source, false);
    if (s->action_lead_s < 0) throw Error(source + ": field 'action_lead_s' must be seconds >= 0");
  }
  if (j.contains("fixed_joints")) {
    const json& fixed = Field(j, "fixed_joints", json::value_t::array, "an array of joint names", source);
    for (size_t i = 0; i < fixed.size(); ++i) {
      const std::string name = fixed[i].is_string() ? fixed[i].get<std::string>() : "";
      if (std::find(s->joint_names.begin(), s->joint_names.end(), name) == s->joint_names.end())
        throw Error(source + ": fixed_joints[" + std::to_string(i) + "] must name a joint of joint_names, got " +
                    fixed[i].dump());
      s->fixed_joints.push_back(name);
    }
  }
}

// The PD servo and the policy's std per joint, the control and physics periods, the quaternion convention.
void ReadDrive(const json& j, const std::string& source, PolicySpec* s) {
  const size_t n = s->joint_names.size();
  s->kp = Numbers(j, "kp", n, source);
  s->kd = Numbers(j, "kd", n, source);
  s->torque_limit = Numbers(j, "torque_limit", n, source);
  if (j.contains("action_std")) {
    // One per action: the module's outputs (every joint for tracking, the legs for AMO's lower policy).
    const size_t actions = j["action_std"].is_array() ? j["action_std"].size() : 0;
    s->action_std = Numbers(j, "action_std", actions, source);
    if (s->action_std.empty()) throw Error(source + ": field 'action_std' is empty, expected one std per action");
    for (size_t i = 0; i < actions; ++i)
      if (!(s->action_std[i] > 0))
        throw Error(source + ": action_std[" + std::to_string(i) + "] must be > 0, got " +
                    std::to_string(s->action_std[i]));
  }
  s->control_period_s = Number(j, "control_period_s", source, true);
  s->physics_timestep_s = Number(j, "physics_timestep_s", source, true);
  if (s->physics_timestep_s > s->control_period_s)
    throw Error(source + ": physics_timestep_s " + std::to_string(s->physics_timestep_s) +
                " is longer than control_period_s " + std::to_string(s->control_period_s));
  s->quaternion_convention = Text(j, "quaternion_convention", source);
  if (s->quaternion_convention != "wxyz")
    throw Error(source + ": quaternion_convention '" + s->quaternion_convention + "', expected 'wxyz' (w first)");
}

// observation: its size and its terms, which tile it in order.
void ReadObservationLayout(const json& j, const std::string& source, PolicySpec* s) {
  const std::string where = source + ": observation";
  const json& obs = Field(j, "observation", json::value_t::object, "an object (the observation layout)", source);
  s->obs_dim = Whole(obs, "dim", where, 1);
  const json& terms = Field(obs, "terms", json::value_t::array, "an array of terms", where);
  int next = 0;
  for (size_t i = 0; i < terms.size(); ++i) {
    const std::string at = where + ".terms[" + std::to_string(i) + "]";
    if (!terms[i].is_object()) throw Error(at + ": expected an object {name, offset, size, scale}");
    PolicyObsTerm t;
    t.name = Text(terms[i], "name", at);
    t.offset = Whole(terms[i], "offset", at, 0);
    t.size = Whole(terms[i], "size", at, 1);
    t.scale = Number(terms[i], "scale", at, false);
    if (t.offset != next)
      throw Error(at + " ('" + t.name + "'): offset " + std::to_string(t.offset) + ", expected " +
                  std::to_string(next) + " (terms tile the observation in order)");
    next += t.size;
    s->obs_terms.push_back(t);
  }
  if (next != s->obs_dim)
    throw Error(where + ": the terms cover " + std::to_string(next) + " floats, 'dim' says " +
                std::to_string(s->obs_dim));
}

// Where the policy came from: the training config and the module's checksum.
void ReadProvenance(const json& j, const std::string& source, PolicySpec* s) {
  s->config_toml = Text(j, "config_toml", source);
  if (j.contains("policy_pt_fnv1a64")) {
    s->module_checksum = Text(j, "policy_pt_fnv1a64", source);
    if (s->module_checksum.size() != 16 ||
        s->module_checksum.find_first_not_of("0123456789abcdef") != std::string::npos)
      throw Error(source + ": field 'policy_pt_fnv1a64' must be 16 hexadecimal digits, got '" +
                  s->module_checksum.substr(0, 40) + "'");
  }
}

}  // namespace

PolicySpec ParsePolicySpec(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error(source + ": not JSON (" + e.what() + ")");
  }
  if (!j.is_object()) throw Error(source + ": expected a JSON object (a mimicpool policy description)");
  PolicySpec s;
  ReadIdentity(j, source, &s);
  ReadJointNames(j, source, &s);
  ReadActions(j, source, &s);
  ReadDrive(j, source, &s);
  ReadObservationLayout(j, source, &s);
  ReadProvenance(j, source, &s);
  return s;
}

int PolicySpec::Offset(const std::string& term) const {
  for (const PolicyObsTerm& t : obs_terms)
    if (t.name == term) return t.offset;
  return -1;
}

PolicySpec ReadPolicySpec(const std::string& path) { return ParsePolicySpec(ReadText(path), path); }

}  // namespace mimicpool
