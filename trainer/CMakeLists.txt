# trainer/: the only module that uses LibTorch. Its torch-free headers (trainer.h, train_config.h,
# trainer_cli.h) are what the rest of the binary includes; torch include paths stay PRIVATE here.
find_package(Torch REQUIRED)
# Multi-process training: LibTorch's c10d with the Gloo backend (headers from libgloo-dev).
find_library(GLOO_LIBRARY gloo REQUIRED)
find_path(GLOO_INCLUDE_DIR gloo/algorithm.h REQUIRED)

add_library(mimicpool_trainer
  train_config.cc
  trainer_cli.cc
  torch/policy.cc
  torch/ppo.cc
  torch/runner.cc
  torch/runner_checkpoint.cc
  torch/train.cc
  torch/export.cc
  torch/clip_player.cc
  torch/eval.cc
  torch/clean.cc
  torch/bench.cc
  torch/bench_dist.cc
  torch/distributed.cc)
# c10d's Gloo headers are compiled in only where this is defined.
set_source_files_properties(torch/distributed.cc PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
target_link_libraries(mimicpool_trainer
  PUBLIC mimicpool_tasks CLI11::CLI11
  PRIVATE ${TORCH_LIBRARIES} ${GLOO_LIBRARY} nlohmann_json::nlohmann_json mimicpool_warnings)
# Torch's own headers warn under -Wextra; they are third-party.
target_include_directories(mimicpool_trainer SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})

add_executable(mimicpool main.cc)
target_link_libraries(mimicpool PRIVATE mimicpool_trainer mimicpool_robot mimicpool_motion mimicpool_tasks mimicpool_warnings)
