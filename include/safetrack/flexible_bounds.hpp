#pragma once
//! \file flexible_bounds.hpp
//! Flexible bounds and the error transformation, eqs. (4)-(6):
//!   ebar_r = e_r + eta_r, ebar_l = e_l + eta_l                                  (4)
//!   S = ebar_r + ebar_l, N = 2 e - ebar_r + ebar_l, zeta = tan(pi N / (2 S))    (5), (6)
//!   Lam   = d zeta / d e      =  (1 + zeta^2) pi / S
//!   Lam_r = d zeta / d ebar_r = -(1 + zeta^2) pi (e + ebar_l) / S^2
//!   Lam_l = d zeta / d ebar_l =  (1 + zeta^2) pi (ebar_r - e) / S^2

#include <algorithm>
#include <cmath>

#include "safetrack/performance_function.hpp"
#include "safetrack/series_math.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! The flexible bounds of eq. (4) for one error: the band is (-ebar_l, ebar_r).
struct FlexibleBounds {
  double ebar_r = 0.0;  //!< ebar_r = e_r + eta_r
  double ebar_l = 0.0;  //!< ebar_l = e_l + eta_l
};

//! Eq. (4): the inflexible bounds (3) widened by the auxiliary states eta_r, eta_l >= 0 (7).
inline FlexibleBounds flexible_bounds(const InflexibleBounds& b, double eta_r, double eta_l) {
  return {b.e_r + eta_r, b.e_l + eta_l};
}

//! Result of the transformation (6) for one error.
struct Transformed {
  double zeta = 0.0;   //!< transformed error, eq. (6)
  double q = 0.0;      //!< normalised position N / S in (-1, 1) (clipped when saturated)
  double lam = 0.0;    //!< Lambda_i = d zeta / d e_i
  double lam_r = 0.0;  //!< Lambda_ir = d zeta / d ebar_ir
  double lam_l = 0.0;  //!< Lambda_il = d zeta / d ebar_il
  bool saturated = false;  //!< the error is at or beyond a flexible bound (or S <= 0)
  //! When saturated: e - e_in, the distance to the recovery point e_in at q = +-0.9 (same side);
  //! the guidance law uses L (e - e_in) in place of L zeta / Lam, which vanishes at the edge.
  double recovery = 0.0;
};

//! Normalised position of the recovery point used while an error is saturated.
inline constexpr double kRecoveryQ = 0.9;

//! Eqs. (5)-(6) with saturation: when |N/S| >= q_max (the error is at or outside the band, or
//! the band is empty) q is clipped to +-q_max, so zeta and the Lambdas stay finite, and
//! `saturated` is set. q_max = 1 - 1e-9 keeps |zeta| <= about 6.4e8.
namespace detail {
//! transform_error with tan(pi q / 2) computed by `tan_half_pi_q` (q -> tan(0.5 kPi q)).
template <class TanHalfPi>
inline Transformed transform_error_with(double e, double ebar_r, double ebar_l, double q_max,
                                        TanHalfPi tan_half_pi_q) {
  Transformed t;
  const double S = ebar_r + ebar_l;
  double q = (S > 0.0) ? (2.0 * e - ebar_r + ebar_l) / S : (e >= 0.0 ? 1.0 : -1.0);
  if (!(std::abs(q) < q_max)) {
    t.saturated = true;
    q = (q >= 0.0) ? q_max : -q_max;  // NaN also lands here (q >= 0 false -> -q_max)
  }
  t.q = q;
  t.zeta = tan_half_pi_q(q);
  const double g = (1.0 + t.zeta * t.zeta) * kPi;
  // A saturated error is evaluated at the boundary point with the clipped q, so that the signs
  // of Lam_r < 0 < Lam_l are kept. S is floored so an empty band gives large, finite values.
  const double Sp = std::max(S, 1e-12);
  const double ee = t.saturated ? 0.5 * (q * Sp + ebar_r - ebar_l) : e;
  if (t.saturated) {
    const double q_in = q >= 0.0 ? kRecoveryQ : -kRecoveryQ;
    t.recovery = e - 0.5 * (q_in * Sp + ebar_r - ebar_l);
    if (!std::isfinite(t.recovery)) t.recovery = 0.0;
  }
  t.lam = g / Sp;
  t.lam_r = -g * (ee + ebar_l) / (Sp * Sp);
  t.lam_l = g * (ebar_r - ee) / (Sp * Sp);
  return t;
}
}  // namespace detail

inline Transformed transform_error(double e, double ebar_r, double ebar_l,
                                   double q_max = 1.0 - 1e-9) {
  return detail::transform_error_with(e, ebar_r, ebar_l, q_max,
                                      [](double q) { return std::tan(0.5 * kPi * q); });
}

//! transform_error with zeta = tan_half_pi(q) (series_math.hpp, within 2 ulp of std::tan): the
//! safe law's step (docs/safe_law.md 3.17, second pass).
inline Transformed transform_error_series(double e, double ebar_r, double ebar_l,
                                          double q_max = 1.0 - 1e-9) {
  return detail::transform_error_with(e, ebar_r, ebar_l, q_max,
                                      [](double q) { return tan_half_pi(q); });
}

}  // namespace safetrack
