# paper_ur10_j5_realistic at T = 1 ms: about the loop rate classic CAN can carry for six drives
# (docs/can_bus_time.md: one 1 Mbit/s bus for all six closes at 500-700 Hz worst case; 1 kHz takes
# one bus per two drives, or per three with the reduced frame set). The TDE delay grows tenfold
# with the period. Format: docs/scenario_format.md.
name: paper_ur10_j5_1khz
description: "paper_ur10_j5_realistic at T = 1e-3 s (classic CAN rate)"
period_s: 1.0e-3          # 1 kHz
duration_s: 8.0
models:
  plant: ../models/ur10_cb3.yaml
  nominal: ../models/ur10_paper_table1.yaml
plant:
  preset: realistic
  integrator: euler       # joint friction is integrated implicitly (docs/simulation.md)
  joint_friction: true
disturbance: paper_eq33
# Every joint starts 0.02 rad off the path's first IK solution (39 mm at the flange): the
# convergence phase t_c of the paper's Table 2.
initial_offset_rad: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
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
faults:
  - {joint: 5, kind: actuator_dead_reported, at_s: 2.0}
lambda_per_s: 20.0        # shared by all controllers: VDC required velocity, SMC surface slope
velocity_filter_hz: 100.0 # measured-velocity low-pass for every controller (0 = off)
# q̇ and q̈ from the Kalman filter on the encoder (docs/controller.md "State estimator"): it beat
# the low-pass chain on the robustness family; velocity_filter_hz is then unused.
estimator: kalman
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
