//! \file module.cpp
//! The extension module safetrack._core: one wrap_X per concept (see common.hpp).

#include "common.hpp"

#define STRINGIFY(x) #x
#define MACRO_STRINGIFY(x) STRINGIFY(x)

#ifndef SAFETRACK_VERSION_INFO
#define SAFETRACK_VERSION_INFO dev
#endif

// pybind11 3 takes module options; naming one (the default, the GIL is used) also avoids the
// -Wpedantic warning about an empty variadic macro argument.
#if PYBIND11_VERSION_MAJOR >= 3
#define SAFETRACK_PY_MODULE(name, var) PYBIND11_MODULE(name, var, py::mod_gil_used())
#else
#define SAFETRACK_PY_MODULE(name, var) PYBIND11_MODULE(name, var)
#endif

namespace safetrack_py {
void wrap_joint_filter(py::module_& m);   // wrap_joint_filter.cpp
void wrap_scenario_file(py::module_& m);  // wrap_scenario_file.cpp
}  // namespace safetrack_py

SAFETRACK_PY_MODULE(_core, m) {
  m.doc() =
      "safetrack._core: safety-critical, performance-guaranteed trajectory tracking for unicycle "
      "robots (flexible performance funnels, auxiliary system, position-heading CBF, analytic "
      "filter). Units: metres, seconds, radians. Equation numbers refer to the paper.";
  // Registration order matters: types used in later signatures and defaults come first.
  safetrack_py::wrap_status(m);
  safetrack_py::wrap_params(m);
  safetrack_py::wrap_obstacle(m);
  safetrack_py::wrap_trajectory(m);
  safetrack_py::wrap_functions(m);
  safetrack_py::wrap_controller(m);
  safetrack_py::wrap_wheels(m);
  safetrack_py::wrap_simulate(m);
  safetrack_py::wrap_joint_filter(m);
  safetrack_py::wrap_scenario_file(m);
  m.attr("__version__") = MACRO_STRINGIFY(SAFETRACK_VERSION_INFO);
}
