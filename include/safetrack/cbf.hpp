#pragma once
//! \file cbf.hpp
//! Position-heading control barrier function, eqs. (9)-(10), and its constraint row for QP (11).
//!   h_o  = |p - p_o|^2 - beta_o cos^2(phi - phi_o) - (R_o + rho_o)^2,  phi_o = atan2(yo-y, xo-x)
//!   h_o' = 2 (p - p_o).(p' - p_o') + beta_o sin(2 (phi - phi_o)) (w - phi_o')
//! h_o' + alpha h_o >= 0  <=>  A_o w <= b_o with (docs/derivations.md#cbf-derivative; the printed A has the wrong sign)
//!   A_o = -beta_o sin(2 (phi - phi_o))
//!   b_o = 2 (p - p_o).(p' - p_o') - beta_o sin(2 (phi - phi_o)) phi_o' + alpha h_o

#include <cmath>

#include "safetrack/obstacle.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! The CBF of one obstacle and its constraint row.
struct CbfRow {
  double h = 0.0;          //!< h_o, eq. (9) [m^2]
  double a = 0.0;          //!< A_o [m^2]
  double b = 0.0;          //!< b_o [m^2/s]
  double distance = 0.0;   //!< d_o = |p - p_o| [m]
  double phi_o = 0.0;      //!< bearing from robot to obstacle atan2(yo - y, xo - x) [rad]
  double phi_o_dot = 0.0;  //!< phi_o' [rad/s] (0 when d_o = 0)
};

namespace detail {
//! Trig-free core of cbf_row: cos(phi - phi_o) and sin(phi - phi_o) from the bearing vector,
//! with cos(phi), sin(phi) computed once per step by the caller. phi_o (an atan2) only when asked.
inline CbfRow cbf_row_impl(double x, double y, double cphi, double sphi, double u,
                           const Obstacle& o, double alpha_gain, bool want_bearing) {
  CbfRow r;
  const double dx = o.position.x() - x, dy = o.position.y() - y;  // p_o - p
  const double d2 = dx * dx + dy * dy;
  r.distance = std::sqrt(d2);
  if (want_bearing) r.phi_o = std::atan2(dy, dx);
  const double vx = u * cphi, vy = u * sphi;                          // p'
  const double rvx = o.velocity.x() - vx, rvy = o.velocity.y() - vy;  // p_o' - p'
  double c = 1.0, s = 0.0;  // cos, sin of phi - phi_o (phi_o := phi when d = 0)
  if (d2 > 0.0) {
    r.phi_o_dot = (dx * rvy - dy * rvx) / d2;
    const double inv = 1.0 / r.distance;
    c = (cphi * dx + sphi * dy) * inv;
    s = (sphi * dx - cphi * dy) * inv;
  }
  const double s2 = 2.0 * s * c;  // sin(2 (phi - phi_o))
  const double sr = o.safe_radius();
  r.h = d2 - o.beta * c * c - sr * sr;
  // 2 (p - p_o).(p' - p_o') = 2 ((-dx)(-rvx) + (-dy)(-rvy))
  const double radial = 2.0 * (dx * rvx + dy * rvy);
  r.a = -o.beta * s2;
  r.b = radial - o.beta * s2 * r.phi_o_dot + alpha_gain * r.h;
  return r;
}
}  // namespace detail

//! Eq. (9) and the row of (11) for the robot at `pose` moving with surge speed u [m/s]; the class-K
//! function is alpha(h) = alpha_gain * h (the paper: 0.5 h).
inline CbfRow cbf_row(const Pose& pose, double u, const Obstacle& o, double alpha_gain) {
  return detail::cbf_row_impl(pose.x, pose.y, std::cos(pose.phi), std::sin(pose.phi), u, o,
                              alpha_gain, true);
}

//! h_o' along the motion for a given w [m^2/s] (the quantity the row constrains: h' = b - A w -
//! alpha h). Exposed for tests.
inline double cbf_h_dot(const CbfRow& r, double w, double alpha_gain) {
  return r.b - r.a * w - alpha_gain * r.h;
}

}  // namespace safetrack
