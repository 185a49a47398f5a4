cmake_minimum_required(VERSION 3.25)
project(mimicpool LANGUAGES C CXX VERSION 0.1.0)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(MIMICPOOL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MIMICPOOL_LIBFUZZER "Build the fuzz targets for libFuzzer (clang; scripts/fuzz.sh) instead of their corpus replays" OFF)

# Debian's mujocoConfig.cmake names a missing qhull include directory, so the library is found by hand.
find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
find_library(MUJOCO_LIBRARY mujoco REQUIRED)
add_library(mujoco_lib INTERFACE)
target_include_directories(mujoco_lib SYSTEM INTERFACE ${MUJOCO_INCLUDE_DIR})
target_link_libraries(mujoco_lib INTERFACE ${MUJOCO_LIBRARY})
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)

# Warnings for the project's own code only (third-party headers are included as SYSTEM).
add_library(mimicpool_warnings INTERFACE)
target_compile_options(mimicpool_warnings INTERFACE -Wall -Wextra -Wno-unused-parameter)

# The source tree is where default configs and assets are found when the binary is run elsewhere.
add_compile_definitions(MIMICPOOL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

include_directories(${CMAKE_CURRENT_SOURCE_DIR})

add_subdirectory(envs)
add_subdirectory(motion_data)
add_subdirectory(trainer)

if(MIMICPOOL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
