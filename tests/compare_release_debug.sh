#!/usr/bin/env bash
# Release vs debug-asan-ubsan: the same simulated-time `tdvdc run` in both builds, the telemetry
# CSVs compared column by column (docs/executive.md, "Release and debug agree"). Build both first:
#   cmake --build --preset release --target tdvdc
#   cmake --build --preset debug-asan-ubsan --target tdvdc
# Usage: tests/compare_release_debug.sh [CYCLES] [TOLERANCE]   (defaults 30000, 0)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cycles=${1:-30000}
tolerance=${2:-0}
out=$root/build/test-out/release_vs_debug
mkdir -p "$out"
cd "$out"  # the run file's flight-recorder directory is relative
for b in build build-asan; do
  "$root/$b/bin/tdvdc" run --config "$root/docs/runs/paper_ur10_j5_rt.yaml" --simulated-cycles "$cycles" \
    --csv "$out/$b.csv" --tdlog '' > "$out/$b.txt"
  tail -1 "$out/$b.txt"
done
"$root/build/bin/tdvdc" csvdiff "$out/build.csv" "$out/build-asan.csv" --tolerance "$tolerance"
