# Finds Debian's libmujoco-dev (MuJoCo 2.2.2) and defines the imported target MuJoCo::MuJoCo.
#
# Why not MuJoCo's own CMake package: Debian's mujocoConfig.cmake find_dependency()s OpenGL and
# names /usr/include/libqhull_r in its interface, so using it would pull GL and qhull development
# packages onto a headless controller for a physics library we use without rendering.
find_path(MuJoCo_INCLUDE_DIR mujoco/mujoco.h)
find_library(MuJoCo_LIBRARY NAMES mujoco)
if(MuJoCo_INCLUDE_DIR)
  file(STRINGS "${MuJoCo_INCLUDE_DIR}/mujoco/mujoco.h" _mj_version_line REGEX "#define mjVERSION_HEADER")
  string(REGEX MATCH "[0-9]+" _mj_version "${_mj_version_line}")
  # 222 -> 2.2.2
  string(REGEX REPLACE "^([0-9])([0-9])([0-9])$" "\\1.\\2.\\3" MuJoCo_VERSION "${_mj_version}")
endif()
include(FindPackageHandleStandardArgs)
find_package_handle_standard_args(MuJoCo REQUIRED_VARS MuJoCo_LIBRARY MuJoCo_INCLUDE_DIR
                                  VERSION_VAR MuJoCo_VERSION)
if(MuJoCo_FOUND AND NOT TARGET MuJoCo::MuJoCo)
  add_library(MuJoCo::MuJoCo UNKNOWN IMPORTED)
  set_target_properties(MuJoCo::MuJoCo PROPERTIES
    IMPORTED_LOCATION "${MuJoCo_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${MuJoCo_INCLUDE_DIR}")
endif()
