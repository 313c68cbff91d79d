# The paper's case study (docs/scenarios/paper_ur10_j5.yaml) over a CAN bus, on the host: the device
# file docs/devices/paper_ur10_j5_vcan.yaml (the paper's firmware and path on six CiA 402 drives on
# vcan0, lockstep) with the scenario's simulated plant and faults. `tdvdc drives --config` this file
# serves the six simulated drives (sim::CanDriveServer) for `tdvdcd` (or `tdvdc run`) of the device;
# `tdvdc run --backend sim` runs the same drives in process behind the same codec (codec cia402,
# sim::Cia402LoopbackBus): the HIL test hil_run_over_vcan checks that tdvdcd over vcan and that run
# write byte-identical telemetry. Format: docs/run_format.md; how to run it: docs/socketcan.md.
device: ../devices/paper_ur10_j5_vcan.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5.yaml   # its plant and experiment (faults, start offset) only
duration_s: 8.0
