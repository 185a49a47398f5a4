// `mimicpool eval` for tasks that follow commands instead of playing reference clips (eval_commands.cc).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "trainer/torch/clip_player.h"
#include "trainer/trainer.h"

namespace mimicpool {

// The policy's training task in evaluation mode (the curriculum at its end), with DR and sensor noise only
// when `dr`; `motions` replace the task's own datasets (amo: the arm motions) when given; `robot_config` as
// for EvalTask (sim2sim).
std::shared_ptr<Task> CommandEvalTask(const PlayablePolicy& policy, const std::vector<std::string>& motions, bool dr,
                                      const std::string& robot_config);
int EvaluateCommandTask(const EvalOptions& options, PlayablePolicy& policy, const std::string& out_dir);

}  // namespace mimicpool
