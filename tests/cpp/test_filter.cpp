// AngularSpeedFilter::solve (QP 11 in closed form) against an independent reference:
//  * feasible instances: enumerate the candidates {w*, b_k / A_k, +-w_max}, keep those that satisfy
//    every row and the box, take the one nearest w*;
//  * infeasible instances: minimise f(w) = sum_k max(0, A_k w - b_k)^2 over the box by a
//    golden-section search (f is convex) and locate the unique minimiser by bisection of the sign
//    of f' over the ordered doubles (exact to the last bit).
#include <doctest/doctest.h>

#include <safetrack/filter.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "test_config.hpp"

using safetrack::AngularSpeedFilter;
using safetrack::FilterResult;
using safetrack::kInf;
using st_test::uniform;

namespace {

constexpr double kBracket = 1e150;  // search range of the reference (all breakpoints lie inside)

double violation_sq(const double* a, const double* b, std::size_t n, double w) {
  double f = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double v = std::max(0.0, a[k] * w - b[k]);
    f += v * v;
  }
  return f;
}

double slope(const double* a, const double* b, std::size_t n, double w) {
  double s = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double v = a[k] * w - b[k];
    if (v > 0.0) s += a[k] * v;
  }
  return s;
}

// Row k holds at c with relative tolerance tol (rows with A = 0 hold exactly when b >= 0).
bool row_holds(double a, double b, double c, double tol) {
  if (a == 0.0) return b >= 0.0;
  return a * c - b <= tol * (std::abs(b) + std::abs(a * c));
}

struct Reference {
  bool found = false;         // the rows with A != 0 and the box have a common point
  double w = 0.0;             // reference answer
  bool zero_violated = false; // some A = 0 row has b < 0
  bool feasible() const { return found && !zero_violated; }
};

// Candidate enumeration with tolerance tol. Returns found = false when no candidate works.
Reference enumerate(double w_star, const double* a, const double* b, std::size_t n, double w_max,
                    double tol) {
  Reference r;
  for (std::size_t k = 0; k < n; ++k)
    if (a[k] == 0.0 && b[k] < 0.0) r.zero_violated = true;
  double best = 0.0, best_dist = kInf;
  auto consider = [&](double c) {
    if (!std::isfinite(c) || !(std::abs(c) <= w_max)) return;
    for (std::size_t k = 0; k < n; ++k)
      if (a[k] != 0.0 && !row_holds(a[k], b[k], c, tol)) return;
    const double d = std::abs(c - w_star);
    if (d < best_dist) {
      best_dist = d;
      best = c;
    }
  };
  consider(w_star);
  for (std::size_t k = 0; k < n; ++k)
    if (a[k] != 0.0) consider(b[k] / a[k]);
  if (std::isfinite(w_max)) {
    consider(w_max);
    consider(-w_max);
  }
  r.found = best_dist < kInf;
  r.w = best;
  return r;
}

