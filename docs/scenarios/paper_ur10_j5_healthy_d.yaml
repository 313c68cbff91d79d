# paper_ur10_j5_healthy with the fault monitor's detector d (and its probe) on: no fault, so
# nothing may be confirmed (docs/runs/paper_ur10_j5_cia402_d.yaml runs it behind the CiA 402
# codec). paper_ur10_j5_healthy: the healthy pick-and-place. Its base scenario:
# The paper's case study (Cheikh et al. 2026, §4): Cartesian pick-and-place of a tool-down UR10
# from a start point through 4 goal points; joint 5's actuator dies at t = 2 s; disturbance (33).
# Plant: UR's published CB3 dynamics with the paper's Table 1 rotor inertias and 0.5 N m Coulomb
# friction on every joint; controllers' nominal model: the paper's Table 1 (completed per
# docs/derivations.md §12.4). Ideal sensing. Format: docs/scenario_format.md.
name: paper_ur10_j5_healthy_d
description: "paper_ur10_j5 without the fault, detector d on"
period_s: 1.0e-4          # T = Ts = 1e-4 s (the paper)
duration_s: 8.0
models:
  plant: ../models/ur10_cb3.yaml
  nominal: ../models/ur10_paper_table1.yaml
plant:
  preset: ideal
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
  acceleration_filter_hz: 0.0
faults: []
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
fault_handling: monitor    # known_instant | monitor
fault_monitor:             # docs/fault_monitor.md; keys not given keep their defaults
  actuator_effectiveness: true
