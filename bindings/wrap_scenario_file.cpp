//! \file wrap_scenario_file.cpp
//! The scenario-file reader and writer (include/safetrack/io/scenario_file.hpp, toml++):
//! safetrack.scenarios is a view over these functions.

#include <safetrack/io/scenario_file.hpp>

#include "common.hpp"

namespace safetrack_py {

namespace {

namespace io = safetrack::io;

//! A TOML node as the Python value tomllib gives (dict, list, str, int, float, bool, datetime).
//! The document's depth is bounded (io::kMaxDepth) before this runs.
py::object to_python(const toml::node& n) {
  if (const toml::table* t = n.as_table()) {
    py::dict d;
    for (auto&& entry : *t) d[py::str(std::string(entry.first.str()))] = to_python(entry.second);
    return std::move(d);
  }
  if (const toml::array* a = n.as_array()) {
    py::list l;
    for (const toml::node& e : *a) l.append(to_python(e));
    return std::move(l);
  }
  if (const auto* s = n.as_string()) return py::str(s->get());
  if (const auto* i = n.as_integer()) return py::int_(i->get());
  if (const auto* f = n.as_floating_point()) return py::float_(f->get());
  if (const auto* b = n.as_boolean()) return py::bool_(b->get());
  py::module_ dt = py::module_::import("datetime");
  auto date = [&](const toml::date& d) { return dt.attr("date")(d.year, d.month, d.day); };
  auto time = [&](const toml::time& t, py::object tz) {
    return dt.attr("time")(t.hour, t.minute, t.second, t.nanosecond / 1000, tz);
  };
  if (const auto* d = n.as_date()) return date(d->get());
  if (const auto* t = n.as_time()) return time(t->get(), py::none());
  const toml::date_time& v = n.as_date_time()->get();
  py::object tz = py::none();
  if (v.offset)
    tz = dt.attr("timezone")(dt.attr("timedelta")(py::arg("minutes") = v.offset->minutes));
  return dt.attr("datetime").attr("combine")(date(v.date), time(v.time, tz));
}

py::object reference_object(const safetrack::Trajectory& r) {
  return std::visit([](const auto& x) { return py::cast(x); }, r.variant());
}

py::object optional_str(const std::optional<std::string>& s) {
  return s ? py::object(py::str(*s)) : py::object(py::none());
}

//! A ScenarioFile as a dict of the values safetrack.scenarios.Scenario holds.
py::dict scenario_dict(const io::ScenarioFile& s) {
  py::dict d;
  d["name"] = s.name;
  d["description"] = s.description;
  d["t0"] = s.t0;
  d["t_final"] = s.t_final;
  d["dt"] = s.dt;
  d["reference"] = reference_object(s.reference);
  d["reference_type"] = s.reference_type;
  d["robot_name"] = optional_str(s.robot_name);
  d["initial_pose"] = to_array({s.initial_pose[0], s.initial_pose[1], s.initial_pose[2]});
  if (s.wheel_type == io::WheelType::mecanum)
    d["wheels"] = py::cast(s.mecanum);
  else if (s.wheel_type == io::WheelType::differential)
    d["wheels"] = py::cast(s.differential);
  else
    d["wheels"] = py::none();
  py::list obstacles, names;
  for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
    obstacles.append(py::cast(s.obstacles[k]));
    names.append(optional_str(s.obstacle_names[k]));
  }
  d["obstacles"] = obstacles;
  d["obstacle_names"] = names;
  py::dict presets;
  for (const auto& p : s.presets) presets[py::str(p.first)] = py::cast(p.second);
  d["presets"] = presets;
  d["extra"] = to_python(s.reserved);
  return d;
}

}  // namespace

void wrap_scenario_file(py::module_& m) {
  // ScenarioError: a ValueError whose message names the file and the key path.
  py::register_exception<io::ScenarioFileError>(m, "ScenarioError", PyExc_ValueError);
  m.attr("ScenarioError").attr("__doc__") =
      "A scenario file (or name) is invalid; the message names the file and the key path.";
  // The preset names of io/scenario_file.hpp, the one place they are set (safetrack.scenarios
  // re-exports them): the file's [controller] table, and the preset every tool runs when none
  // is named and the file defines it.
  m.attr("BASE_PRESET") = io::kBasePreset;
  m.attr("DEFAULT_PRESET") = io::kDefaultPreset;

  m.def(
      "parse_scenario_text",
      [](const std::string& text, const std::string& source, const std::vector<std::string>& reserved) {
        return scenario_dict(io::parse_scenario(text, source, reserved));
      },
      py::arg("text"), py::arg("source"), py::arg("reserved") = std::vector<std::string>{"lcm", "bridge"},
      "Parse and validate the text of a scenario file (io/scenario_file.hpp; schema in "
      "data/paper.toml): a dict with name, description, t0, t_final, dt, reference, "
      "reference_type, robot_name, initial_pose, wheels, obstacles, obstacle_names, presets "
      "(name -> ControllerParams, 'paper' first) and extra (the top-level tables named in "
      "reserved, as read, unvalidated). Raises ScenarioError naming `source` and the key path.");
  m.def(
      "controller_toml",
      [](const safetrack::ControllerParams& p, const std::string& table) {
        return io::controller_toml(p, table);
      },
      py::arg("params"), py::arg("table") = "controller",
      "params as the TOML table [table] (e.g. 'presets.robust') with every field, written "
      "through toml++; reads back to the same bits.");
  m.def(
      "closest_match",
      [](const std::string& word, const std::vector<std::string>& candidates) -> std::optional<std::string> {
        std::string best = io::closest_match(word, candidates);
        if (best.empty()) return std::nullopt;
        return best;
      },
      py::arg("word"), py::arg("candidates"),
      "The candidate closest to word (fewest edits, within max(1, len / 3)), or None: the "
      "did-you-mean of scenario files, the bridge and the CLI.");
}

}  // namespace safetrack_py