// Golden-section search of the convex f over the box. f is monotone outside the hull of the
// breakpoints b_k / A_k, so the search runs on that hull intersected with the box (in linear
// space: an ordered-bits parametrisation would compare values that are equal only by rounding).
double golden_min(const double* a, const double* b, std::size_t n, double w_max) {
  double lo = kInf, hi = -kInf;
  for (std::size_t k = 0; k < n; ++k) {
    if (a[k] == 0.0) continue;
    const double t = b[k] / a[k];
    if (!std::isfinite(t)) continue;
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  if (!(lo <= hi)) return 0.0;  // no row with A != 0: f is constant
  if (lo > w_max) return w_max;
  if (hi < -w_max) return -w_max;
  lo = std::max(lo, -w_max);
  hi = std::min(hi, w_max);
  auto f = [&](double w) { return violation_sq(a, b, n, w); };
  // Both interior points are recomputed every iteration: reusing one (the textbook variant)
  // lets rounding drift it out of order when the bracket shrinks over many decades.
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = lo, x2 = hi;
  for (int it = 0; it < 4000 && hi - lo > 1e-15 * (1.0 + std::abs(lo) + std::abs(hi)); ++it) {
    x1 = hi - r * (hi - lo);
    x2 = lo + r * (hi - lo);
    if (f(x1) <= f(x2)) hi = x2; else lo = x1;
  }
  double best = lo;
  for (double c : {x1, x2, hi})
    if (f(c) < f(best)) best = c;
  return best;
}

// Unique minimiser of f over [lo, hi] when it is strictly convex around it: the smallest w with
// slope(w) >= 0, found by bisection over the ordered doubles.
double slope_root(const double* a, const double* b, std::size_t n, double lo, double hi) {
  if (slope(a, b, n, lo) >= 0.0) return lo;
  if (slope(a, b, n, hi) <= 0.0) return hi;
  std::uint64_t l = st_test::ordered_bits(lo), h = st_test::ordered_bits(hi);  // s(l) < 0 < s(h)
  while (h - l > 1) {
    const std::uint64_t m = l + (h - l) / 2;
    if (slope(a, b, n, st_test::from_ordered_bits(m)) < 0.0) l = m; else h = m;
  }
  return st_test::from_ordered_bits(h);
}

struct Stats {
  std::size_t feasible = 0, inconsistent = 0, box = 0, zero_row = 0, ambiguous = 0;
};

// Compare one instance with the reference. Returns the number of failed properties.
int check_instance(AngularSpeedFilter& filter, double w_star, const double* a, const double* b,
                   std::size_t n, double w_max, Stats& st) {
  int fails = 0;
  std::array<double, 128> viol{};
  if (n > viol.size()) { FAIL("instance too large"); }
  const FilterResult r = filter.solve(w_star, a, b, n, w_max, viol.data());
  const double w = r.w;

  // Fields that do not need the reference.
  double lower = -kInf, upper = kInf;
  for (std::size_t k = 0; k < n; ++k) {
    if (a[k] > 0.0) upper = std::min(upper, b[k] / a[k]);
    if (a[k] < 0.0) lower = std::max(lower, b[k] / a[k]);
  }
  int violated = 0;
  double max_v = 0.0;
  bool viol_ok = true;
  for (std::size_t k = 0; k < n; ++k) {
    const double v = std::max(0.0, a[k] * w - b[k]);
    viol_ok = viol_ok && viol[k] == v;
    if (v > 1e-9 * (1.0 + std::abs(b[k]))) ++violated;
    max_v = std::max(max_v, v);
  }
  const auto ctx = [&] {
    std::string s = "w*=" + std::to_string(w_star) + " w_max=" + std::to_string(w_max) + " rows:";
    for (std::size_t k = 0; k < n; ++k) s += " (" + std::to_string(a[k]) + "," + std::to_string(b[k]) + ")";
    return s + " -> w=" + std::to_string(w);
  };
  ST_LOOP_CHECK(fails, std::isfinite(w), ctx());
  ST_LOOP_CHECK(fails, std::abs(w) <= w_max, ctx());
  ST_LOOP_CHECK(fails, r.lower == lower && r.upper == upper, "lower/upper " << ctx());
  ST_LOOP_CHECK(fails, r.modified == (w != w_star), "modified " << ctx());
  ST_LOOP_CHECK(fails, viol_ok && r.max_violation == max_v && r.violated == violated,
                "violations " << ctx());

  const Reference tight = enumerate(w_star, a, b, n, w_max, 1e-13);
  const Reference loose = enumerate(w_star, a, b, n, w_max, 1e-9);
  // Near-degenerate interval (or interval touching the box): feasibility is decided by rounding.
  auto near = [](double x, double y) {  // x - y is zero up to rounding of x and y
    return std::isfinite(x) && std::isfinite(y) && std::abs(x - y) <= 1e-12 * (1.0 + std::abs(x) + std::abs(y));
  };
  const bool degenerate = near(upper, lower) || near(w_max, lower) || near(upper, -w_max);
  if (degenerate || tight.found != loose.found || (tight.found && tight.w != loose.w)) {
    // A near-tie within the tolerances: only the optimality of f is asserted.
    ++st.ambiguous;
    const double wt = golden_min(a, b, n, w_max);
    const double ft = violation_sq(a, b, n, wt), fw = violation_sq(a, b, n, w);
    ST_LOOP_CHECK(fails, fw <= ft + 1e-10 * (1.0 + ft), "ambiguous: f(w)=" << fw << " f_ref=" << ft << " " << ctx());
    return fails;
  }
  if (tight.found) {
    // The rows with A != 0 and the box intersect: the answer is the nearest point to w*.
    if (tight.zero_violated) ++st.zero_row; else ++st.feasible;
    ST_LOOP_CHECK(fails, std::abs(w - tight.w) <= 1e-9 * (1.0 + std::abs(tight.w)),
                  "feasible: w_ref=" << tight.w << " " << ctx());
    ST_LOOP_CHECK(fails, r.feasible == tight.feasible(), "feasible flag " << ctx());
    if (tight.feasible()) ST_LOOP_CHECK(fails, r.violated == 0, "violated rows at a feasible w " << ctx());
    return fails;
  }
  // Infeasible: least violation over the box (kept hard).
  if (lower <= upper) ++st.box; else ++st.inconsistent;
  ST_LOOP_CHECK(fails, !r.feasible, "feasible flag (infeasible instance) " << ctx());
  const double wt = golden_min(a, b, n, w_max);
  const double ft = violation_sq(a, b, n, wt), fw = violation_sq(a, b, n, w);
  ST_LOOP_CHECK(fails, fw <= ft + 1e-10 * (1.0 + ft), "f(w)=" << fw << " f_golden=" << ft << " " << ctx());
  const double lo = std::max(-w_max, -kBracket), hi = std::min(w_max, kBracket);
  // The minimiser is unique here (strictly convex between the inconsistent bounds; strictly
  // monotone towards a box end otherwise): compare the location too.
  const double wr = slope_root(a, b, n, lo, hi);
  double saa = 0.0, cond = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (a[k] * wr - b[k] > -1e-9 * (1 + std::abs(b[k]))) saa += a[k] * a[k];
    cond += std::abs(a[k]) * (std::abs(a[k] * wr) + std::abs(b[k]));
  }
  const double tol_w = 1e-9 * (1.0 + std::abs(wr)) + (saa > 0 ? 1e-12 * cond / saa : 0.0);
  ST_LOOP_CHECK(fails, std::abs(w - wr) <= tol_w, "minimiser w_ref=" << wr << " tol=" << tol_w << " " << ctx());
  // The two reference methods agree with each other.
  const double fr = violation_sq(a, b, n, wr);
  ST_LOOP_CHECK(fails, std::abs(fr - ft) <= 1e-9 * (1.0 + ft), "reference: f(bisection)=" << fr << " f(golden)=" << ft << " wr=" << wr << " wt=" << wt << " " << ctx());
  return fails;
}

