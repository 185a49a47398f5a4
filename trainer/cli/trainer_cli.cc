#include "trainer/cli/trainer_cli.h"

#include <memory>

#include "envs/common/error.h"
#include "trainer/trainer.h"

namespace mimicpool {
namespace {

void AddDistributedOptions(CLI::App* c, TrainOptions& o) {
  c->add_option("--processes", o.processes,
                "start this many local ranks of one data-parallel run (each with its share of -j); "
                "launchers (torchrun, srun) set RANK/WORLD_SIZE instead")
      ->capture_default_str();
  c->add_option("--dist-timeout", o.dist_timeout_s,
                "s: a rank waiting longer for a peer (dead or hung) ends the run with a message naming it")
      ->capture_default_str();
}

void AddTrainCommand(CLI::App& app, Commands& commands) {
  auto train = std::make_shared<TrainOptions>();
  CLI::App* c = app.add_subcommand("train", "train a tracking policy with PPO (the privileged teacher by default)");
  c->add_option("--config", train->config, "task + trainer config (TOML), e.g. configs/tasks/teacher_quickstart.toml");
  c->add_option("--run", train->run_name, "run name: the run is written to runs/<name>/ (an absolute path as it is)");
  c->add_option("--resume", train->resume_dir, "continue the run in this directory from its checkpoint");
  c->add_option("--runs-root", train->runs_root, "where new runs are created")->capture_default_str();
  c->add_option("overrides", train->overrides, "config overrides KEY=VALUE, e.g. ppo.num_envs=128 run.iterations=500");
  AddDistributedOptions(c, *train);
  commands.push_back({c, [train] {
                        if (train->config.empty() == train->resume_dir.empty())
                          throw Error("train: give exactly one of --config (a new run) or --resume RUN_DIR");
                        return Train(*train);
                      }});
}

void AddDistillCommand(CLI::App& app, Commands& commands) {
  auto distill = std::make_shared<TrainOptions>();
  CLI::App* c = app.add_subcommand(
      "distill", "train the deployable student from a teacher run (RL + KL, RL only, DAgger)");
  c->add_option("--teacher", distill->teacher_dir, "the teacher: its run directory, or an exported policy.pt with its policy.json (a new run)");
  c->add_option("--config", distill->config, "student config (TOML), e.g. configs/tasks/student_quickstart.toml");
  c->add_option("--method", distill->method, "rlkl (PPO + KL to the teacher, TWIST), rl (PPO only) or dagger");
  c->add_option("--run", distill->run_name, "run name: the run is written to runs/<name>/ (an absolute path as it is)");
  c->add_option("--resume", distill->resume_dir, "continue the run in this directory from its checkpoint");
  c->add_option("--runs-root", distill->runs_root, "where new runs are created")->capture_default_str();
  c->add_option("overrides", distill->overrides, "config overrides KEY=VALUE, e.g. distill.lambda_iterations=500");
  distill->command = "distill";
  AddDistributedOptions(c, *distill);
  commands.push_back({c, [distill] {
                        if (distill->resume_dir.empty()) {
                          if (distill->config.empty() || distill->teacher_dir.empty() || distill->method.empty())
                            throw Error(
                                "distill: a new run needs --config, --teacher and --method (or --resume RUN_DIR)");
                        } else if (!distill->config.empty()) {
                          throw Error("distill: give --config for a new run or --resume RUN_DIR, not both");
                        }
                        return Train(*distill);
                      }});
}

void AddEvalCommand(CLI::App& app, Commands& commands) {
  auto eval = std::make_shared<EvalOptions>();
  auto dr = std::make_shared<std::string>("off");
  CLI::App* c = app.add_subcommand(
      "eval", "play every clip with deterministic actions; H2O's metrics per clip and over the set");
  c->add_option("--policy", eval->policy, "a run directory or an exported policy.pt")->required();
  c->add_option("--motions", eval->motions,
                "motion datasets (.h5): the clips to play (tracking; required) or the arm motions (amo)");
  c->add_option("--steps", eval->steps, "command-following tasks (amo): env steps per env (default 1500)");
  c->add_option("--split", eval->split, "only clips of this split (default: all)");
  c->add_option("--dr", *dr, "domain randomisation during evaluation: off or on")->capture_default_str();
  c->add_option("--out", eval->out_dir, "where eval.csv and eval.json go (default: beside the policy)");
  c->add_option("--envs", eval->num_envs, "parallel envs (default: one per clip, at most 64)");
  c->add_option("--label", eval->label, "row name in the printed table");
  c->add_option("--robot", eval->robot_config,
                "robot config to run the policy on instead of the one it was trained on (sim2sim), e.g. "
                "configs/robots/g1_reference.toml; what differs is printed, mismatched joints are refused");
  c->add_option("--set", eval->overrides,
                "override a value of the policy's config, e.g. --set physics.solver=cg (repeatable; in eval.json)");
  commands.push_back({c, [eval, dr] {
                        if (*dr != "on" && *dr != "off")
                          throw Error("eval --dr: expected on or off, got '" + *dr + "'");
                        eval->dr = *dr == "on";
                        return Evaluate(*eval);
                      }});
}

void AddPlayCommand(CLI::App& app, Commands& commands) {
  auto play = std::make_shared<PlayOptions>();
  auto play_dr = std::make_shared<std::string>("off");
  CLI::App* c = app.add_subcommand("play",
                                   "play one clip as eval does (or a command task's commands) and render it "
                                   "offscreen: MP4 video, contact sheet and/or a per-step CSV trace");
  c->add_option("--policy", play->policy, "a run directory or an exported policy.pt")->required();
  c->add_option("--motions", play->motions, "motion datasets (.h5): the clips (tracking) or arm motions (amo)");
  c->add_option("--clip", play->clip, "the clip's name (`motion info` lists them); tracking tasks");
  c->add_option("--seconds", play->seconds, "command tasks (amo): seconds of the rollout")->capture_default_str();
  c->add_option("--dr", *play_dr, "domain randomisation during the rollout: off or on")->capture_default_str();
  c->add_option("--video", play->video, "write an H.264 MP4 here (needs the ffmpeg program)");
  c->add_option("--width", play->width, "image width in pixels (even)")->capture_default_str();
  c->add_option("--height", play->height, "image height in pixels (even)")->capture_default_str();
  c->add_option("--fps", play->fps, "video frame rate: the control rate (50 Hz) or a whole fraction of it")
      ->capture_default_str();
  c->add_option("--sheet", play->sheet, "write a PNG contact sheet here: --frames frames tiled");
  c->add_option("--frames", play->frames, "frames of the contact sheet, evenly over the rollout (default 6)");
  c->add_option("--trace", play->trace,
                "write a CSV here: per control step the robot's and the reference's root (m, yaw rad), the "
                "reference's lead over the robot in its heading frame, and each foot's sole height (m)");
  c->add_option("--distance", play->distance, "camera distance (m)")->capture_default_str();
  c->add_option("--azimuth", play->azimuth, "camera azimuth (deg)")->capture_default_str();
  c->add_option("--elevation", play->elevation, "camera elevation (deg, negative looks down)")->capture_default_str();
  c->add_option("--robot", play->robot_config,
                "robot config to run the policy on instead of the trained one (sim2sim)");
  commands.push_back({c, [play, play_dr] {
                        if (*play_dr != "on" && *play_dr != "off")
                          throw Error("play --dr: expected on or off, got '" + *play_dr + "'");
                        play->dr = *play_dr == "on";
                        return Play(*play);
                      }});
}

void AddExportCommand(CLI::App& app, Commands& commands) {
  auto exp = std::make_shared<ExportOptions>();
  CLI::App* c = app.add_subcommand(
      "export", "write the policy as TorchScript (normaliser inside) plus a JSON for deployment");
  c->add_option("run_dir", exp->run_dir, "the run directory")->required();
  c->add_option("--out", exp->out, "output .pt (default: RUN_DIR/policy.pt; the .json goes beside it)");
  c->add_option("--group", exp->group, "observation group of the actor: teacher or student (default: the run's)");
  c->add_option("--checkpoint", exp->checkpoint,
                "export this checkpoint of the run (e.g. RUN_DIR/snapshots/iteration_N.pt; default: the latest), "
                "to <its name>_policy.pt unless --out");
  commands.push_back({c, [exp] { return Export(*exp); }});
}

void AddCleanCommand(CLI::App& app, Commands& commands) {
  auto cl = std::make_shared<CleanOptions>();
  CLI::App* c = app.add_subcommand(
      "clean", "H2O sim-to-data filter: drop the clips a privileged imitator cannot track");
  c->add_option("--motions", cl->motions, "input dataset IN.h5 (never modified)")->required();
  c->add_option("--split", cl->split, "only this split's clips (e.g. train: the held-out takes are never cleaned with)");
  c->add_option("--out", cl->out, "output dataset with the clips that pass (written atomically)")->required();
  c->add_option("--policy", cl->policy, "the imitator: a run directory or an exported policy.pt (default: train one)");
  c->add_option("--train-iterations", cl->train_iterations, "train the imitator for this many iterations first");
  c->add_option("--config", cl->config, "imitator config when training")->capture_default_str();
  c->add_option("--report", cl->report_dir, "report folder (default: <out stem>_report beside --out)");
  c->add_option("--shard", cl->shard, "i/n: this job takes clips i-1, i-1+n, ... of IN (1 <= i <= n)")
      ->capture_default_str();
  c->add_option("--threshold", cl->threshold, "m: a clip fails when the mean body error exceeds it")
      ->capture_default_str();
  c->add_option("--envs", cl->num_envs, "parallel envs of the evaluation pass")->capture_default_str();
  c->add_option("overrides", cl->overrides, "imitator config overrides KEY=VALUE, e.g. ppo.num_envs=64");
  c->add_option("--dist-timeout", cl->dist_timeout_s,
                "s: launched as ranks (torchrun, srun), a rank waiting longer for a peer ends the job naming it")
      ->capture_default_str();
  commands.push_back({c, [cl] { return Clean(*cl); }});
}

void AddBenchTrainCommand(CLI::App& bench, Commands& commands) {
  auto bt = std::make_shared<BenchTrainOptions>();
  CLI::App* c = bench.add_subcommand(
      "train", "samples/s of collection, update and the whole loop; update GFLOP/s vs matmul");
  c->add_option("--config", bt->config, "task + trainer config")->required();
  c->add_option("--motions", bt->motions, "motion datasets instead of the config's");
  c->add_option("--iterations", bt->iterations, "measured iterations")->capture_default_str();
  c->add_option("--set", bt->overrides, "config overrides KEY=VALUE (repeatable)");
  c->add_option("--profile", bt->profile, "write a Chrome trace (chrome://tracing) of one more, untimed update here");
  commands.push_back({c, [bt] { return BenchTrain(*bt); }});
}

void AddBenchDistCommand(CLI::App& bench, Commands& commands) {
  auto bd = std::make_shared<BenchDistOptions>();
  CLI::App* c = bench.add_subcommand(
      "dist", "whole-loop samples/s on K local processes; cost of the gradient and normaliser all-reduces");
  c->add_option("--config", bd->config, "task + trainer config")->required();
  c->add_option("--processes", bd->processes, "local ranks (each gets -j / K threads)")->capture_default_str();
  c->add_option("--iterations", bd->iterations, "measured iterations")->capture_default_str();
  c->add_option("--set", bd->overrides, "config overrides KEY=VALUE (repeatable)");
  commands.push_back({c, [bd] { return BenchDist(*bd); }});
}

}  // namespace

void AddTrainerCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  AddTrainCommand(app, commands);
  AddDistillCommand(app, commands);
  AddEvalCommand(app, commands);
  AddPlayCommand(app, commands);
  AddExportCommand(app, commands);
  AddCleanCommand(app, commands);
  AddBenchTrainCommand(bench, commands);
  AddBenchDistCommand(bench, commands);
}

}  // namespace mimicpool
