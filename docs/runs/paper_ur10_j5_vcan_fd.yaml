# The paper's case study over CAN FD in the aggregate layout (docs/devices/paper_ur10_j5_vcan_fd.yaml,
# docs/protocol.md "CAN FD layout"), with the scenario's simulated plant. The HIL test
# hil_run_over_vcan_fd checks that tdvdcd against `tdvdc drives --config` this file writes
# telemetry byte-identical to the in-process codec run of this file (--backend sim:
# sim::Cia402LoopbackBus, the same FD frames in memory). Format: docs/run_format.md.
device: ../devices/paper_ur10_j5_vcan_fd.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5.yaml   # its plant and experiment (faults, start offset) only
duration_s: 8.0
