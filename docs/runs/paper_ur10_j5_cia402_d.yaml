# The healthy paper path (docs/scenarios/paper_ur10_j5_healthy_d.yaml: no fault, detector d on)
# through the in-process CiA 402 codec (sim::Cia402LoopbackBus, the vcan run file's scaling), in
# simulated time: `tdvdc run --config docs/runs/paper_ur10_j5_cia402_d.yaml --simulated-cycles 3000`.
# It reproduces the actuator_ineffective that d raises at cycle 2009 (right after its warm-up) with
# the codec in the loop. The cause is not the torque quantisation. The codec's one cycle of
# transport delay makes the paper_ur10_j5 gains (tuned without delay: gamma 1.5, kv 40)
# chatter between the torque limits: the commands sit at +-330 / +-150 / +-56 N m from cycle 100
# on, with or without d, and joint 3 ends 0.07 rad off its reference. d reports what it sees.
# With the realistic scenario's delay-tuned gains (gamma 0.5, kv 20, TDE filter 150 Hz) the same
# run raises nothing (docs/fault_monitor.md, "The CiA 402 alarm"). Format: docs/run_format.md.
scenario: ../scenarios/paper_ur10_j5_healthy_d.yaml
duration_s: 8.0
controller: td_vdc
bus:
  backend: sim             # in process, behind the codec below
  codec: cia402             # what --backend sim runs (the wire's codec in process)
  lockstep: true
  # Generous: UML's round trip (6 RPDO1 + SYNC out, 12 TPDOs back, a plant step between) has a
  # median of 1.7 ms and a p99 of ~7 ms (docs/socketcan.md); a late reply would be kPartial.
  reply_timeout_s: 0.2
  layout: classic
  boot_timeout_s: 5.0
  # The master judges the drives' heartbeats (heartbeat_timeout) by the wall clock. Generous, like
  # reply_timeout_s: under UML on a loaded machine the whole guest stalls for up to ~0.3 s
  # (docs/socketcan.md, "Faults the master finds"); 0.3 s (3 producer periods) is for real hardware.
  heartbeat: {master_period_s: 0.1, drive_period_s: 0.1, consumer_timeout_s: 2.0}
  interfaces:
    - {name: vcan0, bitrate: 0, fd: false}   # vcan: no bit timing, budget "n/a"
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
  csv: out/paper_ur10_j5_cia402_d/telemetry.csv
  progress_s: 0.0
