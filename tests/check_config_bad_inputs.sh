#!/usr/bin/env bash
# Bad variants of shipped files are refused with exit 2 by `tdvdc check-config` (and by the other
# commands the loaders serve), with the key named on stderr, nothing on stdout and nothing written.
# Each variant is a copy of a shipped file with one edit, next to copies of docs/models,
# docs/scenarios, docs/devices and docs/runs so that the files' relative paths resolve.
# Device files are refused the same way by `tdvdcd --check`.
#   usage: check_config_bad_inputs.sh TDVDC DOCS_DIR WORK_DIR TDVDCD
set -u
tdvdc=$1
docs=$(cd "$2" && pwd)
work=$3
tdvdcd=$4
rm -rf "$work"
mkdir -p "$work/docs" "$work/cwd"
cp -r "$docs/models" "$docs/scenarios" "$docs/runs" "$docs/devices" "$work/docs/"
d=$work/docs
cd "$work/cwd" || exit 1

failures=0
cases=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}
snapshot() { (cd "$work" && find . -path ./out -prune -o -print | LC_ALL=C sort); }

# expect_refusal NAME NEEDLE... -- COMMAND...: exit 2, stderr holds every needle, stdout empty,
# no file created or removed anywhere under the work directory.
expect_refusal() {
  local name=$1
  shift
  local needles=()
  while [ "$1" != "--" ]; do needles+=("$1"); shift; done
  shift
  cases=$((cases + 1))
  local before after rc
  before=$(snapshot)
  "$@" >"$work/out/$name.stdout" 2>"$work/out/$name.stderr"
  rc=$?
  after=$(snapshot)
  local err failed_before=$failures
  err=$(cat "$work/out/$name.stderr")
  [ "$rc" -eq 2 ] || fail "$name: exit $rc (want 2); stderr: $err"
  for n in "${needles[@]}"; do
    grep -qF -- "$n" "$work/out/$name.stderr" || fail "$name: stderr does not name '$n': $err"
  done
  [ -s "$work/out/$name.stdout" ] && fail "$name: stdout not empty: $(head -3 "$work/out/$name.stdout")"
  [ "$before" = "$after" ] || fail "$name: files changed: $(diff <(echo "$before") <(echo "$after"))"
  [ "$failures" -eq "$failed_before" ] && echo "ok: $name: $(head -c 300 "$work/out/$name.stderr")"
  return 0
}
mkdir -p "$work/out"

# variant SRC DEST SED-SCRIPT: DEST is SRC with the edit, which must change something.
variant() {
  sed -e "$3" "$1" >"$2"
  if cmp -s "$1" "$2"; then fail "variant $2: the edit '$3' changed nothing"; fi
}
scen=$d/scenarios/paper_ur10_j5.yaml
run=$d/runs/paper_ur10_j5_vcan.yaml
dev=$d/devices/paper_ur10_j5_vcan.yaml
cc() { expect_refusal "$@"; }

