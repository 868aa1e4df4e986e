// The safe law (docs/safe_law.md, section 3): the asymmetric CBF row (finite differences), the
// measurement-robust margin (sampled true poses), the funnels built at reset (every start
// accepted, no bound faster than the robot), the absorber's exactness (zeta' from the
// diagnostics and by central differences) and the safety claims on simulated closed-loop runs
// (h >= 0 on the true pose, errors inside their funnels, eta >= 0, limits, no NaN).
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "test_config.hpp"

using namespace safetrack;
using st_test::uniform;

namespace {

Vec2 random_vec(std::mt19937_64& g, double lo, double hi) { return Vec2(uniform(g, lo, hi), uniform(g, lo, hi)); }

// h = d^2 - beta g(theta) - r^2 - off, g = (1 + cos theta)^2 / 4, from its definition (atan2).
double h_asym_def(const Pose& p, const Vec2& po, double beta, double r, double off = 0.0) {
  const double th = p.phi - std::atan2(po.y() - p.y, po.x() - p.x);
  const double opc = 1.0 + std::cos(th);
  return (p.position() - po).squaredNorm() - 0.25 * beta * opc * opc - r * r - off;
}

// The safe preset of paper.toml (the values are repeated here so that a test fails if the
// preset's meaning changes; tests/python checks the file itself).
ControllerParams safe_params() {
  ControllerParams p;
  p.method = Method::safe;
  p.perf_1.rho_inf = 0.2;
  p.perf_1.mu = 0.2;
  p.perf_2.rho_inf = 0.1;
  p.perf_2.mu = 0.2;
  p.tau_scale = {0.0, 0.0, 0.0, 0.0};
  p.cos_e2_min = 0.5;
  p.beta_ratio = 0.25;
  p.surge_weight = 1e4;
  p.standoff_rate_ratio = 2.0;
  p.standoff_heading_jitter = 0.05;
  p.u_max = 3.0;
  p.w_max = 2.0;
  return p;
}

Obstacle make_obstacle(Vec2 c, Vec2 v, double R, double rho) {
  Obstacle o;
  o.position = c;
  o.velocity = v;
  o.radius = R;
  o.margin = rho;
  o.beta = 1.0;
  return o;
}

}  // namespace

TEST_CASE("safe law: asymmetric cbf row: h' = b - alpha h - a_u u - a_w w equals central differences") {
  auto g = st_test::rng(901);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t near_boundary = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -50, 50), uniform(g, -50, 50), uniform(g, -4, 4)};
    Obstacle o;
    o.radius = uniform(g, 0.1, 3.0);
    o.margin = uniform(g, 0.0, 3.0);
    const double beta = st_test::coin(g, 0.1) ? 0.0 : uniform(g, 0.1, 10.0);
    const double r = o.safe_radius() * uniform(g, 1.0, 1.2), off = uniform(g, 0.0, 0.5);
    double d = std::exp(uniform(g, std::log(0.3), std::log(40.0)));
    if (st_test::coin(g, 0.3)) {
      d = r * uniform(g, 0.98, 1.05);
      ++near_boundary;
    }
    const double a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    o.velocity = st_test::coin(g, 0.25) ? Vec2::Zero() : random_vec(g, -2, 2);
    const double u = uniform(g, -3, 3), w = uniform(g, -3, 3), alpha = uniform(g, 0.0, 2.0);
    const JointCbfRow row = cbf_asym_row(pose, o, alpha, beta, r, off);
    const double eps = 1e-5 * std::min(1.0, d);
    auto h_at = [&](double s) {
      return h_asym_def(integrate_exact(pose, u, w, s), o.position + s * o.velocity, beta, r, off);
    };
    const double fd = (h_at(eps) - h_at(-eps)) / (2 * eps);
    const double an = cbf_joint_h_dot(row, u, w, alpha);
    const double scale = 1.0 + 2 * d * (std::abs(u) + o.velocity.norm()) +
                         beta * (std::abs(w) + (std::abs(u) + o.velocity.norm()) / d);
    ST_LOOP_CHECK(fails, std::abs(fd - an) <= 1e-7 * scale, "h' fd=" << fd << " an=" << an << " d=" << d);
    ST_LOOP_CHECK(fails, std::abs(row.h - h_asym_def(pose, o.position, beta, r, off)) <= 1e-12 * (1 + d * d + beta),
                  "h");
    // The coefficients never vanish together for d > 0 and beta > 0 (authority side-on).
    if (beta > 0.0) ST_LOOP_CHECK(fails, std::abs(row.a_u) + std::abs(row.a_w) > 0.0, "zero row at d=" << d);
  }
  CHECK(fails == 0);
  CHECK(near_boundary > n / 5);
  // Side-on (c = 0): (a_u, a_w) = (-beta / (2 d), -+beta / 2); facing away (c = -1): g = 0.
  Obstacle o = make_obstacle(Vec2(0, 5), Vec2::Zero(), 1.0, 1.0);
  const JointCbfRow side = cbf_asym_row(Pose{0, 0, 0}, o, 0.5, 4.0, 2.0);
  CHECK(side.a_u == doctest::Approx(-4.0 / 10.0));
  CHECK(std::abs(side.a_w) == doctest::Approx(2.0));
  const JointCbfRow away = cbf_asym_row(Pose{0, 0, -kPi / 2}, o, 0.5, 4.0, 2.0);
  CHECK(away.h == doctest::Approx(25.0 - 4.0));
  CHECK(away.a_u == doctest::Approx(-10.0));
}

TEST_CASE("safe law: a static obstacle with h >= 0 admits (u, w) = (0, 0); the side-on row keeps authority") {
  auto g = st_test::rng(902);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0, side_on = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -5, 5), uniform(g, -5, 5), uniform(g, -4, 4)};
    Obstacle o = make_obstacle(Vec2::Zero(), Vec2::Zero(), uniform(g, 1.0, 2.0), uniform(g, 2.0, 3.0));
    const double r = o.safe_radius(), beta = 0.25 * r * r;
    const double d = std::sqrt(r * r + beta) + uniform(g, 0.0, 3.0);  // h >= 0 for any heading
    const double a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    const JointCbfRow row = cbf_asym_row(pose, o, 0.5, beta, r);
    ST_LOOP_CHECK(fails, row.h >= 0 && row.b >= 0, "h=" << row.h << " b=" << row.b);
    // issue 7 section 3.9: on the safe circle, a moving obstacle closing at 0.3 m/s from any
    // direction, |u| <= 3, |w| <= 2: some (u, w) in the box satisfies the row.
    Obstacle m = o;
    const double hd = std::sqrt(r * r + 0.25 * beta * std::pow(1 + std::cos(uniform(g, -kPi, kPi)), 2));
    m.position = pose.position() + hd * Vec2(std::cos(a), std::sin(a));
    m.velocity = 0.3 * Vec2(std::cos(uniform(g, -kPi, kPi)), std::sin(uniform(g, -kPi, kPi))).normalized();
    const JointCbfRow mr = cbf_asym_row(pose, m, 0.5, beta, r);
    const double best = -3.0 * std::abs(mr.a_u) - 2.0 * std::abs(mr.a_w);  // min over the box
    side_on += std::abs(std::cos(pose.phi - a)) < 0.1;
    ST_LOOP_CHECK(fails, best <= mr.b, "no admissible input: b=" << mr.b << " best=" << best);
  }
  CHECK(fails == 0);
  CHECK(side_on > 0);
}

TEST_CASE("safe law: robust margin: h~ >= 0 on the measured pose implies h >= 0 on the true pose") {
  auto g = st_test::rng(903);
  const std::size_t n = st_test::scaled(2, 1000);
  int fails = 0;
  std::size_t tested = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = uniform(g, 0.2, 5.0), beta = uniform(g, 0.0, 0.5) * r * r;
    const double eps_p = uniform(g, 0.0, 0.3) * r, eps_phi = uniform(g, 0.0, 0.3);
    const RobustCbf m = robust_cbf(beta, r, eps_p, eps_phi);
    Obstacle o = make_obstacle(Vec2::Zero(), Vec2::Zero(), r / 2, r / 2);
    const Pose seen{uniform(g, -3, 3) * r, uniform(g, -3, 3) * r, uniform(g, -4, 4)};
    const JointCbfRow row = cbf_asym_row(seen, o, 0.5, m.beta, m.r, m.h_off);
    if (row.h < 0.0) continue;
    ++tested;
    for (int j = 0; j < 8; ++j) {  // true poses within (eps_p, eps_phi), half on the boundary
      const double rad = j < 4 ? eps_p : eps_p * std::sqrt(uniform(g, 0, 1)), ang = uniform(g, -kPi, kPi);
      const Pose truth{seen.x + rad * std::cos(ang), seen.y + rad * std::sin(ang),
                       seen.phi + (j % 2 ? eps_phi : -eps_phi) * (j < 4 ? 1.0 : uniform(g, 0, 1))};
      const double h = h_asym_def(truth, o.position, beta, r);
      ST_LOOP_CHECK(fails, h >= -1e-12 * r * r, "h=" << h << " h~=" << row.h);
    }
  }
  CHECK(fails == 0);
  CHECK(tested > n / 10);
}

