// Finite-difference checks of every analytic derivative in safetrack (docs/derivations.md is the spec):
// tracking errors (2), performance functions (3), the transformation (6), the CBF (9)-(10), the
// auxiliary system (7), trajectories, wheel maps and the unicycle integrators (1).
#include <doctest/doctest.h>

#include <safetrack/safetrack.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "test_config.hpp"

using namespace safetrack;
using st_test::close;
using st_test::coin;
using st_test::uniform;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Vec2 random_vec(std::mt19937_64& g, double lo, double hi) {
  return Vec2(uniform(g, lo, hi), uniform(g, lo, hi));
}

constexpr double kEps = std::numeric_limits<double>::epsilon() / 2;  // 2^-53

// |a - b| in units of the last place of b (ulp(b) = 2^(exponent of b - 52); 0 when equal).
double ulp_distance(double a, double b) {
  if (a == b) return 0.0;
  if (!std::isfinite(a) || !std::isfinite(b)) return kInf;
  int e = 0;
  std::frexp(b == 0.0 ? std::numeric_limits<double>::min() : b, &e);
  return std::abs(a - b) / std::ldexp(1.0, std::max(e - 53, -1074));
}

// Central difference of f over [-h, h].
template <class F>
double central(F f, double h) {
  return (f(h) - f(-h)) / (2.0 * h);
}

}  // namespace

TEST_CASE("tracking errors: e1', phi_d', e2' equal central differences along the motion") {
  auto g = st_test::rng(101);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t printed_checked = 0, printed_wrong = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -100, 100), uniform(g, -100, 100), uniform(g, -10, 10)};
    const double e1 = std::exp(uniform(g, std::log(0.1), std::log(100.0)));
    const double bearing = uniform(g, -kPi, kPi);
    const Vec2 pd = pose.position() + e1 * Vec2(std::cos(bearing), std::sin(bearing));
    const Vec2 vd = random_vec(g, -3, 3);
    const double u = uniform(g, -3, 3), w = uniform(g, -2, 2);
    const double h = 1e-5 * std::min(1.0, e1);

    const TrackingErrors te = tracking_errors(pose, pd);
    auto at = [&](double s) { return tracking_errors(integrate_exact(pose, u, w, s), pd + s * vd); };
    const TrackingErrors ep = at(h), em = at(-h);
    const double fd_e1 = (ep.e1 - em.e1) / (2 * h);
    const double fd_phid = wrap_angle(ep.phi_d - em.phi_d) / (2 * h);
    const double fd_e2 = wrap_angle(ep.e2 - em.e2) / (2 * h);

    const double an_e1 = e1_dot(te.phi_d, te.e2, vd, u);
    const double an_phid = phi_d_dot(te.e1, te.phi_d, te.e2, vd, u);
    const double an_e2 = an_phid - w;  // e2' = phi_d' - w
    const double scale = (1.0 + vd.norm() + std::abs(u) + std::abs(w)) / std::min(1.0, te.e1);
    ST_LOOP_CHECK(fails, std::abs(fd_e1 - an_e1) <= 1e-6 * scale,
                  "e1' fd=" << fd_e1 << " analytic=" << an_e1 << " e1=" << te.e1);
    ST_LOOP_CHECK(fails, std::abs(fd_phid - an_phid) <= 1e-6 * scale,
                  "phi_d' fd=" << fd_phid << " analytic=" << an_phid << " e1=" << te.e1);
    ST_LOOP_CHECK(fails, std::abs(fd_e2 - an_e2) <= 1e-6 * scale,
                  "e2' fd=" << fd_e2 << " analytic=" << an_e2);
    // The equivalent form with the square (docs/derivations.md#tracking-errors): v_rad - u + 2 u sin^2(e2 / 2).
    const double s2 = std::sin(0.5 * te.e2);
    const double an_sq = reference_radial_speed(te.phi_d, vd) - u + 2 * u * s2 * s2;
    ST_LOOP_CHECK(fails, std::abs(an_sq - an_e1) <= 1e-12 * scale, "squared form " << an_sq);
    // The printed text drops the square (2 u sin(e2 / 2)): it must disagree with the FD.
    const double printed = reference_radial_speed(te.phi_d, vd) - u + 2 * u * s2;
    if (std::abs(printed - an_e1) > 1e-3 * scale) {
      ++printed_checked;
      if (std::abs(fd_e1 - printed) > 1e-6 * scale) ++printed_wrong;
    }
  }
  CHECK(fails == 0);
  CHECK(printed_checked > n / 2);
  CHECK(printed_wrong == printed_checked);
}

TEST_CASE("tracking errors: definitions of eq. (2) and the wrap of e2") {
  const TrackingErrors te = tracking_errors(Pose{1.0, 2.0, 0.5}, Vec2(4.0, 6.0));
  CHECK(te.xe == 3.0);
  CHECK(te.ye == 4.0);
  CHECK(te.e1 == doctest::Approx(5.0).epsilon(1e-15));
  CHECK(te.phi_d == doctest::Approx(std::atan2(4.0, 3.0)).epsilon(1e-15));
  CHECK(te.e2 == doctest::Approx(std::atan2(4.0, 3.0) - 0.5).epsilon(1e-15));
  // Heading many turns away: e2 is still wrapped into (-pi, pi].
  const TrackingErrors tw = tracking_errors(Pose{0, 0, 0.25 + 20 * kPi}, Vec2(1, 0));
  CHECK(tw.e2 == doctest::Approx(-0.25).epsilon(1e-12));
  // Across the atan2 branch cut e2 stays continuous.
  const TrackingErrors ta = tracking_errors(Pose{0, 0, kPi}, Vec2(-1, 1e-9));
  const TrackingErrors tb = tracking_errors(Pose{0, 0, kPi}, Vec2(-1, -1e-9));
  CHECK(std::abs(ta.e2 - tb.e2) < 1e-8);
  CHECK(wrap_angle(kPi) == kPi);
  CHECK(wrap_angle(-kPi) == kPi);
  CHECK(wrap_angle(3 * kPi) == doctest::Approx(kPi).epsilon(1e-15));
  CHECK(std::isnan(wrap_angle(kNaN)));
}

