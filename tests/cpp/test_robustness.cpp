// Robustness: the command is always finite whatever the input (random, extreme, NaN/inf in every
// field, singular geometry, any dt), with the documented status bits; eta stays >= 0 and bounded;
// every invalid parameter or option is rejected with a message naming it and its value.
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_config.hpp"

using namespace safetrack;
using st_test::uniform;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Obstacle make_obstacle(Vec2 p, Vec2 v = Vec2::Zero(), double R = 1.5, double margin = 2.5, double beta = 1.0) {
  Obstacle o;
  o.position = p;
  o.velocity = v;
  o.radius = R;
  o.margin = margin;
  o.beta = beta;
  return o;
}

// A controller reset on the paper's initial state.
struct Fixture {
  ControllerParams params;
  Pose pose{-10.0, -8.0, kPi / 2};
  ReferenceSample ref = Sinusoid{}.sample(0.0);
  std::vector<Obstacle> obs{make_obstacle(Vec2(40, 5)), make_obstacle(Vec2(70, -10))};
  Controller ctrl;
  explicit Fixture(const ControllerParams& p = {}) : params(p), ctrl(p) { ctrl.reset(0.0, pose, ref, obs); }
};

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// Expect std::invalid_argument whose message contains every part.
void expect_invalid(const std::function<void()>& f, const std::vector<std::string>& parts, const std::string& what) {
  CAPTURE(what);
  bool thrown = false;
  try {
    f();
  } catch (const std::invalid_argument& e) {
    thrown = true;
    const std::string msg = e.what();
    CAPTURE(msg);
    for (const std::string& p : parts) {
      CAPTURE(p);
      CHECK(contains(msg, p));
    }
  } catch (...) {
    FAIL_CHECK("threw something other than std::invalid_argument");
    return;
  }
  CHECK(thrown);
}

double random_extreme(std::mt19937_64& g) {
  switch (st_test::uniform_int(g, 0, 5)) {
    case 0: return 0.0;
    case 1: return st_test::log_uniform_signed(g, 1e-300, 1e-6);
    case 2: return st_test::log_uniform_signed(g, 1e6, 1e300);
    default: return uniform(g, -100.0, 100.0);
  }
}

}  // namespace

TEST_CASE("robustness: not_reset before reset, zero command") {
  Controller c{ControllerParams{}};
  CHECK_FALSE(c.is_reset());
  const std::vector<Obstacle> none;
  Command cmd = c.step(0.0, Pose{}, ReferenceSample{}, none, 1e-3);
  CHECK(cmd.status == status::not_reset);
  CHECK(cmd.u == 0.0);
  CHECK(cmd.w == 0.0);
  cmd = c.evaluate(0.0, Pose{}, ReferenceSample{}, none);
  CHECK((cmd.status & status::not_reset) != 0u);
  CHECK(c.eta() == std::array<double, 4>{0, 0, 0, 0});
  CHECK(status::to_string(status::not_reset) == "not_reset");
  CHECK(status::to_string(status::ok) == "ok");
  CHECK(status::to_string(status::e1_floor | status::filter_active) == "e1_floor|filter_active");
}

TEST_CASE("robustness: too_many_obstacles gives the zero command") {
  ControllerParams p;
  p.max_obstacles = 3;
  Fixture f(p);
  std::vector<Obstacle> obs(4, make_obstacle(Vec2(40, 5)));
  const std::array<double, 4> eta = f.ctrl.eta();
  Command c = f.ctrl.step(0.0, f.pose, f.ref, obs, 1e-3);
  CHECK(c.status == status::too_many_obstacles);
  CHECK(c.u == 0.0);
  CHECK(c.w == 0.0);
  CHECK(f.ctrl.eta() == eta);
  obs.pop_back();
  c = f.ctrl.step(0.0, f.pose, f.ref, obs, 1e-3);
  CHECK((c.status & status::zero_command) == 0u);
  CHECK(c.u != 0.0);
}