TEST_CASE("safe law: reset accepts every start with e1(0) >= e1_min and any heading; bounds followable") {
  auto g = st_test::rng(904);
  const std::size_t n = st_test::scaled(100, 500);
  int fails = 0;
  const ControllerParams P = safe_params();
  Controller c(P);
  const Sinusoid ref{};
  for (std::size_t i = 0; i < n; ++i) {
    const ReferenceSample rs = ref.sample(0.0);
    const double dist = i % 10 == 0 ? std::exp(uniform(g, std::log(P.e1_min), std::log(0.5)))
                                    : uniform(g, 0.0, 30.0);
    const double a = uniform(g, -kPi, kPi);
    const Pose pose{rs.position.x() - std::max(dist, P.e1_min) * std::cos(a),
                    rs.position.y() - std::max(dist, P.e1_min) * std::sin(a), uniform(g, -kPi, kPi)};
    if (tracking_errors(pose, rs.position).e1 < P.e1_min) continue;
    bool ok = true;
    try {
      c.reset(0.0, pose, rs);
    } catch (const std::exception& ex) {
      ok = false;
      ST_LOOP_CHECK(fails, false, "refused: " << ex.what());
    }
    if (!ok) continue;
    c.evaluate(0.0, pose, rs, {});
    const Diagnostics& d = c.diagnostics();
    for (int k = 0; k < 2; ++k) {
      const ErrorSignals& s = d.err[k];
      ST_LOOP_CHECK(fails, std::abs(s.transform.q) < 1e-9 || (k == 0 && s.e < 0.1 * P.perf_1.rho_inf),
                    "e" << k + 1 << " not centred: q=" << s.transform.q << " e=" << s.e);
      ST_LOOP_CHECK(fails, !s.transform.saturated, "saturated");
    }
    // No bound shrinks faster than gamma = 0.5 of the error speed the robot can produce.
    const double v1 = std::max(P.u_max - rs.velocity.norm(), 0.1 * P.u_max);
    ST_LOOP_CHECK(fails, std::abs(d.err[0].inflexible.e_r_dot) <= 0.5 * v1 * (1 + 1e-12) &&
                             std::abs(d.err[0].inflexible.e_l_dot) <= 0.5 * v1 * (1 + 1e-12),
                  "e1 bound rate " << d.err[0].inflexible.e_r_dot);
    ST_LOOP_CHECK(fails, std::abs(d.err[1].inflexible.e_r_dot) <= 0.5 * P.w_max * (1 + 1e-12) &&
                             std::abs(d.err[1].inflexible.e_l_dot) <= 0.5 * P.w_max * (1 + 1e-12),
                  "e2 bound rate " << d.err[1].inflexible.e_r_dot);
    ST_LOOP_CHECK(fails, (d.status & status::guarantee_lost) == 0, status::to_string(d.status));
  }
  CHECK(fails == 0);
  // Below e1_min it is still refused (phi_d undefined).
  const ReferenceSample rs = ref.sample(0.0);
  CHECK_THROWS_AS(c.reset(0.0, Pose{rs.position.x(), rs.position.y(), 0.0}, rs), std::invalid_argument);
  // The paper and robust presets keep their funnels (perf_1, perf_2 untouched).
  Controller paper(ControllerParams{});
  paper.reset(0.0, Pose{-10, -8, kPi / 2}, rs);
  CHECK(paper.performance(0).rho_0 == 13.0);
  CHECK(paper.performance(1).mu == 0.2);
}

TEST_CASE("safe law: noise-sized funnels: e1_n and w2 at reset equal hand-computed values (3.5)") {
  // e1_n = max(perf_1.rho_inf / 2, k sigma_p, sigma_p / beta_2, |p_d'| / (n_w w_max)), rho_1inf =
  // 2 e1_n; w2 = k (sigma_phi + sigma_p / (e1_n - k sigma_p)) + t_d w_max, rho_2inf = max(perf_2
  // .rho_inf, w2); k = 6, the safe preset: rho_1inf 0.2, rho_2inf 0.1, n_w = 2, w_max = 2,
  // beta_2 = standoff_heading_jitter = 0.05 (0.02: the library default).
  struct Case {
    double speed, sp, sh, td, beta2, e1n, w2;
  };
  const double deg = kPi / 180.0;
  const Case cases[] = {
      {0.5, 0.0, 0.0, 0.0, 0.05, 0.125, 0.1},  // no noise: the bearing-rate term, perf_2's band
      // 10 mm / 1 deg: sigma_p / beta_2 = 0.2 m; 6 (1 deg + 0.01 / 0.14) = 0.53329 rad
      {0.5, 0.01, 1.0 * deg, 0.0, 0.05, 0.2, 6.0 * (1.0 * deg + 0.01 / 0.14)},
      // the same with beta_2 = 0.02: e1_n = 0.5 m, 6 (1 deg + 0.01 / 0.44) = 0.24108 rad
      {0.5, 0.01, 1.0 * deg, 0.0, 0.02, 0.5, 6.0 * (1.0 * deg + 0.01 / 0.44)},
      // 2 mm / 0.2 deg and 30 ms: e1_n = 0.125 m (2 mm / 0.05 = 0.04 m is below it), w2 =
      // 6 (0.2 deg + 0.002 / 0.113) + 0.03 * 2 = 0.18714 rad
      {0.5, 0.002, 0.2 * deg, 0.03, 0.05, 0.125, 6.0 * (0.2 * deg + 0.002 / 0.113) + 0.06},
      // a slow reference: the floor 0.1 m, or the noise term 0.2 m
      {0.1, 0.0, 0.0, 0.0, 0.05, 0.1, 0.1},
      {0.1, 0.01, 1.0 * deg, 0.0, 0.05, 0.2, 6.0 * (1.0 * deg + 0.01 / 0.14)},
  };
  CHECK(std::abs(cases[1].w2 - 0.5332911836910883) < 1e-12);
  CHECK(std::abs(cases[2].w2 - 0.24108339148329613) < 1e-12);
  CHECK(std::abs(cases[3].w2 - 0.18713864128941868) < 1e-12);
  for (const Case& c : cases) {
    ControllerParams P = safe_params();
    P.position_noise = c.sp;
    P.heading_noise = c.sh;
    P.sensing_delay = c.td;
    P.standoff_heading_jitter = c.beta2;
    Controller ctl(P);
    const Line ref{Vec2(0.0, 0.0), Vec2(c.speed, 0.0)};
    ctl.reset(0.0, Pose{-3.0, -4.0, 0.3}, ref.sample(0.0));
    INFO("speed " << c.speed << " sigma_p " << c.sp << " beta_2 " << c.beta2);
    CHECK(std::abs(ctl.performance(0).rho_inf - 2.0 * c.e1n) < 1e-12);
    CHECK(std::abs(ctl.performance(1).rho_inf - c.w2) < 1e-12);
  }
  // The field is validated like every other: beta_2 <= 0 is refused.
  ControllerParams bad = safe_params();
  bad.standoff_heading_jitter = 0.0;
  CHECK_THROWS_AS(Controller{bad}, std::invalid_argument);
}

namespace {

// zeta_i' from the diagnostics: Lam e' + Lam_r (e_r' + eta_r') + Lam_l (e_l' + eta_l').
double zeta_dot_from(const ErrorSignals& s) {
  const Transformed& tr = s.transform;
  return tr.lam * s.e_dot + tr.lam_r * (s.inflexible.e_r_dot + s.eta_r_dot) +
         tr.lam_l * (s.inflexible.e_l_dot + s.eta_l_dot);
}
double zeta_dot_scale(const ErrorSignals& s) {
  const Transformed& tr = s.transform;
  return std::abs(tr.lam * s.e_dot) + std::abs(tr.lam_r * (s.inflexible.e_r_dot + s.eta_r_dot)) +
         std::abs(tr.lam_l * (s.inflexible.e_l_dot + s.eta_l_dot));
}

}  // namespace

TEST_CASE("safe law: the absorber makes zeta_i' = -L_i (zeta_i - zeta_ref,i) exactly") {
  auto g = st_test::rng(905);
  const std::size_t n = st_test::scaled(20, 2000);
  int fails = 0;
  std::size_t filtered = 0, clipped = 0, wide_e2 = 0, fd_checked = 0;
  ControllerParams P = safe_params();
  Controller c(P);
  for (std::size_t i = 0; i < n; ++i) {
    const Line ref{random_vec(g, -5, 5), random_vec(g, -1, 1)};
    const ReferenceSample r0 = ref.sample(0.0);
    const double a = uniform(g, -kPi, kPi), e1 = uniform(g, 0.5, 20.0);
    const Pose start{r0.position.x() - e1 * std::cos(a), r0.position.y() - e1 * std::sin(a), uniform(g, -kPi, kPi)};
    c.reset(0.0, start, r0);
    const double t = uniform(g, 0.0, 5.0);
    const ReferenceSample rt = ref.sample(t);
    // A pose near the start, an obstacle in the way, random eta.
    const Pose pose{start.x + uniform(g, -0.3, 0.3), start.y + uniform(g, -0.3, 0.3), start.phi + uniform(g, -0.3, 0.3)};
    std::vector<Obstacle> obs;
    if (st_test::coin(g, 0.7)) {
      const double sr = uniform(g, 2.0, 4.0), dd = std::sqrt(1.25) * sr * uniform(g, 1.0, 1.3);
      const double b = pose.phi + uniform(g, -1.2, 1.2);
      obs.push_back(make_obstacle(pose.position() + dd * Vec2(std::cos(b), std::sin(b)),
                                  st_test::coin(g) ? Vec2::Zero() : random_vec(g, -0.3, 0.3), sr / 2, sr / 2));
    }
    c.set_eta({uniform(g, 0, 2), uniform(g, 0, 2), uniform(g, 0, 1), uniform(g, 0, 1)});
    const Command cmd = c.evaluate(t, pose, rt, obs);
    const Diagnostics& d = c.diagnostics();
    if (cmd.status & (status::zero_command | status::bound_violation | status::e1_floor)) continue;
    filtered += (cmd.status & status::filter_active) != 0;
    clipped += (cmd.status & (status::u_saturated | status::w_saturated)) != 0;
    wide_e2 += std::cos(d.err[1].e) < 0.5;
    const double z1 = zeta_dot_from(d.err[0]), z2 = zeta_dot_from(d.err[1]);
    const double x1 = -P.l_1 * (d.err[0].transform.zeta - d.err[0].zeta_ref) + d.err[0].zeta_ref_dot,
                 x2 = -P.l_2 * (d.err[1].transform.zeta - d.err[1].zeta_ref);
    ST_LOOP_CHECK(fails, std::abs(z1 - x1) <= 1e-9 * (1 + zeta_dot_scale(d.err[0])), "zeta_1' " << z1 << " vs " << x1);
    ST_LOOP_CHECK(fails, std::abs(z2 - x2) <= 1e-9 * (1 + zeta_dot_scale(d.err[1])), "zeta_2' " << z2 << " vs " << x2);
    ST_LOOP_CHECK(fails, d.err[0].sigma_r * d.err[0].sigma_l == 0.0 && d.err[0].sigma_r >= 0 && d.err[0].sigma_l >= 0,
                  "sigma");
    // The same by central differences in continuous time: pose moved with the held command,
    // eta moved with eta' (which contains sigma), zeta re-evaluated.
    if (i % 4 == 0 && std::isfinite(d.err[0].eta_r_dot + d.err[0].eta_l_dot + d.err[1].eta_r_dot + d.err[1].eta_l_dot)) {
      const Diagnostics d0 = d;
      const std::array<double, 4> eta = c.eta();
      const std::array<double, 4> ed = {d0.err[0].eta_r_dot, d0.err[0].eta_l_dot, d0.err[1].eta_r_dot, d0.err[1].eta_l_dot};
      double hs = 1e-6;
      for (std::size_t k = 0; k < 4; ++k)
        if (ed[k] < 0) hs = std::min(hs, 0.5 * eta[k] / -ed[k]);
      if (hs < 1e-9) continue;
      auto zeta_at = [&](double s, int k) {
        std::array<double, 4> e = eta;
        for (std::size_t j = 0; j < 4; ++j) e[j] = std::max(0.0, eta[j] + s * ed[j]);
        c.set_eta(e);
        std::vector<Obstacle> now = obs;
        for (Obstacle& o : now) o.position += s * o.velocity;
        c.evaluate(t + s, integrate_exact(pose, cmd.u, cmd.w, s), ref.sample(t + s), now);
        return c.diagnostics().err[k].transform.zeta;
      };
      for (int k = 0; k < 2; ++k) {
        const double fd = (zeta_at(hs, k) - zeta_at(-hs, k)) / (2 * hs);
        const double an = k == 0 ? x1 : x2;
        const double sc = zeta_dot_scale(d0.err[k]);
        ST_LOOP_CHECK(fails, std::abs(fd - an) <= 1e-4 * (1 + sc), "fd zeta_" << k + 1 << "' " << fd << " vs " << an);
      }
      ++fd_checked;
      c.set_eta(eta);
    }
  }
  CHECK(fails == 0);
  CHECK(filtered > n / 20);
  CHECK(clipped > n / 20);
  CHECK(wide_e2 > n / 20);
  CHECK(fd_checked > n / 20);
}

