#!/usr/bin/env bash
# HIL (ctest hil_bad_traffic, under run_on_vcan.sh, as root): bad traffic from can-utils while
# `tdvdc run` drives `tdvdc drives` over vcan0 in lockstep (docs/socketcan.md, "Bad traffic").
#   A. ignored: a foreign node flooding at full rate (cangen -g 0) and, all along, frames with our
#      identifiers but the wrong DLC or undefined values, identifiers that are not ours, 29-bit and
#      remote frames, error-warning frames (cansend). The telemetry must be byte-identical to the
#      in-process codec run: nothing of it reached the controller.
#   B. the interface going down mid-run (ip link set vcan0 down; up again after the run): link_down
#      on joints 1-6, a safe stop, latched, never back to a running mode. (Up again mid-run, the
#      drive server is gone, ended by the ENETDOWN it read: the master would then wait the whole
#      reply timeout every cycle; that re-arming is hil_socketcan_faults' part.)
#   C. a bus-off error frame mid-run (cansend): bus_off on joints 1-6, the same answer.
# The injections of B and C start after 1000 SYNCs (candump -n counts them); their runs are long
# enough for the stop to end latched (max_stop_time_s 0.4 s = 4000 cycles after it).
#
# usage: check_bad_traffic.sh TDVDC RUNFILE OUTDIR CYCLES_A CYCLES_B_C
set -uo pipefail
[ $# -eq 5 ] || { echo "usage: $0 TDVDC RUNFILE OUTDIR CYCLES_A CYCLES_B_C" >&2; exit 2; }
tdvdc=$1 run=$2 out=$3 n=$4 n_stop=$5
me=check_bad_traffic
mkdir -p "$out" || exit 1
rm -f "$out"/*.csv "$out"/*.log
for t in cansend cangen candump ip; do
  command -v "$t" >/dev/null || { echo "$me: FAILED: $t not found (apt-get install can-utils iproute2)"; exit 1; }
done
fail() { echo "$me: FAILED: $*"; exit 1; }
# The run file with a reply timeout of 5 s: the flood takes most of the guest's one CPU, and the
# drives' answers then come up to ~0.3 s late (measured), past the file's 0.2 s; a late answer
# would be a kPartial cycle, not bad traffic getting through. The scenario path made absolute.
src=$run
run="$out/run.yaml"
srcdir=$(cd "$(dirname "$src")" && pwd)
device=$(sed -n 's/^device: *\([^ #]*\).*/\1/p' "$src")
if [ -n "$device" ]; then
  # The bus section is the device file's: a copy of it, its model by absolute path.
  devsrc=$(cd "$srcdir" && realpath "$device") || fail "the device file of $src is not there"
  sed -e "s|\.\./models/|$(dirname "$devsrc")/../models/|g" -e 's|^  reply_timeout_s: .*|  reply_timeout_s: 5.0|' "$devsrc" >"$out/device.yaml" ||
    fail "cannot write $out/device.yaml"
  grep -q '^  reply_timeout_s: 5.0$' "$out/device.yaml" || fail "$devsrc has no bus.reply_timeout_s line to replace"
  sed -e "s|^device: .*|device: $out/device.yaml|" -e "s|^scenario: |scenario: $srcdir/|" "$src" >"$run" || fail "cannot write $run"
else
  sed -e "s|^scenario: |scenario: $srcdir/|" -e 's|^  reply_timeout_s: .*|  reply_timeout_s: 5.0|' "$src" >"$run" ||
    fail "cannot write $run"
  grep -q '^  reply_timeout_s: 5.0$' "$run" || fail "$src has no bus.reply_timeout_s line to replace"
fi
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; }
trap cleanup EXIT

# Starts `tdvdc drives` (log $1) and waits until it serves.
start_drives() {
  "$tdvdc" drives --config "$run" >"$1" 2>&1 &
  dpid=$!
  for _ in $(seq 1 400); do
    grep -q '^drives: serving' "$1" 2>/dev/null && return 0
    kill -0 "$dpid" 2>/dev/null || { cat "$1"; fail "tdvdc drives ended before serving"; }
    sleep 0.05
  done
  fail "tdvdc drives not serving after 20 s"
}
# Waits up to 10 s for the drives to end (the master's NMT stop, or their socket error).
stop_drives() {
  for _ in $(seq 1 200); do kill -0 "$dpid" 2>/dev/null || break; sleep 0.05; done
  kill "$dpid" 2>/dev/null
  wait "$dpid"
}
# The CSV's mode column (3rd): once it leaves 0 (fully actuated) it must never be 0 or 1 again.
never_resumes() {
  awk -F, 'NR > 1 { if ($3 != 0) left = 1; else if (left) { print "mode back to " $3 " at cycle " $1; bad = 1; exit } }
           END { if (!left) { print "the mode never left fully_actuated"; bad = 1 } exit bad }' "$1"
}

