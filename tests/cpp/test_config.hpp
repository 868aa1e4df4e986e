#pragma once
// Shared configuration and helpers of the safetrack C++ test suite.
//
// count() and seed() come from the command line of safetrack_tests (--count=N, --seed=S; see
// main.cpp). Randomized tests derive their iteration counts from count() and their generators
// from seed() plus a per-test salt, so every test is reproducible on its own and independent of
// the order in which doctest runs the test cases.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>

namespace st_test {

//! Number of randomized cases per property test (default 100000).
std::size_t count();
//! Base seed of every random generator (default 1).
std::uint64_t seed();

//! count() / div, but at least lo.
inline std::size_t scaled(std::size_t div, std::size_t lo = 1) {
  return std::max<std::size_t>(lo, count() / div);
}

//! A generator for one test: seed() mixed with a per-test salt (splitmix64 finaliser).
inline std::mt19937_64 rng(std::uint64_t salt) {
  std::uint64_t z = seed() + 0x9E3779B97F4A7C15ull * (salt + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return std::mt19937_64(z);
}

inline double uniform(std::mt19937_64& g, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(g);
}
inline int uniform_int(std::mt19937_64& g, int lo, int hi) {  // inclusive
  return std::uniform_int_distribution<int>(lo, hi)(g);
}
inline bool coin(std::mt19937_64& g, double p = 0.5) { return uniform(g, 0.0, 1.0) < p; }
//! Log-uniform magnitude in [lo, hi] (lo > 0) with a random sign.
inline double log_uniform_signed(std::mt19937_64& g, double lo, double hi) {
  const double m = std::exp(uniform(g, std::log(lo), std::log(hi)));
  return coin(g) ? m : -m;
}

//! |a - b| <= rel * (1 + |b|)  (mixed absolute/relative closeness).
inline bool close(double a, double b, double rel) {
  return std::abs(a - b) <= rel * (1.0 + std::abs(b));
}
//! |a - b| <= rel * scale.
inline bool close_scaled(double a, double b, double rel, double scale) {
  return std::abs(a - b) <= rel * scale;
}

//! Order-preserving map of doubles to unsigned integers (for bisection over every double).
inline std::uint64_t ordered_bits(double x) {
  std::uint64_t u;
  std::memcpy(&u, &x, sizeof u);
  return (u & 0x8000000000000000ull) ? ~u : (u | 0x8000000000000000ull);
}
inline double from_ordered_bits(std::uint64_t u) {
  u = (u & 0x8000000000000000ull) ? (u & ~0x8000000000000000ull) : ~u;
  double x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

}  // namespace st_test

// Check `cond` inside a randomized loop: failures are counted in `fails` and only the first three
// are reported (with the streamed context `msg`), so a broken property does not flood the log.
// Follow the loop with CHECK(fails == 0) (or an equivalent) so a failure is always counted.
#define ST_LOOP_CHECK(fails, cond, msg)                 \
  do {                                                  \
    if (!(cond)) {                                      \
      if (++(fails) <= 3) {                             \
        INFO(msg);                                      \
        FAIL_CHECK("property failed: " #cond);          \
      }                                                 \
    }                                                   \
  } while (0)
