#pragma once
//! \file performance_function.hpp
//! Performance functions and inflexible bounds, eq. (3):
//!   rho_i(t) = (rho_i0 - rho_iinf) exp(-mu_i (t - t0)) + rho_iinf
//!   e_ir = (delta_ir + s_i) rho_i - rho_iinf s_i,  e_il = (delta_il - s_i) rho_i + rho_iinf s_i
//! with s_i = sign(e_i(t0)); the constraint is -e_il < e_i < e_ir.

#include <algorithm>
#include <cmath>
#include <limits>

namespace safetrack {

// clang-format off
//! The PerformanceParams table (eq. 3). X(name, default, range, unit, doc), declaration order;
//! `range` names an Interval of safetrack::ranges (params.hpp), where the table is expanded into
//! kPerformanceParamFields (validation, bindings, TOML). rho_0 must also exceed rho_inf and the
//! band must stay non-empty (delta_r + delta_l > 0): checked in validate().
#define SAFETRACK_PERFORMANCE_PARAMS(X)                                                  \
  X(rho_0, 1.0, positive, "m or rad", "rho(t0), also > rho_inf")                         \
  X(rho_inf, 0.1, non_negative, "m or rad", "lim rho(t)")                                \
  X(mu, 0.2, positive, "1/s", "decay rate mu")                                          \
  X(delta_r, 0.6, unit_closed, "-", "delta_r (upper side)")                             \
  X(delta_l, 0.6, unit_closed, "-", "delta_l (lower side)")
// clang-format on

//! Parameters of one error's performance function (eq. 3): a plain struct generated from
//! SAFETRACK_PERFORMANCE_PARAMS; validated by Controller.
struct PerformanceParams {
#define SAFETRACK_PERF_MEMBER_(name, def, range, unit, doc) double name = def;
  SAFETRACK_PERFORMANCE_PARAMS(SAFETRACK_PERF_MEMBER_)
#undef SAFETRACK_PERF_MEMBER_
};

//! The inflexible bounds of eq. (3) at one instant, with their time derivatives.
struct InflexibleBounds {
  double e_r = 0.0;      //!< e_ir: upper bound is +e_ir
  double e_l = 0.0;      //!< e_il: lower bound is -e_il
  double e_r_dot = 0.0;  //!< e_ir' [1/s]
  double e_l_dot = 0.0;  //!< e_il' [1/s]
  double rho = 0.0;      //!< rho_i(t)
  double rho_dot = 0.0;  //!< rho_i'(t)
};

//! Sign of an initial error for eq. (3). Documented choice: sign(0) = +1 (the band for s = +1).
inline double initial_sign(double e0) { return e0 < 0.0 ? -1.0 : 1.0; }

//! The open interval (lo, hi) of rho_0 whose band at t0 contains the initial error e0 (eq. 3 at
//! t = t0; docs/derivations.md, "Performance functions"): with a = |e0| and the near / far
//! sides' deltas (delta_r / delta_l for e0 >= 0, swapped otherwise),
//!   max((a + rho_inf) / (1 + delta_near), rho_inf) < rho_0 < (a + rho_inf) / (1 - delta_far)
//! (hi = inf when delta_far = 1). False when the interval is empty.
inline bool admissible_rho_0(const PerformanceParams& p, double e0, double& lo, double& hi) {
  const double a = std::abs(e0);
  const bool pos = !(e0 < 0.0);  // sign(0) = +1
  const double near = pos ? p.delta_r : p.delta_l, far = pos ? p.delta_l : p.delta_r;
  lo = std::max((a + p.rho_inf) / (1.0 + near), p.rho_inf);
  hi = far < 1.0 ? (a + p.rho_inf) / (1.0 - far) : std::numeric_limits<double>::infinity();
  return lo < hi;
}

//! rho_i(t) of eq. (3); elapsed = t - t0 [s].
inline double performance_rho(const PerformanceParams& p, double elapsed) {
  return (p.rho_0 - p.rho_inf) * std::exp(-p.mu * elapsed) + p.rho_inf;
}

//! Eq. (3) bounds and their derivatives; s = sign(e_i(t0)) in {-1, +1}; elapsed = t - t0 [s].
inline InflexibleBounds inflexible_bounds(const PerformanceParams& p, double s, double elapsed) {
  InflexibleBounds b;
  const double decay = std::exp(-p.mu * elapsed);
  b.rho = (p.rho_0 - p.rho_inf) * decay + p.rho_inf;
  b.rho_dot = -p.mu * (p.rho_0 - p.rho_inf) * decay;
  b.e_r = (p.delta_r + s) * b.rho - p.rho_inf * s;
  b.e_l = (p.delta_l - s) * b.rho + p.rho_inf * s;
  b.e_r_dot = (p.delta_r + s) * b.rho_dot;
  b.e_l_dot = (p.delta_l - s) * b.rho_dot;
  return b;
}

}  // namespace safetrack
