find_package(doctest REQUIRED)

set(SAFETRACK_TEST_COUNT "100000" CACHE STRING "Number of randomized cases per property test")
set(SAFETRACK_TEST_SEED "1" CACHE STRING "RNG seed for randomized tests")

file(GLOB SAFETRACK_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")

if(NOT SAFETRACK_TEST_SOURCES)
  message(WARNING "safetrack: no tests/cpp/*.cpp sources found; safetrack_tests is not built")
  return()
endif()

add_executable(safetrack_tests ${SAFETRACK_TEST_SOURCES})
target_link_libraries(safetrack_tests PRIVATE safetrack::safetrack doctest::doctest)
safetrack_warnings(safetrack_tests)

add_test(NAME safetrack_tests
         COMMAND safetrack_tests --count=${SAFETRACK_TEST_COUNT} --seed=${SAFETRACK_TEST_SEED})
