// The per-run metrics kernel (run_metrics.hpp) on hand-built records whose every figure is known:
// first times, counts, maxima, NaN handling, moving obstacles, wheels, the transient.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <cmath>
#include <limits>
#include <vector>

using namespace safetrack;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

//! A record of `n` rows at dt = 1 s: the robot at (t, 0), e1 = 2, e2 = 0, bands (-1, 3) and
//! (-1, 1), u = 1, w = 0, status 0 (all but t, x editable afterwards).
SimulationResult record(std::size_t n) {
  SimulationResult r;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i);
    r.t.push_back(t);
    r.x.push_back(t);
    r.y.push_back(0.0);
    r.e1.push_back(2.0);
    r.e2.push_back(0.0);
    r.phi_d.push_back(0.0);  // the reference 2 m ahead in +x: p_d = (t + 2, 0)
    r.e1_measured.push_back(2.0);
    r.e2_measured.push_back(0.0);
    r.e1_lower.push_back(-1.0);
    r.e1_upper.push_back(3.0);
    r.e2_lower.push_back(-1.0);
    r.e2_upper.push_back(1.0);
    r.u.push_back(1.0);
    r.w.push_back(0.0);
    r.status.push_back(0);
  }
  return r;
}

Obstacle obstacle(double x, double y, double radius, double margin, Vec2 v = Vec2::Zero()) {
  Obstacle o;
  o.position = Vec2(x, y);
  o.velocity = v;
  o.radius = radius;
  o.margin = margin;
  return o;
}

}  // namespace

TEST_CASE("run metrics: distances and first unsafe / collision times on the true pose") {
  SimulationResult r = record(11);  // the robot passes (5, 0.5) at t = 5 at distance 0.5
  const std::vector<Obstacle> obs = {obstacle(5.0, 0.5, 0.4, 0.6),   // safe radius 1
                                     obstacle(50.0, 0.0, 1.0, 1.0),  // never near
                                     // moving: centre (9 - 0.5 t, 0.2), safe radius 0.25
                                     obstacle(9.0, 0.2, 0.1, 0.15, Vec2(-0.5, 0.0))};
  RunMetricsOptions o;
  o.transient = 0.0;
  const RunMetrics m = run_metrics(r, obs, o);
  REQUIRE(m.min_distance.size() == 3);
  CHECK(m.min_distance[0] == doctest::Approx(0.5));
  CHECK(m.first_unsafe[0] == 5.0);  // sqrt(1 + 0.25) > 1 at t = 4 and 6: only t = 5 is inside
  CHECK(std::isnan(m.first_collision[0]));  // 0.5 > R_o = 0.4
  CHECK(m.min_distance[1] == doctest::Approx(40.0));
  CHECK(std::isnan(m.first_unsafe[1]));
  // obstacle 3 at t: (9 - 0.5 t, 0.2); robot (t, 0): dx = 1.5 t - 9, zero at t = 6
  CHECK(m.min_distance[2] == doctest::Approx(0.2));
  CHECK(m.first_unsafe[2] == 6.0);
  CHECK(std::isnan(m.first_collision[2]));  // 0.2 > 0.1
  r.y[6] = 0.15;                            // 0.05 from the moving centre: a collision
  CHECK(run_metrics(r, obs, o).first_collision[2] == 6.0);
}

