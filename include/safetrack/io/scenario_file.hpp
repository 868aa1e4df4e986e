#pragma once
//! \file io/scenario_file.hpp
//! The one reader and writer of scenario files (python/safetrack/data/*.toml; the schema is
//! documented in paper.toml's header comment): [scenario], [reference], [robot] with
//! [robot.wheels], [[obstacles]], [controller] and [presets.<name>]. Used by the Python package
//! (bindings/wrap_scenario_file.cpp -> safetrack.scenarios) and by safetrack-bridge --config
//! (src/bridge_config.cpp, which adds its own [lcm] table).
//!
//! NOT part of the Eigen-only core: this header needs toml++ >= 3 (Debian: libtomlplusplus-dev)
//! on the include path and is not included by safetrack/safetrack.hpp. Only consumers that have
//! toml++ include it (the bindings and the bridge; CMake target safetrack_tomlplusplus).
//!
//! Reading validates everything the library can check before a run: unknown keys (with a
//! did-you-mean suggestion), types, ranges of the [controller] field table (params.hpp), the
//! obstacles (obstacle_error), the wheels, the reference, and for every preset the start-up
//! check of Controller::reset at (t0, robot.initial_pose). Every error is a ScenarioFileError
//! "<file>: <key path>: <message>" (with "(line N)" where the key has a position).
//!
//! Writing goes through toml++'s own table serialisation (toml::toml_formatter). Floats are
//! written with the shortest text that reads back to the same double when the standard library
//! has floating-point std::to_chars (CMake sets TOML_FLOAT_CHARCONV=1 then), else with 17
//! significant digits (max_digits10): either way write -> read gives the same bits. +inf of a
//! "(0, inf]" field is written as the string "inf" (the spelling the reader accepts, as before).

#include <algorithm>
#include <array>
#include <cctype>
#include <cstdint>
#include <limits>
#include <optional>
#include <tuple>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include <toml++/toml.h>

#include "safetrack/controller.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/params.hpp"
#include "safetrack/trajectory.hpp"
#include "safetrack/wheels.hpp"

namespace safetrack::io {

//! The preset that is the file's [controller] table itself.
inline constexpr const char* kBasePreset = "paper";
//! The preset every tool uses when none is named, if the file defines it (safetrack simulate,
//! hil, campaign and safetrack-bridge; Python reads it as safetrack._core.DEFAULT_PRESET). The
//! one place the default is set.
inline constexpr const char* kDefaultPreset = "safe";
//! Deepest nesting of tables / arrays a file may have (the schema needs 4).
inline constexpr int kMaxDepth = 16;

//! A bad scenario file; what() is "<source>: <key>: <message>" (no "<key>: " when key is empty).
class ScenarioFileError : public std::invalid_argument {
 public:
  ScenarioFileError(const std::string& source, const std::string& key, const std::string& message)
      : std::invalid_argument(source + ": " + (key.empty() ? "" : key + ": ") + message),
        source_(source),
        key_(key),
        message_(message) {}
  const std::string& source() const noexcept { return source_; }
  const std::string& key() const noexcept { return key_; }
  const std::string& message() const noexcept { return message_; }

 private:
  std::string source_, key_, message_;
};

//! none: no [robot.wheels].
enum class WheelType { none, mecanum, differential };

inline const char* wheel_type_name(WheelType w) noexcept {
  return w == WheelType::mecanum ? "mecanum" : w == WheelType::differential ? "differential" : "none";
}

//! The contents of a scenario file.
struct ScenarioFile {
  std::string source;  //!< the file (or name) the text came from, as given
  // [scenario]
  std::string name;
  std::string description;  //!< as written ("" when absent)
  double t0 = 0.0;
  double t_final = 0.0;
  double dt = 0.0;
  // [reference]
  Trajectory reference;
  std::string reference_type;  //!< sinusoid | line | circle | lemniscate | sampled
  // [robot]
  std::optional<std::string> robot_name;
  std::array<double, 3> initial_pose{{0.0, 0.0, 0.0}};
  WheelType wheel_type = WheelType::none;
  MecanumWheels mecanum;
  DifferentialWheels differential;
  // [[obstacles]]: centre at t = 0, velocity, geometry; and the optional names.
  std::vector<Obstacle> obstacles;
  std::vector<std::optional<std::string>> obstacle_names;
  //! Every preset, "paper" ([controller]) first, then [presets.<name>] (each merged onto
  //! [controller]) in key order.
  std::vector<std::pair<std::string, ControllerParams>> presets;
  //! The reserved top-level tables present in the file (e.g. [lcm]), unvalidated.
  toml::table reserved;

