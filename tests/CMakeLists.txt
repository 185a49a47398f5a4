find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test helpers (reference-file lookup).
add_library(mimicpool_test_util INTERFACE)
target_include_directories(mimicpool_test_util INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

function(mimicpool_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main mimicpool_test_util mimicpool_warnings)
  target_compile_definitions(${name} PRIVATE MIMICPOOL_BINARY="$<TARGET_FILE:mimicpool>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "OPENBLAS_NUM_THREADS=1")
endfunction()

mimicpool_test(envs_tests
  envs/config_test.cc
  envs/robot_test.cc
  envs/robot_checks_test.cc)
target_link_libraries(envs_tests PRIVATE mimicpool_robot)
