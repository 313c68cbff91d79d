#!/usr/bin/env bash
# HIL (ctest hil_service_sandbox, under tests/hil/run_on_vcan.sh --vcan 3, as root in the guest):
# what toolchain/tdvdc.service grants is enough for the device program `tdvdcd` at wall-clock rate
# over SocketCAN, and what it withholds is not needed (docs/deployment.md, "Running as a service").
# systemd itself is not started here (no systemd as PID 1): the unit's user, limits and capability
# set are reproduced with setpriv and prlimit, taking the limits from the unit file itself.
#   - the box's example device file (RUN_FILE's device: ur10_can_1khz, 1 kHz, three buses, rt
#     enforced: SCHED_FIFO 80, memory locked), moved onto vcan0..vcan2 with User-mode Linux's
#     reply and heartbeat timeouts, its loop pinned to CPU 0 (the guest's only one), staged as the
#     installed unit has it (below);
#   - `tdvdc drives` (root) serves the six simulated drives of RUN_FILE's scenario for it;
#   - `tdvdcd` runs 100 wall-clock cycles of it as uid/gid 65534 with no capability at all,
#     no_new_privs, RLIMIT_RTPRIO and RLIMIT_MEMLOCK as the unit's LimitRTPRIO / LimitMEMLOCK, under
#     `strace -f` for the calls that matter: every socket() it makes, the scheduling calls, mlockall.
# Asserted: exit 0 and the report's "run complete"; the set-up's SCHED_FIFO 80, mlockall and
# affinity steps ok; the watchdog thread's SCHED_FIFO 81 granted (the loop's priority + 1: the run
# would not say if it were refused); every socket is in the unit's RestrictAddressFamilies
# (AF_CAN, AF_UNIX) and at least one is AF_CAN. Printed: the peak locked memory (VmLck).
# A second run with LimitRTPRIO one below (80) must show the watchdog's request refused: the check
# can fail. Timing is not judged (UML's round trip overruns every cycle).
# The service's user reaches nothing of the checkout: a clone in a 0700 directory (mktemp -d,
# /root) is not traversable by it. So what it opens is staged as the installed unit has it, in a
# directory of its own outside the checkout: bin/tdvdcd (a copy), etc/device.yaml, etc/models/ (the
# model it names), a state directory (the working directory) with its flight/ (as the guide's
# tmpfiles.d line makes /var/lib/tdvdc/flight) and a log directory, all owned by the service's user. WORK_DIR (root's) gets the logs, the straces and the tdlogs.
# usage: check_service_sandbox.sh TDVDC TDVDCD RUN_FILE UNIT_FILE WORK_DIR
set -uo pipefail
me=check_service_sandbox
[ $# -eq 5 ] || { echo "usage: $me TDVDC TDVDCD RUN_FILE UNIT_FILE WORK_DIR" >&2; exit 2; }
tdvdc=$1 tdvdcd=$2 run_src=$3 unit=$4 work=$5
fail() { echo "$me: FAIL: $*" >&2; exit 1; }
for tool in setpriv prlimit strace; do
  command -v "$tool" >/dev/null 2>&1 || fail "$tool not found (Debian packages util-linux and strace)"
done
[ "$(id -u)" -eq 0 ] || fail "must run as root (inside run_on_vcan.sh's guest) to switch to the service's user"

rtprio=$(sed -n 's/^LimitRTPRIO=//p' "$unit")
memlock=$(sed -n 's/^LimitMEMLOCK=//p' "$unit")
families=$(sed -n 's/^RestrictAddressFamilies=//p' "$unit")
[ -n "$rtprio" ] && [ -n "$memlock" ] && [ -n "$families" ] || fail "$unit lacks LimitRTPRIO, LimitMEMLOCK or RestrictAddressFamilies"
case $memlock in *M) memlock_bytes=$((${memlock%M} * 1024 * 1024)) ;; *) fail "LimitMEMLOCK=$memlock: expected <n>M" ;; esac
echo "unit: LimitRTPRIO=$rtprio LimitMEMLOCK=$memlock RestrictAddressFamilies=$families"

rm -rf "$work" && mkdir -p "$work" || fail "cannot create $work"
work=$(realpath "$work")
svc_uid=65534 svc_gid=65534

