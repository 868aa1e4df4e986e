#pragma once
//! \file controller.hpp
//! The safety-critical performance-guaranteed tracking controller: eqs. (2)-(11) in one step.
//!
//! Real-time contract of step(): no allocation (buffers sized at construction by
//! ControllerParams::max_obstacles), no exception, never a NaN or inf command. The command carries
//! status bits (status.hpp); diagnostics() exposes every intermediate signal of the last step.
//!
//! Timing: step(t, ...) computes the command from the state at t (eta(t)) and then advances eta
//! exactly over the hold interval dt to t + dt (docs/derivations.md#sampled-time). The next call is
//! expected at t + dt; eta is the value for that time whatever t the next call passes.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "safetrack/auxiliary_system.hpp"
#include "safetrack/cbf.hpp"
#include "safetrack/filter.hpp"
#include "safetrack/flexible_bounds.hpp"
#include "safetrack/guidance.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/params.hpp"
#include "safetrack/performance_function.hpp"
#include "safetrack/status.hpp"
#include "safetrack/tracking_errors.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

//! Body command sent to the robot.
struct Command {
  double u = 0.0;            //!< surge speed [m/s]
  double w = 0.0;            //!< angular speed [rad/s]
  std::uint32_t status = 0;  //!< status bits (status.hpp)
};

//! Every signal of one error i (e1 in m, e2 in rad).
struct ErrorSignals {
  double e = 0.0;        //!< e_i
  double e_dot = 0.0;    //!< e_i' with the applied (u, w)
  double sign = 1.0;     //!< s_i = sign(e_i(t0))
  InflexibleBounds inflexible;  //!< e_ir, e_il (eq. 3) and derivatives
  double eta_r = 0.0, eta_l = 0.0;      //!< eq. (7) at t
  double eta_r_dot = 0.0, eta_l_dot = 0.0;  //!< eq. (7) right-hand side at t (inf when saturated)
  double ebar_r = 0.0, ebar_l = 0.0;    //!< flexible bounds (4): band (-ebar_l, ebar_r)
  double tau_r = 0.0, tau_l = 0.0;      //!< inputs of eq. (7)
  double gain_r = 0.0, gain_l = 0.0;    //!< c_r = -Lam/Lam_r, c_l = Lam/Lam_l
  Transformed transform;                //!< zeta, q, Lambdas (6)
};

//! Everything computed by the last step. The per-obstacle vectors have n_obstacles elements
//! (resized within the capacity reserved at construction: no allocation).
struct Diagnostics {
  double t = 0.0;
  Pose pose;             //!< the pose the step was computed from
  ErrorSignals err[2];   //!< [0] distance error e1, [1] heading error e2
  double phi_d = 0.0;    //!< desired heading (held while e1 < e1_min) [rad]
  double phi_d_dot = 0.0;  //!< [rad/s], with the applied u
  double tau = 0.0;      //!< combined obstacle input before tau_scale
  double a_surge = 0.0;  //!< A of u* = A / cos(e2) [m/s]
  double u_star = 0.0;   //!< eq. (8) [m/s]
  double w_star = 0.0;   //!< eq. (8) [rad/s]
  double w_opt = 0.0;    //!< filtered (11) [rad/s]
  double u = 0.0;        //!< applied surge speed (after u_max) [m/s]
  double w = 0.0;        //!< applied angular speed [rad/s]
  FilterResult filter;
  std::uint32_t status = 0;
  std::size_t n_obstacles = 0;
  std::vector<double> h, a, b, distance, tau_o, violation;  //!< per obstacle
  std::vector<std::uint8_t> active, infeasible;              //!< per obstacle

  explicit Diagnostics(std::size_t capacity = 0) {
    for (auto* v : {&h, &a, &b, &distance, &tau_o, &violation}) v->reserve(capacity);
    active.reserve(capacity);
    infeasible.reserve(capacity);
  }