TEST_CASE("run metrics: funnel margins, exits, status counts, limits, wheels, tracking") {
  SimulationResult r = record(10);
  RunMetricsOptions o;
  o.u_max = 1.5;
  o.w_max = 1.0;
  o.transient = 4.0;
  o.lag_e1 = 1.9;
  RunMetrics m = run_metrics(r, {}, o);
  // e1 = 2 in (-1, 3): q = (4 - 2) / 4 = 0.5; e2 = 0 in (-1, 1): q = 0
  CHECK(m.e1_margin == doctest::Approx(0.5));
  CHECK(m.e2_margin == doctest::Approx(1.0));
  CHECK(std::isnan(m.first_funnel_exit));
  CHECK_FALSE(m.funnel_exit_measured);
  CHECK(std::isnan(m.first_limits));
  CHECK(m.u_abs_max == 1.0);
  CHECK(m.w_abs_max == 0.0);
  CHECK(std::isnan(m.wheel_speed_max));  // no wheels given
  CHECK(m.mean_e1 == doctest::Approx(2.0));
  CHECK(m.peak_e1 == 2.0);
  CHECK(m.lag_time == doctest::Approx(6.0));  // rows 4..9, e1 = 2 > 1.9, filter inactive
  CHECK(m.final_e1 == 2.0);

  r.e2[3] = 1.0;                    // on the bound: |q| = 1 is an exit
  r.e1_measured[7] = 3.5;           // the measured error outside, the true one inside
  r.status[2] = status::filter_infeasible | status::filter_active;
  r.status[5] = status::filter_active;
  r.status[8] = status::filter_infeasible;
  r.u[6] = -1.6;                    // over u_max (1.5 (1 + 1e-9))
  r.e1[9] = 5.0;                    // the peak, after the transient
  r.e1_lower[1] = kNaN;             // a row without bounds is skipped by the margins
  m = run_metrics(r, {}, o);
  CHECK(m.first_funnel_exit == 3.0);
  CHECK(m.e2_margin == doctest::Approx(0.0));
  CHECK(m.funnel_exit_measured);
  CHECK(m.e1_margin_measured == doctest::Approx(1.0 - 1.25));  // q = (7 - 2) / 4
  CHECK(m.infeasible_steps == 2);
  CHECK(m.first_infeasible == 2.0);
  CHECK(m.filter_active_steps == 2);
  CHECK(m.first_limits == 6.0);
  CHECK(m.u_abs_max == 1.6);
  CHECK(m.peak_e1 == 5.0);
  CHECK(m.lag_time == doctest::Approx(5.0));  // row 5 has the filter active
  CHECK(m.final_e1 == 5.0);
  CHECK(std::isfinite(m.e1_margin));

  // wheels: (|u| + arm |w|) / radius against max_wheel_speed
  o.wheel_arm = 0.2;
  o.wheel_radius = 0.05;
  o.max_wheel_speed = 30.0;
  r = record(4);
  r.w[2] = 2.0;  // w over w_max too, but first: the wheel speed (1 + 0.4) / 0.05 = 28 < 30
  o.w_max = 10.0;
  m = run_metrics(r, {}, o);
  CHECK(m.wheel_speed_max == doctest::Approx(28.0));
  CHECK(std::isnan(m.first_limits));
  o.max_wheel_speed = 25.0;
  CHECK(run_metrics(r, {}, o).first_limits == 2.0);
}

TEST_CASE("run metrics: the lag beyond what the obstacles force") {
  // The robot at (t, 0), the reference at p_d = (t + 2, 0) (e1 = 2, phi_d = 0); a safe disc of
  // radius 1.5 at (7, 0) holds the reference for t = 4, 5, 6 at depths 0.5, 1.5, 0.5.
  SimulationResult r = record(10);
  const std::vector<Obstacle> obs = {obstacle(7.0, 0.0, 0.5, 1.0)};
  RunMetricsOptions o;
  o.transient = 0.0;
  o.lag_e1 = 1.0;
  RunMetrics m = run_metrics(r, obs, o);
  CHECK(m.lag_time == doctest::Approx(10.0));          // e1 = 2 > 1 on every row
  CHECK(m.lag_unforced_time == doctest::Approx(9.0));  // t = 5: 2 <= 1 + 1.5 is forced
  // The same through phi_d: the reference 2 m away in +y is never inside the disc.
  for (double& a : r.phi_d) a = kPi / 2;
  CHECK(run_metrics(r, obs, o).lag_unforced_time == doctest::Approx(10.0));
  for (double& a : r.phi_d) a = 0.0;
  // A moving disc (centre 7 - 0.5 t): p_d = (t + 2, 0) meets it at t = 10/3; rows 3, 4 inside
  // at depths 1.5 - 0.5 = 1.0 and 1.5 - 1.0 = 0.5: only row 3 (2 <= 1 + 1.0) is forced.
  const std::vector<Obstacle> mov = {obstacle(7.0, 0.0, 0.5, 1.0, Vec2(-0.5, 0.0))};
  CHECK(run_metrics(r, mov, o).lag_unforced_time == doctest::Approx(9.0));
  // Filter-active rows count in neither; the measure is 0 without lag.
  r.status[2] = status::filter_active;
  m = run_metrics(r, obs, o);
  CHECK(m.lag_time == doctest::Approx(9.0));
  CHECK(m.lag_unforced_time == doctest::Approx(8.0));
  o.lag_e1 = 5.0;
  CHECK(run_metrics(r, obs, o).lag_unforced_time == 0.0);
}

