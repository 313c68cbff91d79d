# The robustness family (issue 12): members drawn reproducibly around the shipped scenarios, for
# `build/bin/tdvdc robustness --family docs/scenarios/robustness_family.yaml --out DIR`.
# Format: docs/scenario_format.md "Robustness family"; output: docs/results_format.md.
name: robustness_ur10
description: "paper path family: nominal inertia errors, payloads, coarse noisy encoders, torque steps, delay, periods, one or two dead wrist actuators, other paths"
seed: 2026
members: 60
controllers: [td_vdc, smc_pflc, ctc, pd_g]
# One base is drawn per member: it sets the gains and filters (a 1 kHz loop needs its own).
bases:
  - {period_s: 1.0e-4, scenario: paper_ur10_j5_realistic.yaml}
  - {period_s: 2.0e-4, scenario: paper_ur10_j5_realistic.yaml}
  - {period_s: 1.0e-3, scenario: paper_ur10_j5_1khz.yaml}
# The controllers' nominal model, per link, uniformly within +-: mass (its inertia with it), CoM
# offset, rotor inertia.
nominal_error: {link_mass_rel: 0.25, com_rel: 0.25, rotor_inertia_rel: 0.25}
payload_kg: [0.0, 3.0]            # unknown to every controller
encoder_bits: [18, 20]            # counts/rev = 2^bits
encoder_noise_counts: [0.5, 1.0]  # RMS
torque_quantum_Nm: [0.0, 0.05]
transport_delay_cycles: [0, 2]
dead_joints: [4, 5, 6]            # actuator_dead_reported
fault_time_s: [0.5, 6.0]          # includes the start-up transient
second_fault_share: 0.2           # a second dead actuator 0.5-1.5 s after the first
paths: [paper, further_out, lower, faster]
# Told at the instant (as the bases), but the mode machine's feasibility check decides between
# underactuated and a safe stop (a dead joint 4 carries the wrist's load: a safe stop).
fault_handling: known_instant_checked
