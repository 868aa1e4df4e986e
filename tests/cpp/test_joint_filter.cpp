// The joint (u, w) CBF row (cbf_joint.hpp) and the exact two-variable filter (joint_filter.hpp).
//  * cbf_joint_row: h' = b - alpha h - a_u u - a_w w equals the central difference of h along the
//    motion (robot and obstacle moving), and agrees with the one-variable row of cbf.hpp.
//  * JointFilter::solve against an independent reference: dense enumeration in long double of
//    every candidate (the target, its projection onto every line, every pairwise vertex; lines are
//    the rows and the box faces), with the lexicographic drop rule of the file comment replayed by
//    feasibility checks of the same enumeration; plus KKT at every returned point.
#include <doctest/doctest.h>

#include <safetrack/cbf.hpp>
#include <safetrack/cbf_joint.hpp>
#include <safetrack/joint_filter.hpp>
#include <safetrack/unicycle.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_config.hpp"

using safetrack::cbf_joint_h_dot;
using safetrack::cbf_joint_row;
using safetrack::JointCbfRow;
using safetrack::JointFilter;
using safetrack::JointFilterConfig;
using safetrack::JointFilterResult;
using safetrack::JointRowState;
using safetrack::kInf;
using safetrack::kPi;
using safetrack::Obstacle;
using safetrack::Pose;
using safetrack::Vec2;
using st_test::uniform;

namespace {

using LD = long double;

// ------------------------------------------------------------------ the CBF row ----------------

Vec2 random_vec(std::mt19937_64& g, double lo, double hi) {
  return Vec2(uniform(g, lo, hi), uniform(g, lo, hi));
}

// h of eq. (9) from its definition (atan2 bearing), independent of the implementation.
double h_def(const Pose& p, const Vec2& po, const Obstacle& o) {
  const double th = p.phi - std::atan2(po.y() - p.y, po.x() - p.x);
  const double c = std::cos(th);
  return (p.position() - po).squaredNorm() - o.beta * c * c - o.safe_radius() * o.safe_radius();
}

// ------------------------------------------------------------------ the reference QP ------------

struct Line {
  LD au, aw, b;  // au u + aw w <= b (raw coordinates)
};

struct Problem {
  double q_u = 1, q_w = 1, u_max = kInf, w_max = kInf, u_star = 0, w_star = 0;
  std::vector<double> au, aw, b;
  std::size_t n() const { return au.size(); }
};

struct RefQp {
  bool found = false;
  LD u = 0, w = 0, f = 0;
};

struct Reference {
  LD su, sw;
  const Problem& p;
  std::vector<Line> box;

  explicit Reference(const Problem& pr)
      : su(std::sqrt(static_cast<LD>(pr.q_u))), sw(std::sqrt(static_cast<LD>(pr.q_w))), p(pr) {
    if (std::isfinite(p.u_max)) {
      box.push_back({1, 0, p.u_max});
      box.push_back({-1, 0, p.u_max});
    }
    if (std::isfinite(p.w_max)) {
      box.push_back({0, 1, p.w_max});
      box.push_back({0, -1, p.w_max});
    }
  }

  // Row tolerance in the scaled coordinates (the same form as the filter's).
  bool holds(const Line& l, LD u, LD w, LD tol) const {
    const LD au = l.au / su, aw = l.aw / sw;
    const LD zu = su * u, zw = sw * w;
    const LD m = std::max(std::abs(au), std::abs(aw));
    if (m == 0) return l.b >= 0;
    const LD v = (au * zu + aw * zw - l.b) / m;
    return v <= tol * (std::abs(l.b) / m + (std::abs(au) + std::abs(aw)) / m *
                                               (1 + std::abs(zu) + std::abs(zw)));
  }
  bool in_box(LD u, LD w, LD tol) const {
    return std::abs(u) <= p.u_max * (1 + tol) + tol && std::abs(w) <= p.w_max * (1 + tol) + tol;
  }

  LD objective(LD u, LD w) const {
    const LD du = u - p.u_star, dw = w - p.w_star;
    return p.q_u * du * du + p.q_w * dw * dw;
  }

  // Exact QP over the rows `rows` and the box, by enumeration.
  RefQp solve(const std::vector<Line>& rows, LD tol) const {
    std::vector<Line> lines = rows;
    lines.insert(lines.end(), box.begin(), box.end());
    RefQp best;
    auto consider = [&](LD u, LD w) {
      if (!std::isfinite(static_cast<double>(u)) || !std::isfinite(static_cast<double>(w))) return;
      if (!in_box(u, w, tol)) return;
      for (const Line& l : rows)
        if (!holds(l, u, w, tol)) return;
      const LD f = objective(u, w);
      if (!best.found || f < best.f) best = {true, u, w, f};
    };
    consider(p.u_star, p.w_star);
    const LD iq_u = 1.0L / p.q_u, iq_w = 1.0L / p.q_w;
    for (const Line& l : lines) {
      const LD den = l.au * l.au * iq_u + l.aw * l.aw * iq_w;
      if (!(den > 0)) continue;
      const LD lam = (l.au * p.u_star + l.aw * p.w_star - l.b) / den;
      consider(p.u_star - lam * iq_u * l.au, p.w_star - lam * iq_w * l.aw);
    }
    for (std::size_t i = 0; i < lines.size(); ++i)
      for (std::size_t j = i + 1; j < lines.size(); ++j) {
        const Line &a = lines[i], &c = lines[j];
        const LD det = a.au * c.aw - a.aw * c.au;
        // (Anti-)parallel up to rounding: no vertex (a far spurious one would pass the
        // magnitude-relative tolerance).
        if (std::abs(det) <= 1e-12L * std::hypot(a.au, a.aw) * std::hypot(c.au, c.aw)) continue;
        consider((a.b * c.aw - a.aw * c.b) / det, (a.au * c.b - a.b * c.au) / det);
      }
    return best;
  }

