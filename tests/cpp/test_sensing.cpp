// The pose sensor of simulate() (sensing.hpp): noise statistics, exact delay, drops holding the
// last pose, determinism per seed, validation; and simulate() with and without a sensor: a
// zero-noise sensor gives the clean run bit for bit, the record keeps the true pose and errors.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "test_config.hpp"

using namespace safetrack;

namespace {

// A moving true pose: frame k is (k, 2k, 0.001 k).
Pose frame(std::size_t k) {
  const double s = static_cast<double>(k);
  return Pose{s, 2.0 * s, 1e-3 * s};
}

SimulationResult paper_run(const std::optional<SensorParams>& sensing, double t_final = 40.0) {
  ControllerParams p;
  p.perf_1.delta_l = 0.2;
  p.tau_scale = {2.0, 0.0, 1.0, 1.0};
  p.iota = 10.0;
  p.tau_max = 2.0;
  p.u_max = 3.0;
  p.w_max = 2.0;
  const std::vector<Obstacle> obs = {{Vec2(40, 5), Vec2::Zero(), 1.5, 2.5, 1.0},
                                     {Vec2(70, -10), Vec2::Zero(), 1.5, 2.5, 1.0}};
  SimulationOptions opt;
  opt.t_final = t_final;
  opt.dt = 1e-2;
  opt.sensing = sensing;
  return simulate(p, Sinusoid{}, obs, Pose{-10.0, -8.0, kPi / 2}, opt);
}

}  // namespace

TEST_CASE("xoshiro256**: reference output and uniform range") {
  // First outputs for the state seeded by splitmix64(0) (values computed from the reference C
  // implementations of splitmix64 and xoshiro256** 1.0).
  std::uint64_t sm = 0;
  CHECK(splitmix64(sm) == 0xe220a8397b1dcdafULL);
  CHECK(splitmix64(sm) == 0x6e789e6aa1b965f4ULL);
  Xoshiro256 g(12345);  // state = four splitmix64 outputs from 12345
  CHECK(g.next() == 0xbe6a36374160d49bULL);
  CHECK(g.next() == 0x214aaa0637a688c6ULL);
  CHECK(g.next() == 0xf69d16de9954d388ULL);
  double lo = 1.0, hi = 0.0;
  for (int i = 0; i < 100000; ++i) {
    const double u = g.uniform();
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
  }
  CHECK(lo < 1e-3);
  CHECK(hi > 1.0 - 1e-3);
}

TEST_CASE("sensor noise: mean, std, independence of x, y, phi") {
  SensorParams sp;
  sp.position_std = 0.01;
  sp.heading_std = 0.02;
  sp.seed = st_test::seed() * 7919 + 3;
  SensorModel s(sp);
  const std::size_t n = st_test::scaled(1, 20000);
  double m[3] = {0, 0, 0}, v[3] = {0, 0, 0}, cxy = 0.0, m4 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const Pose t = frame(k);
    const Pose z = s.measure(t);
    const double d[3] = {z.x - t.x, z.y - t.y, z.phi - t.phi};
    for (int i = 0; i < 3; ++i) {
      m[i] += d[i];
      v[i] += d[i] * d[i];
    }
    cxy += d[0] * d[1];
    m4 += std::pow(d[0] / sp.position_std, 4);
  }
  const double N = static_cast<double>(n);
  const double stds[3] = {sp.position_std, sp.position_std, sp.heading_std};
  for (int i = 0; i < 3; ++i) {
    // mean within 5 standard errors; variance within 5 standard errors (var of s^2 = 2 s^4 / N)
    CHECK(std::abs(m[i] / N) < 5.0 * stds[i] / std::sqrt(N));
    CHECK(std::abs(v[i] / N / (stds[i] * stds[i]) - 1.0) < 5.0 * std::sqrt(2.0 / N));
  }
  CHECK(std::abs(cxy / N) / (sp.position_std * sp.position_std) < 5.0 / std::sqrt(N));
  CHECK(std::abs(m4 / N - 3.0) < 5.0 * std::sqrt(96.0 / N));  // Gaussian kurtosis 3
}

