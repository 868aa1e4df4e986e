#pragma once
//! \file simulator.hpp
//! Closed-loop simulation: the Controller sampled as a zero-order hold at dt, the unicycle (1)
//! integrated over each hold by RK4 (or the exact arc), constant-velocity obstacles, every
//! diagnostic signal recorded per step. Not real-time code: it allocates its records up front.

#include <cmath>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "safetrack/controller.hpp"
#include "safetrack/enums.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/run_metrics.hpp"
#include "safetrack/sensing.hpp"
#include "safetrack/trajectory.hpp"
#include "safetrack/unicycle.hpp"

namespace safetrack {

struct SimulationOptions {
  double t0 = 0.0;        //!< start time [s]
  double t_final = 300.0; //!< end time [s], > t0
  double dt = 1e-3;       //!< control period (zero-order hold) [s], > 0
  Integrator integrator = Integrator::rk4;
  int substeps = 1;       //!< plant integration steps per hold, in [1, 100000]
  std::size_t record_every = 1;  //!< record every n-th step, >= 1
  //! Stop at the first step whose status has any of these bits (failure recorded).
  std::uint32_t stop_on = status::zero_command | status::bound_violation | status::e2_singular |
                          status::e1_floor;
  //! Pose sensor (sensing.hpp): the controller sees its measurements; none (or one without
  //! noise, delay and drops) = the true pose, bit for bit as without a sensor.
  std::optional<SensorParams> sensing;
  //! Reduce the run's metrics (run_metrics.hpp) at every step, whatever record_every is: a run
  //! measured without being recorded (SimulationResult::run_metrics; bit-identical to
  //! run_metrics() of the same run recorded at every step).
  std::optional<RunMetricsOptions> run_metrics;
};

// clang-format off
//! The step record, declared once: X(name, value, unit, doc), the value an expression of the
//! true pose p, the Diagnostics d of the step, the pose `seen` by the controller and the true
//! errors `truth` (both only with a sensor: truth is null without one). It generates
//! SimulationResult's columns and record(), the Python views (SimulationResult,
//! Diagnostics.record(), the continuous-time result) and the CSV columns; one spelling per
//! signal everywhere.
#define SAFETRACK_STEP_COLUMNS(X)                                                              \
  X(t, d.t, "s", "time of the step")                                                           \
  X(x, p.x, "m", "x")                                                                          \
  X(y, p.y, "m", "y")                                                                          \
  X(phi, p.phi, "rad", "heading (not wrapped)")                                                \
  X(e1, (truth ? truth->e1 : d.err[0].e), "m", "distance error e1, eq. (2) (true)")           \
  X(e2, (truth ? truth->e2 : d.err[1].e), "rad", "heading error e2, eq. (2) (true)")           \
  X(phi_d, (truth ? truth->phi_d : d.phi_d), "rad", "desired heading (true)")                  \
  X(e1_upper, d.err[0].ebar_r, "m", "flexible upper bound ebar_1r, eq. (4)")                    \
  X(e1_lower, -d.err[0].ebar_l, "m", "flexible lower bound -ebar_1l, eq. (4)")                  \
  X(e2_upper, d.err[1].ebar_r, "rad", "flexible upper bound ebar_2r, eq. (4)")                  \
  X(e2_lower, -d.err[1].ebar_l, "rad", "flexible lower bound -ebar_2l, eq. (4)")                \
  X(e1_upper_inflexible, d.err[0].inflexible.e_r, "m", "inflexible upper bound e_1r, eq. (3)")  \
  X(e1_lower_inflexible, -d.err[0].inflexible.e_l, "m",                                        \
    "inflexible lower bound -e_1l, eq. (3)")                                                   \
  X(e2_upper_inflexible, d.err[1].inflexible.e_r, "rad",                                       \
    "inflexible upper bound e_2r, eq. (3)")                                                    \
  X(e2_lower_inflexible, -d.err[1].inflexible.e_l, "rad",                                      \
    "inflexible lower bound -e_2l, eq. (3)")                                                   \
  X(eta_1r, d.err[0].eta_r, "m", "auxiliary state eta_1r, eq. (7)")                             \
  X(eta_1l, d.err[0].eta_l, "m", "auxiliary state eta_1l, eq. (7)")                             \
  X(eta_2r, d.err[1].eta_r, "rad", "auxiliary state eta_2r, eq. (7)")                           \
  X(eta_2l, d.err[1].eta_l, "rad", "auxiliary state eta_2l, eq. (7)")                           \
  X(zeta_1, d.err[0].transform.zeta, "-", "transformed error zeta_1, eq. (6)")                  \
  X(zeta_2, d.err[1].transform.zeta, "-", "transformed error zeta_2, eq. (6)")                  \
  X(tau, d.tau, "-", "combined obstacle input tau, eq. (7)")                                   \
  X(u_star, d.u_star, "m/s", "u* of eq. (8)")                                                  \
  X(w_star, d.w_star, "rad/s", "w* of eq. (8)")                                                \
  X(w_opt, d.w_opt, "rad/s", "filtered w of QP (11)")                                          \
  X(u, d.u, "m/s", "applied surge speed")                                                      \
  X(w, d.w, "rad/s", "applied angular speed")                                                 \
  X(x_measured, (truth ? seen.x : p.x), "m", "x the controller saw (sensing)")                \
  X(y_measured, (truth ? seen.y : p.y), "m", "y the controller saw (sensing)")                \
  X(phi_measured, (truth ? seen.phi : p.phi), "rad", "heading the controller saw")             \
  X(e1_measured, d.err[0].e, "m", "e1 the controller saw")                                     \
  X(e2_measured, d.err[1].e, "rad", "e2 the controller saw")

//! Per-obstacle columns of the step record: X(name, value for obstacle k, unit, doc).
#define SAFETRACK_OBSTACLE_COLUMNS(X)                                                          \
  X(h, d.h[k], "m^2", "h_o of eq. (9)")                                                        \
  X(distance, d.distance[k], "m", "d_o")                                                       \
  X(cbf_a, d.a[k], "m^2", "A_o of (11)")                                                       \
  X(cbf_b, d.b[k], "m^2/s", "b_o of (11)")
// clang-format on

//! Recorded signals; row k is the state at t[k] and the command held on [t[k], t[k] + dt).
//! Per-obstacle signals are row-major n_rows x n_obstacles. The columns are
//! SAFETRACK_STEP_COLUMNS and SAFETRACK_OBSTACLE_COLUMNS, plus status and active.
struct SimulationResult {
  std::size_t n_obstacles = 0;
#define SAFETRACK_COLUMN_MEMBER_(name, value, unit, doc) std::vector<double> name;
  SAFETRACK_STEP_COLUMNS(SAFETRACK_COLUMN_MEMBER_)
  SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_COLUMN_MEMBER_)
#undef SAFETRACK_COLUMN_MEMBER_
  std::vector<std::uint32_t> status;  //!< status bits of each step
  std::vector<std::uint8_t> active;   //!< per obstacle: CBF row binding at the applied w
  bool completed = false;             //!< reached t_final without a stop_on status
  std::uint32_t failure_status = 0;   //!< status of the stopping step (0 when completed)
  double failure_time = 0.0;          //!< [s], t of the stopping step
  Pose final_pose;                    //!< pose at the end of the run
  ResetReport reset_report;
  std::size_t steps = 0;              //!< control steps taken
  //! The metrics of every step (SimulationOptions::run_metrics), else none.
  std::optional<RunMetrics> run_metrics;