TEST_CASE("wrap_angle: the fast path gives the remainder formula's value bit for bit") {
  // The general formula (the only one before the fast path for -kPi < a <= kPi).
  auto slow = [](double a) {
    if (!std::isfinite(a)) return a;
    double r = std::remainder(a, 2.0 * kPi);
    if (r <= -kPi) r += 2.0 * kPi;
    return r;
  };
  auto bits = [](double x) {
    std::uint64_t u;
    std::memcpy(&u, &x, sizeof u);
    return u;
  };
  std::vector<double> a = {0.0, -0.0, kPi, -kPi, std::nextafter(kPi, 0.0),
                           std::nextafter(-kPi, 0.0), std::nextafter(kPi, 4.0),
                           std::nextafter(-kPi, -4.0), 5e-324, -5e-324, 1e-300, 2 * kPi, -2 * kPi,
                           std::numeric_limits<double>::infinity()};
  auto g = st_test::rng(109);
  for (std::size_t i = 0; i < st_test::scaled(10, 1000); ++i) {
    a.push_back(uniform(g, -4.0, 4.0));
    a.push_back(uniform(g, -1e-6, 1e-6));
    a.push_back(std::ldexp(uniform(g, -1.0, 1.0), -static_cast<int>(i % 1000)));
  }
  int fails = 0;
  for (const double x : a) ST_LOOP_CHECK(fails, bits(wrap_angle(x)) == bits(slow(x)), "a = " << x);
  CHECK(fails == 0);
}

TEST_CASE("performance function: rho', e_ir', e_il' equal central differences (s = +-1)") {
  auto g = st_test::rng(102);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    PerformanceParams p;
    p.rho_inf = coin(g, 0.2) ? 0.0 : uniform(g, 0.0, 2.0);
    p.rho_0 = p.rho_inf + uniform(g, 0.01, 20.0);
    p.mu = std::exp(uniform(g, std::log(0.01), std::log(3.0)));
    p.delta_r = uniform(g, 0, 1);
    p.delta_l = uniform(g, 0, 1);
    const double s = st_test::coin(g) ? 1.0 : -1.0;
    const double t = uniform(g, 0.0, 40.0);
    const double h = 1e-4 / p.mu;
    const InflexibleBounds b = inflexible_bounds(p, s, t);
    auto at = [&](double d) { return inflexible_bounds(p, s, t + d); };
    const InflexibleBounds bp = at(h), bm = at(-h);
    const double fd_rho = (bp.rho - bm.rho) / (2 * h);
    const double fd_er = (bp.e_r - bm.e_r) / (2 * h);
    const double fd_el = (bp.e_l - bm.e_l) / (2 * h);
    // Round-off floor of the difference quotient, plus a relative truncation allowance.
    const double floor_abs = 1e-14 * (1.0 + p.rho_0) / h;
    auto ok = [&](double fd, double an) { return std::abs(fd - an) <= 1e-8 * std::abs(an) + floor_abs; };
    ST_LOOP_CHECK(fails, ok(fd_rho, b.rho_dot), "rho' fd=" << fd_rho << " an=" << b.rho_dot);
    ST_LOOP_CHECK(fails, ok(fd_er, b.e_r_dot), "e_r' fd=" << fd_er << " an=" << b.e_r_dot);
    ST_LOOP_CHECK(fails, ok(fd_el, b.e_l_dot), "e_l' fd=" << fd_el << " an=" << b.e_l_dot);
    ST_LOOP_CHECK(fails, close(b.rho, performance_rho(p, t), 1e-14), "performance_rho");
    // rho decreases from rho_0 to rho_inf.
    ST_LOOP_CHECK(fails, b.rho <= p.rho_0 * (1 + 1e-15) && b.rho >= p.rho_inf, "rho range " << b.rho);
  }
  CHECK(fails == 0);
}

TEST_CASE("performance function: the band at t0 and as t -> inf (docs/derivations.md#performance-functions)") {
  PerformanceParams p{13.0, 0.5, 0.2, 0.6, 0.3};
  // s = +1: band ((1 - delta_l) rho_0 - rho_inf, (1 + delta_r) rho_0 - rho_inf).
  InflexibleBounds b = inflexible_bounds(p, 1.0, 0.0);
  CHECK(-b.e_l == doctest::Approx((1 - 0.3) * 13.0 - 0.5));
  CHECK(b.e_r == doctest::Approx((1 + 0.6) * 13.0 - 0.5));
  // s = -1: the mirror image.
  b = inflexible_bounds(p, -1.0, 0.0);
  CHECK(-b.e_l == doctest::Approx(-(1 + 0.3) * 13.0 + 0.5));
  CHECK(b.e_r == doctest::Approx(-(1 - 0.6) * 13.0 + 0.5));
  // t -> inf: (-delta_l rho_inf, delta_r rho_inf) for both signs.
  for (double s : {1.0, -1.0}) {
    b = inflexible_bounds(p, s, 1e4);
    CHECK(-b.e_l == doctest::Approx(-0.3 * 0.5));
    CHECK(b.e_r == doctest::Approx(0.6 * 0.5));
    CHECK(b.rho == doctest::Approx(0.5));
    CHECK(b.rho_dot == doctest::Approx(0.0));
  }
  // The text's e_1l = 0 choice (delta_1l = 1, rho_1inf = 0) is expressible: lower bound 0 always.
  PerformanceParams q{13.0, 0.0, 0.2, 0.6, 1.0};
  for (double t : {0.0, 1.0, 10.0, 100.0}) CHECK(inflexible_bounds(q, 1.0, t).e_l == 0.0);
  // Documented choice: sign(0) = +1.
  CHECK(initial_sign(0.0) == 1.0);
  CHECK(initial_sign(-1e-300) == -1.0);
  CHECK(initial_sign(2.0) == 1.0);
}

TEST_CASE("flexible bounds: Lam, Lam_r, Lam_l equal central differences of zeta") {
  auto g = st_test::rng(103);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double S = std::exp(uniform(g, std::log(1e-2), std::log(1e2)));
    const double ebar_r = uniform(g, -0.5, 1.5) * S;
    const double ebar_l = S - ebar_r;
    const double q = uniform(g, -0.95, 0.95);
    const double e = -ebar_l + 0.5 * (1.0 + q) * S;
    const double h = 1e-6 * S;
    const Transformed tr = transform_error(e, ebar_r, ebar_l);
    ST_LOOP_CHECK(fails, !tr.saturated, "saturated at q=" << q);
    ST_LOOP_CHECK(fails, close(tr.q, q, 1e-9), "q " << tr.q << " vs " << q);
    const double zeta_ref = std::tan(kPi * (2 * e - ebar_r + ebar_l) / (2 * (ebar_r + ebar_l)));
    ST_LOOP_CHECK(fails, close(tr.zeta, zeta_ref, 1e-9), "zeta " << tr.zeta << " vs " << zeta_ref);
    const double fd_e = central([&](double d) { return transform_error(e + d, ebar_r, ebar_l).zeta; }, h);
    const double fd_r = central([&](double d) { return transform_error(e, ebar_r + d, ebar_l).zeta; }, h);
    const double fd_l = central([&](double d) { return transform_error(e, ebar_r, ebar_l + d).zeta; }, h);
    const double scale = std::abs(tr.lam);  // |Lam_r|, |Lam_l| <= Lam
    ST_LOOP_CHECK(fails, std::abs(fd_e - tr.lam) <= 1e-6 * scale, "Lam fd=" << fd_e << " an=" << tr.lam);
    ST_LOOP_CHECK(fails, std::abs(fd_r - tr.lam_r) <= 1e-6 * scale, "Lam_r fd=" << fd_r << " an=" << tr.lam_r);
    ST_LOOP_CHECK(fails, std::abs(fd_l - tr.lam_l) <= 1e-6 * scale, "Lam_l fd=" << fd_l << " an=" << tr.lam_l);
    ST_LOOP_CHECK(fails, tr.lam > 0 && tr.lam_r < 0 && tr.lam_l > 0, "signs of the Lambdas");
  }
  CHECK(fails == 0);
}

