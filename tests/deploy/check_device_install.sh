#!/usr/bin/env bash
# The box's install (docs/deployment.md, "The box and the program"): `cmake --install BUILD
# --component device` into a staging directory installs exactly the device program, the example
# device file with the one model file it names, the systemd units and the box's documents;
# `ldd tdvdcd` names no MuJoCo (nor any library of the host's studies); the installed tdvdcd runs
# and accepts the installed device file as it lies (its model path relative to it).
# usage: check_device_install.sh BUILD_DIR WORK_DIR
set -uo pipefail
me=check_device_install
[ $# -eq 2 ] || { echo "usage: $me BUILD_DIR WORK_DIR" >&2; exit 2; }
build=$1 work=$2
fail() { echo "$me: FAIL: $*" >&2; exit 1; }
rm -rf "$work" && mkdir -p "$work" || fail "cannot create $work"
work=$(realpath "$work")
DESTDIR=$work/stage cmake --install "$build" --component device --prefix /usr/local >"$work/install.log" 2>&1 ||
  { cat "$work/install.log"; fail "cmake --install --component device failed"; }
got=$(cd "$work/stage" && find . -type f | LC_ALL=C sort)
want=$(LC_ALL=C sort <<'LIST'
./usr/local/bin/tdvdcd
./usr/local/share/doc/tdvdc/deployment.md
./usr/local/share/doc/tdvdc/device_format.md
./usr/local/share/doc/tdvdc/faults.md
./usr/local/share/tdvdc/devices/ur10_can_1khz.yaml
./usr/local/share/tdvdc/models/ur10_paper_table1.yaml
./usr/local/share/tdvdc/systemd/tdvdc-can@.service
./usr/local/share/tdvdc/systemd/tdvdc.service
LIST
)
[ "$got" = "$want" ] || fail "the device component installs other files than the box needs:
$(diff <(echo "$want") <(echo "$got"))"
echo "ok: $(echo "$got" | wc -l) files, $(du -sh "$work/stage" | cut -f1)"
bin=$work/stage/usr/local/bin/tdvdcd
libs=$(ldd "$bin") || fail "ldd $bin failed"
printf '%s\n' "$libs"
if printf '%s\n' "$libs" | grep -Eiq 'mujoco|glfw|gnuplot|orocos|kdl'; then fail "tdvdcd links a host library (above)"; fi
echo "ok: ldd names no MuJoCo, KDL or plotting library"
"$bin" --version || fail "the installed tdvdcd does not run"
"$bin" --check "$work/stage/usr/local/share/tdvdc/devices/ur10_can_1khz.yaml" >"$work/check.log" 2>&1 ||
  { cat "$work/check.log"; fail "the installed tdvdcd refuses the installed device file"; }
echo "ok: tdvdcd --check accepts the installed device file"
echo "$me: PASS"
