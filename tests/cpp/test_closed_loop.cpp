// Closed-loop identities of the controller (docs/derivations.md#closed-loop): with u = u* and w = w_opt,
//   zeta_1' = -L1 zeta_1   and   zeta_2' = -L2 zeta_2 + Lam_2 (w* - w_opt)        (eq. 12)
// checked (a) analytically from the diagnostics, zeta' = Lam e' + Lam_r (e_r' + eta_r') +
// Lam_l (e_l' + eta_l'), and (b) by central differences in continuous time (pose moved with the
// held command, reference and obstacles moved, eta moved by eta' via Controller::set_eta), at
// random states and along simulated runs where the CBF filter is active and eta > 0. Along every
// run: eta >= 0, h_o >= 0, errors inside their flexible bands. The paper scenario is documented
// as observed: it fails with a bound violation near t = 53 s (dt = 1e-3).
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "test_config.hpp"

using namespace safetrack;
using st_test::uniform;

namespace {

// Status bits under which eq. (12) is not expected to hold exactly.
constexpr std::uint32_t kIdentityBreakers = status::zero_command | status::e1_floor |
                                            status::e2_singular | status::bound_violation |
                                            status::u_saturated;

std::vector<Obstacle> obstacles_at(const std::vector<Obstacle>& base, double t) {
  std::vector<Obstacle> now = base;
  for (std::size_t k = 0; k < now.size(); ++k) now[k].position = base[k].position_at(t);
  return now;
}

struct IdentityResult {
  bool checked = false;
  double zeta_dot_analytic[2] = {0, 0};
  double zeta_dot_fd[2] = {0, 0};
  double expected[2] = {0, 0};
  double scale[2] = {0, 0};
  double floor[2] = {0, 0};  // round-off allowance of the difference quotient
  double filter_term = 0.0;  // Lam_2 (w* - w_opt)
};

// The analytic zeta' of error i from the diagnostics.
double zeta_dot_from(const ErrorSignals& s, double& scale) {
  const Transformed& tr = s.transform;
  const double a = tr.lam * s.e_dot;
  const double b = tr.lam_r * (s.inflexible.e_r_dot + s.eta_r_dot);
  const double c = tr.lam_l * (s.inflexible.e_l_dot + s.eta_l_dot);
  scale = std::abs(a) + std::abs(b) + std::abs(c);
  return a + b + c;
}

// Checks eq. (12) at (t, pose) with the controller's current eta; leaves eta unchanged.
// `ref_at(t)` and `obs_at(t)` give the reference and the obstacles at any time.
// The time step of the difference quotient is h_rel times the shortest time scale of the state:
// e1 / speed (phi_d') and, for each error, the time to reach its nearest bound (zeta is a tan).
// `floor` bounds the round-off of the quotient.
template <class RefAt, class ObsAt>
IdentityResult check_identity(Controller& ctrl, double t, const Pose& pose, RefAt ref_at, ObsAt obs_at,
                              double h_rel = 1e-5) {
  IdentityResult res;
  const std::vector<Obstacle> obs0 = obs_at(t);
  const ReferenceSample ref0 = ref_at(t);
  const Command c = ctrl.evaluate(t, pose, ref0, obs0);
  if ((c.status & kIdentityBreakers) != 0) return res;
  const Diagnostics d = ctrl.diagnostics();  // copy (allocates; fine in a test)
  const ControllerParams& P = ctrl.params();
  const double e1 = d.err[0].e;
  double h_time = std::min(1.0, e1 / (1.0 + std::abs(c.u) + ref0.velocity.norm()));
  for (int i = 0; i < 2; ++i) {  // ... and zeta_i on the time the error needs to reach its bound
    const ErrorSignals& s = d.err[i];
    const double margin = 0.5 * (1.0 - std::abs(s.transform.q)) * (s.ebar_r + s.ebar_l);
    const double rate = std::abs(s.e_dot) + std::abs(s.inflexible.e_r_dot) + std::abs(s.inflexible.e_l_dot) +
                        std::abs(s.eta_r_dot) + std::abs(s.eta_l_dot);
    if (rate > 0.0) h_time = std::min(h_time, margin / rate);
  }
  const double h = h_rel * h_time;
  const double eps = std::numeric_limits<double>::epsilon();
  const double dpos = eps * (1.0 + std::abs(pose.x) + std::abs(pose.y) + ref0.position.norm());
  res.floor[0] = 8.0 * d.err[0].transform.lam * dpos / h;
  res.floor[1] = 8.0 * d.err[1].transform.lam * (dpos / e1 + eps * (1.0 + std::abs(pose.phi))) / h;
  for (int i = 0; i < 2; ++i) {
    res.zeta_dot_analytic[i] = zeta_dot_from(d.err[i], res.scale[i]);
    if (!std::isfinite(d.err[i].eta_r_dot) || !std::isfinite(d.err[i].eta_l_dot)) return res;
  }
  res.filter_term = d.err[1].transform.lam * (d.w_star - d.w_opt);
  res.expected[0] = -P.l_1 * d.err[0].transform.zeta;
  res.expected[1] = -P.l_2 * d.err[1].transform.zeta + res.filter_term;

  const std::array<double, 4> eta = ctrl.eta();
  const std::array<double, 4> eta_dot = {d.err[0].eta_r_dot, d.err[0].eta_l_dot, d.err[1].eta_r_dot,
                                         d.err[1].eta_l_dot};
  auto zeta_at = [&](double s, double out[2]) {
    std::array<double, 4> e = eta;
    for (std::size_t k = 0; k < 4; ++k) e[k] = std::max(0.0, eta[k] + s * eta_dot[k]);
    ctrl.set_eta(e);
    ctrl.evaluate(t + s, integrate_exact(pose, c.u, c.w, s), ref_at(t + s), obs_at(t + s));
    out[0] = ctrl.diagnostics().err[0].transform.zeta;
    out[1] = ctrl.diagnostics().err[1].transform.zeta;
  };
  bool central = t - h >= ctrl.t0();
  for (std::size_t k = 0; k < 4; ++k) central = central && eta[k] - h * eta_dot[k] >= 0.0;
  double zp[2], zm[2], z0[2], z2[2];
  if (central) {
    zeta_at(h, zp);
    zeta_at(-h, zm);
    for (int i = 0; i < 2; ++i) res.zeta_dot_fd[i] = (zp[i] - zm[i]) / (2 * h);
  } else {  // one-sided, second order (eta would go negative backwards)
    zeta_at(0.0, z0);
    zeta_at(h, zp);
    zeta_at(2 * h, z2);
    for (int i = 0; i < 2; ++i) res.zeta_dot_fd[i] = (-3 * z0[i] + 4 * zp[i] - z2[i]) / (2 * h);
  }
  ctrl.set_eta(eta);
  ctrl.evaluate(t, pose, ref_at(t), obs0);  // restore the diagnostics of the point
  res.checked = true;
  return res;
}

struct RunStats {
  std::size_t steps = 0, filter_active = 0, eta_positive = 0, identity_checked = 0,
              identity_with_filter = 0;
  double max_eta = 0.0, min_h = kInf, min_distance_margin = kInf;
  int fails = 0;
};

struct Scenario {
  std::string name;
  ControllerParams params;
  Trajectory reference;
  std::vector<Obstacle> obstacles;
  Pose start;
  double t_final = 40.0;
  double dt = 1e-4;
};

// Own closed loop: zero-order hold at dt, RK4 plant, identity checks every `check_every` steps.
RunStats run(const Scenario& sc, std::size_t check_every, double tol_analytic, double tol_fd) {
  RunStats st;
  Controller ctrl(sc.params);
  auto ref_at = [&](double t) { return sc.reference.sample(t); };
  auto obs_at = [&](double t) { return obstacles_at(sc.obstacles, t); };
  Pose pose = sc.start;
  const ResetReport rep = ctrl.reset(0.0, pose, ref_at(0.0), obs_at(0.0));
  CHECK(rep.in_safe_sets);
  std::vector<Obstacle> now = sc.obstacles;
  const auto n_steps = static_cast<std::size_t>(std::llround(sc.t_final / sc.dt));
  for (std::size_t k = 0; k < n_steps; ++k) {
    const double t = static_cast<double>(k) * sc.dt;
    for (std::size_t j = 0; j < now.size(); ++j) now[j].position = sc.obstacles[j].position_at(t);
    if (k % check_every == 0 && k > 0) {
      const IdentityResult r = check_identity(ctrl, t, pose, ref_at, obs_at);
      if (r.checked) {
        ++st.identity_checked;
        if (std::abs(r.filter_term) > 1e-3) ++st.identity_with_filter;
        for (int i = 0; i < 2; ++i) {
          const double sa = r.scale[i] + std::abs(r.expected[i]) + 1e-12;
          ST_LOOP_CHECK(st.fails, std::abs(r.zeta_dot_analytic[i] - r.expected[i]) <= tol_analytic * sa,
                        sc.name << " t=" << t << " zeta_" << i + 1 << "' analytic " << r.zeta_dot_analytic[i]
                                << " expected " << r.expected[i]);
          ST_LOOP_CHECK(st.fails, std::abs(r.zeta_dot_fd[i] - r.expected[i]) <= tol_fd * sa + r.floor[i],
                        sc.name << " t=" << t << " zeta_" << i + 1 << "' fd " << r.zeta_dot_fd[i]
                                << " expected " << r.expected[i] << " scale " << sa);
        }
      }
    }
    const std::array<double, 4> eta_before = ctrl.eta();
    Command ce{};
    const bool compare = k % check_every == 0;
    if (compare) {  // evaluate() leaves the state alone and gives step()'s command
      ce = ctrl.evaluate(t, pose, ref_at(t), now);
      ST_LOOP_CHECK(st.fails, ctrl.eta() == eta_before, sc.name << " evaluate changed eta at t=" << t);
    }
    const Command c = ctrl.step(t, pose, ref_at(t), now, sc.dt);
    if (compare)
      ST_LOOP_CHECK(st.fails, c.u == ce.u && c.w == ce.w && c.status == ce.status,
                    sc.name << " step != evaluate at t=" << t);
    const Diagnostics& d = ctrl.diagnostics();
    ++st.steps;
    ST_LOOP_CHECK(st.fails, std::isfinite(c.u) && std::isfinite(c.w), sc.name << " t=" << t);
    ST_LOOP_CHECK(st.fails, (c.status & (status::guarantee_lost | status::u_saturated)) == 0,
                  sc.name << " t=" << t << " status " << status::to_string(c.status));
    for (std::size_t j = 0; j < now.size(); ++j) {
      st.min_h = std::min(st.min_h, d.h[j]);
      st.min_distance_margin = std::min(st.min_distance_margin, d.distance[j] - now[j].safe_radius());
      ST_LOOP_CHECK(st.fails, d.h[j] >= 0.0, sc.name << " t=" << t << " h[" << j << "]=" << d.h[j]);
    }
    for (int i = 0; i < 2; ++i) {
      const ErrorSignals& s = d.err[i];
      ST_LOOP_CHECK(st.fails, s.e > -s.ebar_l && s.e < s.ebar_r,
                    sc.name << " t=" << t << " e" << i + 1 << "=" << s.e << " outside (" << -s.ebar_l << ", "
                            << s.ebar_r << ")");
    }
    const std::array<double, 4> eta = ctrl.eta();
    for (std::size_t j = 0; j < 4; ++j) {
      ST_LOOP_CHECK(st.fails, eta[j] >= 0.0 && std::isfinite(eta[j]), sc.name << " eta[" << j << "]=" << eta[j]);
      // advance() is the exact frozen-gain step of eq. (7) from the state used by the command.
      const ErrorSignals& s = d.err[j / 2];
      const double kappa = j < 2 ? sc.params.kappa_1 : sc.params.kappa_2;
      const double expect = (j % 2 == 0) ? eta_step_exact(eta_before[j], s.gain_r, kappa, s.tau_r, sc.dt)
                                         : eta_step_exact(eta_before[j], s.gain_l, kappa, s.tau_l, sc.dt);
      ST_LOOP_CHECK(st.fails, eta[j] == expect, sc.name << " eta advance " << j);
      st.max_eta = std::max(st.max_eta, eta[j]);
    }
    if (c.status & status::filter_active) ++st.filter_active;
    if (*std::max_element(eta.begin(), eta.end()) > 0.0) ++st.eta_positive;
    pose = integrate_rk4(pose, c.u, c.w, sc.dt);
  }
  return st;
}

Obstacle obstacle(Vec2 p, Vec2 v = Vec2::Zero()) {
  Obstacle o;
  o.position = p;
  o.velocity = v;
  o.radius = 1.5;
  o.margin = 2.5;
  o.beta = 1.0;
  return o;
}

std::vector<Obstacle> paper_obstacles() {
  return {obstacle(Vec2(40, 5)), obstacle(Vec2(70, -10)), obstacle(Vec2(170, 0), Vec2(-0.2, 0))};
}

// A straight reference y = 0 at 1 m/s, the robot 12 m behind: the obstacle is met at t ~ 10-20 s,
// while e1 is still well above zero (perf_1.delta_l = 0.2: the e1 funnel centre tends to 0.1 m).
Scenario line_scenario(const std::string& name, double iota, std::vector<Obstacle> obs) {
  Scenario sc;
  sc.name = name;
  sc.params.perf_1.delta_l = 0.2;
  sc.params.iota = iota;
  sc.reference = Line{Vec2(0, 0), Vec2(1, 0)};
  sc.obstacles = std::move(obs);
  sc.start = Pose{-12.0, -2.0, -0.6};
  return sc;
}

}  // namespace

