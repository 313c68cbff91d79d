# app/: what is built on the libraries below it. config/ (tdvdc_config: model, firmware and device
# files) and device/ (the device program tdvdcd and its loop) link no simulator and are built for
# the box too; src/ is the host's (tdvdc, tdvdc-bench, the studies), built on the simulated drives.
# docs/architecture.md "Layers" has the rule; the top-level CMakeLists.txt checks it.
add_library(tdvdc_config
  config/yaml_checked.cpp
  config/model_file.cpp
  config/firmware_file.cpp
  config/device_file.cpp
)
target_include_directories(tdvdc_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tdvdc_config PUBLIC firmware hal yaml-cpp PRIVATE tdvdc_warnings)

# The programs' command lines (app/device/cli.hpp, docs/cli.md): CLI11, header-only (Debian
# libcli11-dev, architecture all: the cross build uses the same headers).
find_package(CLI11 2.1 CONFIG REQUIRED)

# The device program, tdvdcd, and the device loop both programs run (tdvdc run on the host).
add_library(tdvdc_device
  device/device_loop.cpp device/rt_cycle.cpp device/rt_run.cpp device/telemetry_log.cpp
  device/flight_recorder_writer.cpp device/cpu_dma_latency.cpp device/config_print.cpp device/cli.cpp
)
target_include_directories(tdvdc_device PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/device)
target_link_libraries(tdvdc_device PUBLIC tdvdc_config hal firmware Threads::Threads CLI11::CLI11 PRIVATE tdvdc_warnings)
add_executable(tdvdcd device/tdvdcd.cpp)
target_link_libraries(tdvdcd PRIVATE tdvdc_device tdvdc_warnings)
# What a box needs, and nothing else: `cmake --install BUILD --component device` (docs/deployment.md
# "The box and the program" says why a component install rather than a package).
install(TARGETS tdvdcd RUNTIME DESTINATION bin COMPONENT device)
install(FILES ${PROJECT_SOURCE_DIR}/docs/devices/ur10_can_1khz.yaml DESTINATION share/tdvdc/devices COMPONENT device)
install(FILES ${PROJECT_SOURCE_DIR}/docs/models/ur10_paper_table1.yaml DESTINATION share/tdvdc/models COMPONENT device)
install(FILES ${PROJECT_SOURCE_DIR}/toolchain/tdvdc.service ${PROJECT_SOURCE_DIR}/toolchain/tdvdc-can@.service
        DESTINATION share/tdvdc/systemd COMPONENT device)
install(FILES ${PROJECT_SOURCE_DIR}/docs/deployment.md ${PROJECT_SOURCE_DIR}/docs/device_format.md
              ${PROJECT_SOURCE_DIR}/docs/faults.md
        DESTINATION share/doc/tdvdc COMPONENT device)

if(TDVDC_TARGET_ONLY)
  set(TDVDC_HOST_PROGRAMS OFF)
else()
  set(TDVDC_HOST_PROGRAMS ON)
endif()

if(TDVDC_HOST_PROGRAMS)
# tdvdc_sim_config: scenario and run files, whose plant and experiment parts are the simulated
# drives' options.
add_library(tdvdc_sim_config config/scenario_file.cpp config/run_file.cpp)
target_link_libraries(tdvdc_sim_config PUBLIC tdvdc_config sim_hal PRIVATE tdvdc_warnings)

