# Version check for `find_package(r4 X.Y CONFIG)`, for an install and for a
# source checkout alike (scripts/package-tests.sh checks that the version
# below is Cargo.toml's).
# Semantic versioning: before 1.0 a release is compatible with a request of the
# same major and minor version and a patch not above its own; from 1.0 on,
# with any request of the same major version not above it.
set(PACKAGE_VERSION "0.1.0")
if(PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
else()
  string(REGEX MATCH "^([0-9]+)\\.([0-9]+)" _r4_mm "${PACKAGE_VERSION}")
  set(_r4_major "${CMAKE_MATCH_1}")
  set(_r4_minor "${CMAKE_MATCH_2}")
  if(NOT PACKAGE_FIND_VERSION_MAJOR STREQUAL _r4_major)
    set(PACKAGE_VERSION_COMPATIBLE FALSE)
  elseif(_r4_major STREQUAL "0" AND NOT PACKAGE_FIND_VERSION_MINOR STREQUAL _r4_minor)
    set(PACKAGE_VERSION_COMPATIBLE FALSE)
  else()
    set(PACKAGE_VERSION_COMPATIBLE TRUE)
    if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
      set(PACKAGE_VERSION_EXACT TRUE)
    endif()
  endif()
endif()
# A 64-bit library for a 64-bit project only.
if(NOT CMAKE_SIZEOF_VOID_P STREQUAL "" AND NOT CMAKE_SIZEOF_VOID_P STREQUAL "8")
  set(PACKAGE_VERSION "${PACKAGE_VERSION} (64bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
