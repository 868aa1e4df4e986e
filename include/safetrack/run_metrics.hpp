#pragma once
//! \file run_metrics.hpp
//! Per-run safety, funnel, command and tracking figures reduced from a run's rows in one pass:
//! from a recorded time series (run_metrics(SimulationResult)) or during the run itself
//! (SimulationOptions::run_metrics, no record needed; bit-identical): the numeric kernel of the campaign
//! metrics (python/safetrack/campaign/metrics.py assembles them into a run's row; the
//! definitions are in docs/campaigns.md, "Metrics"). Not real-time code: it allocates the
//! per-obstacle vectors.
//!
//! Safety is judged on the TRUE pose (columns x, y) against the obstacles' true centres
//! (constant velocity: position + velocity t), never on the controller's own distance column;
//! the funnels on the true errors (e1, e2) and on the measured ones (e1_measured, e2_measured,
//! equal to the true ones without a sensor), both against the flexible bounds.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "safetrack/obstacle.hpp"
#include "safetrack/params.hpp"
#include "safetrack/status.hpp"
#include "safetrack/types.hpp"

namespace safetrack {

struct RunMetricsOptions {
  double u_max = std::numeric_limits<double>::infinity();  //!< surge limit [m/s]
  double w_max = std::numeric_limits<double>::infinity();  //!< turn-rate limit [rad/s]
  double limit_rtol = 1e-9;   //!< relative tolerance of the limit checks [-]
  double transient = 20.0;    //!< rows with t < transient are left out of the tracking [s]
  double lag_e1 = 1.0;        //!< e1 above this (filter inactive) counts as lag [m]
  //! Wheels: max |wheel speed| = (|u| + wheel_arm |w|) / wheel_radius [rad/s] against
  //! max_wheel_speed; wheel_radius = 0 means no wheels (not checked).
  double wheel_arm = 0.0;       //!< [m]: lx + ly (mecanum) or track / 2 (differential)
  double wheel_radius = 0.0;    //!< [m]
  double max_wheel_speed = std::numeric_limits<double>::infinity();  //!< [rad/s]
};

// clang-format off
//! The fields of RunMetrics, declared once: X(type, name, initial value, doc). They generate the
//! struct and its Python dict (bindings/wrap_simulate.cpp). NaN marks "never" (a time) or "no
//! value" (no row, no bounds).
#define SAFETRACK_RUN_METRICS_FIELDS(X)                                                           \
  X(std::vector<double>, min_distance, {}, "per obstacle: min true |p - p_o| [m]")                \
  X(std::vector<double>, first_unsafe, {}, "per obstacle: first t with |p - p_o| < R_o + rho_o") \
  X(std::vector<double>, first_collision, {}, "per obstacle: first t with |p - p_o| < R_o")      \
  X(double, e1_margin, NAN, "1 - max |q| of the true e1 (NaN rows skipped)")                      \
  X(double, e2_margin, NAN, "1 - max |q| of the true e2 (NaN rows skipped)")                      \
  X(double, e1_margin_measured, NAN, "the same for the measured e1")                              \
  X(double, e2_margin_measured, NAN, "the same for the measured e2")                              \
  X(double, first_funnel_exit, NAN, "first t with |q| >= 1 for e1 or e2 (true errors)")          \
  X(bool, funnel_exit_measured, false, "|q| >= 1 at some row (measured errors)")                  \
  X(std::size_t, infeasible_steps, 0, "rows with status::filter_infeasible")                      \
  X(std::size_t, filter_active_steps, 0, "rows with status::filter_active")                       \
  X(double, first_infeasible, NAN, "first t with status::filter_infeasible")                      \
  X(double, u_abs_max, NAN, "max |u| [m/s]")                                                      \
  X(double, w_abs_max, NAN, "max |w| [rad/s]")                                                    \
  X(double, wheel_speed_max, NAN, "max wheel speed [rad/s] (with wheels)")                        \
  X(double, first_limits, NAN, "first t over a limit or with a non-finite command")               \
  X(double, mean_e1, NAN, "mean |e1| over t >= transient [m]")                                    \
  X(double, peak_e1, NAN, "max e1 over t >= transient [m]")                                       \
  X(double, lag_time, NAN, "(rows with e1 > lag_e1, filter inactive) * dt [s]")                   \
  X(double, lag_unforced_time, NAN,                                                               \
    "(rows with e1 > lag_e1 + the reference's depth in a safe disc, filter inactive) * dt [s]")  \
  X(double, lag_nominal_time, NAN,                                                                \
    "(rows with e1 > lag_e1, neither filter_active nor escape: the nominal command) * dt [s]")   \
  X(double, final_e1, NAN, "e1 of the last row [m]")
// clang-format on

//! The figures of one run (SAFETRACK_RUN_METRICS_FIELDS).
struct RunMetrics {
#define SAFETRACK_RUN_METRICS_MEMBER_(type, name, init, doc) type name = init;
  SAFETRACK_RUN_METRICS_FIELDS(SAFETRACK_RUN_METRICS_MEMBER_)
#undef SAFETRACK_RUN_METRICS_MEMBER_
};

namespace detail {

//! |q| of eq. (6)'s normalised error, q = (2 e - (upper + lower)) / (upper - lower): 0 at the
//! band's centre, 1 on a bound (NaN without bounds).
inline double abs_q(double e, double lower, double upper) {
  return std::abs((2.0 * e - (upper + lower)) / (upper - lower));
}

//! Running max that skips NaN (numpy's fmax.reduce): NaN only while every value was NaN.
inline double max_skip_nan(double acc, double v) {
  return std::isnan(acc) ? v : (v > acc ? v : acc);
}

//! Running max that propagates NaN (numpy's max): start from -inf.
inline double max_keep_nan(double acc, double v) {
  return (std::isnan(acc) || std::isnan(v)) ? std::numeric_limits<double>::quiet_NaN()
                                            : (v > acc ? v : acc);
}

//! Running min that propagates NaN (numpy's min): start from +inf.
inline double min_keep_nan(double acc, double v) {
  return (std::isnan(acc) || std::isnan(v)) ? std::numeric_limits<double>::quiet_NaN()
                                            : (v < acc ? v : acc);
}

}  // namespace detail

//! One step of a run as the metrics see it: the values of the step record's columns of the
//! same names (simulator.hpp, SAFETRACK_STEP_COLUMNS), e1/e2 the true errors.
struct MetricsRow {
  double t = 0.0;                    //!< [s]
  double x = 0.0, y = 0.0;           //!< true position [m]
  double e1 = 0.0, e2 = 0.0;         //!< true errors [m], [rad]
  double phi_d = 0.0;                //!< true desired heading [rad]: p_d = p + e1 (cos, sin)(phi_d)
  double e1_lower = 0.0, e1_upper = 0.0;  //!< flexible e1 band, eq. (4) [m]
  double e2_lower = 0.0, e2_upper = 0.0;  //!< flexible e2 band, eq. (4) [rad]
  double e1_measured = 0.0, e2_measured = 0.0;  //!< the errors the controller saw
  std::uint32_t status = 0;          //!< status bits of the step
  double u = 0.0, w = 0.0;           //!< applied command [m/s], [rad/s]
};

//! std::invalid_argument naming the field, its value and the allowed range.
inline void validate(const RunMetricsOptions& o) {
  detail::require(o.u_max > 0.0, "u_max", o.u_max, "(0, inf]");
  detail::require(o.w_max > 0.0, "w_max", o.w_max, "(0, inf]");
  detail::require(std::isfinite(o.limit_rtol) && o.limit_rtol >= 0.0, "limit_rtol",
                  o.limit_rtol, "[0, inf)");
  detail::require(std::isfinite(o.transient), "transient", o.transient, "(-inf, inf)");
  detail::require(std::isfinite(o.lag_e1), "lag_e1", o.lag_e1, "(-inf, inf)");
  detail::require(std::isfinite(o.wheel_arm) && o.wheel_arm >= 0.0, "wheel_arm", o.wheel_arm,
                  "[0, inf)");
  detail::require(std::isfinite(o.wheel_radius) && o.wheel_radius >= 0.0, "wheel_radius",
                  o.wheel_radius, "[0, inf)");
  detail::require(o.max_wheel_speed > 0.0, "max_wheel_speed", o.max_wheel_speed, "(0, inf]");
}

//! The metrics reduced one row at a time, so that simulate() can measure a run without
//! recording it (SimulationOptions::run_metrics). Feeding it every row of a record gives
//! run_metrics() of that record bit for bit (the same operations in the same order).
//! Allocates at construction only.
class RunMetricsAccumulator {
 public:
  RunMetricsAccumulator(const std::vector<Obstacle>& obstacles, const RunMetricsOptions& o)
      : obstacles_(obstacles), o_(o) {
    const std::size_t m = obstacles_.size();
    out_.min_distance.assign(m, kNaN);
    out_.first_unsafe.assign(m, kNaN);
    out_.first_collision.assign(m, kNaN);
    min_d2_.assign(m, kInf);
    wheels_ = o.wheel_radius > 0.0;
    u_lim_ = o.u_max * (1.0 + o.limit_rtol);
    w_lim_ = o.w_max * (1.0 + o.limit_rtol);
    wheel_lim_ = o.max_wheel_speed * (1.0 + o.limit_rtol);
  }

