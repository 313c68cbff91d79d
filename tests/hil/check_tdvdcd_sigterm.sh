#!/usr/bin/env bash
# HIL (ctest hil_tdvdcd_sigterm, under run_on_vcan.sh --vcan 3): the device program until it is
# told to stop, as systemd stops the unit. The box's example (docs/runs/ur10_can_1khz.yaml and its
# device file: 1 kHz, three buses, the delay-tuned gains) moved onto vcan0..vcan2, with UML's
# generous reply and heartbeat timeouts (as the vcan device files have them). `tdvdc drives`
# serves the simulated drives; `tdvdcd` runs the device file over them, lockstep, in simulated time
# (under UML a cycle takes milliseconds of wall time, which a controller paced by the wall clock
# cannot track; the stop path from the signal on is the same code), until it has cycled for a
# while, then gets SIGTERM. Asserted: exit 0; the report says the stop was raised and the arm
# latched at rest (every drive handed to its brake and disabled); the telemetry's last row is
# latched; the master's NMT stop ends the drive server by itself.
# usage: check_tdvdcd_sigterm.sh TDVDC TDVDCD RUNFILE OUTDIR
set -uo pipefail
me=check_tdvdcd_sigterm
[ $# -eq 4 ] || { echo "usage: $me TDVDC TDVDCD RUNFILE OUTDIR" >&2; exit 2; }
tdvdc=$1 tdvdcd=$2 run=$3 out=$4
fail() { echo "$me: FAIL: $*" >&2; exit 1; }
rm -rf "$out" && mkdir -p "$out" || fail "cannot create $out"
run=$(realpath "$run")
docs=$(cd "$(dirname "$run")/.." && pwd)
# The copies, with their relative paths intact.
mkdir -p "$out/docs" && cp -r "$docs/runs" "$docs/devices" "$docs/scenarios" "$docs/models" "$out/docs/" || fail "cannot copy $docs"
run=$out/docs/runs/$(basename "$run")
device=$(sed -n 's/^device: *\([^ #]*\).*/\1/p' "$run")
[ -n "$device" ] || fail "$run names no device file (key device)"
device=$(dirname "$run")/$device
sed -i -e 's/\bcan\([0-2]\)\b/vcan\1/g' -e 's/^  reply_timeout_s: .*/  reply_timeout_s: 0.2/' \
       -e 's/consumer_timeout_s: 0.3}/consumer_timeout_s: 2.0}/' -e 's/^  boot_timeout_s: .*/  boot_timeout_s: 5.0/' "$device"
grep -q 'name: vcan2' "$device" && grep -q '^  reply_timeout_s: 0.2' "$device" && grep -q 'consumer_timeout_s: 2.0}' "$device" ||
  fail "could not move $device onto vcan0..vcan2 with UML's timeouts"
"$tdvdc" drives --config "$run" >"$out/drives.log" 2>&1 &
dpid=$!
for _ in $(seq 1 400); do
  grep -q '^drives: serving' "$out/drives.log" 2>/dev/null && break
  kill -0 "$dpid" 2>/dev/null || { cat "$out/drives.log"; fail "tdvdc drives ended before serving"; }
  sleep 0.05
done
"$tdvdcd" "$device" --simulated-cycles 1000000000 --csv "$out/telemetry.csv" --tdlog '' >"$out/tdvdcd.log" 2>&1 &
pid=$!
# Cycling: the logger has written rows (wait for the condition, bounded).
for _ in $(seq 1 1200); do
  [ "$(wc -l <"$out/telemetry.csv" 2>/dev/null || echo 0)" -gt 1500 ] && break
  kill -0 "$pid" 2>/dev/null || { cat "$out/tdvdcd.log"; fail "tdvdcd ended before it was stopped"; }
  sleep 0.05
done
[ "$(wc -l <"$out/telemetry.csv")" -gt 1500 ] || { cat "$out/tdvdcd.log"; fail "tdvdcd wrote no 1500 telemetry rows in 60 s"; }
kill -TERM "$pid"
rc=0
for _ in $(seq 1 2400); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid"; fail "tdvdcd still running 120 s after SIGTERM"; fi
wait "$pid" || rc=$?
cat "$out/tdvdcd.log"
[ "$rc" -eq 0 ] || fail "tdvdcd exited $rc after SIGTERM"
grep -q '^stop requested: raised in cycle [0-9]*; the arm latched at rest' "$out/tdvdcd.log" ||
  fail "the report does not say the stop was raised and the arm latched at rest"
grep -q 'final mode latched' "$out/tdvdcd.log" || fail "the final mode is not latched"
last=$(tail -n 1 "$out/telemetry.csv" | cut -d, -f3)
[ "$last" = 3 ] || fail "the telemetry's last row has mode $last, not 3 (latched)"
for _ in $(seq 1 200); do kill -0 "$dpid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$dpid" 2>/dev/null; then kill "$dpid"; fail "tdvdc drives still serving 10 s after tdvdcd ended (no NMT stop?)"; fi
wait "$dpid" || true
echo "$me: PASS: exit 0, $(grep -c . "$out/telemetry.csv") telemetry lines, last mode latched"
