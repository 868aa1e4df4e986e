#pragma once
//! \file wheels.hpp
//! Wheel mappings from the body command (u [m/s] forward, w [rad/s]) to wheel angular speeds
//! [rad/s], and back, with saturation that keeps the ratio of u to w (so the path curvature, and
//! the CBF's heading decision, is preserved while the speed along it is reduced).

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace safetrack {

//! Mecanum platform (the paper's experiment robot). Wheel order FL, FR, RL, RR; body x forward,
//! y left; rollers in the usual X (O-from-below) layout.
//!   w_FL = (vx - vy - k w) / r,  w_FR = (vx + vy + k w) / r,
//!   w_RL = (vx + vy - k w) / r,  w_RR = (vx - vy + k w) / r,   k = lx + ly
struct MecanumWheels {
  double lx = 0.1;    //!< half the wheelbase (front-rear axle distance / 2) [m], > 0
  double ly = 0.1;    //!< half the track width (left-right distance / 2) [m], > 0
  double radius = 0.03;  //!< wheel radius r [m], > 0
  double max_wheel_speed = std::numeric_limits<double>::infinity();  //!< [rad/s], > 0

  static constexpr std::size_t count = 4;
  using Speeds = std::array<double, 4>;

  void validate() const {
    auto req = [](const char* name, double v, bool ok, const char* range) {
      if (!ok)
        throw std::invalid_argument(std::string("MecanumWheels.") + name + " = " +
                                    std::to_string(v) + " is out of range; allowed: " + range);
    };
    req("lx", lx, lx > 0.0 && std::isfinite(lx), "(0, inf)");
    req("ly", ly, ly > 0.0 && std::isfinite(ly), "(0, inf)");
    req("radius", radius, radius > 0.0 && std::isfinite(radius), "(0, inf)");
    req("max_wheel_speed", max_wheel_speed, max_wheel_speed > 0.0, "(0, inf]");
  }

  //! Inverse kinematics for a body twist (vx, vy [m/s], w [rad/s]), without saturation.
  Speeds inverse(double vx, double vy, double w) const {
    const double k = lx + ly;
    return {(vx - vy - k * w) / radius, (vx + vy + k * w) / radius,
            (vx + vy - k * w) / radius, (vx - vy + k * w) / radius};
  }
  //! Forward kinematics: (vx, vy, w) from the four wheel speeds (least squares for noisy input).
  std::array<double, 3> forward(const Speeds& s) const {
    const double k = lx + ly;
    return {radius / 4.0 * (s[0] + s[1] + s[2] + s[3]),
            radius / 4.0 * (-s[0] + s[1] + s[2] - s[3]),
            radius / (4.0 * k) * (-s[0] + s[1] - s[2] + s[3])};
  }
};

//! Differential drive: wheel order (left, right).
//!   w_L = (u - w b / 2) / r,  w_R = (u + w b / 2) / r,  b = track width
struct DifferentialWheels {
  double track_width = 0.3;  //!< distance between the wheels b [m], > 0
  double radius = 0.05;      //!< wheel radius r [m], > 0
  double max_wheel_speed = std::numeric_limits<double>::infinity();  //!< [rad/s], > 0

  static constexpr std::size_t count = 2;
  using Speeds = std::array<double, 2>;

  void validate() const {
    auto req = [](const char* name, double v, bool ok, const char* range) {
      if (!ok)
        throw std::invalid_argument(std::string("DifferentialWheels.") + name + " = " +
                                    std::to_string(v) + " is out of range; allowed: " + range);
    };
    req("track_width", track_width, track_width > 0.0 && std::isfinite(track_width), "(0, inf)");
    req("radius", radius, radius > 0.0 && std::isfinite(radius), "(0, inf)");
    req("max_wheel_speed", max_wheel_speed, max_wheel_speed > 0.0, "(0, inf]");
  }

  Speeds inverse(double u, double /*vy*/, double w) const {
    return {(u - 0.5 * track_width * w) / radius, (u + 0.5 * track_width * w) / radius};
  }
  std::array<double, 3> forward(const Speeds& s) const {
    return {radius * 0.5 * (s[0] + s[1]), 0.0, radius * (s[1] - s[0]) / track_width};
  }
};

//! Wheel speeds for a unicycle command, saturated by one common scale so that u / w is kept.
template <class Wheels>
struct WheelCommand {
  typename Wheels::Speeds speeds{};  //!< [rad/s], in the wheel order of Wheels
  double u = 0.0;                    //!< body surge speed actually commanded [m/s]
  double w = 0.0;                    //!< body angular speed actually commanded [rad/s]
  double scale = 1.0;                //!< common factor applied (1 = not saturated)
  bool saturated = false;
};

template <class Wheels>
WheelCommand<Wheels> wheel_command(const Wheels& wheels, double u, double w) noexcept {
  WheelCommand<Wheels> c;
  c.speeds = wheels.inverse(u, 0.0, w);
  double peak = 0.0;
  for (double s : c.speeds) peak = std::max(peak, std::abs(s));
  if (peak > wheels.max_wheel_speed) {
    c.scale = wheels.max_wheel_speed / peak;
    c.saturated = true;
    // Clamp after scaling: s * (max / peak) can round to max (1 + 2^-52).
    for (double& s : c.speeds)
      s = std::clamp(s * c.scale, -wheels.max_wheel_speed, wheels.max_wheel_speed);
  }
  c.u = u * c.scale;
  c.w = w * c.scale;
  return c;
}

}  // namespace safetrack
