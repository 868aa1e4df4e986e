#pragma once
//! \file params.hpp
//! Controller parameters, declared once as a field table (SAFETRACK_CONTROLLER_PARAMS: type,
//! name, default, allowed range, unit, doc). The table generates the struct, validate(), and is
//! visited by the Python bindings (keyword arguments, fields, repr, pickle, replace,
//! ControllerParams.fields()), the TOML reader/writer of [controller] / [presets.<name>] (the
//! LCM bridge in C++, safetrack.scenarios in Python). Adding a parameter is one row here (plus
//! its use in the equations).
//! Defaults are the paper's section A values, with the values the paper omits fixed as in the
//! reproduction (iota = 4, mu_2 = 0.2; R_o, rho_o belong to the obstacles).

#include <array>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>

#include "safetrack/enums.hpp"
#include "safetrack/performance_function.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! An allowed interval of a parameter; rendered "(0, inf)", "[0, 1]", "(0, inf]". NaN is never
//! inside; +inf only when hi = inf is closed.
struct Interval {
  double lo = -kInf;
  double hi = kInf;
  bool lo_closed = false;
  bool hi_closed = false;

  constexpr bool contains(double v) const {
    return (lo_closed ? v >= lo : v > lo) && (hi_closed ? v <= hi : v < hi);
  }
  //! The value +inf is allowed (TOML spells it "inf").
  constexpr bool allows_inf() const { return hi_closed && hi == kInf; }
  std::string str() const;
};

namespace ranges {
inline constexpr Interval positive{0.0, kInf, false, false};           //!< (0, inf)
inline constexpr Interval positive_or_inf{0.0, kInf, false, true};     //!< (0, inf]: inf = none
inline constexpr Interval non_negative{0.0, kInf, true, false};        //!< [0, inf)
inline constexpr Interval above_one{1.0, kInf, false, false};          //!< (1, inf)
inline constexpr Interval unit_open{0.0, 1.0, false, false};           //!< (0, 1)
inline constexpr Interval unit_closed{0.0, 1.0, true, true};           //!< [0, 1]
inline constexpr Interval capacity{1.0, 1e6, true, true};              //!< [1, 1000000]
inline constexpr Interval weight{1e-6, 1e6, true, true};               //!< [1e-6, 1000000]
inline constexpr Interval any{-kInf, kInf, false, false};  //!< no numeric range (enums, tables)
}  // namespace ranges

//! Four values, one per flexible bound, in the order (1r, 1l, 2r, 2l) (BoundIndex).
using BoundArray = std::array<double, 4>;

//! One row of a field table: a data member of T with its allowed range, unit and doc.
//! For a BoundArray the range applies to each element; enums are checked against their values.
template <class T, class M>
struct Field {
  using owner_type = T;
  using member_type = M;
  const char* name;
  M T::*member;
  Interval range;
  const char* unit;  //!< "m", "rad", "1/s", "-" for dimensionless
  const char* doc;
};

