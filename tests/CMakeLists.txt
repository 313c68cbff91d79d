find_package(GTest 1.12 REQUIRED)
include(GoogleTest)

# The malloc-level allocation counter the no-allocation tests share.
add_library(tdvdc_alloc_counter OBJECT alloc_counter.cpp)
target_link_libraries(tdvdc_alloc_counter PRIVATE tdvdc_warnings)

# The target-only build (cross-compiled; no simulator): its own list of unit tests.
if(TDVDC_TARGET_ONLY)
  include(cross/target_tests.cmake)
  return()
endif()

# One executable per area; ctest sees every TEST() separately.
function(tdvdc_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tdvdc_sim_config tdvdc_config sim_hal hal firmware GTest::gtest_main GTest::gmock tdvdc_warnings)
  target_compile_definitions(${name} PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 ${TDVDC_TEST_PROPERTIES})
endfunction()

tdvdc_test(test_model_file test_model_file.cpp)
tdvdc_test(test_kinematics_dynamics test_kinematics_dynamics.cpp)
tdvdc_test(test_plant test_plant.cpp)
tdvdc_test(test_sim_drives test_sim_drives.cpp)
tdvdc_test(test_ik_jacobian test_ik_jacobian.cpp)
target_link_libraries(test_ik_jacobian PRIVATE tdvdc_alloc_counter)
tdvdc_test(test_baselines test_baselines.cpp)
target_link_libraries(test_baselines PRIVATE tdvdc_alloc_counter)

# The demo (PD + gravity, no fault handling) must run and end well.
add_test(NAME tdvdc_demo_runs COMMAND tdvdc demo --duration 2.5 --fault-time 1.0)
set_tests_properties(tdvdc_demo_runs PROPERTIES PASS_REGULAR_EXPRESSION "drive 5 statusword 0x0037 -> 0x0008 \\(FAULT\\)")
add_test(NAME tdvdc_rejects_bad_fault_joint COMMAND tdvdc demo --fault-joint 7)
set_tests_properties(tdvdc_rejects_bad_fault_joint PROPERTIES WILL_FAIL TRUE)
# tdvdc budget: exit 0 feasible (the vcan run file: n/a), 1 over 100 % (six drives on one classic
# 1 Mbit/s interface at 10 kHz), 2 bad input (a bit rate no controller has); tdvdc drives refuses a
# run file whose backend is sim (exit 2: a refused configuration, docs/cli.md) (docs/run_format.md, "The bus section").
add_test(NAME tdvdc_budget_exit_codes
         COMMAND sh -c "set -u; t=$0; docs=$1; f=\"$PWD/budget_over.yaml\"
  printf 'scenario: %s/scenarios/paper_ur10_j5.yaml\\nduration_s: 1\\nbus:\\n  backend: socketcan\\n  interfaces: [{name: can0, bitrate: BPS}]\\n  drives: [{joint: 1, interface: can0, node_id: 1}, {joint: 2, interface: can0, node_id: 2}, {joint: 3, interface: can0, node_id: 3}, {joint: 4, interface: can0, node_id: 4}, {joint: 5, interface: can0, node_id: 5}, {joint: 6, interface: can0, node_id: 6}]\\n' \"$docs\" >\"$f.in\"
  sed s/BPS/1000000/ \"$f.in\" >\"$f\"; \"$t\" budget \"$docs/runs/paper_ur10_j5_vcan.yaml\"; a=$?; \"$t\" budget \"$f\"; b=$?
  sed s/BPS/300000/ \"$f.in\" >\"$f\"; \"$t\" budget \"$f\"; c=$?
  \"$t\" drives --config \"$docs/runs/paper_ur10_j5_rt.yaml\"; d=$?
  echo \"exit codes: $a $b $c $d\"; [ $a -eq 0 ] && [ $b -eq 1 ] && [ $c -eq 2 ] && [ $d -eq 2 ]" $<TARGET_FILE:tdvdc> ${TDVDC_DATA_DIR})
