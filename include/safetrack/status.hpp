#pragma once
//! \file status.hpp
//! Status bits returned with every command of Controller::step. Several may be set at once.

#include <cstdint>
#include <string>

namespace safetrack {
namespace status {

inline constexpr std::uint32_t ok = 0;
//! A non-finite or out-of-range input (t, dt, pose, reference, obstacle): zero command.
inline constexpr std::uint32_t invalid_input = 1u << 0;
//! step() before reset(): zero command.
inline constexpr std::uint32_t not_reset = 1u << 1;
//! More obstacles than ControllerParams::max_obstacles: zero command (none may be ignored).
inline constexpr std::uint32_t too_many_obstacles = 1u << 2;
//! e1 < e1_min: phi_d is held at its last well-defined value and phi_d' = 0.
inline constexpr std::uint32_t e1_floor = 1u << 3;
//! |cos(e2)| < cos_e2_min (|e2| near pi/2), exact surge law only: u* = A cos(e2) / cos_e2_min^2
//! (continuous and bounded; u* = A / cos(e2) exactly outside this band, for either sign).
inline constexpr std::uint32_t e2_singular = 1u << 4;
//! An error at or beyond its flexible bound: zeta saturated at tan(pi q_max / 2) and the guidance
//! law switches to recovery, L (e - e_in) with e_in at q = +-0.9 inside the band, while following
//! the bound's motion; the performance guarantee is lost until the error is back inside.
inline constexpr std::uint32_t bound_violation = 1u << 5;
//! QP (11) infeasible: least-violation fallback (box kept hard); safety is not guaranteed.
inline constexpr std::uint32_t filter_infeasible = 1u << 6;
//! |u*| > u_max: u clipped; zeta_1' = -L1 zeta_1 no longer holds while set.
inline constexpr std::uint32_t u_saturated = 1u << 7;
//! The box |w| <= w_max cut the filtered w.
inline constexpr std::uint32_t w_saturated = 1u << 8;
//! The CBF changed w* (some constraint is binding).
inline constexpr std::uint32_t filter_active = 1u << 9;
//! A computed value was not finite (should not happen for valid input): zero command.
inline constexpr std::uint32_t numerical_failure = 1u << 10;

//! Bits after which the command is the zero command.
inline constexpr std::uint32_t zero_command = invalid_input | not_reset | too_many_obstacles |
                                              numerical_failure;
//! Bits that mean a paper guarantee (performance or safety) does not hold at this step.
inline constexpr std::uint32_t guarantee_lost =
    zero_command | e1_floor | e2_singular | bound_violation | filter_infeasible;

inline constexpr std::uint32_t all_bits = (1u << 11) - 1;

inline const char* bit_name(std::uint32_t bit) {
  switch (bit) {
    case invalid_input: return "invalid_input";
    case not_reset: return "not_reset";
    case too_many_obstacles: return "too_many_obstacles";
    case e1_floor: return "e1_floor";
    case e2_singular: return "e2_singular";
    case bound_violation: return "bound_violation";
    case filter_infeasible: return "filter_infeasible";
    case u_saturated: return "u_saturated";
    case w_saturated: return "w_saturated";
    case filter_active: return "filter_active";
    case numerical_failure: return "numerical_failure";
    default: return "unknown";
  }
}

//! "ok" or the names of the set bits joined by '|' (allocates: not for the real-time path).
inline std::string to_string(std::uint32_t s) {
  if (s == ok) return "ok";
  std::string out;
  for (std::uint32_t bit = 1; bit != 0 && bit <= s; bit <<= 1) {
    if (s & bit) {
      if (!out.empty()) out += '|';
      out += bit_name(bit);
    }
  }
  return out;
}

}  // namespace status
}  // namespace safetrack
