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
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "safetrack/auxiliary_system.hpp"
#include "safetrack/cbf.hpp"
#include "safetrack/cbf_joint.hpp"
#include "safetrack/filter.hpp"
#include "safetrack/flexible_bounds.hpp"
#include "safetrack/guidance.hpp"
#include "safetrack/joint_filter.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/params.hpp"
#include "safetrack/performance_function.hpp"
#include "safetrack/status.hpp"
#include "safetrack/tracking_errors.hpp"
#include "safetrack/types.hpp"
#include "safetrack/unicycle.hpp"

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
  //! Safe law: the absorber inputs of eq. (7), sigma_r = max(0, Delta), sigma_l = max(0, -Delta)
  //! with Delta = e'(applied) - e'(ideal) (docs/safe_law.md#design-absorber); 0 otherwise.
  double sigma_r = 0.0, sigma_l = 0.0;
  //! Safe law: zeta of the nominal value (e1_n for e1, 0 for e2), q clipped to +-0.95, tracked by
  //! the guidance law instead of 0 (docs/safe_law.md#design-absorber); 0 otherwise.
  double zeta_ref = 0.0;
  //! Safe law, e1: the feedforward zeta_ref' = Lam_r(e_n) ebar_r' + Lam_l(e_n) ebar_l' (eta'
  //! without sigma; 0 while q(e_n) is clipped); 0 for e2 and the other methods.
  double zeta_ref_dot = 0.0;
  Transformed transform;                //!< zeta, q, Lambdas (6)
};

//! Everything computed by the last step. The per-obstacle vectors have n_obstacles elements
//! (resized within the capacity reserved at construction: no allocation). A step that gets as
//! far as the obstacles writes every element of them (so they are resized, and zero-filled,
//! only when the number of obstacles changes); a step refused before that has none.
struct Diagnostics {
  double t = 0.0;
  Pose pose;             //!< the pose the step was computed from
  //! The pose the tracking errors (2) were computed from: `pose`, or for the safe law with a
  //! declared sensing_delay that pose moved on by the commands of the last sensing_delay seconds
  //! (docs/safe_law.md#design-delay). The CBF rows always use `pose`.
  Pose tracking_pose;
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

  //! Set the number of obstacles of this step; n <= capacity, so this never allocates. No work
  //! when n is the current size (the elements keep their values: the step overwrites them).
  void resize(std::size_t n) noexcept {
    if (n != n_obstacles || h.size() != n) resize_to(n);  // the test inlined, the work not
  }

