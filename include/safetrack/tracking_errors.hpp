#pragma once
//! \file tracking_errors.hpp
//! Tracking errors, eq. (2), and their time derivatives (docs/derivations.md#tracking-errors).

#include <cmath>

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

//! Projection of the reference velocity on the bearing: xd' cos(phi_d) + yd' sin(phi_d) [m/s].
inline double reference_radial_speed(double phi_d, const Vec2& v_d) {
  return v_d.x() * std::cos(phi_d) + v_d.y() * std::sin(phi_d);
}

//! e1' = xd' cos(phi_d) + yd' sin(phi_d) - u cos(e2) [m/s] (docs/derivations.md#tracking-errors: the text drops a square).
inline double e1_dot(double phi_d, double e2, const Vec2& v_d, double u) {
  return reference_radial_speed(phi_d, v_d) - u * std::cos(e2);
}

//! phi_d' = (yd' cos(phi_d) - xd' sin(phi_d) + u sin(e2)) / e1 [rad/s]; e1 must be > 0.
inline double phi_d_dot(double e1, double phi_d, double e2, const Vec2& v_d, double u) {
  return (v_d.y() * std::cos(phi_d) - v_d.x() * std::sin(phi_d) + u * std::sin(e2)) / e1;
}

}  // namespace safetrack
