// A run directory without the training loop: its setup from config.toml, the actor-critic it builds, its
// policy loaded for eval, export, play, clean and distillation, and checkpoint.pt's file format (header line,
// checksum, checked module load) that the runner writes and resumes from.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/tasks/task.h"
#include "trainer/torch/policy.h"
#include "trainer/train_config.h"

namespace mimicpool {

// Everything a run is built from, resolved from one config file.
struct RunSetup {
  Config config;  // the resolved document (written to RUN_DIR/config.toml)
  TrainConfig train;
  TaskOptions task_options;  // how the runner builds the task (bench train: other datasets)
};
RunSetup LoadRunSetup(const std::string& path, const std::vector<std::string>& overrides);
// The same from a resolved document's text (what rank 0 sends the other ranks); `name` stands for its file.
RunSetup RunSetupFromText(const std::string& text, const std::string& name);

// Builds the actor-critic for a task's observation groups.
ActorCritic MakeActorCritic(const Task& task, const TrainConfig& train);

// Loads the model of a run directory (RUN_DIR/config.toml + RUN_DIR/checkpoint.pt).
struct LoadedPolicy {
  RunSetup setup;
  std::shared_ptr<Task> task;
  ActorCritic model{nullptr};
  int iteration = 0;
};
// The run's datasets are not loaded (enough for export and inference).
// `checkpoint`: another checkpoint file of the run (a snapshot) instead of RUN_DIR/checkpoint.pt.
LoadedPolicy LoadRunPolicy(const std::string& run_dir, const std::string& checkpoint = "");

// checkpoint.pt is a LibTorch archive behind one header line "mimicpool-checkpoint fnv1a64 <hex> <size>\n",
// so that a damaged or truncated file is refused by name instead of loading wrong weights (LibTorch's zip
// reader does not check tensor bytes). Writing is atomic; reading accepts headerless files of older runs.
void WriteCheckpointFile(const std::string& path, const std::string& archive_bytes);
std::string ReadCheckpointFile(const std::string& path);
// Reads the checkpoint archive's "model" into `model` after checking that every parameter and buffer fits
// (Module::load itself would silently take the archive's shapes). A misfit is an Error: `what`, the first
// tensor that differs ("actor.0.weight: [64, 358] in the checkpoint, [32, 358] here") and the settings in
// which the checkpoint's saved config differs from `here_config`.
void LoadModuleChecked(torch::serialize::InputArchive& checkpoint, torch::nn::Module& model,
                       const std::string& here_config, const std::string& what);

// The bytes of a uint8 tensor as a string (a checkpoint's saved config; the rank states of the runner's resume).
std::string TensorBytes(const torch::Tensor& t);

}  // namespace mimicpool
