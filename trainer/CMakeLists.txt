# trainer/: the only module that uses LibTorch. Its torch-free headers (trainer.h, train_config.h) are what
# the commands (trainer/cli/) include; torch include paths stay PRIVATE here.
find_package(Torch REQUIRED)
# Multi-process training: LibTorch's c10d with the Gloo backend (headers from libgloo-dev).
find_library(GLOO_LIBRARY gloo REQUIRED)
find_path(GLOO_INCLUDE_DIR gloo/algorithm.h REQUIRED)

# trainer/deploy: torch-free reading of what an exported policy expects (policy.json).
# and TWIST's reference format.
add_library(mimicpool_deploy deploy/policy_spec.cc deploy/twist_mimic.cc deploy/reference_guard.cc
  deploy/state_publisher.cc)
target_link_libraries(mimicpool_deploy PUBLIC mimicpool_common mujoco_lib PRIVATE nlohmann_json::nlohmann_json mimicpool_warnings)

# trainer/deploy: the deployment runtime (an exported student as a controller: TorchScript + MuJoCo's math,
# no env pool, PPO or training code).
add_library(mimicpool_runtime deploy/policy_runtime.cc)
target_link_libraries(mimicpool_runtime PUBLIC mimicpool_deploy PRIVATE ${TORCH_LIBRARIES} mimicpool_warnings)
target_include_directories(mimicpool_runtime SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})

# `serve` and `stream`: the runtime on MuJoCo behind Redis (hiredis, Debian libhiredis-dev).
find_library(HIREDIS_LIBRARY hiredis REQUIRED)
find_path(HIREDIS_INCLUDE_DIR hiredis/hiredis.h REQUIRED)
add_library(mimicpool_serve deploy/serve.cc deploy/session_monitor.cc deploy/redis_link.cc deploy/reference_stream.cc deploy/bench_deploy.cc)
target_include_directories(mimicpool_serve PRIVATE ${HIREDIS_INCLUDE_DIR})
target_link_libraries(mimicpool_serve
  PUBLIC mimicpool_runtime mimicpool_tasks mimicpool_motion
  PRIVATE ${HIREDIS_LIBRARY} nlohmann_json::nlohmann_json mimicpool_warnings)

add_library(mimicpool_trainer
  train_config.cc
  torch/policy.cc
  torch/ppo.cc
  torch/flat_adam.cc
  torch/run_dir.cc
  torch/runner.cc
  torch/runner_checkpoint.cc
  torch/runner_distill.cc
  torch/runner_mining.cc
  torch/episode_stats.cc
  torch/train.cc
  torch/export.cc
  torch/clip_player.cc
  torch/policy_driver.cc
  torch/eval.cc
  torch/eval_commands.cc
  torch/play.cc
  torch/clean.cc
  torch/bench.cc
  torch/bench_dist.cc
  torch/distributed.cc
  torch/amo_fit.cc)
# c10d's Gloo headers are compiled in only where this is defined.
set_source_files_properties(torch/distributed.cc PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
# Adam's fused loop: lets the compiler vectorise its square roots (no errno to set; they are never negative).
set_source_files_properties(torch/flat_adam.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
target_link_libraries(mimicpool_trainer
  PUBLIC mimicpool_tasks mimicpool_deploy
  PRIVATE mimicpool_render ${TORCH_LIBRARIES} ${GLOO_LIBRARY} nlohmann_json::nlohmann_json mimicpool_warnings)
# Torch's own headers warn under -Wextra; they are third-party.
target_include_directories(mimicpool_trainer SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
# `amo fit` writes module.h5 through the torch-free AMO module (envs/tasks/amo).
target_link_libraries(mimicpool_trainer PRIVATE mimicpool_amo_module)

# trainer/cli: every command of the binary (one place; the domain libraries hold no CLI code).
add_library(mimicpool_cli
  cli/robot_cli.cc
  cli/motion_cli.cc
  cli/retarget_cli.cc
  cli/env_cli.cc
  cli/trainer_cli.cc
  cli/deploy_cli.cc
  cli/amo_cli.cc)
target_link_libraries(mimicpool_cli
  PUBLIC mimicpool_trainer mimicpool_serve mimicpool_tasks mimicpool_motion mimicpool_robot CLI11::CLI11
  PRIVATE nlohmann_json::nlohmann_json mimicpool_warnings)

add_executable(mimicpool main.cc)
target_link_libraries(mimicpool PRIVATE mimicpool_cli mimicpool_warnings)
