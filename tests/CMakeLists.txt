find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test helpers (reference-file lookup).
add_library(mimicpool_test_util INTERFACE)
target_include_directories(mimicpool_test_util INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

function(mimicpool_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main mimicpool_test_util mimicpool_warnings)
  target_compile_definitions(${name} PRIVATE MIMICPOOL_BINARY="$<TARGET_FILE:mimicpool>")
  add_dependencies(${name} mimicpool)  # tests drive the binary too
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
endfunction()

mimicpool_test(envs_tests
  envs/config_test.cc
  envs/robot_test.cc
  envs/robot_checks_test.cc)
target_link_libraries(envs_tests PRIVATE mimicpool_robot)

mimicpool_test(motion_io_tests motion_data/motion_dataset_test.cc)
target_link_libraries(motion_io_tests PRIVATE mimicpool_motion_io)
mimicpool_test(motion_tests motion_data/motion_kinematics_test.cc)
target_link_libraries(motion_tests PRIVATE mimicpool_motion)
mimicpool_test(motion_check_tests motion_data/motion_check_test.cc)
target_link_libraries(motion_check_tests PRIVATE mimicpool_motion)
mimicpool_test(tracking_tests envs/tracking_rewards_test.cc envs/tracking_env_test.cc envs/h2o_metrics_test.cc
  envs/task_test.cc)
target_link_libraries(tracking_tests PRIVATE mimicpool_tasks)
mimicpool_test(retarget_tests motion_data/retarget_test.cc)
target_link_libraries(retarget_tests PRIVATE mimicpool_motion)
mimicpool_test(motion_synth_tests motion_data/motion_synth_test.cc)
target_link_libraries(motion_synth_tests PRIVATE mimicpool_motion)
mimicpool_test(trainer_tests trainer/ppo_test.cc trainer/train_e2e_test.cc trainer/learning_smoke_test.cc
  trainer/distill_test.cc trainer/clean_test.cc)
find_package(Torch REQUIRED)
target_include_directories(trainer_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(trainer_tests PRIVATE mimicpool_trainer mimicpool_motion nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})

mimicpool_test(distributed_tests trainer/distributed_test.cc)
target_include_directories(distributed_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(distributed_tests PRIVATE mimicpool_trainer mimicpool_motion ${TORCH_LIBRARIES})

mimicpool_test(cli_tests trainer/cli_test.cc)
target_link_libraries(cli_tests PRIVATE mimicpool_motion_io)

# Includes point one way (docs/architecture.md's layers).
add_test(NAME Layers.IncludesPointOneWay COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_layers.sh ${CMAKE_SOURCE_DIR})