TEST_CASE("run metrics: the lag under the nominal command (neither the filter nor an escape)") {
  SimulationResult r = record(10);  // e1 = 2 on every row
  RunMetricsOptions o;
  o.transient = 0.0;
  o.lag_e1 = 1.0;
  CHECK(run_metrics(r, {}, o).lag_nominal_time == doctest::Approx(10.0));
  r.status[2] = status::filter_active;
  r.status[5] = status::escape;
  r.status[6] = status::escape | status::u_saturated;
  r.status[7] = status::u_saturated;  // other bits do not take a row out
  const RunMetrics m = run_metrics(r, {}, o);
  CHECK(m.lag_time == doctest::Approx(9.0));  // the escape rows still count here
  CHECK(m.lag_unforced_time == doctest::Approx(9.0));
  CHECK(m.lag_nominal_time == doctest::Approx(7.0));
  o.transient = 6.0;  // rows t >= 6 only: 6 (escape) out, 7, 8, 9 in
  CHECK(run_metrics(r, {}, o).lag_nominal_time == doctest::Approx(3.0));
  o.lag_e1 = 2.0;  // e1 = 2 is not above it
  CHECK(run_metrics(r, {}, o).lag_nominal_time == 0.0);
}

TEST_CASE("run metrics: NaN commands are limit violations and propagate to the maxima") {
  SimulationResult r = record(5);
  r.w[3] = kNaN;
  const RunMetrics m = run_metrics(r, {}, {});
  CHECK(m.first_limits == 3.0);
  CHECK(std::isnan(m.w_abs_max));
  CHECK(m.u_abs_max == 1.0);
}

TEST_CASE("run metrics: an empty record and a run shorter than the transient") {
  const RunMetrics e = run_metrics(SimulationResult{}, {obstacle(0, 0, 1, 1)}, {});
  REQUIRE(e.min_distance.size() == 1);
  CHECK(std::isnan(e.min_distance[0]));
  CHECK(std::isnan(e.u_abs_max));
  CHECK(std::isnan(e.e1_margin));
  CHECK(std::isnan(e.final_e1));
  CHECK(e.infeasible_steps == 0);
  const RunMetrics s = run_metrics(record(3), {}, {});  // transient 20 s > 2 s
  CHECK(std::isnan(s.mean_e1));
  CHECK(std::isnan(s.lag_time));
  CHECK(s.final_e1 == 2.0);
}

namespace {

//! Every field of two metrics equal bit for bit (NaN equals NaN).
void require_same(const RunMetrics& a, const RunMetrics& b) {
  const auto same = [](double x, double y) { return (std::isnan(x) && std::isnan(y)) || x == y; };
  REQUIRE(a.min_distance.size() == b.min_distance.size());
  for (std::size_t k = 0; k < a.min_distance.size(); ++k) {
    REQUIRE(same(a.min_distance[k], b.min_distance[k]));
    REQUIRE(same(a.first_unsafe[k], b.first_unsafe[k]));
    REQUIRE(same(a.first_collision[k], b.first_collision[k]));
  }
  for (auto [x, y] : {std::pair{a.e1_margin, b.e1_margin}, {a.e2_margin, b.e2_margin},
                      {a.e1_margin_measured, b.e1_margin_measured},
                      {a.e2_margin_measured, b.e2_margin_measured},
                      {a.first_funnel_exit, b.first_funnel_exit},
                      {a.first_infeasible, b.first_infeasible}, {a.u_abs_max, b.u_abs_max},
                      {a.w_abs_max, b.w_abs_max}, {a.wheel_speed_max, b.wheel_speed_max},
                      {a.first_limits, b.first_limits}, {a.mean_e1, b.mean_e1},
                      {a.peak_e1, b.peak_e1}, {a.lag_time, b.lag_time},
                      {a.lag_unforced_time, b.lag_unforced_time},
                      {a.lag_nominal_time, b.lag_nominal_time},
                      {a.final_e1, b.final_e1}})
    REQUIRE(same(x, y));
  REQUIRE(a.funnel_exit_measured == b.funnel_exit_measured);
  REQUIRE(a.infeasible_steps == b.infeasible_steps);
  REQUIRE(a.filter_active_steps == b.filter_active_steps);
}

}  // namespace

