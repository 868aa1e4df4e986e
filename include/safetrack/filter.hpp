#pragma once
//! \file filter.hpp
//! Closed-form solution of the one-variable QP (11):
//!   w_opt = argmin 0.5 (w - w*)^2  s.t.  A_k w <= b_k (k = 1..n),  |w| <= w_max (optional box).
//! A row with A_k > 0 is the upper bound b_k / A_k, one with A_k < 0 a lower bound, one with
//! A_k = 0 is satisfied exactly when b_k >= 0 (the filter has no authority over it). The optimum is
//! w* clipped to [max lower, min upper] intersected with the box.
//!
//! Infeasible QP (empty interval, a violated A = 0 row, or rows that exclude the whole box):
//! the fallback is the minimiser over the box (kept hard) of the summed squared violation
//!   f(w) = sum_k max(0, A_k w - b_k)^2,
//! unique when the rows with A != 0 are inconsistent, otherwise the point of the rows' interval
//! nearest w*, clipped to the box. It is reported (feasible = false, per-row violations).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "safetrack/types.hpp"

namespace safetrack {

//! Relative tolerance of a constraint row of (11): A w - b counts as violated above
//! kRowTolerance (1 + |b|), as binding within it. The one tolerance of the filter.
inline constexpr double kRowTolerance = 1e-9;

//! kRowTolerance (1 + |b|) [m^2/s].
inline double row_tolerance(double b) { return kRowTolerance * (1.0 + std::abs(b)); }

struct FilterResult {
  double w = 0.0;          //!< filtered angular speed w_opt [rad/s]
  double w_unboxed = 0.0;  //!< the solution before the box |w| <= w_max was applied [rad/s]
  double lower = -kInf;    //!< max over A<0 rows of b/A (-inf when none) [rad/s]
  double upper = kInf;     //!< min over A>0 rows of b/A (+inf when none) [rad/s]
  bool feasible = true;    //!< QP (11) with the box has a solution
  bool modified = false;   //!< w != w*
  int violated = 0;        //!< rows with A w - b > tolerance at the returned w
  double max_violation = 0.0;  //!< max_k (A_k w - b_k)_+ at the returned w [m^2/s]
};

//! Method::no_filter, the comparison without (11): w = w* clipped to the box |w| <= w_max; the
//! rows' violations (A_k w - b_k)_+ at that w are still reported in `violation` (n values).
inline FilterResult unfiltered(double w_star, const double* a, const double* b, std::size_t n,
                               double w_max, double* violation) noexcept {
  FilterResult r;
  r.w_unboxed = w_star;
  r.w = std::clamp(w_star, -w_max, w_max);
  r.modified = r.w != w_star;
  for (std::size_t k = 0; k < n; ++k) violation[k] = std::max(0.0, a[k] * r.w - b[k]);
  return r;
}

//! Analytic filter with a preallocated workspace: solve() does not allocate while n <= capacity.
class AngularSpeedFilter {
 public:
  explicit AngularSpeedFilter(std::size_t capacity = 0) : breakpoints_(capacity) {}

  std::size_t capacity() const { return breakpoints_.size(); }

  //! Solve (11). a, b: n rows; w_max > 0 (inf for no box). If `violation` is not null it receives
  //! the n values (A_k w - b_k)_+. A row counts as violated above `tol` (1 + |b_k|).
  //! Precondition: n <= capacity(), finite inputs (the Controller checks both).
  FilterResult solve(double w_star, const double* a, const double* b, std::size_t n,
                     double w_max = kInf, double* violation = nullptr,
                     double tol = kRowTolerance) noexcept {
    FilterResult r;
    bool zero_row_violated = false;
    for (std::size_t k = 0; k < n; ++k) {
      if (a[k] > 0.0) {
        r.upper = std::min(r.upper, b[k] / a[k]);
      } else if (a[k] < 0.0) {
        r.lower = std::max(r.lower, b[k] / a[k]);
      } else if (b[k] < 0.0) {
        zero_row_violated = true;
      }
    }
    double w;
    if (r.lower <= r.upper) {
      w = std::clamp(w_star, r.lower, r.upper);
      r.feasible = !zero_row_violated && r.lower <= w_max && r.upper >= -w_max;
    } else {
      w = least_violation(a, b, n, r.upper, r.lower);
      r.feasible = false;
    }
    r.w_unboxed = w;
    w = std::clamp(w, -w_max, w_max);
    r.w = w;
    r.modified = (w != w_star);
    for (std::size_t k = 0; k < n; ++k) {
      const double v = std::max(0.0, a[k] * w - b[k]);
      if (violation) violation[k] = v;
      if (v > tol * (1.0 + std::abs(b[k]))) ++r.violated;
      r.max_violation = std::max(r.max_violation, v);
    }
    return r;
  }

  //! Derivative of f/2: g(w) = sum_k A_k max(0, A_k w - b_k) (nondecreasing, continuous).
  static double violation_slope(const double* a, const double* b, std::size_t n, double w) {
    double g = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const double v = a[k] * w - b[k];
      if (a[k] != 0.0 && v > 0.0) g += a[k] * v;
    }
    return g;
  }

 private:
  // Unique minimiser of f when min upper `lo` < max lower `hi`: it lies in [lo, hi], where
  // g(lo) <= 0 <= g(hi). Binary search over the sorted breakpoints in that range, then the
  // active set is fixed on the bracket and the minimiser is sum(A b) / sum(A^2) over it.
  double least_violation(const double* a, const double* b, std::size_t n, double lo,
                         double hi) noexcept {
    // Rows with tiny A can overflow b / A to +-inf: fall back to the finite end (or 0).
    if (!std::isfinite(lo) || !std::isfinite(hi)) {
      return std::isfinite(lo) ? lo : (std::isfinite(hi) ? hi : 0.0);
    }
    std::size_t m = 0;
    for (std::size_t k = 0; k < n && m < breakpoints_.size(); ++k) {
      if (a[k] != 0.0) {
        const double t = b[k] / a[k];
        if (t > lo && t < hi) breakpoints_[m++] = t;
      }
    }
    std::sort(breakpoints_.begin(), breakpoints_.begin() + static_cast<std::ptrdiff_t>(m));
    // Find the bracket [left, right] of consecutive points in {lo, bp..., hi} with
    // g(left) <= 0 <= g(right).
    double left = lo, right = hi;
    std::size_t i = 0, j = m;  // candidates breakpoints_[i, j)
    while (i < j) {
      const std::size_t mid = i + (j - i) / 2;
      const double t = breakpoints_[mid];
      const double g = violation_slope(a, b, n, t);
      if (g == 0.0) return t;
      if (g < 0.0) {
        left = t;
        i = mid + 1;
      } else {
        right = t;
        j = mid;
      }
    }
    const double probe = 0.5 * (left + right);
    double saa = 0.0, sab = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      if (a[k] != 0.0 && a[k] * probe - b[k] > 0.0) {
        saa += a[k] * a[k];
        sab += a[k] * b[k];
      }
    }
    if (!(saa > 0.0)) return probe;
    return std::clamp(sab / saa, left, right);
  }

  std::vector<double> breakpoints_;
};

}  // namespace safetrack
