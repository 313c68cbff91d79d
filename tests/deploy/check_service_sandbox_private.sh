#!/usr/bin/env bash
# ctest hil_service_sandbox_private: check_service_sandbox.sh run from a checkout the service's
# user cannot enter, as a clone in `mktemp -d` (mode 0700) or under /root is. What it needs (the
# script, the program, the run file, the scenario and the models it names, the unit file) is
# copied into a fresh private directory and run from there, under run_on_vcan.sh like
# hil_service_sandbox. First asserted: uid 65534 cannot reach the copy (else this proves nothing);
# then the check itself must pass, which it can only if it stages what the service opens elsewhere.
# usage: check_service_sandbox_private.sh RUN_ON_VCAN CHECK_SCRIPT TDVDC RUN_FILE UNIT_FILE [SCENARIO]
set -uo pipefail
me=check_service_sandbox_private
[ $# -eq 5 ] || [ $# -eq 6 ] || { echo "usage: $me RUN_ON_VCAN CHECK_SCRIPT TDVDC RUN_FILE UNIT_FILE [SCENARIO]" >&2; exit 2; }
runner=$1 check=$2 tdvdc=$3 run_src=$4 unit=$5 scenario_arg=${6:-}
fail() { echo "$me: FAIL: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || fail "must run as root (the check switches to the service's user)"
command -v setpriv >/dev/null 2>&1 || fail "setpriv not found (Debian package util-linux)"

private=$(mktemp -d) || fail "mktemp -d failed"
trap 'rm -rf "$private"' EXIT
[ "$(stat -c %a "$private")" = 700 ] || fail "mktemp -d made $private with mode $(stat -c %a "$private"), not 0700"
# The same relative layout as the checkout: docs/runs, docs/scenarios, docs/models.
mkdir -p "$private/tests/deploy" "$private/bin" "$private/docs/runs" "$private/docs/scenarios" "$private/docs/models" "$private/toolchain" ||
  fail "cannot lay out $private"
cp "$check" "$private/tests/deploy/" && cp "$tdvdc" "$private/bin/tdvdc" && cp "$run_src" "$private/docs/runs/" &&
  cp "$unit" "$private/toolchain/" || fail "cannot copy into $private"
scenario=$(sed -n 's/^scenario: *//p' "$run_src")
scenario_src=$(realpath "$(dirname "$run_src")/$scenario") || fail "the scenario of $run_src is not there"
cp "$scenario_src" "$private/docs/scenarios/" || fail "cannot copy $scenario_src"
extra=()
if [ -n "$scenario_arg" ]; then
  cp "$scenario_arg" "$private/docs/scenarios/" || fail "cannot copy $scenario_arg"
  extra=("$private/docs/scenarios/$(basename "$scenario_arg")")
fi
for m in $(cat "$scenario_src" ${scenario_arg:+"$scenario_arg"} | grep -oE '\.\./models/[A-Za-z0-9_.-]+' | sort -u); do
  cp "$(dirname "$scenario_src")/$m" "$private/docs/models/" || fail "cannot copy the model $m"
done
copy_check="$private/tests/deploy/$(basename "$check")"
copy_run="$private/docs/runs/$(basename "$run_src")"
copy_unit="$private/toolchain/$(basename "$unit")"
[ "$(sed -n 's/^scenario: *//p' "$copy_run")" = "../scenarios/$(basename "$scenario_src")" ] ||
  fail "$run_src does not name its scenario as ../scenarios/<file>: the copy would not find it"

if setpriv --reuid=65534 --regid=65534 --clear-groups test -x "$private/bin/tdvdc"; then
  fail "uid 65534 can reach $private/bin/tdvdc: the copy is not private, so this checks nothing"
fi
echo "private copy: $private (mode 0700; uid 65534 cannot reach it)"

"$runner" --timeout 240 -- "$copy_check" "$private/bin/tdvdc" "$copy_run" "$copy_unit" "$private/out" "${extra[@]}"
rc=$?
[ "$rc" -eq 0 ] || fail "check_service_sandbox.sh from the private copy exited $rc"
echo "$me: PASS"