stage=$(mktemp -d "${TMPDIR:-/tmp}/tdvdc-service.XXXXXX") || fail "cannot create a staging directory"
trap 'rm -rf "$stage"' EXIT
chmod 0755 "$stage"
install -d -m 0755 "$stage/bin" "$stage/etc" "$stage/etc/models" &&
  install -d -m 0750 -o "$svc_uid" -g "$svc_gid" "$stage/state" "$stage/state/flight" "$stage/log" &&
  install -m 0755 "$tdvdcd" "$stage/bin/tdvdcd" || fail "cannot stage the program in $stage"
run_src=$(realpath "$run_src") || fail "no run file"
device_src=$(sed -n 's/^device: *\([^ #]*\).*/\1/p' "$run_src")
[ -n "$device_src" ] || fail "$run_src names no device file (key device)"
device_src=$(realpath "$(dirname "$run_src")/$device_src") || fail "the device file of $run_src is not there"
scenario_src=$(sed -n 's/^scenario: *\([^ #]*\).*/\1/p' "$run_src")
scenario_src=$(realpath "$(dirname "$run_src")/$scenario_src") || fail "the scenario of $run_src is not there"
models=$(grep -oE '\.\./models/[A-Za-z0-9_.-]+' "$device_src" | sort -u)
[ -n "$models" ] || fail "$device_src names no ../models/ file"
for m in $models; do
  install -m 0644 "$(dirname "$device_src")/$m" "$stage/etc/models/" || fail "cannot stage the model $m"
done
device="$stage/etc/device.yaml"
# The box's device file on the guest's vcans, UML's timeouts, the loop on CPU 0, a tdlog.
sed -e 's|\.\./models/|models/|g' -e 's/\bcan\([0-2]\)\b/vcan\1/g' -e 's/^  reply_timeout_s: .*/  reply_timeout_s: 0.2/' \
    -e 's/consumer_timeout_s: 0.3}/consumer_timeout_s: 2.0}/' -e 's/^  boot_timeout_s: .*/  boot_timeout_s: 5.0/' \
    -e 's/^  cpu: [0-9]*/  cpu: 0/' -e 's|^  csv: .*|  tdlog: telemetry.tdlog|' "$device_src" >"$device" || fail "cannot write $device"
grep -q '^  mode: enforce' "$device" && grep -q '^  fifo_priority: 80' "$device" && grep -q '^  lock_memory: true' "$device" &&
  grep -q '^  cpu: 0' "$device" && grep -q 'name: vcan2' "$device" ||
  fail "$device_src is not the box's example this check expects (rt enforced, SCHED_FIFO 80, memory locked, a CPU, three buses)"
chmod 0644 "$device"
# The drive server's run file (root's): the staged device with the scenario's plant.
drives_run="$work/drives_run.yaml"
printf 'device: %s\nscenario: %s\nduration_s: 1.0\n' "$device" "$scenario_src" >"$drives_run"
as_service() { setpriv --reuid="$svc_uid" --regid="$svc_gid" --clear-groups "$@"; }
# Before anything runs: the service's user reaches every staged file (else the run's failure
# would be about permissions, not about what the unit grants).
for f in "$stage/bin/tdvdcd" "$device" $(printf "$stage/etc/models/%s " $(basename -a $models)); do
  as_service test -r "$f" || fail "uid $svc_uid cannot read the staged $f (is ${TMPDIR:-/tmp} traversable by it?)"
done
as_service test -x "$stage/bin/tdvdcd" || fail "uid $svc_uid cannot execute $stage/bin/tdvdcd"
for d in "$stage/state" "$stage/state/flight" "$stage/log"; do
  as_service test -w "$d" || fail "uid $svc_uid cannot write $d"
done
echo "staged in $stage: bin/tdvdcd, etc/device.yaml, etc/models ($(basename -a $models | tr '\n' ' ')), state/ and log/ owned by $svc_uid"

