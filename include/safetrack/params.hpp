#pragma once
//! \file params.hpp
//! Controller parameters (plain struct, documented fields) and their validation.
//! Defaults are the paper's section A values, with the four values the paper omits fixed as in
//! the reproduction issue (iota = 4, mu_2 = 0.2; R_o, rho_o belong to the obstacles).

#include <array>
#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>

#include "safetrack/auxiliary_system.hpp"
#include "safetrack/guidance.hpp"
#include "safetrack/performance_function.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! Which controller of the paper's comparison.
enum class Method {
  proposed,    //!< flexible bounds (eta from eq. 7) + CBF filter (11): the paper's method
  inflexible,  //!< eta = 0 (standard PPC, the paper's comparison [9]) + CBF filter
  no_filter,   //!< flexible bounds, w = w* (no CBF): the paper's Fig. 4(b)
};

//! Index of each of the four flexible bounds in tau_scale and eta arrays.
enum BoundIndex : std::size_t { b1r = 0, b1l = 1, b2r = 2, b2l = 3 };

struct ControllerParams {
  //! Performance function of e1 (eq. 3) [m]: rho_10 = 13, rho_1inf = 0.5, mu_1 = 0.2, delta 0.6.
  PerformanceParams perf_1{13.0, 0.5, 0.2, 0.6, 0.6};
  //! Performance function of e2 (eq. 3) [rad]: rho_20 = 1, rho_2inf = 0.1, mu_2 = 0.2, delta 0.6.
  PerformanceParams perf_2{1.0, 0.1, 0.2, 0.6, 0.6};
  double kappa_1 = 0.5;  //!< kappa_1 of eq. (7) [1/s], > 0
  double kappa_2 = 1.0;  //!< kappa_2 of eq. (7) [1/s], > 0
  double l_1 = 0.2;      //!< L_1 of eq. (8) [1/s], > 0
  double l_2 = 2.0;      //!< L_2 of eq. (8) [1/s], > 0
  double iota = 4.0;     //!< iota of eq. (7): tau > 0 while d_o < iota R_o; > 1
  TauCombination tau_combination = TauCombination::sum;  //!< several obstacles: sum or max
  //! Factor on tau for each bound, order (1r, 1l, 2r, 2l); the paper: all 1. >= 0.
  std::array<double, 4> tau_scale{1.0, 1.0, 1.0, 1.0};
  double tau_max = 1e6;  //!< cap on each obstacle's tau (finite inside R_o) [-], > 0
  double alpha = 0.5;    //!< class-K gain, alpha(h) = alpha h in (10) [1/s], > 0
  SurgeLaw surge_law = SurgeLaw::exact;  //!< form of u* in eq. (8)
  Method method = Method::proposed;
  double u_max = kInf;  //!< |u| <= u_max [m/s], > 0 (inf: no limit)
  double w_max = kInf;  //!< |w| <= w_max [rad/s], > 0 (inf: no limit); a hard box in (11)
  double e1_min = 1e-6;      //!< e1 floor for phi_d, phi_d' [m], > 0
  double cos_e2_min = 1e-3;  //!< floor on cos(e2) in u* = A / cos(e2), in (0, 1)
  double q_max = 1.0 - 1e-9; //!< saturation of |N/S| in (6), in (0, 1)
  std::size_t max_obstacles = 128;  //!< capacity preallocated for step(), in [1, 1e6]
};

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
inline void validate_perf(const PerformanceParams& p, const std::string& n, bool is_distance) {
  require(std::isfinite(p.rho_inf) && p.rho_inf >= 0.0, n + ".rho_inf", p.rho_inf, "[0, inf)");
  require(std::isfinite(p.rho_0) && p.rho_0 > p.rho_inf, n + ".rho_0", p.rho_0,
          ("(rho_inf = " + fmt(p.rho_inf) + ", inf)").c_str());
  require(finite_pos(p.mu), n + ".mu", p.mu, "(0, inf)");
  require(p.delta_r >= 0.0 && p.delta_r <= 1.0, n + ".delta_r", p.delta_r, "[0, 1]");
  require(p.delta_l >= 0.0 && p.delta_l <= 1.0, n + ".delta_l", p.delta_l, "[0, 1]");
  // The band must stay non-empty: e_r + e_l = (delta_r + delta_l) rho > 0.
  require(p.delta_r + p.delta_l > 0.0, n + ".delta_r + delta_l", p.delta_r + p.delta_l,
          "(0, 2]");
  // For e2 the band must keep |e2| < pi/2 reachable: nothing more to check; for e1 nothing more.
  (void)is_distance;
}
}  // namespace detail

//! Throws std::invalid_argument naming the parameter, its value and the allowed range.
inline void validate(const ControllerParams& p) {
  using detail::require;
  detail::validate_perf(p.perf_1, "perf_1", true);
  detail::validate_perf(p.perf_2, "perf_2", false);
  require(detail::finite_pos(p.kappa_1), "kappa_1", p.kappa_1, "(0, inf)");
  require(detail::finite_pos(p.kappa_2), "kappa_2", p.kappa_2, "(0, inf)");
  require(detail::finite_pos(p.l_1), "l_1", p.l_1, "(0, inf)");
  require(detail::finite_pos(p.l_2), "l_2", p.l_2, "(0, inf)");
  require(std::isfinite(p.iota) && p.iota > 1.0, "iota", p.iota, "(1, inf)");
  const char* names[4] = {"tau_scale[1r]", "tau_scale[1l]", "tau_scale[2r]", "tau_scale[2l]"};
  for (std::size_t i = 0; i < 4; ++i)
    require(std::isfinite(p.tau_scale[i]) && p.tau_scale[i] >= 0.0, names[i], p.tau_scale[i],
            "[0, inf)");
  require(detail::finite_pos(p.tau_max), "tau_max", p.tau_max, "(0, inf)");
  require(detail::finite_pos(p.alpha), "alpha", p.alpha, "(0, inf)");
  require(p.u_max > 0.0, "u_max", p.u_max, "(0, inf]");
  require(p.w_max > 0.0, "w_max", p.w_max, "(0, inf]");
  require(detail::finite_pos(p.e1_min), "e1_min", p.e1_min, "(0, inf)");
  require(p.cos_e2_min > 0.0 && p.cos_e2_min < 1.0, "cos_e2_min", p.cos_e2_min, "(0, 1)");
  require(p.q_max > 0.0 && p.q_max < 1.0, "q_max", p.q_max, "(0, 1)");
  require(p.max_obstacles >= 1 && p.max_obstacles <= 1000000, "max_obstacles",
          static_cast<double>(p.max_obstacles), "[1, 1000000]");
  if (p.surge_law != SurgeLaw::exact && p.surge_law != SurgeLaw::previous_u)
    throw std::invalid_argument("surge_law = " + std::to_string(static_cast<int>(p.surge_law)) +
                                " is out of range; allowed: exact, previous_u");
  if (p.method != Method::proposed && p.method != Method::inflexible &&
      p.method != Method::no_filter)
    throw std::invalid_argument("method = " + std::to_string(static_cast<int>(p.method)) +
                                " is out of range; allowed: proposed, inflexible, no_filter");
  if (p.tau_combination != TauCombination::sum && p.tau_combination != TauCombination::max)
    throw std::invalid_argument("tau_combination = " +
                                std::to_string(static_cast<int>(p.tau_combination)) +
                                " is out of range; allowed: sum, max");
}

}  // namespace safetrack