  std::size_t rows() const { return t.size(); }

  void reserve(std::size_t n, std::size_t m) {
    for (auto* v : scalar_columns()) v->reserve(n);
    status.reserve(n);
    for (auto* v : obstacle_columns()) v->reserve(n * m);
    active.reserve(n * m);
  }

  std::vector<std::vector<double>*> scalar_columns() {
#define SAFETRACK_COLUMN_PTR_(name, value, unit, doc) &name,
    return {SAFETRACK_STEP_COLUMNS(SAFETRACK_COLUMN_PTR_)};
  }
  std::vector<std::vector<double>*> obstacle_columns() {
    return {SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_COLUMN_PTR_)};
#undef SAFETRACK_COLUMN_PTR_
  }

  //! Append the row of one step: `p` the true pose, `d` the controller's diagnostics, `seen` the
  //! pose the controller saw; `truth` the true errors when they differ from the controller's (a
  //! sensor), else null.
  void record(const Pose& p, const Diagnostics& d, const Pose& seen = {},
              const TrackingErrors* truth = nullptr) {
#define SAFETRACK_COLUMN_PUSH_(name, value, unit, doc) name.push_back(value);
    SAFETRACK_STEP_COLUMNS(SAFETRACK_COLUMN_PUSH_)
    status.push_back(d.status);
    for (std::size_t k = 0; k < n_obstacles; ++k) {
      if (k < d.n_obstacles) {
        SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_COLUMN_PUSH_)
        active.push_back(d.active[k]);
      } else {  // zero-command steps fill no rows
#define SAFETRACK_COLUMN_NAN_(name, value, unit, doc) name.push_back(std::nan(""));
        SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_COLUMN_NAN_)
#undef SAFETRACK_COLUMN_NAN_
        active.push_back(0);
      }
    }
