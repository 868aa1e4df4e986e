//! \file wrap_params.cpp
//! Enums (Method, SurgeLaw, TauCombination, Integrator), PerformanceParams and ControllerParams.

#include "common.hpp"

namespace safetrack_py {

namespace {

template <class E>
py::enum_<E> bind_enum(py::module_& m, const char* name, const char* doc,
                       std::initializer_list<std::tuple<const char*, E, const char*>> values) {
  py::enum_<E> e(m, name, doc);
  for (const auto& [n, v, d] : values) e.value(n, v, d);
  // Also constructible from the value's name: Method("inflexible").
  e.def(py::init([name](const std::string& s) {
          return enum_from<E>(std::variant<E, std::string>(s), name);
        }),
        py::arg("name"), "Construct from the name of a value (ValueError for unknown names).");
  py::implicitly_convertible<py::str, E>();
  return e;
}

using safetrack::ControllerParams;
using safetrack::PerformanceParams;

template <class E>
void def_enum_property(py::class_<ControllerParams>& cls, const char* name, E ControllerParams::*pm,
                       const char* doc) {
  cls.def_property(
      name, [pm](const ControllerParams& p) { return p.*pm; },
      [pm, name](ControllerParams& p, const std::variant<E, std::string>& v) {
        p.*pm = enum_from<E>(v, name);
      },
      doc);
}

}  // namespace

void wrap_params(py::module_& m) {
  using safetrack::Integrator;
  using safetrack::Method;
  using safetrack::SurgeLaw;
  using safetrack::TauCombination;

  bind_enum<Method>(m, "Method", "Which controller of the paper's comparison.",
                    {{"proposed", Method::proposed,
                      "flexible bounds (eta from eq. 7) + CBF filter (11): the paper's method"},
                     {"inflexible", Method::inflexible,
                      "eta = 0 (standard PPC, the paper's comparison [9]) + CBF filter"},
                     {"no_filter", Method::no_filter,
                      "flexible bounds, w = w* (no CBF): the paper's Fig. 4(b)"}});
  bind_enum<SurgeLaw>(m, "SurgeLaw", "Form of u* in eq. (8).",
                      {{"exact", SurgeLaw::exact, "u* = A / cos(e2), exact while |e2| < pi/2"},
                       {"previous_u", SurgeLaw::previous_u,
                        "u* = A + 2 u_prev sin^2(e2 / 2), the printed form with the last u"}});
  bind_enum<TauCombination>(
      m, "TauCombination", "How the eq. (7) inputs of several obstacles are combined into tau.",
      {{"sum", TauCombination::sum, "tau = sum of the per-obstacle inputs"},
       {"max", TauCombination::max, "tau = max of the per-obstacle inputs"}});
  bind_enum<Integrator>(
      m, "Integrator", "Plant integration of eq. (1) over one zero-order hold in simulate().",
      {{"rk4", Integrator::rk4, "classical 4th-order Runge-Kutta"},
       {"exact", Integrator::exact, "exact circular arc for constant (u, w)"}});

  // ---- PerformanceParams --------------------------------------------------------------------
  py::class_<PerformanceParams> perf(
      m, "PerformanceParams",
      "Parameters of one error's performance function, eq. (3):\n"
      "  rho(t) = (rho_0 - rho_inf) exp(-mu (t - t0)) + rho_inf,\n"
      "  e_r = (delta_r + s) rho - rho_inf s,  e_l = (delta_l - s) rho + rho_inf s,\n"
      "with s = sign(e(t0)). Plain struct: validated by ControllerParams.validate() / Controller.");
  perf.def(py::init([](double rho_0, double rho_inf, double mu, double delta_r, double delta_l) {
             return PerformanceParams{rho_0, rho_inf, mu, delta_r, delta_l};
           }),
           py::arg("rho_0") = 1.0, py::arg("rho_inf") = 0.1, py::arg("mu") = 0.2,
           py::arg("delta_r") = 0.6, py::arg("delta_l") = 0.6,
           "Create performance parameters (not validated here).");
  def_value_type(perf, "PerformanceParams",
                 field("rho_0", &PerformanceParams::rho_0, "rho(t0) [m or rad], > rho_inf"),
                 field("rho_inf", &PerformanceParams::rho_inf, "lim rho(t) [m or rad], >= 0"),
                 field("mu", &PerformanceParams::mu, "decay rate mu [1/s], > 0"),
                 field("delta_r", &PerformanceParams::delta_r, "delta_r in [0, 1] (upper side)"),
                 field("delta_l", &PerformanceParams::delta_l, "delta_l in [0, 1] (lower side)"));

  // ---- ControllerParams ---------------------------------------------------------------------
  py::class_<ControllerParams> cp(
      m, "ControllerParams",
      "Controller parameters (defaults: the paper's section A values). Plain struct: constructing "
      "does not validate; validate() or Controller(params) raise ValueError naming the "
      "parameter, its value and the allowed range. Enum fields also accept their names.");
  const ControllerParams d{};
  cp.def(py::init([](const PerformanceParams& perf_1, const PerformanceParams& perf_2,
                     double kappa_1, double kappa_2, double l_1, double l_2, double iota,
                     const std::variant<TauCombination, std::string>& tau_combination,
                     const DoublesIn<4>& tau_scale, double tau_max, double alpha,
                     const std::variant<SurgeLaw, std::string>& surge_law,
                     const std::variant<Method, std::string>& method, double u_max, double w_max,
                     double e1_min, double cos_e2_min, double q_max, std::size_t max_obstacles) {
           ControllerParams p;
           p.perf_1 = perf_1;
           p.perf_2 = perf_2;
           p.kappa_1 = kappa_1;
           p.kappa_2 = kappa_2;
           p.l_1 = l_1;
           p.l_2 = l_2;
           p.iota = iota;
           p.tau_combination = enum_from(tau_combination, "tau_combination");
           p.tau_scale = tau_scale.v;
           p.tau_max = tau_max;
           p.alpha = alpha;
           p.surge_law = enum_from(surge_law, "surge_law");
           p.method = enum_from(method, "method");
           p.u_max = u_max;
           p.w_max = w_max;
           p.e1_min = e1_min;
           p.cos_e2_min = cos_e2_min;
           p.q_max = q_max;
           p.max_obstacles = max_obstacles;
           return p;
         }),
         py::kw_only(), py::arg("perf_1") = d.perf_1, py::arg("perf_2") = d.perf_2,
         py::arg("kappa_1") = d.kappa_1, py::arg("kappa_2") = d.kappa_2, py::arg("l_1") = d.l_1,
         py::arg("l_2") = d.l_2, py::arg("iota") = d.iota,
         py::arg("tau_combination") = d.tau_combination,
         py::arg("tau_scale") = py::make_tuple(1.0, 1.0, 1.0, 1.0),
         py::arg("tau_max") = d.tau_max, py::arg("alpha") = d.alpha,
         py::arg("surge_law") = d.surge_law, py::arg("method") = d.method,
         py::arg("u_max") = d.u_max, py::arg("w_max") = d.w_max, py::arg("e1_min") = d.e1_min,
         py::arg("cos_e2_min") = d.cos_e2_min, py::arg("q_max") = d.q_max,
         py::arg("max_obstacles") = d.max_obstacles,
         "Create parameters; every field is a keyword argument with the C++ default (not "
         "validated here).");
  def_value_type(
      cp, "ControllerParams",
      field("perf_1", &ControllerParams::perf_1,
            "Performance function of e1, eq. (3) [m]: rho_0 = 13, rho_inf = 0.5, mu = 0.2, "
            "delta = 0.6"),
      field("perf_2", &ControllerParams::perf_2,
            "Performance function of e2, eq. (3) [rad]: rho_0 = 1, rho_inf = 0.1, mu = 0.2, "
            "delta = 0.6"),
      field("kappa_1", &ControllerParams::kappa_1, "kappa_1 of eq. (7) [1/s], > 0"),
      field("kappa_2", &ControllerParams::kappa_2, "kappa_2 of eq. (7) [1/s], > 0"),
      field("l_1", &ControllerParams::l_1, "L_1 of eq. (8) [1/s], > 0"),
      field("l_2", &ControllerParams::l_2, "L_2 of eq. (8) [1/s], > 0"),
      field("iota", &ControllerParams::iota,
            "iota of eq. (7): tau > 0 while d_o < iota R_o; > 1"),
      field("tau_combination", &ControllerParams::tau_combination,
            "several obstacles: TauCombination.sum or .max (or its name)"),
      field("tau_scale", &ControllerParams::tau_scale,
            "factor on tau for each bound, order (1r, 1l, 2r, 2l); the paper: all 1; >= 0"),
      field("tau_max", &ControllerParams::tau_max,
            "cap on each obstacle's tau (finite inside R_o) [-], > 0"),
      field("alpha", &ControllerParams::alpha,
            "class-K gain, alpha(h) = alpha h in (10) [1/s], > 0"),
      field("surge_law", &ControllerParams::surge_law, "form of u* in eq. (8) (SurgeLaw)"),
      field("method", &ControllerParams::method, "which controller (Method)"),
      field("u_max", &ControllerParams::u_max, "|u| <= u_max [m/s], > 0 (inf: no limit)"),
      field("w_max", &ControllerParams::w_max,
            "|w| <= w_max [rad/s], > 0 (inf: no limit); a hard box in (11)"),
      field("e1_min", &ControllerParams::e1_min, "e1 floor for phi_d, phi_d' [m], > 0"),
      field("cos_e2_min", &ControllerParams::cos_e2_min,
            "floor on cos(e2) in u* = A / cos(e2), in (0, 1)"),
      field("q_max", &ControllerParams::q_max, "saturation of |N/S| in (6), in (0, 1)"),
      field("max_obstacles", &ControllerParams::max_obstacles,
            "capacity preallocated for step(), in [1, 1e6]"));
  // Redefine the enum and array fields: enums accept names, tau_scale is an ndarray copy marked
  // read-only (so that p.tau_scale[0] = 2 fails loudly instead of changing a temporary).
  def_enum_property(cp, "tau_combination", &ControllerParams::tau_combination,
                    "several obstacles: TauCombination.sum or .max (or its name)");
  def_enum_property(cp, "surge_law", &ControllerParams::surge_law,
                    "form of u* in eq. (8) (SurgeLaw or its name)");
  def_enum_property(cp, "method", &ControllerParams::method,
                    "which controller (Method or its name)");
  cp.def_property(
      "tau_scale",
      [](const ControllerParams& p) {
        py::array a = to_array(p.tau_scale.begin(), 4);
        set_readonly(a);
        return py::array_t<double>(a);
      },
      [](ControllerParams& p, const DoublesIn<4>& v) { p.tau_scale = v.v; },
      "factor on tau for each bound, order (1r, 1l, 2r, 2l); the paper: all 1; >= 0. Reads as a "
      "read-only ndarray (4,) copy; assign a sequence of 4 to change it.");
  cp.def(
      "validate", [](const ControllerParams& p) { safetrack::validate(p); },
      "Raise ValueError naming the first invalid parameter, its value and the allowed range.");
  cp.def(
      "copy", [](const ControllerParams& p) { return ControllerParams(p); }, "A copy.");
  cp.def(
      "replace",
      [](const ControllerParams& p, const py::kwargs& kwargs) {
        py::object copy = py::cast(ControllerParams(p));
        for (auto item : kwargs) {
          const std::string key = item.first.cast<std::string>();
          static const char* const names[] = {
              "perf_1", "perf_2",    "kappa_1",   "kappa_2", "l_1",    "l_2",   "iota",
              "tau_combination",     "tau_scale", "tau_max", "alpha",  "surge_law",
              "method", "u_max",     "w_max",     "e1_min",  "cos_e2_min", "q_max",
              "max_obstacles"};
          if (std::find(std::begin(names), std::end(names), key) == std::end(names))
            throw py::type_error("ControllerParams.replace() got an unexpected keyword argument '" +
                                 key + "'");
          copy.attr(key.c_str()) = item.second;
        }
        return copy.cast<ControllerParams>();
      },
      "A copy with the given fields changed, e.g. p.replace(alpha=1.0, method='inflexible').");
}

}  // namespace safetrack_py