  std::vector<std::string> preset_names() const {
    std::vector<std::string> out;
    for (const auto& p : presets) out.push_back(p.first);
    return out;
  }
  //! The preset `preset_name`, or nullptr.
  const ControllerParams* preset(const std::string& preset_name) const {
    for (const auto& p : presets)
      if (p.first == preset_name) return &p.second;
    return nullptr;
  }
  //! kDefaultPreset when the file defines it, else kBasePreset.
  std::string default_preset() const {
    return preset(kDefaultPreset) != nullptr ? kDefaultPreset : kBasePreset;
  }
};

// ------------------------------------------------------------------------ did you mean ---

//! Optimal-string-alignment distance (Levenshtein plus adjacent transpositions).
inline std::size_t edit_distance(const std::string& a, const std::string& b) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
  for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (std::size_t i = 1; i <= n; ++i)
    for (std::size_t j = 1; j <= m; ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[n][m];
}

//! The candidate closest to `word` (fewest edits, the first of equals) when it is within
//! max(1, length / 3) edits, else "": the one did-you-mean of the project (also bound to Python
//! as safetrack._core.closest_match).
inline std::string closest_match(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  const std::size_t limit = std::max<std::size_t>(1, std::max(word.size(), best.size()) / 3);
  return (!best.empty() && best_d <= limit) ? best : std::string();
}

//! " (did you mean \"x\"?)" or "".
inline std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates) {
  const std::string m = closest_match(word, candidates);
  return m.empty() ? m : " (did you mean \"" + m + "\"?)";
}

// ------------------------------------------------------------------------------ reader ---

namespace detail {
inline constexpr double kInf = std::numeric_limits<double>::infinity();

inline std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

inline std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

inline std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "table";
    case toml::node_type::array: return "array";
    case toml::node_type::string: return "string";
    case toml::node_type::integer: return "integer";
    case toml::node_type::floating_point: return "float";
    case toml::node_type::boolean: return "bool";
    default: return "date/time";
  }
}

//! " <value>" as TOML spells it (strings quoted, at most 60 characters), "" for tables/arrays.
inline std::string show(const toml::node& n) {
  std::ostringstream s;
  if (n.is_string())
    s << '"' << n.as_string()->get() << '"';
  else if (!n.is_table() && !n.is_array())
    s << toml::node_view<const toml::node>(n);
  std::string text = s.str();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text.empty() ? text : " " + text;
}

//! Names of the rows of a field table (params.hpp), in order.
template <class Table>
std::vector<std::string> field_names(const Table& table) {
  std::vector<std::string> out;
  for_each_field(table, [&](const auto& f) { out.emplace_back(f.name); });
  return out;
}

template <class E>
std::vector<std::string> enum_names() {
  std::vector<std::string> out;
  for (const auto& v : EnumInfo<E>::values) out.emplace_back(v.name);
  return out;
}
}  // namespace detail

//! Typed access to parsed TOML with errors naming the file, the key path and the line.
class TomlReader {
 public:
  explicit TomlReader(std::string source) : source_(std::move(source)) {}

  const std::string& source() const { return source_; }

  [[noreturn]] void fail(const std::string& path, const std::string& msg,
                         const toml::node* n = nullptr) const {
    std::string m = msg;
    if (n != nullptr && n->source().begin.line > 0)
      m += " (line " + std::to_string(n->source().begin.line) + ")";
    throw ScenarioFileError(source_, path, m);
  }

  const toml::table& table(const toml::node& n, const std::string& path) const {
    if (!n.is_table()) fail(path, "expected a table, got " + detail::type_name(n) + detail::show(n), &n);
    return *n.as_table();
  }

