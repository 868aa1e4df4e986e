#pragma once
//! \file tracking_errors.hpp
//! Tracking errors, eq. (2), and their time derivatives (docs/derivations.md#tracking-errors).

#include <cmath>

#include "safetrack/series_math.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! Errors of eq. (2) at one instant.
struct TrackingErrors {
  double xe = 0.0;     //!< x_d - x [m]
  double ye = 0.0;     //!< y_d - y [m]
  double e1 = 0.0;     //!< distance error hypot(xe, ye) [m], eq. (2)
  double phi_d = 0.0;  //!< desired heading atan2(ye, xe) [rad], eq. (2)
  double e2 = 0.0;     //!< heading error wrap(phi_d - phi) in (-pi, pi] [rad], eq. (2)
};

//! Eq. (2). phi_d is atan2(0, 0) = 0 when e1 = 0; callers guard small e1 (see Controller).
inline TrackingErrors tracking_errors(const Pose& pose, const Vec2& p_d) {
  TrackingErrors e;
  e.xe = p_d.x() - pose.x;
  e.ye = p_d.y() - pose.y;
  e.e1 = std::hypot(e.xe, e.ye);
  e.phi_d = std::atan2(e.ye, e.xe);
  e.e2 = wrap_angle(e.phi_d - pose.phi);
  return e;
}

//! Eq. (2) with e1 = sqrt(xe^2 + ye^2) in place of hypot (the safe law's step, docs/safe_law.md
//! 3.17: within an ulp of it, and no overflow for |p_d - p| below 1e154 m) and phi_d by
//! atan2_series (3.17, second pass: within 2 ulp of std::atan2).
inline TrackingErrors tracking_errors_sqrt(const Pose& pose, const Vec2& p_d) {
  TrackingErrors e;
  e.xe = p_d.x() - pose.x;
  e.ye = p_d.y() - pose.y;
  e.e1 = std::sqrt(e.xe * e.xe + e.ye * e.ye);
  e.phi_d = atan2_series(e.ye, e.xe);
  e.e2 = wrap_angle(e.phi_d - pose.phi);
  return e;
}

//! cos and sin of phi_d and e2 at one instant: a controller step evaluates each once and passes
//! them to the laws below (the overloads taking angles compute them on the spot).
struct ErrorAngles {
  double cos_phi_d = 1.0, sin_phi_d = 0.0;  //!< cos(phi_d), sin(phi_d)
  double cos_e2 = 1.0, sin_e2 = 0.0;        //!< cos(e2), sin(e2)
  ErrorAngles() = default;
  ErrorAngles(double phi_d, double e2)
      : cos_phi_d(std::cos(phi_d)), sin_phi_d(std::sin(phi_d)), cos_e2(std::cos(e2)),
        sin_e2(std::sin(e2)) {}
};

//! Projection of the reference velocity on the bearing: xd' cos(phi_d) + yd' sin(phi_d) [m/s].
inline double reference_radial_speed(double cos_phi_d, double sin_phi_d, const Vec2& v_d) {
  return v_d.x() * cos_phi_d + v_d.y() * sin_phi_d;
}
inline double reference_radial_speed(double phi_d, const Vec2& v_d) {
  return reference_radial_speed(std::cos(phi_d), std::sin(phi_d), v_d);
}

//! e1' = xd' cos(phi_d) + yd' sin(phi_d) - u cos(e2) [m/s] (docs/derivations.md#tracking-errors: the text drops a square).
inline double e1_dot(const ErrorAngles& a, const Vec2& v_d, double u) {
  return reference_radial_speed(a.cos_phi_d, a.sin_phi_d, v_d) - u * a.cos_e2;
}
inline double e1_dot(double phi_d, double e2, const Vec2& v_d, double u) {
  return reference_radial_speed(phi_d, v_d) - u * std::cos(e2);
}

//! phi_d' = (yd' cos(phi_d) - xd' sin(phi_d) + u sin(e2)) / e1 [rad/s]; e1 must be > 0.
inline double phi_d_dot(double e1, const ErrorAngles& a, const Vec2& v_d, double u) {
  return (v_d.y() * a.cos_phi_d - v_d.x() * a.sin_phi_d + u * a.sin_e2) / e1;
}
inline double phi_d_dot(double e1, double phi_d, double e2, const Vec2& v_d, double u) {
  return phi_d_dot(e1, ErrorAngles(phi_d, e2), v_d, u);
}

}  // namespace safetrack
