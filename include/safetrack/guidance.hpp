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

#include "safetrack/flexible_bounds.hpp"
#include "safetrack/performance_function.hpp"

namespace safetrack {

//! Which form of u* in eq. (8).
enum class SurgeLaw {
  exact,       //!< u* = A / cos(e2), exact while |e2| < pi/2
  previous_u,  //!< u* = A + 2 u_prev sin^2(e2 / 2), the printed form with the last applied u
};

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