 private:
  void resize_to(std::size_t n) noexcept {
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
        joint_(joint_config(params)),
        diag_(params.max_obstacles),
        ju_(params.max_obstacles),
        jw_(params.max_obstacles),
        jb_(params.max_obstacles),
        ou_(params.max_obstacles),
        ow_(params.max_obstacles),
        ob_(params.max_obstacles),
        order_(params.max_obstacles),
        jstate_(params.max_obstacles),
        ostate_(params.max_obstacles),
        robust_memo_(params.max_obstacles),
        hw_lambda_(params.max_obstacles, 1.0),
        hw_rate_(params.max_obstacles, 0.0) {
    perf_[0] = params_.perf_1;
    perf_[1] = params_.perf_2;
  }

  const ControllerParams& params() const { return params_; }
  const Diagnostics& diagnostics() const { return diag_; }
  bool is_reset() const { return reset_; }
  //! The performance functions in use: the parameters' perf_1, perf_2, or for the safe law the
  //! ones built by the last reset() (docs/safe_law.md#design-reset).
  const PerformanceParams& performance(int i) const { return perf_[i == 0 ? 0 : 1]; }
  double t0() const { return t0_; }
  //! eta in the order (1r, 1l, 2r, 2l).
  std::array<double, 4> eta() const { return eta_; }
  //! The hold interval [s] the next evaluate() assumes: how long its command will act until the
  //! next one (the safe law's sampled-time margin, docs/safe_law.md#robust-cbf, and its start
  //! weights, 3.10). step(dt) sets it to dt; a caller that runs evaluate() + advance() with
  //! measured intervals (safetrack-bridge, the log replay) sets it before each evaluate(). A
  //! value that is not finite and > 0 is ignored. 0 (the default) is the continuous-time model.
  void set_hold_interval(double dt) noexcept {
    if (std::isfinite(dt) && dt > 0.0) dt_hold_ = dt;
  }
  double hold_interval() const { return dt_hold_; }
  //! Safe law: how many times step() / advance() took e2 on its other branch since reset (3.11).
  std::uint64_t e2_rewinds() const { return rewinds_; }
  //! Safe law: the lifted e2 the next evaluate() starts from [rad] (the last step's, rewound).
  double e2_lifted() const { return e2_last_; }
  //! Safe law: the obstacle whose safe circle the deadlock escape circulates along, or -1
  //! (docs/safe_law.md#design-escape), and its direction (+1 counterclockwise about it).
  int escape_obstacle() const { return esc_k_; }
  double escape_direction() const { return esc_dir_; }
  //! Safe law: how many escapes started since reset (3.13).
  std::uint64_t escapes() const { return escapes_; }
  //! Safe law: the gate g in [0, 1] of the fast return (docs/safe_law.md, 3.18); 0 otherwise.
  double return_gate() const { return ret_gate_; }
  //! Safe law: hand-overs of an escape from one disc of a cluster to the next (3.14).
  std::uint64_t escape_handovers() const { return handovers_; }
  //! Safe law: the heading-weight scale lambda_o of obstacle k (1 unless the start was outside
  //! its safe set; docs/safe_law.md#start-outside).
  double heading_weight_scale(std::size_t k) const {
    return k < hw_lambda_.size() ? hw_lambda_[k] : 1.0;
  }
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
    const bool safe = params_.method == Method::safe;
    std::array<double, 4> eta0{0.0, 0.0, 0.0, 0.0};
    if (safe) {
      build_funnels(e, ref, eta0);
    } else {
      perf_[0] = params_.perf_1;
      perf_[1] = params_.perf_2;
    }
    const PerformanceParams* pp[2] = {&perf_[0], &perf_[1]};
    for (int i = 0; i < 2; ++i) {
      const double s = initial_sign(e[i]);
      const InflexibleBounds b = inflexible_bounds(*pp[i], s, 0.0);
      if (!(e[i] > -b.e_l - eta0[2 * i + 1] && e[i] < b.e_r + eta0[2 * i])) {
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
      const Obstacle& o = obstacles[k];
      const double sr = o.safe_radius();
      const double beta = std::max(o.beta, params_.beta_ratio * sr * sr);
      const double h = safe ? cbf_asym_row(pose, o, params_.alpha, beta, sr).h
                            : cbf_row(pose, 0.0, o, params_.alpha).h;
      const CbfRow r{h};
      if (r.h < rep.min_h) rep.min_h = r.h;
      if (r.h < 0.0 && rep.first_unsafe < 0) rep.first_unsafe = static_cast<int>(k);
    }
    rep.in_safe_sets = rep.first_unsafe < 0;
    t0_ = t0;
    eta_ = eta0;
    u_prev_ = 0.0;
    w_prev_ = 0.0;
    phi_d_last_ = te.phi_d;
    e2_last_ = te.e2;
    rewinds_ = 0;
    hist_n_ = 0;
    hist_head_ = 0;
    // Safe law: the heading weights of a start outside a safe set are chosen by the first step
    // (it knows the hold interval the margin needs; docs/safe_law.md#start-outside).
    std::fill(hw_lambda_.begin(), hw_lambda_.end(), 1.0);
    std::fill(hw_rate_.begin(), hw_rate_.end(), 0.0);
    hw_pending_ = safe;
    esc_k_ = -1;
    esc_applied_ = false;
    esc_stall_ = 0.0;
    esc_candidate_ = -1;
    esc_clear_ = false;
    esc_blocked_ = false;
    esc_reverse_ = false;
    esc_cluster_ = false;
    esc_next_k_ = -1;
    esc_block_k_ = -1;
    esc_back_ = false;
    esc_candidate_back_ = false;
    escapes_ = 0;
    ret_gate_ = ret_extra_ = 0.0;
    ret_clear_ = false;
    handovers_ = 0;
    reset_ = true;
    return rep;
  }

  //! One control step at time t [s] with hold interval dt [s] > 0. See the file comment.
  Command step(double t, const Pose& pose, const ReferenceSample& ref, Span<Obstacle> obstacles,
               double dt) noexcept {
    if (!(dt > 0.0) || !std::isfinite(dt)) {
      diag_.t = t;
      diag_.pose = diag_.tracking_pose = pose;
      return refuse(status::invalid_input);
    }
    dt_hold_ = dt;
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
    d.pose = d.tracking_pose = pose;
    d.status = status::ok;
    if (!reset_) return refuse(status::not_reset);
    if (obstacles.size > params_.max_obstacles) return refuse(status::too_many_obstacles);
    if (!inputs_valid(t, pose, ref, obstacles)) return refuse(status::invalid_input);
    // Safe law: the start weights (3.10) need the hold interval, so the first evaluate() that
    // has one (from step() or set_hold_interval()) chooses them; never in continuous time.
    if (hw_pending_ && dt_hold_ > 0.0) start_heading_weights(pose, obstacles);
    std::uint32_t st = status::ok;
    d.resize(obstacles.size);  // every per-obstacle element is written below

    d.tracking_pose = tracking_pose(pose);                    // delay predictor (3.15)
    const TrackingErrors te = guarded_errors(d.tracking_pose, ref, st);  // (2)
    // cos, sin of phi_d and e2, once (the safe law: from those of phi, 3.17)
    const ErrorAngles ang = params_.method == Method::safe
                                ? safe_angles(pose, d.tracking_pose, te, st)
                                : ErrorAngles(te.phi_d, te.e2);
    // Safe law: the CBF rows first, so that tau reuses their distances (3.17, third pass)
    if (params_.method == Method::safe) joint_rows(pose, obstacles);  // asymmetric rows in (u, w)
    obstacle_input(pose, obstacles);                          // tau of (7)
    funnels(te, t - t0_, st);                                 // (3), (4), (6), eta' of (7)
    surge_law(te, ang, ref, st);                              // u* of (8), |u| <= u_max
    heading_law(te, ang, ref, st);                            // w* of (8)
    if (params_.method == Method::safe) {
      if (!std::isfinite(d.w_star) || !std::isfinite(d.u))
        return fail_before_filter(st | status::numerical_failure);
      escape_target(pose, ref, obstacles);                    // (u*, w*) or the escape (3.13)
      joint_filter(obstacles.size, st);                       // (u, w) filtered together
      absorber(te, ang, ref, st);                             // sigma of the auxiliary system
      escape_observe(te, ang, pose, ref, obstacles, st);      // deadlock detection (3.13)
      return_observe(pose, ref, obstacles, st);               // room for the fast return (3.18)
      if (esc_applied_) st |= status::escape;
    } else {
      cbf_rows(pose, obstacles);                              // (9)-(10)
      if (!std::isfinite(d.w_star) || !std::isfinite(d.u))
        return fail_before_filter(st | status::numerical_failure);
      filter(obstacles.size, st);                             // (11)
    }
    // Error rates with the applied command (for diagnostics and tests).
    d.err[0].e_dot = e1_dot(ang, ref.velocity, d.u);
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
    w_prev_ = diag_.w;
    phi_d_last_ = diag_.phi_d;  // held value while e1 < e1_min
    e2_last_ = diag_.err[1].e;  // the lifted e2 of the safe law
    const bool timed = dt > 0.0 && std::isfinite(dt);
    if (params_.method == Method::safe && timed && params_.sensing_delay > 0.0) {
      // the command just computed acts over [t, t + dt]: the delay predictor's history (3.15)
      hist_head_ = (hist_head_ + 1) % kHistory;
      hist_[hist_head_] = HeldCommand{diag_.u, diag_.w, dt};
      if (hist_n_ < kHistory) ++hist_n_;
    }
    if (params_.method == Method::safe && timed) {
      for (std::size_t k = 0; k < diag_.n_obstacles; ++k) {  // lambda' of the last evaluate()
        double& lam = hw_lambda_[k];
        if (!(lam < 1.0)) continue;
        lam = std::min(1.0, lam + dt * hw_rate_[k]);
        if (1.0 - lam < 1e-9) lam = 1.0;
      }
      escape_advance(dt);
      return_advance(dt);
    }
    if (params_.method == Method::safe && timed) {
      advance_eta(dt, eta_step_series);  // one exponential per side, a series for short steps (3.17)
    } else if (params_.method != Method::inflexible && timed) {
      advance_eta(dt, eta_step_exact);
    }
    // (also without a time step: e2_last_ above is the lifted value the next evaluate starts from)
    if (params_.method == Method::safe && std::abs(e2_last_) > kRewind) rewind_e2();
  }

 private:
  //! eta over dt [s] by the exact frozen-gain step `update` of eq. (7), with the gains and
  //! inputs of the last evaluate().
  template <class Update>
  void advance_eta(double dt, Update update) noexcept {
    const double kappa[2] = {params_.kappa_1, params_.kappa_2};
    for (int i = 0; i < 2; ++i) {
      const ErrorSignals& s = diag_.err[i];
      // sigma = 0 except for the safe law (tau + 0.0 == tau: the other methods are unchanged).
      eta_[2 * i] = update(eta_[2 * i], s.gain_r, kappa[i], s.tau_r + s.sigma_r, dt);
      eta_[2 * i + 1] = update(eta_[2 * i + 1], s.gain_l, kappa[i], s.tau_l + s.sigma_l, dt);
    }
  }

  Command fail(std::uint32_t st) noexcept {
    diag_.status = st;
    diag_.u = diag_.w = diag_.u_star = diag_.w_star = diag_.w_opt = 0.0;
    return Command{0.0, 0.0, st};
  }
  //! A step refused before the obstacles: no per-obstacle diagnostics.
  Command refuse(std::uint32_t st) noexcept {
    diag_.resize(0);
    return fail(st);
  }
  //! A failure after the CBF rows, before the filter: the filter's per-obstacle outputs are 0.
  Command fail_before_filter(std::uint32_t st) noexcept {
    Diagnostics& d = diag_;
    std::fill(d.violation.begin(), d.violation.end(), 0.0);
    std::fill(d.active.begin(), d.active.end(), std::uint8_t{0});
    std::fill(d.infeasible.begin(), d.infeasible.end(), std::uint8_t{0});
    return fail(st);
  }

  //! Finite time at or after t0, finite pose and reference, every obstacle valid.
  bool inputs_valid(double t, const Pose& pose, const ReferenceSample& ref,
                    Span<Obstacle> obstacles) const noexcept {
    if (!(std::isfinite(t) && t >= t0_ && all_finite(pose) && all_finite(ref))) return false;
    for (const Obstacle& o : obstacles)
      if (!obstacle_valid(o)) return false;
    return true;
  }

  //! Safe law with a declared sensing_delay t_d (docs/safe_law.md#design-delay): the measured
  //! pose is t_d old, so move it on by the commands held over the last t_d seconds (the exact
  //! arcs of eq. 1, oldest first; the oldest one only for the part of its hold inside t_d). With
  //! fewer than t_d seconds of history (after reset, or more than kHistory commands in t_d) only
  //! the history there is. The measured pose itself for every other method and t_d = 0.
  Pose tracking_pose(const Pose& pose) const noexcept {
    if (params_.method != Method::safe || !(params_.sensing_delay > 0.0) || hist_n_ == 0)
      return pose;
    double left = params_.sensing_delay;
    std::size_t n = 0;  // newest n commands cover t_d (the oldest of them partly)
    while (n < hist_n_ && left > 1e-12 * params_.sensing_delay) {
      left -= hist_[(hist_head_ + kHistory - n) % kHistory].dt;
      ++n;
    }
    Pose p = pose;
    for (std::size_t j = n; j-- > 0;) {
      const HeldCommand& c = hist_[(hist_head_ + kHistory - j) % kHistory];
      // the oldest command acted only for the part of its hold within t_d (left <= 0 is the
      // part of it before t - t_d)
      const double h = (j + 1 == n && left < 0.0) ? c.dt + left : c.dt;
      if (h > 0.0) p = integrate_exact(p, c.u, c.w, h);
    }
    return p;
  }

  //! Eq. (2); while e1 < e1_min, phi_d is held at its last value (status e1_floor).
  TrackingErrors guarded_errors(const Pose& pose, const ReferenceSample& ref,
                                std::uint32_t& st) noexcept {
    TrackingErrors te = params_.method == Method::safe ? tracking_errors_sqrt(pose, ref.position)
                                                       : tracking_errors(pose, ref.position);
    if (te.e1 < params_.e1_min) {
      st |= status::e1_floor;
      te.phi_d = phi_d_last_;
      te.e2 = wrap_angle(te.phi_d - pose.phi);
    }
    // Safe law: e2 lifted from its value at reset (a band wider than pi never sees a 2 pi jump).
    if (params_.method == Method::safe) te.e2 = e2_last_ + wrap_angle(te.e2 - e2_last_);
    diag_.phi_d = te.phi_d;
    return te;
  }

  //! The obstacle-proximity input tau of eq. (7), per obstacle and combined (sum or max); zero
  //! for the inflexible method. The safe law reads the distances joint_rows() stored this step.
  void obstacle_input(const Pose& pose, Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    double tau = 0.0;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const Obstacle& o = obstacles[k];
      double dist;
      if (P.method == Method::safe) {  // |p - p_o| of joint_rows, the same expression
        dist = d.distance[k];
      } else {
        const double dx = o.position.x() - pose.x, dy = o.position.y() - pose.y;
        dist = std::sqrt(dx * dx + dy * dy);
        d.distance[k] = dist;
      }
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
    const PerformanceParams* pp[2] = {&perf_[0], &perf_[1]};
    const double kappa[2] = {P.kappa_1, P.kappa_2};
    for (int i = 0; i < 2; ++i) {
      ErrorSignals& s = d.err[i];
      s.sigma_r = s.sigma_l = 0.0;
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
      s.transform = P.method == Method::safe  // tan by its series (3.17, second pass)
                        ? transform_error_series(s.e, s.ebar_r, s.ebar_l, P.q_max)
                        : transform_error(s.e, s.ebar_r, s.ebar_l, P.q_max);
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
      s.zeta_ref = s.zeta_ref_dot = 0.0;
      if (P.method == Method::safe) {  // zeta of the nominal value, q clipped to +-kRefQ[i]
        const double S = s.ebar_r + s.ebar_l;
        const double nominal = i == 0 ? e1_target() : 0.0;
        const double q = S > 0.0 ? (2.0 * nominal - s.ebar_r + s.ebar_l) / S : 0.0;
        const bool clipped = !(std::abs(q) < kRefQ[i]);
        s.zeta_ref = tan_half_pi(std::clamp(q, -kRefQ[i], kRefQ[i]));
        if (i == 0 && !clipped) {
          // d zeta(e_n; ebar_r, ebar_l) / dt, the partials of eq. (6) at e = e_n (section 5),
          // with eta' of (7) without sigma (the safe law is flexible: the rates just computed):
          // feeding sigma forward closes a loop (sigma widens the band, which moves zeta_ref,
          // which raises A and so sigma) that diverges.
          const double f = (1.0 + s.zeta_ref * s.zeta_ref) * kPi / (S * S);
          const double zd = -f * (nominal + s.ebar_l) * (s.inflexible.e_r_dot + s.eta_r_dot) +
                            f * (s.ebar_r - nominal) * (s.inflexible.e_l_dot + s.eta_l_dot);
          s.zeta_ref_dot = std::isfinite(zd) ? zd : 0.0;
        }
      }
    }
  }

  //! The surge law of eq. (8): A, u* (exact or previous-u form), then |u| <= u_max.
  void surge_law(const TrackingErrors& te, const ErrorAngles& ang, const ReferenceSample& ref,
                 std::uint32_t& st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const ErrorSignals& s1 = d.err[0];
    const double v_r = reference_radial_speed(ang.cos_phi_d, ang.sin_phi_d, ref.velocity);
    d.a_surge = guidance_feedback(P.l_1, P.kappa_1, s1.transform, s1.inflexible, s1.eta_r,
                                  s1.eta_l, s1.tau_r, s1.tau_l) +
                v_r;
    // Safe law: track zeta_ref instead of 0, L1 zeta -> L1 (zeta - zeta_ref) in A (not in the
    // recovery form; zeta_ref = 0 for the other methods).
    if (!s1.transform.saturated) {
      d.a_surge -= (P.l_1 * s1.zeta_ref + s1.zeta_ref_dot) / s1.transform.lam;
      // Safe law, 3.18: the fast return, L_1 -> l_1 + g (L_f - l_1) while nothing needs the room
      // (ret_extra_ = g (L_f - l_1), set by advance(); 0 otherwise and for the other methods).
      if (ret_extra_ > 0.0)
        d.a_surge += ret_extra_ * (s1.transform.zeta - s1.zeta_ref) / s1.transform.lam;
    }
    // The safe law always uses the regularised exact form (c_s = cos_e2_min) and its mismatch is
    // absorbed (sigma_1): e2_singular is not a lost guarantee there and is not reported.
    const SurgeLaw law = P.method == Method::safe ? SurgeLaw::exact : P.surge_law;
    // Safe law, 3.20: the closing rate A [m/s] that the regularised law turns into u* is capped at
    // +-u_max (no surge closes e1 faster), so that |u*| <= u_max / c_s and |du*/de2| <=
    // u_max / c_s^2 near e2 = +-pi/2 (with a large A, u* jumped by metres per second between
    // neighbouring headings there: the heading latch). The absorber keeps the uncapped A in
    // Delta_1 = A - u cos e2 (d.a_surge), so the identity of 3.1 is unchanged.
    const double a_cmd = P.method == Method::safe && std::isfinite(P.u_max)
                             ? std::clamp(d.a_surge, -P.u_max, P.u_max)
                             : d.a_surge;
    const SurgeSpeed u = surge_speed(law, a_cmd, te.e2, ang.cos_e2, P.cos_e2_min, u_prev_);
    if (u.singular && P.method != Method::safe) st |= status::e2_singular;
    d.u_star = u.u_star;
    if (P.method == Method::safe && dt_hold_ > 0.0 && ang.cos_e2 > 0.0) {
      // Sampled time (docs/safe_law.md, 3.12, 3.19): held for dt, the command may close e1 at
      // most at the rate k (e1 - e1_floor), u cos e2 <= v_r + k (e1 - e1_floor) with
      // k = min(kCloseRate, 1 / dt) [1/s] (v_r the reference's radial speed [m/s]), so it never
      // closes e1 below e1_floor within the step and approaches the floor at most exponentially;
      // the mismatch with A is absorbed like any other (sigma_1). e1_floor =
      // max(e1_n / 2, |v_perp| / (kBearingShare w_max)): closer than that the reference's bearing
      // rate |v_perp| / e1 alone would take more than that share of w_max (3.16).
      double floor = 0.5 * e1_nominal_;
      if (std::isfinite(P.w_max) && P.w_max > 0.0) {
        const double v_perp = ref.velocity.y() * ang.cos_phi_d - ref.velocity.x() * ang.sin_phi_d;
        floor = std::max(floor, std::abs(v_perp) / (kBearingShare * P.w_max));
      }
      const double rate = std::min(kCloseRate, 1.0 / dt_hold_);
      const double cap = std::max(0.0, (v_r + (te.e1 - floor) * rate) / ang.cos_e2);
      d.u_star = std::min(d.u_star, cap);
    }
    d.u = d.u_star;
    if (std::abs(d.u) > P.u_max) {
      if (P.method != Method::safe) st |= status::u_saturated;  // safe: from the joint filter
      d.u = std::copysign(P.u_max, d.u_star);
    }
  }

  //! The heading law of eq. (8), with phi_d' evaluated at the applied u (0 while e1 < e1_min,
  //! phi_d being held).
  void heading_law(const TrackingErrors& te, const ErrorAngles& ang, const ReferenceSample& ref,
                   std::uint32_t st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const ErrorSignals& s2 = d.err[1];
    d.phi_d_dot = (st & status::e1_floor) ? 0.0 : phi_d_dot(te.e1, ang, ref.velocity, d.u);
    d.w_star = guidance_feedback(P.l_2, P.kappa_2, s2.transform, s2.inflexible, s2.eta_r,
                                 s2.eta_l, s2.tau_r, s2.tau_l) +
               d.phi_d_dot;
    if (P.method == Method::safe && !s2.transform.saturated)
      d.w_star -= P.l_2 * s2.zeta_ref / s2.transform.lam;  // L2 zeta -> L2 (zeta - zeta_ref)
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

  // ------------------------------------------------------------------ the safe law ------
  // docs/safe_law.md, section 3. Constants of the design (documented there).
  static constexpr double kNoiseSigmas = 6.0;    //!< k: funnel and margin widths in std devs
  //! Clip of q(e_n) in zeta_ref: e1's lower bound (<= -rho_1inf < 0 <= e1) cannot be reached, so
  //! its target may sit near it; e2 keeps 10 % of its band (sampled-time room).
  static constexpr double kRefQ[2] = {0.95, 0.8};
  static constexpr double kRho0Floor = 0.1;      //!< m: rho_0 >= rho_inf (1 + m)
  static constexpr double kFollow = 0.5;         //!< gamma: share of the speed the bounds may use
  //! Share of w_max the reference's bearing rate may take where the surge cap lets e1 close
  //! (docs/safe_law.md#design-bearing, 3.16).
  static constexpr double kBearingShare = 0.5;
  //! The surge cap's closing rate (docs/safe_law.md#design-close-rate, 3.19) [1/s]: the nominal
  //! command closes e1 at most at kCloseRate (e1 - e1_floor) (1 / dt if that is smaller).
  static constexpr double kCloseRate = 2.0;
  //! |lifted e2| beyond which the heading error is taken on its other branch (3.11) [rad]: a
  //! quarter turn of hysteresis past pi, so that a heading near the back cannot switch to and fro.
  static constexpr double kRewind = 1.25 * kPi;

  //! The auxiliary states (eta_r, eta_l >= 0) that put error e at the centre of the band of the
  //! inflexible bounds b widened by them, (ebar_r - ebar_l) / 2 = e (reset, 3.4; rewind, 3.11).
  static void centring_eta(const InflexibleBounds& b, double e, double& eta_r,
                           double& eta_l) noexcept {
    const double twice_centre = b.e_r - b.e_l;  // upper + lower bound
    eta_r = std::max(0.0, 2.0 * e - twice_centre);
    eta_l = std::max(0.0, twice_centre - 2.0 * e);
  }

  //! Safe law (docs/safe_law.md, 3.11): the lifted e2 has wound past kRewind (an avoidance turned
  //! the robot more than a half turn away from phi_d), so the law would unwind it the long way,
  //! against the obstacle it just turned from. Take e2 on its branch within (-0.75 pi, 0.75 pi)
  //! instead (the same heading) and restart e2's auxiliary states as reset does (3.4): e2 at the
  //! centre of its flexible band, eta_2r, eta_2l >= 0.
  void rewind_e2() noexcept {
    const double e = e2_last_ - std::copysign(2.0 * kPi, e2_last_);
    centring_eta(diag_.err[1].inflexible, e, eta_[2], eta_[3]);
    e2_last_ = e;
    ++rewinds_;
  }
  //! Share of alpha h~ the heading weight's recovery may spend (docs/safe_law.md#start-outside).
  static constexpr double kHeadingShare = 0.5;

  //! The joint filter's weights q = 1 / limit^2 (1 for no limit; q_u times surge_weight),
  //! clipped to its range.
  static JointFilterConfig joint_config(const ControllerParams& p) {
    JointFilterConfig c;
    c.capacity = p.max_obstacles;
    auto weight = [](double lim) {
      return (std::isfinite(lim) && lim > 0.0) ? std::clamp(1.0 / (lim * lim), 1e-9, 1e9) : 1.0;
    };
    c.q_u = std::clamp(p.surge_weight * weight(p.u_max), 1e-9, 1e9);
    c.q_w = weight(p.w_max);
    c.u_max = p.u_max;
    c.w_max = p.w_max;
    return c;
  }

  //! Safe law, at reset: the limit bands from the declared noise (3.5), rho_0 centring the
  //! initial error and mu such that no bound shrinks faster than the robot can follow (3.4);
  //! eta0 widens a band whose rho_0 was floored so that the initial error sits at its centre.
  void build_funnels(const double e[2], const ReferenceSample& ref, std::array<double, 4>& eta0) {
    const ControllerParams& P = params_;
    const double k = kNoiseSigmas, sp = P.position_noise, sh = P.heading_noise;
    // The stand-off also keeps the worst-case bearing rate of the reference, |p_d'| / e1 (the
    // reference moving across the line of sight), within standoff_rate_ratio w_max.
    const double vd0 = ref.velocity.norm();
    const double e1n =
        std::max({0.5 * P.perf_1.rho_inf, k * sp, sp / P.standoff_heading_jitter,
                  std::isfinite(P.w_max) && P.w_max > 0.0
                      ? vd0 / (P.standoff_rate_ratio * P.w_max) : 0.0});
    if (!std::isfinite(e1n))
      detail::require(false, "standoff_rate_ratio", P.standoff_rate_ratio,
                      "(0, inf) with |p_d'(t0)| / (standoff_rate_ratio w_max) finite");
    double w2 = k * (sh + (sp > 0.0 ? sp / (e1n - k * sp) : 0.0));
    if (std::isfinite(P.w_max)) w2 += P.sensing_delay * P.w_max;
    e1_nominal_ = e1n;
    const double vd = ref.velocity.norm();
    // Error speeds the robot can produce: v1 = u_max - |p_d'(t0)| (floored at 0.1 u_max), v2 =
    // w_max (a turn in place; the phi_d' part is absorbed by sigma_2).
    const double v[2] = {std::isfinite(P.u_max) ? std::max(P.u_max - vd, 0.1 * P.u_max) : kInf,
                         P.w_max};
    const PerformanceParams* base[2] = {&P.perf_1, &P.perf_2};
    const double rho_inf[2] = {2.0 * e1n, std::max(P.perf_2.rho_inf, w2)};
    // The stand-off of the fast return (3.18): kReturnStandoff e1_n, raised so that the heading
    // jitter from position noise and the bearing error from the delay at it,
    // (k sigma_p + t_d |p_d'(t0)|) / (e1 - k sigma_p), fit in the room of e2's limit band that
    // heading noise and delay leave, slack = rho_2inf - k sigma_phi - t_d w_max (none: e1_n).
    const double w_lim = std::isfinite(P.w_max) ? P.w_max : 0.0;
    const double slack = rho_inf[1] - k * sh - P.sensing_delay * w_lim;
    const double need = k * sp + P.sensing_delay * vd0;
    const double low = need > 0.0 ? (slack > 0.0 ? k * sp + need / slack : e1n) : 0.0;
    e1_low_ = std::min(e1n, std::max({kReturnStandoff * e1n, sp / P.standoff_heading_jitter,
                                      std::isfinite(low) ? low : e1n}));
    const double dr[2] = {1.0, 1.0}, dl[2] = {1.0, 1.0};
    for (int i = 0; i < 2; ++i) {
      PerformanceParams& p = perf_[i];
      p.rho_inf = rho_inf[i];
      p.delta_r = dr[i];
      p.delta_l = dl[i];
      const double s = initial_sign(e[i]);
      const double near = s > 0.0 ? p.delta_r : p.delta_l, far = s > 0.0 ? p.delta_l : p.delta_r;
      const double centred = (std::abs(e[i]) + p.rho_inf) / (1.0 + 0.5 * (near - far));
      const double floor = p.rho_inf * (1.0 + kRho0Floor);
      p.rho_0 = std::max(floor, centred);
      const double span = (1.0 + std::max(p.delta_r, p.delta_l)) * (p.rho_0 - p.rho_inf);
      p.mu = base[i]->mu;
      if (std::isfinite(v[i])) p.mu = std::min(p.mu, kFollow * v[i] / span);
      if (centred < floor) {
        const InflexibleBounds b = inflexible_bounds(p, s, 0.0);
        centring_eta(b, e[i], eta0[2 * i], eta0[2 * i + 1]);
      }
    }
  }

  //! What the measurement-robust margin of every obstacle shares (docs/safe_law.md#robust-cbf):
  //! the hold t_d + dt [s], the surge bound u_lim [m/s] (u_max, or the last |u| without one) and
  //! eps_phi = k sigma_phi + (t_d + dt) w_lim [rad].
  struct MarginInputs {
    double hold, u_lim, eps_phi;
  };
  MarginInputs margin_inputs() const noexcept {
    const ControllerParams& P = params_;
    const double hold = P.sensing_delay + dt_hold_;
    const double u_lim = std::isfinite(P.u_max) ? P.u_max : std::abs(u_prev_);
    const double w_lim = std::isfinite(P.w_max) ? P.w_max : std::abs(w_prev_);
    return {hold, u_lim, kNoiseSigmas * P.heading_noise + hold * w_lim};
  }

  //! Safe law (docs/safe_law.md, 3.17): cos and sin of the heading phi with the step's one sincos
  //! (kept in cos_phi_, sin_phi_ for the CBF rows and the escape), and those of phi_d and e2
  //! from them without one, by eq. (2) and the difference formulas (e2 = phi_d - phi mod 2 pi,
  //! on any branch of the lifted e2):
  //!   cos phi_d = x_e / e1,  sin phi_d = y_e / e1,
  //!   cos e2 = cos phi_d cos phi + sin phi_d sin phi,  sin e2 = sin phi_d cos phi - cos phi_d sin phi.
  //! While e1 < e1_min (status e1_floor) phi_d is the held value: its own cos and sin.
  //! The errors are those of `tracking` (the delay predictor's pose, 3.15): when its heading is
  //! not the measured one, a second sincos, of its heading.
  ErrorAngles safe_angles(const Pose& pose, const Pose& tracking, const TrackingErrors& te,
                          std::uint32_t st) noexcept {
    sin_cos_series(pose.phi, sin_phi_, cos_phi_);  // (3.17, second pass: no libm call)
    double c = cos_phi_, s = sin_phi_;
    if (tracking.phi != pose.phi) sin_cos_series(tracking.phi, s, c);
    ErrorAngles a;
    if (st & status::e1_floor) {
      a.cos_phi_d = std::cos(te.phi_d);
      a.sin_phi_d = std::sin(te.phi_d);
    } else {  // e1 >= e1_min > 0
      a.cos_phi_d = te.xe / te.e1;
      a.sin_phi_d = te.ye / te.e1;
    }
    a.cos_e2 = a.cos_phi_d * c + a.sin_phi_d * s;
    a.sin_e2 = a.sin_phi_d * c - a.cos_phi_d * s;
    return a;
  }

  //! Safe law: the asymmetric CBF row of every obstacle with the measurement-robust margin
  //! (docs/safe_law.md#robust-cbf), in (u, w); d.h is the robust h~.
  void joint_rows(const Pose& pose, Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const double cphi = cos_phi_, sphi = sin_phi_;  // of pose.phi, from safe_angles()
    const MarginInputs mi = margin_inputs();
    const double hold = mi.hold, u_lim = mi.u_lim, eps_phi = mi.eps_phi;
    // The margin inputs every slot shares: a new generation when they change (3.17, second pass)
    const double shared[3] = {hold, u_lim, eps_phi};
    if (std::memcmp(shared, margin_shared_, sizeof shared) != 0) {
      std::memcpy(margin_shared_, shared, sizeof shared);
      ++margin_gen_;
    }
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const Obstacle& o = obstacles[k];
      RobustMemo& memo = robust_memo_[k];
      if (!memo.holds(o, margin_gen_)) {
        const double r = o.safe_radius();
        const double beta = std::max(o.beta, P.beta_ratio * r * r);
        const double eps_p = kNoiseSigmas * P.position_noise + hold * (u_lim + o.velocity.norm());
        memo.set(o, margin_gen_, robust_cbf(beta, r, eps_p, eps_phi));
      }
      const RobustCbf& m = memo.value;
      const double lam = hw_lambda_[k];
      JointCbfRow row;
      if (lam < 1.0) {  // a start outside the safe set: scaled weight, growing back
        row = detail::cbf_asym_row_impl(pose.x, pose.y, cphi, sphi, o, P.alpha, lam * m.beta, m.r,
                                        lam * m.h_off);
        const HeadingRecovery rec =
            heading_recovery(lam, row.h, heading_part(pose, cphi, sphi, o, m), P.alpha,
                             kHeadingShare);
        hw_rate_[k] = rec.rate;
        row.b += rec.dh_dt;
      } else {
        row = detail::cbf_asym_row_impl(pose.x, pose.y, cphi, sphi, o, P.alpha, m.beta, m.r,
                                        m.h_off);
        hw_rate_[k] = 0.0;
      }
      d.h[k] = row.h;
      d.distance[k] = row.distance;  // read by obstacle_input()
      ju_[k] = row.a_u;
      jw_[k] = row.a_w;
      jb_[k] = row.b;
      d.a[k] = row.a_w;
      d.b[k] = row.b;  // b - a_u u after the filter (the one-variable row at the applied u)
    }
  }

  //! Safe law: the measurement-robust margin of obstacle o (docs/safe_law.md#robust-cbf).
  RobustCbf robust_margin(const Obstacle& o, double eps_phi, double hold,
                          double u_lim) const noexcept {
    const ControllerParams& P = params_;
    const double r = o.safe_radius();
    const double beta = std::max(o.beta, P.beta_ratio * r * r);
    const double eps_p = kNoiseSigmas * P.position_noise + hold * (u_lim + o.velocity.norm());
    return robust_cbf(beta, r, eps_p, eps_phi);
  }

  //! beta~ G = beta~ g(theta^) + h_off: the heading part of h~ at full weight [m^2].
  static double heading_part(const Pose& pose, double cphi, double sphi, const Obstacle& o,
                             const RobustCbf& m) noexcept {
    const double dx = o.position.x() - pose.x, dy = o.position.y() - pose.y;
    const double dist = std::sqrt(dx * dx + dy * dy);
    const double c = dist > 0.0 ? (cphi * dx + sphi * dy) / dist : 1.0;
    return 0.25 * m.beta * (1.0 + c) * (1.0 + c) + m.h_off;
  }

  //! Safe law, first step after reset: lambda_o = 1 for every moving obstacle and every obstacle
  //! whose robust h~ >= 0 at the start, else the weight that puts the start inside the safe set
  //! (heading_weight_at_start; docs/safe_law.md#start-outside).
  void start_heading_weights(const Pose& pose, Span<Obstacle> obstacles) noexcept {
    hw_pending_ = false;
    const ControllerParams& P = params_;
    if (obstacles.size > hw_lambda_.size() || !all_finite(pose)) return;
    const double cphi = std::cos(pose.phi), sphi = std::sin(pose.phi);
    const MarginInputs mi = margin_inputs();
    const double hold = mi.hold, u_lim = mi.u_lim, eps_phi = mi.eps_phi;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const Obstacle& o = obstacles[k];
      // Static obstacles only: (0, 0) keeps the scaled row feasible; a moving one needs the
      // side-on authority of the full weight (measured: scaling it traded a 0.11 m violation
      // for infeasible steps and 0.44 m).
      if (!obstacle_valid(o) || o.velocity.x() != 0.0 || o.velocity.y() != 0.0) continue;
      const RobustCbf m = robust_margin(o, eps_phi, hold, u_lim);
      const JointCbfRow row =
          detail::cbf_asym_row_impl(pose.x, pose.y, cphi, sphi, o, P.alpha, m.beta, m.r, m.h_off);
      const double room = row.distance * row.distance - m.r * m.r;
      hw_lambda_[k] = heading_weight_at_start(row.h, room, heading_part(pose, cphi, sphi, o, m));
    }
  }

