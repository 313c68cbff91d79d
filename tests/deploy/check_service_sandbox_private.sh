#!/usr/bin/env bash
# ctest hil_service_sandbox_private: check_service_sandbox.sh run from a checkout the service's
# user cannot enter, as a clone in `mktemp -d` (mode 0700) or under /root is. What it needs (the
# script, the program, the run file, the scenario and the models it names, the unit file) is
# copied into a fresh private directory and run from there, under run_on_vcan.sh like
# hil_service_sandbox. First asserted: uid 65534 cannot reach the copy (else this proves nothing);
# then the check itself must pass, which it can only if it stages what the service opens elsewhere.
# usage: check_service_sandbox_private.sh RUN_ON_VCAN CHECK_SCRIPT TDVDC TDVDCD RUN_FILE UNIT_FILE
set -uo pipefail
me=check_service_sandbox_private
[ $# -eq 6 ] || { echo "usage: $me RUN_ON_VCAN CHECK_SCRIPT TDVDC TDVDCD RUN_FILE UNIT_FILE" >&2; exit 2; }
runner=$1 check=$2 tdvdc=$3 tdvdcd=$4 run_src=$5 unit=$6
fail() { echo "$me: FAIL: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || fail "must run as root (the check switches to the service's user)"
command -v setpriv >/dev/null 2>&1 || fail "setpriv not found (Debian package util-linux)"

private=$(mktemp -d) || fail "mktemp -d failed"
trap 'rm -rf "$private"' EXIT
[ "$(stat -c %a "$private")" = 700 ] || fail "mktemp -d made $private with mode $(stat -c %a "$private"), not 0700"
# The same relative layout as the checkout: docs/{runs,devices,scenarios,models}.
docs=$(cd "$(dirname "$run_src")/.." && pwd)
mkdir -p "$private/tests/deploy" "$private/bin" "$private/docs" "$private/toolchain" || fail "cannot lay out $private"
cp "$check" "$private/tests/deploy/" && cp "$tdvdc" "$private/bin/tdvdc" && cp "$tdvdcd" "$private/bin/tdvdcd" &&
  cp -r "$docs/runs" "$docs/devices" "$docs/scenarios" "$docs/models" "$private/docs/" &&
  cp "$unit" "$private/toolchain/" || fail "cannot copy into $private"
copy_check="$private/tests/deploy/$(basename "$check")"
copy_run="$private/docs/runs/$(basename "$run_src")"
copy_unit="$private/toolchain/$(basename "$unit")"

if setpriv --reuid=65534 --regid=65534 --clear-groups test -x "$private/bin/tdvdcd"; then
  fail "uid 65534 can reach $private/bin/tdvdcd: the copy is not private, so this checks nothing"
fi
echo "private copy: $private (mode 0700; uid 65534 cannot reach it)"

"$runner" --vcan 3 --timeout 240 -- "$copy_check" "$private/bin/tdvdc" "$private/bin/tdvdcd" "$copy_run" "$copy_unit" "$private/out"
rc=$?
[ "$rc" -eq 0 ] || fail "check_service_sandbox.sh from the private copy exited $rc"
echo "$me: PASS"
