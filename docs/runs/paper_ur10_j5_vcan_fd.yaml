# The paper's case study (docs/scenarios/paper_ur10_j5.yaml) over CAN FD in the aggregate layout
# (docs/protocol.md, "CAN FD layout"): per cycle one FD command frame 200 for the six drives and one
# FD feedback frame 181 (node 1, the first drive, answers for all six axes; no velocity: the master
# rebuilds it from the positions), on vcan0 with MTU 72; the SYNC carries the CiA 301 counter
# (sync_overflow 240). Otherwise paper_ur10_j5_vcan.yaml. The HIL test hil_run_over_vcan_fd checks
# that `tdvdc run` against `tdvdc drives` writes telemetry byte-identical to the in-process codec
# run of this file (--backend sim: sim::Cia402LoopbackBus, the same FD frames in memory).
scenario: ../scenarios/paper_ur10_j5.yaml
duration_s: 8.0
controller: td_vdc
bus:
  backend: socketcan
  codec: cia402             # what --backend sim runs (the wire's codec in process)
  lockstep: true
  # Generous: UML's round trip (6 RPDO1 + SYNC out, 12 TPDOs back, a plant step between) has a
  # median of 1.7 ms and a p99 of ~7 ms (docs/socketcan.md); a late reply would be kPartial.
  reply_timeout_s: 0.2
  layout: fd_aggregate
  sync_overflow: 240        # the drives' 0x1019: SYNC 080#cc with the counter 1..240
  boot_timeout_s: 5.0
  # The master judges the drives' heartbeats (heartbeat_timeout) by the wall clock. Generous, like
  # reply_timeout_s: under UML on a loaded machine the whole guest stalls for up to ~0.3 s
  # (docs/socketcan.md, "Faults the master finds"); 0.3 s (3 producer periods) is for real hardware.
  heartbeat: {master_period_s: 0.1, drive_period_s: 0.1, consumer_timeout_s: 2.0}
  interfaces:
    - {name: vcan0, bitrate: 0, fd: true}    # vcan with MTU 72: no bit timing, budget "n/a"
  # UR10 torque limits 330, 330, 150, 56, 56, 56 N.m: 50 N.m rated (0.05 N.m per mille) on the big
  # joints, 10 N.m (0.01 N.m) on the wrist; 2^24 counts per joint revolution (2^20 makes the fault
  # monitor's encoder_frozen detector fire on joint 3 at 1.35 s: a false alarm of its thresholds).
  # torque_measured: the drives report 0x6077; the torque-tracking detector judges a drive only once
  # it has been in operation enabled for longer than the command latency (not during the handshake).
  scaling: {counts_per_rev: 16777216, velocity_unit: counts_per_s, rated_torque_mNm: 50000, max_torque_permille: 7000,
            torque_measured: true}
  drives:
    - {joint: 1, interface: vcan0, node_id: 1}
    - {joint: 2, interface: vcan0, node_id: 2}
    - {joint: 3, interface: vcan0, node_id: 3}
    - {joint: 4, interface: vcan0, node_id: 4, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 5, interface: vcan0, node_id: 5, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 6, interface: vcan0, node_id: 6, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
executive:
  period_s: 1.0e-4
  overrun_fault_cycles: 10
  watchdog_periods: 100
rt:
  mode: permissive
  fifo_priority: 0
  cpu: -1
  lock_memory: false
telemetry:
  csv: out/paper_ur10_j5_vcan_fd/telemetry.csv
  progress_s: 0.0