// clang-format off
//! The ControllerParams table. X(type, name, default, range, unit, doc); order = declaration
//! order (= pickle order).
#define SAFETRACK_CONTROLLER_PARAMS(X)                                                          \
  X(PerformanceParams, perf_1, (PerformanceParams{13.0, 0.5, 0.2, 0.6, 0.6}), ranges::any, "m",  \
    "performance function of e1, eq. (3): rho_0 = 13, rho_inf = 0.5, mu = 0.2, delta = 0.6")     \
  X(PerformanceParams, perf_2, (PerformanceParams{1.0, 0.1, 0.2, 0.6, 0.6}), ranges::any, "rad", \
    "performance function of e2, eq. (3): rho_0 = 1, rho_inf = 0.1, mu = 0.2, delta = 0.6")      \
  X(double, kappa_1, 0.5, ranges::positive, "1/s", "kappa_1 of eq. (7)")                        \
  X(double, kappa_2, 1.0, ranges::positive, "1/s", "kappa_2 of eq. (7)")                        \
  X(double, l_1, 0.2, ranges::positive, "1/s", "L_1 of eq. (8)")                                \
  X(double, l_2, 2.0, ranges::positive, "1/s", "L_2 of eq. (8)")                                \
  X(double, iota, 4.0, ranges::above_one, "-", "iota of eq. (7): tau > 0 while d_o < iota R_o")  \
  X(TauCombination, tau_combination, TauCombination::sum, ranges::any, "-",                     \
    "several obstacles: the sum or the max of their eq. (7) inputs")                            \
  X(BoundArray, tau_scale, (BoundArray{1.0, 1.0, 1.0, 1.0}), ranges::non_negative, "-",          \
    "factor on tau for each bound, order (1r, 1l, 2r, 2l); the paper: all 1")                    \
  X(double, tau_max, 1e6, ranges::positive, "-",                                                \
    "cap on each obstacle's tau (finite inside R_o)")                                           \
  X(double, alpha, 0.5, ranges::positive, "1/s", "class-K gain, alpha(h) = alpha h in (10)")     \
  X(SurgeLaw, surge_law, SurgeLaw::exact, ranges::any, "-", "form of u* in eq. (8)")             \
  X(Method, method, Method::proposed, ranges::any, "-",                                         \
    "which controller of the paper's comparison")                                               \
  X(double, u_max, kInf, ranges::positive_or_inf, "m/s", "|u| <= u_max (inf: no limit)")         \
  X(double, w_max, kInf, ranges::positive_or_inf, "rad/s",                                      \
    "|w| <= w_max (inf: no limit); a hard box in (11)")                                         \
  X(double, e1_min, 1e-6, ranges::positive, "m", "e1 floor for phi_d, phi_d'")                  \
  X(double, cos_e2_min, 1e-3, ranges::unit_open, "-", "floor on cos(e2) in u* = A / cos(e2)")    \
  X(double, q_max, 1.0 - 1e-9, ranges::unit_open, "-", "saturation of |N/S| in (6)")            \
  X(std::size_t, max_obstacles, 128, ranges::capacity, "-", "capacity preallocated for step()") \
  X(double, beta_ratio, 0.25, ranges::non_negative, "-",                                        \
    "safe law: heading weight of the asymmetric CBF, beta = max(beta_o, beta_ratio (R_o + "      \
    "rho_o)^2) (docs/safe_law.md#asym-row)")                                                    \
  X(double, surge_weight, 1.0, ranges::weight, "-",                                             \
    "safe law: cost of a surge change against a turn in the joint filter, q_u = surge_weight / " \
    "u_max^2, q_w = 1 / w_max^2 (docs/safe_law.md#design-filter)")                              \
  X(double, position_noise, 0.0, ranges::non_negative, "m",                                     \
    "safe law: declared std of the measured x and y (sizes funnels and the safety margin)")     \
  X(double, heading_noise, 0.0, ranges::non_negative, "rad",                                    \
    "safe law: declared std of the measured heading")                                          \
  X(double, sensing_delay, 0.0, ranges::non_negative, "s",                                      \
    "safe law: declared age of the measured pose (latency)")                                    \
  X(double, standoff_rate_ratio, 1.0, ranges::positive, "-",                                    \
    "safe law: the e1 stand-off e1_n is at least |p_d'(t0)| / (standoff_rate_ratio w_max), the " \
    "reference's bearing rate at e1_n in units of w_max (docs/safe_law.md, 3.5)")             \
  X(double, standoff_heading_jitter, 0.02, ranges::positive, "rad",                             \
    "safe law: beta_2, the heading jitter the stand-off accepts from position noise: e1_n is at " \
    "least position_noise / standoff_heading_jitter (docs/safe_law.md, 3.5)")                 \
  X(double, return_rate, 0.0, ranges::non_negative, "1/s",                                      \
    "safe law: L_1 of the surge law while nothing needs the room (filter inactive, the way to "  \
    "the reference clear of every safe disc, e2 in the middle of its band), capped by the "      \
    "sensing, 0.2 / (sensing_delay + dt); a value <= l_1 (default 0) keeps l_1 always "                     \
    "(docs/safe_law.md, 3.18)")
// clang-format on

//! Controller parameters: a plain struct generated from SAFETRACK_CONTROLLER_PARAMS (see the
//! table for each field's meaning, unit and range). Validated by validate() / Controller.
struct ControllerParams {
#define SAFETRACK_PARAM_MEMBER_(type, name, def, range, unit, doc) type name = def;
  SAFETRACK_CONTROLLER_PARAMS(SAFETRACK_PARAM_MEMBER_)
#undef SAFETRACK_PARAM_MEMBER_
};

