# Hardware-in-the-loop plumbing on a real Linux vcan (docs/hil.md). Every test runs under
# run_on_vcan.sh: natively when the kernel has vcan, else inside User-mode Linux. Label "hil".
# RESOURCE_LOCK: one guest (or one set of vcans) at a time; each run boots its own kernel.
set(TDVDC_HIL_RUN ${CMAKE_CURRENT_SOURCE_DIR}/run_on_vcan.sh)

add_test(NAME hil_vcan_can_utils COMMAND ${TDVDC_HIL_RUN} --timeout 100 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_can_utils.sh vcan0)
set_tests_properties(hil_vcan_can_utils PROPERTIES LABELS hil TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)

add_executable(test_socketcan_loopback test_socketcan_loopback.cpp)
target_link_libraries(test_socketcan_loopback PRIVATE GTest::gtest_main tdvdc_warnings)
add_test(NAME hil_socketcan_loopback COMMAND ${TDVDC_HIL_RUN} --timeout 100 -- $<TARGET_FILE:test_socketcan_loopback>)
# Sanitized binaries cannot run inside User-mode Linux (its processes get a 39-bit address space,
# ASan's and TSan's shadow memory needs 47 bits): label nosan, which the sanitizer presets leave out.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  set(_hil_san_label nosan)
endif()
set_tests_properties(hil_socketcan_loopback PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)

# The runner itself: the command's exit status comes back (here 42, not 0 and not the runner's own
# codes); and outside vcan the test binary fails, saying why, and does not skip.
add_test(NAME hil_runner_passes_exit_status
         COMMAND sh -c "\"$0\" --timeout 100 -- sh -c 'exit 42'; rc=$?; echo \"status $rc\"; [ $rc -eq 42 ]" ${TDVDC_HIL_RUN})
set_tests_properties(hil_runner_passes_exit_status PROPERTIES LABELS hil TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)
add_test(NAME hil_socketcan_fails_outside_vcan
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_fails_outside_vcan.sh $<TARGET_FILE:test_socketcan_loopback>)
set_tests_properties(hil_socketcan_fails_outside_vcan PROPERTIES LABELS hil TIMEOUT 60)

# Not a test: the round-trip numbers of docs/hil.md (tests/hil/run_on_vcan.sh -- build/bin/vcan_roundtrip_bench).
add_executable(vcan_roundtrip_bench vcan_roundtrip_bench.cpp)
target_link_libraries(vcan_roundtrip_bench PRIVATE Threads::Threads tdvdc_warnings)