tdvdc_test(test_tdvdc test_tdvdc.cpp)
tdvdc_test(test_no_alloc test_no_alloc.cpp)
target_link_libraries(test_no_alloc PRIVATE tdvdc_app tdvdc_alloc_counter)
tdvdc_test(test_scenarios test_scenarios.cpp)
target_link_libraries(test_scenarios PRIVATE tdvdc_app nlohmann_json::nlohmann_json)

# README's first command, end to end: the table, results.json, CSVs and plots.
add_test(NAME main_job_paper_ur10_j5
         COMMAND ${CMAKE_COMMAND} -DTDVDC=$<TARGET_FILE:tdvdc> -DSCENARIO=${TDVDC_DATA_DIR}/scenarios/paper_ur10_j5.yaml
                 -DOUT=${CMAKE_BINARY_DIR}/test-out/paper_ur10_j5 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_main_job.cmake)
set_tests_properties(main_job_paper_ur10_j5 PROPERTIES TIMEOUT 600)
tdvdc_test(test_fault_codes test_fault_codes.cpp)
target_link_libraries(test_fault_codes PRIVATE tdvdc_app)
tdvdc_test(test_flight_recorder test_flight_recorder.cpp)
target_link_libraries(test_flight_recorder PRIVATE tdvdc_app tdvdc_alloc_counter)
tdvdc_test(test_fault_monitor test_fault_monitor.cpp)
tdvdc_test(test_mode_machine test_mode_machine.cpp)
target_link_libraries(test_mode_machine PRIVATE tdvdc_alloc_counter)
tdvdc_test(test_cyclictest_parse test_cyclictest_parse.cpp)
target_link_libraries(test_cyclictest_parse PRIVATE tdvdc_cyclictest)
if(TDVDC_BUILD_BENCH)  # KDL is a benchmark-only dependency
  tdvdc_test(test_kdl_peer test_kdl_peer.cpp)
  target_link_libraries(test_kdl_peer PRIVATE tdvdc_kdl_peer)
endif()
tdvdc_test(test_spsc_ring test_spsc_ring.cpp)
target_link_libraries(test_spsc_ring PRIVATE tdvdc_alloc_counter)
tdvdc_test(test_telemetry_log test_telemetry_log.cpp)
target_link_libraries(test_telemetry_log PRIVATE tdvdc_app)
tdvdc_test(test_parallel_for test_parallel_for.cpp)
target_link_libraries(test_parallel_for PRIVATE tdvdc_app)
tdvdc_test(test_executive test_executive.cpp)
target_link_libraries(test_executive PRIVATE hal tdvdc_alloc_counter Threads::Threads)
tdvdc_test(test_fault_handling test_fault_handling.cpp)
target_link_libraries(test_fault_handling PRIVATE tdvdc_app)
# Long system runs (minutes in release, ~30 min under the sanitizers): label "long". The 1 h soak
# takes ~4 min on two idle cores and much longer on a loaded machine: an hour's timeout.
set(TDVDC_TEST_PROPERTIES LABELS long TIMEOUT 3600)
tdvdc_test(test_long_runs test_long_runs.cpp)
tdvdc_test(test_family_bars test_family_bars.cpp)
unset(TDVDC_TEST_PROPERTIES)
target_link_libraries(test_long_runs PRIVATE tdvdc_app)
target_link_libraries(test_family_bars PRIVATE tdvdc_app nlohmann_json::nlohmann_json)

