//! \file wrap_joint_filter.cpp
//! The joint (u, w) CBF row (cbf_joint.hpp) and the exact two-variable filter (joint_filter.hpp).

#include <safetrack/cbf_joint.hpp>
#include <safetrack/joint_filter.hpp>

#include "common.hpp"

namespace safetrack_py {

namespace {

using safetrack::JointFilter;
using safetrack::JointFilterConfig;
using safetrack::JointFilterResult;
using safetrack::JointRowState;

using DoubleArray = ContiguousArray;

//! A result plus the per-row states of that solve.
struct JointSolution {
  JointFilterResult r;
  py::array_t<std::uint8_t> row_state;
};

//! A filter owning its configuration; solve() validates its arrays (ValueError).
class PyJointFilter {
 public:
  explicit PyJointFilter(const JointFilterConfig& c) : f_(c), state_(c.capacity) {}

  const JointFilterConfig& config() const { return f_.config(); }

  JointSolution solve(double u_star, double w_star, const ArrayLike& a_u_in,
                      const ArrayLike& a_w_in, const ArrayLike& b_in) {
    constexpr const char* fn = "JointFilter.solve()";
    const DoubleArray a_u = as_vector(a_u_in.obj, fn, "a_u");
    const DoubleArray a_w = as_vector(a_w_in.obj, fn, "a_w");
    const DoubleArray b = as_vector(b_in.obj, fn, "b");
    if (a_u.size() != a_w.size() || a_u.size() != b.size())
      throw py::value_error("JointFilter.solve: a_u, a_w, b must be 1-D of equal length, got "
                            "shapes of sizes " + std::to_string(a_u.size()) + ", " +
                            std::to_string(a_w.size()) + ", " + std::to_string(b.size()));
    const auto n = static_cast<std::size_t>(a_u.size());
    if (n > f_.capacity())
      throw py::value_error("JointFilter.solve: " + std::to_string(n) +
                            " rows exceed capacity = " + std::to_string(f_.capacity()));
    if (!std::isfinite(u_star)) throw py::value_error("u_star = " + fmt_value(u_star) + " must be finite");
    if (!std::isfinite(w_star)) throw py::value_error("w_star = " + fmt_value(w_star) + " must be finite");
    const double* pu = a_u.data();
    const double* pw = a_w.data();
    const double* pb = b.data();
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(pu[k]) || !std::isfinite(pw[k]) || !std::isfinite(pb[k]))
        throw py::value_error("JointFilter.solve: row " + std::to_string(k) + " (a_u = " +
                              fmt_value(pu[k]) + ", a_w = " + fmt_value(pw[k]) + ", b = " +
                              fmt_value(pb[k]) + ") is not finite");
    JointSolution s;
    s.r = f_.solve(u_star, w_star, pu, pw, pb, n, state_.data());
    s.row_state = py::array_t<std::uint8_t>(static_cast<py::ssize_t>(n));
    std::uint8_t* out = s.row_state.mutable_data();
    for (std::size_t k = 0; k < n; ++k) out[k] = static_cast<std::uint8_t>(state_[k]);
    py::array ro = s.row_state;
    set_readonly(ro);
    return s;
  }

 private:
  JointFilter f_;
  std::vector<JointRowState> state_;
};

//! Build a configuration; capacity is checked here (a negative int is a ValueError, not a
//! TypeError), the rest by JointFilter's constructor.
JointFilterConfig make_config(long long capacity, double q_u, double q_w, double u_max,
                              double w_max, double tol) {
  if (capacity < 0 || capacity > (1LL << 24))
    throw py::value_error("capacity = " + std::to_string(capacity) +
                          " is out of range; allowed: [0, 16777216]");
  JointFilterConfig c;
  c.capacity = static_cast<std::size_t>(capacity);
  c.q_u = q_u;
  c.q_w = q_w;
  c.u_max = u_max;
  c.w_max = w_max;
  c.tol = tol;
  return c;
}

}  // namespace

