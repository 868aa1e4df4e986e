find_package(benchmark REQUIRED)

set(SAFETRACK_BENCH_SOURCE "${CMAKE_CURRENT_SOURCE_DIR}/bench_step.cpp")
if(NOT EXISTS "${SAFETRACK_BENCH_SOURCE}")
  message(WARNING "safetrack: benchmarks/bench_step.cpp not found; safetrack_bench is not built")
  return()
endif()

add_executable(safetrack_bench "${SAFETRACK_BENCH_SOURCE}")
target_link_libraries(safetrack_bench PRIVATE safetrack::safetrack benchmark::benchmark)
target_compile_options(safetrack_bench PRIVATE $<$<NOT:$<CXX_COMPILER_ID:MSVC>>:-O3>)
target_compile_definitions(safetrack_bench PRIVATE NDEBUG
  SAFETRACK_PAPER_TOML="${PROJECT_SOURCE_DIR}/python/safetrack/data/paper.toml")
# The presets are read from the shipped scenario file (toml++).
include("${PROJECT_SOURCE_DIR}/cmake/tomlplusplus.cmake")
target_link_libraries(safetrack_bench PRIVATE safetrack_tomlplusplus)
safetrack_warnings(safetrack_bench)
