#!/bin/bash
# The bus budget against canbusload (can-utils) on a real vcan: run under tests/hil/run_on_vcan.sh.
#   check_bus_budget_canbusload.sh BUS_BUDGET_CANBUSLOAD_BINARY
# Writes one cycle's frame set as a candump log (our codec, formatCandumpLog), replays it on vcan0
# with canplayer while candump and three canbusloads (worst case, -i no stuffing, -e exact) listen,
# then compares their counts with ours (bus_budget_canbusload check; docs/deployment.md "CAN").
set -u
bin=${1:?usage: $0 BUS_BUDGET_CANBUSLOAD_BINARY}
for tool in canbusload canplayer candump stdbuf; do
  command -v "$tool" > /dev/null || { echo "FAILED: $tool not found (apt-get install can-utils coreutils)"; exit 1; }
done
dir=$(mktemp -d "${TMPDIR:-/tmp}/bus_budget_hil.XXXXXX") || exit 1
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2> /dev/null; done; rm -rf "$dir"; }
trap cleanup EXIT
"$bin" gen "$dir/cycle.log" || exit 1
[ -r /proc/net/can/rcvlist_all ] || { echo "FAILED: no /proc/net/can/rcvlist_all (can.ko's receive lists) to see the listeners bind"; exit 1; }
receivers0=$(grep -cE '^ +vcan0 +000 +00000000 .* raw$' /proc/net/can/rcvlist_all || true)
# Line-buffered, so that what was counted is in the files when the tools are stopped.
stdbuf -oL candump -L vcan0 > "$dir/candump.txt" 2>&1 & pids+=($!)
stdbuf -oL canbusload -t vcan0@1000000 > "$dir/worst.txt" 2>&1 & pids+=($!)
stdbuf -oL canbusload -t -i vcan0@1000000 > "$dir/nostuff.txt" 2>&1 & pids+=($!)
stdbuf -oL canbusload -t -e vcan0@1000000 > "$dir/exact.txt" 2>&1 & pids+=($!)
# Each waits for a condition (up to $arrival_s s, generous: none of this is judged on time), not
# for a guessed time: the listeners are separate processes that start and read when they get the CPU.
arrival_s=30
wait_for() {  # wait_for WHAT COMMAND...: until COMMAND succeeds, else FAILED saying WHAT did not come
  local what=$1 until=$((SECONDS + arrival_s))
  shift
  until "$@"; do
    [ "$SECONDS" -lt "$until" ] || { echo "FAILED: $what within $arrival_s s"; exit 1; }
    sleep 0.05
  done
}
# The four listeners are up once their sockets are bound to vcan0: each is then a receiver of all
# identifiers (filter 000, mask 0) in the kernel's list, so no frame is sent before they hear it.
receivers() { grep -cE '^ +vcan0 +000 +00000000 .* raw$' /proc/net/can/rcvlist_all 2>/dev/null || true; }
listeners() { [ "$(receivers)" -ge $((receivers0 + 4)) ]; }
wait_for "candump and the three canbusloads bound to vcan0 (/proc/net/can/rcvlist_all)" listeners
reports() { grep -c '@1000000' "$1" 2>/dev/null || true; }
canplayer -I "$dir/cycle.log" vcan0=vcan0 || { echo "FAILED: canplayer"; exit 1; }
# candump has written every replayed frame, and canbusload (a report a second) has reported twice
# since: the first of those covers the last frame, whatever the phase of its second.
frames=$(grep -c ' vcan0 ' "$dir/cycle.log")
dumped() { [ "$(grep -c ' vcan0 ' "$dir/candump.txt")" -ge "$frames" ]; }
wait_for "candump's line of each of the $frames replayed frames" dumped
for f in worst nostuff exact; do
  n0=$(reports "$dir/$f.txt")
  two_more() { [ "$(reports "$dir/$f.txt")" -ge $((n0 + 2)) ]; }
  wait_for "two canbusload reports ($f.txt) after the replay" two_more
done
for p in "${pids[@]}"; do kill "$p" 2> /dev/null; done
wait 2> /dev/null
pids=()
echo "--- canbusload -e (exact) reports with frames:"
grep -B1 -E '@1000000 +[1-9]' "$dir/exact.txt" | grep -v '^--$' | head -80
echo "---"
"$bin" check "$dir/cycle.log" "$dir/candump.txt" "$dir/worst.txt" "$dir/nostuff.txt" "$dir/exact.txt"
