# The box's example device (docs/devices/ur10_can_1khz.yaml: 1 kHz, three 1 Mbit/s buses) with the
# simulated plant of docs/scenarios/paper_ur10_j5_1khz.yaml, on the host: `tdvdc drives --config`
# this file serves the drives a bring-up can run tdvdcd against, and `tdvdc run --backend sim` runs
# the device loop in process (the systemd unit's check, deploy_systemd_verify). Real drives need
# no run file: the box runs the device file alone (docs/deployment.md). Format: docs/run_format.md.
device: ../devices/ur10_can_1khz.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5_1khz.yaml   # its plant and experiment (faults, start offset) only
duration_s: 60.0
