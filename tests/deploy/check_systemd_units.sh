#!/usr/bin/env bash
# The systemd units shipped in toolchain/ (docs/deployment.md, "Running as a service"):
#   1. `systemd-analyze verify` accepts tdvdc.service and an instance of tdvdc-can@.service without
#      a single message. It exits 0 on an unknown key or a value it cannot parse (it only warns and
#      ignores the line), so any output at all fails here, and so does a non-zero exit status.
#   2. tdvdc.service's ExecStart command line is one the device program accepts: the line is taken
#      from the unit as it is. `tdvdcd --check DEVICE_FILE` accepts the box's example device file;
#      the line itself, with the built tdvdcd, parses (its refusal is of the missing
#      /etc/tdvdc/device.yaml, exit 2, not of an option); and the same line run in process, with
#      `tdvdc run --config RUN_FILE --backend sim --simulated-cycles 200` for `tdvdcd DEVICE_FILE`
#      (RUN_FILE: the device file with a simulated plant; no CAN here, no real-time set-up), with
#      LOGS_DIRECTORY and the working directory in WORK_DIR, must exit 0, print the run's report
#      and write exactly one telemetry-<start>.tdlog. The line on real drives over vcan:
#      hil_service_sandbox.
# usage: check_systemd_units.sh TOOLCHAIN_DIR TDVDC_BINARY TDVDCD_BINARY DEVICE_FILE RUN_FILE WORK_DIR
# Fails (never skips) when systemd-analyze is missing.
set -uo pipefail
me=check_systemd_units
[ $# -eq 6 ] || { echo "usage: $me TOOLCHAIN_DIR TDVDC_BINARY TDVDCD_BINARY DEVICE_FILE RUN_FILE WORK_DIR" >&2; exit 2; }
toolchain=$1 tdvdc=$2 tdvdcd=$3 device_file=$4 run_file=$5 work=$6
fail() { echo "$me: FAIL: $*" >&2; exit 1; }

command -v systemd-analyze >/dev/null 2>&1 ||
  fail "systemd-analyze not found on PATH (Debian package systemd; toolchain/bootstrap.sh installs it)"
[ -x "$tdvdc" ] || fail "no executable tdvdc at $tdvdc (build the target tdvdc first)"
[ -x "$tdvdcd" ] || fail "no executable tdvdcd at $tdvdcd (build the target tdvdcd first)"
[ -f "$device_file" ] || fail "no device file $device_file"
[ -f "$run_file" ] || fail "no run file $run_file"

rm -rf "$work" && mkdir -p "$work/units" "$work/logs" "$work/state" || fail "cannot create $work"
# Absolute: the service's command runs in another working directory.
tdvdc=$(realpath "$tdvdc") tdvdcd=$(realpath "$tdvdcd") device_file=$(realpath "$device_file")
run_file=$(realpath "$run_file") work=$(realpath "$work")
cp "$toolchain/tdvdc.service" "$toolchain/tdvdc-can@.service" "$work/units/" || fail "cannot copy the units"
# A template is verified through an instance: tdvdc-can@can0.service, which tdvdc.service requires.
ln -s "tdvdc-can@.service" "$work/units/tdvdc-can@can0.service"

echo "== systemd-analyze verify ($(systemd-analyze --version | head -1))"
out=$(cd "$work/units" && systemd-analyze verify ./tdvdc.service ./tdvdc-can@can0.service 2>&1)
rc=$?
[ -n "$out" ] && printf '%s\n' "$out"
[ $rc -eq 0 ] || fail "systemd-analyze verify exited $rc"
[ -z "$out" ] || fail "systemd-analyze verify printed the messages above (it ignores what it warns about)"
echo "ok: no message"

echo "== tdvdc.service's ExecStart, with the built tdvdcd"
line=$(grep -E '^ExecStart=' "$toolchain/tdvdc.service")
[ "$(printf '%s\n' "$line" | wc -l)" -eq 1 ] || fail "expected exactly one ExecStart= line, got: $line"
case $line in
  "ExecStart=/bin/sh -c '"*"'") ;;
  *) fail "ExecStart is not of the form /bin/sh -c '...' this check knows: $line" ;;
esac
cmd=${line#"ExecStart=/bin/sh -c '"}
cmd=${cmd%"'"}
cmd=${cmd//%%/%}  # systemd's specifier escape: %% is a literal %
for word in '/usr/local/bin/tdvdcd /etc/tdvdc/device.yaml' '$LOGS_DIRECTORY'; do
  case $cmd in *"$word"*) ;; *) fail "ExecStart no longer mentions $word: $cmd" ;; esac
done
"$tdvdcd" --check "$device_file" >"$work/check.log" 2>&1 || fail "tdvdcd --check $device_file: $(cat "$work/check.log")"
echo "ok: tdvdcd --check accepts ${device_file##*/}"
parse=${cmd//\/usr\/local\/bin\/tdvdcd \/etc\/tdvdc\/device.yaml/\"\$TDVDCD\" \"\$WORK\/no-device.yaml\"}
out=$(cd "$work/state" && TDVDCD=$tdvdcd WORK=$work LOGS_DIRECTORY=$work/logs /bin/sh -c "$parse" 2>&1)
rc=$?
[ $rc -eq 2 ] && printf '%s\n' "$out" | grep -q 'no-device.yaml: cannot open file' ||
  fail "tdvdcd did not take the unit's command line up to its device file (exit $rc): $out"
[ -z "$(find "$work/logs" -type f -print -quit)" ] || fail "tdvdcd wrote a log although its device file was refused"
echo "ok: the line parses; a missing device file is refused: $out"
cmd=${cmd//\/usr\/local\/bin\/tdvdcd \/etc\/tdvdc\/device.yaml/\"\$TDVDC\" run --config \"\$RUN_FILE\" --backend sim --simulated-cycles 200}
echo "sh -c: $cmd"
log=$(cd "$work/state" && TDVDC=$tdvdc RUN_FILE=$run_file LOGS_DIRECTORY=$work/logs /bin/sh -c "$cmd" 2>&1)
rc=$?
printf '%s\n' "$log" | tail -n 25
[ $rc -eq 0 ] || fail "the service's command exited $rc"
printf '%s\n' "$log" | grep -q '^run complete: 200 cycles' || fail "no 'run complete: 200 cycles' line in its report"
logs=$(find "$work/logs" -type f)
[ "$(printf '%s\n' "$logs" | grep -c .)" -eq 1 ] || fail "expected one file in LOGS_DIRECTORY, got: $logs"
case ${logs##*/} in
  telemetry-[0-9][0-9][0-9][0-9][0-9][0-9][0-9][0-9]-[0-9][0-9][0-9][0-9][0-9][0-9].tdlog) ;;
  *) fail "telemetry file not named telemetry-YYYYmmdd-HHMMSS.tdlog: $logs" ;;
esac
[ -z "$(find "$work/state" -name '*.csv' -print -quit)" ] || fail "a CSV was written although the unit passes --csv ''"
echo "ok: ${logs##*/}, $(stat -c %s "$logs") bytes; no CSV"
echo "$me: PASS"