  // The lexicographic drop rule: dropped[k] and the QP over the kept rows.
  RefQp greedy(LD tol, std::vector<char>& dropped) const {
    std::vector<Line> kept;
    dropped.assign(p.n(), 0);
    RefQp best = solve(kept, tol);
    for (std::size_t k = 0; k < p.n(); ++k) {
      const Line l{p.au[k], p.aw[k], p.b[k]};
      if (l.au == 0 && l.aw == 0) {
        dropped[k] = l.b < 0;
        continue;
      }
      kept.push_back(l);
      if (best.found && holds(l, best.u, best.w, tol)) continue;  // the optimum is unchanged
      const RefQp next = solve(kept, tol);
      if (next.found) {
        best = next;
      } else {
        kept.pop_back();
        dropped[k] = 1;
      }
    }
    return best;
  }
};

// KKT of the returned point for the kept rows and the box, in the scaled coordinates
// z = (sqrt(q_u) u, sqrt(q_w) w): z* - z is a non-negative combination of the normals of the
// binding constraints. Returns an empty string when it holds.
std::string kkt_error(const Problem& p, const JointFilterResult& r, const JointRowState* state,
                      LD tol_act, LD tol_kkt) {
  const LD su = std::sqrt(static_cast<LD>(p.q_u)), sw = std::sqrt(static_cast<LD>(p.q_w));
  const LD zu = su * r.u, zw = sw * r.w;
  const LD gu = su * p.u_star - zu, gw = sw * p.w_star - zw;  // z* - z
  const LD gn = std::hypot(gu, gw);
  std::vector<std::array<LD, 2>> normals;
  for (std::size_t k = 0; k < p.n(); ++k) {
    if (state[k] == JointRowState::dropped) continue;
    LD au = p.au[k] / su, aw = p.aw[k] / sw;
    const LD nrm = std::hypot(au, aw);
    if (nrm == 0) continue;
    au /= nrm;
    aw /= nrm;
    const LD v = au * zu + aw * zw - p.b[k] / nrm;
    if (std::abs(v) <= tol_act * (1 + std::abs(p.b[k] / nrm) + std::abs(zu) + std::abs(zw)))
      normals.push_back({au, aw});
  }
  // Box faces; a zero limit binds both ways.
  if (p.u_max == 0) {
    normals.push_back({1, 0});
    normals.push_back({-1, 0});
  } else if (std::isfinite(p.u_max) && std::abs(r.u) >= p.u_max * (1 - 1e-12)) {
    normals.push_back({r.u > 0 ? 1.0L : -1.0L, 0});
  }
  if (p.w_max == 0) {
    normals.push_back({0, 1});
    normals.push_back({0, -1});
  } else if (std::isfinite(p.w_max) && std::abs(r.w) >= p.w_max * (1 - 1e-12)) {
    normals.push_back({0, r.w > 0 ? 1.0L : -1.0L});
  }
  const LD scale = 1 + std::abs(su * p.u_star) + std::abs(sw * p.w_star) + std::abs(zu) + std::abs(zw);
  if (gn <= tol_kkt * scale) return {};
  if (p.u_max == 0 && p.w_max == 0) return {};
  for (const auto& a : normals) {
    const LD lam = gu * a[0] + gw * a[1];
    if (lam >= -tol_kkt * gn && std::hypot(gu - lam * a[0], gw - lam * a[1]) <= tol_kkt * scale)
      return {};
  }
  for (std::size_t i = 0; i < normals.size(); ++i)
    for (std::size_t j = i + 1; j < normals.size(); ++j) {
      const auto &a = normals[i], &c = normals[j];
      const LD det = a[0] * c[1] - a[1] * c[0];
      if (std::abs(det) < 1e-9L) continue;
      const LD li = (gu * c[1] - gw * c[0]) / det, lj = (a[0] * gw - a[1] * gu) / det;
      if (li >= -tol_kkt * gn * 1e3L && lj >= -tol_kkt * gn * 1e3L) return {};
    }
  std::ostringstream os;
  os << "KKT fails: |z*-z| = " << static_cast<double>(gn) << ", " << normals.size()
     << " binding normals";
  return os.str();
}

std::string describe(const Problem& p, const JointFilterResult& r) {
  std::ostringstream os;
  os.precision(17);
  os << "q=(" << p.q_u << "," << p.q_w << ") box=(" << p.u_max << "," << p.w_max << ") target=("
     << p.u_star << "," << p.w_star << ") rows:";
  for (std::size_t k = 0; k < p.n(); ++k) os << " [" << p.au[k] << "," << p.aw[k] << "," << p.b[k] << "]";
  os << " -> (" << r.u << "," << r.w << ") feasible=" << r.feasible << " dropped=" << r.dropped;
  return os.str();
}

// Random instances with the degenerate cases of the task: parallel, duplicate and zero rows,
// tiny and huge coefficients, rows through one point, infeasible sets, zero and infinite limits.
struct Gen {
  std::mt19937_64& g;
  Problem p;
  std::size_t parallel = 0, duplicate = 0, zero = 0, tiny = 0, pencil = 0;

