# Hardware-abstraction layer: the drive bus interface, the OS behind the executive's ports (clock,
# real-time set-up, watchdog thread), a simulated clock for tests, and the SocketCAN backend.
add_library(hal STATIC
  src/posix_clock.cpp
  src/sim_clock.cpp
  src/rt_setup.cpp
  src/watchdog_thread.cpp
  src/control_loop.cpp
)
target_include_directories(hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(hal PUBLIC firmware Threads::Threads PRIVATE tdvdc_warnings)
# The CiA 301 / 402 frame codec of the SocketCAN backend (pure functions; docs/protocol.md).
target_sources(hal PRIVATE src/cia402_codec.cpp)
# The SocketCAN master (CiA 402 over raw CAN sockets; docs/socketcan.md).
target_sources(hal PRIVATE src/socketcan_bus.cpp)

# The CAN bus budget: worst-case bus time per control cycle per interface (docs/deployment.md "CAN").
target_sources(hal PRIVATE src/bus_budget.cpp)
