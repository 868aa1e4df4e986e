//! \file wrap_functions.cpp
//! Free functions of the building blocks (eqs. 1-11) and their small result types, for tests and
//! tools. Inputs: floats and array-likes; outputs: floats, ndarrays and result objects.

#include <cmath>
#include <limits>

#include "common.hpp"

namespace safetrack_py {

void wrap_functions(py::module_& m) {
  using safetrack::AuxiliaryGains;
  using safetrack::CbfRow;
  using safetrack::FilterResult;
  using safetrack::InflexibleBounds;
  using safetrack::Pose;
  using safetrack::TrackingErrors;
  using safetrack::Transformed;

  // ---- result types ---------------------------------------------------------------------------
  py::class_<TrackingErrors> te(m, "TrackingErrors", "Tracking errors of eq. (2) at one instant.");
  te.def(py::init<>());
  def_value_type(te, "TrackingErrors", field("xe", &TrackingErrors::xe, "x_d - x [m]"),
                 field("ye", &TrackingErrors::ye, "y_d - y [m]"),
                 field("e1", &TrackingErrors::e1, "distance error hypot(xe, ye) [m], eq. (2)"),
                 field("phi_d", &TrackingErrors::phi_d, "desired heading atan2(ye, xe) [rad]"),
                 field("e2", &TrackingErrors::e2,
                       "heading error wrap(phi_d - phi) in (-pi, pi] [rad], eq. (2)"));

  py::class_<InflexibleBounds> ib(m, "InflexibleBounds",
                                  "The inflexible bounds of eq. (3) at one instant, with their "
                                  "time derivatives; the constraint is -e_l < e < e_r.");
  ib.def(py::init<>());
  def_value_type(ib, "InflexibleBounds", field("e_r", &InflexibleBounds::e_r, "upper bound +e_r"),
                 field("e_l", &InflexibleBounds::e_l, "lower bound is -e_l"),
                 field("e_r_dot", &InflexibleBounds::e_r_dot, "e_r' [1/s]"),
                 field("e_l_dot", &InflexibleBounds::e_l_dot, "e_l' [1/s]"),
                 field("rho", &InflexibleBounds::rho, "rho(t), eq. (3)"),
                 field("rho_dot", &InflexibleBounds::rho_dot, "rho'(t)"));

  py::class_<Transformed> tf(m, "Transformed",
                             "Result of the error transformation (5)-(6) for one error.");
  tf.def(py::init<>());
  def_value_type(
      tf, "Transformed", field("zeta", &Transformed::zeta, "transformed error, eq. (6)"),
      field("q", &Transformed::q, "normalised position N / S in (-1, 1) (clipped when saturated)"),
      field("lam", &Transformed::lam, "Lambda = d zeta / d e"),
      field("lam_r", &Transformed::lam_r, "Lambda_r = d zeta / d ebar_r (< 0)"),
      field("lam_l", &Transformed::lam_l, "Lambda_l = d zeta / d ebar_l (> 0)"),
      field("saturated", &Transformed::saturated,
            "the error is at or beyond a flexible bound (or the band is empty)"));

  py::class_<AuxiliaryGains> ag(m, "AuxiliaryGains",
                                "Gains of eq. (7): c_r = S / (e + ebar_l) = -Lam / Lam_r, "
                                "c_l = S / (ebar_r - e) = Lam / Lam_l (+inf outside the band).");
  ag.def(py::init<>());
  def_value_type(ag, "AuxiliaryGains", field("c_r", &AuxiliaryGains::c_r, "c_r [-]"),
                 field("c_l", &AuxiliaryGains::c_l, "c_l [-]"));

  py::class_<CbfRow> cr(m, "CbfRow",
                        "The CBF (9) of one obstacle and its row A w <= b of QP (11).");
  cr.def(py::init<>());
  def_value_type(cr, "CbfRow", field("h", &CbfRow::h, "h_o, eq. (9) [m^2]"),
                 field("a", &CbfRow::a, "A_o = -beta_o sin(2 (phi - phi_o)) [m^2]"),
                 field("b", &CbfRow::b,
                       "b_o = 2 (p - p_o).(p' - p_o') - beta_o sin(2 (phi - phi_o)) phi_o' + "
                       "alpha h_o [m^2/s]"),
                 field("distance", &CbfRow::distance, "d_o = |p - p_o| [m]"),
                 field("phi_o", &CbfRow::phi_o, "bearing atan2(yo - y, xo - x) [rad]"),
                 field("phi_o_dot", &CbfRow::phi_o_dot, "phi_o' [rad/s]"));

  py::class_<FilterResult> fr(m, "FilterResult", "Solution of the one-variable QP (11).");
  fr.def(py::init<>());
  def_value_type(
      fr, "FilterResult", field("w", &FilterResult::w, "filtered angular speed w_opt [rad/s]"),
      field("lower", &FilterResult::lower, "max over A<0 rows of b/A (-inf when none) [rad/s]"),
      field("upper", &FilterResult::upper, "min over A>0 rows of b/A (+inf when none) [rad/s]"),
      field("feasible", &FilterResult::feasible, "QP (11) with the box has a solution"),
      field("modified", &FilterResult::modified, "w != w*"),
      field("violated", &FilterResult::violated, "rows with A w - b > tol (1 + |b|)"),
      field("max_violation", &FilterResult::max_violation,
            "max_k (A_k w - b_k)_+ at the returned w [m^2/s]"));

  // ---- functions ------------------------------------------------------------------------------
  // Overload order: float64 ndarrays (exact, no conversion), then Python numbers, then any
  // other array-like (lists, integer arrays), so that a float never becomes a 0-d array.
  const auto wrap_array = [](const py::array_t<double, py::array::forcecast>& a) {
    py::array_t<double> out(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()));
    const double* in = a.data();
    double* o = out.mutable_data();
    for (py::ssize_t k = 0; k < a.size(); ++k) o[k] = safetrack::wrap_angle(in[k]);
    return out;
  };
  m.def(
      "wrap_angle", [wrap_array](const py::array_t<double>& a) { return wrap_array(a); },
      py::arg("a").noconvert(), "Element-wise wrap of an array of angles [rad] to (-pi, pi].");
  m.def("wrap_angle", &safetrack::wrap_angle, py::arg("a"), "Wrap an angle [rad] to (-pi, pi].");
  m.def("wrap_angle", wrap_array, py::arg("a"),
        "Element-wise wrap of an array-like of angles [rad] to (-pi, pi].");