  //! Safe law: (u, w) = projection of (u*, w*) on the box and the rows; on an infeasible set the
  //! rows are re-ordered by increasing h (the nearest constraint first) and solved again.
  void joint_filter(std::size_t n, std::uint32_t& st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const double tu = target_u_, tw = target_w_;  // (u*, w*), or the escape's nominal (3.13)
    JointFilterResult res = joint_.solve(tu, tw, ju_.data(), jw_.data(), jb_.data(),
                                         n, jstate_.data(), d.violation.data());
    const bool reordered = !res.feasible && !res.overflow;
    if (reordered) {
      for (std::size_t k = 0; k < n; ++k) order_[k] = k;
      for (std::size_t k = 1; k < n; ++k) {  // insertion sort by h (no allocation)
        const std::size_t x = order_[k];
        std::size_t j = k;
        for (; j > 0 && d.h[order_[j - 1]] > d.h[x]; --j) order_[j] = order_[j - 1];
        order_[j] = x;
      }
      for (std::size_t k = 0; k < n; ++k) {
        ou_[k] = ju_[order_[k]];
        ow_[k] = jw_[order_[k]];
        ob_[k] = jb_[order_[k]];
      }
      res = joint_.solve(tu, tw, ou_.data(), ow_.data(), ob_.data(), n, ostate_.data());
      for (std::size_t k = 0; k < n; ++k) jstate_[order_[k]] = ostate_[k];
    }
    const double u_box = std::clamp(tu, -P.u_max, P.u_max);
    const double w_box = std::clamp(tw, -P.w_max, P.w_max);
    if (!res.feasible) st |= status::filter_infeasible;
    if (res.u_saturated) st |= status::u_saturated;
    if (res.w_saturated) st |= status::w_saturated;
    if (res.u != u_box || res.w != w_box) st |= status::filter_active;
    d.u = res.u;
    d.w = res.w;
    d.w_opt = res.w;
    FilterResult& f = d.filter;
    f = FilterResult{};
    f.w = res.w;
    f.w_unboxed = res.w;
    f.feasible = res.feasible;
    f.modified = res.modified;
    f.violated = res.violated;
    f.max_violation = res.max_violation;
    const double u = d.u, w = d.w;  // (held in registers: the stores below may alias d.u)
    for (std::size_t k = 0; k < n; ++k) {
      // (a_u u + a_w w - b)_+ at the applied (u, w): from the solve, unless it was solved again.
      if (reordered) d.violation[k] = std::max(0.0, ju_[k] * u + jw_[k] * w - jb_[k]);
      d.infeasible[k] = jstate_[k] == JointRowState::dropped;
      d.active[k] = jstate_[k] == JointRowState::active;
      d.b[k] = jb_[k] - ju_[k] * u;
    }
  }

