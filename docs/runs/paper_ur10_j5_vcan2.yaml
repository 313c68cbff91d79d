# paper_ur10_j5_vcan.yaml on two CAN interfaces (docs/devices/paper_ur10_j5_vcan2.yaml: joints 1-3
# on vcan0, joints 4-6 on vcan1). `tdvdc drives --config` this file serves each drive on its
# interface, one plant step per SYNC round (the SYNC has arrived on both). The HIL test
# hil_run_over_vcan2 checks that tdvdcd's run is byte-identical to the in-process codec run
# (`tdvdc run --backend sim`). Format: docs/run_format.md; how to run it: docs/socketcan.md.
device: ../devices/paper_ur10_j5_vcan2.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5.yaml   # its plant and experiment (faults, start offset) only
duration_s: 8.0