# The real-time run mode (issue 5): run files, determinism, no allocation over every mode, the
# overrun reaction, the watchdog's trip; then a 10 s wall-clock run of the example run file at
# 10 kHz, permissive, which must complete and print its statistics (no deadline is asserted:
# this VM is not real-time).
tdvdc_test(test_rt_run test_rt_run.cpp)
target_link_libraries(test_rt_run PRIVATE tdvdc_app tdvdc_alloc_counter)
# The device program's files and loop (app/config/device_file.hpp, app/device/).
tdvdc_test(test_device test_device.cpp)
target_link_libraries(test_device PRIVATE tdvdc_app tdvdc_alloc_counter)
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/test-out/rt_run)
# Flight recordings are never overwritten (flight_<n> counts up): start from an empty directory.
add_test(NAME rt_run_clean_output COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_BINARY_DIR}/test-out/rt_run/out)
set_tests_properties(rt_run_clean_output PROPERTIES FIXTURES_SETUP rt_run_output)
add_test(NAME rt_run_paper_ur10_j5_wall_clock
         COMMAND tdvdc run --config ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_rt.yaml
         WORKING_DIRECTORY ${CMAKE_BINARY_DIR}/test-out/rt_run)
set_tests_properties(rt_run_paper_ur10_j5_wall_clock PROPERTIES
                     PASS_REGULAR_EXPRESSION "run complete: 100000 cycles, final mode [a-z_]+, [0-9]+ fault\\(s\\), [0-9]+ overrun\\(s\\), [0-9]+ dropped"
                     TIMEOUT 180 RUN_SERIAL TRUE FIXTURES_REQUIRED rt_run_output)
# The real-time path makes no system call (seccomp in a forked child). Label nosan: the
# sanitizer runtimes make system calls of their own inside the cycle (ASan probes memory with
# pipe2), so the sanitizer presets leave it out; release (CI) and rtcheck run it.
set(TDVDC_TEST_PROPERTIES LABELS nosan)
tdvdc_test(test_no_syscall test_no_syscall.cpp)
target_link_libraries(test_no_syscall PRIVATE tdvdc_app)
unset(TDVDC_TEST_PROPERTIES)

# The assembly, the bus adapter and the backend choice.
tdvdc_test(test_assembly test_assembly.cpp)
target_link_libraries(test_assembly PRIVATE tdvdc_app)