TEST_CASE("cbf: h' equals the central difference of h along the motion; the printed A sign fails") {
  auto g = st_test::rng(104);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t eligible = 0, printed_wrong = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -50, 50), uniform(g, -50, 50), uniform(g, -4, 4)};
    Obstacle o;
    const double d = std::exp(uniform(g, std::log(0.5), std::log(30.0)));
    const double a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    o.velocity = st_test::coin(g, 0.3) ? Vec2::Zero() : random_vec(g, -2, 2);
    o.radius = uniform(g, 0.1, 3.0);
    o.margin = uniform(g, 0.0, 3.0);
    o.beta = uniform(g, 0.1, 10.0);
    const double u = uniform(g, -3, 3), w = uniform(g, -3, 3), alpha = uniform(g, 0.1, 2.0);
    const double h = 1e-5 * std::min(1.0, d);
    const CbfRow r = cbf_row(pose, u, o, alpha);
    auto moved = [&](double s) {
      Obstacle m = o;
      m.position = o.position + s * o.velocity;
      return cbf_row(integrate_exact(pose, u, w, s), u, m, alpha);
    };
    const CbfRow rp = moved(h), rm = moved(-h);
    const double fd_h = (rp.h - rm.h) / (2 * h);
    const double fd_phio = wrap_angle(rp.phi_o - rm.phi_o) / (2 * h);
    const double an_h = cbf_h_dot(r, w, alpha);
    const double scale = 1.0 + 2 * d * (std::abs(u) + o.velocity.norm()) +
                         o.beta * (std::abs(w) + std::abs(r.phi_o_dot)) + alpha * std::abs(r.h);
    ST_LOOP_CHECK(fails, std::abs(fd_h - an_h) <= 1e-7 * scale, "h' fd=" << fd_h << " an=" << an_h);
    ST_LOOP_CHECK(fails, std::abs(fd_phio - r.phi_o_dot) <= 1e-7 * (1.0 + scale / (d * d)),
                  "phi_o' fd=" << fd_phio << " an=" << r.phi_o_dot);
    // Definition (9) at the point itself.
    const double th = pose.phi - std::atan2(o.position.y() - pose.y, o.position.x() - pose.x);
    const double h_ref = (pose.position() - o.position).squaredNorm() -
                         o.beta * std::cos(th) * std::cos(th) - o.safe_radius() * o.safe_radius();
    ST_LOOP_CHECK(fails, std::abs(r.h - h_ref) <= 1e-12 * (1 + d * d + o.beta), "h " << r.h << " vs " << h_ref);
    ST_LOOP_CHECK(fails, close(r.distance, d, 1e-12), "distance");
    // The constraint row is h' + alpha h >= 0 <=> A w <= b.
    ST_LOOP_CHECK(fails, std::abs((r.b - r.a * w) - (fd_h + alpha * r.h)) <= 1e-7 * scale, "row");
    // The printed sign A = +beta sin(2 (phi - phi_o)) predicts b - A_printed w - alpha h.
    const double a_printed = o.beta * std::sin(2.0 * (pose.phi - r.phi_o));
    const double h_printed = r.b - a_printed * w - alpha * r.h;
    if (std::abs(h_printed - an_h) > 1e-4 * scale) {
      ++eligible;
      if (std::abs(fd_h - h_printed) > 1e-7 * scale) ++printed_wrong;
    }
  }
  CHECK(fails == 0);
  CHECK(eligible > n / 4);
  CHECK(printed_wrong == eligible);
}

namespace {
//! A random step of eq. (7) over the whole range (eta, c, kappa, tau, dt): an infinite gain and
//! dt = 0 with 5 % each, tau = 0 and eta = 0 with the given probabilities, eta down to 1e-300.
std::array<double, 5> draw_eta_step(std::mt19937_64& g, double p_tau0, double p_eta0) {
  const double c = st_test::coin(g, 0.05) ? kInf : std::exp(uniform(g, std::log(1e-3), std::log(1e3)));
  const double kappa = uniform(g, 0.1, 5.0);
  const double tau = st_test::coin(g, p_tau0) ? 0.0 : uniform(g, 0.0, 10.0);
  const double eta = st_test::coin(g, p_eta0) ? 0.0 : std::exp(uniform(g, std::log(1e-300), std::log(10.0)));
  const double dt = st_test::coin(g, 0.05) ? 0.0 : std::exp(uniform(g, std::log(1e-6), std::log(10.0)));
  return {eta, c, kappa, tau, dt};
}
}  // namespace

TEST_CASE("auxiliary system: eta_step_exact's shortcuts give the general formula's bits") {
  // The general formula, exp and expm1 always evaluated (what eta_step_exact did before its
  // shortcuts for tau = 0 and for eta = tau = 0): every result must be the same double.
  const auto general = [](double eta, double c, double kappa, double tau, double dt) {
    const double x = c * kappa * dt;
    const double target = tau / kappa;
    if (!(x < 700.0)) return target;
    const double keep = std::exp(-x);
    const double gain = -std::expm1(-x);
    return std::max(eta * keep + target * gain, 0.0);
  };
  auto g = st_test::rng(106);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // (plain variables, not a structured binding: C++17 lets no lambda capture one)
    const std::array<double, 5> x = draw_eta_step(g, 0.5, 0.4);
    const double eta = x[0], c = x[1], kappa = x[2], tau = x[3], dt = x[4];
    const double a = eta_step_exact(eta, c, kappa, tau, dt), b = general(eta, c, kappa, tau, dt);
    ST_LOOP_CHECK(fails, std::memcmp(&a, &b, sizeof a) == 0,
                  "eta " << eta << " c " << c << " tau " << tau << " dt " << dt << ": " << a << " vs " << b);
  }
  CHECK(fails == 0);
}