TEST_CASE("run metrics during simulate() equal run_metrics() of the recorded run, bit for bit") {
  // Closed-loop runs of each method, clean and sensed, with a moving obstacle, one that stops
  // early (a tight u_max), and record_every > 1: the metrics reduced during the run must be
  // those of the same run recorded at every step, whatever is recorded.
  const std::vector<Obstacle> obs = {obstacle(40.0, 5.0, 1.5, 1.0),
                                     obstacle(70.0, -12.0, 1.5, 1.0, Vec2(0.0, 0.2))};
  RunMetricsOptions mo;
  mo.u_max = 3.0;
  mo.w_max = 2.0;
  mo.wheel_arm = 0.3;
  mo.wheel_radius = 0.05;
  mo.max_wheel_speed = 60.0;
  int stopped = 0, sensed = 0, tracked = 0;
  for (Method method : {Method::proposed, Method::inflexible, Method::safe}) {
    for (int variant = 0; variant < 3; ++variant) {
      ControllerParams p;
      p.method = method;
      p.perf_1.delta_l = 0.2;
      p.tau_scale = {2.0, 0.0, 1.0, 1.0};
      p.iota = 10.0;
      p.tau_max = 2.0;
      p.u_max = variant == 2 ? 1.0 : 3.0;  // 1 m/s cannot follow the reference: a stop
      p.w_max = 2.0;
      SimulationOptions opt;
      opt.t_final = 60.0;
      opt.dt = 1e-2;
      if (variant == 1) opt.sensing = SensorParams{0.01, 0.0175, 3, 0.05, 11};
      const SimulationResult full = simulate(p, Sinusoid{}, obs, Pose{-10.0, -8.0, kPi / 2}, opt);
      opt.run_metrics = mo;
      opt.record_every = 1000;
      const SimulationResult lean = simulate(p, Sinusoid{}, obs, Pose{-10.0, -8.0, kPi / 2}, opt);
      CAPTURE(static_cast<int>(method));
      CAPTURE(variant);
      REQUIRE(lean.run_metrics.has_value());
      REQUIRE(!full.run_metrics.has_value());
      REQUIRE(lean.rows() < full.rows());
      REQUIRE(lean.steps == full.steps);
      REQUIRE(lean.completed == full.completed);
      require_same(*lean.run_metrics, run_metrics(full, obs, mo));
      stopped += !full.completed;
      sensed += variant == 1;
      tracked += std::isfinite(lean.run_metrics->mean_e1);  // ran past the transient
    }
  }
  CHECK(tracked >= 3);  // ... and runs whose tracking figures are numbers
  CHECK(stopped >= 1);  // the comparison covered a run that stopped early
  CHECK(sensed == 3);
}

TEST_CASE("run metrics options are validated, naming the field") {
  RunMetricsOptions o;
  CHECK_NOTHROW(validate(o));
  o.wheel_radius = -1.0;
  CHECK_THROWS_WITH_AS(validate(o), doctest::Contains("wheel_radius = -1"), std::invalid_argument);
  o = {};
  o.u_max = 0.0;
  CHECK_THROWS_WITH_AS(validate(o), doctest::Contains("u_max"), std::invalid_argument);
  SimulationOptions so;
  so.run_metrics = RunMetricsOptions{};
  so.run_metrics->transient = std::nan("");
  CHECK_THROWS_WITH_AS(validate(so), doctest::Contains("transient"), std::invalid_argument);
}
