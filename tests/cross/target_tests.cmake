# The unit tests of the target-only build (TDVDC_TARGET_ONLY; included from tests/CMakeLists.txt):
# those of firmware/, hal/ and the firmware's configuration that need no simulator. Cross-compiled,
# ctest runs them under CMAKE_CROSSCOMPILING_EMULATOR (qemu-aarch64, toolchain/aarch64-linux-gnu.cmake).
# Left out: every test that links sim_hal (MuJoCo plant, simulated drives) or the programs' code
# (tdvdc_app), and the HIL tests.

# test_support.hpp names sim::FaultSpec (sim_hal/include/tdvdc/sim_hal/sim_options.hpp, plain data)
# for the fault-injection tests; the firmware tests below use its model and pose helpers only, so
# they see that header and link nothing of sim_hal.
add_library(tdvdc_test_support_headers INTERFACE)
target_include_directories(tdvdc_test_support_headers INTERFACE ${PROJECT_SOURCE_DIR}/sim_hal/include)

function(tdvdc_target_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest_main GTest::gmock tdvdc_warnings)
  target_compile_definitions(${name} PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
  # Under qemu-user a test runs several times slower than natively.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600 LABELS target)
endfunction()

# firmware/
tdvdc_target_test(test_spsc_ring firmware tdvdc_alloc_counter)
tdvdc_target_test(test_mode_machine tdvdc_config firmware tdvdc_test_support_headers tdvdc_alloc_counter)
tdvdc_target_test(test_ik_jacobian tdvdc_config firmware tdvdc_test_support_headers tdvdc_alloc_counter)
tdvdc_target_test(test_baselines tdvdc_config firmware tdvdc_test_support_headers tdvdc_alloc_counter)
# hal/
tdvdc_target_test(test_executive hal firmware tdvdc_alloc_counter Threads::Threads)
tdvdc_target_test(test_cia402_codec hal)
tdvdc_target_test(test_bus_budget hal)
# the firmware's configuration (app/config, yaml-cpp; no simulator)
tdvdc_target_test(test_model_file tdvdc_config)
tdvdc_target_test(test_firmware_config tdvdc_config firmware)

# The device program itself: every shipped device file is accepted by the aarch64 tdvdcd
# (`--check`: the whole loader, the bus section and its budget, the model files), and a bad one is
# refused with exit 2. Its run on SocketCAN under qemu-user: docs/deployment.md says why not.
file(GLOB _tt_devices ${TDVDC_DATA_DIR}/devices/*.yaml)
foreach(_d IN LISTS _tt_devices)
  get_filename_component(_n ${_d} NAME_WE)
  add_test(NAME tdvdcd_check_${_n} COMMAND tdvdcd --check ${_d})
  set_tests_properties(tdvdcd_check_${_n} PROPERTIES LABELS target TIMEOUT 120)
endforeach()
add_test(NAME tdvdcd_refuses_a_missing_file
         COMMAND sh -c "${TDVDC_QEMU_AARCH64} \"$1\" --check \"$2\" 2>&1 | grep -q 'cannot open file'; s=\"$?\"; ${TDVDC_QEMU_AARCH64} \"$1\" --check \"$2\" >/dev/null 2>&1; rc=\"$?\"; echo \"exit $rc (want 2), message found: $s (want 0)\"; test \"$rc\" -eq 2 -a \"$s\" -eq 0"
                 sh $<TARGET_FILE:tdvdcd> ${TDVDC_DATA_DIR}/devices/no_such_device.yaml)
set_tests_properties(tdvdcd_refuses_a_missing_file PROPERTIES LABELS target TIMEOUT 120)

# Nothing here may link the simulator: the target has no MuJoCo.
get_property(_tt_dirs DIRECTORY PROPERTY BUILDSYSTEM_TARGETS)
foreach(_t IN LISTS _tt_dirs)
  get_target_property(_tt_deps ${_t} LINK_LIBRARIES)
  if(_tt_deps MATCHES "sim_hal|tdvdc_app|MuJoCo")
    message(FATAL_ERROR "${_t} links '${_tt_deps}': the target-only build has no simulator")
  endif()
endforeach()
