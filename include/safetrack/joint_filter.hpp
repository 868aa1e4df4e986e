#pragma once
//! \file joint_filter.hpp
//! Exact two-variable CBF filter: surge and angular speed filtered together (docs/safe_law.md,
//! section 2). It solves
//!   minimise  q_u (u - u*)^2 + q_w (w - w*)^2
//!   s.t.      a_u[k] u + a_w[k] w <= b[k]   (k = 0..n-1, e.g. the rows of cbf_joint.hpp)
//!             |u| <= u_max,  |w| <= w_max    (the box; either limit may be infinite or zero)
//! in closed form, without a QP solver: in the scaled coordinates z = (sqrt(q_u) u, sqrt(q_w) w)
//! the problem is the Euclidean projection of z* onto a convex polygon, solved by the incremental
//! algorithm of Seidel's LP method adapted to the projection: start from the box-clipped target
//! (exact for the box alone), add the rows one by one; a row the current point satisfies changes
//! nothing; a row it violates is active at the new optimum, which is the projection of z* onto
//! the row's line restricted to the interval the box and the rows accepted so far leave on it
//! (a one-dimensional problem, O(rows accepted)). Worst case O(n^2), O(n) when few rows are
//! violated in turn (the usual case: most obstacles are far).
//!
//! Infeasible rows (the documented fallback): the box is always kept (the actuators' limits). A
//! row is *dropped* (not enforced, reported) when it leaves no point in the box together with the
//! rows before it that were kept: rows are enforced lexicographically in the order given, so the
//! caller puts them in priority order (e.g. the most critical obstacle first). A row with
//! a_u = a_w = 0 holds exactly when b >= 0 and is dropped otherwise; a non-finite row is dropped.
//! The result is then the unique optimum over the box and the kept rows; `feasible` is false.
//! When no row is dropped, the result is the unique optimum of the whole problem, whatever the
//! order.
//!
//! Real-time contract of solve(): no allocation while n <= capacity, no exception, finite output.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "safetrack/types.hpp"

namespace safetrack {

//! Configuration of JointFilter, validated by its constructor.
struct JointFilterConfig {
  std::size_t capacity = 0;  //!< maximum number of rows per solve (buffers sized once)
  double q_u = 1.0;          //!< weight of (u - u*)^2 [s^2/m^2], in [1e-9, 1e9]
  double q_w = 1.0;          //!< weight of (w - w*)^2 [s^2/rad^2], in [1e-9, 1e9]
  double u_max = kInf;       //!< |u| <= u_max [m/s], in [0, inf]
  double w_max = kInf;       //!< |w| <= w_max [rad/s], in [0, inf]
  double tol = 1e-10;        //!< relative feasibility tolerance, in [1e-15, 1e-3]
};

//! Per-row outcome of a solve.
enum class JointRowState : std::uint8_t {
  inactive = 0,  //!< enforced, holds with slack at the result
  active = 1,    //!< enforced and binding at the result (within tol)
  dropped = 2,   //!< not enforced: zero row with b < 0, non-finite, or inconsistent (see file)
};

struct JointFilterResult {
  double u = 0.0;               //!< filtered surge speed [m/s]
  double w = 0.0;               //!< filtered angular speed [rad/s]
  bool feasible = true;         //!< every row holds at (u, w) (no row dropped, no overflow)
  bool modified = false;        //!< (u, w) != (u*, w*)
  bool u_saturated = false;     //!< |u| = u_max (the box face is binding)
  bool w_saturated = false;     //!< |w| = w_max
  bool overflow = false;        //!< n > capacity: the rows beyond capacity were ignored
  bool invalid_input = false;   //!< a non-finite target (replaced by 0) or a non-finite row
  int active = 0;               //!< rows binding at the result
  int dropped = 0;              //!< rows not enforced
  int violated = 0;             //!< rows with a_u u + a_w w - b above tolerance at the result
  double max_violation = 0.0;   //!< max over finite rows of (a_u u + a_w w - b)_+ [m^2/s]
};

class JointFilter {
 public:
  //! Throws std::invalid_argument naming the parameter, its value and the allowed range.
  explicit JointFilter(const JointFilterConfig& config)
      : cfg_((validate(config), config)), rows_(config.capacity), kept_(config.capacity) {
    su_ = std::sqrt(cfg_.q_u);
    sw_ = std::sqrt(cfg_.q_w);
    isu_ = 1.0 / su_;
    isw_ = 1.0 / sw_;
    U_ = su_ * cfg_.u_max;  // inf stays inf; 0 stays 0
    W_ = sw_ * cfg_.w_max;
    u_sat_ = std::isfinite(cfg_.u_max) ? cfg_.u_max * (1.0 - 1e-15) : kInf;
    w_sat_ = std::isfinite(cfg_.w_max) ? cfg_.w_max * (1.0 - 1e-15) : kInf;
  }