# ---- scenario -------------------------------------------------------------------------------------
variant "$scen" "$d/scenarios/typo.yaml" 's/^lambda_per_s:/lamda_per_s:/'
cc typo_key "typo.yaml:" "unknown key 'lamda_per_s'" "did you mean 'lambda_per_s'?" -- "$tdvdc" check-config "$d/scenarios/typo.yaml"
variant "$scen" "$d/scenarios/type.yaml" 's/^duration_s: 8.0/duration_s: [8.0]/'
cc wrong_type "type.yaml:9:" "duration_s" "a sequence" "allowed: a finite number in (0, 3600]" -- "$tdvdc" check-config "$d/scenarios/type.yaml"
variant "$scen" "$d/scenarios/nan.yaml" 's/^lambda_per_s: 20.0/lambda_per_s: .nan/'
cc nan "nan.yaml:" "lambda_per_s" "'.nan'" "NaN" "allowed: a finite number > 0" -- "$tdvdc" check-config "$d/scenarios/nan.yaml"
variant "$scen" "$d/scenarios/inf.yaml" 's/^velocity_filter_hz: 0.0/velocity_filter_hz: .inf/'
cc inf "inf.yaml:" "velocity_filter_hz" "'.inf'" "infinity" -- "$tdvdc" check-config "$d/scenarios/inf.yaml"
variant "$scen" "$d/scenarios/period0.yaml" 's/^period_s: 1.0e-4/period_s: 0/'
cc period_zero "period0.yaml:8:" "period_s" "'0'" "allowed: a finite number in [1e-05, 0.01]" -- "$tdvdc" check-config "$d/scenarios/period0.yaml"
variant "$scen" "$d/scenarios/period_neg.yaml" 's/^period_s: 1.0e-4/period_s: -1.0e-4/'
cc period_negative "period_neg.yaml:8:" "period_s" "'-1.0e-4'" -- "$tdvdc" check-config "$d/scenarios/period_neg.yaml"
variant "$scen" "$d/scenarios/gamma0.yaml" 's/gamma: 1.5/gamma: 0/'
cc gamma_zero "gamma0.yaml:" "controllers.td_vdc.gamma" "'0'" "allowed: a finite number in (0, 2)" -- "$tdvdc" check-config "$d/scenarios/gamma0.yaml"
variant "$scen" "$d/scenarios/gamma25.yaml" 's/gamma: 1.5/gamma: 2.5/'
cc gamma_2_5 "gamma25.yaml:" "controllers.td_vdc.gamma" "'2.5'" "(0, 2)" -- "$tdvdc" check-config "$d/scenarios/gamma25.yaml"
variant "$scen" "$d/scenarios/nomodel.yaml" 's|nominal: ../models/ur10_paper_table1.yaml|nominal: ../models/nosuch.yaml|'
cc missing_model "nomodel.yaml:" "models.nominal" "nosuch.yaml" "No such file" -- "$tdvdc" check-config "$d/scenarios/nomodel.yaml"
variant "$d/models/ur10_paper_table1.yaml" "$d/models/not_pd.yaml" '60s/\[\[0.031474, 0.0, 0.0\]/[[-0.031474, 0.0, 0.0]/'
variant "$scen" "$d/scenarios/not_pd.yaml" 's|nominal: ../models/ur10_paper_table1.yaml|nominal: ../models/not_pd.yaml|'
cc inertia_not_pd "not_pd.yaml:60:" "joints[0].link.inertia_kgm2" "not positive definite" "allowed: a symmetric, positive-definite" -- \
   "$tdvdc" check-config "$d/scenarios/not_pd.yaml"
variant "$scen" "$d/scenarios/reach.yaml" 's/{p_m: \[-0.898, -0.164, 0.292\]/{p_m: [-1.998, -0.164, 0.292]/'
cc out_of_reach "reach.yaml:27:" "trajectory.waypoints[1].p_m" "'[-1.998, -0.164, 0.292]'" "allowed: points the IK of models.nominal solves" -- \
   "$tdvdc" check-config "$d/scenarios/reach.yaml"
variant "$scen" "$d/scenarios/nosuch_ctrl.yaml" 's/^  pd_g: {/  pd_gg: {/'
cc no_such_controller "nosuch_ctrl.yaml:" "controllers.pd_gg" "unknown key 'pd_gg'" "did you mean 'pd_g'?" "td_vdc, smc_pflc, ctc, pd_g" -- \
   "$tdvdc" check-config "$d/scenarios/nosuch_ctrl.yaml"
cc scenario_controllers_nosuch "--controllers" "'nosuch'" "listed: td_vdc, smc_pflc, ctc, pd_g" -- \
   "$tdvdc" scenario "$scen" --controllers td_vdc,nosuch --out "$work/scenario_out"

# ---- neither --------------------------------------------------------------------------------------
printf 'name: a model?\ngravity_m_s2: [0, 0, -9.81]\n' >"$d/neither.yaml"
cc neither "neither.yaml:" "neither a run file, a scenario nor a robustness family" "'scenario'" "'period_s', 'models', 'trajectory'" -- "$tdvdc" check-config "$d/neither.yaml"
printf -- '- 1\n- 2\n' >"$d/list.yaml"
cc not_a_map "list.yaml:" "neither a run file, a scenario nor a robustness family" -- "$tdvdc" check-config "$d/list.yaml"
cc no_file "nosuch.yaml: cannot open file" -- "$tdvdc" check-config "$d/nosuch.yaml"

