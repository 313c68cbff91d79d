#!/usr/bin/env bash
# HIL (ctest hil_service_sandbox, under tests/hil/run_on_vcan.sh, as root in the guest): what
# toolchain/tdvdc.service grants is enough for a real-time `tdvdc run` over SocketCAN, and what
# it withholds is not needed (docs/deployment.md, "Running as a service"). systemd itself is not
# started here (no systemd as PID 1): the unit's user, limits and capability set are reproduced
# with setpriv and prlimit, taking the limits from the unit file itself.
#   - `tdvdc drives` (root) serves the six simulated drives on vcan0;
#   - `tdvdc run` of RUN_FILE, rewritten to the box's rt section (enforce, SCHED_FIFO 80, memory
#     locked, CPU 0) and a 0.01 s wall-clock run, runs as uid/gid 65534 with no capability at all,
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
# directory of its own outside the checkout: bin/tdvdc (a copy), etc/run.yaml, share/ (the scenario
# and the models it names), a state directory (the working directory) and a log directory, both
# owned by the service's user. WORK_DIR (root's) gets the logs, the straces and the tdlogs.
# SCENARIO, if given, replaces the run file's scenario, and the executive's period becomes its
# period: the unit's run file is a 1 kHz one. (On User-mode Linux's one CPU the watchdog, at the
# loop's rate and above it, shares the CPU with the loop and the drive server; every wake-up of it
# is a trapped timer and clock read there, so at 10 kHz it leaves them little of the CPU.)
# usage: check_service_sandbox.sh TDVDC RUN_FILE UNIT_FILE WORK_DIR [SCENARIO]
set -uo pipefail
me=check_service_sandbox
[ $# -eq 4 ] || [ $# -eq 5 ] || { echo "usage: $me TDVDC RUN_FILE UNIT_FILE WORK_DIR [SCENARIO]" >&2; exit 2; }
tdvdc=$1 run_src=$2 unit=$3 work=$4 scenario_arg=${5:-}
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
install -d -m 0755 "$stage/bin" "$stage/etc" "$stage/share/scenarios" "$stage/share/models" &&
  install -d -m 0750 -o "$svc_uid" -g "$svc_gid" "$stage/state" "$stage/log" &&
  install -m 0755 "$tdvdc" "$stage/bin/tdvdc" || fail "cannot stage the program in $stage"
# The scenario next to its models, as in docs/ (it names them as ../models/<file>).
if [ -n "$scenario_arg" ]; then
  scenario_src=$(realpath "$scenario_arg") || fail "no scenario $scenario_arg"
else
  scenario_src=$(sed -n 's/^scenario: *//p' "$run_src")
  scenario_src=$(realpath "$(dirname "$run_src")/$scenario_src") || fail "the scenario of $run_src is not there"
fi
period=$(sed -n 's/^period_s: *\([0-9.eE+-]*\).*/\1/p' "$scenario_src")
[ -n "$period" ] || fail "$scenario_src has no period_s"
duration=$(awk -v p="$period" 'BEGIN { printf "%.9g", 100 * p }')
install -m 0644 "$scenario_src" "$stage/share/scenarios/" || fail "cannot stage $scenario_src"
models=$(grep -oE '\.\./models/[A-Za-z0-9_.-]+' "$scenario_src" | sort -u)
[ -n "$models" ] || fail "$scenario_src names no ../models/ file"
for m in $models; do
  install -m 0644 "$(dirname "$scenario_src")/$m" "$stage/share/models/" || fail "cannot stage the model $m"
done
run="$stage/etc/run.yaml"
# The run file with the box's rt section, the staged scenario at its period, 100 cycles on the wall clock.
sed -e "s|^scenario: .*|scenario: $stage/share/scenarios/$(basename "$scenario_src")|" -e "s/^duration_s: .*/duration_s: $duration/" \
    -e "s/^  period_s: .*/  period_s: $period/" \
    -e 's/^  mode: permissive/  mode: enforce/' -e 's/^  fifo_priority: 0/  fifo_priority: 80/' \
    -e 's/^  cpu: -1/  cpu: 0/' -e 's/^  lock_memory: false/  lock_memory: true/' \
    -e 's|^  csv: .*|  tdlog: telemetry.tdlog|' "$run_src" >"$run" || fail "cannot write $run"
grep -q "^  period_s: $period\$" "$run" || fail "$run_src has no executive period_s line to set to $period"
grep -q '^  mode: enforce' "$run" && grep -q '^  fifo_priority: 80' "$run" && grep -q '^  lock_memory: true' "$run" ||
  fail "could not rewrite the rt section of $run_src (expected permissive, fifo 0, lock_memory false)"
chmod 0644 "$run"
as_service() { setpriv --reuid="$svc_uid" --regid="$svc_gid" --clear-groups "$@"; }
# Before anything runs: the service's user reaches every staged file (else the run's failure
# would be about permissions, not about what the unit grants).
for f in "$stage/bin/tdvdc" "$run" "$stage/share/scenarios/$(basename "$scenario_src")" $(printf "$stage/share/models/%s " $(basename -a $models)); do
  as_service test -r "$f" || fail "uid $svc_uid cannot read the staged $f (is ${TMPDIR:-/tmp} traversable by it?)"
done
as_service test -x "$stage/bin/tdvdc" || fail "uid $svc_uid cannot execute $stage/bin/tdvdc"
for d in "$stage/state" "$stage/log"; do
  as_service test -w "$d" || fail "uid $svc_uid cannot write $d"
done
echo "staged in $stage: bin/tdvdc, etc/run.yaml, share/scenarios, share/models ($(basename -a $models | tr '\n' ' ')), state/ and log/ owned by $svc_uid"

# One run as the service's user with the given RLIMIT_RTPRIO; leaves $work/<tag>.{log,strace,vmlck}.
run_as_service() {
  local tag=$1 prio=$2 dpid rpid peak=0 l
  "$stage/bin/tdvdc" drives --config "$run" >"$work/$tag.drives.log" 2>&1 &
  dpid=$!
  for _ in $(seq 1 400); do
    grep -q '^drives: serving' "$work/$tag.drives.log" 2>/dev/null && break
    kill -0 "$dpid" 2>/dev/null || { cat "$work/$tag.drives.log"; fail "tdvdc drives ended before serving"; }
    sleep 0.05
  done
  (cd "$stage/state" && exec prlimit --rtprio="$prio" --memlock="$memlock_bytes" \
     setpriv --reuid="$svc_uid" --regid="$svc_gid" --clear-groups --no-new-privs --inh-caps=-all --bounding-set=-all \
     strace -f -qq --seccomp-bpf -o "$stage/log/$tag.strace" -e trace=socket,sched_setscheduler,sched_setattr,mlockall,sched_setaffinity \
     "$stage/bin/tdvdc" run --config "$run" --csv '' --tdlog "$stage/log/$tag.tdlog") >"$work/$tag.log" 2>&1 &
  rpid=$!
  while kill -0 "$rpid" 2>/dev/null; do
    for p in $(pgrep -u "$svc_uid" -x tdvdc); do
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
[ "$rc" -eq 0 ] || { cat "$work/granted.log"; fail "tdvdc run exited $rc as the service's user"; }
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
