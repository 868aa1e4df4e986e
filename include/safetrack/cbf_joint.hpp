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
//!
//! The asymmetric heading term of the `safe` law (docs/safe_law.md#asym-row), g = (1 + c)^2 / 4:
//!   h_o  = d^2 - beta g(theta) - r^2 - h_off          (beta, r, h_off given by the caller)
//!   a_u = 2 d c - beta (1 + c) s^2 / (2 d),  a_w = -beta (1 + c) s / 2,
//!   b   = 2 D.p_o' - beta (1 + c) s nu_o / 2 + alpha h_o

#include <algorithm>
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

//! The asymmetric row (file comment): heading term beta g(theta), g = (1 + cos theta)^2 / 4, safe
//! radius `r_safe` [m] and a constant offset `h_off` [m^2] subtracted from h (the measurement-
//! robust margin, docs/safe_law.md#robust-cbf). beta, r_safe, h_off are not read from o.
inline JointCbfRow cbf_asym_row_impl(double x, double y, double cphi, double sphi,
                                     const Obstacle& o, double alpha_gain, double beta,
                                     double r_safe, double h_off) noexcept {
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
  const double opc = 1.0 + c;
  r.h = d2 - 0.25 * beta * opc * opc - r_safe * r_safe - h_off;
  r.a_u = 2.0 * c * d - 0.5 * beta * opc * s * s_over_d;
  r.a_w = -0.5 * beta * opc * s;
  r.b = 2.0 * (dx * vx + dy * vy) - 0.5 * beta * opc * s * r.nu_o + alpha_gain * r.h;
  return r;
}
}  // namespace detail

//! The asymmetric joint row of obstacle o (detail::cbf_asym_row_impl) for the robot at `pose`.
inline JointCbfRow cbf_asym_row(const Pose& pose, const Obstacle& o, double alpha_gain,
                                double beta, double r_safe, double h_off = 0.0) noexcept {
  return detail::cbf_asym_row_impl(pose.x, pose.y, std::cos(pose.phi), std::sin(pose.phi), o,
                                   alpha_gain, beta, r_safe, h_off);
}

//! The measurement-robust CBF of the safe law (docs/safe_law.md#robust-cbf): with the measured
//! pose within eps_p [m] and eps_phi [rad] of the true one, enforcing
//!   h~ = d^^2 - beta~ g(theta^) - r~^2 - h_off,   r~ = r + eps_p,  beta~ = beta / (1 - eps_p / r),
//!   h_off = beta~ kMaxGSlope (eps_phi + asin(eps_p / r))
//! on the measured pose keeps h = d^2 - beta g(theta) - r^2 >= 0 on the true one. eps_p is capped
//! at r / 2 (the claim needs eps_p < r).
struct RobustCbf {
  double beta = 0.0;   //!< beta~ [m^2]
  double r = 0.0;      //!< r~ [m]
  double h_off = 0.0;  //!< h_off [m^2]
  double eps_p = 0.0;  //!< the eps_p used (after the cap) [m]
};

//! max over theta of |g'(theta)| = (1 + c) |s| / 2 = 3 sqrt(3) / 8 (at theta = pi / 3).
inline constexpr double kMaxGSlope = 0.649519052838329;

inline RobustCbf robust_cbf(double beta, double r, double eps_p, double eps_phi) noexcept {
  RobustCbf m;
  if (!(r > 0.0)) {
    m.beta = beta;
    m.r = r;
    return m;
  }
  m.eps_p = std::clamp(eps_p, 0.0, 0.5 * r);
  m.r = r + m.eps_p;
  m.beta = beta / (1.0 - m.eps_p / r);
  m.h_off = m.beta * kMaxGSlope * (std::max(eps_phi, 0.0) + std::asin(m.eps_p / r));
  return m;
}

//! A start outside the safe set (docs/safe_law.md#start-outside): the safe law scales the heading
//! weight of obstacle o by lambda_o in [0, 1], h~ = d^^2 - lambda beta~ G - r~^2 with
//! G = g(theta^) + kMaxGSlope eps_th (= g + h_off / beta~, the heading part per unit weight), and
//! lets lambda grow back to 1 at
//!   lambda' = min(alpha (1 - lambda), share alpha h~ / (beta~ G))  if h~ > 0,  0 otherwise,
//! so that the explicit time dependence of h~ costs dh~/dt|_x = -lambda' beta~ G >= -share alpha h~
//! (added to the row's b). Nothing to do when lambda = 1 (rate 0, dh_dt 0).
struct HeadingRecovery {
  double rate = 0.0;   //!< lambda' [1/s]
  double dh_dt = 0.0;  //!< the partial time derivative of h~ through lambda, -lambda' beta~ G [m^2/s]
};

//! lambda' and dh~/dt for h~ (at the current lambda), beta_g = beta~ G [m^2] >= 0, alpha [1/s],
//! share in [0, 1).
inline HeadingRecovery heading_recovery(double lambda, double h, double beta_g, double alpha,
                                        double share) noexcept {
  HeadingRecovery r;
  if (!(lambda < 1.0) || !(alpha > 0.0)) return r;
  double rate = alpha * (1.0 - lambda);
  if (beta_g > 0.0) rate = h > 0.0 ? std::min(rate, share * alpha * h / beta_g) : 0.0;
  r.rate = std::isfinite(rate) ? std::max(rate, 0.0) : 0.0;
  r.dh_dt = -r.rate * beta_g;
  return r;
}

//! The heading-weight scale at the start: 1 when h~ (full weight) >= 0, else the lambda that puts
//! h~ halfway between the disc of radius r~ and 0, lambda = (d^^2 - r~^2) / (2 beta~ G), in [0, 1]
//! (0 when d^ <= r~: no heading weight helps).
inline double heading_weight_at_start(double h_full, double room, double beta_g) noexcept {
  if (h_full >= 0.0) return 1.0;
  if (!(room > 0.0) || !(beta_g > 0.0)) return 0.0;
  const double lam = 0.5 * room / beta_g;
  return std::isfinite(lam) ? std::clamp(lam, 0.0, 1.0) : 0.0;
}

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
