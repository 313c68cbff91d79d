# The paper's case study (docs/scenarios/paper_ur10_j5.yaml) over a CAN bus: the controller
# (hal::SocketCanBus) on vcan0, the six simulated drives served by `tdvdc drives --config` this
# file (sim::CanDriveServer) in another process, lockstep: one plant step per SYNC. With
# `tdvdc run --backend sim` the same drives run in process behind the same codec (codec cia402,
# sim::Cia402LoopbackBus): the HIL test hil_run_over_vcan checks that both write byte-identical
# telemetry. Format: docs/run_format.md ("The bus section"); how to run it: docs/socketcan.md.
device: ../devices/paper_ur10_j5_vcan.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5.yaml   # its plant and experiment (faults, start offset) only
duration_s: 8.0
