// The torch-free reader and writer of policy.json (trainer/deploy/policy_spec.h): what the reader accepts and
// names, what the writer writes.
#include "trainer/deploy/policy_spec.h"

#include <gtest/gtest.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;

nlohmann::json Small() {
  return nlohmann::json::parse(ReadText(ResolveDataPath("tests/fuzz/corpus/policy_json/small.json")));
}

TEST(PolicySpec, ReadsWhatExportWritesAndOlderExports) {
  const PolicySpec s = ParsePolicySpec(Small().dump(), "p.json");
  EXPECT_EQ(s.joint_names.size(), 3u);
  EXPECT_EQ(s.obs_dim, 6);
  EXPECT_EQ(s.obs_terms[1].name, "joint_pos");
  EXPECT_EQ(s.module_checksum, "0123456789abcdef");
  // Exports from before the task interface and the module checksum: a tracking policy, no checksum.
  nlohmann::json old = Small();
  old.erase("task");
  old.erase("policy_pt_fnv1a64");
  const PolicySpec o = ParsePolicySpec(old.dump(), "old.json");
  EXPECT_EQ(o.task, "tracking");
  EXPECT_EQ(o.module_checksum, "");
  EXPECT_EQ(o.action_base, "default") << "older exports add the action to the default pose";
  nlohmann::json residual = Small();
  residual["action_base"] = "reference";
  EXPECT_EQ(ParsePolicySpec(residual.dump(), "r.json").action_base, "reference");
  residual["action_lead_s"] = 0.04;  // eval reads it; the runtime refuses it (deploy_test)
  EXPECT_DOUBLE_EQ(ParsePolicySpec(residual.dump(), "r.json").action_lead_s, 0.04);
  // The action std (what a student distilled from the export needs): older exports have none.
  EXPECT_TRUE(o.action_std.empty());
  residual["action_std"] = {0.3, 0.4, 0.5};
  EXPECT_EQ(ParsePolicySpec(residual.dump(), "r.json").action_std, (std::vector<double>{0.3, 0.4, 0.5}));
}

