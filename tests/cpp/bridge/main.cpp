// Entry point of safetrack_bridge_tests (doctest's own main; e.g. -tc="config*", -s).
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
