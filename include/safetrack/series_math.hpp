#pragma once
//! \file series_math.hpp
//! Short power series in place of libm calls on the safe law's step (docs/safe_law.md 3.17,
//! "Second pass"). Each is within a few ulp of the libm value it replaces (tested over 10^5
//! random arguments against it in tests/cpp/test_derivatives.cpp); the `paper` and `robust`
//! methods never call them.
//!
//! * e^(-x) and 1 - e^(-x) for 0 <= x <= kSeriesMaxX (the eta update of eq. 7 over one hold:
//!   x = c kappa dt): Taylor series to x^9, whose remainder is below 1e-19 (relative) there.
//! * tan(pi q / 2) for |q| <= 1 (the transformation (6) and zeta_ref): the argument
//!   a = (pi / 2) q is rounded as std::tan(0.5 * kPi * q) rounds it; tan a = sin a / cos a for
//!   |a| <= pi / 4, and cos r / sin r with r = pi / 2 - |a| (exact in two parts) otherwise, sin
//!   and cos by Taylor series to r^17 and r^18 (remainders below 1e-18 on [0, pi / 4]).
//! * atan2(y, x) (phi_d of eq. 2) and sin, cos of the heading: see atan2_series and
//!   sin_cos_series.

#include <cmath>

#include "safetrack/types.hpp"

