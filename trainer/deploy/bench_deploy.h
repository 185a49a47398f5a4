// `mimicpool bench deploy`: the deployment runtime's latency per control step on one thread.
#pragma once

#include <string>

namespace mimicpool {

// Feeds `steps` control steps of a standing robot and a standing reference to the runtime of `policy`
// (after a warm-up) and prints the per-step latency (mean, median, 99th percentile, max) and its share of
// the control period.
int BenchDeploy(const std::string& policy, int steps);

}  // namespace mimicpool
