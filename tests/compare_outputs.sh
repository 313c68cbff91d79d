#!/usr/bin/env bash
# "Nothing moves": the numbers the project reports, before and after a change. Runs every shipped
# scenario (docs/scenarios/*.yaml, `tdvdc scenario --no-plots`) and every run file (docs/runs/*.yaml,
# `tdvdc run --simulated-cycles N`) with two builds, each on its own tree's shipped files, then
# compares:
#   results.json   every number equal (parsed; to 10 significant digits when the old file had no
#                  more), apart from wall_s and fields only the new one has;
#   telemetry CSV  byte-identical.
#
# Usage:
#   tests/compare_outputs.sh REF [CYCLES]
#       builds git REF (e.g. origin/main, HEAD~3) in build/compare/ref-tree, runs it and this tree's
#       build/bin/tdvdc (build it first), compares; exit 0 when nothing moved.
#   tests/compare_outputs.sh run BIN TREE OUT [CYCLES]   outputs of one build into OUT
#   tests/compare_outputs.sh diff OLD NEW                compare two OUT directories
# CYCLES defaults to 100000. Needs python3 (the JSON comparison). Takes ~10 min on 2 cores.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)

run_outputs() {  # BIN TREE OUT CYCLES
  local bin tree=$2 out=$3 cycles=$4
  bin=$(realpath "$1")
  mkdir -p "$out"
  out=$(cd "$out" && pwd)
  local pids=()
  for f in "$tree"/docs/scenarios/*.yaml; do
    case $f in *_family.yaml) continue ;; esac  # a robustness family, not a scenario
    local n
    n=$(basename "$f" .yaml)
    ("$bin" scenario "$f" --out "$out/scenario/$n" --no-plots > "$out/scenario_$n.txt" 2>&1 ||
       echo "FAILED: scenario $n" >> "$out/failures") &
    pids+=($!)
    if [ ${#pids[@]} -ge 2 ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
  done
  wait
  for f in "$tree"/docs/runs/*.yaml; do
    local n
    n=$(basename "$f" .yaml)
    # Drives over the wire need a (v)CAN: those runs are the HIL tests' (tests/hil/). The bus
    # section is the run file's, or its device file's.
    local dev
    dev=$(sed -n 's/^device: *\([^ #]*\).*/\1/p' "$f")
    if grep -Eq '^\s*backend:\s*socketcan' "$f" ${dev:+"$(dirname "$f")/$dev"}; then
      echo "run $n: socketcan backend, left to the HIL tests"; continue
    fi
    mkdir -p "$out/run/$n"
    (cd "$out/run/$n" && "$bin" run --config "$f" --simulated-cycles "$cycles" --csv "$out/run/$n/telemetry.csv" \
       --tdlog '' > "$out/run_$n.txt" 2>&1) || echo "FAILED: run $n" >> "$out/failures"
  done
  if [ -f "$out/failures" ]; then cat "$out/failures" >&2; return 1; fi
}

diff_outputs() {  # OLD NEW
  python3 - "$1" "$2" <<'EOF'
import json, math, os, sys
old, new = sys.argv[1], sys.argv[2]
bad = 0
def walk(a, b, path):
    global bad
    if isinstance(a, dict):
        if not isinstance(b, dict):
            print(f"{path}: was an object, now {type(b).__name__}"); bad += 1; return
        for k in a:
            if k == "wall_s": continue
            if k not in b:
                print(f"{path}.{k}: missing in the new output"); bad += 1; continue
            walk(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            print(f"{path}: list differs in length or type"); bad += 1; return
        for i, (x, y) in enumerate(zip(a, b)): walk(x, y, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool) and isinstance(b, (int, float)):
        # Before nlohmann-json, results.json printed 10 significant digits; now every double in
        # full. Equal means equal at the old file's precision.
        if not (a == b or float(f"{b:.10g}") == a or (math.isnan(a) and math.isnan(b))):
            print(f"{path}: {a!r} -> {b!r}"); bad += 1
    elif a != b:
        print(f"{path}: {a!r} -> {b!r}"); bad += 1
sdir = os.path.join(old, "scenario")
for n in sorted(os.listdir(sdir)):
    fo, fn = os.path.join(sdir, n, "results.json"), os.path.join(new, "scenario", n, "results.json")
    if not os.path.exists(fn):
        print(f"scenario {n}: no results.json in the new output"); bad += 1; continue
    walk(json.load(open(fo)), json.load(open(fn)), n)
    print(f"scenario {n}: compared")
rdir = os.path.join(old, "run")
for n in sorted(os.listdir(rdir)):
    fo, fn = os.path.join(rdir, n, "telemetry.csv"), os.path.join(new, "run", n, "telemetry.csv")
    same = os.path.exists(fn) and open(fo, "rb").read() == open(fn, "rb").read()
    print(f"run {n}: telemetry {'byte-identical' if same else 'DIFFERS'} ({os.path.getsize(fo)} bytes)")
    bad += 0 if same else 1
print("nothing moved" if bad == 0 else f"{bad} difference(s)")
sys.exit(0 if bad == 0 else 1)
EOF
}

case "${1:-}" in
  run) run_outputs "$2" "$(cd "$3" && pwd)" "$4" "${5:-100000}" ;;
  diff) diff_outputs "$2" "$3" ;;
  ""|-h|--help) sed -n '2,17p' "$0"; exit 2 ;;
  *)
    ref=$1
    cycles=${2:-100000}
    work=$root/build/compare
    rm -rf "$work/ref-tree" "$work/old" "$work/new"
    mkdir -p "$work"
    git -C "$root" worktree prune
    git -C "$root" worktree add --detach "$work/ref-tree" "$ref" > /dev/null
    trap 'git -C "$root" worktree remove --force "$work/ref-tree"' EXIT
    (cd "$work/ref-tree" && cmake --preset release > /dev/null && cmake --build --preset release --target tdvdc > /dev/null)
    run_outputs "$work/ref-tree/build/bin/tdvdc" "$work/ref-tree" "$work/old" "$cycles"
    run_outputs "$root/build/bin/tdvdc" "$root" "$work/new" "$cycles"
    diff_outputs "$work/old" "$work/new"
    ;;
esac