  void add(const MetricsRow& r) {
    const double t = r.t;
    if (n_ == 0) t_first_ = t;
    if (n_ == 1) t_second_ = t;
    ++n_;
    for (std::size_t k = 0; k < obstacles_.size(); ++k) {
      const Vec2 c = obstacles_[k].position_at(t);
      const double dx = r.x - c.x(), dy = r.y - c.y();
      const double d2 = dx * dx + dy * dy;
      min_d2_[k] = detail::min_keep_nan(min_d2_[k], d2);
      const double safe = obstacles_[k].radius + obstacles_[k].margin;
      if (std::isnan(out_.first_unsafe[k]) && d2 < safe * safe) out_.first_unsafe[k] = t;
      const double rad = obstacles_[k].radius;
      if (std::isnan(out_.first_collision[k]) && d2 < rad * rad) out_.first_collision[k] = t;
    }
    const double a1 = detail::abs_q(r.e1, r.e1_lower, r.e1_upper);
    const double a2 = detail::abs_q(r.e2, r.e2_lower, r.e2_upper);
    const double a1m = detail::abs_q(r.e1_measured, r.e1_lower, r.e1_upper);
    const double a2m = detail::abs_q(r.e2_measured, r.e2_lower, r.e2_upper);
    q1_ = detail::max_skip_nan(q1_, a1);
    q2_ = detail::max_skip_nan(q2_, a2);
    q1m_ = detail::max_skip_nan(q1m_, a1m);
    q2m_ = detail::max_skip_nan(q2m_, a2m);
    if (std::isnan(out_.first_funnel_exit) && (a1 >= 1.0 || a2 >= 1.0)) out_.first_funnel_exit = t;
    if (a1m >= 1.0 || a2m >= 1.0) out_.funnel_exit_measured = true;

    // The reference's depth inside the deepest safe disc, max_o (R_o + rho_o - |p_d - p_o|)
    // (0 outside every disc): h >= 0 keeps the robot outside, so e1 >= depth is forced by
    // safety (only needed for the lag rows below).
    double depth = 0.0;
    if (t >= o_.transient && r.e1 > o_.lag_e1) {
      const double xd = r.x + r.e1 * std::cos(r.phi_d), yd = r.y + r.e1 * std::sin(r.phi_d);
      for (std::size_t k = 0; k < obstacles_.size(); ++k) {
        const Vec2 c = obstacles_[k].position_at(t);
        const double dist = std::hypot(xd - c.x(), yd - c.y());
        depth = std::max(depth, obstacles_[k].radius + obstacles_[k].margin - dist);
      }
    }

    const std::uint32_t s = r.status;
    if (s & status::filter_infeasible) {
      if (out_.infeasible_steps++ == 0) out_.first_infeasible = t;
    }
    const bool active = (s & status::filter_active) != 0;
    out_.filter_active_steps += active;

    const double au = std::abs(r.u), aw = std::abs(r.w);
    u_abs_ = detail::max_keep_nan(u_abs_, au);
    w_abs_ = detail::max_keep_nan(w_abs_, aw);
    bool over = au > u_lim_ || aw > w_lim_ || !std::isfinite(r.u) || !std::isfinite(r.w);
    if (wheels_) {
      const double ws = (au + o_.wheel_arm * aw) / o_.wheel_radius;
      wheel_ = detail::max_keep_nan(wheel_, ws);
      over = over || ws > wheel_lim_;
    }
    if (over && std::isnan(out_.first_limits)) out_.first_limits = t;

    if (t >= o_.transient) {
      sum_e1_ += std::abs(r.e1);
      peak_ = detail::max_keep_nan(peak_, r.e1);
      ++n_after_;
      n_lag_ += (r.e1 > o_.lag_e1 && !active);
      n_lag_unforced_ += (r.e1 > o_.lag_e1 + depth && !active);
      n_lag_nominal_ += (r.e1 > o_.lag_e1 && (s & (status::filter_active | status::escape)) == 0);
    }
    last_e1_ = r.e1;
  }