  //! Unknown keys (with a suggestion; `context` e.g. " for type \"line\""), then missing ones.
  void keys(const toml::table& t, const std::string& path, const std::vector<std::string>& allowed,
            const std::vector<std::string>& required = {}, const std::string& context = "") const {
    const std::string prefix = path.empty() ? "" : path + ".";
    for (auto&& entry : t) {
      const std::string key(entry.first.str());
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
        fail(prefix + key,
             "unknown key" + context + did_you_mean(key, allowed) + "; allowed: " + detail::join(allowed),
             &entry.second);
    }
    for (const auto& r : required)
      if (!t.contains(r)) fail(prefix + r, "missing required key", path.empty() ? nullptr : &t);
  }

  //! A finite number (integer or float); +inf too when allow_inf (as inf or the string "inf").
  double number(const toml::node& n, const std::string& path, bool allow_inf = false) const {
    if (n.is_string() && allow_inf) {
      std::string s = n.as_string()->get();
      std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (s == "inf" || s == "+inf") return detail::kInf;
    }
    double f = 0.0;
    if (n.is_integer())
      f = static_cast<double>(n.as_integer()->get());
    else if (n.is_floating_point())
      f = n.as_floating_point()->get();
    else
      fail(path, std::string("expected a number") + (allow_inf ? " or \"inf\"" : "") + ", got " +
                     detail::type_name(n) + detail::show(n),
           &n);
    if (std::isnan(f)) fail(path, "expected a number, got nan", &n);
    if (std::isinf(f) && !(allow_inf && f > 0)) fail(path, "expected a finite number, got " + detail::fmt(f), &n);
    return f;
  }

  std::int64_t integer(const toml::node& n, const std::string& path) const {
    if (!n.is_integer()) fail(path, "expected an integer, got " + detail::type_name(n) + detail::show(n), &n);
    return n.as_integer()->get();
  }

  std::string string(const toml::node& n, const std::string& path) const {
    if (!n.is_string()) fail(path, "expected a string, got " + detail::type_name(n) + detail::show(n), &n);
    return n.as_string()->get();
  }

  std::string choice(const toml::node& n, const std::string& path,
                     const std::vector<std::string>& allowed) const {
    const std::string s = string(n, path);
    if (std::find(allowed.begin(), allowed.end(), s) == allowed.end())
      fail(path, "\"" + s + "\" is unknown" + did_you_mean(s, allowed) + "; allowed: " + detail::join(allowed),
           &n);
    return s;
  }

