# Set-up side: model/scenario files (yaml-cpp) and the tdvdc programs.
add_library(tdvdc_config
  config/yaml_checked.cpp
  config/model_file.cpp
  config/scenario_file.cpp
)
target_include_directories(tdvdc_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tdvdc_config PUBLIC firmware sim_hal PRIVATE yaml-cpp tdvdc_warnings)

add_executable(tdvdc src/main.cpp src/demo.cpp src/cli.cpp src/runner.cpp src/report.cpp src/tune.cpp)
target_link_libraries(tdvdc PRIVATE tdvdc_config sim_hal firmware Threads::Threads tdvdc_warnings)
target_compile_definitions(tdvdc PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")

if(TDVDC_BUILD_BENCH)
  add_executable(tdvdc-bench src/bench.cpp src/cli.cpp)
  target_link_libraries(tdvdc-bench PRIVATE tdvdc_config sim_hal firmware tdvdc_warnings)
  target_compile_definitions(tdvdc-bench PRIVATE TDVDC_DATA_DIR="${TDVDC_DATA_DIR}")
endif()
