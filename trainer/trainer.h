// The trainer's entry points, torch-free so that command-line code does not pay for torch headers.
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

struct TrainOptions {
  std::string config;                   // task + trainer config (TOML)
  std::vector<std::string> overrides;   // KEY=VALUE
  std::string run_name;                 // runs/<name>; default: <config stem>_<date>_<time>
  std::string resume_dir;               // continue this run
  std::string runs_root = "runs";
  // Distillation: a frozen teacher run and the method; empty teacher = plain PPO.
  std::string teacher_dir;
  std::string method;                   // rlkl | rl | dagger
  // Multi-process runs: the subcommand (train or distill) that --processes starts K local ranks of, and
  // how long a rank waits for a peer before it gives up on the run.
  std::string command = "train";
  int processes = 1;
  double dist_timeout_s = 60;
};

// Trains; returns the process exit status (0 also after Ctrl-C, once the checkpoint is saved).
int Train(const TrainOptions& options);

struct ExportOptions {
  std::string run_dir;
  std::string out;                      // default: RUN_DIR/policy.pt
  std::string group;                    // default: the run's actor group
  std::string checkpoint;               // default: RUN_DIR/checkpoint.pt (e.g. a snapshot of the run)
};
int Export(const ExportOptions& options);

struct EvalOptions {
  std::string policy;                   // RUN_DIR or policy.pt
  std::vector<std::string> motions;     // datasets
  std::string split;                    // "" = all clips
  bool dr = false;
  std::string out_dir;                  // default: beside the policy
  int num_envs = 0;                     // 0: one per clip up to 64
  std::string label;                    // row name in the printed table
  std::string robot_config;             // run on this robot instead of the trained one (sim2sim)
  int steps = 0;                        // command-following tasks (amo): env steps per env (0: 1500)
  std::vector<std::string> overrides;   // KEY=VALUE on the policy's config (e.g. physics.solver=cg)
};
// Tasks that play clips: H2O's metrics per clip. Command-following tasks (amo): the task's eval/ metrics
// averaged over envs and steps, standing and walking apart.
int Evaluate(const EvalOptions& options);

// `mimicpool play`: one clip played as eval plays it, drawn offscreen (robot, reference ghost, overlay).
struct PlayOptions {
  std::string policy;                // RUN_DIR or policy.pt
  std::vector<std::string> motions;  // datasets
  std::string clip;                  // the clip's name (any split); command tasks (amo) play no clip
  double seconds = 10;               // command tasks: seconds of the rollout
  bool dr = false;
  std::string video;                                      // out.mp4 (H.264 through the ffmpeg program); "" = none
  int width = 960, height = 540;                          // pixels (even, for the video)
  double fps = 50;                                        // video rate: every round(control rate / fps)-th control step
  std::string sheet;                                      // out.png: frames evenly over the rollout, tiled; "" = none
  int frames = 0;                                         // frames of the sheet (0: 6)
  std::string trace;                                      // out.csv: per control step, roots and soles; "" = none
  double distance = 3.0, azimuth = 135, elevation = -15;  // the following camera (m, deg, deg)
  std::string robot_config;                               // run on this robot instead of the trained one (sim2sim)
};
int Play(const PlayOptions& options);

// H2O's sim-to-data filter.
struct CleanOptions {
  std::string motions;                  // IN.h5 (never modified)
  std::string split;                    // only this split's clips are judged and written; empty: every clip
  std::string out;                      // CLEAN.h5, written atomically
  std::string policy;                   // an imitator (run dir or policy.pt); empty: train one
  int train_iterations = -1;            // -1: the imitator config's run.iterations
  std::string config = "configs/imitator_privileged.toml";
  std::vector<std::string> overrides;   // KEY=VALUE for the imitator config
  std::string report_dir;               // default: <out stem>_report beside CLEAN.h5
  std::string shard = "1/1";
  double threshold = 0.5;               // m, mean body-position error
  int num_envs = 64;
  double dist_timeout_s = 60;           // launched as ranks: how long a rank waits for a peer
};
int Clean(const CleanOptions& options);

struct BenchTrainOptions {
  std::string config;
  std::vector<std::string> overrides;
  std::vector<std::string> motions;
  int iterations = 3;
  std::string profile;  // if set: a Chrome trace (chrome://tracing) of one more, untimed update
};
int BenchTrain(const BenchTrainOptions& options);

// `bench dist`: the whole loop on K local processes and the cost of the data-parallel collectives.
struct BenchDistOptions {
  std::string config;
  std::vector<std::string> overrides;
  int processes = 1;
  int iterations = 5;
};
int BenchDist(const BenchDistOptions& options);

// `mimicpool amo fit`: AMO's module (paper sec. III-B), an MLP 12 -> 512 -> 512 -> 256 -> 15 with batch
// norm and leaky ReLU, regressed on the solved rows of an AMO dataset; writes OUT/module.pt (TorchScript,
// z-scoring inside), OUT/module.h5 (the same network for torch-free evaluation: envs/tasks/amo/amo_module.h),
// the learning curve, per-joint validation errors and the out-of-distribution sweep.
struct AmoFitOptions {
  std::string data;  // amo.h5 (mimicpool amo dataset)
  std::string out;   // a directory
  int epochs = 300;
  int batch = 512;
  double lr = 1e-3;
  double val_share = 0.1;  // held-out share of the solved rows
  unsigned long seed = 1;
};
int AmoFit(const AmoFitOptions& options);

}  // namespace mimicpool
