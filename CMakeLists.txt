# Builds and installs the r4 C/C++ library with CMake, for a colcon (ROS 2)
# workspace beside package.xml, or alone:
#
#   cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#
# cargo does the building (the libraries are Rust); the install is
# scripts/install.sh --prebuilt, so both ways give the same tree. Options:
#   R4_CARGO_TARGET_DIR   where cargo builds (default: inside the build folder)
#   R4_BUILD_CLI          also build and install the `r4` command (default OFF)
cmake_minimum_required(VERSION 3.16)
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/Cargo.toml" _r4_version_line REGEX "^version = \"[0-9.]+\"" LIMIT_COUNT 1)
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" R4_VERSION "${_r4_version_line}")
project(r4 VERSION ${R4_VERSION} LANGUAGES C)

option(R4_BUILD_CLI "Also build and install the r4 command" OFF)
set(R4_CARGO_TARGET_DIR "${CMAKE_CURRENT_BINARY_DIR}/cargo" CACHE PATH "cargo's target folder")
find_program(CARGO cargo REQUIRED)
find_program(BASH bash REQUIRED)

set(_r4_packages -p r4-ffi)
if(R4_BUILD_CLI)
  list(APPEND _r4_packages -p r4-train --bin r4)
endif()
add_custom_target(r4_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env CARGO_TARGET_DIR=${R4_CARGO_TARGET_DIR}
          ${CARGO} build --release ${_r4_packages}
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  COMMENT "cargo build --release ${_r4_packages}"
  USES_TERMINAL VERBATIM)

install(CODE "execute_process(
  COMMAND \"${BASH}\" \"${CMAKE_CURRENT_SOURCE_DIR}/scripts/install.sh\"
          --prebuilt \"${R4_CARGO_TARGET_DIR}/release\" \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}\"
  RESULT_VARIABLE _r4_rc)
if(NOT _r4_rc EQUAL 0)
  message(FATAL_ERROR \"scripts/install.sh failed\")
endif()")

# Under colcon with ROS 2 sourced: register the package with ament.
find_package(ament_cmake QUIET)
if(ament_cmake_FOUND)
  ament_package()
endif()
