//! \file wrap_controller.cpp
//! Controller (eqs. 2-11 in one step), Command, ResetReport and the Diagnostics snapshot.

#include "common.hpp"

namespace safetrack_py {

namespace {

using safetrack::Command;
using safetrack::Controller;
using safetrack::ReferenceSample;
using safetrack::ResetReport;

//! Names of the Diagnostics attributes, in definition order (for as_dict()).
std::vector<std::string>& diag_names() {
  static std::vector<std::string> names;
  return names;
}

template <class F>
py::array_t<double> pair(const safetrack::Diagnostics& d, F f) {
  return to_array({f(d.err[0]), f(d.err[1])});
}

template <class F>
void def_pair(py::class_<DiagnosticsSnapshot>& c, const char* name, F f, const char* doc) {
  diag_names().emplace_back(name);
  c.def_property_readonly(
      name, [f](const DiagnosticsSnapshot& s) { return pair(s.d, f); }, doc);
}

template <class F>
void def_scalar(py::class_<DiagnosticsSnapshot>& c, const char* name, F f, const char* doc) {
  diag_names().emplace_back(name);
  c.def_property_readonly(
      name, [f](const DiagnosticsSnapshot& s) { return f(s.d); }, doc);
}

void def_per_obstacle(py::class_<DiagnosticsSnapshot>& c, const char* name,
                      std::vector<double> safetrack::Diagnostics::*pm, const char* doc) {
  diag_names().emplace_back(name);
  c.def_property_readonly(
      name,
      [pm](const DiagnosticsSnapshot& s) {
        const auto& v = s.d.*pm;
        return to_array(v.data(), v.size());
      },
      doc);
}

void def_per_obstacle(py::class_<DiagnosticsSnapshot>& c, const char* name,
                      std::vector<std::uint8_t> safetrack::Diagnostics::*pm, const char* doc) {
  diag_names().emplace_back(name);
  c.def_property_readonly(
      name,
      [pm](const DiagnosticsSnapshot& s) {
        const auto& v = s.d.*pm;
        return to_bool_array(v.data(), v.size());
      },
      doc);
}

std::string command_repr(const Command& c) {
  return "Command(u=" + fmt_value(c.u) + ", w=" + fmt_value(c.w) +
         ", status=" + safetrack::status::to_string(c.status) + ")";
}

}  // namespace

void wrap_controller(py::module_& m) {
  using safetrack::ErrorSignals;

  // ---- Command ------------------------------------------------------------------------------
  py::class_<Command> cmd(m, "Command", "Body command sent to the robot, with status bits.");
  cmd.def(py::init([](double u, double w, std::uint32_t status) { return Command{u, w, status}; }),
          py::arg("u") = 0.0, py::arg("w") = 0.0, py::arg("status") = 0u);
  def_value_type<false>(cmd, "Command", field("u", &Command::u, "surge speed [m/s]"),
                 field("w", &Command::w, "angular speed [rad/s]"),
                 field("status", &Command::status, "status bits (safetrack.status / Status)"));
  cmd.def("__repr__", &command_repr);
  cmd.def_property_readonly(
      "status_string", [](const Command& c) { return safetrack::status::to_string(c.status); },
      "'ok' or the names of the set status bits joined by '|'.");
  cmd.def(
      "__iter__",
      [](const Command& c) { return py::iter(py::make_tuple(c.u, c.w, c.status)); },
      "Unpack as u, w, status = command.");

  // ---- ResetReport --------------------------------------------------------------------------
  py::class_<ResetReport> rr(m, "ResetReport", "What Controller.reset() found at t0.");
  rr.def(py::init<>());
  def_value_type(rr, "ResetReport",
                 field("in_safe_sets", &ResetReport::in_safe_sets,
                       "h_o(t0) >= 0 for every obstacle (Theorem 1's condition)"),
                 field("min_h", &ResetReport::min_h, "min_o h_o(t0) [m^2] (inf: no obstacle)"),
                 field("first_unsafe", &ResetReport::first_unsafe,
                       "index of the first obstacle with h_o(t0) < 0, or -1"),
                 field("e1", &ResetReport::e1, "initial distance error [m]"),
                 field("e2", &ResetReport::e2, "initial heading error [rad]"));

  // ---- Diagnostics snapshot -----------------------------------------------------------------
  py::class_<DiagnosticsSnapshot> dg(
      m, "Diagnostics",
      "A copy of every signal computed by the last Controller.step()/evaluate(). Pairs are "
      "(e1, e2) [m, rad]; 4-arrays are in the order (1r, 1l, 2r, 2l); per-obstacle arrays have "
      "n_obstacles entries.");
  // The step record (simulator.hpp, SAFETRACK_STEP_COLUMNS): the same names and values as
  // SimulationResult's columns and the CSV (x, y, phi: the pose the step was computed from).
#define SAFETRACK_DIAG_COLUMN_(name, value, unit, doc)                                         \
  def_scalar(                                                                                \
      dg, #name,                                                                             \
      [](const safetrack::Diagnostics& d) {                                                  \
        const safetrack::Pose& p = d.pose; /* no sensor: the pose the step used */           \
        const safetrack::Pose& seen = d.pose;                                                \
        const safetrack::TrackingErrors* truth = nullptr;                                    \
        (void)p, (void)seen, (void)truth;                                                    \
        return value;                                                                        \
      },                                                                                     \
      (std::string(doc) + (std::string(unit) == "-" ? "" : " [" + std::string(unit) + "]")) \
          .c_str());
  SAFETRACK_STEP_COLUMNS(SAFETRACK_DIAG_COLUMN_)
#undef SAFETRACK_DIAG_COLUMN_
  const std::size_t n_step_columns = diag_names().size();
  def_pair(dg, "e", [](const ErrorSignals& s) { return s.e; },
           "errors (e1 [m], e2 [rad]), eq. (2)");
  def_pair(dg, "e_dot", [](const ErrorSignals& s) { return s.e_dot; },
           "error rates with the applied (u, w)");
  def_pair(dg, "ebar_r", [](const ErrorSignals& s) { return s.ebar_r; },
           "flexible upper bounds ebar_r = e_r + eta_r, eq. (4)");
  def_pair(dg, "ebar_l", [](const ErrorSignals& s) { return s.ebar_l; },
           "flexible lower bounds: band is (-ebar_l, ebar_r), eq. (4)");
  def_pair(dg, "e_r", [](const ErrorSignals& s) { return s.inflexible.e_r; },
           "inflexible upper bounds e_r, eq. (3)");
  def_pair(dg, "e_l", [](const ErrorSignals& s) { return s.inflexible.e_l; },
           "inflexible lower bounds e_l (the bound is -e_l), eq. (3)");
  def_pair(dg, "e_r_dot", [](const ErrorSignals& s) { return s.inflexible.e_r_dot; }, "e_r'");
  def_pair(dg, "e_l_dot", [](const ErrorSignals& s) { return s.inflexible.e_l_dot; }, "e_l'");
  def_pair(dg, "rho", [](const ErrorSignals& s) { return s.inflexible.rho; },
           "performance functions rho(t), eq. (3)");
  def_pair(dg, "rho_dot", [](const ErrorSignals& s) { return s.inflexible.rho_dot; }, "rho'(t)");
  def_pair(dg, "sign", [](const ErrorSignals& s) { return s.sign; }, "s = sign(e(t0))");
  def_scalar(
      dg, "eta",
      [](const safetrack::Diagnostics& d) {
        return to_array({d.err[0].eta_r, d.err[0].eta_l, d.err[1].eta_r, d.err[1].eta_l});
      },
      "auxiliary states eta at t (1r, 1l, 2r, 2l), eq. (7)");
  def_scalar(
      dg, "eta_dot",
      [](const safetrack::Diagnostics& d) {
        return to_array(
            {d.err[0].eta_r_dot, d.err[0].eta_l_dot, d.err[1].eta_r_dot, d.err[1].eta_l_dot});
      },
      "eta' from the right-hand side of eq. (7) at t (inf when saturated)");
  def_scalar(
      dg, "tau_bounds",
      [](const safetrack::Diagnostics& d) {
        return to_array({d.err[0].tau_r, d.err[0].tau_l, d.err[1].tau_r, d.err[1].tau_l});
      },
      "inputs tau of eq. (7) per bound (tau * tau_scale)");
  def_scalar(
      dg, "sigma_bounds",
      [](const safetrack::Diagnostics& d) {
        return to_array(
            {d.err[0].sigma_r, d.err[0].sigma_l, d.err[1].sigma_r, d.err[1].sigma_l});
      },
      "safe law: the absorber inputs sigma of eq. (7) per bound, added to tau (0 for the other "
      "methods; docs/safe_law.md#design-absorber)");
  def_scalar(
      dg, "gains",
      [](const safetrack::Diagnostics& d) {
        return to_array({d.err[0].gain_r, d.err[0].gain_l, d.err[1].gain_r, d.err[1].gain_l});
      },
      "gains c_r = -Lam/Lam_r, c_l = Lam/Lam_l of eq. (7)");
  def_pair(dg, "zeta", [](const ErrorSignals& s) { return s.transform.zeta; },
           "transformed errors, eq. (6)");
  def_pair(dg, "q", [](const ErrorSignals& s) { return s.transform.q; }, "N / S in (-1, 1)");
  def_pair(dg, "lam", [](const ErrorSignals& s) { return s.transform.lam; },
           "Lambda = d zeta / d e");
  def_pair(dg, "lam_r", [](const ErrorSignals& s) { return s.transform.lam_r; },
           "Lambda_r = d zeta / d ebar_r");
  def_pair(dg, "lam_l", [](const ErrorSignals& s) { return s.transform.lam_l; },
           "Lambda_l = d zeta / d ebar_l");
  def_scalar(
      dg, "saturated",
      [](const safetrack::Diagnostics& d) {
        const std::uint8_t v[2] = {d.err[0].transform.saturated, d.err[1].transform.saturated};
        return to_bool_array(v, 2);
      },
      "error at or beyond its flexible bound (e1, e2)");
  def_scalar(dg, "phi_d_dot", [](const safetrack::Diagnostics& d) { return d.phi_d_dot; },
             "phi_d' with the applied u [rad/s]");
  def_scalar(dg, "a_surge", [](const safetrack::Diagnostics& d) { return d.a_surge; },
             "A of u* = A / cos(e2) [m/s], eq. (8)");
  def_scalar(dg, "status", [](const safetrack::Diagnostics& d) { return d.status; },
             "status bits of the step");
  def_scalar(dg, "n_obstacles", [](const safetrack::Diagnostics& d) { return d.n_obstacles; },
             "number of obstacles of the step (0 after a zero command)");
  // Per-obstacle step record (SAFETRACK_OBSTACLE_COLUMNS).
  {
#define SAFETRACK_DIAG_OBSTACLE_(name, value, unit, doc)                                     \
  diag_names().emplace_back(#name);                                                        \
  dg.def_property_readonly(                                                                \
      #name,                                                                               \
      [](const DiagnosticsSnapshot& s) {                                                   \
        const safetrack::Diagnostics& d = s.d;                                             \
        py::array_t<double> out(static_cast<py::ssize_t>(d.n_obstacles));                  \
        double* o = out.mutable_data();                                                    \
        for (std::size_t k = 0; k < d.n_obstacles; ++k) o[k] = value;                      \
        return out;                                                                        \
      },                                                                                   \
      (std::string(doc) + " [" + unit + "], per obstacle").c_str());
    SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_DIAG_OBSTACLE_)
#undef SAFETRACK_DIAG_OBSTACLE_
  }
  def_per_obstacle(dg, "tau_o", &safetrack::Diagnostics::tau_o, "per-obstacle tau of eq. (7)");
  def_per_obstacle(dg, "violation", &safetrack::Diagnostics::violation,
                   "(A_o w - b_o)_+ at the applied w [m^2/s]");
  def_per_obstacle(dg, "active", &safetrack::Diagnostics::active, "row binding at the applied w");
  def_per_obstacle(dg, "infeasible", &safetrack::Diagnostics::infeasible,
                   "row violated at the applied w");
  def_scalar(dg, "filter_lower", [](const safetrack::Diagnostics& d) { return d.filter.lower; },
             "max lower bound b/A of the rows with A < 0 [rad/s]");
  def_scalar(dg, "filter_upper", [](const safetrack::Diagnostics& d) { return d.filter.upper; },
             "min upper bound b/A of the rows with A > 0 [rad/s]");
  def_scalar(dg, "filter_feasible",
             [](const safetrack::Diagnostics& d) { return d.filter.feasible; },
             "QP (11) feasible");
  def_scalar(dg, "filter_modified",
             [](const safetrack::Diagnostics& d) { return d.filter.modified; },
             "the filter (or the w_max box) changed w*");
  def_scalar(dg, "filter_violated",
             [](const safetrack::Diagnostics& d) { return d.filter.violated; },
             "number of violated rows");
  def_scalar(dg, "filter_max_violation",
             [](const safetrack::Diagnostics& d) { return d.filter.max_violation; },
             "max_k (A_k w - b_k)_+ [m^2/s]");
  def_scalar(dg, "filter", [](const safetrack::Diagnostics& d) { return d.filter; },
             "the FilterResult of the step");
  dg.def(
      "as_dict",
      [](const py::object& self) {
        py::typing::Dict<py::str, py::object> out;
        for (const std::string& n : diag_names()) out[n.c_str()] = self.attr(n.c_str());
        return out;
      },
      "Every attribute as a dict name -> value.");
  dg.def(
      "record",
      [n_step_columns](const py::object& self) {
        py::typing::Dict<py::str, float> out;
        for (std::size_t i = 0; i < n_step_columns; ++i) {
          const char* n = diag_names()[i].c_str();
          out[n] = self.attr(n);
        }
        return out;
      },
      "The step record as SimulationResult stores it: a dict of the scalar columns "
      "(SimulationResult.schema() without the per-obstacle ones and status), name -> float.");
  dg.def("__repr__", [](const DiagnosticsSnapshot& s) {
    return "Diagnostics(t=" + fmt_value(s.d.t) + ", e=[" + fmt_value(s.d.err[0].e) + ", " +
           fmt_value(s.d.err[1].e) + "], u=" + fmt_value(s.d.u) + ", w=" + fmt_value(s.d.w) +
           ", n_obstacles=" + std::to_string(s.d.n_obstacles) +
           ", status=" + safetrack::status::to_string(s.d.status) + ")";
  });

  // ---- Controller ---------------------------------------------------------------------------
  py::class_<Controller> ctl(
      m, "Controller",
      "The safety-critical performance-guaranteed tracking controller, eqs. (2)-(11). "
      "step(t, ...) computes the command from the state at t and advances eta exactly over the "
      "hold interval dt (the next call is expected at t + dt). step() never raises and never "
      "returns a non-finite command: problems are reported in Command.status.");
  ctl.def(py::init<const safetrack::ControllerParams&>(), py::arg("params"),
          "Validate the parameters (ValueError naming parameter, value and allowed range).");
  ctl.def_property_readonly(
      "params", [](const Controller& c) { return c.params(); }, "A copy of the parameters.");
  ctl.def_property_readonly("is_reset", &Controller::is_reset, "reset() has been called.");
  ctl.def_property_readonly("t0", &Controller::t0, "Start time of the last reset() [s].");
  ctl.def_property_readonly(
      "eta",
      [](const Controller& c) {
        const auto e = c.eta();
        return to_array(e.begin(), 4);
      },
      "Auxiliary states eta (1r, 1l, 2r, 2l), eq. (7), for the next step's time.");
  ctl.def_property_readonly("e2_rewinds", &Controller::e2_rewinds,
                            "Safe law: times step() / advance() took e2 on its other branch "
                            "since reset (docs/safe_law.md, 3.11).");
  ctl.def("set_hold_interval", &Controller::set_hold_interval, py::arg("dt"),
          "The hold interval [s] the next evaluate() assumes (how long its command acts): the "
          "safe law's sampled-time margin and start weights. step(dt) sets it to dt; set it "
          "before evaluate() when advancing by measured intervals (as safetrack-bridge does). "
          "Ignored unless finite and > 0.");
  ctl.def_property_readonly("hold_interval", &Controller::hold_interval,
                            "The hold interval [s] of the next evaluate() (0: continuous time).");
  ctl.def_property_readonly("e2_lifted", &Controller::e2_lifted,
                            "Safe law: the lifted e2 the next step starts from [rad].");
  ctl.def(
      "set_eta",
      [](Controller& c, const ArrayLike& eta) {
        // values: set_eta names the element and the range (eta[2] = -1 ...)
        c.set_eta(as_doubles<4>(eta, "Controller.set_eta()", "eta", "(1r, 1l, 2r, 2l)",
                                Finite::any));
      },
      py::arg("eta"),
      "Overwrite eta (1r, 1l, 2r, 2l), each finite and >= 0 (ValueError otherwise).");
  ctl.def(
      "reset",
      [](Controller& c, double t0, const ArrayLike& pose, const ArrayLike& p_d,
         const ArrayLike& v_d, const ObstaclesArg<true>& obstacles) {
        constexpr const char* fn = "Controller.reset()";
        const safetrack::Pose p = as_pose(pose, fn, "pose");
        const ReferenceSample ref{as_vec2(p_d, fn, "p_d"), as_vec2(v_d, fn, "v_d")};
        const ObstaclesIn in = as_obstacles(obstacles, fn, "obstacles");
        return c.reset(t0, p, ref, in.span());
      },
      py::arg("t0"), py::arg("pose"), py::arg("p_d"), py::arg("v_d"),
      py::arg("obstacles") = py::tuple(),
      "Start tracking at t0 [s] from pose [x, y, phi] with reference p_d [m], v_d [m/s]: fixes "
      "s = sign(e(t0)), sets eta = 0. ValueError for non-finite input, e1(t0) < e1_min, an "
      "initial error outside its funnel, or an invalid obstacle; TypeError (naming the "
      "argument) for a wrong shape. Reports whether p(t0) is in every safe set.");
  ctl.def(
      "step",
      [](Controller& c, double t, const ArrayLike& pose, const ArrayLike& p_d,
         const ArrayLike& v_d, const ObstaclesArg<false>& obstacles, double dt) {
        constexpr const char* fn = "Controller.step()";
        // Non-finite values are the step's invalid_input status, not an error (real-time
        // contract); only the shapes are checked here.
        const safetrack::Pose p = as_pose(pose, fn, "pose", Finite::any);
        const ReferenceSample ref{as_vec2(p_d, fn, "p_d", Finite::any),
                                  as_vec2(v_d, fn, "v_d", Finite::any)};
        // None is refused: a missing obstacle list must not give an unfiltered command.
        if (obstacles.obj.is_none())
          throw py::type_error("Controller.step(): obstacles = None; pass [] (or ()) for no obstacles");
        const ObstaclesIn in = as_obstacles(obstacles, fn, "obstacles");
        return c.step(t, p, ref, in.span(), dt);
      },
      py::arg("t"), py::arg("pose"), py::arg("p_d"), py::arg("v_d"),
      py::arg("obstacles"), py::arg("dt"),
      "One control step at t [s] with hold interval dt [s] > 0: evaluate() then advance(dt). "
      "pose [x, y, phi]; p_d [m], v_d [m/s]; obstacles at their current centres ([] for none; "
      "None is a TypeError, so that a forgotten obstacle list never gives an unfiltered "
      "command). Raises only for the argument types and shapes (TypeError naming the "
      "argument); non-finite values give the invalid_input status.");
  ctl.def(
      "evaluate",
      [](Controller& c, double t, const ArrayLike& pose, const ArrayLike& p_d,
         const ArrayLike& v_d, const ObstaclesArg<true>& obstacles) {
        constexpr const char* fn = "Controller.evaluate()";
        const safetrack::Pose p = as_pose(pose, fn, "pose", Finite::any);
        const ReferenceSample ref{as_vec2(p_d, fn, "p_d", Finite::any),
                                  as_vec2(v_d, fn, "v_d", Finite::any)};
        const ObstaclesIn in = as_obstacles(obstacles, fn, "obstacles");
        return c.evaluate(t, p, ref, in.span());
      },
      py::arg("t"), py::arg("pose"), py::arg("p_d"), py::arg("v_d"),
      py::arg("obstacles") = py::tuple(),
      "Command and diagnostics at (t, pose) from the current eta without changing the state "
      "(shapes as step(); non-finite values give the invalid_input status).");
  ctl.def("advance", &Controller::advance, py::arg("dt"),
          "Advance eta over dt [s] with the exact frozen-coefficient solution of eq. (7), using "
          "the last evaluate().");
  ctl.def_property_readonly(
      "diagnostics", [](const Controller& c) { return DiagnosticsSnapshot(c.diagnostics()); },
      "A copy (Diagnostics) of every signal of the last step.");
  ctl.def("__repr__", [](const Controller& c) {
    return std::string("Controller(method=") +
           py::str(py::cast(c.params().method)).cast<std::string>() +
           ", is_reset=" + fmt_value(c.is_reset()) + ")";
  });
}

}  // namespace safetrack_py
