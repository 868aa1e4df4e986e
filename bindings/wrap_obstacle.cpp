//! \file wrap_obstacle.cpp
//! Circular obstacle (paper, "Problem Statement") with the heading weight of the CBF (9).

#include "common.hpp"

namespace safetrack_py {

void wrap_obstacle(py::module_& m) {
  using safetrack::Obstacle;
  py::class_<Obstacle> o(
      m, "Obstacle",
      "A circular obstacle: centre p_o, radius R_o, safety margin rho_o and heading weight "
      "beta_o of the position-heading CBF (9). Constant velocity: the centre at time t is "
      "position + velocity t. Plain struct: validate() or Controller.reset() check it.");
  o.def(py::init([](const ArrayLike& position, const ArrayLike& velocity, double radius,
                    double margin, double beta) {
          // Shapes are checked here; the values (finite, ranges) by validate() / reset(), as for
          // every field of this plain struct (a non-finite obstacle is a step's invalid_input).
          Obstacle ob;
          ob.position = as_vec2(position, "Obstacle()", "position", Finite::any);
          ob.velocity = as_vec2(velocity, "Obstacle()", "velocity", Finite::any);
          ob.radius = radius;
          ob.margin = margin;
          ob.beta = beta;
          return ob;
        }),
        py::arg("position"), py::arg("velocity") = py::make_tuple(0.0, 0.0),
        py::arg("radius") = 1.0, py::arg("margin") = 0.5, py::arg("beta") = 1.0,
        "position, velocity: array-likes of 2 [m], [m/s]; radius R_o [m] > 0; margin rho_o [m] "
        ">= 0; beta beta_o [m^2] >= 0.");
  def_value_type(o, "Obstacle",
                 field("position", &Obstacle::position, "centre p_o at t = 0 [m], ndarray (2,)"),
                 field("velocity", &Obstacle::velocity, "p_o' [m/s], ndarray (2,)"),
                 field("radius", &Obstacle::radius, "R_o [m], > 0"),
                 field("margin", &Obstacle::margin,
                       "rho_o [m], >= 0; the safe distance is R_o + rho_o"),
                 field("beta", &Obstacle::beta,
                       "beta_o [m^2], >= 0, weight of the heading term in (9)"));
  o.def("safe_radius", &Obstacle::safe_radius, "R_o + rho_o [m].");
  o.def(
      "position_at", [](const Obstacle& ob, double t) -> Vec2 { return ob.position_at(t); },
      py::arg("t"), "Centre at time t [s]: position + velocity t [m], ndarray (2,).");
  o.def(
      "at",
      [](const Obstacle& ob, double t) {
        Obstacle moved = ob;
        moved.position = ob.position_at(t);
        return moved;
      },
      py::arg("t"),
      "A copy whose position is the centre at time t (what Controller.step expects at t).");
  o.def(
      "validate",
      [](const Obstacle& ob) {
        const std::string why = safetrack::obstacle_error(ob);
        if (!why.empty()) throw std::invalid_argument(why);
      },
      "Raise ValueError if a parameter is out of range (finite position/velocity, radius > 0, "
      "margin >= 0, beta >= 0).");
}

}  // namespace safetrack_py