# ---- device and run files ------------------------------------------------------------------------
variant "$dev" "$d/devices/typo.yaml" 's/^  reply_timeout_s:/  reply_timeout:/'
cc device_typo_key "typo.yaml:" "bus.reply_timeout" "did you mean 'reply_timeout_s'?" -- "$tdvdc" check-config "$d/devices/typo.yaml"
variant "$dev" "$d/devices/ctrl.yaml" 's/^controller: td_vdc/controller: nosuch/'
cc device_controller "ctrl.yaml:" "controller" "'nosuch'" "one of td_vdc, smc_pflc, ctc, pd_g" -- "$tdvdc" check-config "$d/devices/ctrl.yaml"
variant "$dev" "$d/devices/nan.yaml" 's/reply_timeout_s: 0.2/reply_timeout_s: .NaN/'
cc device_nan "nan.yaml:" "bus.reply_timeout_s" "NaN" -- "$tdvdc" check-config "$d/devices/nan.yaml"
variant "$dev" "$d/devices/period0.yaml" 's/^  period_s: 1.0e-4/  period_s: 0/'
cc device_period_zero "period0.yaml:" "executive.period_s" "'0'" "out of range" -- "$tdvdc" check-config "$d/devices/period0.yaml"
variant "$dev" "$d/devices/hb_neg.yaml" 's/master_period_s: 0.1/master_period_s: -0.1/'
cc device_heartbeat_negative "hb_neg.yaml:" "bus.heartbeat.master_period_s" "'-0.1'" -- "$tdvdc" check-config "$d/devices/hb_neg.yaml"
variant "$run" "$d/runs/scen_bad.yaml" 's|^scenario: ../scenarios/paper_ur10_j5.yaml|scenario: ../scenarios/gamma0.yaml|'
cc run_bad_scenario "scen_bad.yaml:" "the scenario file does not load" "gamma0.yaml:" "controllers.td_vdc.gamma" -- \
   "$tdvdc" check-config "$d/runs/scen_bad.yaml"
variant "$run" "$d/runs/dev_bad.yaml" 's|^device: ../devices/paper_ur10_j5_vcan.yaml|device: ../devices/typo.yaml|'
cc run_bad_device "dev_bad.yaml:" "the device file does not load" "typo.yaml:" "bus.reply_timeout" -- \
   "$tdvdc" check-config "$d/runs/dev_bad.yaml"
variant "$run" "$d/runs/dev_and_bus.yaml" 's|^duration_s: 8.0|duration_s: 8.0\ncontroller: td_vdc|'
cc run_device_and_inline "dev_and_bus.yaml:" "controller" "the device file holds it" -- "$tdvdc" check-config "$d/runs/dev_and_bus.yaml"
variant "$run" "$d/runs/dev_period.yaml" 's|^scenario: ../scenarios/paper_ur10_j5.yaml|scenario: ../scenarios/paper_ur10_j5_1khz.yaml|'
cc run_device_period "dev_period.yaml:" "scenario" "differs from the device's" "the device's period" -- "$tdvdc" check-config "$d/runs/dev_period.yaml"
# what only a host's files have
variant "$dev" "$d/devices/plant.yaml" 's|^  nominal: ../models/ur10_paper_table1.yaml|  nominal: ../models/ur10_paper_table1.yaml\n  plant: ../models/ur10_cb3.yaml|'
cc device_plant_model "plant.yaml:" "unknown key 'plant'" "nominal" -- "$tdvdcd" --check "$d/devices/plant.yaml"
variant "$dev" "$d/devices/known.yaml" 's|^fault_handling: monitor|fault_handling: known_instant|'
cc device_known_instant "known.yaml:" "fault_handling" "'known_instant'" "monitor" -- "$tdvdcd" --check "$d/devices/known.yaml"
variant "$dev" "$d/devices/sim.yaml" 's|^  backend: socketcan|  backend: sim|'
cc device_sim_backend "sim.yaml" "bus.backend" "'sim'" "socketcan" -- "$tdvdcd" "$d/devices/sim.yaml" --cycles 1
cc device_usage "a device file is required" -- "$tdvdcd"
cc device_both "not both" -- "$tdvdcd" "$dev" --check "$dev"
# the bus section (the device file's), also as tdvdcd --check sees it
cc tdvdcd_typo_key "typo.yaml:" "bus.reply_timeout" "did you mean 'reply_timeout_s'?" -- "$tdvdcd" --check "$d/devices/typo.yaml"
variant "$dev" "$d/devices/dup_node.yaml" 's/{joint: 2, interface: vcan0, node_id: 2}/{joint: 2, interface: vcan0, node_id: 1}/'
cc bus_duplicate_node_id "dup_node.yaml:" "bus.drives[1].node_id" "already joint 1's on vcan0" -- "$tdvdc" check-config "$d/devices/dup_node.yaml"
variant "$dev" "$d/devices/twice.yaml" 's/{joint: 6, interface: vcan0, node_id: 6,/{joint: 5, interface: vcan0, node_id: 6,/'
cc bus_joint_twice "twice.yaml:" "bus.drives[5].joint" "already mapped" "each joint 1..6 exactly once" -- "$tdvdc" check-config "$d/devices/twice.yaml"
variant "$dev" "$d/devices/undeclared.yaml" 's/{joint: 3, interface: vcan0,/{joint: 3, interface: vcan1,/'
cc bus_undeclared_interface "undeclared.yaml:" "bus.drives[2].interface" "'vcan1'" "one of vcan0" -- "$tdvdc" check-config "$d/devices/undeclared.yaml"
variant "$dev" "$d/devices/bitrate.yaml" 's/{name: vcan0, bitrate: 0, fd: false}/{name: vcan0, bitrate: 300000, fd: false}/'
cc bus_bitrate "bitrate.yaml:" "bus.interfaces[0].bitrate" "'300000'" "no CAN controller has" "1000000" -- "$tdvdc" check-config "$d/devices/bitrate.yaml"
# six drives on one classic 1 Mbit/s interface at 10 kHz: ~210 % of the wire
variant "$dev" "$d/devices/budget.yaml" 's/{name: vcan0, bitrate: 0, fd: false}/{name: vcan0, bitrate: 1000000, fd: false}/'
cc bus_over_budget "budget.yaml:" "bus.interfaces[0]" "> 100 %" "a higher bit rate" -- "$tdvdc" check-config "$d/devices/budget.yaml"
# bus.sync_overflow (CiA 301 0x1019): 0 or 2..240; 1 and 241..255 are reserved, the rest is no value
variant "$dev" "$d/devices/sync1.yaml" 's/^  layout: classic$/  layout: classic\n  sync_overflow: 1/'
cc bus_sync_overflow_1 "sync1.yaml:" "bus.sync_overflow" "'1'" "reserved" "0 (SYNC without the counter) or an integer in [2, 240]" -- "$tdvdc" check-config "$d/devices/sync1.yaml"
variant "$dev" "$d/devices/sync241.yaml" 's/^  layout: classic$/  layout: classic\n  sync_overflow: 241/'
cc bus_sync_overflow_241 "sync241.yaml:" "bus.sync_overflow" "'241'" "[2, 240]" -- "$tdvdc" check-config "$d/devices/sync241.yaml"
variant "$dev" "$d/devices/sync_neg.yaml" 's/^  layout: classic$/  layout: classic\n  sync_overflow: -2/'
cc bus_sync_overflow_negative "sync_neg.yaml:" "bus.sync_overflow" "'-2'" -- "$tdvdc" check-config "$d/devices/sync_neg.yaml"
variant "$dev" "$d/devices/sync_frac.yaml" 's/^  layout: classic$/  layout: classic\n  sync_overflow: 2.5/'
cc bus_sync_overflow_fraction "sync_frac.yaml:" "bus.sync_overflow" "'2.5'" -- "$tdvdc" check-config "$d/devices/sync_frac.yaml"
# bus.layout fd_aggregate needs fd: true on the interfaces with drives
variant "$dev" "$d/devices/fd_classic.yaml" 's/^  layout: classic$/  layout: fd_aggregate/'
cc bus_fd_aggregate_on_classic "fd_classic.yaml:" "bus.layout" "vcan0 has fd: false" "fd: true on every interface" -- "$tdvdc" check-config "$d/devices/fd_classic.yaml"

