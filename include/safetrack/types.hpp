#pragma once
//! \file types.hpp
//! Basic value types shared by every concept: poses, reference samples, a non-owning span.
//! Units: metres, seconds, radians.

#include <Eigen/Core>

#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace safetrack {

using Vec2 = Eigen::Vector2d;

//! Planar pose of the unicycle (eq. 1): position [m] and heading [rad].
struct Pose {
  double x = 0.0;    //!< [m]
  double y = 0.0;    //!< [m]
  double phi = 0.0;  //!< heading [rad], any value (wrapped where needed)

  Vec2 position() const { return Vec2(x, y); }
};

//! One sample of the reference trajectory p_d(t) and its time derivative (eq. 2).
struct ReferenceSample {
  Vec2 position = Vec2::Zero();  //!< p_d [m]
  Vec2 velocity = Vec2::Zero();  //!< p_d' [m/s]
};

//! Minimal non-owning view of a contiguous array (C++17 has no std::span).
template <class T>
struct Span {
  const T* data = nullptr;
  std::size_t size = 0;

  Span() = default;
  Span(const T* d, std::size_t n) : data(d), size(n) {}
  Span(const std::vector<T>& v) : data(v.data()), size(v.size()) {}  // NOLINT(implicit)
  const T& operator[](std::size_t i) const { return data[i]; }
  const T* begin() const { return data; }
  const T* end() const { return data + size; }
};

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

//! Wrap an angle to (-pi, pi] [rad].
inline double wrap_angle(double a) {
  // Fast path, the same value as below: for -kPi < a <= kPi, remainder(a, 2 kPi) is a itself
  // (exact; |a| / (2 kPi) <= 1/2 rounds to 0, the tie at a = kPi to even 0) and a > -kPi needs
  // no shift. NaN fails both tests and goes on to the general path.
  if (a > -kPi && a <= kPi) return a;
  if (!std::isfinite(a)) return a;
  double r = std::remainder(a, 2.0 * kPi);  // in [-pi, pi]
  if (r <= -kPi) r += 2.0 * kPi;
  return r;
}

inline bool all_finite(const Pose& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.phi);
}
inline bool all_finite(const ReferenceSample& r) {
  return r.position.allFinite() && r.velocity.allFinite();
}

}  // namespace safetrack