TEST_CASE("robustness: NaN / inf in every input field gives invalid_input and the zero command") {
  const double bad_values[] = {kNaN, kInf, -kInf};
  int cases = 0;
  for (double bad : bad_values) {
    CAPTURE(bad);
    // Each mutator corrupts one field of (t, pose, reference, obstacle, dt).
    struct Input {
      double t = 1.0, dt = 1e-3;
      Pose pose{-9.5, -7.8, 1.5};
      ReferenceSample ref = Sinusoid{}.sample(1.0);
      std::vector<Obstacle> obs{make_obstacle(Vec2(40, 5)), make_obstacle(Vec2(70, -10), Vec2(0.1, 0))};
    };
    const std::vector<std::pair<std::string, std::function<void(Input&)>>> mutators = {
        {"t", [&](Input& in) { in.t = bad; }},
        {"dt", [&](Input& in) { in.dt = bad; }},
        {"pose.x", [&](Input& in) { in.pose.x = bad; }},
        {"pose.y", [&](Input& in) { in.pose.y = bad; }},
        {"pose.phi", [&](Input& in) { in.pose.phi = bad; }},
        {"ref.position.x", [&](Input& in) { in.ref.position.x() = bad; }},
        {"ref.position.y", [&](Input& in) { in.ref.position.y() = bad; }},
        {"ref.velocity.x", [&](Input& in) { in.ref.velocity.x() = bad; }},
        {"ref.velocity.y", [&](Input& in) { in.ref.velocity.y() = bad; }},
        {"obstacle.position.x", [&](Input& in) { in.obs[1].position.x() = bad; }},
        {"obstacle.position.y", [&](Input& in) { in.obs[1].position.y() = bad; }},
        {"obstacle.velocity.x", [&](Input& in) { in.obs[1].velocity.x() = bad; }},
        {"obstacle.velocity.y", [&](Input& in) { in.obs[1].velocity.y() = bad; }},
        {"obstacle.radius", [&](Input& in) { in.obs[1].radius = bad; }},
        {"obstacle.margin", [&](Input& in) { in.obs[1].margin = bad; }},
        {"obstacle.beta", [&](Input& in) { in.obs[1].beta = bad; }},
    };
    for (const auto& entry : mutators) {
      const auto& name = entry.first;  // not a structured binding: CAPTURE's lambda (clang, C++17)
      const auto& mutate = entry.second;
      CAPTURE(name);
      Fixture f;
      f.ctrl.set_eta({0.5, 0.25, 0.125, 0.0625});
      Input in;
      mutate(in);
      const Command c = f.ctrl.step(in.t, in.pose, in.ref, in.obs, in.dt);
      CHECK((c.status & status::invalid_input) != 0u);
      CHECK(c.u == 0.0);
      CHECK(c.w == 0.0);
      CHECK(f.ctrl.eta() == std::array<double, 4>{0.5, 0.25, 0.125, 0.0625});  // state untouched
      CHECK(f.ctrl.diagnostics().u == 0.0);
      CHECK(f.ctrl.diagnostics().w == 0.0);
      // The next valid step is the same as on a controller that never saw the bad input.
      Fixture clean;
      clean.ctrl.set_eta({0.5, 0.25, 0.125, 0.0625});
      Input good;
      const Command a = f.ctrl.step(good.t, good.pose, good.ref, good.obs, good.dt);
      const Command b = clean.ctrl.step(good.t, good.pose, good.ref, good.obs, good.dt);
      CHECK(a.u == b.u);
      CHECK(a.w == b.w);
      CHECK(a.status == b.status);
      ++cases;
    }
  }
  CHECK(cases == 48);
  // Out-of-range (finite) inputs: dt <= 0, t < t0, radius <= 0, margin < 0, beta < 0.
  Fixture f;
  const std::vector<Obstacle>& obs = f.obs;
  CHECK(f.ctrl.step(1.0, f.pose, f.ref, obs, 0.0).status == status::invalid_input);
  CHECK(f.ctrl.step(1.0, f.pose, f.ref, obs, -1e-3).status == status::invalid_input);
  CHECK(f.ctrl.step(-1.0, f.pose, f.ref, obs, 1e-3).status == status::invalid_input);
  for (int k = 0; k < 3; ++k) {
    std::vector<Obstacle> o = obs;
    if (k == 0) o[0].radius = 0.0;
    if (k == 1) o[0].margin = -0.1;
    if (k == 2) o[0].beta = -1.0;
    const Command c = f.ctrl.step(1.0, f.pose, f.ref, o, 1e-3);
    CHECK(c.status == status::invalid_input);
    CHECK(c.u == 0.0);
    CHECK(c.w == 0.0);
  }
}

