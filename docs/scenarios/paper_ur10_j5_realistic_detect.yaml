# paper_ur10_j5_realistic with the fault left to the fault monitor, and a harder one: joint 5's
# actuator dies SILENTLY at 2 s (the drive reports nothing and its torque reading shows what it
# was told), so only detector d can find it: its probe on the wrist joints, at 4 N m (wrist 3: 6) because
# the encoder noise of this preset hides a 2 N m response (docs/fault_monitor.md). Every other
# detector is on with its defaults. The 10-minute no-false-alarm test starts from this file.
#
# The base scenario: realistic sensing and actuation: 2^20 counts/rev encoders with 0.5-count
# noise and encoder-differentiated velocity, 0.01 N m torque steps, a one-period transport delay
# and a 2 kg payload no controller knows about (the "realistic" preset of docs/simulation.md).
# 10 kHz TDE on quantized encoders needs filtering (docs/derivations.md §16): every controller and the
# task get the same 250 Hz velocity low-pass; TD-VDC also filters its estimate H at 150 Hz.
# Format: docs/scenario_format.md.
name: paper_ur10_j5_realistic_detect
description: "paper_ur10_j5_realistic, joint 5 dead silently at 2 s, found by the fault monitor (detector d)"
period_s: 1.0e-4          # T = Ts = 1e-4 s (the paper)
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
  acceleration_filter_hz: 50.0
faults:
  - {joint: 5, kind: actuator_dead_silent, at_s: 2.0}
fault_handling: monitor    # known_instant | monitor
fault_monitor:             # docs/fault_monitor.md; keys not given keep their defaults
  actuator_effectiveness: true
  # Wrists only: the heavy joints' response drowns in encoder noise. Wrist 3 at 6 N m: at 4 its
  # response test's noise-set threshold (7 sigma, ~0.6 below 1) let a dead wrist 3 go 88-103
  # cycles; at 6 it is found in 35-88 (docs/fault_monitor.md, "Measured").
  probe_amplitude_Nm: [0, 0, 0, 4, 4, 6]
lambda_per_s: 20.0        # shared by all controllers: VDC required velocity, SMC surface slope
velocity_filter_hz: 250.0 # measured-velocity low-pass for every controller (0 = off)
controllers:
  # TD-VDC only: detector d's probe is designed with TD-VDC's TDE, which is told the probe was
  # applied; a baseline's own feedback fights the probe and its start-up saturation clips it.
  td_vdc: {gamma: 0.5, kv_per_s: 20, kj_Nms_per_rad: 0.5, coulomb_compensation: true,
           friction_smoothing_rad_s: 1.0e-3, tde_filter_hz: 150.0}