TEST_CASE("closed loop: eq. (12) holds at random states (analytic and finite differences)") {
  auto g = st_test::rng(201);
  const std::size_t n = st_test::scaled(20, 500);
  int fails = 0;
  std::size_t checked = 0, with_tau = 0, with_filter = 0;
  for (std::size_t inst = 0; inst < n; ++inst) {
    ControllerParams P;
    P.perf_1 = PerformanceParams{uniform(g, 2, 15), uniform(g, 0.1, 1.0), uniform(g, 0.05, 0.5),
                                 uniform(g, 0.2, 1.0), uniform(g, 0.2, 1.0)};
    P.perf_2 = PerformanceParams{uniform(g, 0.6, 1.4), uniform(g, 0.02, 0.3), uniform(g, 0.05, 0.5),
                                 uniform(g, 0.2, 1.0), uniform(g, 0.2, 1.0)};
    P.kappa_1 = uniform(g, 0.1, 2);
    P.kappa_2 = uniform(g, 0.1, 2);
    P.l_1 = uniform(g, 0.05, 2);
    P.l_2 = uniform(g, 0.2, 4);
    P.iota = uniform(g, 2, 6);
    P.alpha = uniform(g, 0.1, 2);
    P.tau_combination = st_test::coin(g) ? TauCombination::sum : TauCombination::max;
    // Asymmetric inputs: the tau_l - tau_r terms of the guidance laws are exercised.
    for (double& sc : P.tau_scale) sc = uniform(g, 0.0, 2.0);
    Controller ctrl(P);
    const Line line{Vec2(uniform(g, -20, 20), uniform(g, -20, 20)),
                    Vec2(uniform(g, -1.5, 1.5), uniform(g, -1.5, 1.5))};
    // A pose with errors (e1, e2) at time t relative to the reference.
    auto pose_with = [&](double t, double e1, double e2, double bearing) {
      const Vec2 pd = line.sample(t).position;
      return Pose{pd.x() - e1 * std::cos(bearing), pd.y() - e1 * std::sin(bearing), bearing - e2};
    };
    // Reset at t0 inside both funnels (this fixes s_2).
    const double t0 = uniform(g, -5, 5);
    const double s2 = st_test::coin(g) ? 1.0 : -1.0;
    const InflexibleBounds b10 = inflexible_bounds(P.perf_1, 1.0, 0.0);
    const InflexibleBounds b20 = inflexible_bounds(P.perf_2, s2, 0.0);
    const double lo10 = std::max(0.05, -b10.e_l);
    const double e10 = lo10 + uniform(g, 0.1, 0.9) * (b10.e_r - lo10);
    // e2(t0) must have the sign s2 (the band may straddle 0 when rho_inf > (1 - delta) rho_0).
    const double lo20 = s2 > 0 ? std::max(1e-3, -b20.e_l) : -b20.e_l;
    const double hi20 = s2 > 0 ? b20.e_r : std::min(-1e-3, b20.e_r);
    const double e20 = lo20 + uniform(g, 0.1, 0.9) * (hi20 - lo20);
    ctrl.reset(t0, pose_with(t0, e10, e20, uniform(g, -kPi, kPi)), line.sample(t0));
    // A later state inside the flexible bands (eta widens them), |e2| < 1.2.
    const double t = t0 + uniform(g, 0.0, 10.0);
    const std::array<double, 4> eta{uniform(g, 0, 3), uniform(g, 0, 3), uniform(g, 0, 0.5), uniform(g, 0, 0.5)};
    ctrl.set_eta(eta);
    const InflexibleBounds b1 = inflexible_bounds(P.perf_1, 1.0, t - t0);
    const InflexibleBounds b2 = inflexible_bounds(P.perf_2, s2, t - t0);
    const double lo1 = std::max(0.05, -(b1.e_l + eta[1])), hi1 = b1.e_r + eta[0];
    const double lo2 = std::max(-1.2, -(b2.e_l + eta[3])), hi2 = std::min(1.2, b2.e_r + eta[2]);
    if (!(lo1 < hi1) || !(lo2 < hi2)) continue;
    const double e1 = lo1 + uniform(g, 0.05, 0.95) * (hi1 - lo1);
    const double e2 = lo2 + uniform(g, 0.05, 0.95) * (hi2 - lo2);
    const Pose pose = pose_with(t, e1, e2, uniform(g, -kPi, kPi));
    // Obstacles near the robot at time t (tau > 0 often), static or moving.
    std::vector<Obstacle> obs;
    const int m = st_test::uniform_int(g, 0, 3);
    for (int k = 0; k < m; ++k) {
      const double d = uniform(g, 2.5, 10.0), a = uniform(g, -kPi, kPi);
      const Vec2 v = st_test::coin(g) ? Vec2::Zero() : Vec2(uniform(g, -1, 1), uniform(g, -1, 1));
      Obstacle o = obstacle(pose.position() + d * Vec2(std::cos(a), std::sin(a)) - v * t, v);
      o.radius = uniform(g, 0.5, 2.0);
      o.margin = uniform(g, 0.0, 0.5);
      o.beta = uniform(g, 0.0, 3.0);
      obs.push_back(o);
    }
    auto ref_at = [&](double s) { return line.sample(s); };
    auto obs_at = [&](double s) { return obstacles_at(obs, s); };
    const IdentityResult r = check_identity(ctrl, t, pose, ref_at, obs_at);
    if (!r.checked) continue;
    ++checked;
    const Diagnostics& d = ctrl.diagnostics();
    if (d.tau > 0.0) ++with_tau;
    if (std::abs(r.filter_term) > 1e-6) ++with_filter;
    for (int i = 0; i < 2; ++i) {
      const double sa = r.scale[i] + std::abs(r.expected[i]) + 1e-12;
      ST_LOOP_CHECK(fails, std::abs(r.zeta_dot_analytic[i] - r.expected[i]) <= 1e-9 * sa,
                    "zeta_" << i + 1 << "' analytic " << r.zeta_dot_analytic[i] << " expected " << r.expected[i]);
      ST_LOOP_CHECK(fails, std::abs(r.zeta_dot_fd[i] - r.expected[i]) <= 1e-5 * sa + r.floor[i],
                    "zeta_" << i + 1 << "' fd " << r.zeta_dot_fd[i] << " expected " << r.expected[i]
                            << " scale " << sa << " floor " << r.floor[i]);
    }
    for (int i = 0; i < 2; ++i) {
      const ErrorSignals& s = d.err[i];
      const double kappa = i == 0 ? P.kappa_1 : P.kappa_2;
      // The cancellation of eq. (7) (docs/derivations.md#auxiliary-system): Lam_r eta_r' + Lam_l eta_l' = Lam (kappa (eta_r - eta_l) + tau_l - tau_r).
      const double lhs = s.transform.lam_r * s.eta_r_dot + s.transform.lam_l * s.eta_l_dot;
      const double rhs = s.transform.lam * (kappa * (s.eta_r - s.eta_l) + s.tau_l - s.tau_r);
      ST_LOOP_CHECK(fails, std::abs(lhs - rhs) <= 1e-9 * (std::abs(lhs) + std::abs(rhs) + 1e-12),
                    "eta cancellation " << lhs << " vs " << rhs);
      // Gain identities and eta' = c (-kappa eta + tau) with c_r = -Lam / Lam_r, c_l = Lam / Lam_l.
      const double c_r = -s.transform.lam / s.transform.lam_r, c_l = s.transform.lam / s.transform.lam_l;
      const double S = s.ebar_r + s.ebar_l;
      ST_LOOP_CHECK(fails, st_test::close(c_r, S / (s.e + s.ebar_l), 1e-9), "c_r");
      ST_LOOP_CHECK(fails, st_test::close(c_l, S / (s.ebar_r - s.e), 1e-9), "c_l");
      ST_LOOP_CHECK(fails, st_test::close(s.gain_r, c_r, 1e-9) && st_test::close(s.gain_l, c_l, 1e-9), "gains");
      ST_LOOP_CHECK(fails, std::abs(s.eta_r_dot - c_r * (-kappa * s.eta_r + s.tau_r)) <=
                               1e-9 * (1 + std::abs(c_r) * (kappa * s.eta_r + s.tau_r)),
                    "eta_r' " << s.eta_r_dot);
      ST_LOOP_CHECK(fails, std::abs(s.eta_l_dot - c_l * (-kappa * s.eta_l + s.tau_l)) <=
                               1e-9 * (1 + std::abs(c_l) * (kappa * s.eta_l + s.tau_l)),
                    "eta_l' " << s.eta_l_dot);
      ST_LOOP_CHECK(fails, s.eta_r == eta[2 * i] && s.eta_l == eta[2 * i + 1], "eta used");
      ST_LOOP_CHECK(fails, s.tau_r == d.tau * P.tau_scale[2 * i] && s.tau_l == d.tau * P.tau_scale[2 * i + 1],
                    "tau_scale");
    }
    // tau combines the obstacles' inputs by sum or max.
    double sum = 0.0, mx = 0.0;
    for (const Obstacle& o : obs) {
      const double tk = proximity_tau((o.position_at(t) - pose.position()).norm(), o.radius, P.iota, P.tau_max);
      sum += tk;
      mx = std::max(mx, tk);
    }
    const double tau_ref = P.tau_combination == TauCombination::sum ? sum : mx;
    ST_LOOP_CHECK(fails, st_test::close(d.tau, tau_ref, 1e-12), "tau " << d.tau << " vs " << tau_ref);
  }
  INFO("checked " << checked << ", with tau > 0 " << with_tau << ", with filter " << with_filter);
  CHECK(fails == 0);
  CHECK(checked > n / 2);
  CHECK(with_tau > checked / 10);
  CHECK(with_filter > checked / 50);
}

