#pragma once
//! \file trajectory.hpp
//! Reference trajectories p_d(t) with their derivative p_d'(t) (eq. 2 needs both).
//! Every type has `ReferenceSample sample(double t) const` (t in seconds); `Trajectory` holds any.

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "safetrack/types.hpp"

namespace safetrack {

//! The paper's reference (section A): p_d = (x0 + vx t, y0 + amplitude sin(omega t)).
//! Paper values: vx = 0.5 m/s, amplitude = -10 m, omega = 0.05 rad/s, x0 = y0 = 0.
struct Sinusoid {
  double vx = 0.5;          //!< [m/s]
  double amplitude = -10.0; //!< [m]
  double omega = 0.05;      //!< [rad/s]
  double x0 = 0.0;          //!< [m]
  double y0 = 0.0;          //!< [m]
  ReferenceSample sample(double t) const {
    ReferenceSample s;
    s.position = Vec2(x0 + vx * t, y0 + amplitude * std::sin(omega * t));
    s.velocity = Vec2(vx, amplitude * omega * std::cos(omega * t));
    return s;
  }
};

//! Straight line p_d = start + velocity t.
struct Line {
  Vec2 start = Vec2::Zero();        //!< [m]
  Vec2 velocity = Vec2(1.0, 0.0);   //!< [m/s]
  ReferenceSample sample(double t) const {
    return ReferenceSample{start + velocity * t, velocity};
  }
};

//! Circle p_d = center + radius (cos(omega t + phase), sin(omega t + phase)); omega < 0 is clockwise.
struct Circle {
  Vec2 center = Vec2::Zero();  //!< [m]
  double radius = 1.0;         //!< [m]
  double omega = 0.1;          //!< [rad/s]
  double phase = 0.0;          //!< [rad]
  ReferenceSample sample(double t) const {
    const double a = omega * t + phase;
    return ReferenceSample{center + radius * Vec2(std::cos(a), std::sin(a)),
                           radius * omega * Vec2(-std::sin(a), std::cos(a))};
  }
};

//! Lemniscate of Gerono (figure eight):
//! p_d = center + (a sin(omega t), (a / 2) sin(2 omega t)); width 2a, height a.
struct Lemniscate {
  Vec2 center = Vec2::Zero();  //!< [m]
  double a = 1.0;              //!< half width [m]
  double omega = 0.1;          //!< [rad/s]
  ReferenceSample sample(double t) const {
    const double s = omega * t;
    return ReferenceSample{center + Vec2(a * std::sin(s), 0.5 * a * std::sin(2.0 * s)),
                           Vec2(a * omega * std::cos(s), a * omega * std::cos(2.0 * s))};
  }
};

//! A C1 trajectory through samples (t_k, p_k, v_k): cubic Hermite interpolation per interval.
//! Before the first time the first sample is held, after the last the last one, both with zero
//! velocity (a robot waits at the start and stops at the end); at t_0 and t_N exactly the given
//! velocities are returned.
class SampledTrajectory {
 public:
  SampledTrajectory() = default;
  //! times strictly increasing (at least two), positions and velocities of the same length.
  //! Throws std::invalid_argument naming the offending input.
  SampledTrajectory(std::vector<double> times, std::vector<Vec2> positions,
                    std::vector<Vec2> velocities)
      : t_(std::move(times)), p_(std::move(positions)), v_(std::move(velocities)) {
    if (t_.size() < 2)
      throw std::invalid_argument("SampledTrajectory: times has " + std::to_string(t_.size()) +
                                  " samples; at least 2 are required");
    if (p_.size() != t_.size() || v_.size() != t_.size())
      throw std::invalid_argument(
          "SampledTrajectory: positions (" + std::to_string(p_.size()) + ") and velocities (" +
          std::to_string(v_.size()) + ") must have as many rows as times (" +
          std::to_string(t_.size()) + ")");
    for (std::size_t k = 0; k < t_.size(); ++k) {
      if (!std::isfinite(t_[k]) || !p_[k].allFinite() || !v_[k].allFinite())
        throw std::invalid_argument("SampledTrajectory: sample " + std::to_string(k) +
                                    " is not finite");
      if (k > 0 && !(t_[k] > t_[k - 1]))
        throw std::invalid_argument("SampledTrajectory: times[" + std::to_string(k) + "] = " +
                                    std::to_string(t_[k]) + " must be > times[" +
                                    std::to_string(k - 1) + "] = " + std::to_string(t_[k - 1]));
    }
  }

  const std::vector<double>& times() const { return t_; }
  const std::vector<Vec2>& positions() const { return p_; }
  const std::vector<Vec2>& velocities() const { return v_; }

  ReferenceSample sample(double t) const {
    if (t_.empty()) return {};
    if (t < t_.front() || std::isnan(t)) return ReferenceSample{p_.front(), Vec2::Zero()};
    if (t > t_.back()) return ReferenceSample{p_.back(), Vec2::Zero()};
    if (t == t_.back()) return ReferenceSample{p_.back(), v_.back()};
    const auto it = std::upper_bound(t_.begin(), t_.end(), t);
    const std::size_t k = static_cast<std::size_t>(it - t_.begin()) - 1;
    const double h = t_[k + 1] - t_[k];
    const double s = (t - t_[k]) / h;
    const double s2 = s * s, s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2,
                 h11 = s3 - s2;
    const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s,
                 d11 = 3 * s2 - 2 * s;
    ReferenceSample r;
    r.position = h00 * p_[k] + h10 * h * v_[k] + h01 * p_[k + 1] + h11 * h * v_[k + 1];
    r.velocity = (d00 * p_[k] + d01 * p_[k + 1]) / h + d10 * v_[k] + d11 * v_[k + 1];
    return r;
  }

 private:
  std::vector<double> t_;
  std::vector<Vec2> p_;
  std::vector<Vec2> v_;
};

//! Any of the reference trajectories above.
class Trajectory {
 public:
  using Variant = std::variant<Sinusoid, Line, Circle, Lemniscate, SampledTrajectory>;
  Trajectory() : v_(Sinusoid{}) {}
  template <class T, class = std::enable_if_t<std::is_constructible_v<Variant, T>>>
  Trajectory(T t) : v_(std::move(t)) {}  // NOLINT(implicit)

  ReferenceSample sample(double t) const {
    return std::visit([t](const auto& x) { return x.sample(t); }, v_);
  }
  const Variant& variant() const { return v_; }

 private:
  Variant v_;
};

}  // namespace safetrack
