#!/usr/bin/env bash
# HIL (ctest hil_run_over_vcan_fd, under run_on_vcan.sh: vcan0 with MTU 72): the CAN FD aggregate
# layout. check_run_over_vcan.sh on an FD run file (one FD command 200 and one FD feedback 181 per
# cycle, the SYNC with its counter): `tdvdcd` against `tdvdc drives`, lockstep, byte-identical
# telemetry to the in-process codec run (sim::Cia402LoopbackBus in the same layout); and the drive
# server saw every SYNC counter in order (sync_counter_errors 0). Then the FD layout's budget at
# 1 / 8 Mbit/s (printed; its figures are unit-tested in test_can_fd_heartbeat).
#
# usage: check_run_over_vcan_fd.sh TDVDC TDVDCD RUNFILE OUTDIR CYCLES
set -uo pipefail
[ $# -eq 5 ] || { echo "usage: $0 TDVDC TDVDCD RUNFILE OUTDIR CYCLES" >&2; exit 2; }
tdvdc=$1 tdvdcd=$2 run=$3 out=$4 n=$5
me=check_run_over_vcan_fd
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out" || exit 1
grep -q 'mtu 72' <<<"$(ip link show dev vcan0 2>/dev/null)" || { echo "$me: FAILED: vcan0 is not up with MTU 72 (CAN FD)"; exit 1; }
"$here/check_run_over_vcan.sh" "$tdvdc" "$tdvdcd" "$run" "$out" "$n" | tee "$out/check.log"
rc=${PIPESTATUS[0]}
[ "$rc" -eq 0 ] || { echo "$me: FAILED: the FD run over vcan"; exit 1; }
grep -q 'CAN FD aggregate layout' "$out/drives.log" || { echo "$me: FAILED: tdvdc drives did not serve the FD layout"; exit 1; }
grep -q 'sync_overflow 240, sync_counter_errors 0,' "$out/drives.log" ||
  { echo "$me: FAILED: the drive server counted SYNC counter errors (or no counter):"; grep sync_overflow "$out/drives.log"; exit 1; }
grep -q 'master heartbeat consumer .*: 0 timeouts' "$out/drives.log" ||
  { echo "$me: FAILED: the drives' consumer of the master's heartbeat expired during the run"; exit 1; }
# The budget with bit timing: a copy of the docs (the run file's paths are relative to it).
docs=$(cd "$(dirname "$run")/.." && pwd)
rm -rf "$out/docs" && mkdir -p "$out/docs" && cp -r "$docs/runs" "$docs/devices" "$docs/scenarios" "$docs/models" "$out/docs/" || exit 1
fd_budget=$out/docs/devices/$(basename "$run")
sed -i -e 's/bitrate: 0, fd: true/bitrate: 1000000, data_bitrate: 8000000, fd: true/' "$fd_budget"
echo "--- tdvdc budget of the FD layout at 1 / 8 Mbit/s (exit 1: infeasible at 10 kHz; not asserted here):"
"$tdvdc" budget "$fd_budget"
echo "$me: PASSED"