  const JointFilterConfig& config() const { return cfg_; }
  std::size_t capacity() const { return rows_.size(); }

  //! Reason a configuration is invalid, or an empty string.
  static std::string config_error(const JointFilterConfig& c) {
    auto num = [](double v) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.6g", v);
      return std::string(buf);
    };
    auto range = [&](const char* name, double v, double lo, double hi, const char* allowed) {
      if (!(v >= lo && v <= hi))
        return std::string(name) + " = " + num(v) + " is out of range; allowed: " + allowed;
      return std::string();
    };
    std::string e = range("q_u", c.q_u, 1e-9, 1e9, "[1e-9, 1e9]");
    if (e.empty()) e = range("q_w", c.q_w, 1e-9, 1e9, "[1e-9, 1e9]");
    if (e.empty()) e = range("u_max", c.u_max, 0.0, kInf, "[0, inf]");
    if (e.empty()) e = range("w_max", c.w_max, 0.0, kInf, "[0, inf]");
    if (e.empty()) e = range("tol", c.tol, 1e-15, 1e-3, "[1e-15, 1e-3]");
    if (e.empty() && c.capacity > (std::size_t{1} << 24))
      e = "capacity = " + std::to_string(c.capacity) + " is out of range; allowed: [0, 16777216]";
    return e;
  }
  static void validate(const JointFilterConfig& c) {
    const std::string e = config_error(c);
    if (!e.empty()) throw std::invalid_argument(e);
  }