//! The table as constexpr Field rows (name, member pointer, range, unit, doc).
#define SAFETRACK_PARAM_FIELD_(type, name, def, range, unit, doc) \
  std::make_tuple(Field<ControllerParams, type>{#name, &ControllerParams::name, range, unit, doc}),
inline constexpr auto kControllerParamFields =
    std::tuple_cat(SAFETRACK_CONTROLLER_PARAMS(SAFETRACK_PARAM_FIELD_) std::tuple<>());
#undef SAFETRACK_PARAM_FIELD_

//! The fields of PerformanceParams (eq. 3), from SAFETRACK_PERFORMANCE_PARAMS
//! (performance_function.hpp). rho_0 must also exceed rho_inf (checked in validate():
//! "(rho_inf = ..., inf)"); the band must stay non-empty (delta_r + delta_l > 0).
#define SAFETRACK_PERF_FIELD_(name, def, range, unit, doc) \
  std::make_tuple(Field<PerformanceParams, double>{#name, &PerformanceParams::name, ranges::range, unit, doc}),
inline constexpr auto kPerformanceParamFields =
    std::tuple_cat(SAFETRACK_PERFORMANCE_PARAMS(SAFETRACK_PERF_FIELD_) std::tuple<>());
#undef SAFETRACK_PERF_FIELD_

//! Call f(field) for every row of a field table, in order.
template <class Table, class F>
constexpr void for_each_field(const Table& table, F&& f) {
  std::apply([&](const auto&... field) { (f(field), ...); }, table);
}

//! Number of rows of a field table.
template <class Table>
constexpr std::size_t field_count(const Table&) {
  return std::tuple_size_v<Table>;
}

namespace detail {
inline std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}
inline void require(bool ok, const std::string& name, double value, const char* range) {
  if (!ok)
    throw std::invalid_argument(name + " = " + fmt(value) + " is out of range; allowed: " + range);
}
inline bool finite_pos(double v) { return std::isfinite(v) && v > 0.0; }
}  // namespace detail

inline std::string Interval::str() const {
  return std::string(lo_closed ? "[" : "(") + detail::fmt(lo) + ", " + detail::fmt(hi) +
         (hi_closed ? "]" : ")");
}

namespace detail {
inline void validate_perf(const PerformanceParams& p, const std::string& n) {
  const auto& [f_rho_0, f_rho_inf, f_mu, f_delta_r, f_delta_l] = kPerformanceParamFields;
  require(f_rho_inf.range.contains(p.rho_inf), n + ".rho_inf", p.rho_inf,
          f_rho_inf.range.str().c_str());
  require(std::isfinite(p.rho_0) && p.rho_0 > p.rho_inf, n + ".rho_0", p.rho_0,
          ("(rho_inf = " + fmt(p.rho_inf) + ", inf)").c_str());
  for (const auto* f : {&f_mu, &f_delta_r, &f_delta_l})
    require(f->range.contains(p.*(f->member)), n + "." + f->name, p.*(f->member),
            f->range.str().c_str());
  // The band must stay non-empty: e_r + e_l = (delta_r + delta_l) rho > 0.
  require(p.delta_r + p.delta_l > 0.0, n + ".delta_r + delta_l", p.delta_r + p.delta_l,
          "(0, 2]");
}

//! validate() of one table row, by member type.
inline void validate_field(const std::string& name, double v, const Interval& r) {
  require(r.contains(v), name, v, r.str().c_str());
}
inline void validate_field(const std::string& name, std::size_t v, const Interval& r) {
  require(r.contains(static_cast<double>(v)), name, static_cast<double>(v), r.str().c_str());
}
inline void validate_field(const std::string& name, const BoundArray& v, const Interval& r) {
  for (std::size_t i = 0; i < v.size(); ++i)
    require(r.contains(v[i]), name + "[" + kBoundNames[i] + "]", v[i], r.str().c_str());
}
inline void validate_field(const std::string& name, const PerformanceParams& v, const Interval&) {
  validate_perf(v, name);
}
template <class E, class = std::enable_if_t<std::is_enum_v<E>>>
void validate_field(const std::string& name, E v, const Interval&) {
  if (!enum_valid(v))
    throw std::invalid_argument(name + " = " + std::to_string(static_cast<int>(v)) +
                                " is out of range; allowed: " + enum_allowed<E>());
}
}  // namespace detail

//! Throws std::invalid_argument naming the first invalid parameter (in table order), its value
//! and the allowed range.
inline void validate(const ControllerParams& p) {
  for_each_field(kControllerParamFields, [&](const auto& f) {
    detail::validate_field(f.name, p.*(f.member), f.range);
  });
}

}  // namespace safetrack
