# A controller box's device file (docs/deployment.md, docs/device_format.md): TD-VDC at 1 kHz on six
# CiA 402 drives over three classic 1 Mbit/s CAN buses, two drives each (72.7 % worst-case load: a
# warning over 70 %, docs/deployment.md "CAN"), the real-time set-up enforced on the isolated CPU 3,
# the fault monitor and the mode machine reacting. Installed as /etc/tdvdc/device.yaml with its
# nominal model in /etc/tdvdc/models/; `tdvdcd` runs it until SIGTERM (systemd's stop), then stops
# the arm. The firmware sections are docs/scenarios/paper_ur10_j5_1khz.yaml's.
name: ur10_can_1khz
description: "paper_ur10_j5_realistic at T = 1e-3 s (classic CAN rate)"
period_s: 1.0e-3          # 1 kHz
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
  acceleration_filter_hz: 20.0
  # Soft start: the reference starts where the arm is, at rest, and joins the path within 0.5 s
  # (docs/controller.md "Start-up"), as a deployed arm would; the paper's step start stays in
  # paper_ur10_j5.
  start_settle_time_s: 0.5
lambda_per_s: 20.0        # shared by all controllers: VDC required velocity, SMC surface slope
velocity_filter_hz: 100.0 # measured-velocity low-pass for every controller (0 = off)
# q̇ and q̈ from the Kalman filter on the encoder (docs/controller.md "State estimator"): it beat
# the low-pass chain on the robustness family; velocity_filter_hz is then unused.
estimator:
  kind: kalman
  # The drives' encoder as the Kalman filter and the fault monitor take it: these are the
  # simulated drives' (docs/scenarios/paper_ur10_j5_1khz.yaml's realistic plant); set a real
  # drive's counts and its RMS noise in counts from its data sheet.
  encoder_counts_per_rev: 1048576
  encoder_noise_counts: 0.5
controllers:
  # Gains: the best of `build/bin/tdvdc tune --family docs/scenarios/robustness_family.yaml --controller NAME
  # --member-list <the family's 21 1 kHz members>` for each controller (docs/tuning.md "Shipped gains
  # from the family mode").
  td_vdc: {gamma: 1.9, kv_per_s: 10, kj_Nms_per_rad: 4, coulomb_compensation: true,
           friction_smoothing_rad_s: 1.0e-3, tde_filter_hz: auto}
  smc_pflc: {k_per_s: 320, eta_rad_s2: 200, phi_rad_s: 0.002, friction_compensation: true,
             friction_smoothing_rad_s: 1.0e-3}
  ctc: {kp_per_s2: 102400, kd_per_s: 320, friction_compensation: true, friction_smoothing_rad_s: 1.0e-3}
  pd_g: {kp_Nm_per_rad: [16000, 16000, 8000, 1600, 1600, 200], kd_Nms_per_rad: [100, 100, 50, 5, 5, 0.5]}
fault_handling: monitor          # a box always diagnoses (the fault monitor and the mode machine)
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