#undef SAFETRACK_COLUMN_PUSH_
  }
};

//! One step-record column of SimulationResult: name, member, unit, doc.
struct ColumnInfo {
  const char* name;
  std::vector<double> SimulationResult::*member;
  const char* unit;
  const char* doc;
};
#define SAFETRACK_COLUMN_INFO_(name, value, unit, doc) ColumnInfo{#name, &SimulationResult::name, unit, doc},
//! SAFETRACK_STEP_COLUMNS as a table (in order).
inline constexpr ColumnInfo kStepColumns[] = {SAFETRACK_STEP_COLUMNS(SAFETRACK_COLUMN_INFO_)};
//! SAFETRACK_OBSTACLE_COLUMNS as a table (in order).
inline constexpr ColumnInfo kObstacleColumns[] = {SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_COLUMN_INFO_)};
#undef SAFETRACK_COLUMN_INFO_

//! The metrics' view of one step: the same values as the record's columns of the same names
//! (SAFETRACK_STEP_COLUMNS) for the true pose p, the diagnostics d and the true errors `truth`
//! (null without a sensor).
inline MetricsRow metrics_row(const Pose& p, const Diagnostics& d, const TrackingErrors* truth) {
  MetricsRow r;
  r.t = d.t;
  r.x = p.x;
  r.y = p.y;
  r.e1 = truth ? truth->e1 : d.err[0].e;
  r.e2 = truth ? truth->e2 : d.err[1].e;
  r.phi_d = truth ? truth->phi_d : d.phi_d;
  r.e1_upper = d.err[0].ebar_r;
  r.e1_lower = -d.err[0].ebar_l;
  r.e2_upper = d.err[1].ebar_r;
  r.e2_lower = -d.err[1].ebar_l;
  r.e1_measured = d.err[0].e;
  r.e2_measured = d.err[1].e;
  r.status = d.status;
  r.u = d.u;
  r.w = d.w;
  return r;
}

inline void validate(const SimulationOptions& o) {
  detail::require(std::isfinite(o.t0), "t0", o.t0, "(-inf, inf)");
  detail::require(std::isfinite(o.t_final) && o.t_final > o.t0, "t_final", o.t_final,
                  ("(t0 = " + detail::fmt(o.t0) + ", inf)").c_str());
  detail::require(detail::finite_pos(o.dt), "dt", o.dt, "(0, inf)");
  detail::require(o.substeps >= 1 && o.substeps <= 100000, "substeps", o.substeps, "[1, 100000]");
  detail::require(o.record_every >= 1, "record_every", static_cast<double>(o.record_every),
                  "[1, inf)");
  if (o.sensing) validate(*o.sensing);
  if (o.run_metrics) validate(*o.run_metrics);
  if ((o.t_final - o.t0) / o.dt > 1e9)
    throw std::invalid_argument("(t_final - t0) / dt = " + detail::fmt((o.t_final - o.t0) / o.dt) +
                                " steps is out of range; allowed: [1, 1e9]");
}