# The simulated-time runs behind `tdvdc scenario` and `tdvdc tune` (tests use them too).
add_library(tdvdc_app src/firmware_loop.cpp src/host_run.cpp src/runner.cpp src/report.cpp src/tune.cpp src/faults_doc.cpp src/fault_matrix.cpp src/monitor_bench.cpp src/progress.cpp src/tde_margin_check.cpp src/robustness.cpp)
target_include_directories(tdvdc_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(tdvdc_app PUBLIC tdvdc_device tdvdc_sim_config tdvdc_config sim_hal hal firmware Threads::Threads CLI11::CLI11 PRIVATE nlohmann_json::nlohmann_json tdvdc_warnings)

add_executable(tdvdc src/main.cpp src/demo.cpp)
target_link_libraries(tdvdc PRIVATE tdvdc_app tdvdc_warnings)
target_compile_definitions(tdvdc PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
endif()

# `tdvdc --version`: the project version and the source's git commit at configure time ("unknown"
# outside a git checkout, e.g. a tarball; re-run cmake to refresh it after committing).
set(TDVDC_GIT_COMMIT unknown)
find_package(Git QUIET)
if(Git_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --show-toplevel WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE _git_top OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _git_rc ERROR_QUIET)
  # Only this project's own checkout: a tarball unpacked inside another repository is "unknown".
  if(_git_rc EQUAL 0 AND _git_top STREQUAL PROJECT_SOURCE_DIR)
    execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE _git_describe OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _git_rc ERROR_QUIET)
    if(_git_rc EQUAL 0 AND NOT _git_describe STREQUAL "")
      set(TDVDC_GIT_COMMIT ${_git_describe})
    endif()
  endif()
endif()
set_property(SOURCE src/main.cpp device/tdvdcd.cpp APPEND PROPERTY COMPILE_DEFINITIONS
             TDVDC_VERSION="${PROJECT_VERSION}" TDVDC_GIT_COMMIT="${TDVDC_GIT_COMMIT}")
if(NOT TDVDC_HOST_PROGRAMS)
  return()
endif()

# Wake-up latency: the cyclictest harness and the percentile definition our loop shares with it.
add_library(tdvdc_cyclictest src/cyclictest.cpp)
target_include_directories(tdvdc_cyclictest PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(tdvdc_cyclictest PRIVATE tdvdc_warnings)

if(TDVDC_BUILD_BENCH)
  # Orocos KDL: a peer for the inverse-dynamics benchmark and its cross-check test only; nothing
  # else may link tdvdc_kdl_peer. GLOBAL so that tests/ (which links the peer) sees the target.
  find_package(PkgConfig)
  if(PkgConfig_FOUND)
    pkg_check_modules(OROCOS_KDL IMPORTED_TARGET GLOBAL orocos-kdl>=1.4)
  endif()
  if(NOT OROCOS_KDL_FOUND)
    message(FATAL_ERROR "TDVDC_BUILD_BENCH is ON but Orocos KDL (pkg-config module 'orocos-kdl' >= 1.4) "
                        "was not found: install the Debian package liborocos-kdl-dev "
                        "(toolchain/bootstrap.sh does), or configure with -DTDVDC_BUILD_BENCH=OFF")
  endif()
  add_library(tdvdc_kdl_peer src/kdl_peer.cpp)
  target_include_directories(tdvdc_kdl_peer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # KDL's headers stay inside kdl_peer.cpp; an imported target's include directories are SYSTEM.
  target_link_libraries(tdvdc_kdl_peer PUBLIC firmware PRIVATE PkgConfig::OROCOS_KDL tdvdc_warnings)

  add_executable(tdvdc-bench src/bench.cpp)
  target_link_libraries(tdvdc-bench PRIVATE tdvdc_app tdvdc_kdl_peer tdvdc_cyclictest nlohmann_json::nlohmann_json tdvdc_warnings)
  target_compile_definitions(tdvdc-bench PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
endif()

# `tdvdc run` on the host (host_run.cpp) and the CSV comparison behind the release-vs-debug check (docs/executive.md).
target_sources(tdvdc_app PRIVATE src/csv_diff.cpp src/drives_cmd.cpp)

# `tdvdc decode`: candump logs decoded per docs/protocol.md (in the library: tests use it too).
target_sources(tdvdc_app PRIVATE src/decode_cmd.cpp)

# `tdvdc soak`: fault-free segments in simulated time, false detections per hour (docs/fault_monitor.md).
target_sources(tdvdc_app PRIVATE src/soak.cpp)

# `tdvdc check-config`: a run file or scenario validated and printed resolved (docs/cli.md "check-config").
target_sources(tdvdc_app PRIVATE src/check_config.cpp)
