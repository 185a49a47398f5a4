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
    // The teacher reads its group from the student's envs: the two task configs must agree on it.
    const TrackingConfig& student_task = setup.task;
    const auto student_robot = Robot::Load(student_task.robot);
    const int student_dim = MakeObsLayout(student_task, static_cast<int>(student_robot->key_points().size()),
                                          DrObservationDim(student_robot->num_joints()))
                                .group(teacher.setup.train.run.actor_group)
                                .dim;
    const int teacher_dim = teacher.shared->spec.obs_groups[distill->teacher_group].dim;
    if (student_dim != teacher_dim)
      throw Error("distill: the teacher in " + o.teacher_dir + " reads " + std::to_string(teacher_dim) + " '" +
                  teacher.setup.train.run.actor_group + "' observations, the student's task gives " +
                  std::to_string(student_dim) + " (use the teacher's [observations] settings in the student config)");
  }
  Runner runner(std::move(setup), run_dir, std::move(distill));
  return runner.Run(resume);
}

}  // namespace mimicpool
