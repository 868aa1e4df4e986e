#pragma once
//! \file guidance.hpp
//! Desired guidance laws, eq. (8), with u = u* substituted (Assumption 1; docs/derivations.md#guidance-laws):
//!   A  = (L1 zeta_1 + Lam_1r e_1r' + Lam_1l e_1l') / Lam_1 + xd' cos(phi_d) + yd' sin(phi_d)
//!        + kappa_1 (eta_1r - eta_1l) + tau_1l - tau_1r
//!   u* = A / cos(e2)                       (exact form, default)
//!   u* = A + 2 u_prev sin^2(e2 / 2)        (the paper's printed form with the previous u)
//!   w* = (L2 zeta_2 + Lam_2r e_2r' + Lam_2l e_2l') / Lam_2 + phi_d' + kappa_2 (eta_2r - eta_2l)
//!        + tau_2l - tau_2r                 (phi_d' evaluated with the applied u)
//! With these, zeta_1' = -L1 zeta_1 and zeta_2' = -L2 zeta_2 + Lam_2 (w* - w), eq. (12).
//! The tau_l - tau_r terms vanish for the paper's tau_r = tau_l; they keep (12) exact otherwise.

#include <algorithm>
#include <cmath>

#include "safetrack/enums.hpp"
#include "safetrack/flexible_bounds.hpp"
#include "safetrack/performance_function.hpp"

namespace safetrack {

//! u* of eq. (8) from A (see the file comment) and whether |cos e2| < cos_e2_min.
struct SurgeSpeed {
  double u_star = 0.0;    //!< [m/s]
  bool singular = false;  //!< exact law only: |cos(e2)| < cos_e2_min (status e2_singular)
};

//! The surge part of eq. (8). Exact law: u* = A / cos(e2), written A cos(e2) / max(cos^2(e2),
//! cos_e2_min^2): exact (either sign of cos e2) while |cos e2| >= cos_e2_min, continuous and
//! bounded inside that band. Previous-u law: u* = A + 2 u_prev sin^2(e2 / 2). `cos_e2` is
//! cos(e2), computed once per step by the caller.
inline SurgeSpeed surge_speed(SurgeLaw law, double a_surge, double e2, double cos_e2,
                              double cos_e2_min, double u_prev) {
  SurgeSpeed s;
  if (law == SurgeLaw::exact) {
    const double c = cos_e2;
    const double c2 = c * c, m2 = cos_e2_min * cos_e2_min;
    s.singular = c2 < m2;
    s.u_star = a_surge * c / std::max(c2, m2);
  } else {
    const double h = std::sin(0.5 * e2);
    s.u_star = a_surge + 2.0 * u_prev * h * h;
  }
  return s;
}
inline SurgeSpeed surge_speed(SurgeLaw law, double a_surge, double e2, double cos_e2_min,
                              double u_prev) {
  return surge_speed(law, a_surge, e2, std::cos(e2), cos_e2_min, u_prev);
}

//! The part of eq. (8) that does not depend on the robot's own speed, for error i:
//! (L zeta + Lam_r e_r' + Lam_l e_l') / Lam + kappa (eta_r - eta_l) + tau_l - tau_r
//! (recovery form when the error is saturated, see Transformed::recovery).
inline double guidance_feedback(double gain_L, double kappa, const Transformed& tr,
                                const InflexibleBounds& b, double eta_r, double eta_l,
                                double tau_r, double tau_l) {
  // Saturated (error at or outside its band): recovery feedback L (e - e_in) instead of
  // L zeta / Lam = L S sin(pi q) / (2 pi), which goes to 0 at the edge (status bound_violation).
  const double fb = tr.saturated ? gain_L * tr.recovery : gain_L * tr.zeta / tr.lam;
  return fb + (tr.lam_r * b.e_r_dot + tr.lam_l * b.e_l_dot) / tr.lam + kappa * (eta_r - eta_l) +
         tau_l - tau_r;
}

}  // namespace safetrack