namespace {

// A replacement `step` of eta_step_exact (the safe law's eta update, 3.17) against it on 10^5
// random steps of eq. (7) (seeded `seed`; with `short_half`, half of them short enough for the
// series, c kappa dt <= kSeriesMaxX): within 1e-15 of it, never negative or NaN, between eta and
// tau / kappa; and the edge cases (no step, an infinite or NaN gain, a long step).
template <class Step>
void check_eta_step_against_exact(Step step, std::uint64_t seed, bool short_half) {
  auto g = st_test::rng(seed);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::array<double, 5> x = draw_eta_step(g, 0.3, 0.3);
    if (short_half && coin(g) && x[1] < kInf) x[4] = uniform(g, 0.0, 1.0) * kSeriesMaxX / (x[1] * x[2]);
    // (plain variables, not a structured binding: C++17 lets no lambda capture one)
    const double eta = x[0], c = x[1], kappa = x[2], tau = x[3], dt = x[4];
    const double a = step(eta, c, kappa, tau, dt), b = eta_step_exact(eta, c, kappa, tau, dt);
    const double target = tau / kappa;
    const double scale = std::max(eta, target);
    ST_LOOP_CHECK(fails, std::isfinite(a) && a >= 0.0, "eta " << eta << " tau " << tau << ": " << a);
    ST_LOOP_CHECK(fails, std::abs(a - b) <= 1e-15 * scale,
                  "eta " << eta << " c " << c << " tau " << tau << " dt " << dt << ": " << a << " vs " << b);
    ST_LOOP_CHECK(fails, a >= std::min(eta, target) * (1 - 1e-15) && a <= scale * (1 + 1e-15), "range " << a);
  }
  CHECK(fails == 0);
  CHECK(step(2.0, 1.0, 0.5, 1.0, 0.0) == 2.0);
  CHECK(step(2.0, kInf, 0.5, 1.0, 1e-3) == 2.0);
  CHECK(step(0.0, 1.0, 0.5, 0.0, 1e-3) == 0.0);
  CHECK(step(7.0, 1.0, 0.5, 0.0, 1e9) == 0.0);
  CHECK(step(1.0, std::nan(""), 0.5, 1.0, 1e-3) == 2.0);  // NaN gain: the equilibrium
}

}  // namespace

TEST_CASE("auxiliary system: eta_step_one_exp stays within 1e-15 of eta_step_exact and in its range") {
  // The safe law's advance (docs/safe_law.md 3.17) takes keep = 1 - gain: the same convex
  // combination of eta and tau / kappa as eta_step_exact up to rounding, never negative, never NaN.
  check_eta_step_against_exact(eta_step_one_exp, 107, false);
}

TEST_CASE("tracking errors: the sqrt form is within an ulp or two of hypot's, phi_d of atan2's") {
  auto g = st_test::rng(108);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double span = std::exp(uniform(g, std::log(1e-9), std::log(1e6)));
    const Pose pose{uniform(g, -span, span), uniform(g, -span, span), uniform(g, -10.0, 10.0)};
    const Vec2 pd(uniform(g, -span, span), uniform(g, -span, span));
    const TrackingErrors a = tracking_errors_sqrt(pose, pd), b = tracking_errors(pose, pd);
    ST_LOOP_CHECK(fails, std::abs(a.e1 - b.e1) <= 4e-16 * b.e1, "e1 " << a.e1 << " vs " << b.e1);
    ST_LOOP_CHECK(fails, a.xe == b.xe && a.ye == b.ye, "differences differ");
    // phi_d by atan2_series (3.17, second pass): within 3 ulp; e2 = wrap(phi_d - phi) the same
    // up to the 2 pi branch and the rounding of the difference (|phi_d - phi| < 16: 4 ulp of 16)
    ST_LOOP_CHECK(fails, ulp_distance(a.phi_d, b.phi_d) <= 3.0, "phi_d " << a.phi_d << " vs " << b.phi_d);
    ST_LOOP_CHECK(fails, std::abs(std::remainder(a.e2 - b.e2, 2.0 * kPi)) <= 8.0 * kEps * 16.0,
                  "e2 " << a.e2 << " vs " << b.e2);
  }
  CHECK(fails == 0);
}

// ---- series_math.hpp: the safe law's libm replacements (docs/safe_law.md 3.17, second pass) ----

TEST_CASE("series math: e^-x and 1 - e^-x by their series are within 2 ulp of std::exp, -expm1") {
  auto g = st_test::rng(109);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  double worst[2] = {0.0, 0.0};
  for (std::size_t i = 0; i < n; ++i) {
    const double x = (coin(g) ? uniform(g, 0.0, 1.0) : std::exp(uniform(g, std::log(1e-300), 0.0))) *
                     kSeriesMaxX;
    const double a = exp_neg_series(x), b = std::exp(-x);
    const double c = one_minus_exp_neg_series(x), d = -std::expm1(-x);
    worst[0] = std::max(worst[0], ulp_distance(a, b));
    worst[1] = std::max(worst[1], ulp_distance(c, d));
    ST_LOOP_CHECK(fails, ulp_distance(a, b) <= 2.0, "x " << x << ": " << a << " vs " << b);
    ST_LOOP_CHECK(fails, ulp_distance(c, d) <= 2.0, "x " << x << ": " << c << " vs " << d);
  }
  MESSAGE("max ulp: e^-x " << worst[0] << ", 1 - e^-x " << worst[1]);
  CHECK(fails == 0);
  CHECK(exp_neg_series(0.0) == 1.0);
  CHECK(one_minus_exp_neg_series(0.0) == 0.0);
}

TEST_CASE("series math: eta_step_series stays within 1e-15 of eta_step_exact and in its range") {
  check_eta_step_against_exact(eta_step_series, 110, true);
}