namespace {

struct LoopStats {
  std::size_t runs = 0, completed = 0, filter_steps = 0, sigma_steps = 0;
  double min_clearance = kInf, min_h = kInf;
};

// One closed-loop run of the safe law with every claim asserted at every step; returns the run.
SimulationResult check_run(const ControllerParams& P, const Trajectory& ref, const std::vector<Obstacle>& obs, const Pose& start,
               double dt, double t_final, LoopStats& st, int& fails,
               const SensorParams* sensor = nullptr) {
  SimulationOptions opt;
  if (sensor) opt.sensing = *sensor;
  opt.dt = dt;
  opt.t_final = t_final;
  opt.stop_on = status::zero_command | status::bound_violation;
  const SimulationResult r = simulate(P, ref, obs, start, opt);
  ++st.runs;
  st.completed += r.completed;
  ST_LOOP_CHECK(fails, r.completed, "stopped at t=" << r.failure_time << " " << status::to_string(r.failure_status));
  const std::size_t m = obs.size();
  for (std::size_t k = 0; k < r.rows(); ++k) {
    const std::uint32_t s = r.status[k];
    st.filter_steps += (s & status::filter_active) != 0;
    st.sigma_steps += r.eta_1r[k] > 0 || r.eta_1l[k] > 0;
    ST_LOOP_CHECK(fails, (s & status::filter_infeasible) == 0, "infeasible at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, std::isfinite(r.u[k]) && std::isfinite(r.w[k]), "NaN command");
    ST_LOOP_CHECK(fails, std::abs(r.u[k]) <= P.u_max && std::abs(r.w[k]) <= P.w_max, "limits");
    ST_LOOP_CHECK(fails, r.eta_1r[k] >= 0 && r.eta_1l[k] >= 0 && r.eta_2r[k] >= 0 && r.eta_2l[k] >= 0, "eta < 0");
    ST_LOOP_CHECK(fails, r.e1[k] > r.e1_lower[k] && r.e1[k] < r.e1_upper[k], "e1 outside its funnel at t=" << r.t[k]);
    ST_LOOP_CHECK(fails, r.e2[k] > r.e2_lower[k] && r.e2[k] < r.e2_upper[k], "e2 outside its funnel at t=" << r.t[k]);
    const Pose p{r.x[k], r.y[k], r.phi[k]};
    for (std::size_t j = 0; j < m; ++j) {
      const Obstacle& o = obs[j];
      const Vec2 c = o.position_at(r.t[k]);
      const double sr = o.safe_radius();
      const double h = h_asym_def(p, c, std::max(o.beta, P.beta_ratio * sr * sr), sr);  // true pose
      const double clear = (p.position() - c).norm() - sr;
      st.min_h = std::min(st.min_h, h);
      st.min_clearance = std::min(st.min_clearance, clear);
      ST_LOOP_CHECK(fails, h >= 0.0, "h = " << h << " < 0 at t=" << r.t[k] << " obstacle " << j);
    }
  }
  return r;
}

// Obstacles that block a sinusoid reference: each centre within 0.3-0.95 safe radii of the
// reference at a time in the run, moving (optionally) so that it is there at that time.
std::vector<Obstacle> blocking(std::mt19937_64& g, const Sinusoid& ref, int n, double vmax, double t_final) {
  std::vector<Obstacle> obs;
  for (int k = 0; k < n; ++k) {
    for (int tries = 0; tries < 100; ++tries) {
      const double tc = uniform(g, 15.0, t_final - 10.0);
      Obstacle o = make_obstacle(Vec2::Zero(), Vec2::Zero(), uniform(g, 1.0, 2.0), uniform(g, 2.0, 3.0));
      const double a = uniform(g, -kPi, kPi), off = uniform(g, 0.3, 0.95) * o.safe_radius();
      const Vec2 at = ref.sample(tc).position + off * Vec2(std::cos(a), std::sin(a));
      const double sp = uniform(g, 0.0, vmax), b = uniform(g, -kPi, kPi);
      o.velocity = sp * Vec2(std::cos(b), std::sin(b));
      o.position = at - tc * o.velocity;
      bool ok = true;  // safe discs stay disjoint over the run
      for (const Obstacle& q : obs)
        for (double t = 0; ok && t <= t_final; t += 1.0)
          ok = (o.position_at(t) - q.position_at(t)).norm() > o.safe_radius() + q.safe_radius();
      // ... and away from the start
      ok = ok && (o.position - ref.sample(0).position).norm() > o.safe_radius() + 25.0;
      if (ok) {
        obs.push_back(o);
        break;
      }
    }
  }
  return obs;
}

}  // namespace

TEST_CASE("safe law: closed loop on random layouts: h >= 0 on the true pose, errors in funnels, eta >= 0") {
  auto g = st_test::rng(906);
  const ControllerParams P = safe_params();
  LoopStats st;
  int fails = 0;
  const int runs = static_cast<int>(std::min<std::size_t>(12, st_test::scaled(10000, 6)));
  for (int i = 0; i < runs; ++i) {
    Sinusoid ref;
    ref.vx = uniform(g, 0.4, 0.6);
    ref.amplitude = (st_test::coin(g) ? 1 : -1) * uniform(g, 5.0, 12.0);
    ref.omega = uniform(g, 0.03, 0.07);
    const double t_final = 120.0;
    const std::vector<Obstacle> obs = blocking(g, ref, st_test::uniform_int(g, 1, 4), i % 2 ? 0.3 : 0.0, t_final);
    const double a = uniform(g, -kPi, kPi), e1 = uniform(g, 2.0, 20.0);
    const Vec2 p0 = ref.sample(0).position;
    const Pose start{p0.x() - e1 * std::cos(a), p0.y() - e1 * std::sin(a), uniform(g, -kPi, kPi)};
    const double dt = i % 3 == 0 ? 0.01 : 0.002;
    check_run(P, ref, obs, start, dt, t_final, st, fails);
  }
  CHECK(fails == 0);
  CHECK(st.completed == st.runs);
  CHECK(st.filter_steps > 0);
  CHECK(st.sigma_steps > 0);
  MESSAGE("safe law: " << st.runs << " runs, min clearance " << st.min_clearance << " m, min h " << st.min_h);
}

TEST_CASE("safe law: two close static obstacles and a side-on moving one stay feasible and safe") {
  const ControllerParams P = safe_params();
  LoopStats st;
  int fails = 0;
  // Two safe discs 0.5 m apart across a straight reference (the one-variable filter's
  // conflicting rows), then an obstacle crossing the path.
  const Line ref{Vec2(0, 0), Vec2(0.5, 0)};
  std::vector<Obstacle> obs = {make_obstacle(Vec2(30, 2.2), Vec2::Zero(), 1.5, 0.5),
                               make_obstacle(Vec2(30, -2.3), Vec2::Zero(), 1.5, 0.5),
                               make_obstacle(Vec2(60, -15), Vec2(0, 0.3), 1.5, 2.5)};
  check_run(P, ref, obs, Pose{-12, 3, 2.5}, 0.001, 150.0, st, fails);
  check_run(P, ref, obs, Pose{-12, 3, 2.5}, 0.02, 150.0, st, fails);
  CHECK(fails == 0);
  CHECK(st.filter_steps > 0);
}

TEST_CASE("safe law: a heading error wound past 1.25 pi is taken on its other branch, centred in its band") {
  // Open loop: the robot is made to spin (phi falls by 0.05 rad per step) while the reference
  // stays 10 m ahead, so the lifted e2 = phi_d - phi grows through pi.
  ControllerParams P = safe_params();
  Controller c(P);
  const Line ref{Vec2(10, 0), Vec2(0.0, 0.0)};
  c.reset(0.0, Pose{0, 0, 0}, ref.sample(0.0), {});
  const double dt = 0.01;
  double phi = 0.0;
  int switches = 0;
  for (int k = 1; k <= 400; ++k) {
    phi -= 0.05;
    const double before = c.e2_lifted();
    c.step(k * dt, Pose{0, 0, phi}, ref.sample(k * dt), {}, dt);
    const double lifted = c.diagnostics().err[1].e;
    CAPTURE(k);
    // The lifted error is the physical one (mod 2 pi), continuous from the last step's value.
    CHECK(std::abs(wrap_angle(lifted - (0.0 - phi))) < 1e-9);
    CHECK(std::abs(lifted - before) < 0.05 + 1e-9);
    for (double e : c.eta()) CHECK(e >= 0.0);
    if (c.e2_rewinds() > static_cast<std::uint64_t>(switches)) {
      ++switches;
      // The switch: |lifted| > 1.25 pi, the next step starts on the branch 2 pi closer to 0,
      // at the centre of its flexible band.
      CHECK(std::abs(lifted) > 1.25 * kPi);
      CHECK(std::abs(c.e2_lifted() - (lifted - std::copysign(2.0 * kPi, lifted))) < 1e-12);
      CHECK(std::abs(c.e2_lifted()) < 0.75 * kPi + 1e-12);
      const Diagnostics next = (c.evaluate((k + 1) * dt, Pose{0, 0, phi}, ref.sample((k + 1) * dt), {}),
                                c.diagnostics());
      CHECK(std::abs(next.err[1].e - c.e2_lifted()) < 1e-12);
      CHECK(std::abs(next.err[1].transform.q) < 0.05);  // the centre (the band shrinks within a step)
      CHECK_FALSE(next.err[1].transform.saturated);
    }
    CHECK(std::abs(c.e2_lifted()) <= 1.25 * kPi);
  }
  CHECK(switches >= 2);  // 20 rad of spin: about three half turns past the threshold
}

TEST_CASE("safe law: after avoiding a moving obstacle the robot turns back the short way and tracks") {
  // Campaign layout moving/3/00008 (seed 3): the avoidance turns the robot about 270 degrees
  // from phi_d; unwinding e2 the long way faced the obstacle, the filter held w near 0 and the
  // robot drifted with the obstacle while e1 grew to 81 m. With the branch switch it tracks.
  const ControllerParams P = safe_params();
  const Sinusoid ref{0.5496002426640602, -8.89184948559886, 0.04824092429155685, 0.0, 0.0};
  const std::vector<Obstacle> obs = {make_obstacle(Vec2(8.10972142133859, -9.174592310258245),
                                                   Vec2(0.03903785980752492, 0.07769129361597557),
                                                   1.9905743524412571, 2.3036552562405843)};
  const Pose start{-4.6126529181514035, 11.948238380646579, -0.2033622362243731};
  LoopStats st;
  int fails = 0;
  const SimulationResult r = check_run(P, ref, obs, start, 0.001, 120.0, st, fails);
  CHECK(fails == 0);
  REQUIRE(r.rows() > 0);
  double worst_late = 0.0;
  for (std::size_t k = 0; k < r.rows(); ++k)
    if (r.t[k] >= 60.0) worst_late = std::max(worst_late, r.e1[k]);
  CHECK(worst_late < 1.0);  // tracking again (81 m at t = 169 s without the switch)
}

// The step keeps per-obstacle work between calls (the robust margins, memoised; the diagnostics
// vectors, resized only when the count changes): every row must still be the one of a fresh
// computation when the obstacles, their number or the hold interval change between steps.
TEST_CASE("safe law: rows and diagnostics follow changing obstacles, counts and hold intervals") {
  const ControllerParams P = safe_params();
  auto g = st_test::rng(951);
  Controller c(P);
  const Line ref{Vec2(0, 0), Vec2(0.5, 0)};
  Pose pose{-3, 1, 0.3};
  c.reset(0.0, pose, ref.sample(0.0));
  auto bits = [](double x) {
    std::uint64_t u;
    std::memcpy(&u, &x, sizeof u);
    return u;
  };
  int fails = 0;
  double t = 0.0;
  for (int i = 0; i < 200; ++i) {
    const std::size_t n = static_cast<std::size_t>(i % 7 == 6 ? 0 : 1 + i % 5);
    std::vector<Obstacle> obs;
    for (std::size_t k = 0; k < n; ++k)
      obs.push_back(make_obstacle(Vec2(uniform(g, 5, 20), uniform(g, -6, 6)),
                                  st_test::coin(g, 0.5) ? Vec2::Zero() : random_vec(g, -0.5, 0.5),
                                  uniform(g, 0.5, 2.0), uniform(g, 0.0, 1.0)));
    const double dt = i % 3 == 0 ? 0.01 : 0.001;
    const Command cmd = c.step(t, pose, ref.sample(t), obs, dt);
    const Diagnostics& d = c.diagnostics();
    ST_LOOP_CHECK(fails, d.n_obstacles == n && d.h.size() == n && d.active.size() == n, "step " << i);
    // Row k from scratch (noise-free sensing: eps_p = hold (u_max + |v_o|), eps_phi = hold w_max).
    double cphi = 0.0, sphi = 0.0;  // the step's one sincos (3.17, second pass: by its series)
    sin_cos_series(pose.phi, sphi, cphi);
    for (std::size_t k = 0; k < n && k < d.h.size(); ++k) {
      const Obstacle& o = obs[k];
      const double r = o.safe_radius();
      const double beta = std::max(o.beta, P.beta_ratio * r * r);
      const RobustCbf m = robust_cbf(beta, r, dt * (P.u_max + o.velocity.norm()), dt * P.w_max);
      const JointCbfRow row = detail::cbf_asym_row_impl(pose.x, pose.y, cphi, sphi, o, P.alpha,
                                                        m.beta, m.r, m.h_off);
      ST_LOOP_CHECK(fails, bits(d.h[k]) == bits(row.h) && bits(d.a[k]) == bits(row.a_w),
                    "step " << i << ", obstacle " << k);
      ST_LOOP_CHECK(fails, bits(d.b[k]) == bits(row.b - row.a_u * d.u), "step " << i << ", b " << k);
      const double v = row.a_u * d.u + row.a_w * d.w - row.b;
      ST_LOOP_CHECK(fails, bits(d.violation[k]) == bits(std::max(0.0, v)), "step " << i << ", v " << k);
      ST_LOOP_CHECK(fails, bits(d.distance[k]) == bits((o.position - pose.position()).norm()),
                    "step " << i << ", distance " << k);
    }
    pose = integrate_rk4(pose, cmd.u, cmd.w, dt);
    t += dt;
    if (i % 50 == 49) {  // a refused step leaves no per-obstacle diagnostics
      c.step(t, pose, ref.sample(t), obs, -1.0);
      ST_LOOP_CHECK(fails, c.diagnostics().n_obstacles == 0 && c.diagnostics().h.empty(), "refused " << i);
    }
  }
  CHECK(fails == 0);
}

TEST_CASE("safe law: start outside the safe set: dh~/dt through lambda equals central differences") {
  // h~(t) = d^2 - lambda(t) (beta g(theta) + h_off) - r^2 along the unicycle arc, the obstacle's
  // motion and lambda' (docs/safe_law.md#start-outside).
  auto g = st_test::rng(907);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t growing = 0;
  const double share = 0.5;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -20, 20), uniform(g, -20, 20), uniform(g, -4, 4)};
    Obstacle o;
    o.radius = uniform(g, 0.1, 3.0);
    o.margin = uniform(g, 0.0, 3.0);
    const double r = o.safe_radius(), beta = uniform(g, 0.1, 0.5) * r * r, off = uniform(g, 0.0, 0.3);
    const double d = r * uniform(g, 1.0, 1.3), a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    o.velocity = st_test::coin(g, 0.5) ? Vec2::Zero() : random_vec(g, -1, 1);
    const double lam = st_test::coin(g, 0.1) ? 1.0 : uniform(g, 0.0, 1.0);
    const double u = uniform(g, -3, 3), w = uniform(g, -2, 2), alpha = uniform(g, 0.1, 2.0);
    const JointCbfRow row = cbf_asym_row(pose, o, alpha, lam * beta, r, lam * off);
    // beta G from the definition (atan2), independent of the row's trig
    const double th = pose.phi - std::atan2(o.position.y() - pose.y, o.position.x() - pose.x);
    const double beta_g = 0.25 * beta * (1 + std::cos(th)) * (1 + std::cos(th)) + off;
    const HeadingRecovery rec = heading_recovery(lam, row.h, beta_g, alpha, share);
    growing += rec.rate > 0.0;
    auto h_at = [&](double s) {
      const double l = lam + s * rec.rate;
      return h_asym_def(integrate_exact(pose, u, w, s), o.position + s * o.velocity, l * beta, r, l * off);
    };
    const double eps = 1e-5;
    const double fd = (h_at(eps) - h_at(-eps)) / (2 * eps);
    const double an = cbf_joint_h_dot(row, u, w, alpha) + rec.dh_dt;
    const double scale = 1.0 + 2 * d * (std::abs(u) + o.velocity.norm()) +
                         beta * (std::abs(w) + (std::abs(u) + o.velocity.norm()) / d + alpha);
    ST_LOOP_CHECK(fails, std::abs(fd - an) <= 1e-7 * scale, "fd=" << fd << " an=" << an << " lam=" << lam);
    // the bounds the derivation uses: 0 <= lambda' <= alpha (1 - lambda), the cost at most
    // share alpha h~, nothing while h~ <= 0
    ST_LOOP_CHECK(fails, rec.rate >= 0.0 && rec.rate <= alpha * (1.0 - lam) * (1 + 1e-15), "rate " << rec.rate);
    ST_LOOP_CHECK(fails, row.h > 0.0 ? rec.dh_dt >= -share * alpha * row.h * (1 + 1e-12) : rec.rate == 0.0,
                  "dh_dt " << rec.dh_dt << " h " << row.h);
  }
  CHECK(fails == 0);
  CHECK(growing > n / 4);
  // the start weight puts h~ halfway between the disc r~ and 0
  const double room = 1.2, bg = 5.0;
  const double lam0 = heading_weight_at_start(room - bg, room, bg);
  CHECK(room - lam0 * bg == doctest::Approx(room / 2));
  CHECK(heading_weight_at_start(0.1, 3.0, 2.9) == 1.0);
  CHECK(heading_weight_at_start(-0.5, -0.1, 0.4) == 0.0);
}

