//! \file wrap_status.cpp
//! The `status` submodule: the status bits of status.hpp as integer constants.

#include "common.hpp"

namespace safetrack_py {

void wrap_status(py::module_& m) {
  namespace st = safetrack::status;
  py::module_ s = m.def_submodule(
      "status",
      "Status bits returned with every Command (status.hpp); several may be set at once. "
      "safetrack.Status is the same set as an enum.IntFlag.");
  struct Bit {
    const char* name;
    std::uint32_t value;
  };
  const Bit bits[] = {
      {"ok", st::ok},
      {"invalid_input", st::invalid_input},
      {"not_reset", st::not_reset},
      {"too_many_obstacles", st::too_many_obstacles},
      {"e1_floor", st::e1_floor},
      {"e2_singular", st::e2_singular},
      {"bound_violation", st::bound_violation},
      {"filter_infeasible", st::filter_infeasible},
      {"u_saturated", st::u_saturated},
      {"w_saturated", st::w_saturated},
      {"filter_active", st::filter_active},
      {"numerical_failure", st::numerical_failure},
      {"zero_command", st::zero_command},
      {"guarantee_lost", st::guarantee_lost},
      {"all_bits", st::all_bits},
  };
  py::dict single;
  for (const Bit& b : bits) {
    s.attr(b.name) = py::int_(b.value);
    const bool one_bit = b.value != 0 && (b.value & (b.value - 1)) == 0;
    if (one_bit) single[b.name] = py::int_(b.value);
  }
  s.attr("bits") = single;
  s.def("to_string", [](std::uint32_t value) { return st::to_string(value); }, py::arg("bits"),
        "'ok' or the names of the set bits joined by '|', e.g. 'bound_violation|u_saturated'.");
  s.def(
      "bit_name", [](std::uint32_t bit) { return std::string(st::bit_name(bit)); },
      py::arg("bit"), "Name of a single status bit ('unknown' for anything else).");
}

}  // namespace safetrack_py