  //! Set the number of obstacles of this step; n <= capacity, so this never allocates.
  void resize(std::size_t n) noexcept {
    for (auto* v : {&h, &a, &b, &distance, &tau_o, &violation}) v->resize(n);
    active.resize(n);
    infeasible.resize(n);
    n_obstacles = n;
  }
};

//! What reset() found at t0.
struct ResetReport {
  bool in_safe_sets = true;  //!< h_o(t0) >= 0 for every obstacle (Theorem 1's condition)
  double min_h = kInf;       //!< min_o h_o(t0) [m^2]
  int first_unsafe = -1;     //!< index of the first obstacle with h_o(t0) < 0, or -1
  double e1 = 0.0, e2 = 0.0; //!< initial errors
};

class Controller {
 public:
  //! Validates the parameters (std::invalid_argument naming parameter, value, allowed range).
  explicit Controller(const ControllerParams& params)
      : params_((validate(params), params)),
        filter_(params.max_obstacles),
        diag_(params.max_obstacles) {}

  const ControllerParams& params() const { return params_; }
  const Diagnostics& diagnostics() const { return diag_; }
  bool is_reset() const { return reset_; }
  double t0() const { return t0_; }
  //! eta in the order (1r, 1l, 2r, 2l).
  std::array<double, 4> eta() const { return eta_; }
  //! Overwrite eta (for continuous-time integration of eq. 7 by an external solver). Each >= 0.
  void set_eta(const std::array<double, 4>& eta) {
    for (std::size_t i = 0; i < 4; ++i)
      detail::require(std::isfinite(eta[i]) && eta[i] >= 0.0, "eta[" + std::to_string(i) + "]",
                      eta[i], "[0, inf)");
    eta_ = eta;
  }

