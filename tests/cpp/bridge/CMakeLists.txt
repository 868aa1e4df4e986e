# Unit tests of safetrack-bridge's pure parts (configuration, validation, decoders, velocity
# filter, the core's state machine on a fake clock); no LCM traffic. Built with
# SAFETRACK_BUILD_BRIDGE=ON (and SAFETRACK_BUILD_TESTS).
find_package(doctest REQUIRED)

file(GLOB SAFETRACK_BRIDGE_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
add_executable(safetrack_bridge_tests ${SAFETRACK_BRIDGE_TEST_SOURCES}
               $<TARGET_OBJECTS:safetrack_bridge_alloc>)
target_link_libraries(safetrack_bridge_tests PRIVATE safetrack_bridge_core doctest::doctest)
target_compile_definitions(safetrack_bridge_tests PRIVATE
  SAFETRACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  $<$<NOT:$<BOOL:${SAFETRACK_BRIDGE_ALLOC_COUNTER}>>:SAFETRACK_BRIDGE_NO_ALLOC_COUNTER>)
safetrack_warnings(safetrack_bridge_tests)

add_test(NAME safetrack_bridge_tests COMMAND safetrack_bridge_tests)
