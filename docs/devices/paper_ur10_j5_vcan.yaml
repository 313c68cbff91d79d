# A box's device file (docs/device_format.md): the paper's case study (docs/scenarios/paper_ur10_j5.yaml:
# its firmware and path) on six CiA 402 drives over SocketCAN on vcan0, lockstep: one SYNC, one
# answer per drive, per cycle. `tdvdcd` runs it; `tdvdc drives --config docs/runs/paper_ur10_j5_vcan.yaml`
# serves the simulated drives it talks to, and `tdvdc run` of that run file runs the same device
# loop in process (--backend sim). The firmware sections are the scenario's, word for word (the test
# DeviceFiles.TheirFirmwareIsTheirScenarios holds them so). How to run it: docs/socketcan.md.
name: paper_ur10_j5_vcan
description: "paper §4: pick-and-place, joint 5 actuator dead at 2 s, disturbance (33), CB3 plant vs Table-1 model"
period_s: 1.0e-4          # T = Ts = 1e-4 s (the paper)
models:
  nominal: ../models/ur10_paper_table1.yaml
trajectory:
  # Tool down: flange z along -z of the base, as at UR's home pose.
  flange_orientation_W: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
  ik_branch_guess_rad: [0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0]
  waypoints:
    - {p_m: [-0.898, -0.164, 0.492], v_m_s: [0, 0, 0], t_s: 0.0}      # start
    - {p_m: [-0.898, -0.164, 0.292], v_m_s: [0, 0, 0], t_s: 1.5}      # down to the pick
    - {p_m: [-0.700, -0.450, 0.492], v_m_s: [0.15, -0.12, 0], t_s: 3.0}  # lift and carry (via point)
    - {p_m: [-0.500, -0.600, 0.292], v_m_s: [0, 0, 0], t_s: 4.5}      # down to the place
    - {p_m: [-0.898, -0.164, 0.492], v_m_s: [0, 0, 0], t_s: 6.0}      # back to the start, hold to 8 s
task:
  position_gain_per_s: 50.0
  null_gain_per_s: 10.0
  damping_m: 1.0e-4
  passive_velocity_filter_hz: 0.0
  acceleration_filter_hz: 0.0
lambda_per_s: 20.0        # shared by all controllers: VDC required velocity, SMC surface slope
velocity_filter_hz: 0.0   # measured-velocity low-pass for every controller (0 = off)
controllers:
  # Gains: the best of `build/bin/tdvdc tune --scenario docs/scenarios/paper_ur10_j5.yaml --controller NAME
  # --out out/tune` for each controller (grids, ranking and the tables: docs/tuning.md).
  td_vdc: {gamma: 1.5, kv_per_s: 40, kj_Nms_per_rad: 0.5, coulomb_compensation: true,
           friction_smoothing_rad_s: 1.0e-3, tde_filter_hz: 0.0}
  smc_pflc: {k_per_s: 640, eta_rad_s2: 800, phi_rad_s: 0.05, friction_compensation: true,
             friction_smoothing_rad_s: 1.0e-3}
  ctc: {kp_per_s2: 409600, kd_per_s: 10240, friction_compensation: true, friction_smoothing_rad_s: 1.0e-3}
  pd_g: {kp_Nm_per_rad: [128000, 128000, 64000, 12800, 12800, 1600], kd_Nms_per_rad: [400, 400, 200, 20, 20, 2]}
fault_handling: monitor          # a box always diagnoses (the fault monitor and the mode machine)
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
  csv: out/paper_ur10_j5_vcan/telemetry.csv
  progress_s: 0.0