# The SocketCAN master against the simulated CiA 402 drive server on vcan0, in lockstep, checked
# cycle by cycle against the in-process codec bus (docs/socketcan.md).
add_executable(test_can_lockstep test_can_lockstep.cpp)
target_include_directories(test_can_lockstep PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_can_lockstep PRIVATE tdvdc_config sim_hal hal firmware Threads::Threads GTest::gtest_main tdvdc_warnings)
target_compile_definitions(test_can_lockstep PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
add_test(NAME hil_can_lockstep COMMAND ${TDVDC_HIL_RUN} --timeout 100 -- $<TARGET_FILE:test_can_lockstep>)
set_tests_properties(hil_can_lockstep PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)

# The bus budget against canbusload (can-utils) on vcan0: one cycle's frame set replayed with
# canplayer, canbusload's worst-case / no-stuffing / exact bit counts compared with ours
# (docs/deployment.md "CAN"). One frame every 1.3 s (canbusload reports once a second): ~40 s.
# Label nosan under the sanitizers, as hil_socketcan_loopback: a sanitized binary cannot run in UML.
add_executable(bus_budget_canbusload bus_budget_canbusload.cpp)
target_link_libraries(bus_budget_canbusload PRIVATE hal tdvdc_warnings)
add_test(NAME hil_bus_budget_canbusload
         COMMAND ${TDVDC_HIL_RUN} --timeout 100 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_bus_budget_canbusload.sh $<TARGET_FILE:bus_budget_canbusload>)
set_tests_properties(hil_bus_budget_canbusload PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)

# `tdvdc run` over vcan0 against `tdvdc drives` in another process (lockstep), byte-identical
# telemetry to the in-process codec run of the same run file (docs/socketcan.md, "tdvdc run over
# vcan"). 21000 cycles (2.1 s of the paper's case study, past joint 5's fault at cycle 20001):
# ~2.3-2.5 ms per cycle under UML, ~55 s in the guest (80000 cycles: see docs/socketcan.md).
add_test(NAME hil_run_over_vcan
         COMMAND ${TDVDC_HIL_RUN} --timeout 500 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_run_over_vcan.sh $<TARGET_FILE:tdvdc>
                 $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan.yaml ${CMAKE_CURRENT_BINARY_DIR}/run_over_vcan 21000)
set_tests_properties(hil_run_over_vcan PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 560 RESOURCE_LOCK tdvdc_hil_vcan)

# The device program until it is stopped: the box's example device file moved onto vcan0..2,
# tdvdcd against `tdvdc drives`, SIGTERM, then exit 0 with the arm latched at rest
# (tests/hil/check_tdvdcd_sigterm.sh).
add_test(NAME hil_tdvdcd_sigterm
         COMMAND ${TDVDC_HIL_RUN} --vcan 3 --timeout 260 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_tdvdcd_sigterm.sh $<TARGET_FILE:tdvdc>
                 $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/runs/ur10_can_1khz.yaml ${CMAKE_CURRENT_BINARY_DIR}/tdvdcd_sigterm)
set_tests_properties(hil_tdvdcd_sigterm PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 300 RESOURCE_LOCK tdvdc_hil_vcan)

# `tdvdc decode` of a captured run: candump on vcan0 while `tdvdc run` talks to `tdvdc drives`
# (lockstep), then the decoded TPDO positions / torques must equal the telemetry's q / tau_meas and
# the RPDO target torques its tau_cmd within the codec's quantisation (tests/hil/check_decode.sh
# says which columns and why). 2000 cycles: the enable handshake and steady state (~30 s under
# UML); hil_decode_capture_fault (label long) runs 20100, past joint 5's fault at cycle 20001, so
# that its EMCY and fault statusword are decoded and matched too (~2-3 min: candump is a third
# process on UML's one CPU, a context switch per frame).
add_test(NAME hil_decode_capture
         COMMAND ${TDVDC_HIL_RUN} --timeout 200 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_decode.sh $<TARGET_FILE:tdvdc>
                 ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan.yaml ${CMAKE_CURRENT_BINARY_DIR}/decode_capture 2000)
set_tests_properties(hil_decode_capture PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 240 RESOURCE_LOCK tdvdc_hil_vcan)
add_test(NAME hil_decode_capture_fault
         COMMAND ${TDVDC_HIL_RUN} --timeout 590 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_decode.sh $<TARGET_FILE:tdvdc>
                 ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan.yaml ${CMAKE_CURRENT_BINARY_DIR}/decode_capture_fault 20100)
set_tests_properties(hil_decode_capture_fault PROPERTIES LABELS "hil;long;${_hil_san_label}" TIMEOUT 620 RESOURCE_LOCK tdvdc_hil_vcan)

# SocketCanBus::cycle under a seccomp allow-list (sendto, recvmsg, ppoll; clock_gettime only where
# it is a system call, as under UML) with an allocation counter, the drive server in the parent
# process (tests/hil/test_socketcan_syscalls.cpp, docs/hil.md).
add_executable(test_socketcan_syscalls test_socketcan_syscalls.cpp)
target_include_directories(test_socketcan_syscalls PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_socketcan_syscalls PRIVATE tdvdc_config sim_hal hal firmware tdvdc_alloc_counter Threads::Threads GTest::gtest_main tdvdc_warnings)
target_compile_definitions(test_socketcan_syscalls PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
add_test(NAME hil_socketcan_syscalls COMMAND ${TDVDC_HIL_RUN} --timeout 100 -- $<TARGET_FILE:test_socketcan_syscalls>)
set_tests_properties(hil_socketcan_syscalls PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 120 RESOURCE_LOCK tdvdc_hil_vcan)

# vcan_cycle_us of tdvdc-bench --json: the SocketCAN master's round trip in lockstep against the
# drive server over vcan0, measured inside the runner; checked for presence and sanity only (never
# a timing bound). docs/benchmarks.md has the numbers.
if(TARGET tdvdc-bench)
  add_test(NAME hil_bench_vcan_cycle
           COMMAND ${TDVDC_HIL_RUN} --timeout 200 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_bench_vcan.sh $<TARGET_FILE:tdvdc-bench> 2000)
  set_tests_properties(hil_bench_vcan_cycle PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 240 RESOURCE_LOCK tdvdc_hil_vcan)
endif()
# ... and without a vcan (an interface that does not exist, on any kernel) the key is null, a reason
# says why, and asking for it (--vcan-only) fails.
if(TARGET tdvdc-bench)
  add_test(NAME hil_bench_vcan_missing_says_why
           COMMAND sh -c "out=$(\"$0\" --vcan-only --json --vcan vcan9 --vcan-cycles 10); rc=$?; echo \"$out\"; [ $rc -eq 1 ] && echo \"$out\" | grep -q '\"vcan_cycle_us\":null,\"vcan_cycle_us_missing\":\"[^\"]'"
                   $<TARGET_FILE:tdvdc-bench>)
  set_tests_properties(hil_bench_vcan_missing_says_why PROPERTIES LABELS hil TIMEOUT 60)
endif()

# The faults the SocketCAN master finds itself (takeEvents: error frames, link down, transmit
# drops, heartbeat consumer, unexpected boot-up, node-ID conflict), each on the joints of its
# interface or drive, and bad traffic (own sender, cansend, cangen) that never corrupts the
# published feedback; two vcans, ip link and tc in the guest (docs/socketcan.md, "Faults the
# master finds", "Bad traffic").
add_executable(test_socketcan_faults test_socketcan_faults.cpp)
target_include_directories(test_socketcan_faults PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_socketcan_faults PRIVATE tdvdc_config sim_hal hal firmware Threads::Threads GTest::gtest_main tdvdc_warnings)
target_compile_definitions(test_socketcan_faults PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
add_test(NAME hil_socketcan_faults COMMAND ${TDVDC_HIL_RUN} --vcan 2 --timeout 240 -- $<TARGET_FILE:test_socketcan_faults>)
set_tests_properties(hil_socketcan_faults PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 280 RESOURCE_LOCK tdvdc_hil_vcan)

# Bad traffic from can-utils against `tdvdc run` + `tdvdc drives` over vcan0 (lockstep): a
# foreign flood and malformed frames leave the telemetry byte-identical to the in-process codec
# run; the link going down and a bus-off error frame mid-run end in a latched safe stop
# (docs/socketcan.md, "Bad traffic"). 3000 cycles under the flood, 6000 for each stop: ~2 min under UML.
add_test(NAME hil_bad_traffic
         COMMAND ${TDVDC_HIL_RUN} --timeout 300 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_bad_traffic.sh $<TARGET_FILE:tdvdc>
                 ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan.yaml ${CMAKE_CURRENT_BINARY_DIR}/bad_traffic 3000 6000)
set_tests_properties(hil_bad_traffic PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 340 RESOURCE_LOCK tdvdc_hil_vcan)

# The master's txqueuelen check at start (hal::SocketCanBus::start): a queue shorter than one
# cycle's frames is refused by name; vcan's 0 and a long enough queue pass (docs/socketcan.md).
add_test(NAME hil_socketcan_txqueuelen
         COMMAND ${TDVDC_HIL_RUN} --timeout 120 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_txqueuelen.sh $<TARGET_FILE:tdvdc>
                 ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan.yaml)
set_tests_properties(hil_socketcan_txqueuelen PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 150 RESOURCE_LOCK tdvdc_hil_vcan)

# Fault parity (issue 11 "Faults"): every fault kind x joints 4-6 injected in process (codec
# cia402) and over vcan0 + vcan1 against the drive server (docs/runs/paper_ur10_j5_vcan2.yaml),
# the first confirmed fault, its cycle and the mode sequence compared; the bus-only kinds
# checked against the code the master must raise. The table of docs/socketcan.md.
add_executable(fault_parity fault_parity.cpp)
target_link_libraries(fault_parity PRIVATE tdvdc_app tdvdc_warnings)
# Bus-time mode: an over-subscribed configuration goes stale on vcan as on a wire, a feasible one
# loses nothing; the same in process (docs/socketcan.md, "Bus time").
add_executable(bus_time_check bus_time_check.cpp)
target_link_libraries(bus_time_check PRIVATE tdvdc_app tdvdc_warnings)

# The ctests of the three above (label hil, each its own UML boot with 2 or 3 vcans).
# hil_run_over_vcan2: `tdvdc run` against `tdvdc drives` on vcan0 + vcan1 (joints 1-3, 4-6),
# 5000 lockstep cycles byte-identical to the in-process codec run (~25 s in the guest).
add_test(NAME hil_run_over_vcan2
         COMMAND ${TDVDC_HIL_RUN} --vcan 2 --timeout 300 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_run_over_vcan.sh $<TARGET_FILE:tdvdc>
                 $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan2.yaml ${CMAKE_CURRENT_BINARY_DIR}/run_over_vcan2 5000)
set_tests_properties(hil_run_over_vcan2 PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 340 RESOURCE_LOCK tdvdc_hil_vcan)
# hil_fault_parity: the kinds x joints 4-6, faults at 0.1 s (cycle 1000), each run 10 cycles past
# its first confirmed fault (at most 300 past the fault): ~32 runs of ~1000 cycles over vcan.
add_test(NAME hil_fault_parity
         COMMAND ${TDVDC_HIL_RUN} --vcan 2 --timeout 560 -- $<TARGET_FILE:fault_parity> ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan2.yaml
                 --at-s 0.1 --after 10 --max-after 300 --markdown ${CMAKE_CURRENT_BINARY_DIR}/fault_parity.md)
set_tests_properties(hil_fault_parity PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 600 RESOURCE_LOCK tdvdc_hil_vcan)
add_test(NAME hil_bus_time COMMAND ${TDVDC_HIL_RUN} --vcan 3 --timeout 200 -- $<TARGET_FILE:bus_time_check> ${TDVDC_DATA_DIR}/runs)
set_tests_properties(hil_bus_time PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 240 RESOURCE_LOCK tdvdc_hil_vcan)

# The drives consume the master's heartbeat: a stalled master, and one that cycles without its
# heartbeat, are braked by the drives (EMCY 0x8130, Fault) until a fault reset; asserted in cycles
# and frames (tests/hil/test_master_heartbeat.cpp, docs/socketcan.md). ~10 s in the guest.
add_executable(test_master_heartbeat test_master_heartbeat.cpp)
target_include_directories(test_master_heartbeat PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(test_master_heartbeat PRIVATE tdvdc_config sim_hal hal firmware Threads::Threads GTest::gtest_main tdvdc_warnings)
target_compile_definitions(test_master_heartbeat PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
add_test(NAME hil_master_heartbeat COMMAND ${TDVDC_HIL_RUN} --timeout 200 -- $<TARGET_FILE:test_master_heartbeat>)
set_tests_properties(hil_master_heartbeat PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 240 RESOURCE_LOCK tdvdc_hil_vcan)

# The CAN FD aggregate layout: `tdvdc run` of docs/runs/paper_ur10_j5_vcan_fd.yaml against
# `tdvdc drives` on vcan0 (MTU 72), 21000 lockstep cycles (past joint 5's fault at 2 s; ~25 s in
# the guest) byte-identical to the in-process codec run in the same layout; the SYNC counter on
# (sync_overflow 240) with 0 sync_counter_errors.
add_test(NAME hil_run_over_vcan_fd
         COMMAND ${TDVDC_HIL_RUN} --timeout 300 -- ${CMAKE_CURRENT_SOURCE_DIR}/check_run_over_vcan_fd.sh $<TARGET_FILE:tdvdc>
                 $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/runs/paper_ur10_j5_vcan_fd.yaml ${CMAKE_CURRENT_BINARY_DIR}/run_over_vcan_fd 21000)
set_tests_properties(hil_run_over_vcan_fd PROPERTIES LABELS "hil;${_hil_san_label}" TIMEOUT 340 RESOURCE_LOCK tdvdc_hil_vcan)
