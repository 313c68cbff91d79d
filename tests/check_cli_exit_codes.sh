#!/bin/sh
# The exit codes of docs/cli.md, each from a real case: 0 ok, 1 the run failed, 2 bad input; and
# the command line's own behaviour (help, version, unknown options named with what is allowed).
# usage: check_cli_exit_codes.sh TDVDC DOCS_DIR WORK_DIR
set -u
tdvdc=$1 docs=$2 work=$3
me=check_cli_exit_codes
rm -rf "$work" && mkdir -p "$work" || exit 1
fails=0
# expect CODE PATTERN CMD...: CMD exits with CODE and its stdout + stderr match the grep -E PATTERN.
expect() {
  code=$1 pattern=$2
  shift 2
  "$@" >"$work/out" 2>&1
  rc=$?
  if [ "$rc" -ne "$code" ]; then
    echo "$me: FAILED: exit $rc, expected $code: $*"; sed 's/^/    /' "$work/out" | head -n 20; fails=$((fails + 1))
  elif ! grep -Eq -- "$pattern" "$work/out"; then
    echo "$me: FAILED: output lacks /$pattern/: $*"; sed 's/^/    /' "$work/out" | head -n 20; fails=$((fails + 1))
  else
    echo "ok (exit $rc): $*"
  fi
}
run=$docs/runs/healthy_rt.yaml

# 0: ok
expect 0 'run complete: 100 cycles' "$tdvdc" run --config "$run" --simulated-cycles 100 --csv "$work/a.csv" --tdlog ''
expect 0 'run complete: 100 cycles' "$tdvdc" run --config "$run" --simulated-cycles 100 --csv "$work/b.csv" --tdlog ''
expect 0 '' "$tdvdc" csvdiff "$work/a.csv" "$work/b.csv"
expect 0 'Usage: tdvdc \[OPTIONS\] \[SUBCOMMAND\]' "$tdvdc" --help
expect 0 'Usage: tdvdc \[OPTIONS\] \[SUBCOMMAND\]' "$tdvdc" help
expect 0 '--duration S +simulated seconds, 0\.\.3600 \(default 4\)' "$tdvdc" help demo
expect 0 '^tdvdc [0-9]+\.[0-9]+\.[0-9]+ \(git [^)]+\)$' "$tdvdc" --version
for c in demo scenario fault-matrix soak robustness tune check-config mjcf faults log2csv run drives budget decode csvdiff; do
  expect 0 "Usage: tdvdc $c " "$tdvdc" "$c" --help
done
# The fault-matrix is a finished study: its help never calls it work in progress.
"$tdvdc" fault-matrix --help >"$work/fm_help" 2>&1
if grep -qi 'work in progress' "$work/fm_help"; then echo "$me: FAILED: fault-matrix --help says work in progress"; fails=$((fails + 1)); fi

# 1: the run failed (an I/O error: the CSV's directory is a file; two runs that differ)
: >"$work/not_a_dir"
expect 1 'error: .*not_a_dir' "$tdvdc" run --config "$run" --simulated-cycles 100 --csv "$work/not_a_dir/x.csv" --tdlog ''
sed '3s/^\([^,]*\),[^,]*/\1,12345/' "$work/a.csv" >"$work/a_changed.csv"
expect 1 '' "$tdvdc" csvdiff "$work/a.csv" "$work/a_changed.csv"
expect 1 'error: cannot open' "$tdvdc" csvdiff "$work/a.csv" "$work/missing.csv"