  std::size_t rows() const { return n_; }

  //! The metrics of the rows added so far.
  RunMetrics result() const {
    RunMetrics out = out_;
    const std::size_t n = n_;
    for (std::size_t k = 0; k < obstacles_.size() && n > 0; ++k)
      out.min_distance[k] = std::sqrt(min_d2_[k]);
    out.e1_margin = 1.0 - q1_;
    out.e2_margin = 1.0 - q2_;
    out.e1_margin_measured = 1.0 - q1m_;
    out.e2_margin_measured = 1.0 - q2m_;
    if (n > 0) {
      out.u_abs_max = u_abs_;
      out.w_abs_max = w_abs_;
      if (wheels_) out.wheel_speed_max = wheel_;
    }
    if (n_after_ > 0) {
      out.mean_e1 = sum_e1_ / static_cast<double>(n_after_);
      out.peak_e1 = peak_;
      const double dt = n > 1 ? t_second_ - t_first_ : 0.0;  // the rows' spacing
      out.lag_time = static_cast<double>(n_lag_) * dt;
      out.lag_unforced_time = static_cast<double>(n_lag_unforced_) * dt;
      out.lag_nominal_time = static_cast<double>(n_lag_nominal_) * dt;
    }
    if (n > 0) out.final_e1 = last_e1_;
    return out;
  }

