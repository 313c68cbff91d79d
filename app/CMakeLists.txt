# Set-up side: model/scenario files (yaml-cpp) and the tdvdc programs.
add_library(tdvdc_config
  config/yaml_checked.cpp
  config/model_file.cpp
  config/scenario_file.cpp
)
target_include_directories(tdvdc_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tdvdc_config PUBLIC firmware sim_hal PRIVATE yaml-cpp tdvdc_warnings)

# The simulated-time runs behind `tdvdc scenario` and `tdvdc tune` (tests use them too).
add_library(tdvdc_app src/runner.cpp src/report.cpp src/tune.cpp src/cli.cpp src/faults_doc.cpp src/flight_recorder_writer.cpp src/fault_matrix.cpp)
target_include_directories(tdvdc_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(tdvdc_app PUBLIC tdvdc_config sim_hal firmware Threads::Threads PRIVATE tdvdc_warnings)

add_executable(tdvdc src/main.cpp src/demo.cpp)
target_link_libraries(tdvdc PRIVATE tdvdc_app tdvdc_warnings)
target_compile_definitions(tdvdc PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")

if(TDVDC_BUILD_BENCH)
  add_executable(tdvdc-bench src/bench.cpp)
  target_link_libraries(tdvdc-bench PRIVATE tdvdc_app tdvdc_warnings)
  target_compile_definitions(tdvdc-bench PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
endif()
