#pragma once
//! \file enums.hpp
//! Every enumeration of the library in one place, each declared once from an X-macro list of
//! (value, doc). The same list gives the value names (the spelling used by TOML files, the CLI,
//! the Python bindings and the LCM bridge) through EnumInfo<E>:
//!   EnumInfo<Method>::name(Method::no_filter) == "no_filter"
//!   EnumInfo<Method>::parse("inflexible", m) -> true, m == Method::inflexible

#include <cstddef>
#include <cstring>
#include <string>

namespace safetrack {

//! Which controller of the paper's comparison.
#define SAFETRACK_METHOD_VALUES(X)                                                    \
  X(proposed, "flexible bounds (eta from eq. 7) + CBF filter (11): the paper's method") \
  X(inflexible, "eta = 0 (standard PPC, the paper's comparison [9]) + CBF filter")     \
  X(no_filter, "flexible bounds, w = w* (no CBF): the paper's Fig. 4(b)")                \
  X(safe, "the safe law (docs/safe_law.md#safe-design): funnels built at reset, an auxiliary " \
          "system that absorbs every input deviation, (u, w) filtered together")

//! Form of u* in eq. (8).
#define SAFETRACK_SURGE_LAW_VALUES(X)                              \
  X(exact, "u* = A / cos(e2), exact while |e2| < pi/2")            \
  X(previous_u, "u* = A + 2 u_prev sin^2(e2 / 2), the printed form with the last applied u")

//! How the eq. (7) inputs of several obstacles are combined into one tau.
#define SAFETRACK_TAU_COMBINATION_VALUES(X)       \
  X(sum, "tau = sum of the per-obstacle inputs")  \
  X(max, "tau = max of the per-obstacle inputs")

//! Plant integration of eq. (1) over one zero-order hold in simulate().
#define SAFETRACK_INTEGRATOR_VALUES(X)          \
  X(rk4, "classical 4th-order Runge-Kutta")     \
  X(exact, "exact circular arc for constant (u, w)")

#define SAFETRACK_ENUM_VALUE_(value, doc) value,
enum class Method { SAFETRACK_METHOD_VALUES(SAFETRACK_ENUM_VALUE_) };
enum class SurgeLaw { SAFETRACK_SURGE_LAW_VALUES(SAFETRACK_ENUM_VALUE_) };
enum class TauCombination { SAFETRACK_TAU_COMBINATION_VALUES(SAFETRACK_ENUM_VALUE_) };
enum class Integrator { SAFETRACK_INTEGRATOR_VALUES(SAFETRACK_ENUM_VALUE_) };
#undef SAFETRACK_ENUM_VALUE_

//! Index of each of the four flexible bounds in tau_scale and eta arrays (1r, 1l, 2r, 2l).
enum BoundIndex : std::size_t { b1r = 0, b1l = 1, b2r = 2, b2l = 3 };
//! Names of the four bounds, in BoundIndex order.
inline constexpr const char* kBoundNames[4] = {"1r", "1l", "2r", "2l"};

//! One value of an enumeration: its name and documentation.
template <class E>
struct EnumValue {
  E value;
  const char* name;
  const char* doc;
};

//! The values of E in declaration order, with type_name and doc (specialised below).
template <class E>
struct EnumInfo;

#define SAFETRACK_ENUM_ROW_(value, doc) EnumValue<E>{E::value, #value, doc},
#define SAFETRACK_ENUM_INFO_(Enum, LIST, description)                       \
  template <>                                                               \
  struct EnumInfo<Enum> {                                                   \
    using E = Enum;                                                         \
    static constexpr const char* type_name = #Enum;                         \
    static constexpr const char* doc = description;                         \
    static constexpr EnumValue<E> values[] = {LIST(SAFETRACK_ENUM_ROW_)};   \
    static constexpr std::size_t size = sizeof(values) / sizeof(values[0]); \
  };
SAFETRACK_ENUM_INFO_(Method, SAFETRACK_METHOD_VALUES, "Which controller of the paper's comparison.")
SAFETRACK_ENUM_INFO_(SurgeLaw, SAFETRACK_SURGE_LAW_VALUES, "Form of u* in eq. (8).")
SAFETRACK_ENUM_INFO_(TauCombination, SAFETRACK_TAU_COMBINATION_VALUES,
                     "How the eq. (7) inputs of several obstacles are combined into tau.")
SAFETRACK_ENUM_INFO_(Integrator, SAFETRACK_INTEGRATOR_VALUES,
                     "Plant integration of eq. (1) over one zero-order hold in simulate().")
#undef SAFETRACK_ENUM_ROW_
#undef SAFETRACK_ENUM_INFO_

//! The name of a value ("unknown" for a value outside the enumeration).
template <class E>
const char* enum_name(E e) noexcept {
  for (const auto& v : EnumInfo<E>::values)
    if (v.value == e) return v.name;
  return "unknown";
}

//! Whether e is one of the declared values of E.
template <class E>
bool enum_valid(E e) noexcept {
  for (const auto& v : EnumInfo<E>::values)
    if (v.value == e) return true;
  return false;
}

//! Set `out` to the value named `name`; false (out unchanged) for an unknown name.
template <class E>
bool enum_parse(const char* name, E& out) noexcept {
  for (const auto& v : EnumInfo<E>::values)
    if (std::strcmp(v.name, name) == 0) {
      out = v.value;
      return true;
    }
  return false;
}

//! "a, b, c": the names of E's values (allocates: for error messages).
template <class E>
std::string enum_allowed() {
  std::string s;
  for (const auto& v : EnumInfo<E>::values) s += (s.empty() ? "" : ", ") + std::string(v.name);
  return s;
}

}  // namespace safetrack