 private:
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<Obstacle> obstacles_;
  RunMetricsOptions o_;
  RunMetrics out_;
  std::vector<double> min_d2_;
  double q1_ = kNaN, q2_ = kNaN, q1m_ = kNaN, q2m_ = kNaN;
  double u_abs_ = -kInf, w_abs_ = -kInf, wheel_ = -kInf, peak_ = -kInf;
  bool wheels_ = false;
  double u_lim_ = kInf, w_lim_ = kInf, wheel_lim_ = kInf;
  double sum_e1_ = 0.0, t_first_ = 0.0, t_second_ = 0.0, last_e1_ = kNaN;
  std::size_t n_ = 0, n_after_ = 0, n_lag_ = 0, n_lag_unforced_ = 0,
              n_lag_nominal_ = 0;
};

//! The metrics of `r` (recorded at every step: a SimulationResult, or any type with its
//! columns t, x, y, e1, e2, phi_d, e1_lower, e1_upper, e2_lower, e2_upper, e1_measured, e2_measured,
//! status, u, w) for the obstacles it was simulated with.
template <class Record>
RunMetrics run_metrics(const Record& r, const std::vector<Obstacle>& obstacles,
                       const RunMetricsOptions& o = {}) {
  RunMetricsAccumulator acc(obstacles, o);
  for (std::size_t i = 0; i < r.t.size(); ++i) {
    MetricsRow row;
    row.t = r.t[i];
    row.x = r.x[i];
    row.y = r.y[i];
    row.e1 = r.e1[i];
    row.e2 = r.e2[i];
    row.phi_d = r.phi_d[i];
    row.e1_lower = r.e1_lower[i];
    row.e1_upper = r.e1_upper[i];
    row.e2_lower = r.e2_lower[i];
    row.e2_upper = r.e2_upper[i];
    row.e1_measured = r.e1_measured[i];
    row.e2_measured = r.e2_measured[i];
    row.status = r.status[i];
    row.u = r.u[i];
    row.w = r.w[i];
    acc.add(row);
  }
  return acc.result();
}

}  // namespace safetrack