TEST_CASE("series math: tan_half_pi(q) is within 3 ulp of std::tan(0.5 kPi q), also near the poles") {
  auto g = st_test::rng(111);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    // uniform on (-1, 1), or 1 - 10^-u near the poles (the transformation's saturation)
    const double q = coin(g) ? uniform(g, -1.0, 1.0)
                             : (coin(g) ? 1.0 : -1.0) * (1.0 - std::pow(10.0, -uniform(g, 0.0, 12.0)));
    const double a = tan_half_pi(q), b = std::tan(0.5 * kPi * q);
    worst = std::max(worst, ulp_distance(a, b));
    ST_LOOP_CHECK(fails, ulp_distance(a, b) <= 3.0, "q " << q << ": " << a << " vs " << b);
  }
  MESSAGE("max ulp " << worst);
  CHECK(fails == 0);
  CHECK(tan_half_pi(0.0) == 0.0);
  CHECK(tan_half_pi(1.0) == std::tan(0.5 * kPi));  // cot of the 6.1e-17 left of pi / 2
  CHECK(tan_half_pi(-0.5) == -tan_half_pi(0.5));
  // the transformation with it: every field close to transform_error's
  for (std::size_t i = 0; i < n / 10; ++i) {
    const double ebar_r = uniform(g, 0.01, 5.0), ebar_l = uniform(g, 0.01, 5.0);
    const double e = uniform(g, -1.2 * ebar_l, 1.2 * ebar_r);
    const Transformed a = transform_error_series(e, ebar_r, ebar_l), b = transform_error(e, ebar_r, ebar_l);
    ST_LOOP_CHECK(fails, a.saturated == b.saturated && a.q == b.q && a.recovery == b.recovery, "e " << e);
    const double xs[4] = {a.zeta, a.lam, a.lam_r, a.lam_l}, ys[4] = {b.zeta, b.lam, b.lam_r, b.lam_l};
    for (int j = 0; j < 4; ++j)  // (plain arrays: doctest's INFO captures what it prints)
      ST_LOOP_CHECK(fails, ulp_distance(xs[j], ys[j]) <= 8.0, "e " << e << ": " << xs[j] << " vs " << ys[j]);
  }
  CHECK(fails == 0);
}

TEST_CASE("series math: atan2_series is within 3 ulp of std::atan2, special values by it") {
  auto g = st_test::rng(112);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = std::exp(uniform(g, -60.0, 60.0));
    const double y = uniform(g, -1.0, 1.0) * s * (coin(g, 0.2) ? 1e-9 : 1.0);
    const double x = uniform(g, -1.0, 1.0) * s * (coin(g, 0.2) ? 1e-9 : 1.0);
    const double a = atan2_series(y, x), b = std::atan2(y, x);
    worst = std::max(worst, ulp_distance(a, b));
    ST_LOOP_CHECK(fails, ulp_distance(a, b) <= 3.0, "(" << y << ", " << x << "): " << a << " vs " << b);
  }
  MESSAGE("max ulp " << worst);
  CHECK(fails == 0);
  for (const double y : {0.0, -0.0, 1.0, -1.0, kInf, -kInf})
    for (const double x : {0.0, -0.0, 1.0, -1.0, kInf, -kInf}) {
      const double a = atan2_series(y, x), b = std::atan2(y, x);
      CHECK(std::memcmp(&a, &b, sizeof a) == 0);
    }
  CHECK(std::isnan(atan2_series(kNaN, 1.0)));
  CHECK(atan2_series(1.0, 1.0) == std::atan2(1.0, 1.0));
}

TEST_CASE("series math: sin_cos_series is within 2^-52 of std::sin, std::cos") {
  auto g = st_test::rng(113);
  const std::size_t n = st_test::scaled(1, 100000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // wide, moderate, and next to multiples of pi / 2 (where the reduction cancels)
    const int kind = st_test::uniform_int(g, 0, 2);
    const double phi = kind == 0   ? uniform(g, -1e5, 1e5)
                       : kind == 1 ? uniform(g, -10.0, 10.0)
                                   : 0.5 * kPi * st_test::uniform_int(g, -40, 40) + uniform(g, -1e-8, 1e-8);
    double s = 0.0, c = 0.0;
    sin_cos_series(phi, s, c);
    ST_LOOP_CHECK(fails, std::abs(s - std::sin(phi)) <= 2.0 * kEps && std::abs(c - std::cos(phi)) <= 2.0 * kEps,
                  "phi " << phi << ": " << s << ", " << c);
    ST_LOOP_CHECK(fails, std::abs(s) <= 1.0 && std::abs(c) <= 1.0, "phi " << phi);
  }
  CHECK(fails == 0);
  double s = 0.0, c = 0.0;
  sin_cos_series(0.0, s, c);
  CHECK((s == 0.0 && c == 1.0));
  sin_cos_series(2e5, s, c);  // beyond the reduction's range: libm
  CHECK((s == std::sin(2e5) && c == std::cos(2e5)));
}

TEST_CASE("auxiliary system: eta_step_exact equals the analytic solution and small-step RK4") {
  auto g = st_test::rng(105);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double c = std::exp(uniform(g, std::log(1e-2), std::log(1e2)));
    const double kappa = uniform(g, 0.1, 5.0);
    const double tau = st_test::coin(g, 0.3) ? 0.0 : uniform(g, 0.0, 10.0);
    const double eta = st_test::coin(g, 0.3) ? 0.0 : uniform(g, 0.0, 10.0);
    const double dt = std::exp(uniform(g, std::log(1e-6), std::log(10.0)));
    const double target = tau / kappa;
    const double next = eta_step_exact(eta, c, kappa, tau, dt);
    const double analytic = target + (eta - target) * std::exp(-c * kappa * dt);
    const double scale = std::max(eta, target) + 1e-300;
    ST_LOOP_CHECK(fails, std::abs(next - analytic) <= 1e-13 * scale,
                  "exact step " << next << " vs analytic " << analytic);
    // Inside [min(eta, tau / kappa), max(eta, tau / kappa)]: never negative.
    ST_LOOP_CHECK(fails, next >= 0.0 && next >= std::min(eta, target) * (1 - 1e-14) &&
                             next <= std::max(eta, target) * (1 + 1e-14),
                  "range " << next);
    // Semigroup: two steps equal one step over the sum.
    const double dt1 = uniform(g, 0.0, dt);
    const double two = eta_step_exact(eta_step_exact(eta, c, kappa, tau, dt1), c, kappa, tau, dt - dt1);
    ST_LOOP_CHECK(fails, std::abs(two - next) <= 1e-12 * scale, "semigroup " << two << " vs " << next);
    // Explicit integration of eta' = eta_rate(c, kappa, eta, tau) (independent of the formula).
    const double x = c * kappa * dt;
    if (i % 50 == 0 && x <= 1000.0) {
      // RK4 on this linear ODE has global error ~ (x / steps)^4 / 120 of the deviation.
      const int steps = static_cast<int>(std::max(100.0, 200.0 * x));
      const double hh = dt / steps;
      double y = eta;
      for (int k = 0; k < steps; ++k) {
        const double k1 = eta_rate(c, kappa, y, tau);
        const double k2 = eta_rate(c, kappa, y + 0.5 * hh * k1, tau);
        const double k3 = eta_rate(c, kappa, y + 0.5 * hh * k2, tau);
        const double k4 = eta_rate(c, kappa, y + hh * k3, tau);
        y += hh / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
      }
      ST_LOOP_CHECK(fails, std::abs(y - next) <= 1e-9 * scale, "RK4 " << y << " vs exact " << next << " c=" << c << " kappa=" << kappa << " tau=" << tau << " eta=" << eta << " dt=" << dt << " steps=" << steps);
    }
  }
  CHECK(fails == 0);
  // Limits: dt -> 0 keeps eta, huge or infinite gain or dt jumps to the equilibrium tau / kappa.
  CHECK(eta_step_exact(2.0, 1.0, 0.5, 1.0, 0.0) == 2.0);
  CHECK(eta_step_exact(2.0, kInf, 0.5, 1.0, 1e-3) == 2.0);  // 1 / 0.5
  CHECK(eta_step_exact(0.0, 1.0, 0.5, 3.0, 1e9) == doctest::Approx(6.0));
  CHECK(eta_step_exact(7.0, 1.0, 0.5, 0.0, 1e9) == 0.0);
  CHECK(eta_rate(2.0, 0.5, 1.0, 3.0) == doctest::Approx(2.0 * (-0.5 + 3.0)));
}