  //! Safe law: phi_d' and w* at the applied u, the deviations Delta_i from the ideal inputs and
  //! the absorber inputs sigma (docs/safe_law.md#design-absorber); eta' includes them.
  void absorber(const TrackingErrors& te, const ErrorAngles& ang, const ReferenceSample& ref,
                std::uint32_t st) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    const double pd_target = d.phi_d_dot;
    d.phi_d_dot =
        (st & status::e1_floor) ? 0.0 : phi_d_dot(te.e1, ang, ref.velocity, d.u);
    d.w_star += d.phi_d_dot - pd_target;
    const double delta[2] = {d.a_surge - d.u * ang.cos_e2, d.w_star - d.w};
    const double kappa[2] = {P.kappa_1, P.kappa_2};
    for (int i = 0; i < 2; ++i) {
      ErrorSignals& s = d.err[i];
      const double dl = std::isfinite(delta[i]) ? delta[i] : 0.0;
      s.sigma_r = std::max(0.0, dl);
      s.sigma_l = std::max(0.0, -dl);
      s.eta_r_dot = eta_rate(s.gain_r, kappa[i], s.eta_r, s.tau_r + s.sigma_r);
      s.eta_l_dot = eta_rate(s.gain_l, kappa[i], s.eta_l, s.tau_l + s.sigma_l);
    }
  }

  // ------------------------------------------------- the deadlock escape (3.13) ------
  //! Stall time [s] of a blocked filter, in units of 1 / alpha, after which the escape starts.
  static constexpr double kEscapeEnter = 2.0;
  //! Blocked time [1 / alpha] of an escape after which it backs out the other way (or ends).
  static constexpr double kEscapeStuck = 2.0;
  //! Escape speed cap, as a share of u_max.
  static constexpr double kEscapeSpeed = 0.5;
  //! The circulation radius d_e: h~ side-on = kEscapeSlack beta~ (room to turn inwards).
  static constexpr double kEscapeSlack = 0.25;
  //! The direction is the short way round unless the reference is within this angle of the
  //! antipode; then the way the robot already heads.
  static constexpr double kEscapeTie = 0.1 * kPi;
  //! An overshoot of the reference's angle by less than this holds the direction.
  static constexpr double kEscapeBack = 0.05 * kPi;
  //! Stalled: moving round the disc towards the reference's angle slower than kStallShare of the
  //! reference's speed (and than kStallFloor u_max).
  static constexpr double kStallShare = 0.5;
  //! The escape ends when e1 < kEscapeNear e1_n (the reference is close).
  static constexpr double kEscapeNear = 4.0;
  static constexpr double kStallFloor = 0.05;

  //! Distance [m] from c to the segment [a, b].
  static double segment_distance(double ax, double ay, double bx, double by, double cx,
                                 double cy) noexcept {
    const double vx = bx - ax, vy = by - ay, wx = cx - ax, wy = cy - ay;
    const double vv = vx * vx + vy * vy;
    const double t = vv > 0.0 ? std::clamp((wx * vx + wy * vy) / vv, 0.0, 1.0) : 0.0;
    const double ex = wx - t * vx, ey = wy - t * vy;
    return std::sqrt(ex * ex + ey * ey);
  }

  //! Whether the segments [a, b] and [c, e] cross (proper crossing or touching).
  static bool segments_cross(double ax, double ay, double bx, double by, double cx, double cy,
                             double ex, double ey) noexcept {
    auto orient = [](double px, double py, double qx, double qy, double rx, double ry) {
      return (qx - px) * (ry - py) - (qy - py) * (rx - px);
    };
    const double o1 = orient(ax, ay, bx, by, cx, cy), o2 = orient(ax, ay, bx, by, ex, ey);
    const double o3 = orient(cx, cy, ex, ey, ax, ay), o4 = orient(cx, cy, ex, ey, bx, by);
    return ((o1 <= 0.0 && o2 >= 0.0) || (o1 >= 0.0 && o2 <= 0.0)) &&
           ((o3 <= 0.0 && o4 >= 0.0) || (o3 >= 0.0 && o4 <= 0.0));
  }

  //! The circulation radius d_e of obstacle k [m] (3.13): h~ = kEscapeSlack beta~ side-on.
  double escape_radius(std::size_t k) const noexcept {
    const RobustCbf& m = robust_memo_[k].value;
    return std::sqrt(m.r * m.r + hw_lambda_[k] * (0.25 * m.beta + m.h_off) +
                     kEscapeSlack * m.beta);
  }

  //! The joining radius of obstacle k [m] (3.14.1): the circulation circle widened by its own
  //! annulus, 2 d_e - r~.
  double join_radius(std::size_t k) const noexcept {
    return 2.0 * escape_radius(k) - robust_memo_[k].value.r;
  }

  //! Obstacles k and j are *joined* (3.14, 3.14.1) when their joining discs (join_radius) meet: the
  //! gap between the safe discs is narrower than the two circulation annuli twice over, and the
  //! escape round one does not pass between them.
  bool escape_joined(std::size_t k, std::size_t j, Span<Obstacle> obstacles) const noexcept {
    const Vec2 dc = obstacles[j].position - obstacles[k].position;
    const double s = join_radius(k) + join_radius(j);
    return dc.squaredNorm() < s * s;
  }

  //! The straight path [p, p_d] blocked by the cluster of obstacle k other than by its own disc
  //! (3.14): it meets the disc r~ of an obstacle joined to k, or crosses the bridge between
  //! their centres (the union of the two circulation discs covers it). O(m).
  bool cluster_blocked(std::size_t k, const Pose& pose, const ReferenceSample& ref,
                       Span<Obstacle> obstacles) const noexcept {
    const double px = pose.x, py = pose.y, qx = ref.position.x(), qy = ref.position.y();
    const double kx = obstacles[k].position.x(), ky = obstacles[k].position.y();
    for (std::size_t j = 0; j < obstacles.size; ++j) {
      if (j == k || !escape_joined(k, j, obstacles)) continue;
      const double jx = obstacles[j].position.x(), jy = obstacles[j].position.y();
      if (segment_distance(px, py, qx, qy, jx, jy) < robust_memo_[j].value.r) return true;
      if (segments_cross(px, py, qx, qy, kx, ky, jx, jy)) return true;
    }
    return false;
  }

  //! The escape geometry around obstacle k: the robot's angle about it, the reference's, the
  //! distance, and r~ (of the last joint_rows).
  struct EscapeFrame {
    double dx = 0.0, dy = 0.0, d = 0.0;  //!< p - p_o and its norm [m]
    double psi_r = 0.0, psi_d = 0.0;     //!< angles of p and p_d about p_o [rad]
    double r = 0.0;                      //!< r~ [m]
    bool blocked = false;                //!< the segment [p, p_d] meets the disc r~
  };
  EscapeFrame escape_frame(std::size_t k, const Pose& pose, const ReferenceSample& ref,
                           Span<Obstacle> obstacles) const noexcept {
    EscapeFrame f;
    const Obstacle& o = obstacles[k];
    const double ox = o.position.x(), oy = o.position.y();
    f.dx = pose.x - ox;
    f.dy = pose.y - oy;
    f.d = std::sqrt(f.dx * f.dx + f.dy * f.dy);
    f.psi_r = std::atan2(f.dy, f.dx);
    f.psi_d = std::atan2(ref.position.y() - oy, ref.position.x() - ox);
    f.r = robust_memo_[k].value.r;
    f.blocked = segment_distance(pose.x, pose.y, ref.position.x(), ref.position.y(), ox, oy) < f.r;
    return f;
  }
  //! escape_frame(k).d (into d) and escape_frame(k).blocked without the two angles (the
  //! deadlock candidates' test, 3.13).
  bool blocks_path(std::size_t k, const Pose& pose, const ReferenceSample& ref,
                   Span<Obstacle> obstacles, double& d) const noexcept {
    const Obstacle& o = obstacles[k];
    const double ox = o.position.x(), oy = o.position.y();
    const double dx = pose.x - ox, dy = pose.y - oy;
    d = std::sqrt(dx * dx + dy * dy);
    return segment_distance(pose.x, pose.y, ref.position.x(), ref.position.y(), ox, oy) <
           robust_memo_[k].value.r;
  }

  //! Safe law: the filter's target, (u*, w*), or while escaping a deadlock (3.13) the nominal
  //! that circulates along the safe circle of the blocking obstacle towards the reference.
  void escape_target(const Pose& pose, const ReferenceSample& ref,
                     Span<Obstacle> obstacles) noexcept {
    Diagnostics& d = diag_;
    const ControllerParams& P = params_;
    target_u_ = d.u_star;
    target_w_ = d.w_star;
    esc_applied_ = false;
    esc_dir_next_ = esc_dir_;
    esc_next_k_ = esc_k_;
    esc_block_k_ = -1;
    esc_along_ = 0.0;
    esc_cluster_ = false;
    if (esc_k_ < 0) return;
    const std::size_t k = static_cast<std::size_t>(esc_k_);
    if (k >= obstacles.size) return;  // the obstacle list changed: advance() ends the escape
    const EscapeFrame f = escape_frame(k, pose, ref, obstacles);
    if (!(f.d > 0.0)) return;
    // d_e: h~ = kEscapeSlack beta~ side-on (g = 1/4).
    const double de = escape_radius(k);
    // Arc to the reference's angle in the escape's direction. The direction turns when the
    // reference's angle is more than kEscapeBack behind (and not near the antipode, where the
    // arc the long way is about as short); a smaller overshoot counts as 0 (hysteresis).
    // Round a cluster whose other members block the path (3.14) the arc about this disc means
    // nothing: the escape goes on round the cluster's outer boundary at its full speed, in its
    // direction, handed over from disc to disc (escape_observe).
    const bool cluster = cluster_blocked(k, pose, ref, obstacles);
    esc_cluster_ = cluster;
    double gap = esc_dir_ * wrap_angle(f.psi_d - f.psi_r);
    if (cluster) {
      gap = 0.0;  // not used: the speed is the cap (below)
    } else if (esc_reverse_) {  // the way back out of a blocked escape: the long way, no turning back
      if (gap < 0.0) gap += 2.0 * kPi;
    } else if (gap < 0.0) {
      if (gap > -kEscapeBack) {
        gap = 0.0;
      } else if (gap > -(kPi - kEscapeTie)) {
        esc_dir_next_ = -esc_dir_;
        gap = -gap;
      } else {
        gap += 2.0 * kPi;
      }
    }
    const double dir = esc_dir_next_;
    // Tangent heading, turned inwards by delta when outside d_e (outwards inside it).
    const double delta = std::atan2(f.d - de, 0.5 * de);
    const double phi_o = f.psi_r + kPi;  // bearing of the obstacle from the robot
    // (Reversing, after a blocked escape: the same motion with the heading turned by pi, so the
    // robot backs out along the circle without turning round in the gap that blocked it.)
    const bool backing = esc_reverse_ != esc_back_;
    const double theta_t = dir * (0.5 * kPi + delta) - kPi + (backing ? kPi : 0.0);
    // Turn on the branch that never faces the obstacle (theta = 0): both angles in [0, 2 pi).
    auto unit = [](double a) {
      double r = std::fmod(a, 2.0 * kPi);
      return r < 0.0 ? r + 2.0 * kPi : r;
    };
    const double err = unit(theta_t) - unit(pose.phi - phi_o);
    const double u_cap = kEscapeSpeed * P.u_max;
    // Speed: the reference's angle's rate about p_o (its projection on the circle moves at
    // d psi_d') plus alpha times the arc, at most kEscapeSpeed u_max.
    const Obstacle& o = obstacles[k];
    const double qx = ref.position.x() - o.position.x(), qy = ref.position.y() - o.position.y();
    const double q2 = qx * qx + qy * qy;
    const double qvx = ref.velocity.x() - o.velocity.x(), qvy = ref.velocity.y() - o.velocity.y();
    const double psi_d_dot = q2 > 0.0 ? (qx * qvy - qy * qvx) / q2 : 0.0;
    const double along =
        cluster ? u_cap : std::clamp(dir * psi_d_dot * f.d + P.alpha * f.d * gap, 0.0, u_cap);
    esc_along_ = std::isfinite(along) ? along : 0.0;
    const double u = (std::isfinite(along) ? along : 0.0) * std::max(0.0, std::cos(err)) *
                     (backing ? -1.0 : 1.0);
    // Feed-forward: the rate of the robot's angle about the obstacle at u.
    const double rvx = u * cos_phi_ - o.velocity.x();
    const double rvy = u * sin_phi_ - o.velocity.y();
    const double psi_dot = (f.dx * rvy - f.dy * rvx) / (f.d * f.d);
    const double w = psi_dot + P.l_2 * err;
    if (std::isfinite(u) && std::isfinite(w)) {
      target_u_ = u;
      target_w_ = w;
      esc_applied_ = true;  // status::escape
    }
  }

  //! Safe law: what advance() needs to start or end an escape (3.13), from this step's filter.
  void escape_observe(const TrackingErrors& te, const ErrorAngles& ang, const Pose& pose,
                      const ReferenceSample& ref, Span<Obstacle> obstacles,
                      std::uint32_t st) noexcept {
    const Diagnostics& d = diag_;
    esc_candidate_ = -1;
    esc_clear_ = false;
    esc_blocked_ = false;
    if (esc_k_ >= 0) {
      const std::size_t k = static_cast<std::size_t>(esc_k_);
      if (k >= obstacles.size) {
        esc_clear_ = true;
        return;
      }
      const EscapeFrame f = escape_frame(k, pose, ref, obstacles);
      // Ends when the straight path to the reference misses the disc and the heading phi_d is
      // admissible where the robot is (h~ at phi = phi_d >= 0): the law needs no turn the
      // filter forbids.
      Pose facing = pose;
      facing.phi = te.phi_d;
      const RobustCbf& m = robust_memo_[k].value;
      const double lam = hw_lambda_[k];
      const double h_d =
          cbf_asym_row(facing, obstacles[k], params_.alpha, lam * m.beta, m.r, lam * m.h_off).h;
      // Also when the reference is within kEscapeNear e1_n: the reference leaving the disc
      // towards a robot that holds at its angle would run over it (e1 -> 0, phi_d turning by pi
      // within a step); the surge law's stand-off (3.1) backs off instead.
      // Round a cluster (3.14) the path must also miss the discs joined to this one and the
      // bridges to them (esc_cluster_, from escape_target of this step).
      esc_clear_ = (!f.blocked && !esc_cluster_ && h_d >= 0.0) ||
                   te.e1 < kEscapeNear * e1_nominal_;
      // Hand-over (3.14): the circulation enters the circulation disc of another obstacle ahead
      // (its centre on the side the escape moves to): go on round that one, in the same sense
      // (the cluster's outer boundary keeps the cluster on the same side). The nearest one.
      // A blocked escape whose way is barred by another obstacle ahead (its row binds) is handed
      // over to it instead of backing out (esc_block_k_, used by advance() when stuck; 3.14.1).
      esc_next_k_ = esc_k_;
      esc_block_k_ = -1;
      {
        const double tx = -esc_dir_next_ * f.dy / f.d, ty = esc_dir_next_ * f.dx / f.d;
        const double room_k = f.d - escape_radius(k);
        double best_j = kInf, best_h = kInf;
        for (std::size_t j = 0; j < obstacles.size; ++j) {
          if (j == k) continue;
          const double jx = obstacles[j].position.x() - pose.x;
          const double jy = obstacles[j].position.y() - pose.y;
          if (!(jx * tx + jy * ty > 0.0)) continue;  // behind
          if (jstate_[j] == JointRowState::active && d.h[j] < best_h) {
            best_h = d.h[j];
            esc_block_k_ = static_cast<int>(j);
          }
          // inside j's circulation circle, or (a concave corner of a cluster) nearer to it than
          // to this one's
          const double room = std::sqrt(jx * jx + jy * jy) - escape_radius(j);
          if (!(room < best_j)) continue;
          if (!(room < 0.0) && !(room < room_k && escape_joined(k, j, obstacles))) continue;
          best_j = room;
          esc_next_k_ = static_cast<int>(j);
        }
      }
      // The escape itself blocked (another disc in the way): its speed round p_o in its
      // direction below kStallShare of the speed asked for.
      const Obstacle& o = obstacles[k];
      const double rvx = d.u * cos_phi_ - o.velocity.x();
      const double rvy = d.u * sin_phi_ - o.velocity.y();
      const double moved = esc_dir_next_ * (f.dx * rvy - f.dy * rvx) / f.d;
      // (the speed asked for along the circle, also while the nominal turns in place first)
      esc_blocked_ = esc_along_ > stall_speed(ref) && moved < kStallShare * esc_along_;
      return;
    }
    // A deadlock candidate: a binding row whose disc blocks the straight path to the reference,
    // e1 not decreasing with the applied input, and the robot not moving round the disc towards
    // the reference's angle at kStallShare of the reference's speed (a robot that slides along
    // the safe circle behind a reference inside the disc is not stalled). The nearest (smallest
    // h~) blocking obstacle.
    if ((st & status::filter_active) == 0 || !(e1_dot(ang, ref.velocity, d.u) >= 0.0)) return;
    int cand = -1;
    double best = kInf;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      if (jstate_[k] != JointRowState::active || !(d.h[k] < best)) continue;
      double dist = 0.0;
      const bool blocked = blocks_path(k, pose, ref, obstacles, dist);
      if (!(dist > 0.0)) continue;
      // blocked by the disc, or by a joined neighbour or the bridge to it (3.14)
      if (!blocked && !cluster_blocked(k, pose, ref, obstacles)) continue;
      best = d.h[k];
      cand = static_cast<int>(k);
    }
    if (cand < 0) return;
    const std::size_t k = static_cast<std::size_t>(cand);
    const EscapeFrame f = escape_frame(k, pose, ref, obstacles);
    const Obstacle& o = obstacles[k];
    const double rvx = d.u * cos_phi_ - o.velocity.x();
    const double rvy = d.u * sin_phi_ - o.velocity.y();
    const double v_t = (f.dx * rvy - f.dy * rvx) / f.d;  // counterclockwise speed round p_o
    const double gap = wrap_angle(f.psi_d - f.psi_r);
    const bool tie = !(std::abs(gap) < kPi - kEscapeTie);
    const double toward = tie ? std::abs(v_t) : (gap >= 0.0 ? v_t : -v_t);
    if (!(toward < stall_speed(ref))) return;
    esc_candidate_ = cand;
    const double cross = f.dx * sin_phi_ - f.dy * cos_phi_;
    if (!tie) {
      esc_candidate_dir_ = gap >= 0.0 ? 1.0 : -1.0;
    } else {  // near the antipode: the way the robot heads (counterclockwise: +1)
      esc_candidate_dir_ = cross >= 0.0 ? 1.0 : -1.0;
    }
    // The mouth of a cluster (3.14.1): facing against the escape's direction (the heading
    // circulates about p_o the other way) inside the joining disc of a joined neighbour, the
    // turn to the tangent would pass a disc's bearing: start backwards (heading + pi, u < 0).
    esc_candidate_back_ = false;
    if (esc_candidate_dir_ * cross < 0.0) {
      for (std::size_t j = 0; j < obstacles.size; ++j) {
        if (j == k || !escape_joined(k, j, obstacles)) continue;
        const Vec2 dj = pose.position() - obstacles[j].position;
        if (!(dj.norm() < join_radius(j))) continue;
        esc_candidate_back_ = true;
        break;
      }
    }
  }

  //! The fast return (3.18): its gate needs the way to the reference clear of each disc
  //! enlarged by kReturnClear r~, e2 within kReturnQ2 of the middle of its band, and the gate
  //! rises from 0 to 1 within 1 / L_f; L_f (t_d + dt) <= kReturnPhase (the sensing's lag).
  static constexpr double kReturnClear = 0.25;
  static constexpr double kReturnQ2 = 0.5;
  static constexpr double kReturnPhase = 0.2;
  //! While the gate is up, e1's target is lowered to kReturnStandoff e1_n (3.18).
  static constexpr double kReturnStandoff = 0.5;
  //! e1's target (3.18): e1_n, lowered as the fast return's gate g rises,
  //! max(e1_low, e1_n (1 - g (1 - kReturnStandoff))), e1_low the fast return's stand-off.
  double e1_target() const noexcept {
    if (!(ret_gate_ > 0.0)) return e1_nominal_;
    return std::max(e1_low_, e1_nominal_ * (1.0 - ret_gate_ * (1.0 - kReturnStandoff)));
  }

  //! Safe law, evaluate(): whether nothing needs the room this step (3.18): the filter left the
  //! target unchanged and was feasible, no escape runs or is pending, neither error nor
  //! command is saturated (a saturated command is not tracking: a higher gain there only turns
  //! u into bang-bang), |q_2| <= kReturnQ2, and the segment to the reference misses every robust disc
  //! enlarged by kReturnClear r~ (so does the reference itself).
  void return_observe(const Pose& pose, const ReferenceSample& ref, Span<Obstacle> obstacles,
                      std::uint32_t st) noexcept {
    ret_clear_ = false;
    if (!(params_.return_rate > params_.l_1)) return;
    constexpr std::uint32_t busy = status::filter_active | status::filter_infeasible |
                                   status::bound_violation | status::u_saturated |
                                   status::w_saturated;
    if ((st & busy) != 0 || esc_k_ >= 0 || esc_candidate_ >= 0 || esc_stall_ > 0.0) return;
    const Diagnostics& d = diag_;
    if (!(std::abs(d.err[1].transform.q) <= kReturnQ2)) return;
    const double inv_lf = 1.0 / return_gain(dt_hold_);
    // The segment from the robot to the reference is the same for every disc: its direction and
    // 1 / |v|^2 once, and squared distances against squared radii (no sqrt per disc unless it
    // moves; this loop runs over every obstacle at every free step).
    const double vx = ref.position.x() - pose.x, vy = ref.position.y() - pose.y;
    const double vv = vx * vx + vy * vy;
    const double inv_vv = vv > 0.0 ? 1.0 / vv : 0.0;
    for (std::size_t k = 0; k < obstacles.size; ++k) {
      const Obstacle& o = obstacles[k];
      // A moving disc also by what it covers within the return's time constant 1 / L_f.
      double r = robust_memo_[k].value.r * (1.0 + kReturnClear);
      const double v2 = o.velocity.squaredNorm();
      if (v2 > 0.0) r += std::sqrt(v2) * inv_lf;
      const double wx = o.position.x() - pose.x, wy = o.position.y() - pose.y;
      const double t = std::clamp((wx * vx + wy * vy) * inv_vv, 0.0, 1.0);
      const double ex = wx - t * vx, ey = wy - t * vy;
      if (!(ex * ex + ey * ey >= r * r)) return;  // (NaN: not clear)
    }
    ret_clear_ = true;
  }

  //! Safe law, advance(): the gate g of the fast return (3.18) rises at L_f while the last
  //! evaluate() found the room clear and drops to 0 otherwise; ret_extra_ = g (L_f - l_1).
  double return_gain(double dt) const noexcept {
    const ControllerParams& P = params_;
    return std::min(P.return_rate, kReturnPhase / (P.sensing_delay + dt));
  }
  void return_advance(double dt) noexcept {
    const ControllerParams& P = params_;
    const double lf = return_gain(dt);
    if (!ret_clear_ || !(lf > P.l_1)) {
      ret_gate_ = ret_extra_ = 0.0;
      return;
    }
    ret_gate_ = std::min(1.0, ret_gate_ + dt * lf);
    ret_extra_ = ret_gate_ * (lf - P.l_1);
  }

  //! The speed round a disc below which a robot is stalled [m/s] (3.13).
  double stall_speed(const ReferenceSample& ref) const noexcept {
    double v = kStallShare * ref.velocity.norm();
    if (std::isfinite(params_.u_max)) v = std::max(v, kStallFloor * params_.u_max);
    return v;
  }

  //! Safe law, advance(): the stall timer, the start and the end of an escape (3.13).
  void escape_advance(double dt) noexcept {
    if (esc_k_ >= 0) {
      esc_dir_ = esc_dir_next_;
      if (esc_next_k_ >= 0 && esc_next_k_ != esc_k_ && !esc_clear_) {  // hand-over (3.14)
        esc_k_ = esc_next_k_;
        esc_stall_ = 0.0;
        ++handovers_;
        return;
      }
      esc_stall_ = esc_blocked_ ? esc_stall_ + dt : std::max(0.0, esc_stall_ - dt);
      const bool stuck = esc_stall_ * params_.alpha >= kEscapeStuck;
      if (stuck && esc_block_k_ >= 0 && !esc_clear_) {  // barred by the next disc: round it (3.14.1)
        esc_k_ = esc_block_k_;
        esc_stall_ = 0.0;
        ++handovers_;
      } else if (stuck && !esc_reverse_) {  // blocked: back out the other way round
        esc_dir_ = -esc_dir_;
        esc_reverse_ = true;
        esc_stall_ = 0.0;
      } else if (esc_clear_ || stuck) {  // cleared, or blocked both ways: the law again
        esc_k_ = -1;
        esc_stall_ = 0.0;
      }
      return;
    }
    esc_stall_ = esc_candidate_ >= 0 ? esc_stall_ + dt : std::max(0.0, esc_stall_ - dt);
    if (esc_candidate_ >= 0 && esc_stall_ * params_.alpha >= kEscapeEnter) {
      esc_k_ = esc_candidate_;
      esc_dir_ = esc_candidate_dir_;
      esc_reverse_ = false;
      esc_back_ = esc_candidate_back_;
      esc_stall_ = 0.0;
      ++escapes_;
    }
  }

  //! robust_cbf() of one obstacle slot, memoised on what its arguments are made of: the
  //! obstacle's radius, margin, beta and velocity, and the generation of the margin inputs all
  //! slots share (hold, u_lim, eps_phi; joint_rows starts a new one when one of them changes;
  //! the parameters are fixed). They change only with the obstacle, the limits or the hold
  //! interval, and the asin and divisions are the costliest part of a joint row. The fields are
  //! compared with == (3.17, second pass: no key to assemble), beta bit for bit: the obstacle is
  //! valid (finite, R > 0), and the one pair of different doubles that compare equal, -0 and +0,
  //! gives the same arguments through R + rho and |v| (not through max(beta, .)), so the result
  //! is the one a fresh call gives.
  struct RobustMemo {
    double radius = kNaN, margin = kNaN, beta = kNaN, vx = kNaN, vy = kNaN;  //!< NaN: empty
    std::uint64_t gen = 0;  //!< margin_gen_ of the value (0: none)
    RobustCbf value;
    bool holds(const Obstacle& o, std::uint64_t g) const noexcept {
      return gen == g && o.radius == radius && o.margin == margin &&
             std::memcmp(&o.beta, &beta, sizeof beta) == 0 && o.velocity.x() == vx &&
             o.velocity.y() == vy;
    }
    void set(const Obstacle& o, std::uint64_t g, const RobustCbf& v) noexcept {
      radius = o.radius;
      margin = o.margin;
      beta = o.beta;
      vx = o.velocity.x();
      vy = o.velocity.y();
      gen = g;
      value = v;
    }
  };
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  //! Safe law: the margin inputs of the last joint_rows (NaN: none) and their generation.
  double margin_shared_[3] = {kNaN, kNaN, kNaN};
  std::uint64_t margin_gen_ = 0;

  ControllerParams params_;
  AngularSpeedFilter filter_;
  JointFilter joint_;
  Diagnostics diag_;
  std::vector<double> ju_, jw_, jb_, ou_, ow_, ob_;  //!< joint rows, and re-ordered copies
  std::vector<std::size_t> order_;
  std::vector<JointRowState> jstate_, ostate_;
  std::vector<RobustMemo> robust_memo_;  //!< per obstacle slot (safe law)
  PerformanceParams perf_[2];  //!< the performance functions in use (see performance())
  double e1_nominal_ = 0.0;    //!< safe law: e1_n [m]
  double e1_low_ = 0.0;        //!< safe law: the fast return's stand-off (3.18) [m]
  double e2_last_ = 0.0;       //!< safe law: lifted e2 of the last step [rad]
  std::uint64_t rewinds_ = 0;  //!< safe law: branch switches of e2 since reset (3.11)
  double dt_hold_ = 0.0;       //!< the hold interval of the current step (0 for evaluate alone)
  //! Safe law: heading-weight scale lambda_o and its rate from the last evaluate()
  //! (docs/safe_law.md#start-outside); hw_pending_: the first step after reset sets lambda.
  std::vector<double> hw_lambda_, hw_rate_;
  bool hw_pending_ = false;
  //! Safe law, the deadlock escape (3.13): the filter's target of this step; the circulated
  //! obstacle (-1: none) and direction (+1 counterclockwise about it); the stall timer [s]; from
  //! the last evaluate(): the candidate obstacle and direction and whether the escape may end.
  double target_u_ = 0.0, target_w_ = 0.0;
  //! Safe law: cos and sin of the heading of this step, from safe_angles() (3.17).
  double cos_phi_ = 1.0, sin_phi_ = 0.0;
  int esc_k_ = -1;
  bool esc_applied_ = false;  //!< this step's filter target is the escape's (status::escape)
  double esc_dir_ = 1.0, esc_dir_next_ = 1.0;
  double esc_stall_ = 0.0;
  int esc_candidate_ = -1;
  double esc_candidate_dir_ = 1.0;
  bool esc_clear_ = false;
  bool esc_blocked_ = false;  //!< the escape's own progress blocked (last evaluate)
  double esc_along_ = 0.0;    //!< the speed along the circle the escape asked for [m/s]
  bool esc_reverse_ = false;  //!< backing out the other way round after a blocked escape
  bool esc_back_ = false;     //!< the escape drives backwards from its start (3.14.1)
  bool esc_candidate_back_ = false;
  bool esc_cluster_ = false;  //!< the path blocked by the escape disc's cluster (3.14)
  int esc_next_k_ = -1;       //!< hand-over to this obstacle (3.14), or esc_k_
  int esc_block_k_ = -1;      //!< the binding obstacle ahead of a blocked escape (3.14.1), or -1
  std::uint64_t escapes_ = 0;
  //! Safe law, the fast return (3.18): the gate g in [0, 1], g (L_f - l_1) [1/s] (used by the
  //! surge law), and whether the last evaluate() found nothing that needs the room.
  double ret_gate_ = 0.0, ret_extra_ = 0.0;
  bool ret_clear_ = false;
  std::uint64_t handovers_ = 0;
  double w_prev_ = 0.0;
  bool reset_ = false;
  double t0_ = 0.0;
  double sign_[2] = {1.0, 1.0};
  std::array<double, 4> eta_{0.0, 0.0, 0.0, 0.0};
  double u_prev_ = 0.0;
  double phi_d_last_ = 0.0;
  //! Safe law with sensing_delay > 0: the last commands and their holds, newest at hist_head_
  //! (a ring of kHistory; the delay predictor of 3.15 reads the newest that cover t_d).
  struct HeldCommand {
    double u = 0.0, w = 0.0, dt = 0.0;
  };
  static constexpr std::size_t kHistory = 256;
  std::array<HeldCommand, kHistory> hist_{};
  std::size_t hist_head_ = 0, hist_n_ = 0;
};

}  // namespace safetrack
