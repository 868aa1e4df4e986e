//! \file wrap_status.cpp
//! The `status` submodule: the status bits of status.hpp as integer constants.

#include "common.hpp"

namespace safetrack_py {

void wrap_status(py::module_& m) {
  namespace st = safetrack::status;
  py::module_ s = m.def_submodule(
      "status",
      "Status bits returned with every Command (status.hpp); several may be set at once. "
      "safetrack.Status is the same set as an enum.IntFlag. bits: name -> value of every single "
      "bit; groups: the multi-bit groups (zero_command, guarantee_lost, all_bits); docs: name -> "
      "meaning.");
  // Generated from SAFETRACK_STATUS_BITS (status.hpp): no list is copied here.
  s.attr("ok") = py::int_(st::ok);
  py::dict single, docs;
  for (const st::BitInfo& b : st::kBits) {
    s.attr(b.name) = py::int_(b.value);
    single[b.name] = py::int_(b.value);
    docs[b.name] = b.doc;
  }
  py::dict groups;
  for (const st::BitInfo& g : st::kGroups) {
    s.attr(g.name) = py::int_(g.value);
    groups[g.name] = py::int_(g.value);
    docs[g.name] = g.doc;
  }
  s.attr("groups") = groups;
  s.attr("docs") = docs;
  s.attr("bits") = single;
  s.def("to_string", [](std::uint32_t value) { return st::to_string(value); }, py::arg("bits"),
        "'ok' or the names of the set bits joined by '|', e.g. 'bound_violation|u_saturated'.");
  s.def(
      "bit_name", [](std::uint32_t bit) { return std::string(st::bit_name(bit)); },
      py::arg("bit"), "Name of a single status bit ('unknown' for anything else).");
}

}  // namespace safetrack_py
