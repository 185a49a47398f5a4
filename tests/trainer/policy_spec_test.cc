// The torch-free reader of policy.json (trainer/deploy/policy_spec.h): what it accepts, what it names.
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

}  // namespace
}  // namespace mimicpool