  //! An array of `size` numbers (any length when size < 0).
  std::vector<double> vector(const toml::node& n, const std::string& path, int size) const {
    const std::string what =
        size >= 0 ? "an array of " + std::to_string(size) + " numbers" : "an array of numbers";
    if (!n.is_array()) fail(path, "expected " + what + ", got " + detail::type_name(n) + detail::show(n), &n);
    const toml::array& a = *n.as_array();
    if (size >= 0 && a.size() != static_cast<std::size_t>(size))
      fail(path, "expected " + what + ", got an array of " + std::to_string(a.size()), &n);
    std::vector<double> out;
    out.reserve(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out.push_back(number(a[k], path + "[" + std::to_string(k) + "]"));
    return out;
  }

  Vec2 vec2(const toml::node& n, const std::string& path) const {
    const auto v = vector(n, path, 2);
    return Vec2(v[0], v[1]);
  }

  std::vector<Vec2> points(const toml::node& n, const std::string& path) const {
    if (!n.is_array())
      fail(path, "expected an array of [x, y] pairs, got " + detail::type_name(n) + detail::show(n), &n);
    const toml::array& a = *n.as_array();
    std::vector<Vec2> out;
    out.reserve(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out.push_back(vec2(a[k], path + "[" + std::to_string(k) + "]"));
    return out;
  }

  //! ScenarioFileError naming the key path when tables / arrays nest deeper than kMaxDepth
  //! (iterative: a hostile file cannot exhaust the stack here).
  void check_depth(const toml::table& doc) const {
    std::vector<std::tuple<const toml::node*, std::string, int>> stack{{&doc, "", 0}};
    while (!stack.empty()) {
      auto [node, path, depth] = stack.back();
      stack.pop_back();
      if (depth > kMaxDepth) fail(path, "nested deeper than " + std::to_string(kMaxDepth) + " levels", node);
      if (const toml::table* t = node->as_table()) {
        for (auto&& entry : *t)
          stack.emplace_back(&entry.second, path.empty() ? std::string(entry.first.str())
                                                         : path + "." + std::string(entry.first.str()),
                             depth + 1);
      } else if (const toml::array* a = node->as_array()) {
        for (std::size_t i = 0; i < a->size(); ++i)
          stack.emplace_back(a->get(i), path + "[" + std::to_string(i) + "]", depth + 1);
      }
    }
  }

 private:
  std::string source_;
};

//! TOML text -> table; invalid TOML and too deep nesting are ScenarioFileErrors.
inline toml::table parse_toml(std::string_view text, const std::string& source) {
  toml::table doc;
  try {
    doc = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw ScenarioFileError(source, "",
                            "invalid TOML: " + std::string(e.description()) + " (line " +
                                std::to_string(e.source().begin.line) + ", column " +
                                std::to_string(e.source().begin.column) + ")");
  }
  TomlReader(source).check_depth(doc);
  return doc;
}

namespace detail {

// One [controller] value by member type (params.hpp's field table drives the loop).
inline void read_field(const TomlReader& rd, const toml::node& v, const std::string& kp, double& out,
                       const Interval& range) {
  out = rd.number(v, kp, range.allows_inf());
}
inline void read_field(const TomlReader& rd, const toml::node& v, const std::string& kp, BoundArray& out,
                       const Interval&) {
  const auto a = rd.vector(v, kp, static_cast<int>(out.size()));
  std::copy(a.begin(), a.end(), out.begin());
}
inline void read_field(const TomlReader& rd, const toml::node& v, const std::string& kp, std::size_t& out,
                       const Interval& range) {
  const std::int64_t n = rd.integer(v, kp);
  if (!range.contains(static_cast<double>(n)))
    rd.fail(kp, std::to_string(n) + " is out of range; allowed: " + range.str(), &v);
  out = static_cast<std::size_t>(n);
}
inline void read_field(const TomlReader& rd, const toml::node& v, const std::string& kp,
                       PerformanceParams& out, const Interval&) {
  const toml::table& pt = rd.table(v, kp);
  rd.keys(pt, kp, field_names(kPerformanceParamFields));
  for (auto&& entry : pt) {  // no structured binding: clang 14 cannot capture one in a lambda
    const std::string f(entry.first.str());
    const toml::node& fv = entry.second;
    for_each_field(kPerformanceParamFields, [&](const auto& pf) {
      if (f == pf.name) out.*(pf.member) = rd.number(fv, kp + "." + f);
    });
  }
}
template <class E, class = std::enable_if_t<std::is_enum_v<E>>>
void read_field(const TomlReader& rd, const toml::node& v, const std::string& kp, E& out, const Interval&) {
  enum_parse(rd.choice(v, kp, enum_names<E>()).c_str(), out);
}

}  // namespace detail

//! `p` with the fields of table `t` (at key path `path`) changed; perf_1 / perf_2 merge.
inline void apply_controller(const TomlReader& rd, const toml::table& t, const std::string& path,
                             ControllerParams& p) {
  rd.keys(t, path, detail::field_names(kControllerParamFields));
  for (auto&& entry : t) {  // no structured binding: clang 14 cannot capture one in a lambda
    const std::string key(entry.first.str());
    const toml::node& v = entry.second;
    for_each_field(kControllerParamFields, [&](const auto& f) {
      if (key == f.name) detail::read_field(rd, v, path + "." + key, p.*(f.member), f.range);
    });
  }
}

namespace detail {

//! Velocities by central differences, one-sided at the ends (as safetrack.SampledTrajectory).
inline std::vector<Vec2> estimate_velocities(const std::vector<double>& t, const std::vector<Vec2>& p) {
  const std::size_t n = t.size();
  std::vector<Vec2> v;
  if (n < 2 || p.size() != n) return v;
  v.assign(n, Vec2::Zero());
  v[0] = (p[1] - p[0]) / (t[1] - t[0]);
  v[n - 1] = (p[n - 1] - p[n - 2]) / (t[n - 1] - t[n - 2]);
  for (std::size_t k = 1; k + 1 < n; ++k) v[k] = (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1]);
  return v;
}

inline void read_reference(const TomlReader& rd, const toml::node& node, ScenarioFile& s) {
  const toml::table& t = rd.table(node, "reference");
  if (!t.contains("type")) rd.fail("reference.type", "missing required key", &t);
  const std::string type =
      rd.choice(*t.get("type"), "reference.type", {"sinusoid", "line", "circle", "lemniscate", "sampled"});
  s.reference_type = type;
  auto keys = [&](std::vector<std::string> req, std::vector<std::string> opt) {
    std::vector<std::string> allowed = {"type"};
    allowed.insert(allowed.end(), req.begin(), req.end());
    allowed.insert(allowed.end(), opt.begin(), opt.end());
    rd.keys(t, "reference", allowed, req, " for type \"" + type + "\"");
  };
  auto num = [&](const char* k) { return rd.number(*t.get(k), std::string("reference.") + k); };
  auto v2 = [&](const char* k) { return rd.vec2(*t.get(k), std::string("reference.") + k); };
  if (type == "sinusoid") {
    keys({"vx", "amplitude", "omega", "x0", "y0"}, {});
    s.reference = Sinusoid{num("vx"), num("amplitude"), num("omega"), num("x0"), num("y0")};
  } else if (type == "line") {
    keys({"start", "velocity"}, {});
    s.reference = Line{v2("start"), v2("velocity")};
  } else if (type == "circle") {
    keys({"center", "radius", "omega"}, {"phase"});
    s.reference = Circle{v2("center"), num("radius"), num("omega"), t.contains("phase") ? num("phase") : 0.0};
  } else if (type == "lemniscate") {
    keys({"center", "a", "omega"}, {});
    s.reference = Lemniscate{v2("center"), num("a"), num("omega")};
  } else {
    keys({"times", "positions"}, {"velocities"});
    std::vector<double> times = rd.vector(*t.get("times"), "reference.times", -1);
    std::vector<Vec2> pos = rd.points(*t.get("positions"), "reference.positions");
    std::vector<Vec2> vel = t.contains("velocities") ? rd.points(*t.get("velocities"), "reference.velocities")
                                                     : estimate_velocities(times, pos);
    try {
      s.reference = SampledTrajectory(std::move(times), std::move(pos), std::move(vel));
    } catch (const std::invalid_argument& e) {
      rd.fail("reference", e.what(), &t);
    }
  }
  if (!all_finite(s.reference.sample(s.t0))) rd.fail("reference", "the reference is not finite at t0", &t);
}

inline void read_wheels(const TomlReader& rd, const toml::node& node, ScenarioFile& s) {
  const std::string path = "robot.wheels";
  const toml::table& t = rd.table(node, path);
  if (!t.contains("type")) rd.fail(path + ".type", "missing required key", &t);
  const std::string type = rd.choice(*t.get("type"), path + ".type", {"mecanum", "differential"});
  const std::string context = " for type \"" + type + "\"";
  auto num = [&](const char* k) { return rd.number(*t.get(k), path + "." + k, std::string(k) == "max_wheel_speed"); };
  try {
    if (type == "mecanum") {
      rd.keys(t, path, {"type", "lx", "ly", "radius", "max_wheel_speed"}, {"lx", "ly", "radius", "max_wheel_speed"},
              context);
      s.wheel_type = WheelType::mecanum;
      s.mecanum.lx = num("lx");
      s.mecanum.ly = num("ly");
      s.mecanum.radius = num("radius");
      s.mecanum.max_wheel_speed = num("max_wheel_speed");
      s.mecanum.validate();
    } else {
      rd.keys(t, path, {"type", "track_width", "radius", "max_wheel_speed"}, {"track_width", "radius", "max_wheel_speed"},
              context);
      s.wheel_type = WheelType::differential;
      s.differential.track_width = num("track_width");
      s.differential.radius = num("radius");
      s.differential.max_wheel_speed = num("max_wheel_speed");
      s.differential.validate();
    }
  } catch (const std::invalid_argument& e) {
    if (dynamic_cast<const ScenarioFileError*>(&e) != nullptr) throw;
    rd.fail(path, e.what(), &t);
  }
}

inline void read_obstacles(const TomlReader& rd, const toml::node& node, ScenarioFile& s) {
  if (!node.is_array())
    rd.fail("obstacles", "expected an array of tables ([[obstacles]]), got " + type_name(node) + show(node), &node);
  const toml::array& a = *node.as_array();
  for (std::size_t k = 0; k < a.size(); ++k) {
    const std::string path = "obstacles[" + std::to_string(k) + "]";
    const toml::table& t = rd.table(a[k], path);
    rd.keys(t, path, {"name", "position", "velocity", "radius", "margin", "beta"},
            {"position", "radius", "margin", "beta"});
    std::optional<std::string> name;
    if (t.contains("name")) name = rd.string(*t.get("name"), path + ".name");
    Obstacle o;
    o.position = rd.vec2(*t.get("position"), path + ".position");
    o.velocity = t.contains("velocity") ? rd.vec2(*t.get("velocity"), path + ".velocity") : Vec2::Zero();
    o.radius = rd.number(*t.get("radius"), path + ".radius");
    o.margin = rd.number(*t.get("margin"), path + ".margin");
    o.beta = rd.number(*t.get("beta"), path + ".beta");
    const std::string why = obstacle_error(o);
    if (!why.empty()) rd.fail(path, why, &t);
    s.obstacles.push_back(o);
    s.obstacle_names.push_back(std::move(name));
  }
}

//! The library's validation and the start-up check of Controller::reset on one preset.
inline void check_preset(const TomlReader& rd, const std::string& section, const ControllerParams& p,
                         const ScenarioFile& s) {
  try {
    Controller controller(p);
    if (s.obstacles.size() > p.max_obstacles)
      rd.fail(section, std::to_string(s.obstacles.size()) + " obstacles exceed max_obstacles = " +
                           std::to_string(p.max_obstacles));
    std::vector<Obstacle> at_t0 = s.obstacles;
    for (Obstacle& o : at_t0) o.position = o.position_at(s.t0);
    const Pose pose{s.initial_pose[0], s.initial_pose[1], s.initial_pose[2]};
    try {
      controller.reset(s.t0, pose, s.reference.sample(s.t0), Span<Obstacle>(at_t0));
    } catch (const std::invalid_argument& e) {
      rd.fail(section, std::string("cannot start from robot.initial_pose: ") + e.what());
    }
  } catch (const ScenarioFileError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    rd.fail(section, e.what());
  }
}

}  // namespace detail

//! The scenario of a parsed document. `reserved` names the other top-level tables allowed
//! (kept unvalidated in ScenarioFile::reserved: the bridge passes {"lcm"}).
inline ScenarioFile read_scenario(const toml::table& doc, const std::string& source,
                                  const std::vector<std::string>& reserved = {"lcm", "bridge"}) {
  const TomlReader rd(source);
  std::vector<std::string> top = {"scenario", "reference", "robot", "obstacles", "controller", "presets"};
  top.insert(top.end(), reserved.begin(), reserved.end());
  rd.keys(doc, "", top, {"scenario", "reference", "robot", "controller"});

  ScenarioFile s;
  s.source = source;

  const toml::table& sc = rd.table(*doc.get("scenario"), "scenario");
  rd.keys(sc, "scenario", {"name", "description", "t0", "t_final", "dt"}, {"name", "t_final", "dt"});
  s.name = rd.string(*sc.get("name"), "scenario.name");
  if (sc.contains("description")) s.description = rd.string(*sc.get("description"), "scenario.description");
  s.t0 = sc.contains("t0") ? rd.number(*sc.get("t0"), "scenario.t0") : 0.0;
  s.t_final = rd.number(*sc.get("t_final"), "scenario.t_final");
  s.dt = rd.number(*sc.get("dt"), "scenario.dt");
  if (!(s.dt > 0.0)) rd.fail("scenario.dt", detail::fmt(s.dt) + " is out of range; allowed: (0, inf)", sc.get("dt"));
  if (!(s.t_final > s.t0))
    rd.fail("scenario.t_final",
            detail::fmt(s.t_final) + " is out of range; must be > t0 = " + detail::fmt(s.t0), sc.get("t_final"));

  detail::read_reference(rd, *doc.get("reference"), s);

  const toml::table& robot = rd.table(*doc.get("robot"), "robot");
  rd.keys(robot, "robot", {"name", "initial_pose", "wheels"}, {"initial_pose"});
  const auto pose = rd.vector(*robot.get("initial_pose"), "robot.initial_pose", 3);
  s.initial_pose = {pose[0], pose[1], pose[2]};
  if (robot.contains("name")) s.robot_name = rd.string(*robot.get("name"), "robot.name");
  if (robot.contains("wheels")) detail::read_wheels(rd, *robot.get("wheels"), s);

  if (doc.contains("obstacles")) detail::read_obstacles(rd, *doc.get("obstacles"), s);

  ControllerParams base;
  apply_controller(rd, rd.table(*doc.get("controller"), "controller"), "controller", base);
  s.presets.emplace_back(kBasePreset, base);
  if (doc.contains("presets")) {
    const toml::table& presets = rd.table(*doc.get("presets"), "presets");
    for (auto&& entry : presets) {
      const std::string name(entry.first.str());
      const std::string path = "presets." + name;
      if (name == kBasePreset)
        rd.fail(path, "the \"paper\" preset is the [controller] table itself; put its values there", &entry.second);
      ControllerParams p = base;
      apply_controller(rd, rd.table(entry.second, path), path, p);
      s.presets.emplace_back(name, p);
    }
  }
  for (const auto& p : s.presets)
    detail::check_preset(rd, p.first == kBasePreset ? "controller" : "presets." + p.first, p.second, s);

  for (const auto& r : reserved)
    if (const toml::node* n = doc.get(r)) s.reserved.insert(r, *n);
  return s;
}

//! parse_toml + read_scenario.
inline ScenarioFile parse_scenario(std::string_view text, const std::string& source,
                                   const std::vector<std::string>& reserved = {"lcm", "bridge"}) {
  return read_scenario(parse_toml(text, source), source, reserved);
}

// ------------------------------------------------------------------------------ writer ---

namespace detail {
inline toml::array toml_vec(std::initializer_list<double> v) {
  toml::array a;
  for (double x : v) a.push_back(x);
  return a;
}
inline toml::array toml_vec(const Vec2& v) { return toml_vec({v.x(), v.y()}); }

//! A value that may be +inf where the reader accepts it: the string "inf".
inline void put_limit(toml::table& t, std::string_view key, double v) {
  if (std::isinf(v) && v > 0)
    t.insert_or_assign(key, "inf");
  else
    t.insert_or_assign(key, v);
}

// One [controller] value by member type.
inline void put_field(toml::table& t, std::string_view key, double v, const Interval& r) {
  if (r.allows_inf())
    put_limit(t, key, v);
  else
    t.insert_or_assign(key, v);
}
inline void put_field(toml::table& t, std::string_view key, std::size_t v, const Interval&) {
  t.insert_or_assign(key, static_cast<std::int64_t>(v));
}
inline void put_field(toml::table& t, std::string_view key, const BoundArray& v, const Interval&) {
  t.insert_or_assign(key, toml_vec({v[0], v[1], v[2], v[3]}));
}
inline void put_field(toml::table& t, std::string_view key, const PerformanceParams& p, const Interval&) {
  toml::table inner;
  for_each_field(kPerformanceParamFields, [&](const auto& f) { inner.insert_or_assign(f.name, p.*(f.member)); });
  inner.is_inline(true);
  t.insert_or_assign(key, std::move(inner));
}
template <class E, class = std::enable_if_t<std::is_enum_v<E>>>
void put_field(toml::table& t, std::string_view key, E v, const Interval&) {
  t.insert_or_assign(key, std::string(enum_name(v)));
}
}  // namespace detail

//! Every ControllerParams field as a TOML table (the form of [controller] / [presets.<name>]).
inline toml::table controller_table(const ControllerParams& p) {
  toml::table t;
  for_each_field(kControllerParamFields, [&](const auto& f) { detail::put_field(t, f.name, p.*(f.member), f.range); });
  return t;
}

//! The scenario as TOML tables: [scenario], [reference], [robot], [[obstacles]], [controller]
//! (preset "paper") and [presets.<name>] (every field of each other preset), and the reserved tables.
inline toml::table scenario_table(const ScenarioFile& s) {
  toml::table doc;
  toml::table sc;
  sc.insert("name", s.name);
  if (!s.description.empty()) sc.insert("description", s.description);
  sc.insert("t0", s.t0);
  sc.insert("t_final", s.t_final);
  sc.insert("dt", s.dt);
  doc.insert("scenario", std::move(sc));

  toml::table ref;
  ref.insert("type", s.reference_type);
  std::visit(
      [&](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, Sinusoid>) {
          ref.insert("vx", r.vx);
          ref.insert("amplitude", r.amplitude);
          ref.insert("omega", r.omega);
          ref.insert("x0", r.x0);
          ref.insert("y0", r.y0);
        } else if constexpr (std::is_same_v<T, Line>) {
          ref.insert("start", detail::toml_vec(r.start));
          ref.insert("velocity", detail::toml_vec(r.velocity));
        } else if constexpr (std::is_same_v<T, Circle>) {
          ref.insert("center", detail::toml_vec(r.center));
          ref.insert("radius", r.radius);
          ref.insert("omega", r.omega);
          ref.insert("phase", r.phase);
        } else if constexpr (std::is_same_v<T, Lemniscate>) {
          ref.insert("center", detail::toml_vec(r.center));
          ref.insert("a", r.a);
          ref.insert("omega", r.omega);
        } else {
          toml::array times, pos, vel;
          for (double t : r.times()) times.push_back(t);
          for (const auto& p : r.positions()) pos.push_back(detail::toml_vec(p));
          for (const auto& v : r.velocities()) vel.push_back(detail::toml_vec(v));
          ref.insert("times", std::move(times));
          ref.insert("positions", std::move(pos));
          ref.insert("velocities", std::move(vel));
        }
      },
      s.reference.variant());
  doc.insert("reference", std::move(ref));

