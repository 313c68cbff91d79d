#!/usr/bin/env bash
# Installs every Debian package tdvdc needs to build, test and run that is not installed yet.
# Idempotent: prints what it installs, and nothing when everything is there. Debian 12 (bookworm).
set -euo pipefail

packages=(
  build-essential cmake pkg-config  # toolchain (g++ 12, CMake 3.25)
  libeigen3-dev                     # firmware: Eigen 3.4
  libmujoco-dev                     # sim_hal: MuJoCo 2.2.2 plant
  libyaml-cpp-dev                   # model / scenario files (docs/model_format.md says why)
  nlohmann-json3-dev                # the JSON outputs: escaped strings, round-trip numbers (docs/results_format.md)
  libcli11-dev                      # the programs' command lines: CLI11 2.1, header-only (docs/cli.md)
  libgtest-dev libgmock-dev         # tests
  liborocos-kdl-dev                 # tdvdc-bench: Orocos KDL, the inverse-dynamics peer
  rt-tests                          # tdvdc-bench: cyclictest, the wake-up latency reference
  gnuplot-nox                       # the main job's figures (pngcairo)
  user-mode-linux kmod can-utils iproute2  # HIL on vcan under UML when the kernel has no CAN (docs/hil.md)
  systemd strace                    # tests/deploy: systemd-analyze verify of the units; strace in hil_service_sandbox
  # The aarch64 cross build and its tests under qemu (label cross; docs/deployment.md
  # "Cross-compiling for aarch64"): the cross compiler, qemu-user, and Debian's arm64 GoogleTest,
  # yaml-cpp runtime and C/C++ runtime (multiarch: the arm64 architecture is added below).
  g++-aarch64-linux-gnu qemu-user
  libgtest-dev:arm64 libgmock-dev:arm64 libyaml-cpp0.7:arm64 libc6:arm64 libstdc++6:arm64
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "bootstrap: installing ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1; then
  as_root=(sudo)
else
  echo "bootstrap: need root (or sudo) to install: ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "bootstrap: adding the arm64 architecture (multiarch) for the aarch64 cross build"
  "${as_root[@]}" dpkg --add-architecture arm64
fi
"${as_root[@]}" apt-get update -qq
# --no-remove: a multiarch library must have the host's version of its package (libc6:arm64 that of
# libc6); apt may upgrade the host's to match, but it must never remove anything to do so.
"${as_root[@]}" apt-get install -y -qq --no-install-recommends --no-remove "${missing[@]}" >/dev/null
echo "bootstrap: installed ${missing[*]}"