TEST_CASE("safe law: a start just outside a static disc facing it (h < 0) never enters the disc") {
  // The campaign runs sensing/*/7/00186 and shapes/lemniscate/7/00118: the start 7-16 cm outside
  // the safe disc, facing the obstacle, so h = d^2 - beta g - r^2 < 0 with the full heading weight.
  auto g = st_test::rng(908);
  const ControllerParams P = safe_params();
  int fails = 0;
  std::size_t scaled_starts = 0, recovered = 0;
  double min_clear = kInf;
  const int runs = static_cast<int>(std::min<std::size_t>(16, st_test::scaled(10000, 8)));
  for (int i = 0; i < runs; ++i) {
    const Line ref{Vec2(0, 0), Vec2(uniform(g, 0.3, 0.6), 0)};
    // static: the scaled row keeps (0, 0) admissible (moving obstacles keep the full weight)
    const Obstacle o = make_obstacle(Vec2(uniform(g, -5, 5), uniform(g, 8, 12)), Vec2::Zero(),
                                     uniform(g, 1.0, 2.0), uniform(g, 2.0, 3.0));
    const double r = o.safe_radius(), a = uniform(g, -kPi, kPi);
    const Vec2 p0 = o.position + r * uniform(g, 1.005, 1.04) * Vec2(std::cos(a), std::sin(a));
    const Pose start{p0.x(), p0.y(), a + kPi + uniform(g, -0.5, 0.5)};  // facing the obstacle
    const double dt = i % 3 == 0 ? 0.01 : 0.001;
    Controller ctrl(P);
    std::vector<Obstacle> now = {o};
    ctrl.reset(0.0, start, ref.sample(0.0), now);
    Pose pose = start;
    const int steps = static_cast<int>(std::lround(40.0 / dt));
    for (int k = 0; k < steps; ++k) {
      const double t = k * dt;
      now[0].position = o.position_at(t);
      const double clear = (pose.position() - now[0].position).norm() - r;
      min_clear = std::min(min_clear, clear);
      ST_LOOP_CHECK(fails, clear >= 0.0, "clearance " << clear << " at t=" << t << " run " << i);
      const Command c = ctrl.step(t, pose, ref.sample(t), now, dt);
      if (k == 0) scaled_starts += ctrl.heading_weight_scale(0) < 1.0;
      ST_LOOP_CHECK(fails, (c.status & status::filter_infeasible) == 0, "infeasible at t=" << t);
      ST_LOOP_CHECK(fails, std::isfinite(c.u) && std::isfinite(c.w), "NaN");
      pose = integrate_exact(pose, c.u, c.w, dt);
    }
    recovered += ctrl.heading_weight_scale(0) >= 0.99;
  }
  CHECK(fails == 0);
  CHECK(scaled_starts == static_cast<std::size_t>(runs));
  CHECK(2 * recovered >= static_cast<std::size_t>(runs));  // lambda back near 1 within 40 s
  MESSAGE("start outside the safe set: " << runs << " runs, min clearance " << min_clear << " m, lambda >= 0.99 at 40 s in "
                                         << recovered);
}

