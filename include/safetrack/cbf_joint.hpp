#pragma once
//! \file cbf_joint.hpp
//! The position-heading CBF (9) as a row in both inputs (u, w): the constraint of the joint filter
//! (joint_filter.hpp). Derivation: docs/safe_law.md, section 1.
//!
//! With D = p_o - p, d = |D|, c = cos(phi - phi_o), s = sin(phi - phi_o), s2 = sin 2(phi - phi_o):
//!   h_o  = d^2 - beta_o c^2 - (R_o + rho_o)^2                                       (eq. 9)
//!   phi_o' = nu_o - u s / d,   nu_o = (D x p_o') / d^2   (the obstacle's own part of phi_o')
//!   h_o' = -a_u u - a_w w + 2 D.p_o' - beta_o s2 nu_o
//! so h_o' + alpha h_o >= 0 is the half-plane  a_u u + a_w w <= b  with
//!   a_u = 2 c (d - beta_o s^2 / d)      [m]
//!   a_w = -beta_o s2                     [m^2]      (the A_o of the one-variable row, cbf.hpp)
//!   b   = 2 D.p_o' - beta_o s2 nu_o + alpha h_o   [m^2/s]
//! For a fixed u this is the row of cbf.hpp: A_o = a_w, b_o = b - a_u u.

#include <cmath>

#include "safetrack/obstacle.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! The CBF of one obstacle as the half-plane a_u u + a_w w <= b of the joint filter.
struct JointCbfRow {
  double h = 0.0;         //!< h_o, eq. (9) [m^2]
  double a_u = 0.0;       //!< coefficient of u [m]
  double a_w = 0.0;       //!< coefficient of w [m^2]
  double b = 0.0;         //!< right-hand side, includes alpha h_o and the obstacle motion [m^2/s]
  double distance = 0.0;  //!< d_o = |p - p_o| [m]
  double nu_o = 0.0;      //!< the obstacle's part of phi_o': (D x p_o') / d^2 [rad/s] (0 at d = 0)
};

namespace detail {
//! Trig-free core of cbf_joint_row, with cos(phi), sin(phi) computed once per step by the caller.
inline JointCbfRow cbf_joint_row_impl(double x, double y, double cphi, double sphi,
                                      const Obstacle& o, double alpha_gain) noexcept {
  JointCbfRow r;
  const double dx = o.position.x() - x, dy = o.position.y() - y;  // D = p_o - p
  const double d2 = dx * dx + dy * dy;
  const double d = std::sqrt(d2);
  r.distance = d;
  const double vx = o.velocity.x(), vy = o.velocity.y();  // p_o'
  double c = 1.0, s = 0.0, s_over_d = 0.0;  // phi_o := phi when d = 0 (no bearing)
  if (d2 > 0.0) {
    r.nu_o = (dx * vy - dy * vx) / d2;
    const double inv = 1.0 / d;
    c = (cphi * dx + sphi * dy) * inv;
    s = (sphi * dx - cphi * dy) * inv;
    s_over_d = s * inv;
  }
  const double s2 = 2.0 * s * c;
  const double sr = o.safe_radius();
  r.h = d2 - o.beta * c * c - sr * sr;
  r.a_u = 2.0 * c * (d - o.beta * s * s_over_d);
  r.a_w = -o.beta * s2;
  r.b = 2.0 * (dx * vx + dy * vy) - o.beta * s2 * r.nu_o + alpha_gain * r.h;
  return r;
}
}  // namespace detail

//! The joint row of obstacle o (its centre and velocity at the current time) for the robot at
//! `pose`; class-K function alpha(h) = alpha_gain h [1/s].
inline JointCbfRow cbf_joint_row(const Pose& pose, const Obstacle& o, double alpha_gain) noexcept {
  return detail::cbf_joint_row_impl(pose.x, pose.y, std::cos(pose.phi), std::sin(pose.phi), o,
                                    alpha_gain);
}

//! h_o' [m^2/s] along the motion with inputs (u, w): b - alpha h - a_u u - a_w w.
inline double cbf_joint_h_dot(const JointCbfRow& r, double u, double w,
                              double alpha_gain) noexcept {
  return r.b - alpha_gain * r.h - r.a_u * u - r.a_w * w;
}

}  // namespace safetrack
