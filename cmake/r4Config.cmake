# CMake package config for r4: `find_package(r4 CONFIG REQUIRED)` then link `r4::r4`
# (static library) or `r4::r4_shared`.
#
# Works from an install made by scripts/install.sh (PREFIX/lib/cmake/r4/) and
# straight from a source checkout after `cargo build --release -p r4-ffi`
# (point r4_DIR at <checkout>/cmake).
get_filename_component(_r4_here "${CMAKE_CURRENT_LIST_DIR}" ABSOLUTE)
if(EXISTS "${_r4_here}/../../../include/r4.h")          # PREFIX/lib/cmake/r4
  get_filename_component(_r4_prefix "${_r4_here}/../../.." ABSOLUTE)
  set(_r4_include "${_r4_prefix}/include")
  set(_r4_libdir "${_r4_prefix}/lib")
else()                                                   # <checkout>/cmake
  get_filename_component(_r4_prefix "${_r4_here}/.." ABSOLUTE)
  set(_r4_include "${_r4_prefix}/include")
  set(_r4_libdir "${_r4_prefix}/target/release")
endif()

if(NOT EXISTS "${_r4_libdir}/libr4.a")
  set(r4_FOUND FALSE)
  set(r4_NOT_FOUND_MESSAGE "libr4.a not found in ${_r4_libdir}: run `cargo build --release -p r4-ffi`")
  return()
endif()

find_package(Threads REQUIRED)
if(NOT TARGET r4::r4)
  add_library(r4::r4 STATIC IMPORTED)
  set_target_properties(r4::r4 PROPERTIES
    IMPORTED_LOCATION "${_r4_libdir}/libr4.a"
    INTERFACE_INCLUDE_DIRECTORIES "${_r4_include}"
    INTERFACE_LINK_LIBRARIES "Threads::Threads;m;dl;rt;util")
endif()
if(NOT TARGET r4::r4_shared AND EXISTS "${_r4_libdir}/libr4.so")
  # The file the symlinks lead to, and the ABI name programs record.
  get_filename_component(_r4_so "${_r4_libdir}/libr4.so" REALPATH)
  add_library(r4::r4_shared SHARED IMPORTED)
  set_target_properties(r4::r4_shared PROPERTIES
    IMPORTED_LOCATION "${_r4_so}"
    IMPORTED_SONAME "libr4.so.0"
    INTERFACE_INCLUDE_DIRECTORIES "${_r4_include}")
endif()
set(r4_FOUND TRUE)