TEST_CASE("safe law: set_hold_interval + evaluate + advance is step, start weights included") {
  // The bridge's path (evaluate() + advance() with a hold interval it sets) must compute what
  // step(dt) computes, including the start weights of a start outside a safe set (3.10).
  const ControllerParams P = safe_params();
  const Line ref{Vec2(0, 0), Vec2(0.5, 0)};
  // facing a static disc from just outside it: h < 0 at full heading weight
  const std::vector<Obstacle> obs = {make_obstacle(Vec2(6.1, 0.3), Vec2::Zero(), 2.0, 2.0),
                                     make_obstacle(Vec2(30, -1), Vec2(-0.2, 0.1), 1.0, 1.0)};
  const Pose start{2.0, 0.1, 0.05};
  Controller a(P), b(P);
  a.reset(0.0, start, ref.sample(0.0), obs);
  b.reset(0.0, start, ref.sample(0.0), obs);
  CHECK(b.hold_interval() == 0.0);
  b.set_hold_interval(-1.0);  // ignored
  b.set_hold_interval(std::numeric_limits<double>::quiet_NaN());
  CHECK(b.hold_interval() == 0.0);
  const double dt = 0.01;
  Pose pa = start, pb = start;
  for (int k = 0; k < 2000; ++k) {
    const double t = k * dt;
    std::vector<Obstacle> now = obs;
    for (auto& o : now) o.position = o.position_at(t);
    const Command ca = a.step(t, pa, ref.sample(t), now, dt);
    b.set_hold_interval(dt);
    const Command cb = b.evaluate(t, pb, ref.sample(t), now);
    b.advance(dt);
    CAPTURE(k);
    REQUIRE(ca.u == cb.u);
    REQUIRE(ca.w == cb.w);
    REQUIRE(ca.status == cb.status);
    pa = integrate_exact(pa, ca.u, ca.w, dt);
    pb = integrate_exact(pb, cb.u, cb.w, dt);
  }
  CHECK(a.heading_weight_scale(0) == b.heading_weight_scale(0));
  // the start weight acted: the first obstacle's scale was below 1 at the start
  Controller c(P);
  c.reset(0.0, start, ref.sample(0.0), obs);
  c.step(0.0, start, ref.sample(0.0), obs, dt);
  CHECK(c.heading_weight_scale(0) < 1.0);
  CHECK(c.heading_weight_scale(1) == 1.0);  // a moving obstacle keeps its full weight
}

TEST_CASE("safe law: sampled at 10 ms, a fast catch-up does not run over the reference") {
  // Campaign layout sampling/10ms/7/00021: at t = 107.2 s the robot caught up at u_max and, held
  // for 10 ms per command, closed e1 from 0.135 m to 0.002 m in four steps; phi_d then turned
  // faster than w_max and e2 left its funnel. The one-step cap on the closing speed (3.12) keeps
  // e1 >= e1_n / 2 and the run completes with every claim asserted at every step.
  const ControllerParams P = safe_params();
  const Sinusoid ref{0.528681158245577, -11.992083858300495, 0.06530079362661328, 0.0, 0.0};
  const std::vector<Obstacle> obs = {
      make_obstacle(Vec2(18.32215839292325, -12.070626660987957), Vec2::Zero(), 1.9603088009188534,
                    2.720543404908169),
      make_obstacle(Vec2(68.44307796123165, -6.760761354717825), Vec2::Zero(), 1.7529528041850277,
                    2.5560818419702067)};
  const Pose start{8.441819796947483, 13.729818853116125, -2.836748659896811};
  LoopStats st;
  int fails = 0;
  const SimulationResult r = check_run(P, ref, obs, start, 0.01, 150.0, st, fails);
  CHECK(fails == 0);
  double min_late = kInf;
  for (std::size_t k = 0; k < r.rows(); ++k)
    if (r.t[k] >= 100.0 && r.t[k] <= 115.0) min_late = std::min(min_late, r.e1[k]);
  CHECK(min_late > 0.03);  // e1_n / 2 ~ 0.06 m here (0.002 m without the cap)
}

TEST_CASE("safe law: sampled at 10 ms, a catch-up from the side stops where the reference's bearing rate leaves room (3.16)") {
  // Campaign layout sampling/10ms/7/00067: at t = 22.6 s the robot caught up at u_max from the
  // side of the reference; phi_d' = (v_perp + u sin e2) / e1 grew past w_max as e1 closed and e2
  // left its funnel at t = 22.73 s (e1 = 0.14 m). With the floor |v_perp| / (w_max / 2) (3.16) the run
  // completes with every claim asserted at every step.
  const ControllerParams P = safe_params();
  const Sinusoid ref{0.5330958806298748, 7.970800032571711, 0.048499913003445916, 0.0, 0.0};
  const std::vector<Obstacle> obs = {
      make_obstacle(Vec2(9.631036710797046, 3.582571649462348), Vec2::Zero(), 1.2311475703341082,
                    2.534350054535751),
      make_obstacle(Vec2(88.10572090280365, 11.307719598267859), Vec2::Zero(), 1.7900417650823557,
                    2.6802810171417724)};
  const Pose start{-9.699749750994494, 13.689037393047906, -0.37669588052272474};
  LoopStats st;
  int fails = 0;
  const SimulationResult r = check_run(P, ref, obs, start, 0.01, 60.0, st, fails);
  CHECK(fails == 0);
  CHECK(r.completed);
}

