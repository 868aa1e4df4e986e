//! \file wrap_wheels.cpp
//! Wheel mappings (mecanum, differential) from the body command (u, w) to wheel speeds and back,
//! with the ratio-preserving saturation of wheels.hpp.

#include <limits>

#include "common.hpp"

namespace safetrack_py {

namespace {

//! One Python type for both platforms' WheelCommand (speeds has 4 or 2 entries).
struct WheelCommandPy {
  Eigen::VectorXd speeds;
  double u = 0.0;
  double w = 0.0;
  double scale = 1.0;
  bool saturated = false;
};

template <class W>
WheelCommandPy to_py(const safetrack::WheelCommand<W>& c) {
  WheelCommandPy out;
  out.speeds.resize(static_cast<Eigen::Index>(c.speeds.size()));
  for (std::size_t i = 0; i < c.speeds.size(); ++i)
    out.speeds[static_cast<Eigen::Index>(i)] = c.speeds[i];
  out.u = c.u;
  out.w = c.w;
  out.scale = c.scale;
  out.saturated = c.saturated;
  return out;
}

template <class W>
void def_common(py::class_<W>& cls, const char* order) {
  cls.def("validate", &W::validate,
          "Raise ValueError naming the first parameter out of range.");
  cls.def(
      "inverse",
      [](const W& wh, double vx, double vy, double w) {
        const auto s = wh.inverse(vx, vy, w);
        return to_array(s.begin(), s.size());
      },
      py::arg("vx"), py::arg("vy") = 0.0, py::arg("w") = 0.0,
      (std::string("Inverse kinematics for a body twist (vx, vy [m/s], w [rad/s]) without "
                   "saturation: wheel speeds [rad/s], ndarray in the order ") +
       order + ".")
          .c_str());
  cls.def(
      "forward",
      [fn = py::str(cls.attr("__name__")).cast<std::string>() + ".forward()",
       order = std::string(order)](const W& wh, const ArrayLike& speeds) {
        const auto v = wh.forward(
            as_doubles<W::count>(speeds, fn.c_str(), "speeds", order.c_str(), Finite::any));
        return to_array(v.begin(), 3);
      },
      py::arg("speeds"),
      (std::string("Forward kinematics: body (vx, vy, w) from the wheel speeds [rad/s] in the "
                   "order ") +
       order + "; ndarray (3,).")
          .c_str());
  cls.def(
      "command",
      [](const W& wh, double u, double w) { return to_py(safetrack::wheel_command(wh, u, w)); },
      py::arg("u"), py::arg("w"),
      "Wheel speeds for the unicycle command (u [m/s], w [rad/s]), saturated by one common "
      "scale so that u / w (the path curvature) is kept.");
  cls.def_property_readonly_static(
      "count", [](const py::object&) { return W::count; }, "Number of wheels.");
}

}  // namespace

void wrap_wheels(py::module_& m) {
  using safetrack::DifferentialWheels;
  using safetrack::MecanumWheels;
  const double inf = std::numeric_limits<double>::infinity();

  py::class_<WheelCommandPy> wc(m, "WheelCommand",
                                "Wheel speeds for a unicycle command after saturation.");
  wc.def(py::init<>());
  def_value_type(wc, "WheelCommand",
                 field("speeds", &WheelCommandPy::speeds, "wheel speeds [rad/s], ndarray"),
                 field("u", &WheelCommandPy::u, "surge speed actually commanded [m/s]"),
                 field("w", &WheelCommandPy::w, "angular speed actually commanded [rad/s]"),
                 field("scale", &WheelCommandPy::scale, "common factor applied (1: none)"),
                 field("saturated", &WheelCommandPy::saturated, "a wheel hit max_wheel_speed"));

  py::class_<MecanumWheels> mec(
      m, "MecanumWheels",
      "Mecanum platform (the paper's experiment robot). Wheel order FL, FR, RL, RR; body x "
      "forward, y left; w_FL = (vx - vy - k w) / r, w_FR = (vx + vy + k w) / r, w_RL = (vx + vy "
      "- k w) / r, w_RR = (vx - vy + k w) / r, k = lx + ly. Plain struct: validate() checks it.");
  mec.def(py::init([](double lx, double ly, double radius, double max_wheel_speed) {
            return MecanumWheels{lx, ly, radius, max_wheel_speed};
          }),
          py::arg("lx") = 0.1, py::arg("ly") = 0.1, py::arg("radius") = 0.03,
          py::arg("max_wheel_speed") = inf,
          "lx, ly: half wheelbase / half track [m]; radius [m]; max_wheel_speed [rad/s].");
  def_value_type(mec, "MecanumWheels",
                 field("lx", &MecanumWheels::lx, "half the wheelbase [m], > 0"),
                 field("ly", &MecanumWheels::ly, "half the track width [m], > 0"),
                 field("radius", &MecanumWheels::radius, "wheel radius [m], > 0"),
                 field("max_wheel_speed", &MecanumWheels::max_wheel_speed, "[rad/s], > 0"));
  def_common(mec, "(FL, FR, RL, RR)");

  py::class_<DifferentialWheels> dif(
      m, "DifferentialWheels",
      "Differential drive, wheel order (left, right): w_L = (u - w b / 2) / r, w_R = (u + w b / "
      "2) / r. Plain struct: validate() checks it. vy of inverse() is ignored.");
  dif.def(py::init([](double track_width, double radius, double max_wheel_speed) {
            return DifferentialWheels{track_width, radius, max_wheel_speed};
          }),
          py::arg("track_width") = 0.3, py::arg("radius") = 0.05,
          py::arg("max_wheel_speed") = inf,
          "track_width b [m]; radius [m]; max_wheel_speed [rad/s].");
  def_value_type(dif, "DifferentialWheels",
                 field("track_width", &DifferentialWheels::track_width,
                       "distance between the wheels [m], > 0"),
                 field("radius", &DifferentialWheels::radius, "wheel radius [m], > 0"),
                 field("max_wheel_speed", &DifferentialWheels::max_wheel_speed, "[rad/s], > 0"));
  def_common(dif, "(left, right)");
}

}  // namespace safetrack_py