  double limit() {
    const double c = uniform(g, 0, 1);
    if (c < 0.2) return kInf;
    if (c < 0.25) return 0.0;
    return std::exp(uniform(g, std::log(0.05), std::log(10.0)));
  }

  void make(std::size_t n) {
    p = Problem{};
    p.q_u = std::exp(uniform(g, std::log(1e-2), std::log(1e2)));
    p.q_w = st_test::coin(g, 0.3) ? p.q_u : std::exp(uniform(g, std::log(1e-2), std::log(1e2)));
    p.u_max = limit();
    p.w_max = limit();
    const double ts = std::exp(uniform(g, std::log(0.1), std::log(20.0)));
    p.u_star = uniform(g, -ts, ts);
    p.w_star = uniform(g, -ts, ts);
    const double pu = uniform(g, -3, 3), pw = uniform(g, -3, 3);  // a pencil point
    const double bshift = uniform(g, -2, 1);  // < 0: the origin tends to be excluded
    for (std::size_t k = 0; k < n; ++k) {
      const double c = uniform(g, 0, 1);
      double au, aw, b;
      if (k > 0 && c < 0.08) {  // parallel or anti-parallel to an earlier row, new offset
        const std::size_t j = static_cast<std::size_t>(st_test::uniform_int(g, 0, static_cast<int>(k) - 1));
        const double s = st_test::log_uniform_signed(g, 0.1, 10);
        const double mj = std::max(std::abs(p.au[j]), std::abs(p.aw[j]));  // row j's scale
        au = s * p.au[j];
        aw = s * p.aw[j];
        b = st_test::coin(g) ? s * (p.b[j] + mj * uniform(g, -1, 1)) : s * mj * uniform(g, -3, 3);
        ++parallel;
      } else if (k > 0 && c < 0.14) {  // exact or positively scaled duplicate
        const std::size_t j = static_cast<std::size_t>(st_test::uniform_int(g, 0, static_cast<int>(k) - 1));
        const double s = st_test::coin(g) ? 1.0 : std::exp(uniform(g, std::log(0.1), std::log(10.0)));
        au = s * p.au[j];
        aw = s * p.aw[j];
        b = s * p.b[j];
        ++duplicate;
      } else if (c < 0.18) {  // zero row
        au = aw = 0.0;
        b = uniform(g, -1, 1);
        ++zero;
      } else if (c < 0.26) {  // rows through one point (degenerate vertex)
        au = uniform(g, -2, 2);
        aw = uniform(g, -2, 2);
        b = au * pu + aw * pw;
        ++pencil;
      } else {
        au = uniform(g, -2, 2);
        aw = uniform(g, -2, 2);
        if (st_test::coin(g, 0.1)) au = 0.0;
        else if (st_test::coin(g, 0.1)) aw = 0.0;
        b = uniform(g, -1.5, 3) + bshift;
      }
      if (st_test::coin(g, 0.05)) {  // the same half-plane with tiny or huge coefficients
        const double s = std::exp(uniform(g, std::log(1e-200), std::log(1e-100)));
        const double f = st_test::coin(g) ? s : 1.0 / s;
        au *= f;
        aw *= f;
        b *= f;
        ++tiny;
      }
      if (!(std::max({std::abs(au), std::abs(aw), std::abs(b)}) <= 1e250)) {  // scaled twice
        au = uniform(g, -2, 2);
        aw = uniform(g, -2, 2);
        b = uniform(g, -1.5, 3) + bshift;
      }
      p.au.push_back(au);
      p.aw.push_back(aw);
      p.b.push_back(b);
    }
  }
};

struct Stats {
  std::size_t feasible = 0, infeasible = 0, ambiguous = 0, untouched = 0, active2 = 0;
};

// One instance against the reference; returns the number of failed properties.
int check_instance(JointFilter& f, const Problem& p, Stats& st, bool full_reference = true) {
  int fails = 0;
  const std::size_t n = p.n();
  std::vector<JointRowState> state(n);
  const JointFilterResult r =
      f.solve(p.u_star, p.w_star, p.au.data(), p.aw.data(), p.b.data(), n, state.data());
  const auto ctx = [&] { return describe(p, r); };

  // Always: finite, inside the box, flags consistent with the states.
  ST_LOOP_CHECK(fails, std::isfinite(r.u) && std::isfinite(r.w), ctx());
  ST_LOOP_CHECK(fails, std::abs(r.u) <= p.u_max && std::abs(r.w) <= p.w_max, ctx());
  int dropped = 0, active = 0;
  for (auto s : state) {
    dropped += s == JointRowState::dropped;
    active += s == JointRowState::active;
  }
  ST_LOOP_CHECK(fails, r.dropped == dropped && r.active == active, "counts " << ctx());
  ST_LOOP_CHECK(fails, r.feasible == (dropped == 0), "feasible flag " << ctx());
  ST_LOOP_CHECK(fails, r.modified == (r.u != p.u_star || r.w != p.w_star), "modified " << ctx());
  double max_v = 0.0;
  for (std::size_t k = 0; k < n; ++k) max_v = std::max(max_v, p.au[k] * r.u + p.aw[k] * r.w - p.b[k]);
  ST_LOOP_CHECK(fails, r.max_violation == max_v, "max_violation " << r.max_violation << " " << ctx());

  // Kept rows hold; KKT holds for the kept rows and the box.
  const Reference ref(p);
  for (std::size_t k = 0; k < n; ++k) {
    if (state[k] == JointRowState::dropped) continue;
    ST_LOOP_CHECK(fails, ref.holds({p.au[k], p.aw[k], p.b[k]}, r.u, r.w, 1e-9), "row " << k << " " << ctx());
  }
  if (r.violated != 0 && r.feasible) ST_LOOP_CHECK(fails, false, "violated rows while feasible " << ctx());
  const std::string kkt = kkt_error(p, r, state.data(), 1e-8L, 1e-7L);
  ST_LOOP_CHECK(fails, kkt.empty(), kkt << " " << ctx());
  if (active >= 2) ++st.active2;
  if (!full_reference) return fails;

  // Against the enumeration, with a tight and a loose tolerance (near-ties are ambiguous).
  std::vector<char> d_tight, d_loose;
  const RefQp tight = ref.greedy(1e-13L, d_tight);
  const RefQp loose = ref.greedy(1e-8L, d_loose);
  if (d_tight != d_loose || !tight.found) {
    ++st.ambiguous;
    return fails;
  }
  (void)loose;
  if (dropped == 0) ++st.feasible; else ++st.infeasible;
  bool same_drop = true;
  for (std::size_t k = 0; k < n; ++k) same_drop = same_drop && ((state[k] == JointRowState::dropped) == (d_tight[k] != 0));
  ST_LOOP_CHECK(fails, same_drop, "dropped rows differ from the reference " << ctx());
  if (!same_drop) return fails;
  const LD fr = tight.f, fs = ref.objective(r.u, r.w);
  const LD su = std::sqrt(static_cast<LD>(p.q_u)), sw = std::sqrt(static_cast<LD>(p.q_w));
  const LD scale = 1 + std::abs(su * p.u_star) + std::abs(sw * p.w_star);
  ST_LOOP_CHECK(fails, std::abs(fs - fr) <= 1e-9L * (scale * scale + fr),
                "objective " << static_cast<double>(fs) << " vs reference " << static_cast<double>(fr)
                             << " at (" << static_cast<double>(tight.u) << "," << static_cast<double>(tight.w)
                             << ") " << ctx());
  const LD dist = std::hypot(su * (r.u - tight.u), sw * (r.w - tight.w));
  ST_LOOP_CHECK(fails, dist <= 1e-6L * (scale + std::hypot(su * tight.u, sw * tight.w)),
                "distance " << static_cast<double>(dist) << " to reference (" << static_cast<double>(tight.u)
                            << "," << static_cast<double>(tight.w) << ") " << ctx());
  // A target that satisfies everything (with margin) comes back bit for bit.
  const double cu = std::clamp(p.u_star, -p.u_max, p.u_max), cw = std::clamp(p.w_star, -p.w_max, p.w_max);
  bool inside = cu == p.u_star && cw == p.w_star;
  for (std::size_t k = 0; inside && k < n; ++k) inside = p.au[k] * cu + p.aw[k] * cw < p.b[k] - 1e-6 * (1 + std::abs(p.b[k]));
  if (inside) {
    ++st.untouched;
    ST_LOOP_CHECK(fails, r.u == p.u_star && r.w == p.w_star && !r.modified, "untouched target " << ctx());
  }
  return fails;
}

}  // namespace