TEST_CASE("robustness: random and extreme inputs never give a non-finite command; eta >= 0 and bounded") {
  auto g = st_test::rng(401);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t zero_cmds = 0, floors = 0, singular = 0, violations = 0, infeasible = 0, numerical = 0;
  std::array<ControllerParams, 4> presets;
  presets[1].u_max = 2.0;
  presets[1].w_max = 1.5;
  presets[1].surge_law = SurgeLaw::previous_u;
  presets[1].tau_combination = TauCombination::max;
  presets[2].method = Method::inflexible;
  presets[2].max_obstacles = 4;
  presets[3].method = Method::no_filter;
  presets[3].tau_scale = {2.0, 0.0, 0.5, 1.0};
  presets[3].tau_max = 1e3;
  std::vector<Controller> ctrls;
  for (const ControllerParams& p : presets) {
    ctrls.emplace_back(p);
    ctrls.back().reset(0.0, Pose{-10.0, -8.0, kPi / 2}, Sinusoid{}.sample(0.0));
  }
  std::vector<Obstacle> obs;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t which = i % ctrls.size();
    Controller& c = ctrls[which];
    const ControllerParams& P = presets[which];
    // Random state: sometimes near-normal, sometimes extreme.
    const bool extreme = st_test::coin(g, 0.5);
    Pose pose;
    ReferenceSample ref;
    if (extreme) {
      pose = Pose{random_extreme(g), random_extreme(g), random_extreme(g)};
      ref.position = Vec2(random_extreme(g), random_extreme(g));
      ref.velocity = Vec2(random_extreme(g), random_extreme(g));
    } else {
      pose = Pose{uniform(g, -50, 50), uniform(g, -50, 50), uniform(g, -20, 20)};
      const double e1 = std::exp(uniform(g, std::log(1e-9), std::log(50.0)));
      const double a = uniform(g, -kPi, kPi);
      ref.position = pose.position() + e1 * Vec2(std::cos(a), std::sin(a));
      ref.velocity = Vec2(uniform(g, -3, 3), uniform(g, -3, 3));
      if (st_test::coin(g, 0.05)) ref.position = pose.position();  // e1 = 0 exactly
    }
    obs.clear();
    const int m = st_test::uniform_int(g, 0, 5);
    for (int k = 0; k < m; ++k) {
      Obstacle o;
      const int kind = st_test::uniform_int(g, 0, 3);
      if (kind == 0) o.position = pose.position();  // the robot at the centre
      else if (kind == 1) o.position = pose.position() + Vec2(uniform(g, -2, 2), uniform(g, -2, 2));  // inside
      else if (kind == 2 && extreme) o.position = Vec2(random_extreme(g), random_extreme(g));
      else o.position = pose.position() + Vec2(uniform(g, -10, 10), uniform(g, -10, 10));
      if (st_test::coin(g)) o.velocity = Vec2::Zero();
      else if (extreme) o.velocity = Vec2(random_extreme(g), random_extreme(g));
      else o.velocity = Vec2(uniform(g, -10, 10), uniform(g, -10, 10));
      o.radius = std::exp(uniform(g, std::log(1e-6), std::log(10.0)));
      o.margin = st_test::coin(g, 0.2) ? 0.0 : uniform(g, 0.0, 3.0);
      o.beta = st_test::coin(g, 0.2) ? 0.0 : uniform(g, 0.0, 10.0);
      obs.push_back(o);
    }
    double t = uniform(g, 0.0, 1e3);
    if (extreme && st_test::coin(g, 0.1)) t = 1e300;
    double dt;
    switch (st_test::uniform_int(g, 0, 3)) {
      case 0: dt = 1e-9; break;
      case 1: dt = 10.0; break;
      default: dt = std::exp(uniform(g, std::log(1e-9), std::log(10.0)));
    }
    if (st_test::coin(g, 0.1)) c.set_eta({uniform(g, 0, 1e3), 0.0, uniform(g, 0, 10), uniform(g, 0, 1e6)});
    const std::array<double, 4> eta_before = c.eta();
    const Command cmd = c.step(t, pose, ref, obs, dt);
    const Diagnostics& d = c.diagnostics();
    const auto ctx = [&] {
      return "preset " + std::to_string(which) + " pose (" + std::to_string(pose.x) + "," + std::to_string(pose.y) +
             "," + std::to_string(pose.phi) + ") ref (" + std::to_string(ref.position.x()) + "," +
             std::to_string(ref.position.y()) + ") t=" + std::to_string(t) + " dt=" + std::to_string(dt) +
             " n_obs=" + std::to_string(obs.size()) + " status " + status::to_string(cmd.status);
    };
    ST_LOOP_CHECK(fails, std::isfinite(cmd.u) && std::isfinite(cmd.w), ctx());
    ST_LOOP_CHECK(fails, cmd.status == d.status, ctx());
    ST_LOOP_CHECK(fails, (cmd.status & ~status::all_bits) == 0u, ctx());
    if (P.method != Method::safe)  // the deadlock escape is the safe law's
      ST_LOOP_CHECK(fails, (cmd.status & status::escape) == 0u, ctx());
    ST_LOOP_CHECK(fails, std::abs(cmd.u) <= P.u_max && std::abs(cmd.w) <= P.w_max, ctx());
    if (cmd.status & status::zero_command) {
      ++zero_cmds;
      ST_LOOP_CHECK(fails, cmd.u == 0.0 && cmd.w == 0.0, ctx());
      ST_LOOP_CHECK(fails, c.eta() == eta_before, "zero command must not advance eta " << ctx());
    }
    // Finite inputs of physical size must never hit the numerical-failure fallback; absurd ones
    // (1e300 m, 1e300 m/s) may, and then get the zero command like any other zero_command bit.
    if (cmd.status & status::numerical_failure) {
      ++numerical;
      ST_LOOP_CHECK(fails, extreme, "numerical_failure for physical-size input " << ctx());
    }
    if (cmd.status & status::too_many_obstacles) ST_LOOP_CHECK(fails, obs.size() > P.max_obstacles, ctx());
    if (obs.size() > P.max_obstacles) ST_LOOP_CHECK(fails, (cmd.status & status::too_many_obstacles) != 0u, ctx());
    if ((cmd.status & status::zero_command) == 0) {
      const double e1 = std::hypot(ref.position.x() - pose.x, ref.position.y() - pose.y);
      ST_LOOP_CHECK(fails, ((cmd.status & status::e1_floor) != 0) == (e1 < P.e1_min), "e1_floor " << ctx());
      if (cmd.status & status::e1_floor) ++floors;
      if (cmd.status & status::e2_singular) ++singular;
      if (P.surge_law == SurgeLaw::exact)
        ST_LOOP_CHECK(fails, ((cmd.status & status::e2_singular) != 0) == (std::abs(std::cos(d.err[1].e)) < P.cos_e2_min),
                      "e2_singular " << ctx());
      ST_LOOP_CHECK(fails, std::isfinite(d.u_star) && std::isfinite(d.w_star), ctx());
      const bool sat = d.err[0].transform.saturated || d.err[1].transform.saturated;
      ST_LOOP_CHECK(fails, ((cmd.status & status::bound_violation) != 0) == sat, "bound_violation " << ctx());
      if (sat) ++violations;
      if (cmd.status & status::filter_infeasible) ++infeasible;
      if (cmd.status & status::u_saturated) ST_LOOP_CHECK(fails, std::abs(cmd.u) == P.u_max, ctx());
      // eta: each component moves towards tau / kappa without overshoot, never negative.
      const std::array<double, 4> eta = c.eta();
      for (std::size_t j = 0; j < 4; ++j) {
        const ErrorSignals& s = d.err[j / 2];
        const double kappa = j < 2 ? P.kappa_1 : P.kappa_2;
        const double target = (P.method == Method::inflexible) ? eta_before[j] : (j % 2 == 0 ? s.tau_r : s.tau_l) / kappa;
        ST_LOOP_CHECK(fails, std::isfinite(eta[j]) && eta[j] >= 0.0, "eta " << j << "=" << eta[j] << " " << ctx());
        ST_LOOP_CHECK(fails, eta[j] <= std::max(eta_before[j], target) * (1 + 1e-12) &&
                                 eta[j] >= std::min(eta_before[j], target) * (1 - 1e-12),
                      "eta " << j << " " << eta_before[j] << " -> " << eta[j] << " target " << target << " " << ctx());
        // Lemma 1: bounded by the largest input.
        const double tau_bound = P.tau_max * 5 * 2.0 / kappa;
        ST_LOOP_CHECK(fails, eta[j] <= std::max(1e6, tau_bound) * (1 + 1e-12), ctx());
      }
    }
  }
  INFO("zero commands " << zero_cmds << ", e1 floors " << floors << ", e2 singular " << singular
                        << ", bound violations " << violations << ", infeasible " << infeasible
                        << ", numerical failures " << numerical);
  CHECK(fails == 0);
  // The random inputs do reach the singular cases.
  CHECK(floors > 0);
  CHECK(singular > 0);
  CHECK(violations > 0);
  CHECK(infeasible > 0);
  CHECK(zero_cmds > 0);
}

