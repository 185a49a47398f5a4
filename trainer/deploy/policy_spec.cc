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

std::vector<int> Wholes(const json& j, const std::string& key, const std::string& where, int min) {
  const json& a = Field(j, key, json::value_t::array, "an array of whole numbers", where);
  std::vector<int> out;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number_integer() || a[i].get<int64_t>() < min || a[i].get<int64_t>() > (1 << 24))
      throw Error(where + ": field '" + key + "'[" + std::to_string(i) + "] must be a whole number in [" +
                  std::to_string(min) + ", 2^24], got " + a[i].dump());
    out.push_back(static_cast<int>(a[i].get<int64_t>()));
  }
  return out;
}

std::vector<std::string> Texts(const json& j, const std::string& key, const std::string& where) {
  const json& a = Field(j, key, json::value_t::array, "an array of strings", where);
  std::vector<std::string> out;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_string())
      throw Error(where + ": field '" + key + "'[" + std::to_string(i) + "] must be a string, got " + a[i].dump());
    out.push_back(a[i].get<std::string>());
  }
  return out;
}

// What the file is: its format and version, the task, the robot, the iteration and the observation group.
void ReadIdentity(const json& j, const std::string& source, PolicySpec* s) {
  const std::string format = Text(j, "format", source);
  if (format != "mimicpool-policy")
    throw Error(source + ": field 'format' is '" + format + "', expected 'mimicpool-policy'");
  s->format = format;
  s->format_version = Whole(j, "format_version", source, 1);
  if (s->format_version != 1)
    throw Error(source + ": format_version " + std::to_string(s->format_version) +
                " is newer than this mimicpool reads (1)");
  // Exports from before the task interface carry no "task": they are all tracking policies.
  s->task = j.contains("task") ? Text(j, "task", source) : "tracking";
  s->robot = Text(j, "robot", source);
  if (j.contains("iteration")) s->iteration = Whole(j, "iteration", source, 0);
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

// How an action becomes joint targets: its meaning, the default pose, scale, clip, base and lead, the fixed
// joints (with the yaw rate's frame, read among them).
void ReadActions(const json& j, const std::string& source, PolicySpec* s) {
  const size_t n = s->joint_names.size();
  if (j.contains("action")) s->action = Text(j, "action", source);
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

// What a tracking task feeds besides the action's fields (future frames, key points), AMO's module and the
// evaluation's failure criterion.
void ReadTaskExtras(const json& j, const std::string& source, PolicySpec* s) {
  if (j.contains("future_steps")) s->future_steps = Wholes(j, "future_steps", source, 1);
  if (j.contains("key_points")) s->key_points = Texts(j, "key_points", source);
  for (const char* key : {"action_base", "action_lead_s", "fixed_joints", "future_steps", "yaw_rate_frame",
                          "key_points"})
    if (j.contains(key)) s->tracks_reference = true;
  if (j.contains("amo_module")) s->amo_module = Text(j, "amo_module", source);
  if (j.contains("eval_failure_distance_m"))
    s->eval_failure_distance_m = Number(j, "eval_failure_distance_m", source, true);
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

// observation: its size, its sensor noise, its terms (which tile it in order), how its history is kept.
void ReadObservationLayout(const json& j, const std::string& source, PolicySpec* s) {
  const std::string where = source + ": observation";
  const json& obs = Field(j, "observation", json::value_t::object, "an object (the observation layout)", source);
  s->obs_dim = Whole(obs, "dim", where, 1);
  if (obs.contains("noisy"))
    s->obs_noisy = Field(obs, "noisy", json::value_t::boolean, "true or false", where).get<bool>();
  if (obs.contains("history")) s->obs_history = Text(obs, "history", where);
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
    if (terms[i].contains("noise")) t.noise = Number(terms[i], "noise", at, false);
    if (terms[i].contains("what")) t.what = Text(terms[i], "what", at);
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

// The task's part of policy.json: the action's meaning and clip, the reference feed's fields, AMO's module,
// the evaluation's failure criterion, the observation layout.
void WriteTaskFields(const TaskPolicyFields& f, json* j) {
  json& o = *j;
  o["action"] = f.action;
  o["action_clip"] = f.action_clip;
  if (f.tracks_reference) {
    o["action_base"] = f.action_base;
    o["action_lead_s"] = f.action_lead_s;
    o["fixed_joints"] = f.fixed_joints;
    o["future_steps"] = f.future_steps;
    o["yaw_rate_frame"] = f.yaw_rate_frame;
    o["key_points"] = f.key_points;
  }
  if (f.amo_module) o["amo_module"] = *f.amo_module;
  if (f.eval_failure_distance_m) o["eval_failure_distance_m"] = *f.eval_failure_distance_m;
  json obs;
  obs["dim"] = f.obs_dim;
  obs["noisy"] = f.obs_noisy;
  for (const PolicyObsTerm& t : f.obs_terms)
    obs["terms"].push_back({{"name", t.name},
                            {"offset", t.offset},
                            {"size", t.size},
                            {"scale", t.scale},
                            {"noise", t.noise},
                            {"what", t.what}});
  if (f.obs_history) obs["history"] = *f.obs_history;
  o["observation"] = obs;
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
  ReadTaskExtras(j, source, &s);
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

std::string PolicyJson(const PolicySpec& s) {
  json j;
  j["format"] = s.format;
  j["format_version"] = s.format_version;
  j["task"] = s.task;
  j["robot"] = s.robot;
  j["iteration"] = s.iteration;
  j["joint_names"] = s.joint_names;
  j["default_pose"] = s.default_pose;
  j["action_scale"] = s.action_scale;
  j["kp"] = s.kp;
  j["kd"] = s.kd;
  j["torque_limit"] = s.torque_limit;
  j["action_std"] = s.action_std;  // the Gaussian's; a student distilled from this export reads it
  j["control_period_s"] = s.control_period_s;
  j["physics_timestep_s"] = s.physics_timestep_s;
  j["observation_group"] = s.observation_group;
  j["quaternion_convention"] = s.quaternion_convention;
  WriteTaskFields(s, &j);
  j["config_toml"] = s.config_toml;
  j["policy_pt_fnv1a64"] = s.module_checksum;
  return j.dump(2);
}

}  // namespace mimicpool
