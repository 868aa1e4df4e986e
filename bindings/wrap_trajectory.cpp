//! \file wrap_trajectory.cpp
//! Reference trajectories p_d(t) with p_d'(t): Sinusoid, Line, Circle, Lemniscate,
//! SampledTrajectory, and the Trajectory wrapper that holds any of them.

#include "common.hpp"

namespace safetrack_py {

namespace {

using RowsX2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

using ArrayPair = py::typing::Tuple<py::array_t<double>, py::array_t<double>>;

template <class T>
ArrayPair sample_one(const T& traj, double t) {
  const safetrack::ReferenceSample s = traj.sample(t);
  return py::make_tuple(to_array({s.position.x(), s.position.y()}),
                        to_array({s.velocity.x(), s.velocity.y()}));
}

template <class T>
ArrayPair sample_many(const T& traj, const py::array_t<double, py::array::forcecast>& ts) {
  const auto n = ts.size();
  py::array_t<double> p({n, py::ssize_t{2}});
  py::array_t<double> v({n, py::ssize_t{2}});
  const double* t = ts.data();
  double* pp = p.mutable_data();
  double* vv = v.mutable_data();
  // ts may be any shape; forcecast gives a C-contiguous float64 copy when needed.
  for (py::ssize_t k = 0; k < n; ++k) {
    const safetrack::ReferenceSample s = traj.sample(t[k]);
    pp[2 * k] = s.position.x();
    pp[2 * k + 1] = s.position.y();
    vv[2 * k] = s.velocity.x();
    vv[2 * k + 1] = s.velocity.y();
  }
  return py::make_tuple(p, v);
}

template <class T>
void def_sampling(py::class_<T>& cls) {
  cls.def("sample", &sample_one<T>, py::arg("t"),
          "(p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].");
  cls.def("sample_many", &sample_many<T>, py::arg("ts"),
          "(positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.");
}

std::vector<Vec2> rows_to_vec2(const py::array_t<double, py::array::forcecast>& a,
                               const char* name, py::ssize_t expected_rows) {
  if (a.ndim() != 2 || a.shape(1) != 2)
    throw py::value_error(std::string("SampledTrajectory: ") + name +
                          " must have shape (N, 2), got ndim " + std::to_string(a.ndim()));
  if (expected_rows >= 0 && a.shape(0) != expected_rows)
    throw py::value_error(std::string("SampledTrajectory: ") + name + " has " +
                          std::to_string(a.shape(0)) + " rows; times has " +
                          std::to_string(expected_rows));
  auto r = a.unchecked<2>();
  std::vector<Vec2> out(static_cast<std::size_t>(a.shape(0)));
  for (py::ssize_t k = 0; k < a.shape(0); ++k)
    out[static_cast<std::size_t>(k)] = Vec2(r(k, 0), r(k, 1));
  return out;
}

py::array_t<double> vec2_rows(const std::vector<Vec2>& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t{2}});
  double* p = a.mutable_data();
  for (std::size_t k = 0; k < v.size(); ++k) {
    p[2 * k] = v[k].x();
    p[2 * k + 1] = v[k].y();
  }
  return a;
}

//! Velocities by central differences (one-sided at the ends) for SampledTrajectory.
std::vector<Vec2> estimate_velocities(const std::vector<double>& t, const std::vector<Vec2>& p) {
  const std::size_t n = t.size();
  std::vector<Vec2> v(n, Vec2::Zero());
  if (n < 2 || p.size() != n) return v;
  v[0] = (p[1] - p[0]) / (t[1] - t[0]);
  v[n - 1] = (p[n - 1] - p[n - 2]) / (t[n - 1] - t[n - 2]);
  for (std::size_t k = 1; k + 1 < n; ++k) v[k] = (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1]);
  return v;
}

std::string repr_sampled(const safetrack::SampledTrajectory& s) {
  const auto& t = s.times();
  std::string r = "SampledTrajectory(n=" + std::to_string(t.size());
  if (!t.empty()) r += ", t=[" + fmt_value(t.front()) + ", " + fmt_value(t.back()) + "]";
  return r + ")";
}

}  // namespace

