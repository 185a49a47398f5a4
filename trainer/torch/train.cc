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
  // `distill --teacher --method` are settings of the run ([distill]), so that a resumed run keeps them.
  std::vector<std::string> overrides = o.overrides;
  if (!o.method.empty() && o.method != "rlkl" && o.method != "rl" && o.method != "dagger")
    throw Error("distill: --method must be rlkl, rl or dagger, got '" + o.method + "'");
  if (!o.teacher_dir.empty()) {
    if (!fs::exists(o.teacher_dir + "/config.toml"))
      throw Error("distill --teacher " + o.teacher_dir + ": not a run directory (no config.toml)");
    overrides.push_back("distill.teacher=\"" + o.teacher_dir + "\"");
  }
  if (!o.method.empty()) overrides.push_back("distill.method=" + o.method);

  std::string run_dir;
  RunSetup setup;
  bool resume = false;
  if (!o.resume_dir.empty()) {
    // A resumed run uses its own resolved config; overrides may extend it (e.g. run.iterations=...), but
    // the teacher and method of a distillation are fixed at its start.
    run_dir = o.resume_dir;
    if (!fs::exists(run_dir + "/config.toml")) throw Error(run_dir + ": not a run directory (no config.toml)");
    const RunSetup saved = LoadRunSetup(run_dir + "/config.toml", {});
    setup = LoadRunSetup(run_dir + "/config.toml", overrides);
    if (setup.train.distill.teacher != saved.train.distill.teacher || setup.train.distill.method != saved.train.distill.method)
      throw Error(run_dir + ": was started with teacher '" + saved.train.distill.teacher + "' and method '" +
                  saved.train.distill.method + "'; a resumed run cannot change them");
    if (!o.overrides.empty()) WriteTextAtomically(run_dir + "/config.toml", setup.config.Dump());
    resume = true;
  } else {
    if (o.config.empty()) throw Error("--config is required (e.g. configs/tasks/teacher_quickstart.toml)");
    setup = LoadRunSetup(o.config, overrides);
    run_dir = o.runs_root + "/" + (o.run_name.empty() ? DefaultRunName(o.config) : o.run_name);
    if (fs::exists(run_dir + "/checkpoint.pt"))
      throw Error(run_dir + ": already holds a run; use --resume " + run_dir + " or another --run name");
  }
  Runner runner(std::move(setup), run_dir);
  return runner.Run(resume);
}

}  // namespace mimicpool