// ------------------------------------------------------------------ tests -----------------------

TEST_CASE("joint cbf: h' = b - alpha h - a_u u - a_w w equals central differences (moving obstacles)") {
  auto g = st_test::rng(701);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  std::size_t moving = 0, near_boundary = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -50, 50), uniform(g, -50, 50), uniform(g, -4, 4)};
    Obstacle o;
    o.radius = uniform(g, 0.1, 3.0);
    o.margin = uniform(g, 0.0, 3.0);
    o.beta = st_test::coin(g, 0.1) ? 0.0 : uniform(g, 0.1, 10.0);
    // Distances from inside the obstacle to far away; a third on the safe circle's neighbourhood.
    double d = std::exp(uniform(g, std::log(0.3), std::log(40.0)));
    if (st_test::coin(g, 0.3)) {
      d = o.safe_radius() * uniform(g, 0.98, 1.05);
      ++near_boundary;
    }
    const double a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    o.velocity = st_test::coin(g, 0.25) ? Vec2::Zero() : random_vec(g, -2, 2);
    moving += o.velocity.squaredNorm() > 0;
    const double u = uniform(g, -3, 3), w = uniform(g, -3, 3), alpha = uniform(g, 0.0, 2.0);
    const JointCbfRow r = cbf_joint_row(pose, o, alpha);
    const double eps = 1e-5 * std::min(1.0, d);
    auto h_at = [&](double s) {
      return h_def(safetrack::integrate_exact(pose, u, w, s), o.position + s * o.velocity, o);
    };
    const double fd = (h_at(eps) - h_at(-eps)) / (2 * eps);
    const double an = cbf_joint_h_dot(r, u, w, alpha);
    const double scale = 1.0 + 2 * d * (std::abs(u) + o.velocity.norm()) +
                         o.beta * (std::abs(w) + (std::abs(u) + o.velocity.norm()) / d);
    ST_LOOP_CHECK(fails, std::abs(fd - an) <= 1e-7 * scale, "h' fd=" << fd << " an=" << an << " d=" << d);
    ST_LOOP_CHECK(fails, std::abs(r.h - h_def(pose, o.position, o)) <= 1e-12 * (1 + d * d + o.beta), "h");
    ST_LOOP_CHECK(fails, st_test::close(r.distance, d, 1e-12), "distance");
    // The half-plane is h' + alpha h >= 0.
    const double lhs = r.a_u * u + r.a_w * w, rhs = r.b;
    ST_LOOP_CHECK(fails, std::abs((rhs - lhs) - (fd + alpha * r.h)) <= 1e-7 * (scale + alpha * std::abs(r.h)), "row");
    // For a fixed u it is the one-variable row of cbf.hpp: A = a_w, b_o = b - a_u u.
    const safetrack::CbfRow r1 = safetrack::cbf_row(pose, u, o, alpha);
    ST_LOOP_CHECK(fails, std::abs(r1.a - r.a_w) <= 1e-12 * (1 + o.beta), "A " << r1.a << " vs " << r.a_w);
    ST_LOOP_CHECK(fails, std::abs(r1.b - (r.b - r.a_u * u)) <= 1e-10 * scale, "b " << r1.b << " vs " << r.b - r.a_u * u);
    // Its u coefficient: d h / d u of the radial and bearing terms, 2 c (d - beta s^2 / d).
    const double th = pose.phi - std::atan2(o.position.y() - pose.y, o.position.x() - pose.x);
    const double a_u_ref = 2 * std::cos(th) * (d - o.beta * std::sin(th) * std::sin(th) / d);
    ST_LOOP_CHECK(fails, std::abs(r.a_u - a_u_ref) <= 1e-10 * (1 + d + o.beta / d), "a_u");
  }
  CHECK(fails == 0);
  CHECK(moving > n / 2);
  CHECK(near_boundary > n / 5);
}