  toml::table robot;
  if (s.robot_name) robot.insert("name", *s.robot_name);
  robot.insert("initial_pose", detail::toml_vec({s.initial_pose[0], s.initial_pose[1], s.initial_pose[2]}));
  if (s.wheel_type != WheelType::none) {
    toml::table w;
    w.insert("type", wheel_type_name(s.wheel_type));
    if (s.wheel_type == WheelType::mecanum) {
      w.insert("lx", s.mecanum.lx);
      w.insert("ly", s.mecanum.ly);
      w.insert("radius", s.mecanum.radius);
      detail::put_limit(w, "max_wheel_speed", s.mecanum.max_wheel_speed);
    } else {
      w.insert("track_width", s.differential.track_width);
      w.insert("radius", s.differential.radius);
      detail::put_limit(w, "max_wheel_speed", s.differential.max_wheel_speed);
    }
    robot.insert("wheels", std::move(w));
  }
  doc.insert("robot", std::move(robot));

  if (!s.obstacles.empty()) {
    toml::array obs;
    for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
      const Obstacle& o = s.obstacles[k];
      toml::table t;
      if (k < s.obstacle_names.size() && s.obstacle_names[k]) t.insert("name", *s.obstacle_names[k]);
      t.insert("position", detail::toml_vec(o.position));
      t.insert("velocity", detail::toml_vec(o.velocity));
      t.insert("radius", o.radius);
      t.insert("margin", o.margin);
      t.insert("beta", o.beta);
      obs.push_back(std::move(t));
    }
    doc.insert("obstacles", std::move(obs));
  }

  toml::table presets;
  for (const auto& p : s.presets) {
    if (p.first == kBasePreset)
      doc.insert_or_assign("controller", controller_table(p.second));
    else
      presets.insert_or_assign(p.first, controller_table(p.second));
  }
  if (!presets.empty()) doc.insert("presets", std::move(presets));
  for (auto&& entry : s.reserved) doc.insert_or_assign(entry.first, entry.second);
  return doc;
}

//! A table as TOML text (toml++'s formatter; no indentation, basic strings only).
inline std::string to_toml_text(const toml::table& t) {
  constexpr toml::format_flags flags = toml::format_flags::allow_unicode_strings;
  std::ostringstream out;
  out << toml::toml_formatter(t, flags);
  std::string s = out.str();
  if (!s.empty() && s.back() != '\n') s += '\n';
  return s;
}

//! `p` as the TOML table `[name]` (a dotted name such as "presets.robust" nests), every field.
inline std::string controller_toml(const ControllerParams& p, const std::string& name = "controller") {
  toml::table root;
  toml::table* at = &root;
  std::string rest = name;
  while (true) {
    const std::size_t dot = rest.find('.');
    const std::string part = rest.substr(0, dot);
    if (dot == std::string::npos) {
      at->insert_or_assign(part, controller_table(p));
      break;
    }
    at = at->insert_or_assign(part, toml::table{}).first->second.as_table();
    rest = rest.substr(dot + 1);
  }
  return to_toml_text(root);
}

}  // namespace safetrack::io
