# A controller box's run file (docs/deployment.md): TD-VDC at 1 kHz on six CiA 402 drives over
# three classic 1 Mbit/s CAN buses, two drives each (72.7 % worst-case load: a warning over 70 %,
# docs/deployment.md "CAN"), the real-time set-up enforced on the isolated CPU 3, the fault monitor
# and the mode machine reacting. Installed as /etc/tdvdc/run.yaml, with `scenario:` pointing at
# /etc/tdvdc/scenarios/ (the guide's install step rewrites it). The scenario's plant and faults
# are only used by `tdvdc drives` and `--backend sim` (the simulated drives), never by real drives.
# Format: docs/run_format.md.
device: ../devices/ur10_can_1khz.yaml   # the firmware, path, bus, executive, rt and telemetry: what the box runs
scenario: ../scenarios/paper_ur10_j5_1khz.yaml   # its plant and experiment (faults, start offset) only
duration_s: 60.0             # one run; the service exits after it