TEST_CASE("joint cbf: a static obstacle with h >= 0 always admits (u, w) = (0, 0); d = 0 is finite") {
  auto g = st_test::rng(702);
  const std::size_t n = st_test::scaled(10, 1000);
  int fails = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Pose pose{uniform(g, -5, 5), uniform(g, -5, 5), uniform(g, -4, 4)};
    Obstacle o;
    o.radius = uniform(g, 0.1, 3.0);
    o.margin = uniform(g, 0.0, 3.0);
    o.beta = uniform(g, 0.0, 10.0);
    const double d = o.safe_radius() + std::sqrt(o.beta) + uniform(g, 0.0, 5.0);  // h >= 0
    const double a = uniform(g, -kPi, kPi);
    o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
    const JointCbfRow r = cbf_joint_row(pose, o, uniform(g, 0.0, 2.0));
    ST_LOOP_CHECK(fails, r.h >= 0 && r.b >= 0, "h=" << r.h << " b=" << r.b);
  }
  CHECK(fails == 0);
  Obstacle o;
  o.position = Vec2(1, 2);
  o.velocity = Vec2(0.3, -0.1);
  const JointCbfRow r = cbf_joint_row(Pose{1, 2, 0.3}, o, 0.5);
  CHECK(r.distance == 0.0);
  CHECK(r.a_u == 0.0);
  CHECK(r.a_w == 0.0);
  CHECK(std::isfinite(r.b));
  CHECK(r.h == doctest::Approx(-o.beta - o.safe_radius() * o.safe_radius()));
}

TEST_CASE("joint filter: count() random instances (degenerate included) against the enumeration and KKT") {
  auto g = st_test::rng(711);
  const std::size_t n_inst = std::max<std::size_t>(st_test::count(), 1000);
  JointFilterConfig cfg;
  cfg.capacity = 10;
  Gen gen{g, {}};
  Stats st;
  int fails = 0;
  for (std::size_t i = 0; i < n_inst && fails <= 10; ++i) {
    gen.make(static_cast<std::size_t>(st_test::uniform_int(g, 0, 10)));
    cfg.q_u = gen.p.q_u;
    cfg.q_w = gen.p.q_w;
    cfg.u_max = gen.p.u_max;
    cfg.w_max = gen.p.w_max;
    JointFilter f(cfg);
    fails += check_instance(f, gen.p, st);
  }
  INFO("feasible " << st.feasible << ", infeasible " << st.infeasible << ", ambiguous " << st.ambiguous
                   << ", untouched " << st.untouched << ", >= 2 active " << st.active2
                   << "; rows: parallel " << gen.parallel << ", duplicate " << gen.duplicate << ", zero "
                   << gen.zero << ", tiny/huge " << gen.tiny << ", pencil " << gen.pencil);
  CHECK(fails == 0);
  CHECK(st.feasible > n_inst / 5);
  CHECK(st.infeasible > n_inst / 10);
  CHECK(st.untouched > n_inst / 100);
  CHECK(st.active2 > n_inst / 20);
  CHECK(st.ambiguous < n_inst / 200);
  CHECK(gen.tiny > n_inst / 10);
}