TEST_CASE("safe law: under a 30 ms measurement delay the tracking errors are predicted over it (3.15)") {
  // Campaign layouts sensing/delay-30ms/11/00073 and 11/00011 (docs/safe_law.md#design-delay):
  // the pose arrives 30 ms old. In 00073 the robot caught up at u_max; the one-step cap of 3.12
  // saw an e1 0.09 m too large, the true e1 fell to 0.009 m and e2 left its funnel (t = 28.2 s).
  // In 00011 e2 came back from -1.1 rad at w_max; the law saw it 0.06 rad late, overshot, and the
  // measured e2 left its band (t = 28.3 s). With the pose moved on by the commands of the last
  // 30 ms both complete, every claim asserted at every step on the true pose and errors, and
  // no step stops on a measured bound (check_run stops on bound_violation).
  ControllerParams P = safe_params();
  P.sensing_delay = 0.03;
  struct Layout {
    Sinusoid ref;
    std::vector<Obstacle> obs;
    Pose start;
    std::uint64_t seed;
  };
  auto obstacles = [](const std::vector<std::array<double, 4>>& v) {
    std::vector<Obstacle> o;
    for (const auto& a : v) o.push_back(make_obstacle(Vec2(a[0], a[1]), Vec2::Zero(), a[2], a[3]));
    return o;
  };
  const std::vector<Layout> layouts = {
      {Sinusoid{0.40527691537292126, -8.374780036334695, 0.0448940575895202, 0.0, 0.0},
       obstacles({{72.45343788298582, -5.535002494255345, 1.0913953730606103, 2.773477741595733},
                  {10.587758712477708, -3.612501435366733, 1.9122168272719766, 2.1216497008745265},
                  {46.84684998548017, 5.953031913675595, 1.700129407951247, 2.2234864387886115}}),
       Pose{-13.618052195848634, -2.052139854589684, 1.4248123782955417}, 848273803965075383ULL},
      {Sinusoid{0.5687168213875312, -8.2044364075274, 0.0486117465488, 0.0, 0.0},
       obstacles({{10.00563902480631, -7.77060783791153, 1.7529938522498991, 2.026136764354917},
                  {89.24784445407637, -6.126955786349313, 1.0571704523638172, 2.48811853118337},
                  {31.891480329042903, -1.1360549497063446, 1.1893285204319646, 2.868867695737655},
                  {75.80844052525747, 0.888360631920471, 1.0983904416890444, 2.315787011601581},
                  {22.47093377083425, -3.4219036784681083, 1.64853925117974, 2.8528735351839063}}),
       Pose{-13.82215569866009, 6.288189360977465, -0.9310691335530881}, 6000061762365729877ULL}};
  for (std::size_t i = 0; i < layouts.size(); ++i) {
    CAPTURE(i);
    SensorParams sp;
    sp.delay_steps = 3;
    sp.seed = layouts[i].seed;
    LoopStats st;
    int fails = 0;
    const SimulationResult r =
        check_run(P, layouts[i].ref, layouts[i].obs, layouts[i].start, 0.01, 60.0, st, fails, &sp);
    CHECK(fails == 0);
    CHECK(r.completed);
    double min_late = kInf;
    for (std::size_t k = 0; k < r.rows(); ++k)
      if (r.t[k] >= 20.0) min_late = std::min(min_late, r.e1[k]);
    CHECK(min_late > 0.03);  // the true e1 (0.009 m in 00073 without the predictor)
  }
  // The predictor is the identity without a declared delay, and for the other methods.
  ControllerParams Q = safe_params();
  Controller c(Q);
  const Sinusoid ref{0.5, 5.0, 0.05, 0.0, 0.0};
  const Pose p0{-12.0, 3.0, 0.4};
  c.reset(0.0, p0, ref.sample(0.0));
  c.step(0.0, p0, ref.sample(0.0), {}, 0.01);
  c.step(0.01, p0, ref.sample(0.01), {}, 0.01);
  CHECK(c.diagnostics().tracking_pose.x == p0.x);
  CHECK(c.diagnostics().tracking_pose.phi == p0.phi);
  // With one: the measured pose moved on by the last 30 ms of commands (three 10 ms arcs).
  Q.sensing_delay = 0.03;
  Controller dct(Q);
  dct.reset(0.0, p0, ref.sample(0.0));
  Pose expect = p0;
  std::vector<Command> cmds;
  for (int k = 0; k < 5; ++k) cmds.push_back(dct.step(0.01 * k, p0, ref.sample(0.01 * k), {}, 0.01));
  for (int k = 2; k < 5; ++k) expect = integrate_exact(expect, cmds[k].u, cmds[k].w, 0.01);
  dct.evaluate(0.05, p0, ref.sample(0.05), {});
  CHECK(dct.diagnostics().tracking_pose.x == doctest::Approx(expect.x).epsilon(1e-12));
  CHECK(dct.diagnostics().tracking_pose.y == doctest::Approx(expect.y).epsilon(1e-12));
  CHECK(dct.diagnostics().tracking_pose.phi == doctest::Approx(expect.phi).epsilon(1e-12));
  CHECK(dct.diagnostics().pose.x == p0.x);  // the CBF rows keep the measured pose
}

namespace {

// max e1 over t >= t_from of a run.
double peak_e1_after(const SimulationResult& r, double t_from) {
  double m = 0.0;
  for (std::size_t k = 0; k < r.rows(); ++k)
    if (r.t[k] >= t_from) m = std::max(m, r.e1[k]);
  return m;
}

// The run of check_run again, step by step through a Controller (the exact arc, no sensor: what
// simulate() does), to read the escape's state: how many escapes started, and the step counts
// with an escape on.
struct EscapeTrace {
  std::uint64_t escapes = 0, handovers = 0;
  std::size_t escape_steps = 0, steps = 0;
  std::size_t escaping_before = 0;  // steps that began with an escape on
  std::size_t bit_steps = 0;        // steps whose command carries status::escape
  std::size_t bit_without = 0;      // ... although no escape was on at the step's start
  int last_obstacle = -2;
};
EscapeTrace trace_escape(const ControllerParams& P, const Trajectory& ref, const std::vector<Obstacle>& obs,
                         const Pose& start, double dt, double t_final) {
  ControllerParams p = P;
  p.max_obstacles = std::max<std::size_t>(p.max_obstacles, obs.size());
  Controller c(p);
  std::vector<Obstacle> now = obs;
  Pose pose = start;
  c.reset(0.0, pose, ref.sample(0.0), now);
  EscapeTrace tr;
  const auto steps = static_cast<std::size_t>(std::llround(t_final / dt));
  for (std::size_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    for (std::size_t j = 0; j < now.size(); ++j) now[j].position = obs[j].position_at(t);
    const bool before = c.escape_obstacle() >= 0;
    const Command cmd = c.step(t, pose, ref.sample(t), now, dt);
    const bool bit = (cmd.status & status::escape) != 0;
    tr.escaping_before += before;
    tr.bit_steps += bit;
    tr.bit_without += bit && !before;
    tr.escape_steps += c.escape_obstacle() >= 0;
    ++tr.steps;
    pose = integrate_exact(pose, cmd.u, cmd.w, dt);
  }
  tr.escapes = c.escapes();
  tr.handovers = c.escape_handovers();
  tr.last_obstacle = c.escape_obstacle();
  return tr;
}

//! A campaign run's layout, replayed in closed loop at dt 1 ms (the escape tests below).
struct CampaignLayout {
  std::string name;
  Sinusoid ref;
  std::vector<Obstacle> obs;
  Pose start;
  double t_final;
};

}  // namespace

TEST_CASE("safe law: a robot parked on a safe circle escapes along it and tracks again (3.13)") {
  // Campaign layouts that parked (docs/safe_law.md#design-escape): the reference passes through
  // a safe disc and leaves it on the far side; the robot sat side-on on the safe circle, the turn
  // towards phi_d forbidden by the filter and u* ~ 0, while e1 grew (static/3/00029: 64 m at the
  // end; moving/7/00022: 95 m). Every claim is asserted at every step by check_run.
  const ControllerParams P = safe_params();
  const std::vector<CampaignLayout> layouts = {
      {"static/3/00029",
       Sinusoid{0.4358268275326632, -9.80133411856739, 0.06592956361614905, 0.0, 0.0},
       {make_obstacle(Vec2(41.27046084893421, 5.205710206873265), Vec2::Zero(), 1.0793511741567783,
                      2.9436211394325067),
        make_obstacle(Vec2(11.590245707024254, -11.453057297676374), Vec2::Zero(),
                      1.4676423805051526, 2.3651955505123023)},
       Pose{-6.026079758543115, -9.79084898153345, -0.04436992178271493},
       162.12466374343487},
      {"moving/7/00022",
       Sinusoid{0.4106003630050785, 7.419142188690437, 0.03521182972765652, 0.0, 0.0},
       {make_obstacle(Vec2(100.94877370689133, 12.329538872804063),
                      Vec2(0.005753186568540315, -0.02196385512322135), 1.0612285114530398,
                      2.1989967370015684),
        make_obstacle(Vec2(128.41001614185654, 41.5101119759684),
                      Vec2(-0.22187034141675674, -0.16912054021883863), 1.2585752268655166,
                      2.0668074916500916),
        make_obstacle(Vec2(70.83465404263436, -9.495759893542507),
                      Vec2(-0.028186294925862877, 0.040261557820652216), 1.0067116831126859,
                      2.368794681474933),
        make_obstacle(Vec2(13.692372127763546, -2.13840957498116),
                      Vec2(0.005153163912647642, 0.16843628582026504), 1.7224676320678878,
                      2.163283872960288),
        make_obstacle(Vec2(24.73491176268135, 0.36575529603055834),
                      Vec2(0.030640956990298233, 0.11234371326925302), 1.6667423885488366,
                      2.0845086337385257)},
       Pose{12.802757212380412, -6.323762912368026, 1.9912036296793407},
       293.09101864521506},
  };
  for (const CampaignLayout& L : layouts) {
    CAPTURE(L.name);
    LoopStats st;
    int fails = 0;
    const SimulationResult r = check_run(P, L.ref, L.obs, L.start, 0.001, L.t_final, st, fails);
    CHECK(fails == 0);
    REQUIRE(r.rows() > 0);
    CHECK(r.e1.back() < 1.0);               // tracking at the end
    CHECK(peak_e1_after(r, 20.0) < 5.0);    // no parking episode
    const EscapeTrace tr = trace_escape(P, L.ref, L.obs, L.start, 0.001, L.t_final);
    CHECK(tr.escapes >= 1);                 // the escape did the work ...
    CHECK(tr.escape_steps < tr.steps / 4);  // ... for a short part of the run
    CHECK(tr.last_obstacle == -1);          // and ended
    // status::escape marks the steps the escape steered: only with an escape on, and (but for
    // an escape's degenerate geometry, where the target stays (u*, w*)) all of them
    CHECK(tr.bit_without == 0);
    CHECK(tr.bit_steps > 0);
    CHECK(static_cast<double>(tr.bit_steps) >= 0.99 * static_cast<double>(tr.escaping_before));
    MESSAGE(L.name << ": " << tr.escapes << " escapes, " << tr.escape_steps * 0.001
                   << " s escaping, final e1 " << r.e1.back() << " m, min clearance " << st.min_clearance);
  }
}

