#!/usr/bin/env bash
# HIL (ctest hil_socketcan_txqueuelen, under run_on_vcan.sh): the SocketCAN master checks each
# interface's txqueuelen at start. Shorter than one cycle's frames (6 RPDOs + SYNC + heartbeat = 8
# on vcan0) is refused, naming the interface, the value and the fix; 0 (vcan's queueless default)
# and a long enough queue pass the check (the start then waits for drives, which are absent here:
# its error must be the boot-up one, not the queue).
# usage: check_txqueuelen.sh TDVDC RUNFILE
set -uo pipefail
[ $# -eq 2 ] || { echo "usage: $0 TDVDC RUNFILE" >&2; exit 2; }
tdvdc=$1 run=$2 me=check_txqueuelen
fail() { echo "$me: FAILED: $*"; exit 1; }
attempt() {  # txqueuelen -> the run's output
  ip link set vcan0 txqueuelen "$1" || fail "ip link set vcan0 txqueuelen $1"
  "$tdvdc" run --config "$run" --simulated-cycles 10 --csv '' --tdlog '' 2>&1
}
out=$(attempt 3); echo "txqueuelen 3: $out" | tail -2
grep -q "vcan0: txqueuelen 3 is shorter than one cycle's 8 frames: ip link set vcan0 txqueuelen 16" <<<"$out" ||
  fail "txqueuelen 3 was not refused by name"
for len in 0 16; do
  out=$(attempt "$len"); echo "txqueuelen $len: $out" | tail -1
  grep -q "txqueuelen" <<<"$out" && fail "txqueuelen $len refused"
  grep -q "no boot-up" <<<"$out" || fail "txqueuelen $len: expected the start to wait for the absent drives"
done
ip link set vcan0 txqueuelen 0
echo "$me: ok"
