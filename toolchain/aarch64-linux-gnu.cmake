# CMake toolchain file: aarch64 (arm64) Linux with Debian 12's cross compiler, g++-aarch64-linux-gnu
# (GCC 12, the same as the host's g++), and Debian's multiarch arm64 libraries. Used by the
# `cross-aarch64` preset; toolchain/bootstrap.sh installs everything it names. See
# docs/deployment.md "Cross-compiling for aarch64".
#
# Where the target's pieces come from (no sysroot to build or download):
#   C/C++ runtime   libc6-dev-arm64-cross, libstdc++-12-dev-arm64-cross in /usr/aarch64-linux-gnu
#                   (the cross compiler's own tree; it also has the Linux SocketCAN headers)
#   Eigen 3.4       libeigen3-dev: header-only, Architecture all, so the host's copy is the target's
#   GoogleTest      libgtest-dev:arm64, libgmock-dev:arm64 (multiarch; /usr/lib/aarch64-linux-gnu)
#   yaml-cpp 0.7    libyaml-cpp0.7:arm64 (multiarch) with the host's headers; see the top-level
#                   CMakeLists.txt for why not libyaml-cpp-dev:arm64
# Debian's cross GCC searches /usr/include after its own tree and links from
# /usr/lib/aarch64-linux-gnu, which is how the multiarch packages are found without a sysroot.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

find_program(TDVDC_AARCH64_CXX aarch64-linux-gnu-g++)
if(NOT TDVDC_AARCH64_CXX)
  message(FATAL_ERROR "aarch64-linux-gnu-g++ not found: install the Debian package g++-aarch64-linux-gnu "
                      "(toolchain/bootstrap.sh does).")
endif()
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)

# Find packages and libraries for the target only: the multiarch directory (lib/aarch64-linux-gnu,
# from CMAKE_LIBRARY_ARCHITECTURE) and the architecture-independent ones (share/), never the host's
# lib/x86_64-linux-gnu. Programs (qemu, the compiler) are the host's.
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu /)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# Tests (and gtest_discover_tests at build time) run the target's binaries under qemu-user. They run
# on Debian's arm64 runtime (libc6:arm64, libstdc++6:arm64: multiarch, /lib/aarch64-linux-gnu), the
# one an arm64 Debian box has; its dynamic loader is /lib/ld-linux-aarch64.so.1, the path the
# binaries name. Not with qemu's -L /usr/aarch64-linux-gnu (QEMU_LD_PREFIX): that takes the loader
# from the cross compiler's tree (glibc 2.36-8cross1) while the loader still finds the libraries in
# /lib/aarch64-linux-gnu (2.36-9+deb12uN), and a loader and libc of two builds hang in the first
# pthread_create.
find_program(TDVDC_QEMU_AARCH64 qemu-aarch64)
if(NOT TDVDC_QEMU_AARCH64)
  message(FATAL_ERROR "qemu-aarch64 not found: the aarch64 build runs its tests under qemu-user. "
                      "Install the Debian package qemu-user (toolchain/bootstrap.sh does).")
endif()
if(NOT EXISTS /lib/ld-linux-aarch64.so.1)
  message(FATAL_ERROR "/lib/ld-linux-aarch64.so.1 not found: the aarch64 tests run on Debian's arm64 "
                      "runtime. Add the architecture and install it: dpkg --add-architecture arm64 && "
                      "apt-get update && apt-get install libc6:arm64 libstdc++6:arm64 (toolchain/bootstrap.sh does).")
endif()
set(CMAKE_CROSSCOMPILING_EMULATOR ${TDVDC_QEMU_AARCH64})