TEST_CASE("closed loop: eq. (12) along runs where the filter is active and eta > 0") {
  std::vector<Scenario> scenarios;
  // Default iota = 4 (only perf_1.delta_l changed): a static obstacle 3.5 m off the line.
  scenarios.push_back(line_scenario("line, static obstacle, iota 4", 4.0, {obstacle(Vec2(6, 3.5))}));
  // iota = 6: tau starts at 9 m; the obstacle 3 m off the line forces a 1 m detour.
  scenarios.push_back(line_scenario("line, static obstacle, iota 6", 6.0, {obstacle(Vec2(10, -3))}));
  // A moving obstacle approaching at 0.2 m/s (like the paper's p3).
  scenarios.push_back(line_scenario("line, moving obstacle, iota 6", 6.0,
                                    {obstacle(Vec2(8, 3.5), Vec2(-0.2, 0))}));
  for (const Scenario& sc : scenarios) {
    CAPTURE(sc.name);
    const RunStats st = run(sc, 50, 1e-9, 1e-5);
    INFO(sc.name << ": steps " << st.steps << ", filter active " << st.filter_active << ", eta > 0 "
                 << st.eta_positive << ", max eta " << st.max_eta << ", min h " << st.min_h
                 << ", identity checks " << st.identity_checked << " (" << st.identity_with_filter
                 << " with the filter term)");
    CHECK(st.fails == 0);
    CHECK(st.steps == static_cast<std::size_t>(std::llround(sc.t_final / sc.dt)));
    // The scenario exercises what it is meant to.
    CHECK(st.filter_active > 100);
    CHECK(st.eta_positive > 1000);
    CHECK(st.max_eta > 0.1);
    CHECK(st.identity_checked > st.steps / 50 / 2);
    CHECK(st.identity_with_filter > 10);
    CHECK(st.min_h >= 0.0);
  }
}

