// Entry point of safetrack_tests. Strips the suite's own options before doctest sees them:
//   --count=N   randomized cases per property test (default 100000; CI uses 1000000)
//   --seed=S    base seed of every random generator (default 1)
// Everything else goes to doctest (e.g. -tc="filter*", -s, --duration=true).
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "test_config.hpp"

namespace {
std::size_t g_count = 100000;
std::uint64_t g_seed = 1;

bool parse_u64(const char* s, std::uint64_t& out) {
  if (s == nullptr || *s == '\0' || *s == '-') return false;
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s, &end, 0);
  if (errno != 0 || end == s || *end != '\0') return false;
  out = static_cast<std::uint64_t>(v);
  return true;
}
}  // namespace

namespace st_test {
std::size_t count() { return g_count; }
std::uint64_t seed() { return g_seed; }
}  // namespace st_test

int main(int argc, char** argv) {
  std::vector<char*> rest;
  rest.push_back(argv[0]);
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    std::uint64_t v = 0;
    if (std::strncmp(a, "--count=", 8) == 0) {
      if (!parse_u64(a + 8, v) || v == 0) {
        std::fprintf(stderr, "safetrack_tests: invalid %s (expected --count=N, N >= 1)\n", a);
        return 2;
      }
      g_count = static_cast<std::size_t>(v);
    } else if (std::strncmp(a, "--seed=", 7) == 0) {
      if (!parse_u64(a + 7, v)) {
        std::fprintf(stderr, "safetrack_tests: invalid %s (expected --seed=S, S >= 0)\n", a);
        return 2;
      }
      g_seed = v;
    } else {
      rest.push_back(argv[i]);
    }
  }
  std::printf("safetrack_tests: count = %zu, seed = %llu\n", g_count,
              static_cast<unsigned long long>(g_seed));
  std::fflush(stdout);

  doctest::Context context;
  context.applyCommandLine(static_cast<int>(rest.size()), rest.data());
  return context.run();
}
