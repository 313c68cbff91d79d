# yaml-cpp 0.7 for a cross build (aarch64): defines the imported target `yaml-cpp`, the name
# Debian's own yaml-cpp package gives it, so that tdvdc_config links the same way on host and target.
#
# Why not find_package(yaml-cpp): Debian 12's libyaml-cpp-dev is not multiarch (no Multi-Arch field),
# so libyaml-cpp-dev:arm64 cannot be installed beside the host's libyaml-cpp-dev, and the host's
# CMake package names the x86-64 library. The arm64 shared library (libyaml-cpp0.7:arm64, Multi-Arch:
# same) installs beside it, and the headers are the same on every architecture (one source
# package, one version), so: the host's headers and the target's library.
find_path(TargetYamlCpp_INCLUDE_DIR yaml-cpp/yaml.h)
# The runtime package has only the versioned file (the unversioned libyaml-cpp.so is in -dev).
find_library(TargetYamlCpp_LIBRARY NAMES libyaml-cpp.so.0.7 yaml-cpp)
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(TargetYamlCpp
  REQUIRED_VARS TargetYamlCpp_LIBRARY TargetYamlCpp_INCLUDE_DIR
  FAIL_MESSAGE "yaml-cpp 0.7 for the target not found: install libyaml-cpp0.7:arm64 (multiarch, as toolchain/bootstrap.sh does) and the host's libyaml-cpp-dev")
if(TargetYamlCpp_FOUND AND NOT TARGET yaml-cpp)
  add_library(yaml-cpp SHARED IMPORTED)
  set_target_properties(yaml-cpp PROPERTIES
    IMPORTED_LOCATION "${TargetYamlCpp_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${TargetYamlCpp_INCLUDE_DIR}")
endif()