namespace safetrack {

//! The largest x for which exp_neg_series and one_minus_exp_neg_series are used.
inline constexpr double kSeriesMaxX = 1.0 / 32.0;

//! e^(-x) for 0 <= x <= kSeriesMaxX (Horner form of sum_{k<=9} (-x)^k / k!).
inline double exp_neg_series(double x) noexcept {
  const double y = -x;
  double p = 2.7557319223985893e-06;  // 1/9!
  p = p * y + 2.48015873015873e-05;   // 1/8!
  p = p * y + 0.0001984126984126984;  // 1/7!
  p = p * y + 0.001388888888888889;   // 1/6!
  p = p * y + 0.008333333333333333;   // 1/5!
  p = p * y + 0.041666666666666664;   // 1/4!
  p = p * y + 0.16666666666666666;    // 1/3!
  p = p * y + 0.5;
  p = p * y + 1.0;
  return p * y + 1.0;
}

//! 1 - e^(-x) = -expm1(-x) for 0 <= x <= kSeriesMaxX: x sum_{k<=9} (-x)^k / (k + 1)!.
inline double one_minus_exp_neg_series(double x) noexcept {
  const double y = -x;
  double p = 2.755731922398589e-07;   // 1/10!
  p = p * y + 2.7557319223985893e-06; // 1/9!
  p = p * y + 2.48015873015873e-05;
  p = p * y + 0.0001984126984126984;
  p = p * y + 0.001388888888888889;
  p = p * y + 0.008333333333333333;
  p = p * y + 0.041666666666666664;
  p = p * y + 0.16666666666666666;
  p = p * y + 0.5;
  return x + x * (p * y);
}

namespace detail {
//! sin r - r and cos r - 1 for |r| <= pi / 4, as r^3 P(r^2) and r^2 Q(r^2) (Taylor).
inline void sin_cos_series(double r, double& s, double& c) noexcept {
  const double z = r * r;
  double p = 2.8114572543455206e-15;  // 1/17!
  p = p * z - 7.647163731819816e-13;
  p = p * z + 1.6059043836821613e-10;
  p = p * z - 2.505210838544172e-08;
  p = p * z + 2.7557319223985893e-06;
  p = p * z - 0.0001984126984126984;
  p = p * z + 0.008333333333333333;
  p = p * z - 0.16666666666666666;
  double q = -1.5619206968586225e-16;  // -1/18!
  q = q * z + 4.779477332387385e-14;
  q = q * z - 1.1470745597729725e-11;
  q = q * z + 2.08767569878681e-09;
  q = q * z - 2.755731922398589e-07;
  q = q * z + 2.48015873015873e-05;
  q = q * z - 0.001388888888888889;
  q = q * z + 0.041666666666666664;
  q = q * z - 0.5;
  s = r * z * p;  // sin r - r
  c = z * q;      // cos r - 1
}
}  // namespace detail

//! tan(a), a = (pi / 2) q rounded as in std::tan(0.5 * kPi * q), for |q| <= 1 (|a| <= pi / 2;
//! at |a| = pi / 2 in double, cot of the 6.1e-17 that remains, as libm's tan gives).
inline double tan_half_pi(double q) noexcept {
  const double a = 0.5 * kPi * q;
  const double x = std::abs(a);
  double s, c;
  double t;
  if (x <= 0.25 * kPi) {
    detail::sin_cos_series(x, s, c);
    t = (x + s) / (1.0 + c);
  } else {
    // r = pi / 2 - x = (kPi / 2 - x) + kPiOver2Lo: the first part exact (x in [pi / 4, pi / 2]).
    constexpr double kPiOver2Lo = 6.123233995736766e-17;
    const double r = 0.5 * kPi - x;
    detail::sin_cos_series(r, s, c);
    // sin(r + l) = sin r + l cos r, cos(r + l) = cos r - l sin r (l^2 below rounding)
    const double sin_r = r + (s + kPiOver2Lo * (1.0 + c));
    const double cos_r = 1.0 + (c - kPiOver2Lo * r);
    t = cos_r / sin_r;
  }
  return std::copysign(t, a);
}

//! sin(phi) and cos(phi) (the safe law's one sincos per step, 3.17): for |phi| <= 1e5, phi =
//! k pi / 2 + r with pi / 2 in three parts (the first two of 33 bits, so k times each is exact
//! for |k| < 2^20), |r| <= pi / 4, and the Taylor series of sin r and cos r; std::sin and
//! std::cos otherwise.
inline void sin_cos_series(double phi, double& sin_phi, double& cos_phi) noexcept {
  if (!(std::abs(phi) <= 1e5)) {
    sin_phi = std::sin(phi);
    cos_phi = std::cos(phi);
    return;
  }
  constexpr double kTwoOverPi = 0.6366197723675814;
  constexpr double kP1 = 1.5707963267341256, kP2 = 6.077100506303966e-11,
                   kP3 = 2.0222662487959506e-21;  // pi / 2 = kP1 + kP2 + kP3 + O(1e-38)
  constexpr double kRound = 6755399441055744.0;    // 1.5 * 2^52: adding it rounds to an integer
  const double kd = (phi * kTwoOverPi + kRound) - kRound;
  const double r = ((phi - kd * kP1) - kd * kP2) - kd * kP3;
  double s, c;
  detail::sin_cos_series(r, s, c);
  const double sr = r + s, cr = 1.0 + c;
  switch (static_cast<long>(kd) & 3) {
    case 0: sin_phi = sr; cos_phi = cr; break;
    case 1: sin_phi = cr; cos_phi = -sr; break;
    case 2: sin_phi = -sr; cos_phi = -cr; break;
    default: sin_phi = -cr; cos_phi = sr; break;
  }
}

namespace detail {
//! atan(j / 8) for j = 0..8, rounded (hi) and the rest (lo).
inline constexpr double kAtanEighthHi[9] = {
    0.0,                 0.12435499454676144, 0.24497866312686414,
    0.35877067027057225, 0.4636476090008061,  0.5585993153435624,
    0.6435011087932844,  0.7188299996216245,  0.7853981633974483};
inline constexpr double kAtanEighthLo[9] = {
    0.0,                     -3.1253241424539383e-18, 1.0698755618734451e-17,
    -2.4623815582638635e-17, 2.2698777452961687e-17,  -5.4556305485916264e-18,
    1.5834785051444286e-17,  -2.1478388444456983e-17, 3.061616997868383e-17};
}  // namespace detail

//! atan2(y, x) in (-pi, pi] (series_math.hpp: the safe law's phi_d, eq. 2): for finite, non-zero
//! x and y, atan z of z = min(|x|, |y|) / max(|x|, |y|) in (0, 1] as atan(j / 8) + atan w,
//! w = (z - j / 8) / (1 + z j / 8), j = round(8 z) (z - j / 8 exact, |w| <= 1 / 16), atan w by
//! its Taylor series to w^15 (remainder below 1e-20, relative), then the octant; zeros,
//! infinities and NaN by std::atan2.
inline double atan2_series(double y, double x) noexcept {
  const double ax = std::abs(x), ay = std::abs(y);
  if (!(ax > 0.0 && ay > 0.0 && ax < kInf && ay < kInf)) return std::atan2(y, x);
  constexpr double kPiLo = 1.2246467991473532e-16, kPiOver2Lo = 6.123233995736766e-17;
  const bool steep = ay > ax;
  const double z = steep ? ax / ay : ay / ax;
  const int j = static_cast<int>(8.0 * z + 0.5);
  const double tj = 0.125 * j;
  const double w = (z - tj) / (1.0 + z * tj);
  const double w2 = w * w;
  double p = -0.06666666666666667;  // -1/15
  p = p * w2 + 0.07692307692307693;
  p = p * w2 - 0.09090909090909091;
  p = p * w2 + 0.1111111111111111;
  p = p * w2 - 0.14285714285714285;
  p = p * w2 + 0.2;
  p = p * w2 - 0.3333333333333333;
  double r = detail::kAtanEighthHi[j] + (detail::kAtanEighthLo[j] + (w + w * w2 * p));
  if (steep) r = (0.5 * kPi - r) + kPiOver2Lo;
  if (x < 0.0) r = (kPi - r) + kPiLo;
  return std::copysign(r, y);
}

}  // namespace safetrack
