#pragma once
//! \file auxiliary_system.hpp
//! Auxiliary system, eq. (7), that widens the flexible bounds near obstacles:
//!   eta_ir' = -(Lam_i / Lam_ir) (-kappa_i eta_ir + tau_ir),  eta_il' = (Lam_i / Lam_il)(-kappa_i eta_il + tau_il)
//!   -(Lam_i / Lam_ir) = S / (e_i + ebar_il) > 0,  Lam_i / Lam_il = S / (ebar_ir - e_i) > 0
//!   tau = 0.5 (sign(r) + 1)(exp(r / (d_o - R_o)) - 1),  r = iota R_o - d_o
//! Updated with the exact solution for frozen gain c and input tau (docs/derivations.md#choice-exact-eta):
//!   eta(t + dt) = eta e^(-c kappa dt) + (tau / kappa)(1 - e^(-c kappa dt)),
//! stable for any dt and never negative.

#include <algorithm>
#include <cmath>

#include "safetrack/enums.hpp"
#include "safetrack/series_math.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! Obstacle-proximity input of eq. (7) for one obstacle at distance d [m] with radius R [m];
//! zero outside iota R; capped at tau_max (finite also when d <= R, inside the obstacle).
inline double proximity_tau(double distance, double radius, double iota, double tau_max) {
  const double r = iota * radius - distance;
  if (!(r > 0.0)) return 0.0;  // sign(r) <= 0 (also NaN) -> 0
  const double gap = distance - radius;
  if (!(gap > 0.0)) return tau_max;
  const double v = std::expm1(r / gap);  // inf on overflow
  return v < tau_max ? v : tau_max;
}

//! Gains of eq. (7) for the two sides of one error: c_r = S / (e + ebar_l), c_l = S / (ebar_r - e).
//! Non-positive or non-finite values (error at or outside its band) become +inf, which makes the
//! exact update jump to its equilibrium tau / kappa.
struct AuxiliaryGains {
  double c_r = 0.0;
  double c_l = 0.0;
};

inline AuxiliaryGains auxiliary_gains(double e, double ebar_r, double ebar_l) {
  const double S = ebar_r + ebar_l;
  AuxiliaryGains g;
  g.c_r = S / (e + ebar_l);
  g.c_l = S / (ebar_r - e);
  if (!(g.c_r > 0.0) || !std::isfinite(g.c_r)) g.c_r = kInf;
  if (!(g.c_l > 0.0) || !std::isfinite(g.c_l)) g.c_l = kInf;
  return g;
}

//! eta' of eq. (7) in gain form: c (-kappa eta + tau).
inline double eta_rate(double c, double kappa, double eta, double tau) {
  const double drive = -kappa * eta + tau;
  return drive == 0.0 ? 0.0 : c * drive;  // inf * 0 would be NaN
}

//! Exact step of eta' = c (-kappa eta + tau) with frozen c > 0, kappa > 0, tau >= 0 over dt >= 0.
//! Returns a value in [min(eta, tau/kappa), max(eta, tau/kappa)], so eta >= 0 is kept.
inline double eta_step_exact(double eta, double c, double kappa, double tau, double dt) {
  const double x = c * kappa * dt;
  const double target = tau / kappa;
  if (!(x < 700.0)) return target;  // also x = inf or NaN
  // The same values without the exponentials they do not need (bit for bit: with gain and
  // keep finite in [0, 1], 0 * gain = +0 and x + 0 * gain = x + 0):
  if (target == 0.0) {
    if (eta == 0.0) return 0.0;                             // at rest, no input: stays 0
    return std::max(eta * std::exp(-x) + 0.0, 0.0);        // pure decay
  }
  const double keep = std::exp(-x);
  const double gain = -std::expm1(-x);  // 1 - e^-x, accurate for small x
  const double next = eta * keep + target * gain;
  return std::max(next, 0.0);
}

//! eta_step_exact with one exponential instead of two (the safe law's advance, docs/safe_law.md
//! 3.17): keep = e^(-x) is taken as 1 - gain, gain = 1 - e^(-x) = -expm1(-x), which is within
//! 1.2e-16 of it (absolute); the result is still the convex combination of eta and tau / kappa,
//! so it stays in [min(eta, tau/kappa), max(eta, tau/kappa)] and eta >= 0 is kept.
inline double eta_step_one_exp(double eta, double c, double kappa, double tau, double dt) {
  const double x = c * kappa * dt;
  const double target = tau / kappa;
  if (!(x < 700.0)) return target;  // also x = inf or NaN
  if (target == 0.0) {              // as eta_step_exact: at rest, or a pure decay
    if (eta == 0.0) return 0.0;
    return std::max(eta * std::exp(-x) + 0.0, 0.0);
  }
  const double gain = -std::expm1(-x);
  return std::max(eta * (1.0 - gain) + target * gain, 0.0);
}

//! eta_step_one_exp with the exponential of a short step (x = c kappa dt <= kSeriesMaxX) by its
//! Taylor series (series_math.hpp, within an ulp of std::exp / std::expm1): the safe law's
//! advance (docs/safe_law.md 3.17, second pass). Same range guarantees as eta_step_one_exp.
inline double eta_step_series(double eta, double c, double kappa, double tau, double dt) {
  const double x = c * kappa * dt;
  if (!(x <= kSeriesMaxX) || !(x >= 0.0)) return eta_step_one_exp(eta, c, kappa, tau, dt);
  const double target = tau / kappa;
  if (target == 0.0) {  // as eta_step_exact: at rest, or a pure decay
    if (eta == 0.0) return 0.0;
    return std::max(eta * exp_neg_series(x) + 0.0, 0.0);
  }
  const double gain = one_minus_exp_neg_series(x);
  return std::max(eta * (1.0 - gain) + target * gain, 0.0);
}

}  // namespace safetrack