# ---- A: ignored ------------------------------------------------------------------------------------
start_drives "$out/drives_a.log"
cangen vcan0 -g 0 -i -I 123 -L 8 &
flood=$!
pids+=("$flood")
(
  while :; do
    for f in 181#11 281#0102030405060708 701#0505 081#00 701#42 701#85 181#010000000000 \
             187#370000000000 123#DEADBEEF 00000181#370000000000 181#R6 20000004#0004000000000000; do
      cansend vcan0 "$f" || exit 1
      sleep 0.02
    done
  done
) &
cans=$!
pids+=("$cans")
"$tdvdc" run --config "$run" --simulated-cycles "$n" --csv "$out/a.csv" --tdlog '' >"$out/run_a.log" 2>&1
rc=$?
kill -0 "$flood" 2>/dev/null || fail "cangen ended by itself during the run"
kill -0 "$cans" 2>/dev/null || fail "the cansend loop ended by itself (cansend failed)"
kill "$flood" "$cans"; wait "$flood" "$cans" 2>/dev/null
stop_drives
echo "--- A. foreign flood (cangen -g 0 -I 123) + wrong DLC / out of range / unknown ids / error warnings (cansend): run exit $rc"
grep -E '^(modes|faults|run complete)' "$out/run_a.log"
[ $rc -eq 0 ] || { cat "$out/run_a.log"; fail "run A"; }
grep -q '^faults: 0 confirmed' "$out/run_a.log" || fail "run A confirmed a fault"
"$tdvdc" run --config "$run" --backend sim --simulated-cycles "$n" --csv "$out/codec.csv" --tdlog '' >"$out/run_codec.log" 2>&1 ||
  { cat "$out/run_codec.log"; fail "the in-process codec run"; }
if ! cmp "$out/a.csv" "$out/codec.csv"; then
  "$tdvdc" csvdiff "$out/a.csv" "$out/codec.csv"
  fail "A: the telemetry under bad traffic differs from the in-process codec run"
fi
echo "A: byte-identical to the in-process codec run ($(wc -l <"$out/a.csv") lines): ignored"

# ---- B and C: safe stop, latched -------------------------------------------------------------------
# $1 name, $2 the injection (a shell command), $3 the expected code name, $4 what to run after.
stop_case() {
  local name=$1 inject=$2 code=$3 after=$4
  start_drives "$out/drives_$name.log"
  (candump -n 1000 vcan0,080:7FF >/dev/null && eval "$inject") &
  local inj=$!
  pids+=("$inj")
  "$tdvdc" run --config "$run" --simulated-cycles "$n_stop" --csv "$out/$name.csv" --tdlog '' >"$out/run_$name.log" 2>&1
  local rc=$?
  wait "$inj" || fail "$name: the injection failed"
  stop_drives
  eval "$after" || fail "$name: $after"
  echo "--- $name. $inject: run exit $rc"
  grep -E '^(modes|faults|  [a-z_]+ \(0x|safe stop|run complete)' "$out/run_$name.log"
  [ $rc -eq 0 ] || { cat "$out/run_$name.log"; fail "run $name did not complete"; }
  local j
  for j in 1 2 3 4 5 6; do
    grep -qE "^  $code \(0x[0-9a-f]+\), joint $j," "$out/run_$name.log" || fail "$name: no $code on joint $j"
  done
  grep -q "^safe stop: from cycle [0-9]*, cause $code" "$out/run_$name.log" || fail "$name: no safe stop caused by $code"
  grep -q 'final mode latched' "$out/run_$name.log" || fail "$name: not latched at the end"
  never_resumes "$out/$name.csv" || fail "$name: motion resumed"
  echo "$name: $code on joints 1-6, safe stop, latched, never resumed"
}
stop_case B "ip link set vcan0 down" link_down "ip link set vcan0 up"
stop_case C "cansend vcan0 20000040#0000000000000000" bus_off true
echo "$me: PASSED"
