#pragma once
//! \file obstacle.hpp
//! A circular obstacle (paper, "Problem Statement"): centre p_o, radius R_o, safety margin rho_o,
//! heading weight beta_o of the position-heading CBF (9). Moving obstacles carry p_o'.

#include <cmath>
#include <string>

#include "safetrack/types.hpp"

namespace safetrack {

struct Obstacle {
  Vec2 position = Vec2::Zero();  //!< centre p_o [m]
  Vec2 velocity = Vec2::Zero();  //!< p_o' [m/s] (zero for a static obstacle)
  double radius = 1.0;           //!< R_o [m], > 0
  double margin = 0.5;           //!< rho_o [m], >= 0; the safe distance is R_o + rho_o
  double beta = 1.0;             //!< beta_o [m^2], >= 0, weight of the heading term in (9)

  //! R_o + rho_o [m].
  double safe_radius() const { return radius + margin; }
  //! Centre at time t for a constant-velocity obstacle whose centre is `position` at t = 0.
  Vec2 position_at(double t) const { return position + velocity * t; }
  //! Every field finite. x * 0 is 0 for finite x and NaN for inf or NaN, so the sum is 0 exactly
  //! when all seven are finite: one branch on the real-time path (joint_filter.hpp does the same).
  bool finite() const {
    return position.x() * 0.0 + position.y() * 0.0 + velocity.x() * 0.0 + velocity.y() * 0.0 +
               radius * 0.0 + margin * 0.0 + beta * 0.0 ==
           0.0;
  }
};

//! The one validity check of an obstacle: finite centre and velocity, R_o in (0, inf),
//! rho_o and beta_o in [0, inf). No allocation (used on the real-time path).
inline bool obstacle_valid(const Obstacle& o) noexcept {
  return o.finite() && o.radius > 0.0 && o.margin >= 0.0 && o.beta >= 0.0;
}

//! Reason an obstacle's parameters are invalid (which part of obstacle_valid fails), or an
//! empty string when they are valid.
inline std::string obstacle_error(const Obstacle& o) {
  if (obstacle_valid(o)) return {};
  if (!o.position.allFinite()) return "obstacle position must be finite";
  if (!o.velocity.allFinite()) return "obstacle velocity must be finite";
  if (!(o.radius > 0.0) || !std::isfinite(o.radius))
    return "obstacle radius = " + std::to_string(o.radius) + " must be in (0, inf)";
  if (!(o.margin >= 0.0) || !std::isfinite(o.margin))
    return "obstacle margin = " + std::to_string(o.margin) + " must be in [0, inf)";
  if (!(o.beta >= 0.0) || !std::isfinite(o.beta))
    return "obstacle beta = " + std::to_string(o.beta) + " must be in [0, inf)";
  return {};
}

}  // namespace safetrack