  m.def(
      "unicycle_derivative",
      [](const ArrayLike& pose, double u, double w) {
        return safetrack::unicycle_derivative(
            as_pose(pose, "unicycle_derivative()", "pose", Finite::any), u, w);
      },
      py::arg("pose"), py::arg("u"), py::arg("w"),
      "Right-hand side of eq. (1): (x', y', phi') = (u cos phi, u sin phi, w), ndarray (3,).");
  m.def(
      "integrate_rk4",
      [](const ArrayLike& pose, double u, double w, double dt) {
        return safetrack::integrate_rk4(as_pose(pose, "integrate_rk4()", "pose", Finite::any), u,
                                        w, dt);
      },
      py::arg("pose"), py::arg("u"), py::arg("w"),
        py::arg("dt"),
        "One RK4 step of eq. (1) with (u [m/s], w [rad/s]) held over dt [s]; pose [x, y, phi] "
        "-> ndarray (3,).");
  m.def(
      "integrate_exact",
      [](const ArrayLike& pose, double u, double w, double dt) {
        return safetrack::integrate_exact(as_pose(pose, "integrate_exact()", "pose", Finite::any),
                                          u, w, dt);
      },
      py::arg("pose"), py::arg("u"),
        py::arg("w"), py::arg("dt"),
        "Exact solution of eq. (1) for constant (u, w) over dt (a circular arc); -> ndarray (3,).");

  m.def(
      "tracking_errors",
      [](const ArrayLike& pose, const ArrayLike& p_d) {
        constexpr const char* fn = "tracking_errors()";
        return safetrack::tracking_errors(as_pose(pose, fn, "pose", Finite::any),
                                          as_vec2(p_d, fn, "p_d", Finite::any));
      },
      py::arg("pose"), py::arg("p_d"),
      "Errors of eq. (2) for pose [x, y, phi] and reference position p_d [m].");
  m.def(
      "reference_radial_speed",
      [](double phi_d, const ArrayLike& v_d) {
        return safetrack::reference_radial_speed(
            phi_d, as_vec2(v_d, "reference_radial_speed()", "v_d", Finite::any));
      },
      py::arg("phi_d"), py::arg("v_d"), "xd' cos(phi_d) + yd' sin(phi_d) [m/s].");
  m.def(
      "e1_dot",
      [](double phi_d, double e2, const ArrayLike& v_d, double u) {
        return safetrack::e1_dot(phi_d, e2, as_vec2(v_d, "e1_dot()", "v_d", Finite::any), u);
      },
      py::arg("phi_d"), py::arg("e2"), py::arg("v_d"), py::arg("u"),
      "e1' = xd' cos(phi_d) + yd' sin(phi_d) - u cos(e2) [m/s].");
  m.def(
      "phi_d_dot",
      [](double e1, double phi_d, double e2, const ArrayLike& v_d, double u) {
        return safetrack::phi_d_dot(e1, phi_d, e2, as_vec2(v_d, "phi_d_dot()", "v_d", Finite::any),
                                    u);
      },
      py::arg("e1"), py::arg("phi_d"), py::arg("e2"), py::arg("v_d"), py::arg("u"),
      "phi_d' = (yd' cos(phi_d) - xd' sin(phi_d) + u sin(e2)) / e1 [rad/s]; e1 > 0.");

