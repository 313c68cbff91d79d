# The paper's case study (docs/scenarios/paper_ur10_j5.yaml) over CAN FD in the aggregate layout
# (docs/protocol.md, "CAN FD layout"): per cycle one FD command frame 200 for the six drives and one
# FD feedback frame 181 (node 1, the first drive, answers for all six axes; no velocity: the master
# rebuilds it from the positions), on vcan0 with MTU 72; the SYNC carries the CiA 301 counter
# (sync_overflow 240). Otherwise paper_ur10_j5_vcan.yaml. The HIL test hil_run_over_vcan_fd checks
# that `tdvdc run` against `tdvdc drives` writes telemetry byte-identical to the in-process codec
# run of this file (--backend sim: sim::Cia402LoopbackBus, the same FD frames in memory).
device: ../devices/paper_ur10_j5_vcan_fd.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5.yaml   # its plant and experiment (faults, start offset) only
duration_s: 8.0