TEST_CASE("normal deviates: the CDF of N(0, 1) at 15 points, the tails beyond the ziggurat's R") {
  // Counts below each point against Phi(z) within 5 binomial standard errors; z = +-3.6 and
  // +-4 lie beyond R = 3.44 (the exact tail sampler), 0.3 and 1.9 inside layers' wedges.
  Xoshiro256 g(st_test::seed() * 104729 + 17);
  const std::size_t n = st_test::scaled(20, 2000000);
  const double zs[] = {-4.0, -3.6, -3.0, -2.2, -1.9, -1.0, -0.3, 0.0, 0.3, 1.0, 1.9, 2.2, 3.0,
                       3.6, 4.0};
  std::size_t below[15] = {};
  double lo = 0.0, hi = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double z = g.normal();
    REQUIRE(std::isfinite(z));
    lo = std::min(lo, z);
    hi = std::max(hi, z);
    for (int j = 0; j < 15; ++j) below[j] += z < zs[j];
  }
  const double N = static_cast<double>(n);
  for (int j = 0; j < 15; ++j) {
    const double p = 0.5 * std::erfc(-zs[j] / std::sqrt(2.0));
    CAPTURE(zs[j]);
    CHECK(std::abs(static_cast<double>(below[j]) / N - p) < 5.0 * std::sqrt(p * (1 - p) / N) + 1e-12);
  }
  if (n >= 1000000) {  // the tail sampler ran: beyond R on both sides
    CHECK(lo < -3.6);
    CHECK(hi > 3.6);
  }
}

TEST_CASE("sensor delay: frame k - d exactly, frame 0 before the start") {
  for (int d : {0, 1, 3, 30}) {
    SensorParams sp;
    sp.delay_steps = d;
    SensorModel s(sp);
    for (std::size_t k = 0; k < 200; ++k) {
      const Pose z = s.measure(frame(k));
      const std::size_t src = k >= static_cast<std::size_t>(d) ? k - d : 0;
      const Pose want = frame(src);
      REQUIRE(z.x == want.x);
      REQUIRE(z.y == want.y);
      REQUIRE(z.phi == want.phi);
    }
  }
}

TEST_CASE("sensor drops: lost frames hold the last delivered pose, rate as asked") {
  SensorParams sp;
  sp.drop_probability = 0.3;
  sp.delay_steps = 2;
  sp.seed = st_test::seed() + 11;
  SensorModel s(sp);
  const std::size_t n = st_test::scaled(1, 20000);
  std::size_t lost = 0;
  Pose last = s.measure(frame(0));
  CHECK(last.x == 0.0);  // frame 0 always delivered
  for (std::size_t k = 1; k < n; ++k) {
    const Pose z = s.measure(frame(k));
    const Pose fresh = frame(k >= 2 ? k - 2 : 0);
    if (z.x == fresh.x) {
      REQUIRE(z.y == fresh.y);
    } else {
      ++lost;  // held: exactly the previous output
      REQUIRE(z.x == last.x);
      REQUIRE(z.y == last.y);
      REQUIRE(z.phi == last.phi);
    }
    last = z;
  }
  // frames 1 and 2 deliver frame 0 again, like the held one: not counted as lost when kept
  const double rate = static_cast<double>(lost) / static_cast<double>(n - 1);
  CHECK(std::abs(rate - 0.3) < 5.0 * std::sqrt(0.3 * 0.7 / static_cast<double>(n)));
}

TEST_CASE("sensor determinism: same seed same stream; restart replays; seeds differ") {
  SensorParams sp;
  sp.position_std = 0.002;
  sp.heading_std = 0.0035;
  sp.delay_steps = 3;
  sp.drop_probability = 0.1;
  sp.seed = 42;
  SensorModel a(sp), b(sp);
  std::vector<Pose> first;
  for (std::size_t k = 0; k < 1000; ++k) {
    const Pose za = a.measure(frame(k)), zb = b.measure(frame(k));
    REQUIRE(za.x == zb.x);
    REQUIRE(za.phi == zb.phi);
    first.push_back(za);
  }
  a.restart();
  for (std::size_t k = 0; k < 1000; ++k) REQUIRE(a.measure(frame(k)).y == first[k].y);
  sp.seed = 43;
  SensorModel c(sp);
  int same = 0;
  for (std::size_t k = 0; k < 1000; ++k) same += c.measure(frame(k)).x == first[k].x;
  CHECK(same < 10);
}

