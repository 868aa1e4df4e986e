# libFuzzer harnesses (clang only; configured by `bash .ci/dev.sh fuzz` / `sanitize` with
# -DSAFETRACK_BUILD_FUZZ=ON and CMAKE_CXX_FLAGS carrying -fsanitize=address,undefined,
# fuzzer-no-link): fuzz_controller, fuzz_wire, fuzz_core. Seeds in corpus/<harness>/.
foreach(h fuzz_controller fuzz_wire fuzz_core)
  add_executable(${h} ${h}.cpp $<TARGET_OBJECTS:safetrack_bridge_alloc>)
  target_link_libraries(${h} PRIVATE safetrack_bridge_core)
  target_include_directories(${h} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_link_options(${h} PRIVATE -fsanitize=fuzzer)
endforeach()