TEST_CASE("joint filter: 100 rows (feasible fields and infeasible ones) against the enumeration") {
  auto g = st_test::rng(712);
  const std::size_t reps = st_test::scaled(500, 100);
  JointFilterConfig cfg;
  cfg.capacity = 100;
  Stats st;
  int fails = 0;
  for (std::size_t i = 0; i < reps && fails <= 10; ++i) {
    Problem p;
    p.q_u = std::exp(uniform(g, std::log(0.1), std::log(10.0)));
    p.q_w = std::exp(uniform(g, std::log(0.1), std::log(10.0)));
    p.u_max = st_test::coin(g, 0.2) ? kInf : uniform(g, 0.5, 4);
    p.w_max = st_test::coin(g, 0.2) ? kInf : uniform(g, 0.5, 4);
    p.u_star = uniform(g, -8, 8);
    p.w_star = uniform(g, -8, 8);
    const bool infeasible = i % 4 == 3;
    for (int k = 0; k < 100; ++k) {
      const double a = uniform(g, -kPi, kPi), s = uniform(g, 0.2, 3);
      p.au.push_back(s * std::cos(a));
      p.aw.push_back(s * std::sin(a));
      p.b.push_back(s * (infeasible ? uniform(g, -1.5, 3) : uniform(g, 0.0, 4)));
    }
    cfg.q_u = p.q_u;
    cfg.q_w = p.q_w;
    cfg.u_max = p.u_max;
    cfg.w_max = p.w_max;
    JointFilter f(cfg);
    // The greedy replay costs O(n^4): the full reference for the feasible fields only.
    fails += check_instance(f, p, st, !infeasible);
    if (infeasible) {
      // Each dropped row is inconsistent with the box and the rows kept before it.
      std::vector<JointRowState> state(100);
      const JointFilterResult r = f.solve(p.u_star, p.w_star, p.au.data(), p.aw.data(), p.b.data(), 100, state.data());
      const Reference ref(p);
      std::vector<Line> kept;
      int checked = 0;
      for (std::size_t k = 0; k < 100; ++k) {
        const Line l{p.au[k], p.aw[k], p.b[k]};
        if (state[k] != JointRowState::dropped) {
          kept.push_back(l);
          continue;
        }
        if (checked++ >= 2) continue;  // the first two dropped rows
        kept.push_back(l);
        ST_LOOP_CHECK(fails, !ref.solve(kept, 1e-8L).found, "dropped row " << k << " is consistent");
        kept.pop_back();
      }
      st.infeasible += !r.feasible;
    }
  }
  INFO("feasible " << st.feasible << ", infeasible " << st.infeasible << ", ambiguous " << st.ambiguous
                   << ", >= 2 active " << st.active2);
  CHECK(fails == 0);
  CHECK(st.feasible > reps / 2);
  CHECK(st.infeasible > reps / 8);
  CHECK(st.active2 > reps / 4);
}

TEST_CASE("joint filter: CBF rows of random obstacle fields (static ones never infeasible)") {
  auto g = st_test::rng(713);
  const std::size_t reps = st_test::scaled(20, 500);
  JointFilterConfig cfg;
  cfg.capacity = 12;
  cfg.u_max = 3.0;
  cfg.w_max = 2.0;
  Stats st;
  int fails = 0;
  std::size_t modified = 0, static_fields = 0;
  for (std::size_t i = 0; i < reps && fails <= 10; ++i) {
    const Pose pose{uniform(g, -2, 2), uniform(g, -2, 2), uniform(g, -4, 4)};
    const bool moving = st_test::coin(g);
    static_fields += !moving;
    Problem p;
    p.u_max = cfg.u_max;
    p.w_max = cfg.w_max;
    p.u_star = uniform(g, -4, 4);
    p.w_star = uniform(g, -3, 3);
    const double alpha = uniform(g, 0.1, 2.0);
    const int m = st_test::uniform_int(g, 1, 12);
    for (int k = 0; k < m; ++k) {
      Obstacle o;
      o.radius = uniform(g, 0.3, 2.0);
      o.margin = uniform(g, 0.0, 2.5);
      o.beta = uniform(g, 0.0, 2.0);
      const double d = o.safe_radius() + std::sqrt(o.beta) + std::exp(uniform(g, std::log(1e-3), std::log(8.0)));
      const double a = uniform(g, -kPi, kPi);
      o.position = pose.position() + d * Vec2(std::cos(a), std::sin(a));
      if (moving) o.velocity = random_vec(g, -0.5, 0.5);
      const JointCbfRow r = cbf_joint_row(pose, o, alpha);
      p.au.push_back(r.a_u);
      p.aw.push_back(r.a_w);
      p.b.push_back(r.b);
    }
    p.q_u = cfg.q_u = std::exp(uniform(g, std::log(0.1), std::log(10.0)));
    p.q_w = cfg.q_w = 1.0;
    JointFilter f(cfg);
    fails += check_instance(f, p, st);
    const JointFilterResult r = f.solve(p.u_star, p.w_star, p.au.data(), p.aw.data(), p.b.data(), p.n());
    modified += r.modified;
    if (!moving) ST_LOOP_CHECK(fails, r.feasible, "static field infeasible " << describe(p, r));
  }
  INFO("feasible " << st.feasible << ", infeasible " << st.infeasible << ", ambiguous " << st.ambiguous);
  CHECK(fails == 0);
  CHECK(modified > reps / 4);
  CHECK(static_fields > reps / 4);
}