// One random instance into a, b (n rows).
struct Gen {
  std::mt19937_64& g;
  double w_star = 0.0, w_max = kInf;
  double a[128] = {}, b[128] = {};
  std::size_t n = 0;

  double random_a() {
    const double p = uniform(g, 0.0, 1.0);
    if (p < 0.1) return 0.0;
    if (p < 0.2) return st_test::log_uniform_signed(g, 1e-60, 1e-10);  // no denormal products
    return st_test::log_uniform_signed(g, 1e-3, 10.0);
  }
  void make(std::size_t rows, double p_tight = 0.03) {
    n = rows;
    w_star = st_test::coin(g, 0.05) ? 0.0 : uniform(g, -20.0, 20.0);
    w_max = st_test::coin(g) ? kInf : uniform(g, 0.05, 15.0);
    const bool constructed = st_test::coin(g, 0.4);
    const double w0 = uniform(g, -std::min(w_max, 20.0), std::min(w_max, 20.0));
    for (std::size_t k = 0; k < n; ++k) {
      a[k] = random_a();
      if (constructed) {  // w0 satisfies every row
        const double slack = st_test::coin(g, p_tight) ? 0.0 : uniform(g, 0.0, 10.0);
        b[k] = a[k] * w0 + slack;
      } else {
        b[k] = st_test::coin(g, 0.05) ? 0.0 : uniform(g, -10.0, 10.0);
      }
    }
  }
};

}  // namespace