TEST_CASE("auxiliary system: gain identities -Lam/Lam_r = S/(e + ebar_l), Lam/Lam_l = S/(ebar_r - e)") {
  auto g = st_test::rng(106);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double S = std::exp(uniform(g, std::log(1e-2), std::log(1e2)));
    const double ebar_r = uniform(g, -0.5, 1.5) * S, ebar_l = S - ebar_r;
    const double e = -ebar_l + 0.5 * (1.0 + uniform(g, -0.99, 0.99)) * S;
    const Transformed tr = transform_error(e, ebar_r, ebar_l);
    const AuxiliaryGains ga = auxiliary_gains(e, ebar_r, ebar_l);
    ST_LOOP_CHECK(fails, close(-tr.lam / tr.lam_r, S / (e + ebar_l), 1e-9), "c_r from Lambdas");
    ST_LOOP_CHECK(fails, close(tr.lam / tr.lam_l, S / (ebar_r - e), 1e-9), "c_l from Lambdas");
    ST_LOOP_CHECK(fails, close(ga.c_r, -tr.lam / tr.lam_r, 1e-9), "auxiliary_gains c_r " << ga.c_r);
    ST_LOOP_CHECK(fails, close(ga.c_l, tr.lam / tr.lam_l, 1e-9), "auxiliary_gains c_l " << ga.c_l);
    ST_LOOP_CHECK(fails, ga.c_r > 1.0 - 1e-12 && ga.c_l > 1.0 - 1e-12, "gains >= 1 inside the band");
  }
  CHECK(fails == 0);
  // Outside the band (or an empty band) the gains are +inf: the exact update jumps to tau/kappa.
  CHECK(auxiliary_gains(-2.0, 1.0, 1.0).c_r == kInf);
  CHECK(auxiliary_gains(2.0, 1.0, 1.0).c_l == kInf);
  CHECK(auxiliary_gains(0.0, -1.0, 1.0).c_r == kInf);  // S = 0
}

TEST_CASE("auxiliary system: proximity input tau of eq. (7)") {
  const double R = 1.5, iota = 4.0, cap = 1e6;
  for (double d : {1.6, 2.0, 3.0, 4.0, 5.0, 5.9, 5.999999}) {
    const double r = iota * R - d;
    const double expected = std::min(cap, 0.5 * (1.0 + 1.0) * (std::exp(r / (d - R)) - 1.0));
    CHECK(proximity_tau(d, R, iota, cap) == doctest::Approx(expected).epsilon(1e-12));
  }
  CHECK(proximity_tau(6.0, R, iota, cap) == 0.0);   // r = 0: sign(0) + 1 = 1, exp(0) - 1 = 0
  CHECK(proximity_tau(6.0001, R, iota, cap) == 0.0);
  CHECK(proximity_tau(100.0, R, iota, cap) == 0.0);
  CHECK(proximity_tau(1.5, R, iota, cap) == cap);   // on the obstacle
  CHECK(proximity_tau(0.0, R, iota, cap) == cap);   // inside it
  CHECK(proximity_tau(1.5 + 1e-9, R, iota, cap) == cap);
  CHECK(proximity_tau(kNaN, R, iota, cap) == 0.0);
  // Continuous at iota R and increasing towards the obstacle.
  CHECK(proximity_tau(6.0 - 1e-9, R, iota, cap) < 1e-8);
  double prev = 0.0;
  for (double d = 6.0; d > 1.5; d -= 0.01) {
    const double t = proximity_tau(d, R, iota, cap);
    CHECK(t >= prev);
    prev = t;
  }
}

