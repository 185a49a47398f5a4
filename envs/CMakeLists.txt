# envs/common: configuration, errors, files, threads. No MuJoCo, no torch.
add_library(mimicpool_common
  common/config.cc
  common/files.cc
  common/threads.cc
  common/progress.cc)
target_link_libraries(mimicpool_common
  PUBLIC tomlplusplus::tomlplusplus TBB::tbb
  PRIVATE mimicpool_warnings ${CMAKE_DL_LIBS})

# envs/mujoco: model loading, error routing, data sizing.
add_library(mimicpool_mujoco mujoco/mj_util.cc)
target_link_libraries(mimicpool_mujoco
  PUBLIC mujoco_lib mimicpool_common
  PRIVATE mimicpool_warnings)

# envs/robot: robot config resolved against the model, PD control, model checks and physics bench.
add_library(mimicpool_robot
  robot/robot_config.cc
  robot/robot.cc
  robot/pd_controller.cc
  robot/robot_checks.cc
  robot/physics_bench.cc
  robot/robot_cli.cc)
target_link_libraries(mimicpool_robot
  PUBLIC mimicpool_mujoco Eigen3::Eigen CLI11::CLI11
  PRIVATE mimicpool_warnings Threads::Threads)
