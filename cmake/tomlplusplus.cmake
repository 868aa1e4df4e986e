# toml++ for the scenario-file reader/writer (include/safetrack/io/scenario_file.hpp), used by
# the Python extension (bindings/) and by safetrack-bridge (src/): target safetrack_tomlplusplus.
# The core library (target safetrack) never needs it.
#
# Header-only on purpose: Debian's tomlplusplusConfig.cmake links the shared libtomlplusplus.so,
# which an installed wheel could not rely on at run time.
if(TARGET safetrack_tomlplusplus)
  return()
endif()
find_path(SAFETRACK_TOMLPP_INCLUDE_DIR NAMES toml++/toml.hpp toml++/toml.h
          DOC "Directory containing toml++/toml.h(pp) (Debian: libtomlplusplus-dev)")
if(NOT SAFETRACK_TOMLPP_INCLUDE_DIR)
  message(FATAL_ERROR
    "safetrack: the Python extension and safetrack-bridge need toml++ (Debian/Ubuntu: apt-get "
    "install libtomlplusplus-dev; Fedora: tomlplusplus-devel; Homebrew/conda: tomlplusplus), or "
    "set SAFETRACK_TOMLPP_INCLUDE_DIR to the directory containing toml++/ (to pip: "
    "--config-settings=cmake.define.SAFETRACK_TOMLPP_INCLUDE_DIR=<dir>).")
endif()
add_library(safetrack_tomlplusplus INTERFACE)
target_include_directories(safetrack_tomlplusplus SYSTEM INTERFACE "${SAFETRACK_TOMLPP_INCLUDE_DIR}")
target_compile_definitions(safetrack_tomlplusplus INTERFACE TOML_HEADER_ONLY=1 TOML_EXCEPTIONS=1)

# toml++ turns std::to_chars / from_chars for floats off on GCC and Clang (older standard
# libraries lack them); it then writes 17 significant digits (still exact). Where the standard
# library has them, turn them on: floats are written with the shortest text that reads back to
# the same double (0.1, not 0.10000000000000001), as the previous hand-written writers did.
include(CheckCXXSourceCompiles)
set(_safetrack_saved_std "${CMAKE_REQUIRED_FLAGS}")
set(CMAKE_REQUIRED_FLAGS "${CMAKE_REQUIRED_FLAGS} -std=c++17")
check_cxx_source_compiles([=[
#include <charconv>
int main() {
  char buf[64];
  double d = 0.1, e = 0.0;
  const auto r = std::to_chars(buf, buf + sizeof buf, d);
  std::from_chars(buf, r.ptr, e);
  return e == d ? 0 : 1;
}
]=] SAFETRACK_HAVE_FLOAT_CHARCONV)
set(CMAKE_REQUIRED_FLAGS "${_safetrack_saved_std}")
if(SAFETRACK_HAVE_FLOAT_CHARCONV)
  target_compile_definitions(safetrack_tomlplusplus INTERFACE TOML_FLOAT_CHARCONV=1)
endif()
