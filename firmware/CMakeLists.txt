# The control law, estimators, fault monitor and executive. Eigen and the standard library only.
add_library(firmware
  src/chain.cpp
  src/dynamics.cpp
  src/kinematics.cpp
  src/baselines.cpp
  src/tdvdc.cpp
  src/trajectory.cpp
  src/cartesian_task.cpp
  src/fault_monitor.cpp
  src/flight_recorder.cpp
  src/fault_codes.cpp
  src/mode_machine.cpp
  src/task_feasibility.cpp
  src/control_cycle.cpp
  src/control_model.cpp
  src/assembly.cpp
  src/param_check.cpp
  src/executive.cpp
  src/tde_margin.cpp
  src/state_estimator.cpp
)
target_include_directories(firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(firmware PUBLIC Eigen3::Eigen PRIVATE tdvdc_warnings)
