// Hard-negative mining (PHC): every mining.eval_every iterations the policy plays every training clip from
// frame 0; the clips it fails are sampled more often.
#include "envs/common/error.h"
#include "envs/common/threads.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/export.h"
#include "trainer/torch/runner.h"

namespace mimicpool {

int Runner::Mine() {
  const TrainConfig& tc = setup_.train;
  MotionLibrary* train_clips = task_->motions();
  if (!train_clips)
    throw Error("mining: the " + task_->name() + " task has no clips to mine (set mining.eval_every = 0)");
  if (!mining_task_) {
    mining_task_ = EvalTask(setup_.config.Dump(), run_dir_, setup_.task_options.datasets, setup_.task_options.splits,
                            /*dr=*/false);
    if (mining_task_->motions()->num_clips() != train_clips->num_clips())
      throw Error("mining: the evaluation library has a different number of clips");
  }
  const int clips = train_clips->num_clips();
  // Each rank plays every world()-th clip; the verdicts are summed over ranks.
  std::vector<int> mine;
  for (int c = dist_ ? dist_->rank() : 0; c < clips; c += world()) mine.push_back(c);
  torch::jit::Module module = BuildPolicyModule(model_);
  const std::vector<ClipResult> results = PlayClips(module, tc.run.actor_group, mining_task_, mine, tc.mining.num_envs,
                                                    tc.run.threads > 0 ? tc.run.threads : ConfiguredThreads());
  torch::Tensor failed_now = torch::zeros({clips}, torch::kFloat64);
  for (const ClipResult& r : results)
    if (r.sums.failed > 0) failed_now[r.clip] = 1.0;
  if (dist_) dist_->AllReduceSum(failed_now);
  mining_failures_.resize(clips, 0.0);
  int failed = 0;
  for (int c = 0; c < clips; ++c)
    if (failed_now[c].item<double>() > 0) {
      mining_failures_[c] += 1;
      ++failed;
    }
  ApplyMiningBoost();
  return failed;
}

void Runner::ApplyMiningBoost() {
  std::vector<double> boost(mining_failures_.size());
  for (size_t c = 0; c < boost.size(); ++c)
    boost[c] = 1.0 + setup_.train.mining.boost_per_failure * mining_failures_[c];
  task_->motions()->set_sampling_boost(boost);
}

}  // namespace mimicpool
