#!/usr/bin/env bash
# HIL (ctest hil_bench_vcan_cycle, under run_on_vcan.sh): `tdvdc-bench --vcan-only --json` measures
# vcan_cycle_us, the SocketCAN master's round trip per cycle over vcan0 in lockstep against the
# simulated drive server (docs/benchmarks.md). Checked: the key is there and sane (the cycles asked
# for, 0 < median <= p99 <= max, the wall time at least the sum of half the cycles' medians, every
# cycle answered, no reason for a missing number); the numbers are printed, never bounded.
#
# usage: check_bench_vcan.sh TDVDC_BENCH CYCLES
set -uo pipefail
[ $# -eq 2 ] || { echo "usage: $0 TDVDC_BENCH CYCLES" >&2; exit 2; }
bench=$1 n=$2
me=check_bench_vcan
json=$("$bench" --vcan-only --json --vcan vcan0 --vcan-cycles "$n")
rc=$?
echo "$json"
[ $rc -eq 0 ] || { echo "$me: FAILED: tdvdc-bench exit $rc"; exit 1; }
get() { sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p" <<<"$json"; }
grep -q '"vcan_cycle_us":{' <<<"$json" || { echo "$me: FAILED: vcan_cycle_us is not an object"; exit 1; }
[ "$(get vcan_cycle_us_missing)" = null ] || { echo "$me: FAILED: vcan_cycle_us_missing is not null"; exit 1; }
awk -v med="$(get median)" -v p99="$(get p99)" -v max="$(get max)" -v cycles="$(get cycles)" -v wall="$(get wall_s)" \
    -v partial="$(get partial_cycles)" -v buserr="$(get bus_error_cycles)" -v n="$n" -v me="$me" 'BEGIN {
  ok = cycles == n && med > 0 && med <= p99 && p99 <= max && wall > 0 && wall >= 0.5 * n * med * 1e-6 && partial == 0 && buserr == 0
  if (!ok) { print me ": FAILED: cycles " cycles " (asked " n "), median " med " p99 " p99 " max " max " us, wall " wall " s, partial " partial ", bus error " buserr; exit 1 }
  printf "%s: PASSED: %d cycles, round trip median %.0f us, p99 %.0f us, max %.0f us, wall %.1f s\n", me, cycles, med, p99, max, wall
}'
