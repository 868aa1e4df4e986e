//! \file wrap_simulate.cpp
//! Closed-loop simulation (simulator.hpp) and its recorded signals as read-only numpy views.

#include <limits>

#include "common.hpp"

namespace safetrack_py {

namespace {

using safetrack::SimulationResult;
using DoubleColumn = std::vector<double> SimulationResult::*;
using safetrack::kObstacleColumns;
using safetrack::kStepColumns;

std::string column_doc(const safetrack::ColumnInfo& c) {
  std::string d = c.doc;
  if (std::string(c.unit) != "-") d += " [" + std::string(c.unit) + "]";
  return d;
}

//! Read-only numpy view of a recorded vector (no copy); `base` (the Python SimulationResult)
//! keeps the buffer alive. Stored as T, exposed with element type E (uint8 -> bool).
template <class E, class T>
py::array_t<E> view(const std::vector<T>& v, std::vector<py::ssize_t> shape, py::handle base) {
  static_assert(sizeof(E) == sizeof(T), "element sizes differ");
  const py::dtype dt = py::dtype::of<E>();
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = static_cast<py::ssize_t>(sizeof(T));
  for (std::size_t i = shape.size(); i-- > 0;) {
    strides[i] = s;
    s *= shape[i];
  }
  py::array a(dt, shape, strides, v.empty() ? nullptr : v.data(), base);
  set_readonly(a);
  return py::reinterpret_borrow<py::array_t<E>>(a);
}

py::ssize_t rows_of(const SimulationResult& r) { return static_cast<py::ssize_t>(r.rows()); }

py::array_t<double> obstacle_view(const SimulationResult& r, const std::vector<double>& v,
                                  py::handle base) {
  return view<double>(v, {rows_of(r), static_cast<py::ssize_t>(r.n_obstacles)}, base);
}

py::array_t<bool> active_view(const SimulationResult& r, py::handle base) {
  return view<bool>(r.active, {rows_of(r), static_cast<py::ssize_t>(r.n_obstacles)}, base);
}

py::array_t<std::uint32_t> status_view(const SimulationResult& r, py::handle base) {
  return view<std::uint32_t>(r.status, {rows_of(r)}, base);
}

template <class T>
std::vector<T> from_array(const py::handle& h, std::size_t expected, const char* name) {
  auto a = py::array_t<T, py::array::forcecast | py::array::c_style>::ensure(h);
  if (!a) throw py::value_error(std::string("SimulationResult: bad pickled column ") + name);
  if (static_cast<std::size_t>(a.size()) != expected)
    throw py::value_error(std::string("SimulationResult: pickled column ") + name + " has " +
                          std::to_string(a.size()) + " values, expected " +
                          std::to_string(expected));
  return std::vector<T>(a.data(), a.data() + a.size());
}

//! RunMetrics as the dict _core.run_metrics returns (and SimulationResult.run_metrics).
py::dict metrics_dict(const safetrack::RunMetrics& x) {
  py::dict d;
#define SAFETRACK_METRIC_TO_PY_(type, name, init, doc) d[#name] = x.name;
  SAFETRACK_RUN_METRICS_FIELDS(SAFETRACK_METRIC_TO_PY_)
#undef SAFETRACK_METRIC_TO_PY_
  return d;
}

//! The inverse of metrics_dict (pickling).
safetrack::RunMetrics metrics_from_dict(const py::dict& d) {
  safetrack::RunMetrics x;
#define SAFETRACK_METRIC_FROM_PY_(type, name, init, doc) x.name = d[#name].cast<type>();
  SAFETRACK_RUN_METRICS_FIELDS(SAFETRACK_METRIC_FROM_PY_)
#undef SAFETRACK_METRIC_FROM_PY_
  return x;
}

py::dict get_state(const py::object& self) {
  const auto& r = self.cast<const SimulationResult&>();
  py::dict d;
  d["n_obstacles"] = r.n_obstacles;
  for (const auto& c : kStepColumns) d[c.name] = self.attr(c.name);
  for (const auto& c : kObstacleColumns) d[c.name] = self.attr(c.name);
  d["status"] = self.attr("status");
  d["active"] = self.attr("active");
  d["completed"] = r.completed;
  d["failure_status"] = r.failure_status;
  d["failure_time"] = r.failure_time;
  d["final_pose"] = py::cast(r.final_pose);
  d["reset_report"] = r.reset_report;
  d["steps"] = r.steps;
  d["run_metrics"] = r.run_metrics ? py::object(metrics_dict(*r.run_metrics)) : py::none();
  return d;
}

SimulationResult set_state(const py::dict& d) {
  SimulationResult r;
  r.n_obstacles = d["n_obstacles"].cast<std::size_t>();
  const std::size_t rows = static_cast<std::size_t>(py::len(d["t"]));
  for (const auto& c : kStepColumns) r.*(c.member) = from_array<double>(d[c.name], rows, c.name);
  for (const auto& c : kObstacleColumns)
    r.*(c.member) = from_array<double>(d[c.name], rows * r.n_obstacles, c.name);
  r.status = from_array<std::uint32_t>(d["status"], rows, "status");
  {
    auto a = py::array_t<bool, py::array::forcecast | py::array::c_style>::ensure(d["active"]);
    if (!a || static_cast<std::size_t>(a.size()) != rows * r.n_obstacles)
      throw py::value_error("SimulationResult: bad pickled column active");
    r.active.assign(a.data(), a.data() + a.size());
  }
  r.completed = d["completed"].cast<bool>();
  r.failure_status = d["failure_status"].cast<std::uint32_t>();
  r.failure_time = d["failure_time"].cast<double>();
  r.final_pose = d["final_pose"].cast<safetrack::Pose>();
  r.reset_report = d["reset_report"].cast<safetrack::ResetReport>();
  r.steps = d["steps"].cast<std::size_t>();
  if (d.contains("run_metrics") && !d["run_metrics"].is_none())
    r.run_metrics = metrics_from_dict(d["run_metrics"].cast<py::dict>());
  return r;
}

}  // namespace

void wrap_simulate(py::module_& m) {
  using safetrack::Integrator;
  using safetrack::SensorModel;
  using safetrack::SensorParams;

  py::class_<SensorParams> sp(
      m, "SensorParams",
      "Seeded pose sensor of simulate() (sensing.hpp): per control step the true pose plus "
      "N(0, position_std^2) on x and y and N(0, heading_std^2) on phi, delivered delay_steps "
      "steps late; a delivered frame is lost with probability drop_probability and the "
      "controller keeps the last pose it received. Deterministic per seed (xoshiro256**).");
  sp.def(py::init([](double position_std, double heading_std, int delay_steps,
                     double drop_probability, std::uint64_t seed) {
           SensorParams p{position_std, heading_std, delay_steps, drop_probability, seed};
           safetrack::validate(p);
           return p;
         }),
         py::kw_only(), py::arg("position_std") = 0.0, py::arg("heading_std") = 0.0,
         py::arg("delay_steps") = 0, py::arg("drop_probability") = 0.0, py::arg("seed") = 0,
         "Create and validate (ValueError naming the field, its value and the allowed range).");
  def_value_type(
      sp, "SensorParams",
      field("position_std", &SensorParams::position_std, "std of measured x and y [m], >= 0"),
      field("heading_std", &SensorParams::heading_std, "std of measured phi [rad], >= 0"),
      field("delay_steps", &SensorParams::delay_steps, "delay [control steps], >= 0"),
      field("drop_probability", &SensorParams::drop_probability,
            "probability that a delivered frame is lost, [0, 1)"),
      field("seed", &SensorParams::seed, "RNG seed (uint64)"));
  sp.def(
      "validate", [](const SensorParams& p) { safetrack::validate(p); },
      "ValueError naming the field, its value and the allowed range.");

  py::class_<SensorModel> sm(
      m, "SensorModel",
      "The sensor's state over one run (what simulate() uses): measure(true_pose) once per "
      "control step, the first call being step 0.");
  sm.def(py::init<const SensorParams&>(), py::arg("params"));
  sm.def_property_readonly("params", &SensorModel::params, "the SensorParams");
  sm.def("measure", &SensorModel::measure, py::arg("true_pose"),
         "The pose the controller sees at this step, ndarray (3,).");
  sm.def("restart", &SensorModel::restart, "Back to step 0 (the same measurements again).");

  using safetrack::RunMetricsOptions;
  py::class_<RunMetricsOptions> mo(
      m, "RunMetricsOptions",
      "What simulate(run_metrics=...) reduces at every step (run_metrics.hpp): the command "
      "limits, the transient left out of the tracking, the lag threshold and the wheels.");
  mo.def(py::init([](double u_max, double w_max, double limit_rtol, double transient,
                     double lag_e1, double wheel_arm, double wheel_radius,
                     double max_wheel_speed) {
           RunMetricsOptions o{u_max, w_max, limit_rtol, transient, lag_e1,
                               wheel_arm, wheel_radius, max_wheel_speed};
           safetrack::validate(o);
           return o;
         }),
         py::kw_only(), py::arg("u_max") = std::numeric_limits<double>::infinity(),
         py::arg("w_max") = std::numeric_limits<double>::infinity(),
         py::arg("limit_rtol") = 1e-9, py::arg("transient") = 20.0, py::arg("lag_e1") = 1.0,
         py::arg("wheel_arm") = 0.0, py::arg("wheel_radius") = 0.0,
         py::arg("max_wheel_speed") = std::numeric_limits<double>::infinity(),
         "Create and validate (ValueError naming the field, its value and the allowed range).");
  def_value_type(
      mo, "RunMetricsOptions",
      field("u_max", &RunMetricsOptions::u_max, "surge limit [m/s], > 0"),
      field("w_max", &RunMetricsOptions::w_max, "turn-rate limit [rad/s], > 0"),
      field("limit_rtol", &RunMetricsOptions::limit_rtol,
            "relative tolerance of the limit checks, >= 0"),
      field("transient", &RunMetricsOptions::transient,
            "rows with t < transient are left out of the tracking [s]"),
      field("lag_e1", &RunMetricsOptions::lag_e1,
            "e1 above this with the filter inactive counts as lag [m]"),
      field("wheel_arm", &RunMetricsOptions::wheel_arm,
            "lx + ly (mecanum) or track / 2 (differential) [m], >= 0"),
      field("wheel_radius", &RunMetricsOptions::wheel_radius, "[m], >= 0; 0: no wheels"),
      field("max_wheel_speed", &RunMetricsOptions::max_wheel_speed, "[rad/s], > 0"));
  mo.def(
      "validate", [](const RunMetricsOptions& o) { safetrack::validate(o); },
      "ValueError naming the field, its value and the allowed range.");

  py::class_<SimulationResult> sr(
      m, "SimulationResult",
      "Recorded signals of simulate(): row k is the state at t[k] and the command held on "
      "[t[k], t[k] + dt). Arrays are read-only views of the C++ buffers (no copy); per-obstacle "
      "arrays have shape (rows, n_obstacles) and are NaN on zero-command rows.");
  for (const auto& c : kStepColumns) {
    const DoubleColumn ptr = c.member;
    sr.def_property_readonly(
        c.name,
        [ptr](const py::object& self) {
          const auto& r = self.cast<const SimulationResult&>();
          return view<double>(r.*ptr, {rows_of(r)}, self);
        },
        (column_doc(c) + ", ndarray float64 (rows,)").c_str());
  }
  for (const auto& c : kObstacleColumns) {
    const DoubleColumn ptr = c.member;
    sr.def_property_readonly(
        c.name,
        [ptr](const py::object& self) {
          const auto& r = self.cast<const SimulationResult&>();
          return obstacle_view(r, r.*ptr, self);
        },
        (column_doc(c) + ", ndarray float64 (rows, n_obstacles)").c_str());
  }
  sr.def_property_readonly(
      "active",
      [](const py::object& self) {
        return active_view(self.cast<const SimulationResult&>(), self);
      },
      "CBF row binding at the applied w, ndarray bool (rows, n_obstacles)");
  sr.def_property_readonly(
      "status",
      [](const py::object& self) {
        return status_view(self.cast<const SimulationResult&>(), self);
      },
      "status bits of each recorded step, ndarray uint32 (rows,)");
  sr.def_readonly("n_obstacles", &SimulationResult::n_obstacles, "number of obstacles");
  sr.def_readonly("completed", &SimulationResult::completed,
                  "reached t_final without a stop_on status");
  sr.def_readonly("failure_status", &SimulationResult::failure_status,
                  "status of the stopping step (0 when completed)");
  sr.def_readonly("failure_time", &SimulationResult::failure_time,
                  "t of the stopping step [s] (0 when completed)");
  sr.def_property_readonly(
      "final_pose", [](const SimulationResult& r) { return r.final_pose; },
      "pose [x, y, phi] at the end of the run, ndarray (3,)");
  sr.def_readonly("steps", &SimulationResult::steps, "control steps taken");
  sr.def_readonly("reset_report", &SimulationResult::reset_report,
                  "what Controller.reset() found at t0");
  sr.def_property_readonly("rows", &SimulationResult::rows, "number of recorded rows");
  sr.def_property_readonly(
      "run_metrics",
      [](const SimulationResult& r) -> py::object {
        if (!r.run_metrics) return py::none();
        return metrics_dict(*r.run_metrics);
      },
      "The metrics reduced at every step when simulate() was given run_metrics= (the dict "
      "_core.run_metrics returns for the same run recorded at every step, bit for bit, "
      "whatever record_every was), else None.");
  sr.def("__len__", &SimulationResult::rows, "Number of recorded rows.");
  sr.def(
      "as_dict",
      [](const py::object& self) {
        py::typing::Dict<py::str, py::array> d;
        for (const auto& c : kStepColumns) d[c.name] = self.attr(c.name);
        d["status"] = self.attr("status");
        for (const auto& c : kObstacleColumns) d[c.name] = self.attr(c.name);
        d["active"] = self.attr("active");
        return d;
      },
      "Every recorded signal as a dict name -> ndarray (read-only views).");
  sr.def("__repr__", [](const SimulationResult& r) {
    std::string s = "SimulationResult(rows=" + std::to_string(r.rows()) +
                    ", steps=" + std::to_string(r.steps) +
                    ", n_obstacles=" + std::to_string(r.n_obstacles) +
                    ", completed=" + fmt_value(r.completed);
    if (!r.completed)
      s += ", failure_time=" + fmt_value(r.failure_time) +
           ", failure_status=" + safetrack::status::to_string(r.failure_status);
    return s + ")";
  });
  sr.def(py::pickle(&get_state, &set_state));
  sr.def_static(
      "schema",
      []() {
        py::typing::List<py::typing::Dict<py::str, py::object>> rows;
        auto add = [&](const char* name, const char* unit, const std::string& doc,
                       bool per_obstacle, const char* dtype) {
          py::dict row;
          row["name"] = name;
          row["unit"] = unit;
          row["doc"] = doc;
          row["per_obstacle"] = per_obstacle;
          row["dtype"] = dtype;
          rows.append(row);
        };
        for (const auto& c : kStepColumns) add(c.name, c.unit, c.doc, false, "float64");
        add("status", "-", "status bits of the step", false, "uint32");
        for (const auto& c : kObstacleColumns) add(c.name, c.unit, c.doc, true, "float64");
        add("active", "-", "CBF row binding at the applied w", true, "bool");
        return rows;
      },
      "The step-record columns (simulator.hpp, SAFETRACK_STEP_COLUMNS / "
      "SAFETRACK_OBSTACLE_COLUMNS) in order, one dict each: name, unit, doc, per_obstacle, "
      "dtype. The same names are the attributes of SimulationResult, the keys of "
      "Diagnostics.record() and the CSV columns (columns() returns the recorded values).");
  // Notebook views, written in Python (safetrack/results.py) and bound here so that they are
  // ordinary methods of the type (and of its stub).
  const auto forward = [](const char* fn) {
    return [fn](const py::object& self, const py::args& args, const py::kwargs& kwargs) {
      return py::module_::import("safetrack.results").attr(fn)(self, *args, **kwargs);
    };
  };
  sr.def("to_dataframe", forward("to_dataframe"),
         "A pandas DataFrame with one column per signal and per obstacle (h_1, distance_2, "
         "...); pandas is optional: pip install 'safetrack[pandas]'.");
  sr.def("columns", forward("columns"),
         "Every recorded signal as a dict name -> 1-D ndarray of rows; per-obstacle signals as "
         "<name>_<k>, k = 1, 2, ...");
  sr.def("metrics", forward("metrics"),
         "metrics(scenario=None, *, safe_radii=None, t0=None): the run's metrics "
         "(safetrack.metrics.run_metrics): completion, clearances, funnel margins, limits.");
  sr.def("plot", forward("plot"),
         "plot(scenario=None): an overview matplotlib Figure (trajectory, e1 and e2 in their "
         "funnels, the CBFs); the backend is never changed.");

  const safetrack::SimulationOptions defaults{};
  m.def(
      "simulate",
      [](const safetrack::ControllerParams& params, const TrajectoryArg& reference,
         const ObstaclesArg<true>& obstacles_in, const ArrayLike& initial_pose, double t_final,
         double dt, double t0, const std::variant<Integrator, std::string>& integrator,
         int substeps, std::size_t record_every, std::optional<std::uint32_t> stop_on,
         std::optional<SensorParams> sensing,
         std::optional<safetrack::RunMetricsOptions> run_metrics) {
        constexpr const char* fn = "simulate()";
        const safetrack::Pose pose = as_pose(initial_pose, fn, "initial_pose");
        const ObstaclesIn obstacles = as_obstacles(obstacles_in, fn, "obstacles");
        safetrack::SimulationOptions opt;
        opt.t0 = t0;
        opt.t_final = t_final;
        opt.dt = dt;
        opt.integrator = enum_from(integrator, "integrator");
        opt.substeps = substeps;
        opt.record_every = record_every;
        if (stop_on) opt.stop_on = *stop_on;
        opt.sensing = sensing;
        opt.run_metrics = run_metrics;
        // Copies taken with the GIL held; the C++ run releases it.
        const safetrack::ControllerParams p = params;
        const safetrack::Trajectory ref = as_trajectory(reference, fn, "reference");  // a copy
        const std::vector<safetrack::Obstacle> obs = obstacles.v;
        SimulationResult r;
        {
          py::gil_scoped_release release;
          r = safetrack::simulate(p, ref, obs, pose, opt);
        }
        return r;
      },
      py::arg("params"), py::arg("reference"), py::arg("obstacles"), py::arg("initial_pose"),
      py::kw_only(), py::arg("t_final") = defaults.t_final, py::arg("dt") = defaults.dt,
      py::arg("t0") = defaults.t0, py::arg("integrator") = defaults.integrator,
      py::arg("substeps") = defaults.substeps, py::arg("record_every") = defaults.record_every,
      py::arg("stop_on") = py::none(), py::arg("sensing") = py::none(),
      py::arg("run_metrics") = py::none(),
      "Closed-loop simulation: the Controller as a zero-order hold at dt [s], the unicycle (1) "
      "integrated over each hold (Integrator.rk4 or .exact, `substeps` steps), "
      "constant-velocity obstacles (position is the centre at t = 0), every signal recorded "
      "every `record_every` steps. Stops at the first step whose status has a bit of stop_on "
      "(None: zero_command | bound_violation | e2_singular | e1_floor; 0: never). `sensing` "
      "(a SensorParams) makes the controller see measured poses; x, y, phi, e1, e2 stay the "
      "true ones and x_measured ... e2_measured record what it saw. `run_metrics` (a "
      "RunMetricsOptions) reduces the run's metrics at every step into result.run_metrics, "
      "whatever record_every is (a campaign measures its runs without recording them). "
      "ValueError "
      "for invalid parameters, options, obstacles or an initial state outside the funnels. The "
      "GIL is released during the run.");

  m.def(
      "run_metrics",
      [](const SimulationResult& r, const ObstaclesIn& obstacles, double u_max, double w_max,
         double limit_rtol, double transient, double lag_e1, double wheel_arm,
         double wheel_radius, double max_wheel_speed) {
        safetrack::RunMetricsOptions o;
        o.u_max = u_max;
        o.w_max = w_max;
        o.limit_rtol = limit_rtol;
        o.transient = transient;
        o.lag_e1 = lag_e1;
        o.wheel_arm = wheel_arm;
        o.wheel_radius = wheel_radius;
        o.max_wheel_speed = max_wheel_speed;
        safetrack::validate(o);
        safetrack::RunMetrics x;
        {
          py::gil_scoped_release nogil;
          x = safetrack::run_metrics(r, obstacles.v, o);
        }
        return metrics_dict(x);
      },
      py::arg("result"), py::arg("obstacles"), py::kw_only(),
      py::arg("u_max") = std::numeric_limits<double>::infinity(),
      py::arg("w_max") = std::numeric_limits<double>::infinity(), py::arg("limit_rtol") = 1e-9,
      py::arg("transient") = 20.0, py::arg("lag_e1") = 1.0, py::arg("wheel_arm") = 0.0,
      py::arg("wheel_radius") = 0.0,
      py::arg("max_wheel_speed") = std::numeric_limits<double>::infinity(),
      "Safety, funnel, command and tracking figures of a run recorded at every step "
      "(run_metrics.hpp), in one pass: per obstacle the min TRUE distance and the first times "
      "inside the safe radius / the physical radius (NaN: never); funnel margins 1 - max |q| "
      "of the true and measured errors; the first funnel exit; infeasible and filter-active "
      "row counts; command maxima and the first limit violation (wheels when wheel_radius > "
      "0); mean |e1| and peak e1 after `transient` [s], the lag time (e1 > lag_e1 with the "
      "filter inactive) and the final e1. `obstacles` are those the run was simulated with.");
}

}  // namespace safetrack_py
