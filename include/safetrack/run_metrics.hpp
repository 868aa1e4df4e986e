#pragma once
//! \file run_metrics.hpp
//! Per-run safety, funnel, command and tracking figures recomputed from a run's recorded time
//! series (SimulationResult), in one pass over the rows: the numeric kernel of the campaign
//! metrics (python/safetrack/campaign/metrics.py assembles them into a run's row; the
//! definitions are in docs/campaigns.md, "Metrics"). Not real-time code: it allocates the
//! per-obstacle vectors.
//!
//! Safety is judged on the TRUE pose (columns x, y) against the obstacles' true centres
//! (constant velocity: position + velocity t), never on the controller's own distance column;
//! the funnels on the true errors (e1, e2) and on the measured ones (e1_measured, e2_measured,
//! equal to the true ones without a sensor), both against the flexible bounds.

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "safetrack/obstacle.hpp"
#include "safetrack/simulator.hpp"
#include "safetrack/status.hpp"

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

//! NaN marks "never" (a time) or "no value" (no row, no bounds).
struct RunMetrics {
  std::vector<double> min_distance;     //!< per obstacle: min true |p - p_o| [m]
  std::vector<double> first_unsafe;     //!< per obstacle: first t with |p - p_o| < R_o + rho_o
  std::vector<double> first_collision;  //!< per obstacle: first t with |p - p_o| < R_o
  double e1_margin = NAN, e2_margin = NAN;  //!< 1 - max |q| (true errors; NaN rows skipped)
  double e1_margin_measured = NAN, e2_margin_measured = NAN;  //!< the same, measured errors
  double first_funnel_exit = NAN;       //!< first t with |q| >= 1 for e1 or e2 (true errors)
  bool funnel_exit_measured = false;    //!< |q| >= 1 at some row (measured errors)
  std::size_t infeasible_steps = 0;     //!< rows with status::filter_infeasible
  std::size_t filter_active_steps = 0;  //!< rows with status::filter_active
  double first_infeasible = NAN;
  double u_abs_max = NAN, w_abs_max = NAN, wheel_speed_max = NAN;
  double first_limits = NAN;            //!< first t over a limit or with a non-finite command
  double mean_e1 = NAN;                 //!< mean |e1| over t >= transient [m]
  double peak_e1 = NAN;                 //!< max e1 over t >= transient [m]
  double lag_time = NAN;                //!< (rows with e1 > lag_e1, filter inactive) * dt [s]
  double final_e1 = NAN;                //!< e1 of the last row [m]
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

//! The metrics of `r` (recorded at every step) for the obstacles it was simulated with.
inline RunMetrics run_metrics(const SimulationResult& r, const std::vector<Obstacle>& obstacles,
                              const RunMetricsOptions& o = {}) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = r.rows(), m = obstacles.size();
  RunMetrics out;
  out.min_distance.assign(m, nan);
  out.first_unsafe.assign(m, nan);
  out.first_collision.assign(m, nan);
  std::vector<double> min_d2(m, std::numeric_limits<double>::infinity());
  double q1 = nan, q2 = nan, q1m = nan, q2m = nan;
  const double inf = std::numeric_limits<double>::infinity();
  double u_abs = -inf, w_abs = -inf, wheel = -inf, peak = -inf;
  const bool wheels = o.wheel_radius > 0.0;
  const double u_lim = o.u_max * (1.0 + o.limit_rtol), w_lim = o.w_max * (1.0 + o.limit_rtol);
  const double wheel_lim = o.max_wheel_speed * (1.0 + o.limit_rtol);
  double sum_e1 = 0.0;
  std::size_t n_after = 0, n_lag = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = r.t[i];
    for (std::size_t k = 0; k < m; ++k) {
      const Vec2 c = obstacles[k].position_at(t);
      const double dx = r.x[i] - c.x(), dy = r.y[i] - c.y();
      const double d2 = dx * dx + dy * dy;
      min_d2[k] = detail::min_keep_nan(min_d2[k], d2);
      const double safe = obstacles[k].radius + obstacles[k].margin;
      if (std::isnan(out.first_unsafe[k]) && d2 < safe * safe) out.first_unsafe[k] = t;
      const double rad = obstacles[k].radius;
      if (std::isnan(out.first_collision[k]) && d2 < rad * rad) out.first_collision[k] = t;
    }
    const double a1 = detail::abs_q(r.e1[i], r.e1_lower[i], r.e1_upper[i]);
    const double a2 = detail::abs_q(r.e2[i], r.e2_lower[i], r.e2_upper[i]);
    const double a1m = detail::abs_q(r.e1_measured[i], r.e1_lower[i], r.e1_upper[i]);
    const double a2m = detail::abs_q(r.e2_measured[i], r.e2_lower[i], r.e2_upper[i]);
    q1 = detail::max_skip_nan(q1, a1);
    q2 = detail::max_skip_nan(q2, a2);
    q1m = detail::max_skip_nan(q1m, a1m);
    q2m = detail::max_skip_nan(q2m, a2m);
    if (std::isnan(out.first_funnel_exit) && (a1 >= 1.0 || a2 >= 1.0)) out.first_funnel_exit = t;
    if (a1m >= 1.0 || a2m >= 1.0) out.funnel_exit_measured = true;

    const std::uint32_t s = r.status[i];
    if (s & status::filter_infeasible) {
      if (out.infeasible_steps++ == 0) out.first_infeasible = t;
    }
    const bool active = (s & status::filter_active) != 0;
    out.filter_active_steps += active;

    const double u = r.u[i], w = r.w[i];
    const double au = std::abs(u), aw = std::abs(w);
    u_abs = detail::max_keep_nan(u_abs, au);
    w_abs = detail::max_keep_nan(w_abs, aw);
    bool over = au > u_lim || aw > w_lim || !std::isfinite(u) || !std::isfinite(w);
    if (wheels) {
      const double ws = (au + o.wheel_arm * aw) / o.wheel_radius;
      wheel = detail::max_keep_nan(wheel, ws);
      over = over || ws > wheel_lim;
    }
    if (over && std::isnan(out.first_limits)) out.first_limits = t;

    if (t >= o.transient) {
      const double e1 = r.e1[i];
      sum_e1 += std::abs(e1);
      peak = detail::max_keep_nan(peak, e1);
      ++n_after;
      n_lag += (e1 > o.lag_e1 && !active);
    }
  }
  for (std::size_t k = 0; k < m && n > 0; ++k) out.min_distance[k] = std::sqrt(min_d2[k]);
  out.e1_margin = 1.0 - q1;
  out.e2_margin = 1.0 - q2;
  out.e1_margin_measured = 1.0 - q1m;
  out.e2_margin_measured = 1.0 - q2m;
  if (n > 0) {
    out.u_abs_max = u_abs;
    out.w_abs_max = w_abs;
    if (wheels) out.wheel_speed_max = wheel;
  }
  if (n_after > 0) {
    out.mean_e1 = sum_e1 / static_cast<double>(n_after);
    out.peak_e1 = peak;
    const double dt = n > 1 ? r.t[1] - r.t[0] : 0.0;
    out.lag_time = static_cast<double>(n_lag) * dt;
  }
  if (n > 0) out.final_e1 = r.e1[n - 1];
  return out;
}

}  // namespace safetrack