# The firmware's configuration without the simulator: tdvdc_config and the firmware only.
add_executable(test_firmware_config test_firmware_config.cpp)
target_link_libraries(test_firmware_config PRIVATE tdvdc_config firmware GTest::gtest_main tdvdc_warnings)
target_compile_definitions(test_firmware_config PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
gtest_discover_tests(test_firmware_config DISCOVERY_TIMEOUT 60)
get_target_property(_fc_deps test_firmware_config LINK_LIBRARIES)
if(_fc_deps MATCHES "sim_hal|MuJoCo")
  message(FATAL_ERROR "test_firmware_config must not link the simulator: ${_fc_deps}")
endif()

# The CiA 301 / 402 frame codec of the SocketCAN backend (docs/protocol.md); cross-checks against
# can-utils when it is installed.
tdvdc_test(test_cia402_codec test_cia402_codec.cpp)

# Hardware-in-the-loop plumbing on a real vcan, native or under User-mode Linux (label hil, docs/hil.md).
add_subdirectory(hil)

# The CAN bus budget (hal/include/tdvdc/hal/bus_budget.hpp; docs/deployment.md "CAN"), and the
# program that prints the topology table of docs/deployment.md (build/bin/bus_budget_table).
tdvdc_test(test_bus_budget test_bus_budget.cpp)
add_executable(bus_budget_table bus_budget_table.cpp)
target_link_libraries(bus_budget_table PRIVATE hal tdvdc_warnings)

# The systemd units of toolchain/ (docs/deployment.md, "Running as a service"): `systemd-analyze
# verify` without a single message, and tdvdc.service's own command line run with the built tdvdc on
# the box's example run file (in-process drives behind the codec, simulated time). Label deploy.
add_test(NAME deploy_systemd_verify
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_systemd_units.sh ${PROJECT_SOURCE_DIR}/toolchain
                 $<TARGET_FILE:tdvdc> $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/devices/ur10_can_1khz.yaml
                 ${TDVDC_DATA_DIR}/runs/ur10_can_1khz.yaml ${CMAKE_BINARY_DIR}/test-out/deploy)
set_tests_properties(deploy_systemd_verify PROPERTIES LABELS deploy TIMEOUT 120)
# The box's install: the device component holds tdvdcd, its example device file and model, the
# units and the box's documents, and nothing else; ldd tdvdcd names no MuJoCo. Label deploy.
add_test(NAME deploy_device_install
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_device_install.sh ${CMAKE_BINARY_DIR}
                 ${CMAKE_BINARY_DIR}/test-out/device_install)
set_tests_properties(deploy_device_install PROPERTIES LABELS deploy TIMEOUT 120)
# What tdvdc.service grants is enough and what it withholds is not needed: a wall-clock SocketCAN
# run on vcan0 as uid 65534 with no capability and only the unit's LimitRTPRIO / LimitMEMLOCK, its
# socket families (strace) within the unit's RestrictAddressFamilies (tests/deploy/
# check_service_sandbox.sh), on the box's example device file (1 kHz) moved onto vcan0..2.
# Label hil: it needs a vcan, as root in the guest.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  set(_deploy_san_label nosan)  # a sanitized binary cannot run inside User-mode Linux (tests/hil)
endif()
add_test(NAME hil_service_sandbox
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hil/run_on_vcan.sh --vcan 3 --timeout 240 --
                 ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_service_sandbox.sh $<TARGET_FILE:tdvdc> $<TARGET_FILE:tdvdcd>
                 ${TDVDC_DATA_DIR}/runs/ur10_can_1khz.yaml ${PROJECT_SOURCE_DIR}/toolchain/tdvdc.service
                 ${CMAKE_BINARY_DIR}/test-out/service_sandbox)
# 1 GiB for the guest: the run locks ~104 MiB, and the drive server runs beside it.
set_tests_properties(hil_service_sandbox PROPERTIES LABELS "hil;deploy;${_deploy_san_label}" TIMEOUT 280
                     RESOURCE_LOCK tdvdc_hil_vcan ENVIRONMENT TDVDC_HIL_MEM=1024M)
# The same check from a copy of what it needs in a fresh `mktemp -d` (0700, as a private clone or
# a checkout under /root): the service's user cannot enter it, so the check must stage what the
# service opens in a directory of its own (tests/deploy/check_service_sandbox_private.sh).
add_test(NAME hil_service_sandbox_private
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_service_sandbox_private.sh ${CMAKE_CURRENT_SOURCE_DIR}/hil/run_on_vcan.sh
                 ${CMAKE_CURRENT_SOURCE_DIR}/deploy/check_service_sandbox.sh $<TARGET_FILE:tdvdc> $<TARGET_FILE:tdvdcd>
                 ${TDVDC_DATA_DIR}/runs/ur10_can_1khz.yaml ${PROJECT_SOURCE_DIR}/toolchain/tdvdc.service)
set_tests_properties(hil_service_sandbox_private PROPERTIES LABELS "hil;deploy;${_deploy_san_label}" TIMEOUT 280
                     RESOURCE_LOCK tdvdc_hil_vcan ENVIRONMENT TDVDC_HIL_MEM=1024M)

# `tdvdc decode`: candump log lines through the CiA 402 codec (docs/protocol.md "Reading a capture").
tdvdc_test(test_decode_cmd test_decode_cmd.cpp)
target_link_libraries(test_decode_cmd PRIVATE tdvdc_app)

# The drive side's bus-level fault kinds and bus-time mode without sockets (docs/socketcan.md).
tdvdc_test(test_drive_faults test_drive_faults.cpp)
target_link_libraries(test_drive_faults PRIVATE tdvdc_app)

# The aarch64 cross build of firmware, hal and their unit tests, run under qemu-aarch64 (label cross,
# docs/deployment.md "Cross-compiling for aarch64").
add_subdirectory(cross)

# `tdvdc soak` end to end (docs/fault_monitor.md, "Soak"): three 1 s fault-free segments, soak.json
# written, exit 0 with no false detection.
add_test(NAME tdvdc_soak_short
         COMMAND sh -c "\"$0\" soak --scenario \"$1/scenarios/paper_ur10_j5_realistic_detect.yaml\" --hours 0.0008 --segment-s 1 --out \"$2\" && grep -q '\"count\": 0' \"$2/soak.json\""
                 $<TARGET_FILE:tdvdc> ${TDVDC_DATA_DIR} ${CMAKE_BINARY_DIR}/test-out/soak_short)
set_tests_properties(tdvdc_soak_short PROPERTIES PASS_REGULAR_EXPRESSION "3 segments x 1.0 s, 30000 cycles.*0 false detections" TIMEOUT 300)

# The exit codes of docs/cli.md (0 ok, 1 the run failed, 2 bad input), each from a real case, and
# the command line's help, --version, strict options, --json and the progress line on a terminal
# (script(1)) and not when piped (tests/check_cli_exit_codes.sh).
add_test(NAME tdvdc_cli_exit_codes
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_cli_exit_codes.sh $<TARGET_FILE:tdvdc> ${TDVDC_DATA_DIR}
                 ${CMAKE_BINARY_DIR}/test-out/cli_exit_codes)
set_tests_properties(tdvdc_cli_exit_codes PROPERTIES TIMEOUT 300)

# `tdvdc check-config` (docs/cli.md "check-config"): every shipped run file and scenario passes and its
# printed resolution loads again to the same text (globbed when the test runs: a new file is
# covered); bad variants of them, bad tdlogs for log2csv and `scenario --controllers nosuch` are
# refused with exit 2, the key on stderr and nothing written.
add_test(NAME check_config_shipped
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_config_shipped.sh $<TARGET_FILE:tdvdc> ${TDVDC_DATA_DIR}
                 ${CMAKE_BINARY_DIR}/test-out/check_config_shipped)
add_test(NAME check_config_bad_inputs
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_config_bad_inputs.sh $<TARGET_FILE:tdvdc> ${TDVDC_DATA_DIR}
                 ${CMAKE_BINARY_DIR}/test-out/check_config_bad_inputs $<TARGET_FILE:tdvdcd>)
set_tests_properties(check_config_shipped check_config_bad_inputs PROPERTIES LABELS config TIMEOUT 300)
# Under the sanitizers the shipped-file check's strace part cannot hold: LeakSanitizer stops the
# world at exit with a clone and fails under ptrace (exit 1). Label nosan there; release runs it.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  set_tests_properties(check_config_shipped PROPERTIES LABELS "config;nosan")
endif()

# The TDE stability margin (docs/controller.md "Stability margin").
tdvdc_test(test_tde_margin test_tde_margin.cpp)
target_link_libraries(test_tde_margin PRIVATE tdvdc_app)

# The robustness family's loader and draw (docs/scenario_format.md "Robustness family").
tdvdc_test(test_robustness test_robustness.cpp)
target_link_libraries(test_robustness PRIVATE tdvdc_app)

# The Kalman state estimator (docs/controller.md "State estimator").
tdvdc_test(test_state_estimator test_state_estimator.cpp)
target_link_libraries(test_state_estimator PRIVATE tdvdc_app tdvdc_alloc_counter)

# The drives' consumer of the master's heartbeat, the sync_overflow key, the CAN FD aggregate
# layout in process (docs/socketcan.md); their HIL halves are hil_master_heartbeat and
# hil_run_over_vcan_fd.
tdvdc_test(test_can_fd_heartbeat test_can_fd_heartbeat.cpp)
target_link_libraries(test_can_fd_heartbeat PRIVATE tdvdc_app)

# tdvdc tune --family: candidates ranked by finiteness, the torque-limits floor, then their worst member (docs/tuning.md "Family mode").
tdvdc_test(test_tune_family test_tune_family.cpp)
target_link_libraries(test_tune_family PRIVATE tdvdc_app)
