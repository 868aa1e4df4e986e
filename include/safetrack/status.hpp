#pragma once
//! \file status.hpp
//! Status bits returned with every command of Controller::step. Several may be set at once.

#include <cstddef>
#include <cstdint>
#include <string>

namespace safetrack {
namespace status {

// clang-format off
//! The controller's status bits, declared once: X(name, bit index, doc). Bound to Python
//! (safetrack.status, safetrack.Status) from this list.
#define SAFETRACK_STATUS_BITS(X)                                                                 \
  X(invalid_input, 0,                                                                            \
    "A non-finite or out-of-range input (t, dt, pose, reference, obstacle): zero command.")      \
  X(not_reset, 1, "step() before reset(): zero command.")                                        \
  X(too_many_obstacles, 2,                                                                       \
    "More obstacles than ControllerParams::max_obstacles: zero command (none may be ignored).")  \
  X(e1_floor, 3, "e1 < e1_min: phi_d is held at its last well-defined value and phi_d' = 0.")   \
  X(e2_singular, 4,                                                                              \
    "|cos(e2)| < cos_e2_min (|e2| near pi/2), exact surge law only: u* = A cos(e2) / "           \
    "cos_e2_min^2 (continuous and bounded; u* = A / cos(e2) exactly outside this band, for "     \
    "either sign).")                                                                             \
  X(bound_violation, 5,                                                                          \
    "An error at or beyond its flexible bound: zeta saturated at tan(pi q_max / 2) and the "      \
    "guidance law switches to recovery, L (e - e_in) with e_in at q = +-0.9 inside the band, "   \
    "while following the bound's motion; the performance guarantee is lost until the error is "  \
    "back inside.")                                                                              \
  X(filter_infeasible, 6,                                                                        \
    "QP (11) infeasible: least-violation fallback (box kept hard); safety is not guaranteed.")   \
  X(u_saturated, 7, "|u*| > u_max: u clipped; zeta_1' = -L1 zeta_1 no longer holds while set.")  \
  X(w_saturated, 8, "The box |w| <= w_max cut the filtered w.")                                  \
  X(filter_active, 9, "The CBF changed w* (some constraint is binding).")                        \
  X(numerical_failure, 10,                                                                       \
    "A computed value was not finite (should not happen for valid input): zero command.")       \
  X(escape, 11,                                                                                  \
    "Safe law: a deadlock escape (docs/safe_law.md 3.13, 3.14) set the filter's target instead " \
    "of (u*, w*): the robot circulates a safe circle, off its nominal path, on purpose.")
// clang-format on

inline constexpr std::uint32_t ok = 0;
#define SAFETRACK_STATUS_CONSTANT_(name, bit, doc) inline constexpr std::uint32_t name = 1u << bit;
SAFETRACK_STATUS_BITS(SAFETRACK_STATUS_CONSTANT_)
#undef SAFETRACK_STATUS_CONSTANT_

//! One status bit: name, value (a single bit) and doc.
struct BitInfo {
  const char* name;
  std::uint32_t value;
  const char* doc;
};
#define SAFETRACK_STATUS_ROW_(name, bit, doc) BitInfo{#name, 1u << bit, doc},
//! Every single bit, in bit order.
inline constexpr BitInfo kBits[] = {SAFETRACK_STATUS_BITS(SAFETRACK_STATUS_ROW_)};
#undef SAFETRACK_STATUS_ROW_
inline constexpr std::size_t kBitCount = sizeof(kBits) / sizeof(kBits[0]);

//! Bits after which the command is the zero command.
inline constexpr std::uint32_t zero_command = invalid_input | not_reset | too_many_obstacles |
                                              numerical_failure;
//! Bits that mean a paper guarantee (performance or safety) does not hold at this step.
inline constexpr std::uint32_t guarantee_lost =
    zero_command | e1_floor | e2_singular | bound_violation | filter_infeasible;

inline constexpr std::uint32_t all_bits = (1u << kBitCount) - 1;
static_assert(kBits[kBitCount - 1].value == (1u << (kBitCount - 1)), "bits must be contiguous");

//! The multi-bit groups above, for bindings: name, value, doc.
inline constexpr BitInfo kGroups[] = {
    {"zero_command", zero_command, "Bits after which the command is the zero command."},
    {"guarantee_lost", guarantee_lost,
     "Bits that mean a paper guarantee (performance or safety) does not hold at this step."},
    {"all_bits", all_bits, "Every defined bit."},
};

inline const char* bit_name(std::uint32_t bit) {
  for (const BitInfo& b : kBits)
    if (b.value == bit) return b.name;
  return "unknown";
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
