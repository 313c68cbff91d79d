cmake_minimum_required(VERSION 3.25)
project(tdvdc VERSION 0.1.0 LANGUAGES CXX)

# Real-time controller firmware for a UR10-class arm that keeps its Cartesian path when a joint
# actuator dies (TD-VDC). See README.md and docs/architecture.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(TDVDC_RTCHECK "Build with EIGEN_RUNTIME_NO_MALLOC and the real-time allocation guard" OFF)
option(TDVDC_BUILD_TESTS "Build the test suite" ON)
option(TDVDC_BUILD_BENCH "Build tdvdc-bench (needs Orocos KDL; runs cyclictest from rt-tests)" ON)

# The target-only build, for the controller box (aarch64: the cross-aarch64 preset,
# toolchain/aarch64-linux-gnu.cmake): firmware, hal, the firmware's configuration (tdvdc_config) and
# their unit tests. No simulator (MuJoCo is host-only), no programs, benchmark or HIL tests. On by
# default when cross-compiling (docs/deployment.md "Cross-compiling for aarch64").
if(CMAKE_CROSSCOMPILING)
  option(TDVDC_TARGET_ONLY "Build firmware, hal, tdvdc_config and their unit tests only (no MuJoCo)" ON)
else()
  option(TDVDC_TARGET_ONLY "Build firmware, hal, tdvdc_config and their unit tests only (no MuJoCo)" OFF)
endif()
if(TDVDC_TARGET_ONLY)
  set(TDVDC_BUILD_BENCH OFF)  # the benchmark compares against MuJoCo and KDL
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/toolchain/cmake)
if(NOT TDVDC_TARGET_ONLY)
  find_package(MuJoCo 2.2.2 EXACT REQUIRED)
endif()
if(CMAKE_CROSSCOMPILING)
  find_package(TargetYamlCpp REQUIRED)  # toolchain/cmake/FindTargetYamlCpp.cmake says why
else()
  find_package(yaml-cpp 0.7 REQUIRED)
endif()
find_package(nlohmann_json 3 REQUIRED)  # the JSON outputs (app/src/json_out.hpp)
find_package(Threads REQUIRED)

# Warnings are errors for our code only (not for third-party headers, which come in as SYSTEM).
add_library(tdvdc_warnings INTERFACE)
target_compile_options(tdvdc_warnings INTERFACE -Wall -Wextra -Wpedantic -Werror)
if(TDVDC_RTCHECK)
  add_library(tdvdc_rtcheck_flags INTERFACE)
  target_compile_definitions(tdvdc_rtcheck_flags INTERFACE EIGEN_RUNTIME_NO_MALLOC TDVDC_RTCHECK=1)
  target_link_libraries(tdvdc_warnings INTERFACE tdvdc_rtcheck_flags)
endif()

# Where the shipped data (model files, scenarios) lives; tests and the program find it here
# unless told otherwise.
set(TDVDC_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/docs)

add_subdirectory(firmware)
add_subdirectory(hal)
if(NOT TDVDC_TARGET_ONLY)
  add_subdirectory(sim_hal)
endif()
# Target-only: of app/ the firmware's configuration and the device program (tdvdcd) only.
add_subdirectory(app)

if(TDVDC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# The architecture rule: firmware/ depends on Eigen and the standard library only. Fail the
# configure (not a test run later) the moment it gains another dependency.
get_target_property(_fw_deps firmware LINK_LIBRARIES)
foreach(_dep IN LISTS _fw_deps)
  if(NOT _dep MATCHES "^(Eigen3::Eigen|tdvdc_warnings|\\$<LINK_ONLY:tdvdc_warnings>)$")
    message(FATAL_ERROR "firmware links '${_dep}': firmware/ may depend on Eigen3::Eigen and the "
                        "standard library only (see docs/architecture.md)")
  endif()
endforeach()
# The device program and its configuration link no simulator (a controller box has no MuJoCo): the
# configure fails the moment tdvdcd, its loop library or the configuration gains sim_hal or MuJoCo.
foreach(_target IN ITEMS tdvdc_config tdvdc_device tdvdcd)
  get_target_property(_deps ${_target} LINK_LIBRARIES)
  foreach(_dep IN LISTS _deps)
    if(_dep MATCHES "sim_hal|mujoco|MuJoCo|tdvdc_app|tdvdc_sim_config")
      message(FATAL_ERROR "${_target} links '${_dep}': the device program and its configuration must build "
                          "without the simulator and the host's studies (see docs/architecture.md)")
    endif()
  endforeach()
endforeach()
get_target_property(_fw_inc firmware INCLUDE_DIRECTORIES)
foreach(_dir IN LISTS _fw_inc)
  # Judge the path below the source tree only (a checkout in a directory named like "can" is no CAN
  # include).
  string(REPLACE "${CMAKE_SOURCE_DIR}/" "" _dir_rel "${_dir}")
  if(_dir_rel MATCHES "mujoco|yaml|can")
    message(FATAL_ERROR "firmware includes '${_dir}': firmware/ may use Eigen only")
  endif()
endforeach()

# libFuzzer harnesses (tests/fuzz/), only with the `fuzz` preset (clang).
option(TDVDC_FUZZ "Build the libFuzzer harnesses (clang; the fuzz preset)" OFF)
if(TDVDC_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