  //! Solve the QP of the file comment for n rows (a_u, a_w, b: n values each). If `state` is not
  //! null it receives n JointRowState values; if `violation` is not null, the n values
  //! max(0, a_u u + a_w w - b) at the result [m^2/s] (evaluated for every row, dropped or not).
  //! Rows beyond capacity() are ignored (overflow) and get no violation.
  JointFilterResult solve(double u_star, double w_star, const double* a_u, const double* a_w,
                          const double* b, std::size_t n, JointRowState* state = nullptr,
                          double* violation = nullptr) noexcept {
    JointFilterResult res;
    if (!std::isfinite(u_star) || !std::isfinite(w_star)) {
      res.invalid_input = true;
      if (!std::isfinite(u_star)) u_star = 0.0;
      if (!std::isfinite(w_star)) w_star = 0.0;
    }
    if (n > rows_.size()) {
      res.overflow = true;
      for (std::size_t k = rows_.size(); k < n; ++k)
        if (state) state[k] = JointRowState::dropped;
      n = rows_.size();
    }
    const double tol = cfg_.tol;
    const double zt_u = su_ * u_star, zt_w = sw_ * w_star;  // target z*
    double xu = clamp_box(zt_u, U_), xw = clamp_box(zt_w, W_);
    double xs = 1.0 + std::abs(xu) + std::abs(xw);  // scale of the tolerance at x
    bool moved = false;
    std::size_t nk = 0;  // kept rows so far (indices in kept_)

    for (std::size_t k = 0; k < n; ++k) {
      Row& r = rows_[k];
      r.state = RowKind::kept;
      // x * 0 is 0 for finite x and NaN for inf or NaN: one test for the three values.
      if (!(a_u[k] * 0.0 + a_w[k] * 0.0 + b[k] * 0.0 == 0.0)) {
        res.invalid_input = true;
        r.state = RowKind::invalid;
        continue;
      }
      // Scaled row (a_u / su, a_w / sw) . z <= b. A row whose coefficients are far from 1 is
      // first rescaled by a power of two (exact), so that no product below overflows or underflows.
      double au = a_u[k], aw = a_w[k], bb = b[k];
      const double m = std::max(std::abs(au), std::abs(aw));
      // (the exceptions, zero row and rescaled b out of range, tested only off the usual range)
      const bool rescaled = !(m >= 1e-100 && m <= 1e100);
      if (rescaled) {
        if (m == 0.0) {
          r.state = bb >= 0.0 ? RowKind::vacuous : RowKind::zero_violated;
          continue;
        }
        const int e = std::ilogb(m);
        au = std::ldexp(au, -e);
        aw = std::ldexp(aw, -e);
        bb = std::ldexp(bb, -e);  // may overflow to +-inf
      }
      au *= isu_;
      aw *= isw_;
      r.au = au;
      r.aw = aw;
      r.b = bb;
      r.l1 = std::abs(au) + std::abs(aw);
      if (rescaled && bb == kInf) {  // b is finite (checked above) unless rescaled
        r.state = RowKind::vacuous;
        continue;
      }
      if (rescaled && bb == -kInf) {
        r.state = RowKind::inconsistent;
        continue;
      }
      const double v = au * xu + aw * xw - bb;
      const double tk = tol * (std::abs(bb) + r.l1 * xs);
      if (v <= tk) {
        r.v = v;  // (the final pass's v and tolerance when x stays here: see below)
        r.tol = tk;
        kept_[nk++] = Kept{au, aw, bb, r.l1};
        continue;
      }
      // Row k is violated: the new optimum lies on its line. Unit normal nv, offset c, foot
      // p0 = c nv, direction dv = (-nv_w, nv_u); points p0 + t dv.
      const double inv = 1.0 / std::sqrt(au * au + aw * aw);
      const double nu = au * inv, nw = aw * inv, c = bb * inv;
      const double p0u = c * nu, p0w = c * nw, du = -nw, dw = nu;
      double lo = -kInf, hi = kInf;
      bool ok = box_interval(p0u, du, U_, c, tol, lo, hi) &&
                box_interval(p0w, dw, W_, c, tol, lo, hi);
      const double ps = 1.0 + std::abs(p0u) + std::abs(p0w);
      for (std::size_t i = 0; ok && i < nk; ++i) {
        const Kept& q = kept_[i];
        const double g = q.au * du + q.aw * dw;
        const double rr = q.b - (q.au * p0u + q.aw * p0w);
        // g t <= rr. The bound rr / g is divided out only when it tightens the interval
        // (rr < hi g for g > 0, rr < lo g for g < 0; also right for infinite hi, lo).
        if (std::abs(g) <= kParallel * q.l1) {
          if (rr < -tol * (std::abs(q.b) + q.l1 * ps)) ok = false;
        } else if (g > 0.0) {
          if (rr < hi * g) hi = rr / g;
        } else if (rr < lo * g) {
          lo = rr / g;
        }
      }
      double t = 0.0;
      if (ok) {
        const double tstar = du * zt_u + dw * zt_w;
        if (lo <= hi) {
          t = std::clamp(tstar, lo, hi);
        } else if (lo - hi <= tol * (1.0 + std::abs(lo) + std::abs(hi) + std::abs(c))) {
          t = 0.5 * (lo + hi);  // a single point, up to rounding
        } else {
          ok = false;
        }
      }
      if (ok) {
        const double nxu = p0u + t * du, nxw = p0w + t * dw;
        if (std::isfinite(nxu) && std::isfinite(nxw)) {
          xu = clamp_box(nxu, U_);
          xw = clamp_box(nxw, W_);
          xs = 1.0 + std::abs(xu) + std::abs(xw);
          moved = true;
          kept_[nk++] = Kept{au, aw, bb, r.l1};
          continue;
        }
      }
      r.state = RowKind::inconsistent;
    }

    // Back to (u, w); the untouched target is returned bit for bit.
    double u, w;
    if (moved) {
      u = clamp_box(xu * isu_, cfg_.u_max);
      w = clamp_box(xw * isw_, cfg_.w_max);
    } else {
      u = clamp_box(u_star, cfg_.u_max);
      w = clamp_box(w_star, cfg_.w_max);
    }
    if (!std::isfinite(u) || !std::isfinite(w)) {  // unreachable by construction; never NaN
      u = 0.0;
      w = 0.0;
    }
    res.u = u;
    res.w = w;
    res.modified = (u != u_star) || (w != w_star);
    res.u_saturated = std::abs(u) >= u_sat_;  // (u, w finite: never for an infinite limit)
    res.w_saturated = std::abs(w) >= w_sat_;
    const double zu = su_ * u, zw = sw_ * w;
    for (std::size_t k = 0; k < n; ++k) {
      const Row& r = rows_[k];
      JointRowState s = JointRowState::inactive;
      bool bad = false;
      const double raw = a_u[k] * u + a_w[k] * w - b[k];
      if (violation) violation[k] = std::max(0.0, raw);
      if (r.state != RowKind::invalid && raw > res.max_violation) res.max_violation = raw;
      switch (r.state) {
        case RowKind::kept: {
          // Unmoved, (zu, zw) is the box-clipped target x of the first pass bit for bit (su_ u
          // clipped to U_ = su_ u_max is su_ times u clipped to u_max: the product is monotone),
          // so every row was kept there with the same v and tolerance (row_tol at x).
          const double v = moved ? r.au * zu + r.aw * zw - r.b : r.v;
          const double tk = moved ? row_tol(r, zu, zw, tol) : r.tol;
          if (v > tk) bad = true;
          if (v >= -tk) s = JointRowState::active;
          break;
        }
        case RowKind::vacuous:
          break;
        case RowKind::zero_violated:
        case RowKind::invalid:
          bad = true;
          s = JointRowState::dropped;
          break;
        case RowKind::inconsistent: {
          s = JointRowState::dropped;
          // Reported as violated unless it happens to hold at the result.
          const double v = r.au * zu + r.aw * zw - r.b;
          bad = !(v <= row_tol(r, zu, zw, tol));
          break;
        }
      }
      if (s == JointRowState::active) ++res.active;
      if (s == JointRowState::dropped) ++res.dropped;
      if (bad) ++res.violated;
      if (state) state[k] = s;
    }
    res.feasible = res.dropped == 0 && !res.overflow;
    return res;
  }