TEST_CASE("trajectories: velocity equals the central difference of position") {
  auto g = st_test::rng(107);
  const std::size_t n = st_test::scaled(20, 500);
  int fails = 0;
  auto check = [&](const Trajectory& traj, double t, double h, const char* what) {
    const ReferenceSample s = traj.sample(t);
    const Vec2 fd = (traj.sample(t + h).position - traj.sample(t - h).position) / (2 * h);
    const double scale = 1.0 + s.velocity.norm() + 1e-12 * s.position.norm() / h;
    ST_LOOP_CHECK(fails, (fd - s.velocity).norm() <= 1e-7 * scale,
                  what << " t=" << t << " fd=(" << fd.x() << "," << fd.y() << ") v=(" << s.velocity.x()
                       << "," << s.velocity.y() << ")");
  };
  for (std::size_t i = 0; i < n; ++i) {
    const double t = uniform(g, -100.0, 300.0);
    Sinusoid sn{uniform(g, -2, 2), uniform(g, -20, 20), uniform(g, -1, 1), uniform(g, -9, 9), uniform(g, -9, 9)};
    check(sn, t, 1e-4 / (1 + std::abs(sn.omega)), "Sinusoid");
    Line ln{random_vec(g, -50, 50), random_vec(g, -3, 3)};
    check(ln, t, 1e-4, "Line");
    Circle ci{random_vec(g, -50, 50), uniform(g, 0.1, 30), uniform(g, -2, 2), uniform(g, -kPi, kPi)};
    check(ci, t, 1e-4 / (1 + std::abs(ci.omega)), "Circle");
    Lemniscate le{random_vec(g, -50, 50), uniform(g, 0.1, 30), uniform(g, -2, 2)};
    check(le, t, 1e-4 / (1 + std::abs(le.omega)), "Lemniscate");
  }
  // The paper's reference: p_d = col(0.5 t, -10 sin(0.05 t)).
  const Sinusoid paper{};
  for (double t : {0.0, 10.0, 123.0, 300.0}) {
    CHECK(paper.sample(t).position.x() == doctest::Approx(0.5 * t));
    CHECK(paper.sample(t).position.y() == doctest::Approx(-10.0 * std::sin(0.05 * t)));
  }
  // SampledTrajectory inside its range, away from the knots (it is C1, not C2, at knots).
  for (std::size_t i = 0; i < n; ++i) {
    const int m = st_test::uniform_int(g, 2, 20);
    std::vector<double> ts(m);
    std::vector<Vec2> ps(m), vs(m);
    double t = uniform(g, -10, 10);
    for (int k = 0; k < m; ++k) {
      ts[k] = t;
      t += uniform(g, 0.1, 5.0);
      ps[k] = random_vec(g, -20, 20);
      vs[k] = random_vec(g, -5, 5);
    }
    const SampledTrajectory st(ts, ps, vs);
    const Trajectory tr(st);
    const int k = st_test::uniform_int(g, 0, m - 2);
    const double hk = ts[k + 1] - ts[k];
    const double tt = ts[k] + uniform(g, 0.01, 0.99) * hk;
    check(tr, tt, 1e-5 * hk, "SampledTrajectory");
    // Interpolates the samples exactly and is C1 at interior knots.
    for (int j = 0; j < m; ++j) {
      const ReferenceSample at = st.sample(ts[j]);
      ST_LOOP_CHECK(fails, at.position == ps[j], "knot position " << j);
      ST_LOOP_CHECK(fails, at.velocity == vs[j], "knot velocity " << j);  // also at t_0, t_N (documented)
      if (j > 0 && j < m - 1) {
        const double tl = std::nextafter(ts[j], -kInf);
        const ReferenceSample left = st.sample(tl);
        const double sc = 1.0 + ps[j].norm() + vs[j].norm();
        ST_LOOP_CHECK(fails, (left.position - ps[j]).norm() <= 1e-12 * sc, "C0 at knot " << j);
        ST_LOOP_CHECK(fails, (left.velocity - vs[j]).norm() <= 1e-9 * sc, "C1 at knot " << j);
        const ReferenceSample right = st.sample(std::nextafter(ts[j], kInf));
        ST_LOOP_CHECK(fails, (right.position - ps[j]).norm() <= 1e-12 * sc, "C0 right of knot " << j);
        ST_LOOP_CHECK(fails, (right.velocity - vs[j]).norm() <= 1e-9 * sc, "C1 right of knot " << j);
      }
    }
    // Held with zero velocity before the first and after the last sample (documented).
    ST_LOOP_CHECK(fails, st.sample(ts[0] - 1.0).position == ps[0], "held before");
    ST_LOOP_CHECK(fails, st.sample(ts[0] - 1.0).velocity == Vec2::Zero(), "zero velocity before");
    ST_LOOP_CHECK(fails, st.sample(ts[m - 1] + 1.0).position == ps[m - 1], "held after");
    ST_LOOP_CHECK(fails, st.sample(ts[m - 1] + 1.0).velocity == Vec2::Zero(), "zero velocity after");
    // The Trajectory wrapper dispatches to the same sample.
    ST_LOOP_CHECK(fails, tr.sample(tt).position == st.sample(tt).position, "Trajectory dispatch");
  }
  CHECK(fails == 0);
}

TEST_CASE("wheels: forward(inverse(v)) = v and saturation keeps u/w within max_wheel_speed") {
  auto g = st_test::rng(108);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t saturated = 0;
  for (std::size_t i = 0; i < n; ++i) {
    MecanumWheels mw{uniform(g, 0.02, 1.0), uniform(g, 0.02, 1.0), uniform(g, 0.01, 0.3), kInf};
    DifferentialWheels dw{uniform(g, 0.05, 2.0), uniform(g, 0.01, 0.3), kInf};
    const double vx = uniform(g, -5, 5), vy = uniform(g, -5, 5), w = uniform(g, -5, 5);
    const double sc = 1.0 + std::abs(vx) + std::abs(vy) + std::abs(w);
    const auto fm = mw.forward(mw.inverse(vx, vy, w));
    ST_LOOP_CHECK(fails, std::abs(fm[0] - vx) + std::abs(fm[1] - vy) + std::abs(fm[2] - w) <= 1e-12 * sc,
                  "mecanum round trip");
    const auto fdw = dw.forward(dw.inverse(vx, 0.0, w));
    ST_LOOP_CHECK(fails, std::abs(fdw[0] - vx) + std::abs(fdw[1]) + std::abs(fdw[2] - w) <= 1e-12 * sc,
                  "differential round trip");
    // Saturation: one common scale, so u/w (the path curvature) is kept.
    mw.max_wheel_speed = uniform(g, 1.0, 100.0);
    dw.max_wheel_speed = uniform(g, 1.0, 100.0);
    auto check_sat = [&](const auto& wheels, const std::string& what) {
      const auto c = wheel_command(wheels, vx, w);
      double peak = 0.0, peak_raw = 0.0;
      for (double s : c.speeds) peak = std::max(peak, std::abs(s));
      for (double s : wheels.inverse(vx, 0.0, w)) peak_raw = std::max(peak_raw, std::abs(s));
      // Exact bound: see the regression test case below.
      ST_LOOP_CHECK(fails, peak <= wheels.max_wheel_speed,
                    what << " peak " << peak << " > " << wheels.max_wheel_speed);
      ST_LOOP_CHECK(fails, c.saturated == (peak_raw > wheels.max_wheel_speed), what << " flag");
      ST_LOOP_CHECK(fails, std::abs(c.u * w - c.w * vx) <= 1e-12 * std::abs(vx * w) + 1e-300, what << " ratio");
      ST_LOOP_CHECK(fails, c.scale > 0.0 && c.scale <= 1.0, what << " scale " << c.scale);
      ST_LOOP_CHECK(fails, close(c.u, c.scale * vx, 1e-15) && close(c.w, c.scale * w, 1e-15), what << " u,w");
      const auto again = wheels.inverse(c.u, 0.0, c.w);
      for (std::size_t k = 0; k < again.size(); ++k)
        ST_LOOP_CHECK(fails, close(again[k], c.speeds[k], 1e-12), what << " speeds = inverse(u, w)");
      if (c.saturated) {
        ++saturated;
        ST_LOOP_CHECK(fails, close(peak, wheels.max_wheel_speed, 1e-12), what << " not maximal");
      } else {
        ST_LOOP_CHECK(fails, c.u == vx && c.w == w && c.scale == 1.0, what << " unsaturated changed");
      }
    };
    check_sat(mw, "mecanum");
    check_sat(dw, "differential");
  }
  CHECK(fails == 0);
  CHECK(saturated > n / 4);
  // Conventions: forward motion drives all wheels equally; turning left speeds up the right side.
  const MecanumWheels mw{};
  const auto fwd = mw.inverse(1.0, 0.0, 0.0);
  CHECK(fwd[0] == fwd[1]);
  CHECK(fwd[2] == fwd[3]);
  CHECK(fwd[0] == doctest::Approx(1.0 / mw.radius));
  const auto turn = mw.inverse(0.0, 0.0, 1.0);
  CHECK(turn[0] < 0.0);
  CHECK(turn[1] > 0.0);
  CHECK(turn[2] < 0.0);
  CHECK(turn[3] > 0.0);
  const DifferentialWheels dw{};
  const auto dturn = dw.inverse(0.0, 0.0, 1.0);
  CHECK(dturn[0] < 0.0);
  CHECK(dturn[1] > 0.0);
}

