#pragma once
//! \file unicycle.hpp
//! Unicycle kinematics, eq. (1): x' = u cos(phi), y' = u sin(phi), phi' = w,
//! and its integration over one step with constant (u, w).

#include <cmath>

#include "safetrack/types.hpp"

namespace safetrack {

//! Right-hand side of eq. (1). Returns (x', y', phi') as a Pose-shaped value [m/s, m/s, rad/s].
inline Pose unicycle_derivative(const Pose& p, double u, double w) {
  return Pose{u * std::cos(p.phi), u * std::sin(p.phi), w};
}

//! One classical RK4 step of eq. (1) with (u [m/s], w [rad/s]) held over dt [s].
inline Pose integrate_rk4(const Pose& p, double u, double w, double dt) {
  auto add = [](const Pose& a, const Pose& k, double h) {
    return Pose{a.x + h * k.x, a.y + h * k.y, a.phi + h * k.phi};
  };
  const Pose k1 = unicycle_derivative(p, u, w);
  const Pose k2 = unicycle_derivative(add(p, k1, 0.5 * dt), u, w);
  const Pose k3 = unicycle_derivative(add(p, k2, 0.5 * dt), u, w);
  const Pose k4 = unicycle_derivative(add(p, k3, dt), u, w);
  return Pose{p.x + dt / 6.0 * (k1.x + 2 * k2.x + 2 * k3.x + k4.x),
              p.y + dt / 6.0 * (k1.y + 2 * k2.y + 2 * k3.y + k4.y),
              p.phi + dt / 6.0 * (k1.phi + 2 * k2.phi + 2 * k3.phi + k4.phi)};
}

//! Exact solution of eq. (1) for constant (u, w) over dt: a circular arc (a line when w ~ 0).
inline Pose integrate_exact(const Pose& p, double u, double w, double dt) {
  const double dphi = w * dt;
  const double phi1 = p.phi + dphi;
  // sinc-style expressions stay accurate for small |w dt|.
  // Mean of (cos, sin)(phi(t)) over the step: (cos, sin)(phi + d/2) sin(d/2) / (d/2).
  const double half = 0.5 * dphi;
  const double k = std::abs(half) < 1e-4 ? 1.0 - half * half / 6.0 : std::sin(half) / half;
  const double mid = p.phi + half;
  return Pose{p.x + u * dt * k * std::cos(mid), p.y + u * dt * k * std::sin(mid), phi1};
}

}  // namespace safetrack