TEST_CASE("joint filter: hand-written cases") {
  JointFilterConfig cfg;
  cfg.capacity = 6;
  cfg.u_max = 2.0;
  cfg.w_max = 1.0;
  JointFilter f(cfg);
  CHECK(f.capacity() == 6);
  std::array<JointRowState, 6> s{};

  SUBCASE("no rows: the box clip, exactly") {
    const JointFilterResult r = f.solve(3.0, -0.25, nullptr, nullptr, nullptr, 0, s.data());
    CHECK(r.u == 2.0);
    CHECK(r.w == -0.25);
    CHECK(r.u_saturated);
    CHECK_FALSE(r.w_saturated);
    CHECK(r.feasible);
    CHECK(r.modified);
  }
  SUBCASE("one row u + w <= 1 from (1, 1): the projection (0.5, 0.5)") {
    const double au[] = {1}, aw[] = {1}, b[] = {1};
    const JointFilterResult r = f.solve(1.0, 1.0, au, aw, b, 1, s.data());
    CHECK(r.u == doctest::Approx(0.5).epsilon(1e-14));
    CHECK(r.w == doctest::Approx(0.5).epsilon(1e-14));
    CHECK(s[0] == JointRowState::active);
    CHECK(r.active == 1);
  }
  SUBCASE("weights: q_u = 4, q_w = 1 moves w four times more than u") {
    JointFilterConfig c = cfg;
    c.q_u = 4.0;
    JointFilter fq(c);
    const double au[] = {1}, aw[] = {1}, b[] = {0};
    // minimise 4 u^2 + w^2 on u + w = 0 from (0.5, 0.5): u = 0.5 - l/8, w = 0.5 - l/2, l = 1.6.
    const JointFilterResult r = fq.solve(0.5, 0.5, au, aw, b, 1);
    CHECK(r.u == doctest::Approx(0.3).epsilon(1e-14));
    CHECK(r.w == doctest::Approx(-0.3).epsilon(1e-14));
  }
  SUBCASE("a vertex: u <= 0.5 and w <= 0.25 from (1, 1)") {
    const double au[] = {1, 0}, aw[] = {0, 1}, b[] = {0.5, 0.25};
    const JointFilterResult r = f.solve(1.0, 1.0, au, aw, b, 2, s.data());
    CHECK(r.u == doctest::Approx(0.5).epsilon(1e-15));
    CHECK(r.w == doctest::Approx(0.25).epsilon(1e-15));
    CHECK(r.active == 2);
  }
  SUBCASE("a zero-width strip u <= 1, -u <= -1 and a duplicate") {
    const double au[] = {1, -1, 1}, aw[] = {0, 0, 0}, b[] = {1, -1, 1};
    const JointFilterResult r = f.solve(-1.5, 0.5, au, aw, b, 3, s.data());
    CHECK(r.feasible);
    CHECK(r.u == doctest::Approx(1.0).epsilon(1e-15));
    CHECK(r.w == 0.5);
  }
  SUBCASE("parallel rows that exclude each other: the later one is dropped") {
    const double au[] = {1, -1}, aw[] = {1, -1}, b[] = {-1, -1};  // u + w <= -1 and u + w >= 1
    const JointFilterResult r = f.solve(0.0, 0.0, au, aw, b, 2, s.data());
    CHECK_FALSE(r.feasible);
    CHECK(s[0] == JointRowState::active);
    CHECK(s[1] == JointRowState::dropped);
    CHECK(r.u == doctest::Approx(-0.5).epsilon(1e-15));
    CHECK(r.w == doctest::Approx(-0.5).epsilon(1e-15));
    CHECK(r.violated == 1);
    CHECK(r.max_violation == doctest::Approx(2.0));
  }
  SUBCASE("a row outside the box is dropped, the box is kept") {
    const double au[] = {1}, aw[] = {0}, b[] = {-3};  // u <= -3, u_max = 2
    const JointFilterResult r = f.solve(1.0, 0.5, au, aw, b, 1, s.data());
    CHECK_FALSE(r.feasible);
    CHECK(s[0] == JointRowState::dropped);
    CHECK(r.u == 1.0);
    CHECK(r.w == 0.5);
  }
  SUBCASE("zero rows: b >= 0 holds, b < 0 is dropped and does not move the point") {
    const double au[] = {0, 0}, aw[] = {0, 0}, b[] = {0.0, -1e-300};
    const JointFilterResult r = f.solve(0.5, 0.5, au, aw, b, 2, s.data());
    CHECK(s[0] == JointRowState::inactive);
    CHECK(s[1] == JointRowState::dropped);
    CHECK(r.u == 0.5);
    CHECK(r.w == 0.5);
    CHECK_FALSE(r.modified);
  }
  SUBCASE("tiny and huge coefficients: the same half-plane gives the same answer") {
    const double au[] = {1e-300, 1e300}, aw[] = {2e-300, 2e300}, b[] = {1e-300, 1e300};
    const JointFilterResult r1 = f.solve(1.0, 1.0, au, aw, b, 1);
    const JointFilterResult r2 = f.solve(1.0, 1.0, au + 1, aw + 1, b + 1, 1);
    CHECK(r1.u == doctest::Approx(0.6).epsilon(1e-14));
    CHECK(r1.w == doctest::Approx(0.2).epsilon(1e-14));
    CHECK(r2.u == doctest::Approx(r1.u).epsilon(1e-15));
    CHECK(r2.w == doctest::Approx(r1.w).epsilon(1e-15));
  }
  SUBCASE("non-finite rows and target: dropped / replaced, output finite") {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double au[] = {nan, 1}, aw[] = {1, kInf}, b[] = {1, 1};
    const JointFilterResult r = f.solve(nan, kInf, au, aw, b, 2, s.data());
    CHECK(r.invalid_input);
    CHECK(r.dropped == 2);
    CHECK(r.u == 0.0);
    CHECK(r.w == 0.0);
  }
  SUBCASE("overflow: rows beyond capacity are ignored and flagged") {
    std::array<double, 8> au{}, aw{}, b{};
    b.fill(1.0);
    std::array<JointRowState, 8> s8{};
    const JointFilterResult r = f.solve(0.1, 0.1, au.data(), aw.data(), b.data(), 8, s8.data());
    CHECK(r.overflow);
    CHECK_FALSE(r.feasible);
    CHECK(s8[7] == JointRowState::dropped);
  }
  SUBCASE("u_max = 0: only w is free; w_max = inf: no w limit") {
    JointFilterConfig c = cfg;
    c.u_max = 0.0;
    c.w_max = kInf;
    JointFilter f0(c);
    const double au[] = {1}, aw[] = {1}, b[] = {-5};  // u + w <= -5 -> w <= -5
    const JointFilterResult r = f0.solve(1.0, 1.0, au, aw, b, 1, s.data());
    CHECK(r.feasible);
    CHECK(r.u == 0.0);
    CHECK(r.w == doctest::Approx(-5.0).epsilon(1e-14));
    CHECK(r.u_saturated);
  }
  SUBCASE("three rows through one point") {
    const double au[] = {1, 1, 2}, aw[] = {0, 1, 1}, b[] = {0, 0, 0};
    const JointFilterResult r = f.solve(1.0, 1.0, au, aw, b, 3, s.data());
    CHECK(r.feasible);
    CHECK(std::abs(r.u) < 1e-15);
    CHECK(std::abs(r.w) < 1e-15);
  }
}