void wrap_trajectory(py::module_& m) {
  using safetrack::Circle;
  using safetrack::Lemniscate;
  using safetrack::Line;
  using safetrack::SampledTrajectory;
  using safetrack::Sinusoid;
  using safetrack::Trajectory;

  py::class_<Sinusoid> sin(m, "Sinusoid",
                           "The paper's reference (section A): p_d = (x0 + vx t, y0 + amplitude "
                           "sin(omega t)). Paper values are the defaults.");
  sin.def(py::init([](double vx, double amplitude, double omega, double x0, double y0) {
            return Sinusoid{vx, amplitude, omega, x0, y0};
          }),
          py::arg("vx") = 0.5, py::arg("amplitude") = -10.0, py::arg("omega") = 0.05,
          py::arg("x0") = 0.0, py::arg("y0") = 0.0,
          "vx [m/s], amplitude [m], omega [rad/s], x0, y0 [m].");
  def_value_type(sin, "Sinusoid", field("vx", &Sinusoid::vx, "[m/s]"),
                 field("amplitude", &Sinusoid::amplitude, "[m]"),
                 field("omega", &Sinusoid::omega, "[rad/s]"), field("x0", &Sinusoid::x0, "[m]"),
                 field("y0", &Sinusoid::y0, "[m]"));
  def_sampling(sin);

  py::class_<Line> line(m, "Line", "Straight line p_d = start + velocity t.");
  line.def(py::init([](const ArrayLike& start, const ArrayLike& velocity) {
             return Line{as_vec2(start, "Line()", "start"), as_vec2(velocity, "Line()", "velocity")};
           }),
           py::arg("start") = py::make_tuple(0.0, 0.0),
           py::arg("velocity") = py::make_tuple(1.0, 0.0),
           "start [m], velocity [m/s]: array-likes of 2.");
  def_value_type(line, "Line", field("start", &Line::start, "[m], ndarray (2,)"),
                 field("velocity", &Line::velocity, "[m/s], ndarray (2,)"));
  def_sampling(line);

  py::class_<Circle> circle(m, "Circle",
                            "Circle p_d = center + radius (cos(omega t + phase), sin(omega t + "
                            "phase)); omega < 0 is clockwise.");
  circle.def(py::init([](const ArrayLike& center, double radius, double omega, double phase) {
               return Circle{as_vec2(center, "Circle()", "center"), radius, omega, phase};
             }),
             py::arg("center") = py::make_tuple(0.0, 0.0), py::arg("radius") = 1.0,
             py::arg("omega") = 0.1, py::arg("phase") = 0.0,
             "center [m] (array-like of 2), radius [m], omega [rad/s], phase [rad].");
  def_value_type(circle, "Circle", field("center", &Circle::center, "[m], ndarray (2,)"),
                 field("radius", &Circle::radius, "[m]"),
                 field("omega", &Circle::omega, "[rad/s]"),
                 field("phase", &Circle::phase, "[rad]"));
  def_sampling(circle);

  py::class_<Lemniscate> lem(m, "Lemniscate",
                             "Lemniscate of Gerono (figure eight): p_d = center + (a sin(omega t), "
                             "(a / 2) sin(2 omega t)); width 2a, height a.");
  lem.def(py::init([](const ArrayLike& center, double a, double omega) {
            return Lemniscate{as_vec2(center, "Lemniscate()", "center"), a, omega};
          }),
          py::arg("center") = py::make_tuple(0.0, 0.0), py::arg("a") = 1.0,
          py::arg("omega") = 0.1, "center [m] (array-like of 2), a half width [m], omega [rad/s].");
  def_value_type(lem, "Lemniscate", field("center", &Lemniscate::center, "[m], ndarray (2,)"),
                 field("a", &Lemniscate::a, "half width [m]"),
                 field("omega", &Lemniscate::omega, "[rad/s]"));
  def_sampling(lem);

  py::class_<SampledTrajectory> st(
      m, "SampledTrajectory",
      "A C1 trajectory through samples (t_k, p_k, v_k): cubic Hermite interpolation per "
      "interval. Before the first time the first sample is held, after the last the last one, "
      "both with zero velocity.");
  st.def(py::init([](const py::array_t<double, py::array::forcecast>& times,
                     const py::array_t<double, py::array::forcecast>& positions,
                     const std::optional<py::array_t<double, py::array::forcecast>>& velocities) {
           if (times.ndim() != 1)
             throw py::value_error("SampledTrajectory: times must be 1-D, got ndim " +
                                   std::to_string(times.ndim()));
           std::vector<double> t(times.data(), times.data() + times.size());
           std::vector<Vec2> p = rows_to_vec2(positions, "positions", times.shape(0));
           std::vector<Vec2> v = velocities
                                     ? rows_to_vec2(*velocities, "velocities", times.shape(0))
                                     : estimate_velocities(t, p);
           return SampledTrajectory(std::move(t), std::move(p), std::move(v));
         }),
         py::arg("times"), py::arg("positions"), py::arg("velocities") = py::none(),
         "times (N,) strictly increasing [s], positions (N, 2) [m], velocities (N, 2) [m/s] "
         "(None: central differences). ValueError for inconsistent or non-finite input.");
  st.def_property_readonly(
      "times",
      [](const SampledTrajectory& s) { return to_array(s.times().begin(), s.times().size()); },
      "Sample times (N,) [s] (a copy).");
  st.def_property_readonly(
      "positions", [](const SampledTrajectory& s) { return vec2_rows(s.positions()); },
      "Sample positions (N, 2) [m] (a copy).");
  st.def_property_readonly(
      "velocities", [](const SampledTrajectory& s) { return vec2_rows(s.velocities()); },
      "Sample velocities (N, 2) [m/s] (a copy).");
  st.def("__repr__", &repr_sampled);
  st.def(
      "__eq__",
      [](const SampledTrajectory& a, const py::object& other) {
        if (!py::isinstance<SampledTrajectory>(other)) return EqResult{2};
        const auto& b = other.cast<const SampledTrajectory&>();
        return EqResult{a.times() == b.times() && a.positions() == b.positions() &&
                                a.velocities() == b.velocities()
                            ? 1
                            : 0};
      },
      py::arg("other"), "Sample-wise equality (NotImplemented for other types).");
  st.def(py::pickle(
      [](const SampledTrajectory& s) {
        return py::make_tuple(to_array(s.times().begin(), s.times().size()),
                              vec2_rows(s.positions()), vec2_rows(s.velocities()));
      },
      [](const py::tuple& t) {
        if (t.size() != 3) throw std::invalid_argument("SampledTrajectory: bad pickled state");
        auto times = t[0].cast<py::array_t<double, py::array::forcecast>>();
        std::vector<double> tv(times.data(), times.data() + times.size());
        return SampledTrajectory(
            std::move(tv),
            rows_to_vec2(t[1].cast<py::array_t<double, py::array::forcecast>>(), "positions", -1),
            rows_to_vec2(t[2].cast<py::array_t<double, py::array::forcecast>>(), "velocities",
                         -1));
      }));
  def_sampling(st);

  // ---- Trajectory (any of the above) ---------------------------------------------------------
  py::class_<Trajectory> tr(
      m, "Trajectory",
      "Any reference trajectory (Sinusoid, Line, Circle, Lemniscate, SampledTrajectory). Every "
      "function taking a Trajectory also accepts those types directly (implicit conversion).");
  tr.def(py::init<>(), "The paper's Sinusoid().");
  tr.def(py::init<Sinusoid>(), py::arg("trajectory"));
  tr.def(py::init<Line>(), py::arg("trajectory"));
  tr.def(py::init<Circle>(), py::arg("trajectory"));
  tr.def(py::init<Lemniscate>(), py::arg("trajectory"));
  tr.def(py::init<SampledTrajectory>(), py::arg("trajectory"));
  tr.def(py::init<const Trajectory&>(), py::arg("trajectory"), "A copy.");
  py::implicitly_convertible<Sinusoid, Trajectory>();
  py::implicitly_convertible<Line, Trajectory>();
  py::implicitly_convertible<Circle, Trajectory>();
  py::implicitly_convertible<Lemniscate, Trajectory>();
  py::implicitly_convertible<SampledTrajectory, Trajectory>();
  def_sampling(tr);
  tr.def_property_readonly(
      "value",
      [](const Trajectory& t) -> py::typing::Union<Sinusoid, Line, Circle, Lemniscate,
                                                   SampledTrajectory> {
        return std::visit([](const auto& x) { return py::cast(x); }, t.variant());
      },
      "A copy of the held trajectory object.");
  tr.def_property_readonly(
      "kind",
      [](const Trajectory& t) {
        py::object held = std::visit([](const auto& x) { return py::cast(x); }, t.variant());
        return py::type::of(held).attr("__name__").cast<std::string>();
      },
      "Class name of the held trajectory, e.g. 'Sinusoid'.");
  tr.def("__repr__", [](const Trajectory& t) {
    return "Trajectory(" +
           py::repr(std::visit([](const auto& x) { return py::cast(x); }, t.variant()))
               .cast<std::string>() +
           ")";
  });
  tr.def(py::pickle(
      [](const Trajectory& t) {
        return py::make_tuple(
            std::visit([](const auto& x) { return py::cast(x); }, t.variant()));
      },
      [](const py::tuple& s) {
        if (s.size() != 1) throw std::invalid_argument("Trajectory: bad pickled state");
        return s[0].cast<Trajectory>();
      }));
}

}  // namespace safetrack_py
