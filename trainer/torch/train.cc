// `mimicpool train` and `mimicpool distill`: set up (or reload) a run directory and run the loop.
#include <chrono>
#include <ctime>
#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "trainer/torch/runner.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

std::string DefaultRunName(const std::string& config) {
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d_%H%M%S", std::localtime(&now));
  return fs::path(config).stem().string() + "_" + stamp;
}

}  // namespace

int Train(const TrainOptions& o) {
  std::string run_dir;
  RunSetup setup;
  bool resume = false;
  if (!o.resume_dir.empty()) {
    // A resumed run uses its own resolved config; overrides may extend it (e.g. run.iterations=...).
    run_dir = o.resume_dir;
    if (!fs::exists(run_dir + "/config.toml")) throw Error(run_dir + ": not a run directory (no config.toml)");
    setup = LoadRunSetup(run_dir + "/config.toml", o.overrides);
    if (!o.overrides.empty()) WriteTextAtomically(run_dir + "/config.toml", setup.config.Dump());
    resume = true;
  } else {
    if (o.config.empty()) throw Error("train: --config is required (e.g. configs/tasks/teacher_quickstart.toml)");
    setup = LoadRunSetup(o.config, o.overrides);
    run_dir = o.runs_root + "/" + (o.run_name.empty() ? DefaultRunName(o.config) : o.run_name);
    if (fs::exists(run_dir + "/checkpoint.pt"))
      throw Error(run_dir + ": already holds a run; use --resume " + run_dir + " or another --run name");
  }
  std::unique_ptr<Distillation> distill;
  if (!o.teacher_dir.empty()) {
    if (o.method != "rlkl" && o.method != "rl" && o.method != "dagger")
      throw Error("distill: --method must be rlkl, rl or dagger, got '" + o.method + "'");
    distill = std::make_unique<Distillation>();
    LoadedPolicy teacher = LoadRunPolicy(o.teacher_dir);
    distill->teacher = teacher.model;
    distill->method = o.method;
    distill->teacher_group = teacher.shared->spec.GroupIndex(teacher.setup.train.run.actor_group);
  }
  Runner runner(std::move(setup), run_dir, std::move(distill));
  return runner.Run(resume);
}

}  // namespace mimicpool
