#include "trainer/deploy/bench_deploy.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "envs/common/error.h"
#include "trainer/deploy/policy_runtime.h"

namespace mimicpool {

int BenchDeploy(const std::string& policy, int steps) {
  if (steps < 10) throw Error("bench deploy --steps: expected at least 10");
  std::unique_ptr<PolicyRuntime> rt = PolicyRuntime::Load(policy, 1);
  const PolicySpec& spec = rt->spec();
  Proprioception p;
  p.q = spec.default_pose;
  p.qd.assign(spec.default_pose.size(), 0.0);
  ReferenceFrame ref;
  ref.root_height = 0.78;
  ref.q = spec.default_pose;
  using Clock = std::chrono::steady_clock;
  std::vector<double> ms;
  ms.reserve(steps);
  for (int i = 0; i < steps + 200; ++i) {  // the first 200 warm up TorchScript's executor
    p.q[0] = spec.default_pose[0] + 0.01 * (i % 7);
    const Clock::time_point t0 = Clock::now();
    rt->Act(p, ref);
    const double d = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (i >= 200) ms.push_back(d);
  }
  double sum = 0;
  for (double v : ms) sum += v;
  std::sort(ms.begin(), ms.end());
  const auto pct = [&](double q) { return ms[std::min(ms.size() - 1, static_cast<size_t>(q * ms.size()))]; };
  std::printf("bench deploy: %s (group %s, %d inputs -> %zu actions), %d steps on 1 thread\n", policy.c_str(),
              spec.observation_group.c_str(), spec.obs_dim, spec.joint_names.size(), steps);
  std::printf("per control step (observation + module + action): mean %.4f ms, median %.4f, p99 %.4f, max %.4f\n",
              sum / ms.size(), pct(0.5), pct(0.99), ms.back());
  std::printf("share of the 20 ms control period (median): %.2f%%\n", 100 * pct(0.5) / (1e3 * spec.control_period_s));
  return 0;
}

}  // namespace mimicpool