TEST_CASE("robustness: singular geometry with finite inputs") {
  SUBCASE("e1 = 0 and e1 -> 0: phi_d held, e1_floor, finite command") {
    Fixture f;
    const Command first = f.ctrl.step(0.0, f.pose, f.ref, f.obs, 1e-3);
    const double phi_d = f.ctrl.diagnostics().phi_d;
    CHECK((first.status & status::e1_floor) == 0u);
    for (double e1 : {0.0, 1e-300, 1e-12, 0.9e-6}) {
      CAPTURE(e1);
      ReferenceSample r = f.ref;
      r.position = f.pose.position() + Vec2(e1, 0.0);
      const Command c = f.ctrl.step(1e-3, f.pose, r, f.obs, 1e-3);
      CHECK((c.status & status::e1_floor) != 0u);
      CHECK(std::isfinite(c.u));
      CHECK(std::isfinite(c.w));
      CHECK(f.ctrl.diagnostics().phi_d == phi_d);  // held at its last well-defined value
    }
  }
  SUBCASE("e2 near +-pi/2 and beyond: e2_singular iff |cos e2| < cos_e2_min, u* bounded") {
    int singular = 0;
    for (double e2 : {kPi / 2 - 1e-4, kPi / 2, kPi / 2 + 1e-3, -kPi / 2, -kPi / 2 + 5e-4, 1.5, 2.0, kPi, -3.0}) {
      CAPTURE(e2);
      Fixture f;
      Pose p = f.pose;
      const double phi_d = std::atan2(f.ref.position.y() - p.y, f.ref.position.x() - p.x);
      p.phi = phi_d - e2;
      const Command c = f.ctrl.step(0.0, p, f.ref, f.obs, 1e-3);
      const Diagnostics& d = f.ctrl.diagnostics();
      CHECK(std::isfinite(c.u));
      CHECK(std::isfinite(c.w));
      const double ce = std::cos(d.err[1].e);
      const bool flagged = (c.status & status::e2_singular) != 0u;
      CHECK(flagged == (std::abs(ce) < f.params.cos_e2_min));
      CHECK(std::abs(d.u_star) <= std::abs(d.a_surge) / f.params.cos_e2_min * (1 + 1e-12));
      if (!flagged) CHECK(d.u_star == doctest::Approx(d.a_surge / ce).epsilon(1e-12));  // exact law
      singular += flagged;
    }
    CHECK(singular == 5);
  }
  SUBCASE("errors outside their bands: saturated, finite, eta jumps to its equilibrium") {
    Fixture f;
    ReferenceSample r = f.ref;
    r.position = f.pose.position() + Vec2(0.0, 100.0);  // e1 = 100, far outside (4.7, 20.3)
    std::vector<Obstacle> near{make_obstacle(f.pose.position() + Vec2(3.0, 0.0))};
    const Command c = f.ctrl.step(0.0, f.pose, r, near, 1e-3);
    const Diagnostics& d = f.ctrl.diagnostics();
    CHECK((c.status & status::bound_violation) != 0u);
    CHECK(d.err[0].transform.saturated);
    CHECK(std::isfinite(d.err[0].transform.zeta));
    CHECK(std::abs(d.err[0].transform.q) == f.params.q_max);
    CHECK(std::isfinite(c.u));
    CHECK(std::isfinite(c.w));
    CHECK(d.tau > 0.0);
    // e1 above its band: c_l = S / (ebar_r - e) < 0 is replaced by +inf, so eta_1l jumps to its
    // equilibrium tau / kappa; c_r = S / (e + ebar_l) stays finite and positive.
    CHECK(d.err[0].gain_l == kInf);
    CHECK(d.err[0].gain_r > 0.0);
    CHECK(std::isfinite(d.err[0].gain_r));
    CHECK(f.ctrl.eta()[1] == doctest::Approx(d.err[0].tau_l / f.params.kappa_1));
    CHECK(f.ctrl.eta()[0] == doctest::Approx(eta_step_exact(0.0, d.err[0].gain_r, f.params.kappa_1, d.err[0].tau_r, 1e-3)));
    // Transform saturation keeps the signs Lam > 0, Lam_r < 0 < Lam_l and finite values.
    for (double e : {-1e300, -5.0, -1.0, 1.0, 5.0, 1e300}) {
      const Transformed tr = transform_error(e, 1.0, 1.0);
      CHECK(tr.saturated);
      CHECK(std::isfinite(tr.zeta));
      CHECK(tr.lam > 0.0);
      CHECK(tr.lam_r < 0.0);
      CHECK(tr.lam_l > 0.0);
    }
    const Transformed empty = transform_error(0.0, 1.0, -1.0);  // S = 0
    CHECK(empty.saturated);
    CHECK(std::isfinite(empty.lam));
    const Transformed nan = transform_error(kNaN, 1.0, 1.0);
    CHECK(nan.saturated);
    CHECK(std::isfinite(nan.zeta));
  }
  SUBCASE("obstacles at and inside the robot: finite, unsafe reported") {
    Fixture f;
    std::vector<Obstacle> inside{make_obstacle(f.pose.position()), make_obstacle(f.pose.position() + Vec2(0.5, 0.2))};
    const Command c = f.ctrl.step(0.0, f.pose, f.ref, inside, 1e-3);
    const Diagnostics& d = f.ctrl.diagnostics();
    CHECK(std::isfinite(c.u));
    CHECK(std::isfinite(c.w));
    CHECK(d.h[0] < 0.0);
    CHECK(d.h[1] < 0.0);
    CHECK(d.tau_o[0] == f.params.tau_max);
    CHECK(d.tau_o[1] == f.params.tau_max);
    CHECK(d.distance[0] == 0.0);
    // reset() reports (does not reject) a start outside a safe set.
    Controller c2{ControllerParams{}};
    const ResetReport rep = c2.reset(0.0, f.pose, f.ref, inside);
    CHECK_FALSE(rep.in_safe_sets);
    CHECK(rep.first_unsafe == 0);
    CHECK(rep.min_h < 0.0);
  }
  SUBCASE("A = 0 with b < 0 in the controller: heading straight at an obstacle too close") {
    Pose p{0.0, 0.0, 0.0};
    ReferenceSample r;
    r.position = Vec2(15.0, 0.5);  // e1 inside its band, e2 small
    ControllerParams pp;
    pp.perf_2 = PerformanceParams{1.0, 0.1, 0.2, 0.6, 1.0};  // e2(t0) ~ 0.03 inside (0, 1.5)
    Controller c3(pp);
    c3.reset(0.0, p, r);
    std::vector<Obstacle> ahead{make_obstacle(Vec2(4.0, 0.0), Vec2::Zero(), 1.5, 2.0, 1.0)};
    const Command cmd = c3.step(0.0, p, r, ahead, 1e-3);
    const Diagnostics& d = c3.diagnostics();
    CHECK(d.a[0] == doctest::Approx(0.0).epsilon(1e-12));
    CHECK(d.b[0] < 0.0);
    CHECK((cmd.status & status::filter_infeasible) != 0u);
    CHECK(std::isfinite(cmd.w));
  }
}

