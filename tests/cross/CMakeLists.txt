# The aarch64 cross build, from the host build (label cross; docs/deployment.md "Cross-compiling for
# aarch64"): run_cross.sh configures build/cross-aarch64 with the cross-aarch64 preset, builds it,
# checks that the test binaries are AArch64 and runs them under qemu-aarch64. RUN_SERIAL: it compiles
# with two jobs, which would starve the timing-sensitive tests (UML boots, wall-clock runs) beside it.
add_test(NAME cross_aarch64_build_and_qemu_tests
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_cross.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/cross-aarch64)
set_tests_properties(cross_aarch64_build_and_qemu_tests PROPERTIES LABELS cross TIMEOUT 3600 RUN_SERIAL TRUE)

# The ELF check can fail: a host binary is refused.
add_test(NAME cross_elf_check_refuses_a_host_binary
         COMMAND sh -c "if \"$0\" \"$1\"; then echo 'a host binary passed as AArch64'; exit 1; else echo refused; fi"
                 ${CMAKE_CURRENT_SOURCE_DIR}/check_aarch64_elf.sh $<TARGET_FILE:bus_budget_table>)
set_tests_properties(cross_elf_check_refuses_a_host_binary PROPERTIES LABELS cross)
