# Runs the main job exactly as README's first command does (into a scratch directory) and checks
# that it wrote every documented output. Invoked by ctest: cmake -DTDVDC=... -DSCENARIO=... -DOUT=... -P
file(REMOVE_RECURSE "${OUT}")
execute_process(COMMAND "${TDVDC}" scenario "${SCENARIO}" --out "${OUT}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}${err}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "tdvdc scenario exited with ${rc}")
endif()
file(READ "${OUT}/results.json" json)
foreach(key scenario period_s controllers td_vdc smc_pflc ctc pd_g rmse_m t_c_s max_active_err_after_tc_rad
            max_passive_excursion_rad peak_torque_Nm post_fault_cart_rmse_m post_fault_cart_max_m finite
            within_torque_limits wall_s)
  string(FIND "${json}" "\"${key}\"" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "results.json lacks key ${key}")
  endif()
endforeach()
foreach(c td_vdc smc_pflc ctc pd_g)
  foreach(f ${c}.csv ${c}_joint_errors.png ${c}_cartesian.png ${c}_torques.png)
    if(NOT EXISTS "${OUT}/${f}")
      message(FATAL_ERROR "main job did not write ${f}")
    endif()
  endforeach()
endforeach()