TEST_CASE("robustness: eta >= 0 and bounded for any dt (exact step and the controller)") {
  auto g = st_test::rng(402);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double eta = st_test::coin(g, 0.3) ? 0.0 : std::exp(uniform(g, std::log(1e-12), std::log(1e6)));
    const double c = st_test::coin(g, 0.1) ? kInf : std::exp(uniform(g, std::log(1e-6), std::log(1e12)));
    const double kappa = std::exp(uniform(g, std::log(1e-3), std::log(1e3)));
    const double tau = st_test::coin(g, 0.3) ? 0.0 : std::exp(uniform(g, std::log(1e-12), std::log(1e6)));
    const double dts[] = {1e-9, 10.0, std::exp(uniform(g, std::log(1e-12), std::log(1e6)))};
    for (double dt : dts) {
      const double next = eta_step_exact(eta, c, kappa, tau, dt);
      const double target = tau / kappa;
      ST_LOOP_CHECK(fails, std::isfinite(next) && next >= 0.0, "eta " << next);
      ST_LOOP_CHECK(fails, next <= std::max(eta, target) * (1 + 1e-13) && next >= std::min(eta, target) * (1 - 1e-13),
                    "eta " << eta << " -> " << next << " target " << target);
      eta = next;
    }
  }
  CHECK(fails == 0);
  // Controller: long runs parked next to obstacles with dt = 10 and dt = 1e-9.
  for (double dt : {10.0, 1e-9, 0.37}) {
    CAPTURE(dt);
    Fixture f;
    std::vector<Obstacle> near{make_obstacle(f.pose.position() + Vec2(2.0, 0.0)),
                               make_obstacle(f.pose.position() + Vec2(0.0, 1.0))};
    double t = 0.0;
    for (int k = 0; k < 2000; ++k) {
      const Command c = f.ctrl.step(t, f.pose, f.ref, near, dt);
      REQUIRE(std::isfinite(c.u));
      REQUIRE(std::isfinite(c.w));
      t += dt;
      for (double e : f.ctrl.eta()) {
        REQUIRE(std::isfinite(e));
        REQUIRE(e >= 0.0);
        REQUIRE(e <= 2 * f.params.tau_max / std::min(f.params.kappa_1, f.params.kappa_2) * (1 + 1e-12));
      }
    }
  }
}

