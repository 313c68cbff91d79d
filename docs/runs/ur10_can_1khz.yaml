# A controller box's run file (docs/deployment.md): TD-VDC at 1 kHz on six CiA 402 drives over
# three classic 1 Mbit/s CAN buses, two drives each (72.7 % worst-case load: a warning over 70 %,
# docs/deployment.md "CAN"), the real-time set-up enforced on the isolated CPU 3, the fault monitor
# and the mode machine reacting. Installed as /etc/tdvdc/run.yaml, with `scenario:` pointing at
# /etc/tdvdc/scenarios/ (the guide's install step rewrites it). The scenario's plant and faults
# are only used by `tdvdc drives` and `--backend sim` (the simulated drives), never by real drives.
# Format: docs/run_format.md.
scenario: ../scenarios/paper_ur10_j5_1khz.yaml
duration_s: 60.0             # one run; the service exits after it
controller: td_vdc
bus:
  backend: socketcan
  lockstep: true
  # The lockstep wait for this SYNC's TPDOs: per bus 2 RPDO1 + SYNC + 4 TPDOs are 725 us on the wire
  # at worst (docs/deployment.md "CAN"), plus the drives' response time; past the period the cycle
  # overruns, so measure the round trip at bring-up (the write stage in the exit report).
  reply_timeout_s: 9.0e-4
  layout: classic
  warn_load: 0.70
  boot_timeout_s: 2.0
  heartbeat: {master_period_s: 0.1, drive_period_s: 0.1, consumer_timeout_s: 0.3}
  interfaces:
    - {name: can0, bitrate: 1000000}
    - {name: can1, bitrate: 1000000}
    - {name: can2, bitrate: 1000000}
  # Set from the drives' data sheets (0x6076, 0x6064, 0x606C): these are the UR10-like values of
  # docs/runs/paper_ur10_j5_vcan.yaml, not a real drive's.
  scaling: {counts_per_rev: 16777216, velocity_unit: counts_per_s, rated_torque_mNm: 50000, max_torque_permille: 7000,
            torque_measured: true}
  drives:
    - {joint: 1, interface: can0, node_id: 1}
    - {joint: 2, interface: can0, node_id: 2}
    - {joint: 3, interface: can1, node_id: 3}
    - {joint: 4, interface: can1, node_id: 4, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 5, interface: can2, node_id: 5, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 6, interface: can2, node_id: 6, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
executive:
  period_s: 1.0e-3
  overrun_fault_cycles: 10   # 10 ms of consecutive overruns -> safe stop
  watchdog_periods: 10       # 10 ms without a completed cycle -> drives off
rt:
  mode: enforce              # a failed set-up step aborts the start (exit 1)
  fifo_priority: 80          # the watchdog thread at 81: the unit's LimitRTPRIO=81
  cpu: 3                     # the isolated control CPU (isolcpus=3 nohz_full=3 rcu_nocbs=3)
  lock_memory: true          # the unit's LimitMEMLOCK
telemetry:
  tdlog: telemetry.tdlog     # the unit passes --tdlog /var/log/tdvdc/telemetry-<start>.tdlog and --csv ''
  progress_s: 10.0           # one line on stderr (the journal) per 10 s of control
flight_recorder_dir: flight  # relative: /var/lib/tdvdc/flight under the unit (its working directory)