TEST_CASE("joint filter: invalid configurations name parameter, value and range") {
  auto message = [](JointFilterConfig c) -> std::string {
    try {
      JointFilter f(c);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return {};
  };
  JointFilterConfig c;
  c.q_u = 0.0;
  CHECK(message(c) == "q_u = 0 is out of range; allowed: [1e-9, 1e9]");
  c = {};
  c.q_w = std::numeric_limits<double>::quiet_NaN();
  CHECK(message(c).rfind("q_w = nan is out of range", 0) == 0);
  c = {};
  c.u_max = -1.0;
  CHECK(message(c) == "u_max = -1 is out of range; allowed: [0, inf]");
  c = {};
  c.w_max = -kInf;
  CHECK(message(c) == "w_max = -inf is out of range; allowed: [0, inf]");
  c = {};
  c.tol = 0.1;
  CHECK(message(c) == "tol = 0.1 is out of range; allowed: [1e-15, 1e-3]");
  c = {};
  CHECK(message(c).empty());
}

TEST_CASE("joint filter: the violation output is max(0, a_u u + a_w w - b) at the result, every row") {
  auto g = st_test::rng(733);
  const double inf = std::numeric_limits<double>::infinity();
  JointFilterConfig cfg;
  cfg.capacity = 12;
  cfg.u_max = 3.0;
  cfg.w_max = 2.0;
  JointFilter f(cfg);
  int fails = 0;
  for (std::size_t i = 0; i < st_test::scaled(100, 200); ++i) {
    std::vector<double> au(12), aw(12), b(12), vio(12, -1.0);
    for (std::size_t k = 0; k < 12; ++k) {
      au[k] = uniform(g, -2, 2);
      aw[k] = uniform(g, -2, 2);
      b[k] = uniform(g, -1, 3);
    }
    if (i % 5 == 0) au[i % 12] = inf;  // a dropped (invalid) row gets its value too
    if (i % 7 == 0) { au[(i + 3) % 12] = 0.0; aw[(i + 3) % 12] = 0.0; }
    std::vector<JointRowState> st(12);
    const JointFilterResult r =
        f.solve(uniform(g, -4, 4), uniform(g, -3, 3), au.data(), aw.data(), b.data(), 12, st.data(), vio.data());
    double worst = 0.0;
    for (std::size_t k = 0; k < 12; ++k) {
      const double raw = au[k] * r.u + aw[k] * r.w - b[k];
      const double want = std::max(0.0, raw);
      ST_LOOP_CHECK(fails, vio[k] == want || (std::isnan(vio[k]) && std::isnan(want)), "row " << k);
      if (std::isfinite(au[k]) && raw > worst) worst = raw;
    }
    ST_LOOP_CHECK(fails, r.max_violation == worst, "max_violation " << r.max_violation);
  }
  CHECK(fails == 0);
}