# One run as the service's user with the given RLIMIT_RTPRIO; leaves $work/<tag>.{log,strace,vmlck}.
run_as_service() {
  local tag=$1 prio=$2 dpid rpid peak=0 l
  "$tdvdc" drives --config "$drives_run" >"$work/$tag.drives.log" 2>&1 &
  dpid=$!
  for _ in $(seq 1 400); do
    grep -q '^drives: serving' "$work/$tag.drives.log" 2>/dev/null && break
    kill -0 "$dpid" 2>/dev/null || { cat "$work/$tag.drives.log"; fail "tdvdc drives ended before serving"; }
    sleep 0.05
  done
  (cd "$stage/state" && exec prlimit --rtprio="$prio" --memlock="$memlock_bytes" \
     setpriv --reuid="$svc_uid" --regid="$svc_gid" --clear-groups --no-new-privs --inh-caps=-all --bounding-set=-all \
     strace -f -qq --seccomp-bpf -o "$stage/log/$tag.strace" -e trace=socket,sched_setscheduler,sched_setattr,mlockall,sched_setaffinity \
     "$stage/bin/tdvdcd" "$device" --cycles 100 --csv '' --tdlog "$stage/log/$tag.tdlog") >"$work/$tag.log" 2>&1 &
  rpid=$!
  while kill -0 "$rpid" 2>/dev/null; do
    for p in $(pgrep -u "$svc_uid" -x tdvdcd); do
      l=$(awk '/^VmLck/{print $2}' "/proc/$p/status" 2>/dev/null)
      [ -n "$l" ] && [ "$l" -gt "$peak" ] && peak=$l
    done
    sleep 0.05
  done
  wait "$rpid"; echo $? >"$work/$tag.rc"
  cp "$stage/log/$tag.strace" "$work/" 2>/dev/null || : >"$work/$tag.strace"
  cp "$stage/log/$tag.tdlog" "$work/" 2>/dev/null
  echo "$peak" >"$work/$tag.vmlck"
  for _ in $(seq 1 200); do kill -0 "$dpid" 2>/dev/null || break; sleep 0.05; done
  kill "$dpid" 2>/dev/null; wait "$dpid" 2>/dev/null
}

echo "== as uid $svc_uid, no capability, no_new_privs, RLIMIT_RTPRIO $rtprio, RLIMIT_MEMLOCK $memlock"
run_as_service granted "$rtprio"
rc=$(cat "$work/granted.rc")
grep -E '^(real-time set-up|ok |FAILED|skipped|cycles|faults|run complete)' "$work/granted.log"
[ "$rc" -eq 0 ] || { cat "$work/granted.log"; fail "tdvdcd exited $rc as the service's user"; }
grep -q '^run complete: ' "$work/granted.log" || fail "no 'run complete' line"
for step in 'SCHED_FIFO priority 80' 'mlockall(MCL_CURRENT | MCL_FUTURE)' 'CPU affinity to cpu 0'; do
  grep -qF "ok      $step" "$work/granted.log" || fail "the set-up step '$step' is not ok"
done
echo "--- strace (socket and scheduling calls):"
grep -vE 'SIGCHLD|exited with|\+\+\+' "$work/granted.strace" | sed 's/^[0-9]* *//' | sort | uniq -c
grep -qE 'sched_setscheduler\([0-9]+, SCHED_FIFO, \[81\]\) = 0' "$work/granted.strace" ||
  fail "the watchdog thread's SCHED_FIFO 81 was not granted (LimitRTPRIO must be rt.fifo_priority + 1)"
grep -qE 'socket\(AF_CAN, ' "$work/granted.strace" || fail "no AF_CAN socket: was this a SocketCAN run?"
used=$(grep -oE 'socket\(AF_[A-Z0-9]+' "$work/granted.strace" | sed 's/socket(//' | sort -u)
for fam in $used; do
  case " $families " in *" $fam "*) ;; *) fail "a socket of family $fam, which RestrictAddressFamilies=$families refuses" ;; esac
done
echo "ok: socket families used:" $used
echo "peak locked memory (VmLck): $(cat "$work/granted.vmlck") kB of $memlock"

echo "== the same with RLIMIT_RTPRIO $((rtprio - 1)): the watchdog's SCHED_FIFO $rtprio must be refused"
run_as_service short "$((rtprio - 1))"
grep -qE 'sched_setscheduler\([0-9]+, SCHED_FIFO, \[81\]\) = -1 EPERM' "$work/short.strace" ||
  { grep sched_setscheduler "$work/short.strace"; fail "with LimitRTPRIO=$((rtprio - 1)) the watchdog's request was not refused: the check above proves nothing"; }
echo "ok: refused (exit status $(cat "$work/short.rc"); the run does not report it, docs/deployment.md says how to check)"
echo "$me: PASS"