TEST_CASE("robustness: invalid ControllerParams are rejected naming the parameter and its value") {
  using Mut = std::function<void(ControllerParams&)>;
  struct Case {
    std::string name, value;
    Mut mutate;
  };
  std::vector<Case> cases;
  for (int which = 1; which <= 2; ++which) {
    const std::string pre = "perf_" + std::to_string(which);
    auto perf = [which](ControllerParams& p) -> PerformanceParams& { return which == 1 ? p.perf_1 : p.perf_2; };
    cases.push_back({pre + ".rho_inf", "-1", [=](ControllerParams& p) { perf(p).rho_inf = -1.0; }});
    cases.push_back({pre + ".rho_inf", "nan", [=](ControllerParams& p) { perf(p).rho_inf = kNaN; }});
    cases.push_back({pre + ".rho_inf", "inf", [=](ControllerParams& p) { perf(p).rho_inf = kInf; }});
    cases.push_back({pre + ".rho_0", "0.05", [=](ControllerParams& p) { perf(p).rho_inf = 0.1; perf(p).rho_0 = 0.05; }});
    cases.push_back({pre + ".rho_0", "0.1", [=](ControllerParams& p) { perf(p).rho_inf = 0.1; perf(p).rho_0 = 0.1; }});
    cases.push_back({pre + ".rho_0", "nan", [=](ControllerParams& p) { perf(p).rho_0 = kNaN; }});
    cases.push_back({pre + ".rho_0", "inf", [=](ControllerParams& p) { perf(p).rho_0 = kInf; }});
    cases.push_back({pre + ".mu", "0", [=](ControllerParams& p) { perf(p).mu = 0.0; }});
    cases.push_back({pre + ".mu", "-0.2", [=](ControllerParams& p) { perf(p).mu = -0.2; }});
    cases.push_back({pre + ".mu", "nan", [=](ControllerParams& p) { perf(p).mu = kNaN; }});
    cases.push_back({pre + ".mu", "inf", [=](ControllerParams& p) { perf(p).mu = kInf; }});
    cases.push_back({pre + ".delta_r", "1.5", [=](ControllerParams& p) { perf(p).delta_r = 1.5; }});
    cases.push_back({pre + ".delta_r", "-0.1", [=](ControllerParams& p) { perf(p).delta_r = -0.1; }});
    cases.push_back({pre + ".delta_r", "nan", [=](ControllerParams& p) { perf(p).delta_r = kNaN; }});
    cases.push_back({pre + ".delta_l", "1.5", [=](ControllerParams& p) { perf(p).delta_l = 1.5; }});
    cases.push_back({pre + ".delta_l", "nan", [=](ControllerParams& p) { perf(p).delta_l = kNaN; }});
    cases.push_back({pre + ".delta_r + delta_l", "0", [=](ControllerParams& p) { perf(p).delta_r = 0; perf(p).delta_l = 0; }});
  }
  auto positive = [&](const std::string& name, std::function<double&(ControllerParams&)> field, bool inf_ok) {
    cases.push_back({name, "0", [=](ControllerParams& p) { field(p) = 0.0; }});
    cases.push_back({name, "-1", [=](ControllerParams& p) { field(p) = -1.0; }});
    cases.push_back({name, "nan", [=](ControllerParams& p) { field(p) = kNaN; }});
    if (!inf_ok) cases.push_back({name, "inf", [=](ControllerParams& p) { field(p) = kInf; }});
  };
  positive("kappa_1", [](ControllerParams& p) -> double& { return p.kappa_1; }, false);
  positive("kappa_2", [](ControllerParams& p) -> double& { return p.kappa_2; }, false);
  positive("l_1", [](ControllerParams& p) -> double& { return p.l_1; }, false);
  positive("l_2", [](ControllerParams& p) -> double& { return p.l_2; }, false);
  positive("tau_max", [](ControllerParams& p) -> double& { return p.tau_max; }, false);
  positive("alpha", [](ControllerParams& p) -> double& { return p.alpha; }, false);
  positive("e1_min", [](ControllerParams& p) -> double& { return p.e1_min; }, false);
  positive("u_max", [](ControllerParams& p) -> double& { return p.u_max; }, true);
  positive("w_max", [](ControllerParams& p) -> double& { return p.w_max; }, true);
  cases.push_back({"iota", "1", [](ControllerParams& p) { p.iota = 1.0; }});
  cases.push_back({"iota", "0.5", [](ControllerParams& p) { p.iota = 0.5; }});
  cases.push_back({"iota", "nan", [](ControllerParams& p) { p.iota = kNaN; }});
  cases.push_back({"iota", "inf", [](ControllerParams& p) { p.iota = kInf; }});
  const char* bounds[4] = {"tau_scale[1r]", "tau_scale[1l]", "tau_scale[2r]", "tau_scale[2l]"};
  for (std::size_t k = 0; k < 4; ++k) {
    cases.push_back({bounds[k], "-1", [k](ControllerParams& p) { p.tau_scale[k] = -1.0; }});
    cases.push_back({bounds[k], "nan", [k](ControllerParams& p) { p.tau_scale[k] = kNaN; }});
    cases.push_back({bounds[k], "inf", [k](ControllerParams& p) { p.tau_scale[k] = kInf; }});
  }
  cases.push_back({"cos_e2_min", "0", [](ControllerParams& p) { p.cos_e2_min = 0.0; }});
  cases.push_back({"cos_e2_min", "1", [](ControllerParams& p) { p.cos_e2_min = 1.0; }});
  cases.push_back({"cos_e2_min", "-0.5", [](ControllerParams& p) { p.cos_e2_min = -0.5; }});
  cases.push_back({"cos_e2_min", "nan", [](ControllerParams& p) { p.cos_e2_min = kNaN; }});
  cases.push_back({"q_max", "1", [](ControllerParams& p) { p.q_max = 1.0; }});
  cases.push_back({"q_max", "0", [](ControllerParams& p) { p.q_max = 0.0; }});
  cases.push_back({"q_max", "nan", [](ControllerParams& p) { p.q_max = kNaN; }});
  cases.push_back({"max_obstacles", "0", [](ControllerParams& p) { p.max_obstacles = 0; }});
  cases.push_back({"max_obstacles", "2000000", [](ControllerParams& p) { p.max_obstacles = 2000000; }});
  cases.push_back({"surge_law", "5", [](ControllerParams& p) { p.surge_law = static_cast<SurgeLaw>(5); }});
  cases.push_back({"method", "9", [](ControllerParams& p) { p.method = static_cast<Method>(9); }});
  cases.push_back({"tau_combination", "7", [](ControllerParams& p) { p.tau_combination = static_cast<TauCombination>(7); }});

  for (const Case& c : cases) {
    ControllerParams p;
    c.mutate(p);
    expect_invalid([&] { validate(p); }, {c.name, "= " + c.value}, "validate: " + c.name + " = " + c.value);
    expect_invalid([&] { Controller ctrl(p); }, {c.name, c.value}, "Controller: " + c.name + " = " + c.value);
  }
  CHECK(cases.size() > 90);
  // Boundary values that are valid.
  ControllerParams ok;
  ok.perf_1.delta_r = 0.0;
  ok.perf_1.delta_l = 1.0;
  ok.perf_1.rho_inf = 0.0;
  ok.u_max = kInf;
  ok.w_max = kInf;
  ok.max_obstacles = 1;
  ok.tau_scale = {0.0, 0.0, 0.0, 0.0};
  CHECK_NOTHROW(validate(ok));
  ok.max_obstacles = 1000000;
  ok.cos_e2_min = 0.999;
  CHECK_NOTHROW(validate(ok));
  CHECK_NOTHROW(validate(ControllerParams{}));
}