  m.def("initial_sign", &safetrack::initial_sign, py::arg("e0"),
        "s = sign(e(t0)) of eq. (3) with sign(0) = +1.");
  m.def("performance_rho", &safetrack::performance_rho, py::arg("perf"), py::arg("elapsed"),
        "rho(t) of eq. (3); elapsed = t - t0 [s].");
  m.def("inflexible_bounds", &safetrack::inflexible_bounds, py::arg("perf"), py::arg("s"),
        py::arg("elapsed"),
        "Eq. (3) bounds and their derivatives; s = sign(e(t0)) in {-1, +1}; elapsed = t - t0 "
        "[s].");
  m.def("transform_error", &safetrack::transform_error, py::arg("e"), py::arg("ebar_r"),
        py::arg("ebar_l"), py::arg("q_max") = 1.0 - 1e-9,
        "Eqs. (5)-(6) with saturation at |N/S| >= q_max: zeta = tan(pi N / (2 S)) and the "
        "Lambdas.");

  m.def("proximity_tau", &safetrack::proximity_tau, py::arg("distance"), py::arg("radius"),
        py::arg("iota"), py::arg("tau_max") = 1e6,
        "Obstacle input of eq. (7): 0.5 (sign(r) + 1)(exp(r / (d - R)) - 1), r = iota R - d, "
        "capped at tau_max.");
  m.def("auxiliary_gains", &safetrack::auxiliary_gains, py::arg("e"), py::arg("ebar_r"),
        py::arg("ebar_l"), "Gains (c_r, c_l) of eq. (7).");
  m.def("eta_rate", &safetrack::eta_rate, py::arg("c"), py::arg("kappa"), py::arg("eta"),
        py::arg("tau"), "eta' of eq. (7) in gain form: c (-kappa eta + tau).");
  m.def("eta_step_exact", &safetrack::eta_step_exact, py::arg("eta"), py::arg("c"),
        py::arg("kappa"), py::arg("tau"), py::arg("dt"),
        "Exact step of eta' = c (-kappa eta + tau) with frozen c, tau over dt [s]; never "
        "negative.");
  m.def("guidance_feedback", &safetrack::guidance_feedback, py::arg("gain_L"), py::arg("kappa"),
        py::arg("transform"), py::arg("bounds"), py::arg("eta_r"), py::arg("eta_l"),
        py::arg("tau_r"), py::arg("tau_l"),
        "Speed-independent part of eq. (8): (L zeta + Lam_r e_r' + Lam_l e_l') / Lam + kappa "
        "(eta_r - eta_l) + tau_l - tau_r.");

  m.def(
      "cbf_row",
      [](const ArrayLike& pose, double u, const safetrack::Obstacle& obstacle, double alpha) {
        return safetrack::cbf_row(as_pose(pose, "cbf_row()", "pose", Finite::any), u, obstacle,
                                  alpha);
      },
      py::arg("pose"), py::arg("u"), py::arg("obstacle"),
        py::arg("alpha"),
        "CBF (9) and the row A w <= b of QP (11) for the robot at pose moving with surge u [m/s] "
        "(the obstacle's position is its current centre); alpha [1/s].");
  m.def("cbf_h_dot", &safetrack::cbf_h_dot, py::arg("row"), py::arg("w"), py::arg("alpha"),
        "h_o' along the motion for angular speed w: b - A w - alpha h [m^2/s].");

  m.def(
      "filter_angular_speed",
      [](double w_star, const ArrayLike& a_in, const ArrayLike& b_in, double w_max, double tol) {
        constexpr const char* fn = "filter_angular_speed()";
        const auto a = as_vector(a_in.obj, fn, "a");
        const auto b = as_vector(b_in.obj, fn, "b");
        if (a.size() != b.size())
          throw py::value_error("filter_angular_speed: a and b must be 1-D of equal length, got " +
                                std::to_string(a.size()) + " and " + std::to_string(b.size()));
        if (!(w_max > 0.0))
          throw py::value_error("w_max = " + fmt_value(w_max) +
                                " is out of range; allowed: (0, inf]");
        const auto n = static_cast<std::size_t>(a.size());
        for (std::size_t k = 0; k < n; ++k)
          if (!std::isfinite(a.data()[k]) || !std::isfinite(b.data()[k]))
            throw py::value_error("filter_angular_speed: row " + std::to_string(k) +
                                  " is not finite");
        if (!std::isfinite(w_star))
          throw py::value_error("filter_angular_speed: w_star must be finite");
        safetrack::AngularSpeedFilter f(n);
        return f.solve(w_star, a.data(), b.data(), n, w_max, nullptr, tol);
      },
      py::arg("w_star"), py::arg("a"), py::arg("b"),
      py::arg("w_max") = std::numeric_limits<double>::infinity(), py::arg("tol") = 1e-9,
      "Closed-form QP (11): argmin 0.5 (w - w*)^2 s.t. a_k w <= b_k, |w| <= w_max. Infeasible: "
      "least summed squared violation over the box (feasible = False).");
}

}  // namespace safetrack_py