TEST_CASE("safe law: a robot wedged between two joined safe discs escapes round the cluster (3.14)") {
  // Campaign layouts that parked behind two safe discs 0.22-0.27 m apart, closer than the
  // circulation circles of 3.13 allow to pass between (docs/safe_law.md#design-cluster): the
  // straight path to the reference ran through the gap or the nearer disc, the escape round one
  // disc ran into the other, backed out and ended blocked (sampling/1ms/7/00019: final e1 37 m;
  // static/7/00011: 67 m, the run 3.13 left open). Every claim is asserted at every step.
  const ControllerParams P = safe_params();
  const std::vector<CampaignLayout> layouts = {
      {"sampling/1ms/7/00019",
       Sinusoid{0.5446553784711902, -7.799628579462734, 0.05057169350061609, 0.0, 0.0},
       {make_obstacle(Vec2(53.70100453398025, 8.79618872830884), Vec2::Zero(), 1.0522315729907574,
                      2.562717246680717),
        make_obstacle(Vec2(46.461611907469646, 4.244546643437264), Vec2::Zero(),
                      1.7997688500293436, 2.8696412094129027)},
       Pose{5.703970089541241, -9.723006300030189, 1.1467930904025958}, 151.74475521012238},
      {"static/7/00011",
       Sinusoid{0.5197089199143647, 10.71908176179697, 0.03373713024691672, 0.0, 0.0},
       {make_obstacle(Vec2(79.46763788565868, -7.489556010104186), Vec2::Zero(),
                      1.6856453835085707, 2.3889506566150938),
        make_obstacle(Vec2(88.25379783609364, -1.8788252522278133), Vec2::Zero(),
                      1.3389362335265984, 2.470932672293475),
        make_obstacle(Vec2(34.947852623108595, 5.349041825675666), Vec2::Zero(),
                      1.1093400814179954, 2.1553861622513146),
        make_obstacle(Vec2(9.427640737876477, 3.6521355155163104), Vec2::Zero(),
                      1.4365221726400987, 2.036370421497308),
        make_obstacle(Vec2(42.218519816260255, 8.69871087337641), Vec2::Zero(),
                      1.8099372662453574, 2.7086203466491354)},
       Pose{6.402196644457361, -10.300841576237426, 1.3378463362863782}, 201.5488371252688},
  };
  for (const CampaignLayout& L : layouts) {
    CAPTURE(L.name);
    LoopStats st;
    int fails = 0;
    const SimulationResult r = check_run(P, L.ref, L.obs, L.start, 0.001, L.t_final, st, fails);
    CHECK(fails == 0);
    REQUIRE(r.rows() > 0);
    CHECK(r.e1.back() < 1.0);  // tracking at the end (37 m and 67 m without the cluster escape)
    const EscapeTrace tr = trace_escape(P, L.ref, L.obs, L.start, 0.001, L.t_final);
    CHECK(tr.handovers >= 1);  // the escape went on round the cluster
    CHECK(tr.last_obstacle == -1);
    MESSAGE(L.name << ": " << tr.escapes << " escapes, " << tr.handovers << " hand-overs, "
                   << tr.escape_steps * 0.001 << " s escaping, final e1 " << r.e1.back()
                   << " m, peak e1 after 20 s " << peak_e1_after(r, 20.0) << " m, min clearance "
                   << st.min_clearance);
  }
}

TEST_CASE("safe law: a robot in the mouth of a cluster backs out round it (3.14, the mouth)") {
  // Campaign layout that parked in the mouth of the gap between two safe discs 0.40 m apart
  // (docs/safe_law.md#design-mouth): the robot faced into the gap with both rows binding, the
  // turn to the escape's tangent forbidden either way; the escape was blocked, backed out into
  // the gap and ended, and the law drove back in (sampling/1ms/7/00012: final e1 70 m). Every
  // claim is asserted at every step.
  const ControllerParams P = safe_params();
  const CampaignLayout L{
      "sampling/1ms/7/00012",
      Sinusoid{0.5444995512975678, -11.569738493961573, 0.0384153133812378, 0.0, 0.0},
      {make_obstacle(Vec2(62.270819244381485, 12.841769773275718), Vec2::Zero(), 1.1285446381171158,
                     2.933575428806534),
       make_obstacle(Vec2(74.0350598144307, 6.040167675649745), Vec2::Zero(), 1.8465623934785003,
                     2.655689156911137),
       make_obstacle(Vec2(102.63328928818012, -6.692934862612733), Vec2::Zero(),
                     1.2656593524522108, 2.368117836385512),
       make_obstacle(Vec2(86.4592804770024, 5.128324608097802), Vec2::Zero(), 1.2261223964895063,
                     2.064387563882016),
       make_obstacle(Vec2(54.685901552465836, 10.572520959667514), Vec2::Zero(),
                     1.0418677842390602, 2.415039467215406)},
      Pose{1.3533322726015486, -12.102995339517332, 1.044766084617879}, 230.86455815285456};
  LoopStats st;
  int fails = 0;
  const SimulationResult r = check_run(P, L.ref, L.obs, L.start, 0.001, L.t_final, st, fails);
  CHECK(fails == 0);
  REQUIRE(r.rows() > 0);
  CHECK(r.e1.back() < 1.0);  // tracking at the end (70 m without the backwards start)
  const EscapeTrace tr = trace_escape(P, L.ref, L.obs, L.start, 0.001, L.t_final);
  CHECK(tr.escapes >= 1);
  CHECK(tr.last_obstacle == -1);  // the escape ended
  MESSAGE(L.name << ": " << tr.escapes << " escapes, " << tr.handovers << " hand-overs, "
                 << tr.escape_steps * 0.001 << " s escaping, final e1 " << r.e1.back()
                 << " m, peak e1 after 20 s " << peak_e1_after(r, 20.0) << " m, min clearance "
                 << st.min_clearance);
}

TEST_CASE("safe law: no escape away from deadlocks (3.13)") {
  // Free space, and a static obstacle the reference passes beside (outside its safe disc): the
  // filter may act, but the path to the reference is never blocked, so no escape starts.
  const ControllerParams P = safe_params();
  const Line ref{Vec2(0, 0), Vec2(0.5, 0)};
  CHECK(trace_escape(P, ref, {}, Pose{-8, 3, 2.0}, 0.002, 60.0).escapes == 0);
  const std::vector<Obstacle> beside = {make_obstacle(Vec2(20, 7.0), Vec2::Zero(), 1.5, 2.5)};
  const EscapeTrace tr = trace_escape(P, ref, beside, Pose{-8, 3, 2.0}, 0.002, 90.0);
  CHECK(tr.escapes == 0);
  CHECK(tr.bit_steps == 0);  // status::escape only while an escape steers
}

