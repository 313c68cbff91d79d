#!/usr/bin/env bash
# Every shipped run file and scenario passes `tdvdc check-config` (exit 0, nothing on stderr but
# bus-budget warnings, nothing written), found by glob when the test runs so that a new file in
# docs/runs/ or docs/scenarios/ is covered without editing anything. And the printed resolution is
# complete and uses the loaders' key names: its first document, written back to a file and checked
# again, loads (the loaders refuse unknown keys) and resolves to the same text.
#   usage: check_config_shipped.sh TDVDC DOCS_DIR WORK_DIR
set -u
tdvdc=$1
docs=$(cd "$2" && pwd)
work=$3
rm -rf "$work"
mkdir -p "$work/cwd"
cd "$work/cwd" || exit 1

failures=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

files=("$docs"/runs/*.yaml "$docs"/scenarios/*.yaml)
[ "${#files[@]}" -ge 2 ] && [ -e "${files[0]}" ] || { echo "FAIL: no files under $docs/runs, $docs/scenarios"; exit 1; }
checked=0
for f in "${files[@]}"; do
  name=$(basename "$f" .yaml)
  out="$work/$name.out"
  err="$work/$name.err"
  "$tdvdc" check-config "$f" >"$out" 2>"$err"
  rc=$?
  if [ "$rc" -ne 0 ]; then
    fail "$f: exit $rc (want 0): $(cat "$err")"
    continue
  fi
  # Allowed on stderr: bus-budget warnings, the TDE margin check's and the joint-side gain cap's notes (docs/controller.md).
  if grep -v -e ': warning: bus interface ' -e ': controllers.td_vdc.gamma = .* TDE ' -e ': controllers.td_vdc.kj_Nms_per_rad = .* is capped at ' "$err" | grep -q .; then
    fail "$f: unexpected stderr: $(cat "$err")"
  fi
  head -1 "$out" | grep -q "^# tdvdc check-config: $f: a valid" || fail "$f: first line: $(head -1 "$out")"
  if head -1 "$out" | grep -q ': a valid robustness family'; then
    # A family: its keys and every member as drawn; its resolution checked again below.
    for key in '^seed: ' '^bases:$' '^  - period_s: ' '^    scenario: /' '^nominal_error:$' '^paths: ' '^# m00_'; do
      grep -q -- "$key" "$out" || fail "$f: no line matching '$key' in the output"
    done
    members=$(grep -c '^# m[0-9]' "$out")
    [ "$members" -eq "$(sed -n 's/^members: //p' "$out")" ] || fail "$f: $members members printed"
  else
  # every section, defaults included, even where the file leaves them out
  for key in '^period_s: ' '^fault_monitor:$' '^  probe_max_boost: ' '^reactions:$' '^feasibility:$' '^plant:$' \
             '^  brake_torque_fraction: ' '^  payload:$' '^  - name: ' '^gravity_m_s2: '; do
    grep -q -- "$key" "$out" || fail "$f: no line matching '$key' in the output"
  done
  case "$f" in
    */runs/*)
      for key in '^bus:$' '^  node_conflict_window_syncs: ' '^executive:$' '^rt:$' '^telemetry:$' '^#* *flight_recorder_dir: '; do
        grep -q -- "$key" "$out" || fail "$f: no line matching '$key' in the output"
      done ;;
  esac
  fi
  # Round trip: the first document (this file's own keys, paths absolute) checked again.
  sed -n '2,/^---/p' "$out" | sed '$d' >"$work/$name.again.yaml"
  "$tdvdc" check-config "$work/$name.again.yaml" >"$work/$name.again.out" 2>"$work/$name.again.err"
  rc=$?
  if [ "$rc" -ne 0 ]; then
    fail "$f: its resolution does not load again (exit $rc): $(cat "$work/$name.again.err")"
  elif ! diff <(tail -n +2 "$out") <(tail -n +2 "$work/$name.again.out") >"$work/$name.diff"; then
    fail "$f: its resolution resolves differently: $(head -20 "$work/$name.diff")"
  fi
  checked=$((checked + 1))
done

# Nothing started: no socket, no thread or process, no file opened for writing (strace -f over
# the check of each shipped run file, the ones with a bus section included).
command -v strace >/dev/null 2>&1 || fail "strace not found (Debian package strace, toolchain/bootstrap.sh installs it)"
if command -v strace >/dev/null 2>&1; then
  for f in "$docs"/runs/*.yaml; do
    name=$(basename "$f" .yaml)
    strace -f -qq -e signal=none -o "$work/$name.strace" -e trace=socket,clone,clone3,fork,vfork,execve,openat,open,creat \
      "$tdvdc" check-config "$f" >/dev/null 2>&1 || fail "$f: exit $? under strace"
    calls=$(grep -E 'socket\(|clone3?\(|fork\(|execve\(|creat\(|O_WRONLY|O_RDWR|O_CREAT' "$work/$name.strace" | grep -v "execve(\"$tdvdc\"")
    [ -z "$calls" ] || fail "$f: check-config made calls it must not: $calls"
  done
fi

# check-config writes nothing: the working directory is still empty.
if [ -n "$(ls -A "$work/cwd")" ]; then fail "check-config wrote into its working directory: $(ls -A "$work/cwd")"; fi
echo "checked $checked files, $failures failures"
[ "$failures" -eq 0 ]
