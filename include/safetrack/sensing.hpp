#pragma once
//! \file sensing.hpp
//! A seeded pose sensor for simulate(): Gaussian position and heading noise, a measurement
//! delay in control steps, and dropped frames (the controller then holds the last pose it
//! received). Deterministic: the integer stream is xoshiro256** seeded through splitmix64 (the
//! same on every platform); normal deviates are Marsaglia polar pairs (std::log, std::sqrt), so
//! a seed gives bit-identical measurements with the same libm.
//!
//! Per control step k (t_k = t0 + k dt) the sensor takes frame k of the true pose,
//!   m_k = (x_k + sx n_kx, y_k + sx n_ky, phi_k + sphi n_kphi),  n ~ N(0, 1) independent,
//! and delivers frame k - d (d = delay_steps; frames before t0 are frame 0: the robot rests at its
//! initial pose before the run). With probability p (drop_probability) the delivered frame is
//! lost and the controller sees the last delivered pose again. Frame 0 (used by reset and by the
//! first step) is never lost. Every step draws the same numbers whatever is dropped (two
//! normals if position_std > 0, one if heading_std > 0, one uniform if drop_probability > 0),
//! so noise and drop pattern do not depend on each other.

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "safetrack/params.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! splitmix64 step (Steele, Lea, Flood 2014): seeds the xoshiro state from one 64-bit seed.
inline std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

//! xoshiro256** 1.0 (Blackman, Vigna 2018): 64-bit outputs, period 2^256 - 1.
class Xoshiro256 {
 public:
  explicit Xoshiro256(std::uint64_t seed = 0) { seed_with(seed); }

  void seed_with(std::uint64_t seed) {
    std::uint64_t sm = seed;
    for (auto& w : s_) w = splitmix64(sm);
    has_spare_ = false;
  }

  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  //! Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

  //! Standard normal N(0, 1) (Marsaglia's polar method; the second deviate of each pair is
  //! kept for the next call).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double a = 0.0, b = 0.0, s = 0.0;
    do {
      a = 2.0 * uniform() - 1.0;
      b = 2.0 * uniform() - 1.0;
      s = a * a + b * b;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = b * f;
    has_spare_ = true;
    return a * f;
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4] = {0, 0, 0, 0};
  double spare_ = 0.0;
  bool has_spare_ = false;
};

//! What the sensor does (see the file comment for the exact model).
struct SensorParams {
  double position_std = 0.0;      //!< std of the measured x and of y, each [m], >= 0
  double heading_std = 0.0;       //!< std of the measured phi [rad], >= 0
  int delay_steps = 0;            //!< age of the delivered frame [control steps], [0, 1e6]
  double drop_probability = 0.0;  //!< probability that a delivered frame is lost, [0, 1)
  std::uint64_t seed = 0;         //!< RNG seed (any value)
};

//! True when the sensor changes nothing (no noise, no delay, no drops): simulate() then runs
//! exactly as without one.
inline bool is_exact(const SensorParams& p) {
  return p.position_std == 0.0 && p.heading_std == 0.0 && p.delay_steps == 0 &&
         p.drop_probability == 0.0;
}

//! std::invalid_argument naming the field, its value and the allowed range.
inline void validate(const SensorParams& p) {
  detail::require(std::isfinite(p.position_std) && p.position_std >= 0.0, "position_std",
                  p.position_std, "[0, inf)");
  detail::require(std::isfinite(p.heading_std) && p.heading_std >= 0.0, "heading_std",
                  p.heading_std, "[0, inf)");
  detail::require(p.delay_steps >= 0 && p.delay_steps <= 1000000, "delay_steps",
                  static_cast<double>(p.delay_steps), "[0, 1000000]");
  detail::require(p.drop_probability >= 0.0 && p.drop_probability < 1.0, "drop_probability",
                  p.drop_probability, "[0, 1)");
}

//! The sensor's state over one run. Allocates its delay line at construction only.
class SensorModel {
 public:
  explicit SensorModel(const SensorParams& p)
      : params_((validate(p), p)), rng_(p.seed),
        line_(static_cast<std::size_t>(p.delay_steps) + 1) {}

  const SensorParams& params() const { return params_; }

  //! Back to the start of a run (same seed: the same measurements again).
  void restart() {
    rng_.seed_with(params_.seed);
    frames_ = 0;
  }

  //! The pose the controller sees at this control step, given the true pose now. Call once
  //! per step, the first call being step 0 (t0).
  Pose measure(const Pose& truth) {
    Pose m = truth;
    if (params_.position_std > 0.0) {
      m.x += params_.position_std * rng_.normal();
      m.y += params_.position_std * rng_.normal();
    }
    if (params_.heading_std > 0.0) m.phi += params_.heading_std * rng_.normal();
    const bool lost = params_.drop_probability > 0.0 && rng_.uniform() < params_.drop_probability;
    const std::size_t n = line_.size();
    if (frames_ == 0) {
      for (auto& f : line_) f = m;  // before t0 the robot rests at frame 0
      held_ = m;
    } else {
      line_[frames_ % n] = m;
      if (!lost) held_ = line_[(frames_ + 1) % n];  // frame k - d
    }
    ++frames_;
    return held_;
  }

 private:
  SensorParams params_;
  Xoshiro256 rng_;
  std::vector<Pose> line_;  //!< the last delay_steps + 1 frames, frame k at k mod (d + 1)
  std::size_t frames_ = 0;
  Pose held_;
};

}  // namespace safetrack