TEST_CASE("closed loop: simulate() agrees with the own loop and its records are consistent") {
  Scenario sc = line_scenario("line, static obstacle, iota 6", 6.0, {obstacle(Vec2(10, -3))});
  SimulationOptions opt;
  opt.dt = 1e-3;
  opt.t_final = 40.0;
  const SimulationResult r = simulate(sc.params, sc.reference, sc.obstacles, sc.start, opt);
  CHECK(r.completed);
  CHECK(r.failure_status == 0u);
  CHECK(r.steps == 40000u);
  REQUIRE(r.rows() == 40000u);
  int fails = 0;
  std::size_t active = 0;
  for (std::size_t k = 0; k < r.rows(); ++k) {
    ST_LOOP_CHECK(fails, r.e1[k] > r.e1_lower[k] && r.e1[k] < r.e1_upper[k], "e1 band at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, r.e2[k] > r.e2_lower[k] && r.e2[k] < r.e2_upper[k], "e2 band at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, r.h[k] >= 0.0, "h at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, r.eta_1r[k] >= 0 && r.eta_1l[k] >= 0 && r.eta_2r[k] >= 0 && r.eta_2l[k] >= 0, "eta");
    // Flexible = inflexible + eta.
    ST_LOOP_CHECK(fails, std::abs(r.e1_upper[k] - r.e1_upper_inflexible[k] - r.eta_1r[k]) <= 1e-12 * (1 + r.e1_upper[k]),
                  "ebar_1r = e_1r + eta_1r");
    ST_LOOP_CHECK(fails, std::abs(r.e2_lower[k] - r.e2_lower_inflexible[k] + r.eta_2l[k]) <= 1e-12 * (1 + std::abs(r.e2_lower[k])),
                  "ebar_2l = e_2l + eta_2l");
    if (r.active[k]) ++active;
  }
  CHECK(fails == 0);
  CHECK(active > 0);
  // The same run with the own loop (same dt, RK4 plant) reaches the same final pose.
  Controller ctrl(sc.params);
  Pose pose = sc.start;
  ctrl.reset(0.0, pose, sc.reference.sample(0.0), obstacles_at(sc.obstacles, 0.0));
  for (std::size_t k = 0; k < 40000; ++k) {
    const double t = static_cast<double>(k) * 1e-3;
    const Command c = ctrl.step(t, pose, sc.reference.sample(t), obstacles_at(sc.obstacles, t), 1e-3);
    pose = integrate_rk4(pose, c.u, c.w, 1e-3);
  }
  CHECK(pose.x == doctest::Approx(r.final_pose.x).epsilon(1e-12));
  CHECK(pose.y == doctest::Approx(r.final_pose.y).epsilon(1e-12));
  CHECK(pose.phi == doctest::Approx(r.final_pose.phi).epsilon(1e-12));
  // Tracking converged: e1 near the e1 funnel centre, e2 small.
  CHECK(std::abs(r.e2.back()) < 0.05);
  CHECK(r.e1.back() > 0.0);
  CHECK(r.e1.back() < 0.5);
}

TEST_CASE("closed loop: the paper scenario (observed behaviour)") {
  // Sinusoid{}, start (-10, -8, pi/2), obstacles (40, 5), (70, -10) static and (170, 0) moving at
  // (-0.2, 0), R = 1.5, rho = 2.5, beta = 1, default ControllerParams, dt = 1e-3 (simulate default).
  // Observed: e1 decays exponentially (its funnel centre tends to 0 with delta_1l = 0.6, rho_1inf =
  // 0.5), and the sampled controller breaks once e1 < u dt / 2: the robot steps past the reference
  // point, e2 jumps and leaves its band (bound_violation) at t ~ 53 s, before any obstacle is met.
  const ControllerParams P{};
  const Pose start{-10.0, -8.0, kPi / 2};
  SimulationOptions opt;
  opt.dt = 1e-3;
  opt.t_final = 300.0;
  const SimulationResult r = simulate(P, Sinusoid{}, paper_obstacles(), start, opt);
  INFO("failure at t = " << r.failure_time << " with " << status::to_string(r.failure_status));
  CHECK(r.reset_report.in_safe_sets);
  CHECK_FALSE(r.completed);
  CHECK((r.failure_status & status::bound_violation) != 0u);
  CHECK(r.failure_time > 45.0);
  CHECK(r.failure_time < 60.0);
  REQUIRE(r.rows() >= 2);
  int fails = 0;
  const std::size_t last = r.rows() - 1;
  for (std::size_t k = 0; k < last; ++k) {  // every step before the failure is clean
    ST_LOOP_CHECK(fails, (r.status[k] & status::guarantee_lost) == 0, "status at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, r.eta_1r[k] >= 0 && r.eta_1l[k] >= 0 && r.eta_2r[k] >= 0 && r.eta_2l[k] >= 0, "eta");
    for (std::size_t j = 0; j < r.n_obstacles; ++j)
      ST_LOOP_CHECK(fails, r.h[k * r.n_obstacles + j] >= 0.0, "h at t=" << r.t[k]);
  }
  CHECK(fails == 0);
  // The mechanism: e1 at the failing step is below one control step of travel, u dt.
  const std::size_t before = last - 1;
  INFO("e1 before failure " << r.e1[before] << ", u dt = " << r.u[before] * opt.dt);
  CHECK(r.e1[before] < r.u[before] * opt.dt);
  CHECK(r.e1[before] > 0.1 * r.u[before] * opt.dt);
  // e1 decayed roughly like exp(-mu_1 t) until then (rate between 0.15 and 0.25 1/s over 10..45 s).
  const double rate = std::log(r.e1[10000] / r.e1[45000]) / 35.0;
  CHECK(rate > 0.15);
  CHECK(rate < 0.25);
  // No obstacle was near: eta stayed 0 (iota R = 6 m never reached).
  CHECK(r.eta_1r[before] == 0.0);

  // Dividing dt by 10 delays the failure by about ln(10) / 0.2 = 11.5 s (e1 must shrink 10x more).
  SimulationOptions fine = opt;
  fine.dt = 1e-4;
  fine.record_every = 10000;
  const SimulationResult r2 = simulate(P, Sinusoid{}, paper_obstacles(), start, fine);
  INFO("dt = 1e-4: failure at t = " << r2.failure_time << " with " << status::to_string(r2.failure_status));
  CHECK_FALSE(r2.completed);
  CHECK((r2.failure_status & status::bound_violation) != 0u);
  CHECK(r2.failure_time - r.failure_time > 7.0);
  CHECK(r2.failure_time - r.failure_time < 16.0);

  // eq. (12) holds along the paper run while it is healthy (checked every second up to 45 s).
  Controller ctrl(P);
  Pose pose = start;
  const Trajectory ref(Sinusoid{});
  const std::vector<Obstacle> base = paper_obstacles();
  auto ref_at = [&](double t) { return ref.sample(t); };
  auto obs_at = [&](double t) { return obstacles_at(base, t); };
  ctrl.reset(0.0, pose, ref_at(0.0), obs_at(0.0));
  std::size_t checked = 0;
  for (std::size_t k = 0; k < 45000; ++k) {
    const double t = static_cast<double>(k) * 1e-3;
    if (k % 1000 == 500) {
      const IdentityResult ir = check_identity(ctrl, t, pose, ref_at, obs_at);
      if (ir.checked) {
        ++checked;
        for (int i = 0; i < 2; ++i) {
          const double sa = ir.scale[i] + std::abs(ir.expected[i]) + 1e-12;
          ST_LOOP_CHECK(fails, std::abs(ir.zeta_dot_analytic[i] - ir.expected[i]) <= 1e-9 * sa, "analytic t=" << t);
          ST_LOOP_CHECK(fails, std::abs(ir.zeta_dot_fd[i] - ir.expected[i]) <= 1e-5 * sa + ir.floor[i],
                        "fd t=" << t << " zeta_" << i + 1 << "' fd " << ir.zeta_dot_fd[i] << " expected "
                                << ir.expected[i] << " scale " << sa << " floor " << ir.floor[i]);
        }
      }
    }
    const Command c = ctrl.step(t, pose, ref_at(t), obs_at(t), 1e-3);
    pose = integrate_rk4(pose, c.u, c.w, 1e-3);
  }
  CHECK(fails == 0);
  CHECK(checked == 45u);
}