# ---- log2csv ----------------------------------------------------------------------------------
# A real tdlog (20 simulated cycles of the healthy run), then a truncated and a garbage one.
mkdir -p "$work/log"
(cd "$work/log" && "$tdvdc" run --config "$d/runs/healthy_rt.yaml" --simulated-cycles 20 --csv '' --tdlog good.tdlog >/dev/null 2>&1) ||
  fail "could not write a tdlog to damage"
good=$work/log/good.tdlog
if [ -s "$good" ]; then
  "$tdvdc" log2csv "$good" "$work/log/good.csv" || fail "log2csv of the good tdlog failed"
  size=$(stat -c %s "$good")
  head -c $((size - 7)) "$good" >"$work/log/truncated.tdlog"
  cc log2csv_truncated "truncated.tdlog: truncated" -- "$tdvdc" log2csv "$work/log/truncated.tdlog" "$work/log/truncated.csv"
  head -c 40 "$good" >"$work/log/header_only.tdlog"
  cc log2csv_header_only "header_only.tdlog" -- "$tdvdc" log2csv "$work/log/header_only.tdlog" "$work/log/header_only.csv"
fi
head -c 5000 /dev/urandom >"$work/log/garbage.tdlog"
cc log2csv_garbage "garbage.tdlog: not a tdlog file" -- "$tdvdc" log2csv "$work/log/garbage.tdlog" "$work/log/garbage.csv"
: >"$work/log/empty.tdlog"
cc log2csv_empty "empty.tdlog: truncated" -- "$tdvdc" log2csv "$work/log/empty.tdlog" "$work/log/empty.csv"

[ -n "$(ls -A "$work/cwd")" ] && fail "something was written into the working directory: $(ls -A "$work/cwd")"
echo "$cases cases, $failures failures"
[ "$failures" -eq 0 ]