// Regression: the saturated speeds s * (max / peak) used to round to max * (1 + 2^-52) for a few
// percent of saturated commands, which a driver enforcing |speed| <= max strictly would reject.
TEST_CASE("wheels: saturated speeds never exceed max_wheel_speed (exact bound)") {
  auto g = st_test::rng(110);
  const std::size_t n = st_test::scaled(10, 1000);
  std::size_t over = 0, saturated = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    MecanumWheels mw{uniform(g, 0.02, 1.0), uniform(g, 0.02, 1.0), uniform(g, 0.01, 0.3),
                     uniform(g, 1.0, 100.0)};
    const auto c = wheel_command(mw, uniform(g, -5, 5), uniform(g, -5, 5));
    if (!c.saturated) continue;
    ++saturated;
    for (double s : c.speeds) {
      if (std::abs(s) > mw.max_wheel_speed) {
        ++over;
        worst = std::max(worst, std::abs(s) / mw.max_wheel_speed - 1.0);
        break;
      }
    }
  }
  INFO(over << " of " << saturated << " saturated commands exceed max_wheel_speed, worst by a factor 1 + "
            << worst);
  CHECK(saturated > 0);
  CHECK(over == 0);
}

TEST_CASE("unicycle: integrate_exact equals fine RK4; RK4 has fourth-order global error") {
  auto g = st_test::rng(109);
  const std::size_t n = st_test::scaled(100, 200);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose p{uniform(g, -50, 50), uniform(g, -50, 50), uniform(g, -10, 10)};
    const double u = uniform(g, -3, 3);
    const double dt = std::exp(uniform(g, std::log(1e-3), std::log(5.0)));
    double w;
    switch (i % 4) {
      case 0: w = 0.0; break;
      case 1: w = st_test::log_uniform_signed(g, 1e-8, 1e-4) / dt; break;  // around the series switch
      default: w = uniform(g, -3, 3);
    }
    const Pose ex = integrate_exact(p, u, w, dt);
    const int steps = 200 + static_cast<int>(std::abs(w) * dt * 100.0);
    Pose r = p;
    for (int k = 0; k < steps; ++k) r = integrate_rk4(r, u, w, dt / steps);
    const double sc = 1.0 + std::abs(u) * dt;
    // Nearly straight arcs (|w dt| <= 1e-4): RK4 is exact up to accumulated rounding, so is the series.
    const double tol = std::abs(w * dt) <= 1e-4
                           ? 1e-13 * std::abs(u) * dt + steps * 4e-16 * (1 + std::abs(p.x) + std::abs(p.y) + std::abs(u) * dt)
                           : 1e-9 * sc;
    ST_LOOP_CHECK(fails, std::hypot(ex.x - r.x, ex.y - r.y) <= tol,
                  "exact vs RK4 position, w dt=" << w * dt << " err " << std::hypot(ex.x - r.x, ex.y - r.y));
    ST_LOOP_CHECK(fails, std::abs(ex.phi - r.phi) <= 1e-12 * (1 + std::abs(p.phi)), "heading");
    // A negative dt runs the arc backwards exactly.
    const Pose back = integrate_exact(ex, u, w, -dt);
    ST_LOOP_CHECK(fails, std::hypot(back.x - p.x, back.y - p.y) <= 1e-9 * sc, "backwards");
  }
  CHECK(fails == 0);
  // Straight line and a quarter circle, exactly.
  const Pose s = integrate_exact(Pose{1, 2, kPi / 2}, 2.0, 0.0, 3.0);
  CHECK(s.x == doctest::Approx(1.0).epsilon(1e-14));
  CHECK(s.y == doctest::Approx(8.0));
  const Pose q = integrate_exact(Pose{0, 0, 0}, 1.0, 1.0, kPi / 2);  // unit circle about (0, 1)
  CHECK(q.x == doctest::Approx(1.0));
  CHECK(q.y == doctest::Approx(1.0));
  CHECK(q.phi == doctest::Approx(kPi / 2));
  // Continuity across the small-angle switch |w dt| = 1e-6.
  const Pose a = integrate_exact(Pose{0, 0, 0.3}, 1.0, 0.999999e-6, 1.0);
  const Pose b = integrate_exact(Pose{0, 0, 0.3}, 1.0, 1.000001e-6, 1.0);
  CHECK(std::hypot(a.x - b.x, a.y - b.y) < 1e-9);
  // Order: over a fixed horizon, halving dt divides the RK4 error by ~16.
  for (double w : {0.5, 1.0, 2.0}) {
    const double T = 4.0, u = 1.5;
    const Pose ref = integrate_exact(Pose{0.3, -0.2, 0.1}, u, w, T);
    double err[3];
    int k = 0;
    for (double dt : {0.2, 0.1, 0.05}) {
      Pose r{0.3, -0.2, 0.1};
      const int steps = static_cast<int>(std::lround(T / dt));
      for (int j = 0; j < steps; ++j) r = integrate_rk4(r, u, w, dt);
      err[k++] = std::hypot(r.x - ref.x, r.y - ref.y);
    }
    INFO("w=" << w << " errors " << err[0] << " " << err[1] << " " << err[2]);
    CHECK(err[0] / err[1] > 13.0);
    CHECK(err[0] / err[1] < 19.0);
    CHECK(err[1] / err[2] > 14.0);
    CHECK(err[1] / err[2] < 18.0);
  }
}
