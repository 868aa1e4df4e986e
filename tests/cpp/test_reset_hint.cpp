// Controller::reset refuses a start outside its funnels and says what to change: the interval of
// rho_0 (admissible_rho_0, eq. 3 at t0) that admits it. The interval agrees with reset at both
// ends on random starts, with both signs of e1 and e2 and every delta.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

#include "test_config.hpp"

using namespace safetrack;

namespace {

//! "" when reset accepts the start, else its message.
std::string reset_error(const ControllerParams& p, const Pose& pose) {
  Controller c(p);
  ReferenceSample ref;  // p_d = 0, v_d = 0
  try {
    c.reset(0.0, pose, ref);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("reset: the admissible rho_0 interval matches the funnel check at both ends") {
  auto g = st_test::rng(4242);
  const std::size_t n = st_test::scaled(100, 200);
  std::size_t refused_with_hint = 0;
  for (std::size_t k = 0; k < n; ++k) {
    ControllerParams p;
    p.perf_1.delta_r = st_test::uniform(g, 0.0, 1.0);
    p.perf_1.delta_l = st_test::uniform(g, 0.05, 1.0);
    p.perf_2.delta_r = st_test::uniform(g, 0.05, 1.0);
    p.perf_2.delta_l = st_test::uniform(g, 0.05, 1.0);
    const double r = st_test::uniform(g, 0.1, 25.0), a = st_test::uniform(g, -kPi, kPi);
    const Pose pose{-r * std::cos(a), -r * std::sin(a), st_test::uniform(g, -kPi, kPi)};
    const TrackingErrors te = tracking_errors(pose, Vec2::Zero());
    double lo1 = 0.0, hi1 = 0.0, lo2 = 0.0, hi2 = 0.0;
    REQUIRE(admissible_rho_0(p.perf_1, te.e1, lo1, hi1));
    REQUIRE(admissible_rho_0(p.perf_2, te.e2, lo2, hi2));
    // e2 inside its interval, then e1 just inside / just outside either end.
    p.perf_2.rho_0 = std::isfinite(hi2) ? 0.5 * (lo2 + hi2) : 2.0 * lo2;
    for (const double f : {1.0 + 1e-7, 1.0 - 1e-7}) {
      ControllerParams q = p;
      q.perf_1.rho_0 = lo1 * f;
      if (q.perf_1.rho_0 <= q.perf_1.rho_inf) continue;
      const std::string err = reset_error(q, pose);
      CAPTURE(err);
      CHECK((f > 1.0) == err.empty());
      if (!err.empty()) {
        CHECK(err.find("perf_1.rho_0 = ") != std::string::npos);
        CHECK(err.find("does not admit it, rho_0 in (") != std::string::npos);
        ++refused_with_hint;
      }
      if (std::isfinite(hi1)) {
        q.perf_1.rho_0 = hi1 * (2.0 - f);  // just below (accepted) / above (refused) hi
        CHECK((f > 1.0) == reset_error(q, pose).empty());
      }
    }
  }
  CHECK(refused_with_hint > n / 2);
}

TEST_CASE("reset: no rho_0 admits e = 0 when the far side's delta is 0") {
  ControllerParams p;
  p.perf_2.delta_l = 0.0;  // e2 = 0: s = +1, the far (lower) side -e_l = rho_inf - rho_0 < 0
  double lo = 0.0, hi = 0.0;
  CHECK_FALSE(admissible_rho_0(p.perf_2, 0.0, lo, hi));
  const Pose facing{-10.0, 0.0, 0.0};  // e2 = 0 exactly
  const std::string err = reset_error(p, facing);
  CHECK(err.find("initial e2 = 0 is outside its funnel") == 0);
  CHECK(err.find("no perf_2.rho_0 admits it") != std::string::npos);
}