TEST(PolicySpec, BadFieldsAreNamedWithWhatWasExpected) {
  struct Case {
    std::function<void(nlohmann::json&)> edit;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {[](nlohmann::json& j) {
         j["kp"] = {1, 2};
       },
       "p.json: field 'kp' has 2 values, expected 3"},
      {[](nlohmann::json& j) { j.erase("joint_names"); }, "p.json: missing field 'joint_names'"},
      {[](nlohmann::json& j) { j["format"] = "other"; }, "field 'format' is 'other', expected 'mimicpool-policy'"},
      {[](nlohmann::json& j) { j["format_version"] = 2; }, "format_version 2 is newer than this mimicpool reads"},
      {[](nlohmann::json& j) { j["control_period_s"] = 0; }, "field 'control_period_s' must be a positive"},
      {[](nlohmann::json& j) { j["observation"]["dim"] = 7; }, "the terms cover 6 floats, 'dim' says 7"},
      {[](nlohmann::json& j) { j["observation"]["terms"][1]["offset"] = 4; }, "offset 4, expected 3"},
      {[](nlohmann::json& j) { j["quaternion_convention"] = "xyzw"; }, "expected 'wxyz' (w first)"},
      {[](nlohmann::json& j) { j["policy_pt_fnv1a64"] = "xyz"; }, "must be 16 hexadecimal digits"},
      {[](nlohmann::json& j) { j["action_base"] = "ref"; },
       "p.json: field 'action_base' must be \"default\" or \"reference\", got \"ref\""},
      {[](nlohmann::json& j) { j["action_lead_s"] = -0.04; }, "p.json: field 'action_lead_s' must be seconds >= 0"},
      {[](nlohmann::json& j) { j["action_std"] = nlohmann::json::array(); }, "p.json: field 'action_std' is empty"},
      {[](nlohmann::json& j) { j["action_std"] = "0.3"; },
       "p.json: field 'action_std' must be an array of numbers, got string"},
      {[](nlohmann::json& j) { j["action_std"] = {0.3, 0.0, 0.5}; }, "p.json: action_std[1] must be > 0, got 0"},
  };
  for (const Case& c : cases) {
    nlohmann::json j = Small();
    c.edit(j);
    const std::string err = ErrorOf([&] { ParsePolicySpec(j.dump(), "p.json"); });
    EXPECT_NE(err.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in: " << err;
  }
  EXPECT_NE(ErrorOf([&] { ParsePolicySpec("{not json", "p.json"); }).find("p.json: not JSON"), std::string::npos);
}

// A description with every field set (a tracking policy's, plus AMO's module).
PolicySpec Full() {
  PolicySpec s;
  s.task = "tracking";
  s.robot = "g1";
  s.iteration = 42;
  s.observation_group = "student";
  s.joint_names = {"a", "b", "c"};
  s.default_pose = {0.0, 0.1, -0.1};
  s.action_scale = 0.25;
  s.kp = {100.0, 100.0, 40.0};
  s.kd = {2.0, 2.0, 1.0};
  s.torque_limit = {88.0, 88.0, 25.0};
  s.action_std = {0.3, 0.4, 0.5};
  s.control_period_s = 0.02;
  s.physics_timestep_s = 0.005;
  s.quaternion_convention = "wxyz";
  s.config_toml = "[task]\nname = \"tracking\"\n";
  s.module_checksum = "0123456789abcdef";
  s.action = "joint targets q* = the reference joint angles + action_scale * action";
  s.action_clip = 10.0;
  s.tracks_reference = true;
  s.action_base = "reference";
  s.action_lead_s = 0.04;
  s.fixed_joints = {"c"};
  s.future_steps = {1, 5, 20};
  s.yaw_rate_frame = "root";
  s.key_points = {"pelvis", "left_hand"};
  s.amo_module = "module.h5";
  s.eval_failure_distance_m = 0.5;
  s.obs_dim = 6;
  s.obs_noisy = true;
  s.obs_terms = {{"base_ang_vel", 0, 3, 0.25, 0.2, "rad/s"}, {"proprio_history", 3, 3, 1.0, 0.0, "past frames"}};
  s.obs_history = "proprio_history holds the last frame";
  return s;
}

void ExpectSameSpec(const PolicySpec& a, const PolicySpec& b) {
  EXPECT_EQ(a.format, b.format);
  EXPECT_EQ(a.format_version, b.format_version);
  EXPECT_EQ(a.task, b.task);
  EXPECT_EQ(a.robot, b.robot);
  EXPECT_EQ(a.iteration, b.iteration);
  EXPECT_EQ(a.observation_group, b.observation_group);
  EXPECT_EQ(a.joint_names, b.joint_names);
  EXPECT_EQ(a.default_pose, b.default_pose);
  EXPECT_EQ(a.action_scale, b.action_scale);
  EXPECT_EQ(a.kp, b.kp);
  EXPECT_EQ(a.kd, b.kd);
  EXPECT_EQ(a.torque_limit, b.torque_limit);
  EXPECT_EQ(a.action_std, b.action_std);
  EXPECT_EQ(a.control_period_s, b.control_period_s);
  EXPECT_EQ(a.physics_timestep_s, b.physics_timestep_s);
  EXPECT_EQ(a.quaternion_convention, b.quaternion_convention);
  EXPECT_EQ(a.config_toml, b.config_toml);
  EXPECT_EQ(a.module_checksum, b.module_checksum);
  EXPECT_EQ(a.action, b.action);
  EXPECT_EQ(a.action_clip, b.action_clip);
  EXPECT_EQ(a.tracks_reference, b.tracks_reference);
  EXPECT_EQ(a.action_base, b.action_base);
  EXPECT_EQ(a.action_lead_s, b.action_lead_s);
  EXPECT_EQ(a.fixed_joints, b.fixed_joints);
  EXPECT_EQ(a.future_steps, b.future_steps);
  EXPECT_EQ(a.yaw_rate_frame, b.yaw_rate_frame);
  EXPECT_EQ(a.key_points, b.key_points);
  EXPECT_TRUE(a.amo_module == b.amo_module);
  EXPECT_TRUE(a.eval_failure_distance_m == b.eval_failure_distance_m);
  EXPECT_EQ(a.obs_dim, b.obs_dim);
  EXPECT_EQ(a.obs_noisy, b.obs_noisy);
  EXPECT_TRUE(a.obs_history == b.obs_history);
  ASSERT_EQ(a.obs_terms.size(), b.obs_terms.size());
  for (size_t i = 0; i < a.obs_terms.size(); ++i) {
    const PolicyObsTerm &x = a.obs_terms[i], &y = b.obs_terms[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.offset, y.offset);
    EXPECT_EQ(x.size, y.size);
    EXPECT_EQ(x.scale, y.scale);
    EXPECT_EQ(x.noise, y.noise);
    EXPECT_EQ(x.what, y.what);
  }
}

TEST(PolicySpec, WhatTheWriterWritesReadsBackFieldForField) {
  const std::string text = PolicyJson(Full());
  const PolicySpec back = ParsePolicySpec(text, "p.json");
  ExpectSameSpec(back, Full());
  EXPECT_EQ(PolicyJson(back), text);
  // A task that tracks no reference (stand): none of the reference keys, and the reader's defaults.
  PolicySpec stand = Full();
  stand.tracks_reference = false;
  stand.action_base = "default";
  stand.action_lead_s = 0;
  stand.fixed_joints.clear();
  stand.future_steps.clear();
  stand.yaw_rate_frame = "world";
  stand.key_points.clear();
  stand.amo_module.reset();
  stand.eval_failure_distance_m.reset();
  stand.obs_history.reset();
  const nlohmann::json j = nlohmann::json::parse(PolicyJson(stand));
  for (const char* key : {"action_base", "action_lead_s", "fixed_joints", "future_steps", "yaw_rate_frame",
                          "key_points", "amo_module", "eval_failure_distance_m"})
    EXPECT_FALSE(j.contains(key)) << key;
  EXPECT_FALSE(j["observation"].contains("history"));
  ExpectSameSpec(ParsePolicySpec(j.dump(), "stand.json"), stand);
}

TEST(PolicySpec, TheEvaluationsFailureDistanceIsWrittenAndRead) {
  const nlohmann::json j = nlohmann::json::parse(PolicyJson(Full()));
  ASSERT_TRUE(j.contains("eval_failure_distance_m"));
  EXPECT_TRUE(j["eval_failure_distance_m"].is_number_float());
  EXPECT_DOUBLE_EQ(j["eval_failure_distance_m"].get<double>(), 0.5);
  nlohmann::json bad = j;
  bad["eval_failure_distance_m"] = 0.0;
  EXPECT_NE(ErrorOf([&] { ParsePolicySpec(bad.dump(), "p.json"); })
                .find("field 'eval_failure_distance_m' must be a positive finite number"),
            std::string::npos);
  // Older exports have none: the deployment falls back on its config's.
  EXPECT_FALSE(ParsePolicySpec(Small().dump(), "p.json").eval_failure_distance_m.has_value());
}

// The text is policy.json's format: sorted keys, two-space indent, each key of the JSON type it has always had
// (per-joint values and periods as floats, whole numbers as integers).
TEST(PolicySpec, TheTextKeepsEachKeysJsonType) {
  PolicySpec s = Full();
  s.amo_module.reset();
  nlohmann::json e;
  e["format"] = "mimicpool-policy";
  e["format_version"] = 1;
  e["task"] = "tracking";
  e["robot"] = "g1";
  e["iteration"] = 42;
  e["joint_names"] = {"a", "b", "c"};
  e["default_pose"] = {0.0, 0.1, -0.1};
  e["action_scale"] = 0.25;
  e["kp"] = {100.0, 100.0, 40.0};
  e["kd"] = {2.0, 2.0, 1.0};
  e["torque_limit"] = {88.0, 88.0, 25.0};
  e["action_std"] = {0.3, 0.4, 0.5};
  e["control_period_s"] = 0.02;
  e["physics_timestep_s"] = 0.005;
  e["observation_group"] = "student";
  e["quaternion_convention"] = "wxyz";
  e["action"] = s.action;
  e["action_base"] = "reference";
  e["action_lead_s"] = 0.04;
  e["action_clip"] = 10.0;
  e["fixed_joints"] = {"c"};
  e["future_steps"] = {1, 5, 20};
  e["yaw_rate_frame"] = "root";
  e["key_points"] = {"pelvis", "left_hand"};
  e["eval_failure_distance_m"] = 0.5;
  nlohmann::json t0, t1;
  t0 = {{"name", "base_ang_vel"}, {"offset", 0}, {"size", 3}, {"scale", 0.25}, {"noise", 0.2}, {"what", "rad/s"}};
  t1 = {{"name", "proprio_history"}, {"offset", 3}, {"size", 3}, {"scale", 1.0}, {"noise", 0.0},
        {"what", "past frames"}};
  e["observation"]["dim"] = 6;
  e["observation"]["noisy"] = true;
  e["observation"]["terms"] = nlohmann::json::array({t0, t1});
  e["observation"]["history"] = "proprio_history holds the last frame";
  e["config_toml"] = s.config_toml;
  e["policy_pt_fnv1a64"] = "0123456789abcdef";
  EXPECT_EQ(PolicyJson(s), e.dump(2));
  EXPECT_NE(PolicyJson(s).find("\"scale\": 1.0,"), std::string::npos) << "a double stays a double";
}

}  // namespace
}  // namespace mimicpool