TEST_CASE("filter: count() random instances against the independent reference") {
  auto g = st_test::rng(301);
  const std::size_t n_inst = std::max<std::size_t>(st_test::count(), 1000);
  AngularSpeedFilter filter(12);
  Gen gen{g};
  Stats st;
  int fails = 0;
  for (std::size_t i = 0; i < n_inst; ++i) {
    gen.make(static_cast<std::size_t>(st_test::uniform_int(g, 0, 12)));
    fails += check_instance(filter, gen.w_star, gen.a, gen.b, gen.n, gen.w_max, st);
    if (fails > 10) break;
  }
  INFO("feasible " << st.feasible << ", inconsistent " << st.inconsistent << ", box-excluded " << st.box
                   << ", violated A=0 row " << st.zero_row << ", ambiguous " << st.ambiguous);
  CHECK(fails == 0);
  // Every class is exercised; near-ties stay rare.
  CHECK(st.feasible > n_inst / 10);
  CHECK(st.inconsistent > n_inst / 10);
  CHECK(st.box > n_inst / 100);
  CHECK(st.zero_row > n_inst / 100);
  CHECK(st.ambiguous < n_inst / 100);
}

TEST_CASE("filter: n = 100 rows against the reference") {
  auto g = st_test::rng(302);
  AngularSpeedFilter filter(100);
  Gen gen{g};
  Stats st;
  int fails = 0;
  const std::size_t reps = st_test::scaled(100, 200);
  for (std::size_t i = 0; i < reps; ++i) {
    gen.make(100, 0.005);
    fails += check_instance(filter, gen.w_star, gen.a, gen.b, gen.n, gen.w_max, st);
  }
  INFO("feasible " << st.feasible << ", inconsistent " << st.inconsistent << ", box-excluded " << st.box
                   << ", violated A=0 row " << st.zero_row << ", ambiguous " << st.ambiguous);
  CHECK(fails == 0);
  CHECK(st.feasible + st.zero_row > reps / 20);
  CHECK(st.inconsistent > reps / 4);
  CHECK(st.ambiguous < reps / 4);
}

