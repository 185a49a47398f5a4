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

# The offscreen renderer (OSMesa), PNG, contact sheets, the ffmpeg video writer: torch-free.
mimicpool_test(render_tests envs/render_test.cc)
target_link_libraries(render_tests PRIVATE mimicpool_render mimicpool_robot)

mimicpool_test(motion_io_tests motion_data/motion_dataset_test.cc)
target_link_libraries(motion_io_tests PRIVATE mimicpool_motion_io)
mimicpool_test(motion_tests motion_data/motion_kinematics_test.cc motion_data/library_store_test.cc motion_data/amo_test.cc motion_data/segment_sampler_test.cc
  motion_data/motion_concat_test.cc)
target_link_libraries(motion_tests PRIVATE mimicpool_motion)
mimicpool_test(motion_check_tests motion_data/motion_check_test.cc)
target_link_libraries(motion_check_tests PRIVATE mimicpool_motion)
mimicpool_test(tracking_tests envs/tracking_rewards_test.cc envs/tracking_env_test.cc envs/tracking_mirror_test.cc envs/tracking_assist_test.cc envs/tracking_dr_curriculum_test.cc envs/h2o_metrics_test.cc
  envs/task_test.cc envs/foot_geometry_test.cc envs/terms_test.cc)
target_link_libraries(tracking_tests PRIVATE mimicpool_tasks)
mimicpool_test(amo_task_tests envs/amo_task_test.cc)
target_link_libraries(amo_task_tests PRIVATE mimicpool_tasks)
mimicpool_test(retarget_tests motion_data/retarget_test.cc)
target_link_libraries(retarget_tests PRIVATE mimicpool_motion)
mimicpool_test(motion_synth_tests motion_data/motion_synth_test.cc)
target_link_libraries(motion_synth_tests PRIVATE mimicpool_motion)
mimicpool_test(trainer_tests trainer/ppo_test.cc trainer/flat_adam_test.cc trainer/train_e2e_test.cc trainer/learning_smoke_test.cc
  trainer/distill_test.cc trainer/clean_test.cc)
find_package(Torch REQUIRED)
target_include_directories(trainer_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(trainer_tests PRIVATE mimicpool_trainer mimicpool_motion nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})

mimicpool_test(distributed_tests trainer/distributed_test.cc)
target_include_directories(distributed_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(distributed_tests PRIVATE mimicpool_trainer mimicpool_motion ${TORCH_LIBRARIES})

mimicpool_test(deploy_tests trainer/deploy_test.cc)
target_include_directories(deploy_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(deploy_tests PRIVATE mimicpool_trainer mimicpool_runtime mimicpool_motion nlohmann_json::nlohmann_json
  ${TORCH_LIBRARIES})

# AMO's module: `amo fit`, its TorchScript export and the torch-free evaluator of module.h5.
mimicpool_test(amo_tests trainer/amo_fit_test.cc)
target_include_directories(amo_tests SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
target_link_libraries(amo_tests PRIVATE mimicpool_trainer mimicpool_amo_module mimicpool_motion ${TORCH_LIBRARIES})

# TWIST's and TWIST2's wire forms, the reference guard and the state keys: torch-free.
mimicpool_test(wire_tests trainer/twist_wire_test.cc)
target_link_libraries(wire_tests PRIVATE mimicpool_deploy mimicpool_robot)

mimicpool_test(serve_tests trainer/serve_test.cc)
target_link_libraries(serve_tests PRIVATE mimicpool_common mimicpool_motion_io nlohmann_json::nlohmann_json)

mimicpool_test(cli_tests trainer/cli_test.cc trainer/policy_spec_test.cc trainer/play_cli_test.cc
  trainer/amo_cli_test.cc)
target_link_libraries(cli_tests PRIVATE mimicpool_motion_io mimicpool_deploy nlohmann_json::nlohmann_json)

# Includes point one way (docs/architecture.md's layers).
add_test(NAME Layers.IncludesPointOneWay COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_layers.sh ${CMAKE_SOURCE_DIR})
# No function over 80 lines outside tests (a "long-function:" comment with the reason exempts one).
add_test(NAME Style.NoFunctionOver80Lines COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/function_lengths.py --max 80
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})

# Fuzz targets (tests/fuzz, docs/reliability.md): the normal build replays each over its seed corpus and the
# inputs fuzzing found (tests/fuzz/regressions); scripts/fuzz.sh builds them for libFuzzer
# (-DMIMICPOOL_LIBFUZZER=ON, clang, ASan + UBSan).
set(fuzz_libs_g1_csv mimicpool_motion)
set(fuzz_libs_config mimicpool_common)
set(fuzz_srcs_config ${CMAKE_SOURCE_DIR}/trainer/train_config.cc)
set(fuzz_libs_dataset mimicpool_motion_io)
set(fuzz_libs_policy_json mimicpool_deploy)
set(fuzz_libs_bvh mimicpool_motion)
set(fuzz_libs_twist_mimic mimicpool_deploy)
foreach(t g1_csv config dataset policy_json bvh twist_mimic)
  if(MIMICPOOL_LIBFUZZER)
    add_executable(${t}_fuzz fuzz/${t}_fuzz.cc ${fuzz_srcs_${t}})
    target_link_options(${t}_fuzz PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${t}_fuzz fuzz/${t}_fuzz.cc fuzz/replay_main.cc ${fuzz_srcs_${t}})
    add_test(NAME Fuzz.${t}_corpus COMMAND ${t}_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${t}
             ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions/${t})
  endif()
  target_link_libraries(${t}_fuzz PRIVATE ${fuzz_libs_${t}} mimicpool_test_util)
endforeach()

# ONNX export (scripts/export_onnx.py): tiny policies trained and exported by the binary, the ONNX graph checked
# and evaluated with numpy against TorchScript; mismatched or damaged inputs refused. Debian python3-onnx, -torch.
add_test(NAME Onnx.ExportMatchesTorchScript
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/trainer/onnx_test.py $<TARGET_FILE:mimicpool> ${CMAKE_SOURCE_DIR})

# Other stacks' motion files (scripts/import_motion.py): GMR's pickle, mjlab's npz. Debian python3-numpy, -h5py.
add_test(NAME ImportMotion.GmrPickleAndMjlabNpz
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/motion_data/import_motion_test.py $<TARGET_FILE:mimicpool> ${CMAKE_SOURCE_DIR})

# Fault injection: a full disk (LD_PRELOAD shim), damaged and mismatched checkpoints.
add_library(mimicpool_enospc_shim SHARED fault/enospc_shim.c)
target_link_libraries(mimicpool_enospc_shim PRIVATE ${CMAKE_DL_LIBS})
mimicpool_test(fault_tests trainer/fault_test.cc)
target_link_libraries(fault_tests PRIVATE mimicpool_common)
target_compile_definitions(fault_tests PRIVATE MIMICPOOL_ENOSPC_SHIM="$<TARGET_FILE:mimicpool_enospc_shim>")
add_dependencies(fault_tests mimicpool_enospc_shim)

# Crash consistency: kill -9 of synth, import, train and clean at random moments (50 kills).
add_test(NAME CrashConsistency.Kill9 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/crash/kill9.sh $<TARGET_FILE:mimicpool> 50)
