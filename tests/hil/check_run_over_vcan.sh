#!/usr/bin/env bash
# HIL (ctest hil_run_over_vcan, under run_on_vcan.sh): the device program `tdvdcd` on the run
# file's device file, over a real vcan against `tdvdc drives` in another process, lockstep, in
# simulated time (--simulated-cycles), must write the same telemetry CSV, byte for byte, as the
# host's in-process run of the run file behind the same codec (`tdvdc run --backend sim`: codec
# cia402, sim::Cia402LoopbackBus). Also printed, not asserted: how far the codec round trip moves
# the results from the raw in-process run (--codec none). docs/socketcan.md, "tdvdc run over vcan".
# TDVDCD may be a command with words (e.g. "qemu-aarch64 build-cross/bin/tdvdcd").
#
# usage: check_run_over_vcan.sh TDVDC TDVDCD RUNFILE OUTDIR CYCLES
set -uo pipefail
[ $# -eq 5 ] || { echo "usage: $0 TDVDC TDVDCD RUNFILE OUTDIR CYCLES" >&2; exit 2; }
tdvdc=$1 tdvdcd=$2 run=$3 out=$4 n=$5
me=check_run_over_vcan
device=$(sed -n 's/^device: *\([^ #]*\).*/\1/p' "$run")
[ -n "$device" ] || { echo "$me: FAILED: $run names no device file (key device)"; exit 1; }
case $device in /*) ;; *) device=$(dirname "$run")/$device ;; esac
mkdir -p "$out" || exit 1
rm -f "$out"/can.csv "$out"/codec.csv "$out"/raw.csv "$out"/*.log
now() { date +%s.%N; }
dt() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }

"$tdvdc" drives --config "$run" >"$out/drives.log" 2>&1 &
dpid=$!
# The master resets the nodes at start: the server must have bound its socket first.
for _ in $(seq 1 400); do
  grep -q '^drives: serving' "$out/drives.log" 2>/dev/null && break
  kill -0 "$dpid" 2>/dev/null || { echo "$me: FAILED: tdvdc drives ended before serving:"; cat "$out/drives.log"; exit 1; }
  sleep 0.05
done
grep -q '^drives: serving' "$out/drives.log" || { echo "$me: FAILED: tdvdc drives not serving after 20 s"; kill "$dpid"; exit 1; }

t0=$(now)
# shellcheck disable=SC2086 # TDVDCD may carry an emulator
$tdvdcd "$device" --simulated-cycles "$n" --csv "$out/can.csv" --tdlog '' >"$out/run_can.log" 2>&1
rc=$?
t1=$(now)
# The master's NMT stop (SocketCanBus's destructor) ends the server; give it 10 s.
for _ in $(seq 1 200); do kill -0 "$dpid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$dpid" 2>/dev/null; then
  echo "$me: FAILED: tdvdc drives still running 10 s after the run ended (no NMT stop?)"; kill "$dpid"; wait "$dpid"; cat "$out/drives.log"; exit 1
fi
wait "$dpid"; drc=$?
echo "--- tdvdcd over vcan0 (socketcan, lockstep): exit $rc, $(dt "$t0" "$t1") s wall for $n cycles"
grep -E '^(cycles|modes|faults|  [a-z_]+ \(0x|safe stop|run complete)' "$out/run_can.log"
echo "--- tdvdc drives: exit $drc"
cat "$out/drives.log"
[ $rc -eq 0 ] && [ $drc -eq 0 ] || { echo "$me: FAILED"; cat "$out/run_can.log"; exit 1; }
# The run is judged too, not only its sameness: joint 5's fault (at 2 s) is the one fault
# confirmed (no false alarm, e.g. torque tracking during the CiA 402 enable handshake), and the
# arm continues underactuated.
if [ "$n" -gt 20001 ]; then
  grep -q '^faults: 1 confirmed' "$out/run_can.log" && grep -q 'drive_reported_fault (0x201), joint 5' "$out/run_can.log" &&
    grep -q 'final mode underactuated' "$out/run_can.log" ||
    { echo "$me: FAILED: expected exactly joint 5's drive_reported_fault and the underactuated mode"; exit 1; }
fi
awk -v a="$t0" -v b="$t1" -v n="$n" 'BEGIN { printf "mean cycle (round trip + controller + plant step) %.3f ms\n", (b - a) / n * 1e3 }'

t0=$(now)
"$tdvdc" run --config "$run" --backend sim --simulated-cycles "$n" --csv "$out/codec.csv" --tdlog '' >"$out/run_codec.log" 2>&1 || { echo "$me: FAILED: codec run"; cat "$out/run_codec.log"; exit 1; }
t1=$(now)
echo "--- in process, codec cia402: $(dt "$t0" "$t1") s wall"
grep -E '^(modes|run complete)' "$out/run_codec.log"
"$tdvdc" run --config "$run" --backend sim --codec none --simulated-cycles "$n" --csv "$out/raw.csv" --tdlog '' >"$out/run_raw.log" 2>&1 || { echo "$me: FAILED: raw run"; cat "$out/run_raw.log"; exit 1; }
echo "--- in process, codec none:"
grep -E '^(modes|run complete)' "$out/run_raw.log"

echo "--- report (not asserted): codec cia402 vs none (quantisation, the CiA 402 enable handshake, one period of command latency)"
"$tdvdc" csvdiff "$out/codec.csv" "$out/raw.csv" || true

if cmp "$out/can.csv" "$out/codec.csv"; then
  echo "$me: PASSED: over vcan and in process (codec cia402) byte-identical: $(wc -l <"$out/can.csv") lines, $(stat -c %s "$out/can.csv") bytes"
  exit 0
fi
echo "$me: FAILED: the telemetry over vcan differs from the in-process codec run:"
"$tdvdc" csvdiff "$out/can.csv" "$out/codec.csv"
exit 1
