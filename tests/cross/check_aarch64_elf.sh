#!/usr/bin/env bash
# Usage: check_aarch64_elf.sh FILE...
# Exits 0 only if every FILE is a 64-bit little-endian ELF file for AArch64 (e_machine 183,
# EM_AARCH64), so that a host (x86-64) build can never pass as the cross build. Reads the ELF
# header with od (coreutils), so it needs no `file`.
set -u
[ $# -gt 0 ] || { echo "check_aarch64_elf: no file given" >&2; exit 2; }
rc=0
for f in "$@"; do
  if [ ! -f "$f" ]; then
    echo "check_aarch64_elf: $f: no such file" >&2; rc=1; continue
  fi
  # e_ident[0..5]: 7f 'E' 'L' 'F', class (2: 64-bit), data (1: little-endian); e_machine at byte 18.
  ident=$(od -An -tx1 -N6 "$f" | tr -d ' \n')
  machine=$(od -An -tu2 -j18 -N2 --endian=little "$f" | tr -d ' \n')
  if [ "$ident" = "7f454c460201" ] && [ "$machine" = "183" ]; then
    echo "$f: ELF64 LSB, AArch64 (e_machine $machine)"
  else
    echo "check_aarch64_elf: $f is not an AArch64 ELF64 file (e_ident $ident, e_machine ${machine:-?}; x86-64 is 62)" >&2
    rc=1
  fi
done
exit $rc
