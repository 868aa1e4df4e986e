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
#include "safetrack/obstacle.hpp"
#include "safetrack/sensing.hpp"
#include "safetrack/trajectory.hpp"
#include "safetrack/unicycle.hpp"

namespace safetrack {

enum class Integrator { rk4, exact };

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
};

//! Recorded signals; row k is the state at t[k] and the command held on [t[k], t[k] + dt).
//! Per-obstacle signals are row-major n_rows x n_obstacles.
struct SimulationResult {
  std::size_t n_obstacles = 0;
  std::vector<double> t, x, y, phi, e1, e2, phi_d;
  std::vector<double> e1_upper, e1_lower, e2_upper, e2_lower;  //!< flexible: ebar_r, -ebar_l
  std::vector<double> e1_upper_inflexible, e1_lower_inflexible;  //!< e_r, -e_l (eq. 3)
  std::vector<double> e2_upper_inflexible, e2_lower_inflexible;
  std::vector<double> eta_1r, eta_1l, eta_2r, eta_2l, zeta_1, zeta_2, tau;
  std::vector<double> u_star, w_star, w_opt, u, w;
  //! The pose and errors the controller saw (= x, y, phi, e1, e2 without a sensor).
  std::vector<double> x_measured, y_measured, phi_measured, e1_measured, e2_measured;
  std::vector<std::uint32_t> status;
  std::vector<double> h, distance, cbf_a, cbf_b;  //!< per obstacle
  std::vector<std::uint8_t> active;               //!< per obstacle
  bool completed = false;             //!< reached t_final without a stop_on status
  std::uint32_t failure_status = 0;   //!< status of the stopping step (0 when completed)
  double failure_time = 0.0;          //!< [s], t of the stopping step
  Pose final_pose;                    //!< pose at the end of the run
  ResetReport reset_report;
  std::size_t steps = 0;              //!< control steps taken

  std::size_t rows() const { return t.size(); }

  void reserve(std::size_t n, std::size_t m) {
    for (auto* v : scalar_columns()) v->reserve(n);
    status.reserve(n);
    for (auto* v : {&h, &distance, &cbf_a, &cbf_b}) v->reserve(n * m);
    active.reserve(n * m);
  }

  std::vector<std::vector<double>*> scalar_columns() {
    return {&t, &x, &y, &phi, &e1, &e2, &phi_d, &e1_upper, &e1_lower, &e2_upper, &e2_lower,
            &e1_upper_inflexible, &e1_lower_inflexible, &e2_upper_inflexible,
            &e2_lower_inflexible, &eta_1r, &eta_1l, &eta_2r, &eta_2l, &zeta_1, &zeta_2, &tau,
            &u_star, &w_star, &w_opt, &u, &w,
            &x_measured, &y_measured, &phi_measured, &e1_measured, &e2_measured};
  }

  //! `p` the true pose, `seen` the pose the controller saw; `truth` the true errors when they
  //! differ from the controller's (a sensor), else null.
  void record(const Pose& p, const Diagnostics& d, const Pose& seen = {},
              const TrackingErrors* truth = nullptr) {
    t.push_back(d.t);
    x.push_back(p.x);
    y.push_back(p.y);
    phi.push_back(p.phi);
    e1.push_back(truth ? truth->e1 : d.err[0].e);
    e2.push_back(truth ? truth->e2 : d.err[1].e);
    phi_d.push_back(truth ? truth->phi_d : d.phi_d);
    x_measured.push_back(truth ? seen.x : p.x);
    y_measured.push_back(truth ? seen.y : p.y);
    phi_measured.push_back(truth ? seen.phi : p.phi);
    e1_measured.push_back(d.err[0].e);
    e2_measured.push_back(d.err[1].e);
    e1_upper.push_back(d.err[0].ebar_r);
    e1_lower.push_back(-d.err[0].ebar_l);
    e2_upper.push_back(d.err[1].ebar_r);
    e2_lower.push_back(-d.err[1].ebar_l);
    e1_upper_inflexible.push_back(d.err[0].inflexible.e_r);
    e1_lower_inflexible.push_back(-d.err[0].inflexible.e_l);
    e2_upper_inflexible.push_back(d.err[1].inflexible.e_r);
    e2_lower_inflexible.push_back(-d.err[1].inflexible.e_l);
    eta_1r.push_back(d.err[0].eta_r);
    eta_1l.push_back(d.err[0].eta_l);
    eta_2r.push_back(d.err[1].eta_r);
    eta_2l.push_back(d.err[1].eta_l);
    zeta_1.push_back(d.err[0].transform.zeta);
    zeta_2.push_back(d.err[1].transform.zeta);
    tau.push_back(d.tau);
    u_star.push_back(d.u_star);
    w_star.push_back(d.w_star);
    w_opt.push_back(d.w_opt);
    u.push_back(d.u);
    w.push_back(d.w);
    status.push_back(d.status);
    for (std::size_t k = 0; k < n_obstacles; ++k) {
      const bool have = k < d.n_obstacles;  // zero-command steps fill no rows
      h.push_back(have ? d.h[k] : std::nan(""));
      distance.push_back(have ? d.distance[k] : std::nan(""));
      cbf_a.push_back(have ? d.a[k] : std::nan(""));
      cbf_b.push_back(have ? d.b[k] : std::nan(""));
      active.push_back(have ? d.active[k] : 0);
    }
  }
};

inline void validate(const SimulationOptions& o) {
  detail::require(std::isfinite(o.t0), "t0", o.t0, "(-inf, inf)");
  detail::require(std::isfinite(o.t_final) && o.t_final > o.t0, "t_final", o.t_final,
                  ("(t0 = " + detail::fmt(o.t0) + ", inf)").c_str());
  detail::require(detail::finite_pos(o.dt), "dt", o.dt, "(0, inf)");
  detail::require(o.substeps >= 1 && o.substeps <= 100000, "substeps", o.substeps, "[1, 100000]");
  detail::require(o.record_every >= 1, "record_every", static_cast<double>(o.record_every),
                  "[1, inf)");
  if (o.sensing) validate(*o.sensing);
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
  const double h = opt.dt / opt.substeps;
  for (std::size_t k = 0; k < steps; ++k) {
    const double t = opt.t0 + static_cast<double>(k) * opt.dt;
    move_obstacles(t);
    // With a sensor the controller sees `seen`; the record keeps the true pose and errors.
    if (sensor && k > 0) seen = sensor->measure(pose);
    const ReferenceSample ref = reference.sample(t);
    const Command c = ctrl.step(t, sensor ? seen : pose, ref, now, opt.dt);
    const bool stop = (c.status & opt.stop_on) != 0;
    if (k % opt.record_every == 0 || stop) {
      const Diagnostics& d = ctrl.diagnostics();
      if (!sensor) {
        res.record(pose, d);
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
        res.record(pose, d, seen, &truth);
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
  return res;
}

}  // namespace safetrack
