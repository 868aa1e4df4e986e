# Minimal downstream project: checks that an installed safetrack is usable via
# find_package(safetrack CONFIG). Built by .ci/dev.sh test against build/prefix.
cmake_minimum_required(VERSION 3.16)
project(safetrack_consumer LANGUAGES CXX)

find_package(safetrack CONFIG REQUIRED)

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE safetrack::safetrack)

# The README's minimal C++ example, built against the installed package too.
add_executable(minimal "${CMAKE_CURRENT_LIST_DIR}/../../examples/minimal.cpp")
target_link_libraries(minimal PRIVATE safetrack::safetrack)
