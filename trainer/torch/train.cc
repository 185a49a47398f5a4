// `mimicpool train` and `mimicpool distill`: set up (or reload) a run directory and run the loop.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/threads.h"
#include "trainer/torch/distributed.h"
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

namespace {

// The run directory, its resolved config and whether it resumes, as the options say (rank 0's view).
struct Resolved {
  std::string run_dir;
  RunSetup setup;
  bool resume = false;
};

Resolved Resolve(const TrainOptions& o) {
  // `distill --teacher --method` are settings of the run ([distill]), so that a resumed run keeps them.
  std::vector<std::string> overrides = o.overrides;
  if (!o.method.empty()) ParseEnum(kDistillMethodNames, o.method, "distill --method");
  if (!o.teacher_dir.empty()) {
    if (fs::is_directory(o.teacher_dir) ? !fs::exists(o.teacher_dir + "/config.toml") : !fs::exists(o.teacher_dir))
      throw Error("distill --teacher " + o.teacher_dir +
                  ": not a run directory (no config.toml) nor an exported policy.pt");
    overrides.push_back("distill.teacher=\"" + o.teacher_dir + "\"");
  }
  if (!o.method.empty()) overrides.push_back("distill.method=" + o.method);

  Resolved r;
  if (!o.resume_dir.empty()) {
    // A resumed run uses its own resolved config; overrides may extend it (e.g. run.iterations=...), but
    // the teacher and method of a distillation are fixed at its start.
    r.run_dir = o.resume_dir;
    if (!fs::exists(r.run_dir + "/config.toml")) throw Error(r.run_dir + ": not a run directory (no config.toml)");
    const RunSetup saved = LoadRunSetup(r.run_dir + "/config.toml", {});
    r.setup = LoadRunSetup(r.run_dir + "/config.toml", overrides);
    if (r.setup.train.distill.teacher != saved.train.distill.teacher || r.setup.train.distill.method != saved.train.distill.method)
      throw Error(r.run_dir + ": was started with teacher '" + saved.train.distill.teacher + "' and method '" +
                  kDistillMethodNames.Name(saved.train.distill.method) + "'; a resumed run cannot change them");
    r.resume = true;
  } else {
    if (o.config.empty()) throw Error("--config is required (e.g. configs/tasks/teacher_quickstart.toml)");
    r.setup = LoadRunSetup(o.config, overrides);
    const std::string name = o.run_name.empty() ? DefaultRunName(o.config) : o.run_name;
    r.run_dir = fs::path(name).is_absolute() ? name : o.runs_root + "/" + name;
    if (fs::exists(r.run_dir + "/checkpoint.pt"))
      throw Error(r.run_dir + ": already holds a run; use --resume " + r.run_dir + " or another --run name");
  }
  return r;
}

// `--processes K`: this process only starts K ranks of the same command, with the run name fixed here so
// that every rank agrees on it.
int LaunchTraining(const TrainOptions& o) {
  if (ReadDistEnv().distributed())
    throw Error("--processes: this process is already one rank of a launched run (RANK/WORLD_SIZE or Slurm's "
                "variables are set); use either the launcher or --processes");
  std::vector<std::string> args = {o.command};
  auto add = [&](const char* flag, const std::string& v) {
    if (!v.empty()) args.insert(args.end(), {flag, v});
  };
  add("--config", o.config);
  add("--resume", o.resume_dir);
  add("--teacher", o.teacher_dir);
  add("--method", o.method);
  if (o.resume_dir.empty()) add("--run", o.run_name.empty() ? DefaultRunName(o.config) : o.run_name);
  add("--runs-root", o.runs_root);
  add("--dist-timeout", std::to_string(o.dist_timeout_s));
  args.insert(args.end(), o.overrides.begin(), o.overrides.end());
  const int threads = std::max(1, ConfiguredThreads() / o.processes);
  std::fprintf(stderr, "mimicpool: starting %d local ranks with %d thread(s) each\n", o.processes, threads);
  return LaunchLocalRanks(o.processes, threads, args, o.dist_timeout_s);
}

}  // namespace

int Train(const TrainOptions& o) {
  if (o.processes < 1) throw Error("--processes: expected at least 1, got " + std::to_string(o.processes));
  if (o.processes > 1) return LaunchTraining(o);
  Distributed* dist = JoinWorld(o.dist_timeout_s);
  if (!dist) {
    Resolved r = Resolve(o);
    Runner runner(std::move(r.setup), r.run_dir);
    return runner.Run(r.resume);
  }
  // Rank 0 resolves the run (its directory, checks, config) and sends the result, or its error, to the
  // others, so that every rank runs the same config and fails with the same message.
  Resolved r;
  std::string problem;
  if (dist->is_root()) {
    try {
      r = Resolve(o);
    } catch (const Error& e) {
      problem = e.what();
    }
  }
  problem = dist->BroadcastBytes(problem);
  if (!problem.empty()) throw Error(problem);
  const std::string text = dist->BroadcastBytes(dist->is_root() ? r.setup.config.Dump() : std::string());
  r.run_dir = dist->BroadcastBytes(r.run_dir);
  r.resume = !dist->BroadcastBytes(r.resume ? "1" : "").empty();
  if (!dist->is_root()) r.setup = RunSetupFromText(text, r.run_dir + "/config.toml");
  try {
    Runner runner(std::move(r.setup), r.run_dir);
    return runner.Run(r.resume);
  } catch (const Error& e) {
    dist->ReportFailure(e.what());
    throw;
  }
}

}  // namespace mimicpool
