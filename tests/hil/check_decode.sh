#!/usr/bin/env bash
# HIL (ctest hil_decode_capture, under run_on_vcan.sh): a `tdvdc run` over vcan0 against `tdvdc
# drives` (lockstep, as check_run_over_vcan.sh), captured by candump; `tdvdc decode --config RUNFILE
# --csv` of the capture must agree with the run's telemetry CSV (docs/hil.md, docs/protocol.md
# "Reading a capture"). Frame k of the capture is matched to telemetry row k like this:
#   SYNC 0                      start()'s set-up SYNC (no RPDO before it)
#   RPDO1s before SYNC k+1      carry row k's command      (ControlLoop::write of cycle k sends them)
#   TPDO1/TPDO2 after SYNC k    are row k's measurement    (cycle k reads what write k-1 returned;
#                                                           row 0: the answers to the set-up SYNC)
# Checked, per joint j and row k:
#   q_j      == TPDO1 position_rad, exactly (the same double: both are DriveScale::positionRad of the
#               same counts, printed in shortest round-trip form by the same CSV writer);
#   tau_meas_j == TPDO2 torque_Nm, exactly (the same argument);
#   tau_cmd_j  vs RPDO1 target torque: |target_Nm - tau_cmd| <= lsb/2 + 1e-9 N.m (the codec rounds to
#               the nearest per mille; lsb 0.05 / 0.01 N.m in the vcan run file) while the controlword
#               is enable operation and the drive's last statusword said operation enabled; 0 per mille
#               otherwise (DriveCommander never enables onto a torque: the handshake's cycles, a
#               disabled or faulted drive). No command may saturate: the controller's limits (330,
#               330, 150, 56, 56, 56 N.m) are inside the codec's clamps (350 and 60 N.m).
#   qd is not compared: the firmware filters the velocity (ControlCycle::estimate), so qd is not a
#   decoded value.
# Also: SYNCs = cycles + 1 (the set-up SYNC), 6 RPDO1 per cycle's SYNC, 6 TPDO1 + 6 TPDO2 per SYNC
# (the drives send synchronous TPDOs only after a SYNC, none before the set-up one); the enable
# handshake shutdown -> switch on -> enable operation on every drive at cycles 0-2; NMT reset,
# start and the master's stop; heartbeats both ways; no frame refused, no bad line; past cycle
# 20001, joint 5's EMCY and fault statusword at the row where the telemetry's first fault is
# joint 5's drive_reported_fault (0x201).
#
# usage: check_decode.sh TDVDC RUNFILE OUTDIR CYCLES
set -uo pipefail
[ $# -eq 4 ] || { echo "usage: $0 TDVDC RUNFILE OUTDIR CYCLES" >&2; exit 2; }
tdvdc=$1 run=$2 out=$3 n=$4
me=check_decode
command -v candump >/dev/null && command -v cansend >/dev/null ||
  { echo "$me: FAILED: candump / cansend missing (apt-get install can-utils; all: bash toolchain/bootstrap.sh)"; exit 1; }
rm -rf "$out" && mkdir -p "$out" || exit 1
cap=$out/capture.log

# candump -L: the `candump -l` log format on stdout, flushed after every frame, so that the marker
# below shows when the capture has caught up. -d: dropped frames are reported (as DROPCOUNT lines,
# which decode refuses); -r: a large receive buffer so that none are.
# chrt -f: candump at real-time priority. Under UML (one CPU, synchronous writes to the host file
# system) a normally scheduled candump falls behind the two lockstep processes by more than its
# buffer over a 20000-cycle run (CI saw ~2700 frames dropped); at SCHED_FIFO it drains each frame
# as it arrives. Without the privilege (native vcan, not root) it runs normally, and said so.
rt=(chrt -f 20)
chrt -f 20 true 2>/dev/null || { rt=(); echo "$me: note: candump without real-time priority (chrt -f refused: not root?)"; }
"${rt[@]}" candump -L -d -r 8388608 vcan0 >"$cap" 2>"$out/candump.err" &
cpid=$!
"$tdvdc" drives --config "$run" >"$out/drives.log" 2>&1 &
dpid=$!
for _ in $(seq 1 400); do
  grep -q '^drives: serving' "$out/drives.log" 2>/dev/null && break
  kill -0 "$dpid" 2>/dev/null || { echo "$me: FAILED: tdvdc drives ended before serving:"; cat "$out/drives.log"; kill "$cpid"; exit 1; }
  sleep 0.05
done
kill -0 "$cpid" 2>/dev/null || { echo "$me: FAILED: candump ended:"; cat "$out/candump.err"; kill "$dpid"; exit 1; }

"$tdvdc" run --config "$run" --simulated-cycles "$n" --csv "$out/telemetry.csv" --tdlog '' >"$out/run.log" 2>&1
rc=$?
for _ in $(seq 1 200); do kill -0 "$dpid" 2>/dev/null || break; sleep 0.05; done
kill "$dpid" 2>/dev/null
wait "$dpid"; drc=$?
# The marker: 7FF is outside the predefined connection set (decode: unknown identifier). Once it
# is in the file, every frame before it is too.
cansend vcan0 7FF#CA7E
for _ in $(seq 1 400); do grep -q ' 7FF#CA7E$' "$cap" && break; sleep 0.05; done
kill -INT "$cpid"; wait "$cpid"
grep -E '^(cycles|modes|faults|  [a-z_]+ \(0x|run complete)' "$out/run.log"
[ $rc -eq 0 ] && [ $drc -eq 0 ] || { echo "$me: FAILED: run exit $rc, drives exit $drc"; cat "$out/run.log" "$out/drives.log"; exit 1; }
grep -q ' 7FF#CA7E$' "$cap" || { echo "$me: FAILED: the capture never showed the marker frame"; exit 1; }
if grep -q DROPCOUNT "$cap"; then echo "$me: FAILED: candump dropped frames:"; grep DROPCOUNT "$cap"; exit 1; fi
echo "--- capture: $(wc -l <"$cap") frames, $(stat -c %s "$cap") bytes"

"$tdvdc" decode "$cap" --config "$run" --csv >"$out/decoded.csv" 2>"$out/decode.err"
xrc=$?
cat "$out/decode.err"
[ $xrc -eq 0 ] || { echo "$me: FAILED: tdvdc decode exit $xrc"; exit 1; }
echo "--- tdvdc decode $(basename "$cap") --config $(basename "$run"), the first 40 lines of its text output:"
"$tdvdc" decode "$cap" --config "$run" 2>/dev/null | head -n 40
echo "--- the last 12 (decoded on their own):"
tail -n 12 "$cap" | "$tdvdc" decode - --config "$run" 2>/dev/null | tail -n 12

awk -F, -v n="$n" -v me="$me" '
function fail(msg) { if (fails < 20) print me ": FAILED: " msg; fails++ }
function abs(x) { return x < 0 ? -x : x }
BEGIN { s = 0 }  # SYNCs seen so far in the capture
FNR == 1 { for (i = 1; i <= NF; i++) col[FILENAME, $i] = i; next }
FILENAME == ARGV[1] {  # the telemetry
  k = $col[FILENAME, "cycle"]
  rows = k + 1
  for (j = 1; j <= 6; j++) {
    q[k, j] = $col[FILENAME, "q" j]; tm[k, j] = $col[FILENAME, "tau_meas" j]; tc[k, j] = $col[FILENAME, "tau_cmd" j]
  }
  if (first_fault_row == "" && $col[FILENAME, "fault_code"] != 0) {
    first_fault_row = k; first_fault = $col[FILENAME, "fault_code"]; first_fault_joint = $col[FILENAME, "fault_joint"]
  }
  next
}
{  # the decoded capture, in bus order
  f = FILENAME
  kind = $col[f, "kind"]; j = $col[f, "joint"]; st = $col[f, "status"]
  if (st != "ok") {
    if (kind == "unknown" && $col[f, "id"] == "7FF") { marker++; next }
    fail("line " $col[f, "line"] ": " $col[f, "frame"] " not decoded: " st); next
  }
  if (kind == "sync") { s++; next }                   # s: SYNCs so far; the next RPDOs are row s-1
  if (kind == "nmt") { nmt = nmt " " $col[f, "nmt_command"]; next }
  if (kind == "heartbeat") {  # operational ones: the periodic heartbeats (and the first after NMT start)
    if ($col[f, "nmt_state"] == "operational") { if ($col[f, "note"] == "master") hbm++; else hbd++ }
    next
  }
  if (kind == "emcy") {
    if (emcy_row == "") { emcy_row = s - 1; emcy_joint = j; emcy_code = $col[f, "emcy_code"] }
    next
  }
  if (kind == "rpdo1") {
    if (s == 0) { fail("line " $col[f, "line"] ": an RPDO1 before the set-up SYNC"); next }
    r = s - 1; nr++
    cw = $col[f, "command"]; p = $col[f, "target_torque_permille"]; tn = $col[f, "target_torque_Nm"]
    if (r < 3) hs[j] = hs[j] " " cw
    if (!((r, j) in tc)) { if (r < rows) fail("no telemetry command for row " r); next }
    T = tc[r, j] + 0
    if (cw == "enable_operation" && state[j] == "operation_enabled") {
      if (p != 0) lsb[j] = tn / p
      L = (j in lsb) ? lsb[j] : (j <= 3 ? 0.05 : 0.01)
      d = abs(tn - T); if (d > maxd[j]) maxd[j] = d
      if (d > L / 2 + 1e-9) fail("row " r " joint " j ": RPDO1 target " tn " N.m (" p " per mille) vs tau_cmd " tc[r, j] " (lsb " L ")")
      torque_checked++
    } else {
      if (p != 0) fail("row " r " joint " j ": " p " per mille with controlword " cw " in state " state[j])
      zero_checked++
    }
    next
  }
  if (kind == "tpdo1" || kind == "tpdo2") {
    if (s == 0) { fail("line " $col[f, "line"] ": a " kind " before the set-up SYNC (a synchronous TPDO answers a SYNC)"); next }
    r = s - 1  # answers to SYNC s-1 (SYNC 0: the set-up one) are row s-1
    if (kind == "tpdo1") {
      n1++; state[j] = $col[f, "state"]
      if (state[j] == "fault" && !((j) in fault_row)) fault_row[j] = r
      if ((r, j) in q) { if ($col[f, "position_rad"] != q[r, j]) fail("row " r " joint " j ": TPDO1 " $col[f, "position_rad"] " rad vs q " q[r, j]); else qeq++ }
    } else {
      n2++
      if ((r, j) in tm) { if ($col[f, "torque_Nm"] != tm[r, j]) fail("row " r " joint " j ": TPDO2 " $col[f, "torque_Nm"] " N.m vs tau_meas " tm[r, j]); else teq++ }
    }
    next
  }
  fail("line " $col[f, "line"] ": unexpected " kind)
}
END {
  if (rows != n) fail("telemetry rows " rows ", expected " n)
  if (s != n + 1) fail(s " SYNCs, expected " n + 1 " (the set-up SYNC and one per cycle)")
  if (nr != 6 * n) fail(nr " RPDO1, expected " 6 * n)
  if (n1 != 6 * s || n2 != 6 * s) fail(n1 " TPDO1 and " n2 " TPDO2, expected " 6 * s " each (6 per SYNC)")
  if (qeq != 6 * n || teq != 6 * n) fail(qeq " positions and " teq " torques equal to the telemetry, expected " 6 * n " each")
  for (j = 1; j <= 6; j++) if (hs[j] != " shutdown switch_on enable_operation") fail("joint " j " handshake:" hs[j])
  if (nmt != " reset_communication start stop") fail("NMT commands:" nmt)
  if (hbm < 1 || hbd <= 6) fail(hbm " master and " hbd " drive heartbeats (operational)")
  if (marker != 1) fail("the marker frame: " marker)
  if (n > 20001) {
    if (emcy_joint != 5 || first_fault_joint != 5 || first_fault != 513 || emcy_row != first_fault_row || fault_row[5] != first_fault_row)
      fail("joint 5 fault: EMCY " emcy_code " of joint " emcy_joint " at row " emcy_row ", fault statusword at row " fault_row[5] ", telemetry first fault " first_fault " joint " first_fault_joint " at row " first_fault_row)
    else printf "joint 5: EMCY %s and statusword fault in the answers to SYNC %d (cycle %d'\''s), the telemetry'\''s first fault (0x201, joint 5) at row %d\n", emcy_code, emcy_row, emcy_row - 1, first_fault_row
  } else if (emcy_row != "" || first_fault_row != "") fail("a fault before cycle 20001: EMCY row " emcy_row ", telemetry " first_fault_row)
  printf "checked %d rows: %d positions and %d measured torques identical to the telemetry; %d commanded torques within lsb/2 (max |diff| per joint:", rows, qeq, teq, torque_checked
  for (j = 1; j <= 6; j++) printf " %.4g", maxd[j]
  printf " N.m), %d zero while not enabled; %d SYNC, %d RPDO1, %d TPDO1, %d TPDO2, %d master / %d drive heartbeats\n", zero_checked, s, nr, n1, n2, hbm, hbd
  exit fails > 0
}' "$out/telemetry.csv" "$out/decoded.csv" || { echo "$me: FAILED"; exit 1; }
echo "$me: PASSED"