 private:
  enum class RowKind : std::uint8_t { kept, vacuous, zero_violated, invalid, inconsistent };
  struct Row {
    double au = 0.0, aw = 0.0, b = 0.0, l1 = 0.0;  // scaled (and power-of-two rescaled) row
    double v = 0.0, tol = 0.0;  // kept at the first pass's x: au x_u + aw x_w - b, its tolerance
    RowKind state = RowKind::kept;
  };
  struct Kept {  // a kept row, stored contiguously for the one-dimensional passes
    double au, aw, b, l1;
  };

  //! Rows whose directions differ by less than this angle [rad] are treated as parallel.
  static constexpr double kParallel = 1e-12;

  static double clamp_box(double x, double lim) { return std::clamp(x, -lim, lim); }

  static double row_tol(const Row& r, double zu, double zw, double tol) {
    return tol * (std::abs(r.b) + r.l1 * (1.0 + std::abs(zu) + std::abs(zw)));
  }

  //! Intersect [lo, hi] with {t : |p + t d| <= lim} (one box coordinate). False when empty.
  static bool box_interval(double p, double d, double lim, double c, double tol, double& lo,
                           double& hi) {
    if (lim == kInf) return true;
    if (d == 0.0) return std::abs(p) <= lim + tol * (1.0 + lim + std::abs(c));
    double t1 = (-lim - p) / d, t2 = (lim - p) / d;
    if (t1 > t2) std::swap(t1, t2);
    lo = std::max(lo, t1);
    hi = std::min(hi, t2);
    return true;
  }

  JointFilterConfig cfg_;
  std::vector<Row> rows_;
  std::vector<Kept> kept_;
  double su_ = 1.0, sw_ = 1.0, isu_ = 1.0, isw_ = 1.0, U_ = kInf, W_ = kInf;
  double u_sat_ = kInf, w_sat_ = kInf;  //!< |u|, |w| at or above these: saturated (1e-15 relative)
};

}  // namespace safetrack
