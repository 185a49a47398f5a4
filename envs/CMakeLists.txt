# envs/common: configuration, errors, files, threads. No MuJoCo, no torch.
add_library(mimicpool_common
  common/config.cc
  common/files.cc
  common/threads.cc
  common/stop_signal.cc
  common/progress.cc
  common/linear_schedule.cc)
target_link_libraries(mimicpool_common
  PUBLIC tomlplusplus::tomlplusplus TBB::tbb
  PRIVATE mimicpool_warnings ${CMAKE_DL_LIBS})

# envs/mujoco: model loading, error routing, data sizing.
add_library(mimicpool_mujoco mujoco/mj_util.cc)
target_link_libraries(mimicpool_mujoco
  PUBLIC mujoco_lib mimicpool_common
  PRIVATE mimicpool_warnings)

# envs/robot: robot config resolved against the model, PD control, the shared robot simulation, model checks
# and physics bench.
add_library(mimicpool_robot
  robot/robot_config.cc
  robot/robot.cc
  robot/robot_mirror.cc
  robot/pd_controller.cc
  robot/robot_sim.cc
  robot/robot_checks.cc
  robot/robot_compare.cc
  robot/physics_bench.cc)
target_link_libraries(mimicpool_robot
  PUBLIC mimicpool_mujoco Eigen3::Eigen
  PRIVATE mimicpool_warnings Threads::Threads)

# envs/core: the generic pool (knows nothing of tasks).
add_library(mimicpool_pool core/env_pool.cc)
target_link_libraries(mimicpool_pool PUBLIC mimicpool_common TBB::tbb PRIVATE mimicpool_warnings)

# envs/randomization: domain randomisation terms.
add_library(mimicpool_randomization randomization/randomizer.cc)
target_link_libraries(mimicpool_randomization PUBLIC mimicpool_robot PRIVATE mimicpool_warnings)

# envs/tasks: the task interface and registry, the tasks (tracking, stand).
add_library(mimicpool_tasks
  tasks/task.cc
  tasks/task_registry.cc
  tasks/obs_layout.cc
  tasks/h2o_metrics.cc
  tasks/tracking/tracking_config.cc
  tasks/tracking/observations.cc
  tasks/tracking/rewards.cc
  tasks/tracking/root_assist.cc
  tasks/tracking/tracking_env.cc
  tasks/tracking/tracking_env_state.cc
  tasks/tracking/tracking_task.cc
  tasks/stand/stand_task.cc
  tasks/amo/amo_config.cc
  tasks/amo/amo_observations.cc
  tasks/amo/amo_rewards.cc
  tasks/amo/amo_task.cc)
target_link_libraries(mimicpool_tasks
  PUBLIC mimicpool_pool mimicpool_randomization mimicpool_motion mimicpool_amo_module
  PRIVATE mimicpool_warnings)

# envs/render: offscreen rendering (MuJoCo's renderer on OSMesa, no display or GPU), PNG files and contact
# sheets (libpng), MP4 through the ffmpeg program. Torch-free; only `mimicpool play` and its tests use it.
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
find_package(PNG REQUIRED)
add_library(mimicpool_render
  render/offscreen_renderer.cc
  render/image_io.cc
  render/video_writer.cc)
target_include_directories(mimicpool_render SYSTEM PRIVATE ${OSMESA_INCLUDE_DIR})
target_link_libraries(mimicpool_render
  PUBLIC mimicpool_mujoco
  PRIVATE ${OSMESA_LIBRARY} PNG::PNG mimicpool_warnings)

# ---------------------------------------------------------------------------------------------------------
# envs/tasks/amo: AMO's module without torch (module.h5 from `mimicpool amo fit`, evaluated with Eigen).
# Kept apart from mimicpool_tasks so that the AMO task and the trainer can both link it.
add_library(mimicpool_amo_module tasks/amo/amo_module.cc)
target_link_libraries(mimicpool_amo_module
  PUBLIC mimicpool_motion_io Eigen3::Eigen
  PRIVATE mimicpool_motion mimicpool_warnings)