# 2: bad input (usage; a configuration, scenario or model file refused)
expect 2 'Usage: tdvdc' "$tdvdc"
expect 2 "unknown argument '--bogus'.*allowed: --config FILE" "$tdvdc" run --config "$run" --bogus
expect 2 "unknown command or argument 'nosuch'" "$tdvdc" nosuch
expect 2 "--fault-joint: '7': expected a whole number in \[1, 6\]" "$tdvdc" demo --fault-joint 7
expect 2 "--simulated-cycles: '1.5': expected a whole number" "$tdvdc" run --config "$run" --simulated-cycles 1.5
expect 2 "--backend: 'can': expected sim or socketcan" "$tdvdc" run --config "$run" --backend can
expect 2 '--config is required' "$tdvdc" run
printf 'scenario: %s/scenarios/paper_ur10_j5.yaml\nduration_s: 1\nno_such_key: 3\n' "$docs" >"$work/refused_run.yaml"
expect 2 'no_such_key' "$tdvdc" run --config "$work/refused_run.yaml" --simulated-cycles 10
expect 2 'error: .*missing_scenario.yaml' "$tdvdc" fault-matrix --scenario "$work/missing_scenario.yaml" --out "$work/fm"
expect 2 'error: .*missing_model.yaml' "$tdvdc" mjcf --model "$work/missing_model.yaml"
expect 2 "'nope' is not listed" "$tdvdc" scenario "$docs/scenarios/paper_ur10_j5.yaml" --out "$work/s" --controllers nope
# tune --family's fractions are in (0, 1]: refused before any run, with the key, the value and the range.
fam=$docs/scenarios/robustness_family.yaml
expect 2 "--within-limits-fraction: '1.5': expected a number in \(0, 1\]" "$tdvdc" tune --family "$fam" --controller td_vdc --out "$work/t" --within-limits-fraction 1.5
expect 2 "--within-limits-fraction: '0': expected a number in \(0, 1\]" "$tdvdc" tune --family "$fam" --controller td_vdc --out "$work/t" --within-limits-fraction 0
expect 2 "--quantile: '0': expected a number in \(0, 1\]" "$tdvdc" tune --family "$fam" --controller td_vdc --out "$work/t" --quantile 0
expect 2 "--within-limits-fraction is for --family only" "$tdvdc" tune --scenario "$docs/scenarios/paper_ur10_j5.yaml" --controller td_vdc --out "$work/t" --within-limits-fraction 0.9

# --json: stdout is results.json's document and nothing else; the notes go to stderr. Piped, no
# progress line; on a terminal (script(1) gives one), a progress line on stderr, and none with --quiet.
scen=$docs/scenarios/paper_ur10_j5.yaml
"$tdvdc" scenario "$scen" --out "$work/sj" --controllers pd_g --no-plots --json >"$work/sj.out" 2>"$work/sj.err"
rc=$?
if [ $rc -ne 0 ] || [ "$(head -c 1 "$work/sj.out")" != "{" ] || [ "$(tail -n 1 "$work/sj.out")" != "}" ] ||
   ! grep -q '"pd_g"' "$work/sj.out" || ! cmp -s "$work/sj.out" "$work/sj/results.json" || grep -q 'scenario .*controllers,' "$work/sj.err"; then
  echo "$me: FAILED: scenario --json (exit $rc): stdout is not results.json alone, or a progress line when piped"; fails=$((fails + 1))
else
  echo "ok: scenario --json prints results.json on stdout, no progress line when piped"
fi
if command -v script >/dev/null 2>&1; then
  script -qec "\"$tdvdc\" scenario \"$scen\" --out \"$work/st\" --controllers pd_g --no-plots >/dev/null" "$work/tty.txt" >/dev/null 2>&1
  script -qec "\"$tdvdc\" scenario \"$scen\" --out \"$work/sq\" --controllers pd_g --no-plots --quiet >/dev/null" "$work/tty_quiet.txt" >/dev/null 2>&1
  if ! grep -q 'scenario paper_ur10_j5: 1/1 controllers, [0-9]' "$work/tty.txt" || grep -q 'controllers, [0-9]' "$work/tty_quiet.txt"; then
    echo "$me: FAILED: progress line on a terminal (or not suppressed by --quiet)"; fails=$((fails + 1))
  else
    echo "ok: progress line on a terminal, none with --quiet"
  fi
else
  echo "$me: FAILED: script(1) (bsdutils) is missing: cannot check the progress line on a terminal"; fails=$((fails + 1))
fi

[ "$fails" -eq 0 ] || { echo "$me: $fails check(s) FAILED"; exit 1; }
echo "$me: every exit code as documented"