void wrap_joint_filter(py::module_& m) {
  using safetrack::JointCbfRow;

  py::class_<JointCbfRow> jr(
      m, "JointCbfRow",
      "The CBF (9) of one obstacle as the half-plane a_u u + a_w w <= b in both inputs "
      "(docs/safe_law.md): h' + alpha h >= 0 with the obstacle's motion included.");
  jr.def(py::init<>());
  def_value_type(jr, "JointCbfRow", field("h", &JointCbfRow::h, "h_o, eq. (9) [m^2]"),
                 field("a_u", &JointCbfRow::a_u,
                       "coefficient of u: 2 c (d - beta s^2 / d), c, s = cos, sin(phi - phi_o) [m]"),
                 field("a_w", &JointCbfRow::a_w, "coefficient of w: -beta sin 2(phi - phi_o) [m^2]"),
                 field("b", &JointCbfRow::b,
                       "2 (p_o - p).p_o' - beta sin 2(phi - phi_o) nu_o + alpha h [m^2/s]"),
                 field("distance", &JointCbfRow::distance, "d_o = |p - p_o| [m]"),
                 field("nu_o", &JointCbfRow::nu_o,
                       "the obstacle's part of phi_o': ((p_o - p) x p_o') / d^2 [rad/s]"));

  m.def(
      "cbf_joint_row",
      [](const ArrayLike& pose, const safetrack::Obstacle& obstacle, double alpha) {
        return safetrack::cbf_joint_row(as_pose(pose, "cbf_joint_row()", "pose", Finite::any),
                                        obstacle, alpha);
      },
      py::arg("pose"), py::arg("obstacle"),
        py::arg("alpha"),
        "The joint row a_u u + a_w w <= b of obstacle (its current centre and velocity) for the "
        "robot at pose [x, y, phi]; alpha [1/s].");
  m.def("cbf_joint_h_dot", &safetrack::cbf_joint_h_dot, py::arg("row"), py::arg("u"),
        py::arg("w"), py::arg("alpha"),
        "h_o' [m^2/s] with inputs (u, w): b - alpha h - a_u u - a_w w.");
  m.def(
      "cbf_joint_rows",
      [](const ArrayLike& pose_in, const ObstaclesArg<true>& obstacles_in, double alpha) {
        constexpr const char* fn = "cbf_joint_rows()";
        const safetrack::Pose pose = as_pose(pose_in, fn, "pose", Finite::any);
        const ObstaclesIn obstacles = as_obstacles(obstacles_in, fn, "obstacles");
        const std::size_t n = obstacles.v.size();
        py::array_t<double> h(static_cast<py::ssize_t>(n)), au(static_cast<py::ssize_t>(n)),
            aw(static_cast<py::ssize_t>(n)), b(static_cast<py::ssize_t>(n));
        const double cphi = std::cos(pose.phi), sphi = std::sin(pose.phi);
        for (std::size_t k = 0; k < n; ++k) {
          const JointCbfRow r = safetrack::detail::cbf_joint_row_impl(pose.x, pose.y, cphi, sphi,
                                                                      obstacles.v[k], alpha);
          h.mutable_data()[k] = r.h;
          au.mutable_data()[k] = r.a_u;
          aw.mutable_data()[k] = r.a_w;
          b.mutable_data()[k] = r.b;
        }
        return py::make_tuple(h, au, aw, b);
      },
      py::arg("pose"), py::arg("obstacles"), py::arg("alpha"),
      "The joint rows of a sequence of obstacles: (h, a_u, a_w, b), four ndarrays (n,).");

  py::class_<JointFilterConfig> cfg(
      m, "JointFilterConfig",
      "Configuration of JointFilter: capacity (rows), weights q_u, q_w of (u - u*)^2 and "
      "(w - w*)^2, box |u| <= u_max, |w| <= w_max (inf: none; 0: input fixed at 0), tol.");
  cfg.def(py::init(&make_config),
          py::arg("capacity") = 0, py::arg("q_u") = 1.0, py::arg("q_w") = 1.0,
          py::arg("u_max") = safetrack::kInf, py::arg("w_max") = safetrack::kInf,
          py::arg("tol") = 1e-10, "Plain values; JointFilter(config) validates them.");
  def_value_type(cfg, "JointFilterConfig",
                 field("capacity", &JointFilterConfig::capacity, "maximum rows per solve"),
                 field("q_u", &JointFilterConfig::q_u, "weight of (u - u*)^2 [s^2/m^2], [1e-9, 1e9]"),
                 field("q_w", &JointFilterConfig::q_w, "weight of (w - w*)^2 [s^2/rad^2], [1e-9, 1e9]"),
                 field("u_max", &JointFilterConfig::u_max, "|u| <= u_max [m/s], [0, inf]"),
                 field("w_max", &JointFilterConfig::w_max, "|w| <= w_max [rad/s], [0, inf]"),
                 field("tol", &JointFilterConfig::tol, "relative feasibility tolerance, [1e-15, 1e-3]"));

  py::enum_<JointRowState>(m, "JointRowState", "Per-row outcome of JointFilter.solve.")
      .value("inactive", JointRowState::inactive, "enforced, with slack")
      .value("active", JointRowState::active, "enforced and binding")
      .value("dropped", JointRowState::dropped,
             "not enforced: a zero row with b < 0, or inconsistent with the box and the rows "
             "before it");

  py::class_<JointSolution> res(m, "JointFilterResult",
                                "Solution of JointFilter.solve (read-only).");
  res.def_property_readonly("u", [](const JointSolution& s) { return s.r.u; },
                            "filtered surge speed [m/s]");
  res.def_property_readonly("w", [](const JointSolution& s) { return s.r.w; },
                            "filtered angular speed [rad/s]");
  res.def_property_readonly("feasible", [](const JointSolution& s) { return s.r.feasible; },
                            "every row holds at (u, w): no row dropped");
  res.def_property_readonly("modified", [](const JointSolution& s) { return s.r.modified; },
                            "(u, w) != (u*, w*)");
  res.def_property_readonly("u_saturated", [](const JointSolution& s) { return s.r.u_saturated; },
                            "|u| = u_max");
  res.def_property_readonly("w_saturated", [](const JointSolution& s) { return s.r.w_saturated; },
                            "|w| = w_max");
  res.def_property_readonly("active", [](const JointSolution& s) { return s.r.active; },
                            "number of binding rows");
  res.def_property_readonly("dropped", [](const JointSolution& s) { return s.r.dropped; },
                            "number of rows not enforced");
  res.def_property_readonly("violated", [](const JointSolution& s) { return s.r.violated; },
                            "rows violated above tolerance at (u, w)");
  res.def_property_readonly("max_violation",
                            [](const JointSolution& s) { return s.r.max_violation; },
                            "max_k (a_u u + a_w w - b)_+ [m^2/s]");
  res.def_property_readonly("row_state", [](const JointSolution& s) { return s.row_state; },
                            "per-row JointRowState values (0 inactive, 1 active, 2 dropped), "
                            "ndarray[uint8] (n,)");
  res.def("__repr__", [](const JointSolution& s) {
    return "JointFilterResult(u=" + fmt_value(s.r.u) + ", w=" + fmt_value(s.r.w) +
           ", feasible=" + fmt_value(s.r.feasible) + ", active=" + fmt_value(s.r.active) +
           ", dropped=" + fmt_value(s.r.dropped) + ")";
  });

  py::class_<PyJointFilter> jf(
      m, "JointFilter",
      "Exact two-variable CBF filter: argmin q_u (u - u*)^2 + q_w (w - w*)^2 s.t. "
      "a_u[k] u + a_w[k] w <= b[k] and the box, in closed form (docs/safe_law.md). Rows that "
      "leave no point in the box with the rows before them are dropped (feasible = False).");
  jf.def(py::init<const JointFilterConfig&>(), py::arg("config"),
         "ValueError names the parameter, its value and the allowed range.");
  jf.def(py::init([](long long capacity, double q_u, double q_w, double u_max, double w_max,
                     double tol) {
           return PyJointFilter(make_config(capacity, q_u, q_w, u_max, w_max, tol));
         }),
         py::arg("capacity"), py::arg("q_u") = 1.0, py::arg("q_w") = 1.0,
         py::arg("u_max") = safetrack::kInf, py::arg("w_max") = safetrack::kInf,
         py::arg("tol") = 1e-10,
         "Keyword form of JointFilter(JointFilterConfig(...)); ValueError on a bad value.");
  jf.def_property_readonly("config", &PyJointFilter::config, "the validated configuration");
  jf.def("solve", &PyJointFilter::solve, py::arg("u_star"), py::arg("w_star"), py::arg("a_u"),
         py::arg("a_w"), py::arg("b"),
         "Filter (u*, w*) through the rows a_u u + a_w w <= b (array-likes of equal length <= "
         "capacity, finite; ValueError otherwise). Returns a JointFilterResult.");
}

}  // namespace safetrack_py