TEST_CASE("sensor validation names the field, value and range") {
  auto msg = [](SensorParams p) {
    try {
      validate(p);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SensorParams p;
  CHECK(msg(p).empty());
  p.position_std = -1.0;
  CHECK(msg(p).find("position_std = -1 is out of range; allowed: [0, inf)") != std::string::npos);
  p = {};
  p.heading_std = std::nan("");
  CHECK(msg(p).find("heading_std") != std::string::npos);
  p = {};
  p.delay_steps = -2;
  CHECK(msg(p).find("delay_steps = -2") != std::string::npos);
  p = {};
  p.drop_probability = 1.0;
  CHECK(msg(p).find("drop_probability = 1 is out of range; allowed: [0, 1)") !=
        std::string::npos);
  SimulationOptions opt;
  opt.sensing = p;
  CHECK_THROWS_AS(validate(opt), std::invalid_argument);
}

TEST_CASE("simulate: a zero sensor equals the clean run bit for bit; true vs measured") {
  const SimulationResult clean = paper_run(std::nullopt);
  const SimulationResult zero = paper_run(SensorParams{});
  REQUIRE(clean.rows() == zero.rows());
  REQUIRE(clean.completed == zero.completed);
  for (std::size_t k = 0; k < clean.rows(); ++k) {
    REQUIRE(clean.x[k] == zero.x[k]);
    REQUIRE(clean.phi[k] == zero.phi[k]);
    REQUIRE(clean.e1[k] == zero.e1[k]);
    REQUIRE(clean.e2[k] == zero.e2[k]);
    REQUIRE(clean.w[k] == zero.w[k]);
    // clean: the measured columns are the true ones
    REQUIRE(clean.x_measured[k] == clean.x[k]);
    REQUIRE(clean.e1_measured[k] == clean.e1[k]);
    REQUIRE(clean.e2_measured[k] == clean.e2[k]);
  }

  SensorParams sp;
  sp.position_std = 0.01;
  sp.heading_std = 0.0175;
  sp.delay_steps = 3;
  sp.seed = 7;
  const SimulationResult a = paper_run(sp), b = paper_run(sp);
  REQUIRE(a.rows() == b.rows());
  REQUIRE(a.rows() > 100);
  double dev = 0.0;
  for (std::size_t k = 0; k < a.rows(); ++k) {
    REQUIRE(a.x[k] == b.x[k]);  // deterministic per seed
    REQUIRE(a.e1_measured[k] == b.e1_measured[k]);
    // the record's e1 is the true distance to p_d
    const ReferenceSample r = Sinusoid{}.sample(a.t[k]);
    const double xe = r.position.x() - a.x[k], ye = r.position.y() - a.y[k];
    REQUIRE(std::abs(a.e1[k] - std::hypot(xe, ye)) < 1e-12);
    REQUIRE(std::abs(wrap_angle(a.e2[k] - (std::atan2(ye, xe) - a.phi[k]))) < 1e-12);
    // the measured e1 is the distance from the measured pose
    CHECK(std::abs(a.e1_measured[k] - std::hypot(r.position.x() - a.x_measured[k],
                                                 r.position.y() - a.y_measured[k])) < 1e-12);
    dev = std::max(dev, std::abs(a.e1[k] - a.e1_measured[k]));
  }
  CHECK(dev > 1e-3);  // the controller really saw noisy poses
  // the measured pose at step k >= 3 is the true pose of step k - 3 plus noise of 1 cm:
  double worst = 0.0;
  for (std::size_t k = 3; k < a.rows(); ++k)
    worst = std::max(worst, std::hypot(a.x_measured[k] - a.x[k - 3], a.y_measured[k] - a.y[k - 3]));
  CHECK(worst < 0.01 * 6.0);
}
