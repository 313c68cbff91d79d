# Hardware-abstraction interfaces (drive bus) and, later, the SocketCAN backend.
add_library(hal INTERFACE)
target_include_directories(hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(hal INTERFACE firmware)