//! Obstacles are constant-velocity: centre position + velocity * t (position is the centre at
//! t = 0). Throws std::invalid_argument for invalid parameters, options, obstacles, or an
//! initial state outside the funnels (see Controller::reset).
inline SimulationResult simulate(const ControllerParams& params, const Trajectory& reference,
                                 const std::vector<Obstacle>& obstacles, const Pose& initial,
                                 const SimulationOptions& opt = {}) {
  validate(opt);
  ControllerParams p = params;
  if (p.max_obstacles < obstacles.size()) p.max_obstacles = obstacles.size();
  Controller ctrl(p);
  for (std::size_t k = 0; k < obstacles.size(); ++k) {
    const std::string why = obstacle_error(obstacles[k]);
    if (!why.empty()) throw std::invalid_argument(why + " (obstacle " + std::to_string(k) + ")");
  }
  std::vector<Obstacle> now = obstacles;
  auto move_obstacles = [&](double t) {
    for (std::size_t k = 0; k < now.size(); ++k) now[k].position = obstacles[k].position_at(t);
  };
  SimulationResult res;
  res.n_obstacles = obstacles.size();
  const auto steps = static_cast<std::size_t>(std::llround((opt.t_final - opt.t0) / opt.dt));
  res.reserve(steps / opt.record_every + 1, obstacles.size());

  Pose pose = initial;
  move_obstacles(opt.t0);
  std::optional<SensorModel> sensor;
  Pose seen = pose;
  if (opt.sensing && !is_exact(*opt.sensing)) {  // an exact sensor is no sensor
    sensor.emplace(*opt.sensing);
    seen = sensor->measure(pose);  // frame 0: reset and the first step
  }
  res.reset_report = ctrl.reset(opt.t0, seen, reference.sample(opt.t0), now);
  res.completed = true;
  std::optional<RunMetricsAccumulator> metrics;
  if (opt.run_metrics) metrics.emplace(obstacles, *opt.run_metrics);
  const double h = opt.dt / opt.substeps;
  for (std::size_t k = 0; k < steps; ++k) {
    const double t = opt.t0 + static_cast<double>(k) * opt.dt;
    move_obstacles(t);
    // With a sensor the controller sees `seen`; the record keeps the true pose and errors.
    if (sensor && k > 0) seen = sensor->measure(pose);
    const ReferenceSample ref = reference.sample(t);
    const Command c = ctrl.step(t, sensor ? seen : pose, ref, now, opt.dt);
    const bool stop = (c.status & opt.stop_on) != 0;
    const bool recorded = k % opt.record_every == 0 || stop;
    if (recorded || metrics) {
      const Diagnostics& d = ctrl.diagnostics();
      if (!sensor) {
        if (recorded) res.record(pose, d);
        if (metrics) metrics->add(metrics_row(pose, d, nullptr));
      } else {
        // eq. (2) on the true pose (sqrt instead of the controller's hypot: no overflow at
        // simulated distances, and cheaper)
        TrackingErrors truth;
        truth.xe = ref.position.x() - pose.x;
        truth.ye = ref.position.y() - pose.y;
        truth.e1 = std::sqrt(truth.xe * truth.xe + truth.ye * truth.ye);
        // phi_d is undefined at the reference: the controller's held value there
        truth.phi_d = truth.e1 < p.e1_min ? d.phi_d : std::atan2(truth.ye, truth.xe);
        truth.e2 = wrap_angle(truth.phi_d - pose.phi);
        // The safe law's e2 is lifted (may exceed pi): the true e2 on the branch of the one
        // the controller saw, so that both are judged against the same band.
        if (p.method == Method::safe) truth.e2 = d.err[1].e + wrap_angle(truth.e2 - d.err[1].e);
        if (recorded) res.record(pose, d, seen, &truth);
        if (metrics) metrics->add(metrics_row(pose, d, &truth));
      }
    }
    res.steps = k + 1;
    if (stop) {
      res.completed = false;
      res.failure_status = c.status;
      res.failure_time = t;
      break;
    }
    for (int i = 0; i < opt.substeps; ++i) {
      pose = opt.integrator == Integrator::rk4 ? integrate_rk4(pose, c.u, c.w, h)
                                               : integrate_exact(pose, c.u, c.w, h);
    }
  }
  res.final_pose = pose;
  if (metrics) res.run_metrics = metrics->result();
  return res;
}

}  // namespace safetrack
