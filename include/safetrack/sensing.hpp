#pragma once
//! \file sensing.hpp
//! A seeded pose sensor for simulate(): Gaussian position and heading noise, a measurement
//! delay in control steps, and dropped frames (the controller then holds the last pose it
//! received). Deterministic: the integer stream is xoshiro256** seeded through splitmix64 (the
//! same on every platform); normal deviates come from a 128-layer ziggurat (std::exp, std::log
//! on its rare slow paths and in its table), so a seed gives bit-identical measurements with the
//! same libm.
//!
//! Per control step k (t_k = t0 + k dt) the sensor takes frame k of the true pose,
//!   m_k = (x_k + sx n_kx, y_k + sx n_ky, phi_k + sphi n_kphi),  n ~ N(0, 1) independent,
//! and delivers frame k - d (d = delay_steps; frames before t0 are frame 0: the robot rests at its
//! initial pose before the run). With probability p (drop_probability) the delivered frame is
//! lost and the controller sees the last delivered pose again. Frame 0 (used by reset and by the
//! first step) is never lost. Every step draws its numbers in the same order whatever is dropped
//! (two normals if position_std > 0, one if heading_std > 0, then one uniform if
//! drop_probability > 0), so noise and drop pattern do not depend on each other.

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

  //! Standard normal N(0, 1): the ziggurat method with 128 layers (Marsaglia, Tsang 2000, in
  //! Doornik's ZIGNOR form, 2005): one 64-bit draw gives the layer (its low 7 bits) and a
  //! uniform in (-1, 1) (its high 53 bits); 98.8 % of the draws end at one comparison, the rest
  //! at the layer's wedge test (two exp) or at Marsaglia's exact tail beyond R (two log). Exact
  //! (no approximation of the density): a rejection method whose acceptance regions cover N(0, 1)
  //! exactly.
  double normal() {
    // The common case inline; the rest (wedges, tail, redraws) in a call of its own.
    const Ziggurat& z = ziggurat();
    const std::uint64_t bits = next();
    const unsigned i = static_cast<unsigned>(bits & 0x7F);
    const double u = static_cast<double>(bits >> 11) * 0x1.0p-52 - 1.0;  // [-1, 1)
    if (std::abs(u) < z.r[i]) return u * z.x[i];
    return normal_rare(i, u);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

  //! Layer edges x[i] (x[0] = V / f(R) the base strip's equivalent width, x[1] = R, x[128] = 0)
  //! and ratios r[i] = x[i + 1] / x[i], f(x) = exp(-x^2 / 2); each layer has area V.
  struct Ziggurat {
    double x[129];
    double r[128];
    Ziggurat() {
      constexpr double R = 3.442619855899;        // start of the tail
      constexpr double V = 9.91256303526217e-3;   // area of each layer
      double f = std::exp(-0.5 * R * R);
      x[0] = V / f;
      x[1] = R;
      x[128] = 0.0;
      for (int i = 2; i < 128; ++i) {
        x[i] = std::sqrt(-2.0 * std::log(V / x[i - 1] + f));
        f = std::exp(-0.5 * x[i] * x[i]);
      }
      for (int i = 0; i < 128; ++i) r[i] = x[i + 1] / x[i];
    }
  };
  static const Ziggurat& ziggurat() {
    static const Ziggurat z;  // built once (thread-safe), then read only
    return z;
  }
  //! normal() past its first comparison: layer i's wedge (or the tail for i = 0) for the draw
  //! u, then new draws until one is accepted.
#if defined(__GNUC__)
  __attribute__((noinline))
#endif
  double normal_rare(unsigned i, double u) {
    const Ziggurat& z = ziggurat();
    for (;;) {
      if (i == 0) return tail(u < 0.0);
      const double x = u * z.x[i];
      const double f0 = std::exp(-0.5 * (z.x[i] * z.x[i] - x * x));
      const double f1 = std::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - x * x));
      if (f1 + uniform() * (f0 - f1) < 1.0) return x;
      const std::uint64_t bits = next();
      i = static_cast<unsigned>(bits & 0x7F);
      u = static_cast<double>(bits >> 11) * 0x1.0p-52 - 1.0;
      if (std::abs(u) < z.r[i]) return u * z.x[i];
    }
  }
  //! Uniform in (0, 1]: never 0 (its log is taken).
  double uniform_open() { return (static_cast<double>(next() >> 11) + 1.0) * 0x1.0p-53; }
  //! |z| > R from the exact tail (Marsaglia 1964), with the sign asked for.
  double tail(bool negative) {
    constexpr double R = 3.442619855899;
    double x = 0.0, y = 0.0;
    do {
      x = std::log(uniform_open()) / R;
      y = std::log(uniform_open());
    } while (-2.0 * y < x * x);
    return negative ? x - R : R - x;
  }

  std::uint64_t s_[4] = {0, 0, 0, 0};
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
    head_ = 0;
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
    // head_ = frames_ mod (d + 1), kept by a compare (no division on the step)
    const std::size_t n = line_.size();
    if (frames_ == 0) {
      for (auto& f : line_) f = m;  // before t0 the robot rests at frame 0
      held_ = m;
    } else {
      line_[head_] = m;
      const std::size_t oldest = head_ + 1 == n ? 0 : head_ + 1;
      if (!lost) held_ = line_[oldest];  // frame k - d
    }
    ++frames_;
    head_ = head_ + 1 == n ? 0 : head_ + 1;
    return held_;
  }

 private:
  SensorParams params_;
  Xoshiro256 rng_;
  std::vector<Pose> line_;  //!< the last delay_steps + 1 frames, frame k at k mod (d + 1)
  std::size_t frames_ = 0;
  std::size_t head_ = 0;  //!< frames_ mod (delay_steps + 1): where frame frames_ goes
  Pose held_;
};

}  // namespace safetrack