namespace {

// The safe preset of experiment.toml (the lab's scale), with its limits.
ControllerParams lab_safe_params(double return_rate) {
  ControllerParams p = safe_params();
  p.perf_1.rho_inf = 0.04;
  p.u_max = 0.4;
  p.w_max = 2.0;
  p.return_rate = return_rate;
  return p;
}

// Mean e1 over t >= t_from of a run.
double mean_e1_after(const SimulationResult& r, double t_from) {
  double s = 0.0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < r.rows(); ++k)
    if (r.t[k] >= t_from) {
      s += r.e1[k];
      ++n;
    }
  return n ? s / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

TEST_CASE("safe law: the fast return (3.18): claims hold, zeta_1' at the raised gain, gate off near obstacles") {
  // A lab-scale layout (the experiment family's kind: a line at 8 cm/s through two safe discs).
  const Line ref{Vec2(0, 0), Vec2(0.08, 0)};
  std::vector<Obstacle> obs = {make_obstacle(Vec2(1.2, 0.06), Vec2::Zero(), 0.1, 0.18),
                               make_obstacle(Vec2(2.6, -0.1), Vec2::Zero(), 0.12, 0.16)};
  for (Obstacle& o : obs) o.beta = 0.0056;
  const Pose start{-0.45, 0.2, 0.9};
  const double dt = 0.01, t_final = 50.0;
  const ControllerParams slow = lab_safe_params(0.0), fast = lab_safe_params(2.0);
  LoopStats st;
  int fails = 0;
  const SimulationResult rs = check_run(slow, ref, obs, start, dt, t_final, st, fails);
  const SimulationResult rf = check_run(fast, ref, obs, start, dt, t_final, st, fails);
  CHECK(fails == 0);
  CHECK(st.completed == st.runs);
  const double ms = mean_e1_after(rs, 20.0), mf = mean_e1_after(rf, 20.0);
  MESSAGE("mean e1 after 20 s: l_1 only " << ms << " m, with the fast return " << mf << " m");
  CHECK(mf < ms);

  // Step by step: the gate is 0 after any step whose filter acted or whose way to the reference
  // meets a disc; where it is up, zeta_1' = zeta_ref,1' - (l_1 + g (L_f - l_1)) (zeta_1 -
  // zeta_ref,1) from the diagnostics and by central differences in continuous time.
  Controller c(fast);
  Pose pose = start;
  c.reset(0.0, pose, ref.sample(0.0), obs);
  const double lf = std::min(fast.return_rate, 0.2 / (fast.sensing_delay + dt));
  std::size_t up = 0, fd_checked = 0;
  double g_max = 0.0;
  const auto steps = static_cast<std::size_t>(std::llround(t_final / dt));
  for (std::size_t k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const double g = c.return_gate();  // the gate this step's surge law uses
    const Controller before = c;
    const Command cmd = c.step(t, pose, ref.sample(t), obs, dt);
    const Diagnostics& d = c.diagnostics();
    if (cmd.status & (status::filter_active | status::u_saturated | status::w_saturated))
      ST_LOOP_CHECK(fails, c.return_gate() == 0.0,
                    "gate up after the filter acted or a command saturated, t=" << t);
    ST_LOOP_CHECK(fails, c.return_gate() >= 0.0 && c.return_gate() <= 1.0, "gate outside [0, 1]");
    g_max = std::max(g_max, g);
    if (g > 0.0 && !(cmd.status & (status::bound_violation | status::e1_floor | status::filter_active))) {
      ++up;
      const ErrorSignals& s = d.err[0];
      const double L = fast.l_1 + g * (lf - fast.l_1);
      const double x1 = -L * (s.transform.zeta - s.zeta_ref) + s.zeta_ref_dot;
      ST_LOOP_CHECK(fails, std::abs(zeta_dot_from(s) - x1) <= 1e-9 * (1 + zeta_dot_scale(s)),
                    "zeta_1' " << zeta_dot_from(s) << " vs " << x1 << " at t=" << t);
      // Central differences in continuous time from the state before the step (evaluate()
      // alone never moves the gate): pose moved with the held command, eta with eta'.
      if (up % 100 == 1) {
        const std::array<double, 4> eta = before.eta();
        const std::array<double, 4> ed = {s.eta_r_dot, s.eta_l_dot, d.err[1].eta_r_dot, d.err[1].eta_l_dot};
        double hs = 1e-6;
        for (std::size_t j = 0; j < 4; ++j)
          if (ed[j] < 0) hs = std::min(hs, 0.5 * eta[j] / -ed[j]);
        if (hs >= 1e-9) {
          auto zeta_at = [&](double h) {
            Controller q = before;
            std::array<double, 4> e = eta;
            for (std::size_t j = 0; j < 4; ++j) e[j] = std::max(0.0, eta[j] + h * ed[j]);
            q.set_eta(e);
            q.evaluate(t + h, integrate_exact(pose, cmd.u, cmd.w, h), ref.sample(t + h), obs);
            return q.diagnostics().err[0].transform.zeta;
          };
          const double fd = (zeta_at(hs) - zeta_at(-hs)) / (2 * hs);
          ST_LOOP_CHECK(fails, std::abs(fd - x1) <= 1e-4 * (1 + zeta_dot_scale(s)),
                        "fd zeta_1' " << fd << " vs " << x1 << " at t=" << t);
          ++fd_checked;
        }
      }
    }
    pose = integrate_exact(pose, cmd.u, cmd.w, dt);
  }
  CHECK(fails == 0);
  CHECK(up > steps / 10);
  CHECK(g_max == 1.0);
  CHECK(fd_checked > 5);
  // Validation names the parameter, its value and the allowed range.
  ControllerParams bad = fast;
  bad.return_rate = -1.0;
  CHECK_THROWS_WITH_AS(Controller{bad}, "return_rate = -1 is out of range; allowed: [0, inf)",
                       std::invalid_argument);
}

TEST_CASE("safe law: the fast return (3.18) never turns a saturated surge into bang-bang") {
  // The LCM bridge tests' situation: the experiment's start (0, -0.5) facing +y, the reference
  // x = 0.4 m driven in +y at 8 cm/s, and a robot that does not move (wheels off the floor, a
  // stalled drive). The command saturates while e2 swings through pi/2; a raised surge gain
  // there flipped u from +u_max to -u_max in one step. The gate stays down while a command is
  // saturated, so u changes by a small part of u_max per step, as with the fast return off.
  const Line ref{Vec2(0.4, -0.2), Vec2(0.0, 0.08)};
  std::vector<Obstacle> obs = {make_obstacle(Vec2(0.5, 1.2), Vec2::Zero(), 0.12, 0.18)};
  obs[0].beta = 0.0056;
  const Pose pose{0.0, -0.5, 1.5707963267948966};
  const double dt = 0.01;
  for (const double rate : {0.0, 2.0}) {
    CAPTURE(rate);
    Controller c(lab_safe_params(rate));
    c.reset(0.0, pose, ref.sample(0.0), obs);
    double u_prev = 0.0, jump = 0.0;
    bool saturated = false;
    for (int k = 0; k < 3000; ++k) {
      const double t = k * dt;
      const Command cmd = c.step(t, pose, ref.sample(t), obs, dt);
      REQUIRE(std::isfinite(cmd.u));
      if (cmd.status & status::u_saturated) saturated = true;
      if (cmd.status & (status::u_saturated | status::w_saturated)) CHECK(c.return_gate() == 0.0);
      if (k > 0) jump = std::max(jump, std::abs(cmd.u - u_prev));
      u_prev = cmd.u;
    }
    CHECK(saturated);  // the situation the test is about
    MESSAGE("largest step-to-step change of u: " << jump << " m/s (u_max 0.4)");
    CHECK(jump <= 0.1 * 0.4);
  }
}

TEST_CASE("safe law: sampled, the nominal command closes e1 at most at 2 (e1 - e1_floor) per second (3.19)") {
  // A robot 3 m straight behind a line reference, heading along it, no obstacle: the nominal law
  // catches up. The reference's radial speed is its speed and v_perp = 0, so e1_floor = e1_n / 2,
  // e1_n = max(rho_1inf / 2, |p_d'| / (standoff_rate_ratio w_max)) = 0.125 m. Held for dt, the
  // command may close e1 by at most dt kCloseRate (e1 - e1_floor) (first order; the arc of one
  // hold adds O(dt^2)). The one-step cap of 3.12 alone (rate 1 / dt) lets the robot close at
  // u_max - 0.5 = 2.5 m/s and fails this check near e1 = 1 m.
  ControllerParams P = safe_params();
  P.return_rate = 2.0;  // the shipped preset's fast return: the fastest e1 law of the preset
  const Line ref{Vec2(0.0, 0.0), Vec2(0.5, 0.0)};
  const double e1n = std::max(0.5 * P.perf_1.rho_inf, 0.5 / (P.standoff_rate_ratio * P.w_max));
  const double floor = 0.5 * e1n;
  for (const double dt : {0.001, 0.01, 0.02}) {
    CAPTURE(dt);
    Controller c(P);
    Pose pose{-3.0, 0.0, 0.0};
    const std::vector<Obstacle> none;
    c.reset(0.0, pose, ref.sample(0.0), none);
    double prev = 3.0, min_e1 = kInf, worst = -kInf;
    std::size_t binding = 0;
    const auto steps = static_cast<std::size_t>(std::llround(30.0 / dt));
    for (std::size_t k = 0; k < steps; ++k) {
      const double t = static_cast<double>(k) * dt;
      const Command cmd = c.step(t, pose, ref.sample(t), none, dt);
      REQUIRE((cmd.status & status::zero_command) == 0);
      const double e1 = c.diagnostics().err[0].e;
      min_e1 = std::min(min_e1, e1);
      if (k > 0) {
        // the decrease over the last hold against the allowed dt 2 (e1 - floor) of its start
        const double allowed = dt * 2.0 * (prev - floor);
        worst = std::max(worst, (prev - e1) - allowed);
        if (prev - e1 > 0.9 * allowed && prev < 1.5) ++binding;
      }
      prev = e1;
      pose = integrate_exact(pose, cmd.u, cmd.w, dt);
    }
    MESSAGE("dt " << dt << ": min e1 " << min_e1 << " m, worst excess " << worst
                  << " m, steps at the cap below 1.5 m " << binding);
    CHECK(worst <= 5.0 * dt * dt);
    CHECK(min_e1 > floor - 1e-9);  // the fast return's target here is e1_n / 2 = e1_floor
    CHECK(binding > 0);  // the cap is what shaped the approach
  }
}

TEST_CASE("safe law: u* takes the closing rate A capped at u_max, bounded and gentle at e2 = +-pi/2 (3.20)") {
  // A robot 20 m off a line reference: the surge law asks for A >> u_max. For headings e2 over
  // (-pi, pi], evaluate() alone (no hold interval: the sampled caps of 3.12 / 3.19 are off) must
  // give u* = clamp(A, +-u_max) cos e2 / max(cos^2 e2, c_s^2): |u*| <= u_max / c_s, and between
  // headings 0.01 rad apart u* changes by at most u_max / c_s^2 * 0.01. With the uncapped A
  // (34 m/s here) u* changed by 1.4 m/s per 0.01 rad near +-pi/2 and reached A / c_s.
  const ControllerParams P = safe_params();
  const Line ref{Vec2(0.0, 0.0), Vec2(0.5, 0.0)};
  const std::vector<Obstacle> none;
  const ReferenceSample r = ref.sample(0.0);
  const double cs = P.cos_e2_min, step = 0.01;
  double prev_u = 0.0, a_min = kInf;
  bool have_prev = false;
  int large = 0;
  for (int k = -314; k <= 314; ++k) {
    const double e2 = step * k;
    CAPTURE(e2);
    Pose pose{-20.0, 0.0, 0.0};
    pose.phi = 0.0 - e2;  // phi_d = 0 (the reference is straight ahead along +x)
    Controller c(P);
    c.reset(0.0, pose, r, none);
    c.evaluate(0.0, pose, r, none);
    const Diagnostics& d = c.diagnostics();
    REQUIRE(std::abs(d.err[1].e - e2) < 1e-9);
    const double A = d.a_surge, ce = std::cos(d.err[1].e);
    a_min = std::min(a_min, A);
    if (A > P.u_max) ++large;
    const double want = std::clamp(A, -P.u_max, P.u_max) * ce / std::max(ce * ce, cs * cs);
    CHECK(d.u_star == doctest::Approx(want).epsilon(1e-12));
    CHECK(std::abs(d.u_star) <= P.u_max / cs * (1.0 + 1e-12));
    if (have_prev)  // the previous heading is e2 - step
      CHECK(std::abs(d.u_star - prev_u) <= P.u_max / (cs * cs) * step * (1.0 + 1e-9));
    prev_u = d.u_star;
    have_prev = true;
  }
  MESSAGE("smallest A " << a_min << " m/s, " << large << " of 629 headings with A > u_max");
  CHECK(large == 629);  // the case the cap is for: A exceeds u_max at every heading
}