TEST_CASE("filter: hand-written cases") {
  AngularSpeedFilter f(4);
  CHECK(f.capacity() == 4);
  double viol[4] = {-1, -1, -1, -1};

  SUBCASE("no rows: w = w*") {
    const FilterResult r = f.solve(1.25, nullptr, nullptr, 0);
    CHECK(r.w == 1.25);
    CHECK(r.feasible);
    CHECK_FALSE(r.modified);
    CHECK(r.lower == -kInf);
    CHECK(r.upper == kInf);
    CHECK(r.violated == 0);
  }
  SUBCASE("one upper bound") {
    const double a[] = {2.0}, b[] = {3.0};  // w <= 1.5
    FilterResult r = f.solve(4.0, a, b, 1, kInf, viol);
    CHECK(r.w == 1.5);
    CHECK(r.upper == 1.5);
    CHECK(r.feasible);
    CHECK(r.modified);
    CHECK(viol[0] == 0.0);
    r = f.solve(1.0, a, b, 1);
    CHECK(r.w == 1.0);
    CHECK_FALSE(r.modified);
  }
  SUBCASE("one lower bound") {
    const double a[] = {-2.0}, b[] = {3.0};  // w >= -1.5
    FilterResult r = f.solve(-4.0, a, b, 1);
    CHECK(r.w == -1.5);
    CHECK(r.lower == -1.5);
    CHECK(r.feasible);
    r = f.solve(7.0, a, b, 1);
    CHECK(r.w == 7.0);
  }
  SUBCASE("A = 0 with b < 0: infeasible, reported, w = w* clipped to the box") {
    const double a[] = {0.0}, b[] = {-1.0};
    FilterResult r = f.solve(5.0, a, b, 1, 2.0, viol);
    CHECK_FALSE(r.feasible);
    CHECK(r.w == 2.0);
    CHECK(r.violated == 1);
    CHECK(r.max_violation == 1.0);
    CHECK(viol[0] == 1.0);
    r = f.solve(-0.5, a, b, 1);
    CHECK_FALSE(r.feasible);
    CHECK(r.w == -0.5);
    // b = 0 is feasible (exactly on the boundary).
    const double b0[] = {0.0};
    r = f.solve(3.0, a, b0, 1);
    CHECK(r.feasible);
    CHECK(r.w == 3.0);
  }
  SUBCASE("box excludes the interval: infeasible, w at the nearest box end") {
    const double a[] = {-1.0, 1.0}, b[] = {-5.0, 9.0};  // 5 <= w <= 9
    FilterResult r = f.solve(0.0, a, b, 2, 2.0, viol);
    CHECK_FALSE(r.feasible);
    CHECK(r.w == 2.0);
    CHECK(r.violated == 1);
    CHECK(viol[0] == doctest::Approx(3.0));
    // Same rows, box wide enough: feasible, w = 5.
    r = f.solve(0.0, a, b, 2, 6.0);
    CHECK(r.feasible);
    CHECK(r.w == 5.0);
  }
  SUBCASE("box only: |w*| > w_max is clipped and stays feasible") {
    const FilterResult r = f.solve(-3.0, nullptr, nullptr, 0, 1.0);
    CHECK(r.feasible);
    CHECK(r.w == -1.0);
    CHECK(r.modified);
  }
  SUBCASE("inconsistent rows: weighted least violation") {
    const double a[] = {2.0, -1.0}, b[] = {2.0, -3.0};  // w <= 1 and w >= 3
    // f = (2w - 2)^2 + (3 - w)^2, f' = 10 w - 14 = 0 -> w = 1.4
    FilterResult r = f.solve(0.0, a, b, 2, kInf, viol);
    CHECK_FALSE(r.feasible);
    CHECK(r.w == doctest::Approx(1.4).epsilon(1e-14));
    CHECK(r.violated == 2);
    CHECK(viol[0] == doctest::Approx(0.8));
    CHECK(viol[1] == doctest::Approx(1.6));
    // Kept inside the box.
    r = f.solve(0.0, a, b, 2, 1.2);
    CHECK(r.w == 1.2);
  }
  SUBCASE("three inconsistent rows, one of them inactive at the optimum") {
    const double a[] = {1.0, -1.0, 1.0}, b[] = {0.0, -2.0, 5.0};  // w <= 0, w >= 2, w <= 5
    const FilterResult r = f.solve(10.0, a, b, 3);
    CHECK(r.w == doctest::Approx(1.0));
  }
  SUBCASE("denormal A: b / A overflows, the result stays finite and near-optimal") {
    const double a[] = {1e-310, -1.0}, b[] = {-1.0, 0.0};  // w <= -inf (numerically), w >= 0
    const FilterResult r = f.solve(2.0, a, b, 2, kInf, viol);
    CHECK(std::isfinite(r.w));
    CHECK_FALSE(r.feasible);
    const double fw = violation_sq(a, b, 2, r.w);
    CHECK(fw <= 1.0 + 1e-12);  // the minimum is 1 (the first row cannot be fixed)
  }
  SUBCASE("tiny but normal A") {
    const double a[] = {1e-12, -1.0}, b[] = {1.0, -0.5};  // w <= 1e12, w >= 0.5
    const FilterResult r = f.solve(-3.0, a, b, 2);
    CHECK(r.feasible);
    CHECK(r.w == 0.5);
  }
  SUBCASE("w* exactly on a bound is not modified") {
    const double a[] = {1.0}, b[] = {1.0};
    const FilterResult r = f.solve(1.0, a, b, 1);
    CHECK(r.w == 1.0);
    CHECK_FALSE(r.modified);
    CHECK(r.feasible);
  }
}
