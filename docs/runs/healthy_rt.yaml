# The healthy pick-and-place (docs/scenarios/paper_ur10_j5_healthy.yaml: paper_ur10_j5 without
# its fault), every detector watching, run by the real-time executive at wall-clock rate, 10 kHz, against the
# in-process simulated drives, for 10 s. Permissive: on a machine without real-time rights the
# set-up steps that fail are warnings (CI, this VM). Format: docs/run_format.md.
scenario: ../scenarios/paper_ur10_j5_healthy.yaml
duration_s: 10.0
controller: td_vdc
executive:
  period_s: 1.0e-4          # must be the scenario's period
  overrun_fault_cycles: 10  # K consecutive overruns -> fault consecutive_overruns -> safe stop
  # No completed cycle for 100 periods (10 ms) -> drives off. Production: 10 (1 ms, the
  # default); this VM stalls for milliseconds (cyclictest max 1.5-3.6 ms, docs/benchmarks.md),
  # which trips a 1 ms watchdog in a 10 s run under load.
  watchdog_periods: 100
rt:
  mode: permissive          # enforce: any failed set-up step aborts the start
  fifo_priority: 80         # the watchdog thread runs at 81
  cpu: -1                   # no affinity
  lock_memory: true
telemetry:                  # relative paths: against the current directory
  tdlog: out/healthy_rt/telemetry.tdlog   # 3.9 MB/s; `tdvdc log2csv` converts it
  progress_s: 1.0
flight_recorder_dir: out/healthy_rt/flight
