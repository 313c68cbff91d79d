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

# Nothing here may link the simulator: the target has no MuJoCo.
get_property(_tt_dirs DIRECTORY PROPERTY BUILDSYSTEM_TARGETS)
foreach(_t IN LISTS _tt_dirs)
  get_target_property(_tt_deps ${_t} LINK_LIBRARIES)
  if(_tt_deps MATCHES "sim_hal|tdvdc_app|MuJoCo")
    message(FATAL_ERROR "${_t} links '${_tt_deps}': the target-only build has no simulator")
  endif()
endforeach()