TEST_CASE("robustness: reset() and set_eta() reject bad initial states naming e1 / e2") {
  const ControllerParams P;
  const ReferenceSample ref = Sinusoid{}.sample(0.0);
  // e1(t0) must be in ((1 - 0.6) 13 - 0.5, (1 + 0.6) 13 - 0.5) = (4.7, 20.3).
  {
    Controller c(P);
    expect_invalid([&] { c.reset(0.0, Pose{-3.0, 0.0, 0.3}, ref); }, {"e1", "3", "4.7", "20.3"}, "e1 below band");
    expect_invalid([&] { c.reset(0.0, Pose{-25.0, 0.0, 0.3}, ref); }, {"e1", "25", "20.3"}, "e1 above band");
    CHECK_FALSE(c.is_reset());
  }
  // e2(t0) = 0.1 is outside (0.3, 1.5) (s = +1).
  {
    Controller c(P);
    expect_invalid([&] { c.reset(0.0, Pose{-10.0, 0.0, -0.1}, ref); }, {"e2", "0.1", "0.3", "1.5"}, "e2 in the gap");
    expect_invalid([&] { c.reset(0.0, Pose{-10.0, 0.0, 1.7}, ref); }, {"e2", "-1.7"}, "e2 below");
  }
  {
    Controller c(P);
    expect_invalid([&] { c.reset(0.0, Pose{0.0, 0.0, 0.0}, ref); }, {"e1", "e1_min"}, "e1 = 0");
    expect_invalid([&] { c.reset(kNaN, Pose{-10, -8, kPi / 2}, ref); }, {"t0"}, "t0 NaN");
    expect_invalid([&] { c.reset(0.0, Pose{kNaN, -8, kPi / 2}, ref); }, {"pose"}, "pose NaN");
    ReferenceSample bad = ref;
    bad.velocity.x() = kInf;
    expect_invalid([&] { c.reset(0.0, Pose{-10, -8, kPi / 2}, bad); }, {"reference"}, "reference inf");
    std::vector<Obstacle> obs{make_obstacle(Vec2(40, 5)), make_obstacle(Vec2(70, -10), Vec2::Zero(), -1.0)};
    expect_invalid([&] { c.reset(0.0, Pose{-10, -8, kPi / 2}, ref, obs); }, {"radius", "-1", "obstacle 1"}, "obstacle");
    obs[1] = make_obstacle(Vec2(70, -10), Vec2::Zero(), 1.0, -0.5);
    expect_invalid([&] { c.reset(0.0, Pose{-10, -8, kPi / 2}, ref, obs); }, {"margin", "-0.5"}, "margin");
    obs[1] = make_obstacle(Vec2(70, -10), Vec2::Zero(), 1.0, 0.5, kNaN);
    expect_invalid([&] { c.reset(0.0, Pose{-10, -8, kPi / 2}, ref, obs); }, {"beta"}, "beta");
    CHECK_FALSE(c.is_reset());
    CHECK_NOTHROW(c.reset(0.0, Pose{-10, -8, kPi / 2}, ref));
    CHECK(c.is_reset());
    expect_invalid([&] { c.set_eta({0.0, 0.0, -1.0, 0.0}); }, {"eta[2]", "-1"}, "set_eta negative");
    expect_invalid([&] { c.set_eta({kNaN, 0.0, 0.0, 0.0}); }, {"eta[0]", "nan"}, "set_eta NaN");
    expect_invalid([&] { c.set_eta({0.0, kInf, 0.0, 0.0}); }, {"eta[1]", "inf"}, "set_eta inf");
  }
  CHECK(obstacle_error(make_obstacle(Vec2(1, 2))).empty());
}