  //! Start tracking at t0: fixes s_i = sign(e_i(t0)), sets eta = 0, and checks the initial errors
  //! against their funnels. Throws std::invalid_argument for non-finite input, e1(t0) < e1_min,
  //! an initial error outside its band, or an invalid obstacle. Reports whether p(t0) is in
  //! every safe set C_o (it is not rejected: the caller decides).
  ResetReport reset(double t0, const Pose& pose, const ReferenceSample& ref,
                    Span<Obstacle> obstacles = {}) {
    if (!std::isfinite(t0)) throw std::invalid_argument("t0 = " + detail::fmt(t0) + " must be finite");
    if (!all_finite(pose)) throw std::invalid_argument("initial pose must be finite");
    if (!all_finite(ref)) throw std::invalid_argument("initial reference sample must be finite");
    const TrackingErrors te = tracking_errors(pose, ref.position);
    if (!(te.e1 >= params_.e1_min))
      throw std::invalid_argument("initial e1 = " + detail::fmt(te.e1) +
                                  " m is below e1_min = " + detail::fmt(params_.e1_min) +
                                  " m: phi_d is undefined");
    const double e[2] = {te.e1, te.e2};
    const PerformanceParams* pp[2] = {&params_.perf_1, &params_.perf_2};
    for (int i = 0; i < 2; ++i) {
      const double s = initial_sign(e[i]);
      const InflexibleBounds b = inflexible_bounds(*pp[i], s, 0.0);
      if (!(e[i] > -b.e_l && e[i] < b.e_r)) {
        // Say what to change: the rho_0 interval that admits this start.
        const std::string field = "perf_" + std::to_string(i + 1);
        double lo = 0.0, hi = 0.0;
        const std::string hint =
            admissible_rho_0(*pp[i], e[i], lo, hi)
                ? "; " + field + ".rho_0 = " + detail::fmt(pp[i]->rho_0) +
                      " does not admit it, rho_0 in (" + detail::fmt(lo) + ", " +
                      detail::fmt(hi) + ") does (Python: safetrack.fit_initial_funnels)"
                : "; no " + field + ".rho_0 admits it: raise the far side's delta above 0";
        throw std::invalid_argument("initial e" + std::to_string(i + 1) + " = " + detail::fmt(e[i]) +
                                    " is outside its funnel (" + detail::fmt(-b.e_l) + ", " +
                                    detail::fmt(b.e_r) + ") at t0" + hint);
      }
      sign_[i] = s;
    }
    ResetReport rep;
    rep.e1 = te.e1;
    rep.e2 = te.e2;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const std::string why = obstacle_error(obstacles[k]);
      if (!why.empty()) throw std::invalid_argument(why + " (obstacle " + std::to_string(k) + ")");
      const CbfRow r = cbf_row(pose, 0.0, obstacles[k], params_.alpha);
      if (r.h < rep.min_h) rep.min_h = r.h;
      if (r.h < 0.0 && rep.first_unsafe < 0) rep.first_unsafe = static_cast<int>(k);
    }
    rep.in_safe_sets = rep.first_unsafe < 0;
    t0_ = t0;
    eta_ = {0.0, 0.0, 0.0, 0.0};
    u_prev_ = 0.0;
    phi_d_last_ = te.phi_d;
    reset_ = true;
    return rep;
  }

  //! One control step at time t [s] with hold interval dt [s] > 0. See the file comment.
  Command step(double t, const Pose& pose, const ReferenceSample& ref, Span<Obstacle> obstacles,
               double dt) noexcept {
    if (!(dt > 0.0) || !std::isfinite(dt)) {
      diag_.t = t;
      diag_.pose = pose;
      diag_.resize(0);
      return fail(status::invalid_input);
    }
    const Command c = evaluate(t, pose, ref, obstacles);
    if ((c.status & status::zero_command) == 0) advance(dt);
    return c;
  }

  //! Compute the command and all diagnostics at (t, pose) from the current eta without changing
  //! the controller state (eta' is in diagnostics().err[i].eta_*_dot). step() = evaluate + advance.
  //! The equations in order: errors (2), obstacle input tau (7), funnels (3)-(4), transformation
  //! (6) and eta' (7), guidance u* and w* (8), CBF rows (9)-(10), filter (11).
  Command evaluate(double t, const Pose& pose, const ReferenceSample& ref,
                   Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    d.t = t;
    d.pose = pose;
    d.resize(0);
    d.status = status::ok;
    if (!reset_) return fail(status::not_reset);
    if (obstacles.size > params_.max_obstacles) return fail(status::too_many_obstacles);
    if (!inputs_valid(t, pose, ref, obstacles)) return fail(status::invalid_input);
    std::uint32_t st = status::ok;
    d.resize(obstacles.size);

    const TrackingErrors te = guarded_errors(pose, ref, st);  // (2)
    obstacle_input(pose, obstacles);                          // tau of (7)
    funnels(te, t - t0_, st);                                 // (3), (4), (6), eta' of (7)
    surge_law(te, ref, st);                                   // u* of (8), |u| <= u_max
    heading_law(te, ref, st);                                 // w* of (8)
    cbf_rows(pose, obstacles);                                // (9)-(10)
    if (!std::isfinite(d.w_star) || !std::isfinite(d.u)) return fail(st | status::numerical_failure);
    filter(obstacles.size, st);                               // (11)
    // Error rates with the applied command (for diagnostics and tests).
    d.err[0].e_dot = e1_dot(te.phi_d, te.e2, ref.velocity, d.u);
    d.err[1].e_dot = d.phi_d_dot - d.w;

    if (!std::isfinite(d.u) || !std::isfinite(d.w)) return fail(st | status::numerical_failure);
    d.status = st;
    return Command{d.u, d.w, st};
  }

  //! Advance eta over dt [s] with the exact frozen-coefficient solution (never negative, stable
  //! for any dt), using the gains and inputs of the last evaluate(). Also records u for the
  //! previous-u surge law. No effect for the inflexible method or after a zero command.
  void advance(double dt) noexcept {
    u_prev_ = diag_.u;
    phi_d_last_ = diag_.phi_d;  // held value while e1 < e1_min
    if (params_.method == Method::inflexible || !(dt > 0.0) || !std::isfinite(dt)) return;
    const double kappa[2] = {params_.kappa_1, params_.kappa_2};
    for (int i = 0; i < 2; ++i) {
      const ErrorSignals& s = diag_.err[i];
      eta_[2 * i] = eta_step_exact(eta_[2 * i], s.gain_r, kappa[i], s.tau_r, dt);
      eta_[2 * i + 1] = eta_step_exact(eta_[2 * i + 1], s.gain_l, kappa[i], s.tau_l, dt);
    }
  }

 private:
  Command fail(std::uint32_t st) noexcept {
    diag_.status = st;
    diag_.u = diag_.w = diag_.u_star = diag_.w_star = diag_.w_opt = 0.0;
    return Command{0.0, 0.0, st};
  }

  //! Finite time at or after t0, finite pose and reference, every obstacle valid.
  bool inputs_valid(double t, const Pose& pose, const ReferenceSample& ref,
                    Span<Obstacle> obstacles) const noexcept {
    if (!(std::isfinite(t) && t >= t0_ && all_finite(pose) && all_finite(ref))) return false;
    for (const Obstacle& o : obstacles)
      if (!obstacle_valid(o)) return false;
    return true;
  }

  //! Eq. (2); while e1 < e1_min, phi_d is held at its last value (status e1_floor).
  TrackingErrors guarded_errors(const Pose& pose, const ReferenceSample& ref,
                                std::uint32_t& st) noexcept {
    TrackingErrors te = tracking_errors(pose, ref.position);
    if (te.e1 < params_.e1_min) {
      st |= status::e1_floor;
      te.phi_d = phi_d_last_;
      te.e2 = wrap_angle(te.phi_d - pose.phi);
    }
    diag_.phi_d = te.phi_d;
    return te;
  }

  //! The obstacle-proximity input tau of eq. (7), per obstacle and combined (sum or max); zero
  //! for the inflexible method.
  void obstacle_input(const Pose& pose, Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    double tau = 0.0;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const Obstacle& o = obstacles[k];
      const double dx = o.position.x() - pose.x, dy = o.position.y() - pose.y;
      const double dist = std::sqrt(dx * dx + dy * dy);
      d.distance[k] = dist;
      const double tk = proximity_tau(dist, o.radius, P.iota, P.tau_max);
      d.tau_o[k] = tk;
      tau = (P.tau_combination == TauCombination::sum) ? tau + tk : std::max(tau, tk);
    }
    d.tau = P.method != Method::inflexible ? tau : 0.0;
  }

  //! For both errors: inflexible bounds (3), flexible bounds (4), transformation (6), and the
  //! gains and rates of the auxiliary system (7).
  void funnels(const TrackingErrors& te, double elapsed, std::uint32_t& st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const bool flexible = P.method != Method::inflexible;
    const double e[2] = {te.e1, te.e2};
    const PerformanceParams* pp[2] = {&P.perf_1, &P.perf_2};
    const double kappa[2] = {P.kappa_1, P.kappa_2};
    for (int i = 0; i < 2; ++i) {
      ErrorSignals& s = d.err[i];
      s.e = e[i];
      s.sign = sign_[i];
      s.inflexible = inflexible_bounds(*pp[i], sign_[i], elapsed);
      s.eta_r = flexible ? eta_[2 * i] : 0.0;
      s.eta_l = flexible ? eta_[2 * i + 1] : 0.0;
      s.tau_r = d.tau * P.tau_scale[2 * i];
      s.tau_l = d.tau * P.tau_scale[2 * i + 1];
      const FlexibleBounds fb = flexible_bounds(s.inflexible, s.eta_r, s.eta_l);
      s.ebar_r = fb.ebar_r;
      s.ebar_l = fb.ebar_l;
      s.transform = transform_error(s.e, s.ebar_r, s.ebar_l, P.q_max);
      if (s.transform.saturated) st |= status::bound_violation;
      if (flexible) {
        const AuxiliaryGains g = auxiliary_gains(s.e, s.ebar_r, s.ebar_l);
        s.gain_r = g.c_r;
        s.gain_l = g.c_l;
        s.eta_r_dot = eta_rate(g.c_r, kappa[i], s.eta_r, s.tau_r);
        s.eta_l_dot = eta_rate(g.c_l, kappa[i], s.eta_l, s.tau_l);
      } else {
        s.gain_r = s.gain_l = 0.0;
        s.eta_r_dot = s.eta_l_dot = 0.0;
      }
    }
  }

  //! The surge law of eq. (8): A, u* (exact or previous-u form), then |u| <= u_max.
  void surge_law(const TrackingErrors& te, const ReferenceSample& ref, std::uint32_t& st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const ErrorSignals& s1 = d.err[0];
    d.a_surge = guidance_feedback(P.l_1, P.kappa_1, s1.transform, s1.inflexible, s1.eta_r,
                                  s1.eta_l, s1.tau_r, s1.tau_l) +
                reference_radial_speed(te.phi_d, ref.velocity);
    const SurgeSpeed u = surge_speed(P.surge_law, d.a_surge, te.e2, P.cos_e2_min, u_prev_);
    if (u.singular) st |= status::e2_singular;
    d.u_star = u.u_star;
    d.u = d.u_star;
    if (std::abs(d.u) > P.u_max) {
      st |= status::u_saturated;
      d.u = std::copysign(P.u_max, d.u_star);
    }
  }

  //! The heading law of eq. (8), with phi_d' evaluated at the applied u (0 while e1 < e1_min,
  //! phi_d being held).
  void heading_law(const TrackingErrors& te, const ReferenceSample& ref, std::uint32_t st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const ErrorSignals& s2 = d.err[1];
    d.phi_d_dot = (st & status::e1_floor) ? 0.0 : phi_d_dot(te.e1, te.phi_d, te.e2, ref.velocity, d.u);
    d.w_star = guidance_feedback(P.l_2, P.kappa_2, s2.transform, s2.inflexible, s2.eta_r,
                                 s2.eta_l, s2.tau_r, s2.tau_l) +
               d.phi_d_dot;
  }

  //! The CBF (9) of every obstacle and its row A_o w <= b_o of (11) (10), with the applied u.
  void cbf_rows(const Pose& pose, Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    const double cphi = std::cos(pose.phi), sphi = std::sin(pose.phi);
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const CbfRow r =
          detail::cbf_row_impl(pose.x, pose.y, cphi, sphi, d.u, obstacles[k], params_.alpha, false);
      d.h[k] = r.h;
      d.a[k] = r.a;
      d.b[k] = r.b;
    }
  }

  //! QP (11) in closed form (or w = w* for the no-filter method), the applied w, and which rows
  //! bind or are violated.
  void filter(std::size_t n, std::uint32_t& st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    if (P.method == Method::no_filter) {
      d.filter = unfiltered(d.w_star, d.a.data(), d.b.data(), n, P.w_max, d.violation.data());
    } else {
      d.filter = filter_.solve(d.w_star, d.a.data(), d.b.data(), n, P.w_max, d.violation.data());
      if (!d.filter.feasible) st |= status::filter_infeasible;
      if (d.filter.w_unboxed != d.w_star) st |= status::filter_active;
    }
    if (d.filter.w != d.filter.w_unboxed) st |= status::w_saturated;
    d.w_opt = d.filter.w;
    d.w = d.filter.w;
    for (std::size_t k = 0; k < n; ++k) {
      const double tol = row_tolerance(d.b[k]);
      d.infeasible[k] = d.violation[k] > tol;
      d.active[k] = d.a[k] != 0.0 && d.a[k] * d.w >= d.b[k] - tol;
    }
  }

  ControllerParams params_;
  AngularSpeedFilter filter_;
  Diagnostics diag_;
  bool reset_ = false;
  double t0_ = 0.0;
  double sign_[2] = {1.0, 1.0};
  std::array<double, 4> eta_{0.0, 0.0, 0.0, 0.0};
  double u_prev_ = 0.0;
  double phi_d_last_ = 0.0;
};

}  // namespace safetrack
