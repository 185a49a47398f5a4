// The task interface: the registry, and a second task (stand) built and stepped through it.
#include "envs/tasks/task.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;

Config ConfigOf(const std::string& path, const std::vector<std::string>& overrides = {}) {
  Config c = Config::Load(ResolveDataPath(path));
  c.ApplyOverrides(overrides);
  return c;
}

TEST(TaskRegistry, ListsTheTasksAndNamesAnUnknownOne) {
  const std::vector<std::string> names = TaskNames();
  EXPECT_EQ(names, (std::vector<std::string>{"tracking", "stand", "amo"}));
  const std::string err = ErrorOf([] { MakeTask(ConfigOf("configs/tasks/stand_g1.toml", {"task.name=\"walk\""})); });
  EXPECT_NE(err.find("task.name: no task \"walk\" (tasks: tracking, stand, amo)"), std::string::npos) << err;
  EXPECT_NE(err.find("stand_g1.toml"), std::string::npos) << err;
}

TEST(TaskRegistry, EveryTaskWritesTheInfoNamesTheTrainerReads) {
  TaskOptions no_data;
  no_data.load_motions = false;
  for (const char* path :
       {"configs/tasks/tracking_g1.toml", "configs/tasks/stand_g1.toml", "configs/tasks/amo_g1.toml"}) {
    const std::shared_ptr<Task> task = MakeTask(ConfigOf(path), no_data);
    for (const char* n : {"done", "time_out", "episode_length", "episode_return", "physics_reset"})
      EXPECT_GE(task->spec().InfoIndex(n), 0) << task->name() << " lacks " << n;
    EXPECT_EQ(task->spec().action_dim, task->name() == "amo" ? 15 : task->robot().num_joints());
    ASSERT_EQ(task->spec().obs_groups.size(), task->layout().groups.size());
    for (size_t g = 0; g < task->layout().groups.size(); ++g) {
      EXPECT_EQ(task->spec().obs_groups[g].dim, task->layout().groups[g].dim);
      int sum = 0;
      for (const ObsTerm& t : task->layout().groups[g].terms) sum += t.dim;
      EXPECT_EQ(sum, task->layout().groups[g].dim) << task->name() << " group " << task->layout().groups[g].name;
    }
  }
}

// What policy.json carries must be a number its reader accepts: a clip or failure distance of 0, below 0 or
// infinite is refused where it is written, in the config, by key.
TEST(TaskRegistry, EveryTaskRefusesAnActionClipOrFailureDistanceThatIsNotAFinitePositiveNumber) {
  TaskOptions no_data;
  no_data.load_motions = false;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"configs/tasks/tracking_g1.toml", "task.action_clip"},
      {"configs/tasks/stand_g1.toml", "task.action_clip"},
      {"configs/tasks/amo_g1.toml", "task.action_clip"},
      {"configs/tasks/tracking_g1.toml", "termination.eval_body_error"}};
  for (const auto& [path, key] : cases) {
    for (const char* bad : {"0.0", "-1.0", "inf"}) {
      const std::string err = ErrorOf([&] { MakeTask(ConfigOf(path, {key + "=" + bad}), no_data); });
      EXPECT_NE(err.find(key.substr(key.find('.') + 1) + ": expected a finite"), std::string::npos)
          << path << " " << key << "=" << bad << ": " << err;
    }
  }
}

TEST(StandTask, KeysOfAnotherTaskAreRejected) {
  Config c = ConfigOf("configs/tasks/stand_g1.toml", {"motion.datasets=[\"x.h5\"]"});
  MakeTask(c);
  const std::string err = ErrorOf([&] { c.CheckAllUsed({"ppo", "network", "run", "distill", "mining"}); });
  EXPECT_NE(err.find("motion.datasets"), std::string::npos) << err;
}

// Zero actions from the default pose: the episode runs, rewards are finite and in range, and a pool of
// stand envs is reproducible.
TEST(StandTask, StepsThroughThePoolAndIsReproducible) {
  const std::shared_ptr<Task> task = MakeTask(ConfigOf("configs/tasks/stand_g1.toml"));
  EXPECT_EQ(task->name(), "stand");
  EXPECT_EQ(task->motions(), nullptr);
  auto run = [&] {
    TaskPool tp = MakeTaskPool(task, 4, 2, 3);
    tp.pool->Reset();
    std::vector<float> actions(4 * task->spec().action_dim, 0.f), rewards;
    const BatchView v = tp.pool->view();
    const int done = task->spec().InfoIndex("done");
    int episodes = 0;
    for (int s = 0; s < 150; ++s) {
      tp.pool->Step(actions.data());
      for (int i = 0; i < 4; ++i) {
        EXPECT_TRUE(std::isfinite(v.reward[i]));
        EXPECT_GE(v.reward[i], 0.f);
        EXPECT_LE(v.reward[i], 2.0f * 0.02f);  // weights 1 + 0.5 + 0.5, x dt
        rewards.push_back(v.reward[i]);
        episodes += v.info[static_cast<size_t>(i) * v.info_dim + done] > 0;
      }
    }
    EXPECT_EQ(tp.envs[0]->physics_resets(), 0);
    return std::make_pair(rewards, episodes);
  };
  const auto a = run(), b = run();
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.second, b.second);
  EXPECT_THROW(MakeTaskPool(task, 1, 1, 1).envs[0]->QueueClip(0, 0.0), Error) << "stand plays no clips";
}

}  // namespace
}  // namespace mimicpool
