cmake_minimum_required(VERSION 3.16)

# The project version below is the single source of truth: pyproject.toml reads
# it via scikit-build-core's regex metadata provider.
project(safetrack VERSION 0.1.0 LANGUAGES CXX)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(SAFETRACK_IS_TOP_LEVEL ON)
else()
  set(SAFETRACK_IS_TOP_LEVEL OFF)
endif()

# Off by default, so that a plain `cmake -S . -B build && cmake --install build` needs only Eigen
# (the tests need doctest; .ci/dev.sh turns them on).
option(SAFETRACK_BUILD_TESTS "Build the C++ unit/property tests (needs doctest)" OFF)
option(SAFETRACK_BUILD_PYTHON "Build the pybind11 extension module" OFF)
option(SAFETRACK_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks" OFF)
# The LCM bridge (src/): on by default in a wheel build, so that `pip install .` installs it.
if(DEFINED SKBUILD)
  set(_safetrack_bridge_default ON)
else()
  set(_safetrack_bridge_default OFF)
endif()
option(SAFETRACK_BUILD_BRIDGE
       "Build safetrack-bridge and the LCM types (needs the lcm Python wheel and toml++)"
       ${_safetrack_bridge_default})
option(SAFETRACK_WERROR "Treat compiler warnings as errors" OFF)

if(DEFINED SKBUILD)
  set(SAFETRACK_BUILD_PYTHON ON CACHE BOOL "Build the pybind11 extension module" FORCE)
endif()

# Default to an optimised build for single-config generators.
get_property(_safetrack_multi_config GLOBAL PROPERTY GENERATOR_IS_MULTI_CONFIG)
if(SAFETRACK_IS_TOP_LEVEL AND NOT _safetrack_multi_config AND NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  set_property(CACHE CMAKE_BUILD_TYPE PROPERTY STRINGS Debug Release RelWithDebInfo MinSizeRel)
endif()

include(GNUInstallDirs)

if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.3 NO_MODULE)
  if(NOT Eigen3_FOUND)
    message(FATAL_ERROR
      "safetrack needs Eigen >= 3.3 (headers and its CMake config). Debian/Ubuntu: "
      "apt-get install libeigen3-dev; Fedora: dnf install eigen3-devel; macOS: brew install eigen; "
      "conda: conda install -c conda-forge eigen. Or pass -DEigen3_DIR=<dir with "
      "Eigen3Config.cmake> (to pip: --config-settings=cmake.define.Eigen3_DIR=<dir>).")
  endif()
endif()

# Warning flags for targets built inside this project (never exported).
function(safetrack_warnings tgt)
  if(MSVC)
    target_compile_options(${tgt} PRIVATE /W4 /permissive-)
    if(SAFETRACK_WERROR)
      target_compile_options(${tgt} PRIVATE /WX)
    endif()
  else()
    target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
    if(SAFETRACK_WERROR)
      target_compile_options(${tgt} PRIVATE -Werror)
    endif()
  endif()
endfunction()

# Generated version header: <safetrack/version.hpp>
set(SAFETRACK_GENERATED_INCLUDE_DIR "${CMAKE_CURRENT_BINARY_DIR}/generated")
configure_file(cmake/version.hpp.in
               "${SAFETRACK_GENERATED_INCLUDE_DIR}/safetrack/version.hpp" @ONLY)

# Header-only library target.
add_library(safetrack INTERFACE)
add_library(safetrack::safetrack ALIAS safetrack)
target_compile_features(safetrack INTERFACE cxx_std_17)
target_include_directories(safetrack INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${SAFETRACK_GENERATED_INCLUDE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safetrack INTERFACE Eigen3::Eigen)

# toml++ (the scenario-file reader/writer, include/safetrack/io/): the extension and the bridge.
if(SAFETRACK_BUILD_BRIDGE OR SAFETRACK_BUILD_PYTHON)
  include(cmake/tomlplusplus.cmake)
endif()

if(SAFETRACK_BUILD_BRIDGE)
  add_subdirectory(src)
endif()

# Install headers + CMake package (not when building a Python wheel).
if(SAFETRACK_IS_TOP_LEVEL AND NOT DEFINED SKBUILD)
  include(CMakePackageConfigHelpers)
  set(SAFETRACK_INSTALL_CMAKEDIR "${CMAKE_INSTALL_DATADIR}/cmake/safetrack"
      CACHE STRING "Install directory for the safetrack CMake package files")

  install(DIRECTORY include/safetrack
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
          FILES_MATCHING PATTERN "*.hpp" PATTERN "*.h")
  install(FILES "${SAFETRACK_GENERATED_INCLUDE_DIR}/safetrack/version.hpp"
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/safetrack")

  install(TARGETS safetrack EXPORT safetrackTargets)
  install(EXPORT safetrackTargets
          NAMESPACE safetrack::
          DESTINATION "${SAFETRACK_INSTALL_CMAKEDIR}")

  configure_package_config_file(cmake/safetrackConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/safetrackConfig.cmake"
    INSTALL_DESTINATION "${SAFETRACK_INSTALL_CMAKEDIR}")
  write_basic_package_version_file(
    "${CMAKE_CURRENT_BINARY_DIR}/safetrackConfigVersion.cmake"
    VERSION ${PROJECT_VERSION}
    COMPATIBILITY SameMajorVersion
    ARCH_INDEPENDENT)
  install(FILES
    "${CMAKE_CURRENT_BINARY_DIR}/safetrackConfig.cmake"
    "${CMAKE_CURRENT_BINARY_DIR}/safetrackConfigVersion.cmake"
    DESTINATION "${SAFETRACK_INSTALL_CMAKEDIR}")
endif()

if(SAFETRACK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
  if(SAFETRACK_BUILD_BRIDGE)
    add_subdirectory(tests/cpp/bridge)
  endif()
endif()

if(SAFETRACK_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()

if(SAFETRACK_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()