TEST_CASE("robustness: SampledTrajectory, wheels and simulate() reject bad input") {
  using V = std::vector<Vec2>;
  const V p2{Vec2(0, 0), Vec2(1, 1)}, v2{Vec2(0, 0), Vec2(0, 0)};
  expect_invalid([&] { SampledTrajectory({0.0}, {Vec2(0, 0)}, {Vec2(0, 0)}); }, {"times", "1", "at least 2"}, "one sample");
  expect_invalid([&] { SampledTrajectory({}, {}, {}); }, {"times", "0"}, "empty");
  expect_invalid([&] { SampledTrajectory({0.0, 1.0}, {Vec2(0, 0)}, v2); }, {"positions (1)", "times (2)"}, "positions size");
  expect_invalid([&] { SampledTrajectory({0.0, 1.0}, p2, {Vec2(0, 0)}); }, {"velocities (1)"}, "velocities size");
  expect_invalid([&] { SampledTrajectory({0.0, 0.0}, p2, v2); }, {"times[1]", "times[0]"}, "equal times");
  expect_invalid([&] { SampledTrajectory({1.0, 0.5}, p2, v2); }, {"times[1] = 0.5"}, "decreasing times");
  expect_invalid([&] { SampledTrajectory({0.0, kNaN}, p2, v2); }, {"sample 1", "not finite"}, "NaN time");
  expect_invalid([&] { SampledTrajectory({0.0, 1.0}, V{Vec2(kNaN, 0), Vec2(1, 1)}, v2); }, {"sample 0"}, "NaN position");
  expect_invalid([&] { SampledTrajectory({0.0, 1.0}, p2, V{Vec2(0, 0), Vec2(0, kInf)}); }, {"sample 1"}, "inf velocity");
  CHECK_NOTHROW(SampledTrajectory({0.0, 1.0}, p2, v2));
  CHECK(SampledTrajectory().sample(1.0).position == Vec2::Zero());  // empty: a defined value

  CHECK_NOTHROW(MecanumWheels{}.validate());
  CHECK_NOTHROW(DifferentialWheels{}.validate());
  expect_invalid([] { MecanumWheels{0.0, 0.1, 0.03, kInf}.validate(); }, {"MecanumWheels.lx", "0"}, "lx");
  expect_invalid([] { MecanumWheels{0.1, -1.0, 0.03, kInf}.validate(); }, {"MecanumWheels.ly", "-1"}, "ly");
  expect_invalid([] { MecanumWheels{0.1, 0.1, kNaN, kInf}.validate(); }, {"MecanumWheels.radius", "nan"}, "radius");
  expect_invalid([] { MecanumWheels{0.1, 0.1, 0.03, 0.0}.validate(); }, {"MecanumWheels.max_wheel_speed", "0"}, "max");
  expect_invalid([] { MecanumWheels{kInf, 0.1, 0.03, kInf}.validate(); }, {"MecanumWheels.lx", "inf"}, "lx inf");
  expect_invalid([] { DifferentialWheels{0.0, 0.05, kInf}.validate(); }, {"DifferentialWheels.track_width", "0"}, "track");
  expect_invalid([] { DifferentialWheels{0.3, -0.05, kInf}.validate(); }, {"DifferentialWheels.radius", "-0.05"}, "radius");
  expect_invalid([] { DifferentialWheels{0.3, 0.05, kNaN}.validate(); }, {"DifferentialWheels.max_wheel_speed", "nan"}, "max");

  const ControllerParams P;
  const Trajectory ref{Sinusoid{}};
  const Pose start{-10.0, -8.0, kPi / 2};
  const std::vector<Obstacle> none;
  auto sim = [&](const SimulationOptions& o) { return [&, o] { simulate(P, ref, none, start, o); }; };
  SimulationOptions o;
  o.dt = 0.0;
  expect_invalid(sim(o), {"dt", "0"}, "dt = 0");
  o.dt = kNaN;
  expect_invalid(sim(o), {"dt", "nan"}, "dt NaN");
  o = SimulationOptions{};
  o.t_final = 0.0;
  expect_invalid(sim(o), {"t_final", "0"}, "t_final = t0");
  o.t_final = kInf;
  expect_invalid(sim(o), {"t_final", "inf"}, "t_final inf");
  o = SimulationOptions{};
  o.t0 = kNaN;
  expect_invalid(sim(o), {"t0", "nan"}, "t0 NaN");
  o = SimulationOptions{};
  o.substeps = 0;
  expect_invalid(sim(o), {"substeps", "0"}, "substeps");
  o = SimulationOptions{};
  o.record_every = 0;
  expect_invalid(sim(o), {"record_every", "0"}, "record_every");
  o = SimulationOptions{};
  o.t_final = 1e9;
  o.dt = 1e-3;
  expect_invalid(sim(o), {"steps"}, "too many steps");
  o = SimulationOptions{};
  o.t_final = 1.0;
  std::vector<Obstacle> bad{make_obstacle(Vec2(40, 5), Vec2::Zero(), 0.0)};
  expect_invalid([&] { simulate(P, ref, bad, start, o); }, {"radius", "obstacle 0"}, "bad obstacle");
  expect_invalid([&] { simulate(P, ref, none, Pose{-1.0, 0.0, 0.0}, o); }, {"e1"}, "initial state outside funnel");
  ControllerParams badp;
  badp.alpha = -2.0;
  expect_invalid([&] { simulate(badp, ref, none, start, o); }, {"alpha", "-2"}, "bad params");
  // Valid short run for contrast; max_obstacles is raised to the number of obstacles.
  ControllerParams small;
  small.max_obstacles = 1;
  std::vector<Obstacle> three{make_obstacle(Vec2(40, 5)), make_obstacle(Vec2(70, -10)), make_obstacle(Vec2(90, 0))};
  const SimulationResult r = simulate(small, ref, three, start, o);
  CHECK(r.completed);
  CHECK(r.rows() == 1000u);
  CHECK(r.n_obstacles == 3u);
  CHECK(r.h.size() == 3000u);
}
