#!/usr/bin/env bash
# Usage: run_cross.sh SOURCE_DIR CROSS_BINARY_DIR
# The `cross` test (label cross): configures the aarch64 cross build of firmware, hal,
# tdvdc_config, the device program tdvdcd and their unit tests (the cross-aarch64 preset, toolchain/aarch64-linux-gnu.cmake)
# in CROSS_BINARY_DIR, builds it, checks that every test binary is AArch64, and runs the tests
# under qemu-aarch64 (the toolchain file's CMAKE_CROSSCOMPILING_EMULATOR). Fails, never skips,
# when a piece is missing. Parallel jobs: $CMAKE_BUILD_PARALLEL_LEVEL, else 2.
set -euo pipefail
src=$1
bin=$2
jobs=${CMAKE_BUILD_PARALLEL_LEVEL:-2}
here=$(cd "$(dirname "$0")" && pwd)

missing() { echo "cross: $1 (toolchain/bootstrap.sh installs it; docs/deployment.md \"Cross-compiling for aarch64\")" >&2; exit 1; }
command -v aarch64-linux-gnu-g++ >/dev/null || missing "aarch64-linux-gnu-g++ not found: install g++-aarch64-linux-gnu"
command -v qemu-aarch64 >/dev/null || missing "qemu-aarch64 not found: install qemu-user"
[ -e /lib/ld-linux-aarch64.so.1 ] || missing "/lib/ld-linux-aarch64.so.1 not found: dpkg --add-architecture arm64, then install libc6:arm64 libstdc++6:arm64"

t0=$(date +%s)
echo "cross: configure $bin"
cmake -S "$src" --preset cross-aarch64 -B "$bin"
echo "cross: build (-j$jobs)"
cmake --build "$bin" -j "$jobs"
t1=$(date +%s)

# Every test binary is AArch64 (a host build cannot pass as the cross build).
mapfile -t exes < <(find "$bin/bin" -maxdepth 1 -type f -name 'test_*' | sort)
[ ${#exes[@]} -gt 0 ] || { echo "cross: no test binary in $bin/bin" >&2; exit 1; }
"$here/check_aarch64_elf.sh" "${exes[@]}" "$bin/bin/tdvdcd"

echo "cross: run the tests under qemu-aarch64"
ctest --test-dir "$bin" -j "$jobs" --output-on-failure --no-tests=error
# ctest runs every test through the emulator: make sure it did.
if ctest --test-dir "$bin" -N -V | grep -E '^[0-9]+: Test command: ' | grep -vq 'qemu-aarch64 '; then
  echo "cross: a test of $bin does not run under qemu-aarch64" >&2; exit 1
fi
t2=$(date +%s)
echo "cross: ${#exes[@]} aarch64 test programs passed under qemu-aarch64; configure+build $((t1 - t0)) s, tests $((t2 - t1)) s"
