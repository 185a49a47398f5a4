// Fuzz target: policy.json, the description of an exported policy (trainer/deploy/policy_spec.h).
#include <cstdint>

#include "tests/fuzz/fuzz_util.h"
#include "trainer/deploy/policy_spec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  const std::string text(reinterpret_cast<const char*>(data), size);
  fuzz::ExpectCleanError(
      [&] {
        const PolicySpec s = ParsePolicySpec(text, "policy.json");
        fuzz::Expect(s.kp.size() == s.joint_names.size() && s.default_pose.size() == s.joint_names.size(),
                     "an accepted policy.json has per-joint arrays of another length");
        int covered = 0;
        for (const PolicyObsTerm& t : s.obs_terms) covered += t.size;
        fuzz::Expect(covered == s.obs_dim, "an accepted policy.json's terms do not tile the observation");
      },
      "policy.json");
  return 0;
}
