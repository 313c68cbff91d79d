# paper_ur10_j5_vcan.yaml on two CAN interfaces: joints 1-3 on vcan0, joints 4-6 on vcan1 (each
# interface's nodes numbered from 1). The controller (hal::SocketCanBus) sends its SYNC on both;
# `tdvdc drives --config` this file serves each drive on its interface, one plant step per SYNC
# round (the SYNC has arrived on both). The HIL test hil_run_over_vcan2 checks that the run is
# byte-identical to the in-process codec run (`tdvdc run --backend sim`). Format:
# docs/run_format.md ("The bus section"); how to run it: docs/socketcan.md.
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
  layout: classic
  boot_timeout_s: 5.0
  # The master judges the drives' heartbeats by the wall clock: generous for UML's stalls, as in
  # paper_ur10_j5_vcan.yaml (docs/socketcan.md, "Faults the master finds").
  heartbeat: {master_period_s: 0.1, drive_period_s: 0.1, consumer_timeout_s: 2.0}
  interfaces:
    - {name: vcan0, bitrate: 0, fd: false}   # vcan: no bit timing, budget "n/a"
    - {name: vcan1, bitrate: 0, fd: false}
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
    - {joint: 4, interface: vcan1, node_id: 1, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 5, interface: vcan1, node_id: 2, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
    - {joint: 6, interface: vcan1, node_id: 3, scaling: {rated_torque_mNm: 10000, max_torque_permille: 6000}}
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
  csv: out/paper_ur10_j5_vcan2/telemetry.csv
  progress_s: 0.0
