// Configuration of safetrack-bridge; see bridge_config.hpp for the schema.
#include "bridge_config.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <type_traits>
#include <utility>

#include <toml++/toml.h>

namespace safetrack_bridge {

const char* name(Mode m) noexcept { return m == Mode::on_pose ? "on_pose" : "fixed_rate"; }
const char* name(ReferenceSource s) noexcept {
  return s == ReferenceSource::config ? "config" : "stream";
}
const char* name(Restart r) noexcept { return r == Restart::resume ? "resume" : "reset"; }
const char* name(AfterFinal a) noexcept { return a == AfterFinal::stop ? "stop" : "continue"; }
const char* name(WheelType w) noexcept {
  return w == WheelType::mecanum ? "mecanum" : w == WheelType::differential ? "differential" : "none";
}

std::size_t BridgeConfig::tracked_count() const {
  return static_cast<std::size_t>(std::count_if(obstacles.begin(), obstacles.end(),
                                                [](const ObstacleConfig& o) { return o.tracked; }));
}

namespace {

constexpr const char* kBasePreset = "paper";
//! The preset used when none is named, if the file defines it (safetrack.scenarios.DEFAULT_PRESET).
constexpr const char* kDefaultPreset = "robust";
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string fmt(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

std::string type_name(const toml::node& n) {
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

std::string show(const toml::node& n) {
  std::ostringstream s;
  if (n.is_string())
    s << '"' << n.as_string()->get() << '"';
  else if (n.is_table() || n.is_array())
    s << "";
  else
    s << toml::node_view<const toml::node>(n);
  std::string text = s.str();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text.empty() ? text : " " + text;
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

//! Typed access to the parsed TOML with errors naming the file, key path and line.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& msg,
                         const toml::node* n = nullptr) const {
    std::string m = msg;
    if (n != nullptr && n->source().begin.line > 0)
      m += " (line " + std::to_string(n->source().begin.line) + ")";
    throw ConfigError(source_, path, m);
  }

  const toml::table& table(const toml::node& n, const std::string& path) const {
    if (!n.is_table()) fail(path, "expected a table, got " + type_name(n) + show(n), &n);
    return *n.as_table();
  }

  void keys(const toml::table& t, const std::string& path, const std::vector<std::string>& allowed,
            const std::vector<std::string>& required = {}) const {
    const std::string prefix = path.empty() ? "" : path + ".";
    for (auto&& [k, v] : t) {
      const std::string key(k.str());
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
        fail(prefix + key, "unknown key" + did_you_mean(key, allowed) + "; allowed: " + join(allowed),
             &v);
    }
    for (const auto& r : required)
      if (!t.contains(r)) fail(prefix + r, "missing required key", path.empty() ? nullptr : &t);
  }

  double number(const toml::node& n, const std::string& path, bool allow_inf = false) const {
    if (n.is_string() && allow_inf) {
      std::string s = n.as_string()->get();
      std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
      if (s == "inf" || s == "+inf") return kInf;
    }
    double f = 0.0;
    if (n.is_integer())
      f = static_cast<double>(n.as_integer()->get());
    else if (n.is_floating_point())
      f = n.as_floating_point()->get();
    else
      fail(path, std::string("expected a number") + (allow_inf ? " or \"inf\"" : "") + ", got " +
                     type_name(n) + show(n),
           &n);
    if (std::isnan(f)) fail(path, "expected a number, got nan", &n);
    if (std::isinf(f) && !(allow_inf && f > 0)) fail(path, "expected a finite number, got " + fmt(f), &n);
    return f;
  }

  std::int64_t integer(const toml::node& n, const std::string& path) const {
    if (!n.is_integer()) fail(path, "expected an integer, got " + type_name(n) + show(n), &n);
    return n.as_integer()->get();
  }

  std::string string(const toml::node& n, const std::string& path) const {
    if (!n.is_string()) fail(path, "expected a string, got " + type_name(n) + show(n), &n);
    return n.as_string()->get();
  }

  std::string choice(const toml::node& n, const std::string& path,
                     const std::vector<std::string>& allowed) const {
    const std::string s = string(n, path);
    if (std::find(allowed.begin(), allowed.end(), s) == allowed.end())
      fail(path, "\"" + s + "\" is unknown" + did_you_mean(s, allowed) + "; allowed: " + join(allowed),
           &n);
    return s;
  }

  std::vector<double> vector(const toml::node& n, const std::string& path, int size) const {
    const std::string what =
        size >= 0 ? "an array of " + std::to_string(size) + " numbers" : "an array of numbers";
    if (!n.is_array()) fail(path, "expected " + what + ", got " + type_name(n) + show(n), &n);
    const toml::array& a = *n.as_array();
    if (size >= 0 && a.size() != static_cast<std::size_t>(size))
      fail(path, "expected " + what + ", got an array of " + std::to_string(a.size()), &n);
    std::vector<double> out;
    out.reserve(a.size());
    for (std::size_t k = 0; k < a.size(); ++k)
      out.push_back(number(a[k], path + "[" + std::to_string(k) + "]"));
    return out;
  }

  safetrack::Vec2 vec2(const toml::node& n, const std::string& path) const {
    const auto v = vector(n, path, 2);
    return safetrack::Vec2(v[0], v[1]);
  }

  std::vector<safetrack::Vec2> points(const toml::node& n, const std::string& path) const {
    if (!n.is_array())
      fail(path, "expected an array of [x, y] pairs, got " + type_name(n) + show(n), &n);
    const toml::array& a = *n.as_array();
    std::vector<safetrack::Vec2> out;
    out.reserve(a.size());
    for (std::size_t k = 0; k < a.size(); ++k) out.push_back(vec2(a[k], path + "[" + std::to_string(k) + "]"));
    return out;
  }

  const std::string& source() const { return source_; }

 private:
  //! Optimal-string-alignment distance (Levenshtein plus adjacent transpositions).
  static std::size_t distance(const std::string& a, const std::string& b) {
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
  static std::string did_you_mean(const std::string& key, const std::vector<std::string>& allowed) {
    std::string best;
    std::size_t best_d = std::numeric_limits<std::size_t>::max();
    for (const auto& a : allowed) {
      const std::size_t d = distance(key, a);
      if (d < best_d) best_d = d, best = a;
    }
    const std::size_t limit = std::max<std::size_t>(1, std::max(key.size(), best.size()) / 3);
    return (!best.empty() && best_d <= limit) ? " (did you mean \"" + best + "\"?)" : "";
  }

  std::string source_;
};

//! Names of the rows of a field table (params.hpp), in order.
template <class Table>
std::vector<std::string> field_names(const Table& table) {
  std::vector<std::string> out;
  safetrack::for_each_field(table, [&](const auto& f) { out.emplace_back(f.name); });
  return out;
}

template <class E>
std::vector<std::string> enum_names() {
  std::vector<std::string> out;
  for (const auto& v : safetrack::EnumInfo<E>::values) out.emplace_back(v.name);
  return out;
}

const std::vector<std::string> kMethods = enum_names<safetrack::Method>();

safetrack::Method method_from(const std::string& s) {
  safetrack::Method m = safetrack::Method::proposed;
  safetrack::enum_parse(s.c_str(), m);
  return m;
}

// One [controller] value by member type (params.hpp's field table drives the loop).
void read_field(const Reader& rd, const toml::node& v, const std::string& kp, double& out,
                const safetrack::Interval& range) {
  out = rd.number(v, kp, range.allows_inf());
}
void read_field(const Reader& rd, const toml::node& v, const std::string& kp,
                safetrack::BoundArray& out, const safetrack::Interval&) {
  const auto a = rd.vector(v, kp, static_cast<int>(out.size()));
  std::copy(a.begin(), a.end(), out.begin());
}
void read_field(const Reader& rd, const toml::node& v, const std::string& kp, std::size_t& out,
                const safetrack::Interval& range) {
  const std::int64_t n = rd.integer(v, kp);
  if (!range.contains(static_cast<double>(n)))
    rd.fail(kp, std::to_string(n) + " is out of range; allowed: " + range.str(), &v);
  out = static_cast<std::size_t>(n);
}
void read_field(const Reader& rd, const toml::node& v, const std::string& kp,
                safetrack::PerformanceParams& out, const safetrack::Interval&) {
  const toml::table& pt = rd.table(v, kp);
  rd.keys(pt, kp, field_names(safetrack::kPerformanceParamFields));
  for (auto&& entry : pt) {  // no structured binding: clang 14 cannot capture one in a lambda
    const std::string f(entry.first.str());
    const toml::node& fv = entry.second;
    safetrack::for_each_field(safetrack::kPerformanceParamFields, [&](const auto& pf) {
      if (f == pf.name) out.*(pf.member) = rd.number(fv, kp + "." + f);
    });
  }
}
template <class E, class = std::enable_if_t<std::is_enum_v<E>>>
void read_field(const Reader& rd, const toml::node& v, const std::string& kp, E& out,
                const safetrack::Interval&) {
  safetrack::enum_parse(rd.choice(v, kp, enum_names<E>()).c_str(), out);
}

void apply_controller(const Reader& rd, const toml::table& t, const std::string& path,
                      safetrack::ControllerParams& p) {
  rd.keys(t, path, field_names(safetrack::kControllerParamFields));
  for (auto&& entry : t) {  // no structured binding: clang 14 cannot capture one in a lambda
    const std::string key(entry.first.str());
    const toml::node& v = entry.second;
    safetrack::for_each_field(safetrack::kControllerParamFields, [&](const auto& f) {
      if (key == f.name) read_field(rd, v, path + "." + key, p.*(f.member), f.range);
    });
  }
}

void parse_reference(const Reader& rd, const toml::node& node, BridgeConfig& c) {
  const toml::table& t = rd.table(node, "reference");
  if (!t.contains("type")) rd.fail("reference.type", "missing required key", &t);
  const std::string type =
      rd.choice(*t.get("type"), "reference.type", {"sinusoid", "line", "circle", "lemniscate", "sampled"});
  c.reference_type = type;
  auto keys = [&](std::vector<std::string> req, std::vector<std::string> opt) {
    std::vector<std::string> allowed = {"type"};
    allowed.insert(allowed.end(), req.begin(), req.end());
    allowed.insert(allowed.end(), opt.begin(), opt.end());
    rd.keys(t, "reference", allowed, req);
  };
  auto num = [&](const char* k) { return rd.number(*t.get(k), std::string("reference.") + k); };
  auto v2 = [&](const char* k) { return rd.vec2(*t.get(k), std::string("reference.") + k); };
  if (type == "sinusoid") {
    keys({"vx", "amplitude", "omega", "x0", "y0"}, {});
    safetrack::Sinusoid s;
    s.vx = num("vx");
    s.amplitude = num("amplitude");
    s.omega = num("omega");
    s.x0 = num("x0");
    s.y0 = num("y0");
    c.reference = s;
  } else if (type == "line") {
    keys({"start", "velocity"}, {});
    safetrack::Line l;
    l.start = v2("start");
    l.velocity = v2("velocity");
    c.reference = l;
  } else if (type == "circle") {
    keys({"center", "radius", "omega"}, {"phase"});
    safetrack::Circle ci;
    ci.center = v2("center");
    ci.radius = num("radius");
    ci.omega = num("omega");
    ci.phase = t.contains("phase") ? num("phase") : 0.0;
    c.reference = ci;
  } else if (type == "lemniscate") {
    keys({"center", "a", "omega"}, {});
    safetrack::Lemniscate le;
    le.center = v2("center");
    le.a = num("a");
    le.omega = num("omega");
    c.reference = le;
  } else {
    keys({"times", "positions"}, {"velocities"});
    std::vector<double> times = rd.vector(*t.get("times"), "reference.times", -1);
    std::vector<safetrack::Vec2> pos = rd.points(*t.get("positions"), "reference.positions");
    std::vector<safetrack::Vec2> vel;
    if (t.contains("velocities")) {
      vel = rd.points(*t.get("velocities"), "reference.velocities");
    } else if (times.size() >= 2 && pos.size() == times.size()) {
      // Central differences, one-sided at the ends (as safetrack.SampledTrajectory).
      const std::size_t n = times.size();
      vel.assign(n, safetrack::Vec2::Zero());
      vel[0] = (pos[1] - pos[0]) / (times[1] - times[0]);
      vel[n - 1] = (pos[n - 1] - pos[n - 2]) / (times[n - 1] - times[n - 2]);
      for (std::size_t k = 1; k + 1 < n; ++k)
        vel[k] = (pos[k + 1] - pos[k - 1]) / (times[k + 1] - times[k - 1]);
    }
    try {
      c.reference = safetrack::SampledTrajectory(std::move(times), std::move(pos), std::move(vel));
    } catch (const std::invalid_argument& e) {
      rd.fail("reference", e.what(), &t);
    }
  }
  // Every closed form must give finite samples.
  const safetrack::ReferenceSample s = c.reference.sample(c.t0);
  if (!safetrack::all_finite(s)) rd.fail("reference", "the reference is not finite at t0", &t);
}

void parse_wheels(const Reader& rd, const toml::node& node, BridgeConfig& c) {
  const std::string path = "robot.wheels";
  const toml::table& t = rd.table(node, path);
  if (!t.contains("type")) rd.fail(path + ".type", "missing required key", &t);
  const std::string type = rd.choice(*t.get("type"), path + ".type", {"mecanum", "differential"});
  auto num = [&](const char* k) {
    return rd.number(*t.get(k), path + "." + k, std::string(k) == "max_wheel_speed");
  };
  try {
    if (type == "mecanum") {
      rd.keys(t, path, {"type", "lx", "ly", "radius", "max_wheel_speed"},
              {"lx", "ly", "radius", "max_wheel_speed"});
      c.wheel_type = WheelType::mecanum;
      c.mecanum.lx = num("lx");
      c.mecanum.ly = num("ly");
      c.mecanum.radius = num("radius");
      c.mecanum.max_wheel_speed = num("max_wheel_speed");
      c.mecanum.validate();
    } else {
      rd.keys(t, path, {"type", "track_width", "radius", "max_wheel_speed"},
              {"track_width", "radius", "max_wheel_speed"});
      c.wheel_type = WheelType::differential;
      c.differential.track_width = num("track_width");
      c.differential.radius = num("radius");
      c.differential.max_wheel_speed = num("max_wheel_speed");
      c.differential.validate();
    }
  } catch (const std::invalid_argument& e) {
    rd.fail(path, e.what(), &t);
  }
}

void parse_obstacles(const Reader& rd, const toml::node& node, BridgeConfig& c) {
  if (!node.is_array())
    rd.fail("obstacles", "expected an array of tables ([[obstacles]]), got " + type_name(node), &node);
  const toml::array& a = *node.as_array();
  for (std::size_t k = 0; k < a.size(); ++k) {
    const std::string path = "obstacles[" + std::to_string(k) + "]";
    const toml::table& t = rd.table(a[k], path);
    rd.keys(t, path, {"name", "position", "velocity", "radius", "margin", "beta"},
            {"position", "radius", "margin", "beta"});
    ObstacleConfig o;
    if (t.contains("name")) o.name = rd.string(*t.get("name"), path + ".name");
    o.obstacle.position = rd.vec2(*t.get("position"), path + ".position");
    o.obstacle.velocity =
        t.contains("velocity") ? rd.vec2(*t.get("velocity"), path + ".velocity") : safetrack::Vec2::Zero();
    o.obstacle.radius = rd.number(*t.get("radius"), path + ".radius");
    o.obstacle.margin = rd.number(*t.get("margin"), path + ".margin");
    o.obstacle.beta = rd.number(*t.get("beta"), path + ".beta");
    const std::string why = safetrack::obstacle_error(o.obstacle);
    if (!why.empty()) rd.fail(path, why, &t);
    c.obstacles.push_back(std::move(o));
  }
}

void parse_lcm(const Reader& rd, const toml::node& node, BridgeConfig& c,
               std::vector<std::string>& tracked, const toml::node*& tracked_node) {
  const toml::table& t = rd.table(node, "lcm");
  rd.keys(t, "lcm",
          {"url", "robot_body", "tracked_obstacles", "mode", "rate_hz", "watchdog_timeout", "preset",
           "method", "reference_source", "reference_timeout", "restart", "after_t_final",
           "velocity_time_constant", "obstacle_timeout", "quaternion_tolerance", "max_bodies",
           "channels", "channel_prefix", "command_expiry", "time_window", "resync_after",
           "max_speed", "jump_tolerance", "max_input_speed", "arena", "max_obstacle_size"});
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    const std::string kp = "lcm." + key;
    if (key == "url") c.url = rd.string(v, kp);
    else if (key == "robot_body") c.robot_body = rd.string(v, kp);
    else if (key == "tracked_obstacles") {
      tracked_node = &v;
      if (!v.is_array()) rd.fail(kp, "expected an array of obstacle names, got " + type_name(v), &v);
      const toml::array& a = *v.as_array();
      for (std::size_t i = 0; i < a.size(); ++i)
        tracked.push_back(rd.string(a[i], kp + "[" + std::to_string(i) + "]"));
    } else if (key == "mode")
      c.mode = rd.choice(v, kp, {"on_pose", "fixed_rate"}) == "on_pose" ? Mode::on_pose : Mode::fixed_rate;
    else if (key == "rate_hz") c.rate_hz = rd.number(v, kp);
    else if (key == "watchdog_timeout") c.watchdog_timeout = rd.number(v, kp);
    else if (key == "preset") c.preset = rd.string(v, kp);
    else if (key == "method") {
      c.method = rd.string(v, kp);
      if (!c.method.empty()) rd.choice(v, kp, kMethods);
    } else if (key == "reference_source")
      c.reference_source = rd.choice(v, kp, {"config", "stream"}) == "config" ? ReferenceSource::config
                                                                             : ReferenceSource::stream;
    else if (key == "reference_timeout") c.reference_timeout = rd.number(v, kp);
    else if (key == "restart")
      c.restart = rd.choice(v, kp, {"resume", "reset"}) == "resume" ? Restart::resume : Restart::reset;
    else if (key == "after_t_final")
      c.after_t_final =
          rd.choice(v, kp, {"stop", "continue"}) == "stop" ? AfterFinal::stop : AfterFinal::continue_;
    else if (key == "velocity_time_constant") c.velocity_time_constant = rd.number(v, kp);
    else if (key == "obstacle_timeout") c.obstacle_timeout = rd.number(v, kp);
    else if (key == "quaternion_tolerance") c.quaternion_tolerance = rd.number(v, kp);
    else if (key == "max_bodies") {
      const std::int64_t n = rd.integer(v, kp);
      if (n < 1 || n > 100000) rd.fail(kp, std::to_string(n) + " is out of range; allowed: [1, 100000]", &v);
      c.max_bodies = static_cast<int>(n);
    } else if (key == "channel_prefix") c.channel_prefix = rd.string(v, kp);
    else if (key == "command_expiry") c.command_expiry = rd.number(v, kp);
    else if (key == "time_window") c.time_window = rd.number(v, kp);
    else if (key == "resync_after") {
      const std::int64_t n = rd.integer(v, kp);
      if (n < 2 || n > 1000) rd.fail(kp, std::to_string(n) + " is out of range; allowed: [2, 1000]", &v);
      c.resync_after = static_cast<int>(n);
    } else if (key == "max_speed") c.max_speed = rd.number(v, kp);
    else if (key == "jump_tolerance") c.jump_tolerance = rd.number(v, kp);
    else if (key == "max_input_speed") c.max_input_speed = rd.number(v, kp);
    else if (key == "max_obstacle_size") c.max_obstacle_size = rd.number(v, kp);
    else if (key == "arena") {
      const auto a = rd.vector(v, kp, 4);
      for (int i = 0; i < 4; ++i)
        if (!(std::abs(a[i]) <= 1e6))
          rd.fail(kp + "[" + std::to_string(i) + "]", fmt(a[i]) + " is out of range; allowed: [-1e6, 1e6]", &v);
      if (!(a[0] < a[1])) rd.fail(kp, "xmin = " + fmt(a[0]) + " must be < xmax = " + fmt(a[1]), &v);
      if (!(a[2] < a[3])) rd.fail(kp, "ymin = " + fmt(a[2]) + " must be < ymax = " + fmt(a[3]), &v);
      std::copy(a.begin(), a.end(), c.arena.begin());
    } else {  // channels
      const toml::table& ct = rd.table(v, kp);
      rd.keys(ct, kp, {"mocap_frame", "mocap_pose", "obstacles", "reference", "command", "status"});
      for (auto&& [ck, cv] : ct) {
        const std::string ch(ck.str());
        const std::string s = rd.string(cv, kp + "." + ch);
        if (ch == "mocap_frame") c.channels.mocap_frame = s;
        else if (ch == "mocap_pose") c.channels.mocap_pose = s;
        else if (ch == "obstacles") c.channels.obstacles = s;
        else if (ch == "reference") c.channels.reference = s;
        else if (ch == "command") c.channels.command = s;
        else c.channels.status = s;
      }
    }
  }
}

//! Range checks of the [lcm] values (after the overrides).
void check_lcm(const Reader& rd, const BridgeConfig& c) {
  // Closed ranges [lo, hi] (the negated test also catches nan).
  auto range = [&](const char* key, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi))
      rd.fail(std::string("lcm.") + key, fmt(v) + " is out of range; allowed: [" + fmt(lo) + ", " + fmt(hi) + "]");
  };
  // Every timing setting is bounded: the period and timeout conversions to the steady clock's
  // integer ticks cannot overflow, and neither the watchdog nor the expiry can be disabled.
  range("rate_hz", c.rate_hz, 1.0, 10000.0);
  range("watchdog_timeout", c.watchdog_timeout, 1e-3, 10.0);
  range("command_expiry", c.command_expiry, 1e-3, 10.0);
  // ... and against each other: a command must outlive one control period (else every command
  // expires before the next), and so must the watchdog when it is checked once a tick.
  const double period = 1.0 / c.rate_hz;
  range("command_expiry", c.command_expiry, period, 10.0);
  if (c.mode == Mode::fixed_rate) range("watchdog_timeout", c.watchdog_timeout, period, 10.0);
  range("reference_timeout", c.reference_timeout, 1e-3, 60.0);
  range("obstacle_timeout", c.obstacle_timeout, 1e-3, 60.0);
  range("time_window", c.time_window, 1e-3, 60.0);
  range("velocity_time_constant", c.velocity_time_constant, 0.0, 60.0);
  range("jump_tolerance", c.jump_tolerance, 0.0, 10.0);
  range("max_input_speed", c.max_input_speed, 1e-3, 10000.0);
  range("max_obstacle_size", c.max_obstacle_size, 1e-3, 1e4);
  if (!(c.quaternion_tolerance > 0.0 && c.quaternion_tolerance < 1.0))
    rd.fail("lcm.quaternion_tolerance", fmt(c.quaternion_tolerance) + " is out of range; allowed: (0, 1)");
  if (c.robot_body.empty()) rd.fail("lcm.robot_body", "must not be empty");
  if (c.channels.command.empty()) rd.fail("lcm.channels.command", "must not be empty");
  if (c.channels.status.empty()) rd.fail("lcm.channels.status", "must not be empty");
  if (c.channels.mocap_frame.empty() && c.channels.mocap_pose.empty())
    rd.fail("lcm.channels", "mocap_frame and mocap_pose are both empty: no pose input");
  if (c.reference_source == ReferenceSource::stream && c.channels.reference.empty())
    rd.fail("lcm.channels.reference", "must not be empty with reference_source = \"stream\"");
  const std::vector<std::pair<const char*, const std::string*>> chans = {
      {"mocap_frame", &c.channels.mocap_frame}, {"mocap_pose", &c.channels.mocap_pose},
      {"obstacles", &c.channels.obstacles},     {"reference", &c.channels.reference},
      {"command", &c.channels.command},         {"status", &c.channels.status}};
  for (std::size_t i = 0; i < chans.size(); ++i)
    for (std::size_t j = i + 1; j < chans.size(); ++j)
      if (!chans[i].second->empty() && *chans[i].second == *chans[j].second)
        rd.fail(std::string("lcm.channels.") + chans[j].first,
                "\"" + *chans[j].second + "\" is also lcm.channels." + chans[i].first);
}

}  // namespace

BridgeConfig parse_config(std::string_view text, const std::string& source, const Overrides& ov) {
  const Reader rd(source);
  toml::table doc;
  try {
    doc = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw ConfigError(source, "",
                      "invalid TOML: " + std::string(e.description()) + " (line " +
                          std::to_string(e.source().begin.line) + ", column " +
                          std::to_string(e.source().begin.column) + ")");
  }
  rd.keys(doc, "", {"scenario", "reference", "robot", "obstacles", "controller", "presets", "lcm"},
          {"scenario", "reference", "robot", "controller"});

  BridgeConfig c;
  c.source = source;

  // [scenario]
  const toml::table& sc = rd.table(*doc.get("scenario"), "scenario");
  rd.keys(sc, "scenario", {"name", "description", "t0", "t_final", "dt"}, {"name", "t_final", "dt"});
  c.scenario_name = rd.string(*sc.get("name"), "scenario.name");
  if (sc.contains("description")) c.description = rd.string(*sc.get("description"), "scenario.description");
  c.t0 = sc.contains("t0") ? rd.number(*sc.get("t0"), "scenario.t0") : 0.0;
  c.t_final = rd.number(*sc.get("t_final"), "scenario.t_final");
  c.dt = rd.number(*sc.get("dt"), "scenario.dt");
  if (!(c.dt > 0.0)) rd.fail("scenario.dt", fmt(c.dt) + " is out of range; allowed: (0, inf)", sc.get("dt"));
  if (!(c.t_final > c.t0))
    rd.fail("scenario.t_final", fmt(c.t_final) + " is out of range; must be > t0 = " + fmt(c.t0),
            sc.get("t_final"));
  c.rate_hz = 1.0 / c.dt;

  parse_reference(rd, *doc.get("reference"), c);

  // [robot]
  const toml::table& robot = rd.table(*doc.get("robot"), "robot");
  rd.keys(robot, "robot", {"name", "initial_pose", "wheels"}, {"initial_pose"});
  const auto pose = rd.vector(*robot.get("initial_pose"), "robot.initial_pose", 3);
  c.initial_pose = std::array<double, 3>{pose[0], pose[1], pose[2]};
  if (robot.contains("name")) {
    c.robot_name = rd.string(*robot.get("name"), "robot.name");
    if (!c.robot_name.empty()) c.robot_body = c.robot_name;
  }
  if (robot.contains("wheels")) parse_wheels(rd, *robot.get("wheels"), c);

  if (doc.contains("obstacles")) parse_obstacles(rd, *doc.get("obstacles"), c);

  // [controller] and [presets.*]
  safetrack::ControllerParams base;
  apply_controller(rd, rd.table(*doc.get("controller"), "controller"), "controller", base);
  c.presets.push_back(kBasePreset);
  const toml::table* presets = nullptr;
  if (doc.contains("presets")) {
    presets = &rd.table(*doc.get("presets"), "presets");
    for (auto&& [k, v] : *presets) {
      const std::string pname(k.str());
      if (pname == kBasePreset)
        rd.fail("presets." + pname,
                "the \"paper\" preset is the [controller] table itself; put its values there", &v);
      rd.table(v, "presets." + pname);
      c.presets.push_back(pname);
    }
  }

  // [lcm]
  std::vector<std::string> tracked;
  const toml::node* tracked_node = nullptr;
  if (doc.contains("lcm")) parse_lcm(rd, *doc.get("lcm"), c, tracked, tracked_node);
  for (std::size_t i = 0; i < tracked.size(); ++i) {
    const std::string kp = "lcm.tracked_obstacles[" + std::to_string(i) + "]";
    if (tracked[i].empty()) rd.fail(kp, "must not be empty", tracked_node);
    if (tracked[i] == c.robot_body) rd.fail(kp, "\"" + tracked[i] + "\" is the robot's mocap body", tracked_node);
    auto it = std::find_if(c.obstacles.begin(), c.obstacles.end(),
                           [&](const ObstacleConfig& o) { return o.name == tracked[i]; });
    if (it == c.obstacles.end())
      rd.fail(kp, "\"" + tracked[i] + "\" is not the name of any [[obstacles]] entry", tracked_node);
    if (it->tracked) rd.fail(kp, "\"" + tracked[i] + "\" is listed twice", tracked_node);
    it->tracked = true;
  }

  // Command-line overrides.
  if (ov.lcm_url) c.url = *ov.lcm_url;
  if (ov.preset) c.preset = *ov.preset;
  if (ov.method) {
    if (std::find(kMethods.begin(), kMethods.end(), *ov.method) == kMethods.end())
      throw ConfigError(source, "--method", "\"" + *ov.method + "\" is unknown; allowed: " + join(kMethods));
    c.method = *ov.method;
  }
  if (ov.mode) {
    if (*ov.mode == "on_pose") c.mode = Mode::on_pose;
    else if (*ov.mode == "fixed_rate") c.mode = Mode::fixed_rate;
    else throw ConfigError(source, "--mode", "\"" + *ov.mode + "\" is unknown; allowed: on_pose, fixed_rate");
  }
  if (ov.rate_hz) c.rate_hz = *ov.rate_hz;
  if (ov.watchdog_timeout) c.watchdog_timeout = *ov.watchdog_timeout;
  if (ov.channel_prefix) c.channel_prefix = *ov.channel_prefix;
  if (ov.time_window) c.time_window = *ov.time_window;
  if (!c.channel_prefix.empty())
    for (std::string* ch : {&c.channels.mocap_frame, &c.channels.mocap_pose, &c.channels.obstacles,
                            &c.channels.reference, &c.channels.command, &c.channels.status})
      if (!ch->empty()) *ch = c.channel_prefix + *ch;
  // Defaults derived from other settings (0 = not given).
  if (c.command_expiry == 0.0 && std::isfinite(c.rate_hz) && c.rate_hz > 0.0) c.command_expiry = 3.0 / c.rate_hz;
  check_lcm(rd, c);

  // Effective controller parameters: [controller], then the preset, then the method.
  if (c.preset.empty())
    c.preset = std::find(c.presets.begin(), c.presets.end(), kDefaultPreset) != c.presets.end()
                   ? kDefaultPreset : kBasePreset;
  if (std::find(c.presets.begin(), c.presets.end(), c.preset) == c.presets.end())
    rd.fail(ov.preset ? "--preset" : "lcm.preset",
            "preset \"" + c.preset + "\" is unknown; available: " + join(c.presets));
  c.params = base;
  if (c.preset != kBasePreset) {
    const std::string path = "presets." + c.preset;
    apply_controller(rd, *presets->get(c.preset)->as_table(), path, c.params);
  }
  if (!c.method.empty()) c.params.method = method_from(c.method);
  if (c.max_speed == 0.0) c.max_speed = std::isfinite(c.params.u_max) ? std::max(2.0 * c.params.u_max, 0.1) : 5.0;
  if (!(c.max_speed >= 1e-3 && c.max_speed <= 1000.0))
    rd.fail("lcm.max_speed", fmt(c.max_speed) + " is out of range; allowed: [0.001, 1000]");
  try {
    safetrack::validate(c.params);
  } catch (const std::invalid_argument& e) {
    rd.fail(c.preset == kBasePreset ? "controller" : "presets." + c.preset, e.what());
  }
  if (c.obstacles.size() > c.params.max_obstacles)
    rd.fail("obstacles", std::to_string(c.obstacles.size()) + " obstacles exceed max_obstacles = " +
                             std::to_string(c.params.max_obstacles));
  return c;
}

BridgeConfig load_config(const std::string& path, const Overrides& overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, "", "cannot read the file");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw ConfigError(path, "", "cannot read the file");
  return parse_config(s.str(), path, overrides);
}

namespace {

//! Shortest round-trip text of a double, always a TOML float ("1.0", "1e-06", "inf").
std::string toml_float(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (const unsigned char ch : s) {
    switch (ch) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (ch < 0x20 || ch == 0x7f) {
          char u[8];
          std::snprintf(u, sizeof u, "\\u%04x", ch);
          out += u;
        } else {
          out += static_cast<char>(ch);
        }
    }
  }
  return out + "\"";
}

//! A number that may be infinite, as the readers accept it ("inf" string).
std::string toml_limit(double v) { return std::isinf(v) && v > 0 ? "\"inf\"" : toml_float(v); }

std::string toml_vec(std::initializer_list<double> v) {
  std::string out = "[";
  for (double x : v) out += (out.size() > 1 ? ", " : "") + toml_float(x);
  return out + "]";
}
std::string toml_vec(const safetrack::Vec2& v) { return toml_vec({v.x(), v.y()}); }

// One [controller] value as TOML, by member type (params.hpp's field table drives the loop).
std::string toml_value(double v) { return toml_limit(v); }
std::string toml_value(std::size_t v) { return std::to_string(v); }
std::string toml_value(const safetrack::BoundArray& v) {
  return toml_vec({v[0], v[1], v[2], v[3]});
}
std::string toml_value(const safetrack::PerformanceParams& p) {
  std::string out;
  safetrack::for_each_field(safetrack::kPerformanceParamFields, [&](const auto& f) {
    out += (out.empty() ? "{ " : ", ") + std::string(f.name) + " = " + toml_float(p.*(f.member));
  });
  return out + " }";
}
template <class E, class = std::enable_if_t<std::is_enum_v<E>>>
std::string toml_value(E v) {
  return toml_string(safetrack::enum_name(v));
}

class Emitter {
 public:
  void section(const std::string& header) { out_ << (out_.tellp() > 0 ? "\n" : "") << header << "\n"; }
  void kv(const std::string& key, const std::string& value) { out_ << key << " = " << value << "\n"; }
  void num(const std::string& key, double v) { kv(key, toml_float(v)); }
  void str(const std::string& key, const std::string& v) { kv(key, toml_string(v)); }
  std::string text() const { return out_.str(); }

 private:
  std::ostringstream out_;
};

}  // namespace

std::string to_toml(const BridgeConfig& c) {
  Emitter e;
  e.section("[scenario]");
  e.str("name", c.scenario_name);
  if (!c.description.empty()) e.str("description", c.description);
  e.num("t0", c.t0);
  e.num("t_final", c.t_final);
  e.num("dt", c.dt);

  e.section("[reference]");
  e.str("type", c.reference_type);
  std::visit(
      [&](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, safetrack::Sinusoid>) {
          e.num("vx", r.vx);
          e.num("amplitude", r.amplitude);
          e.num("omega", r.omega);
          e.num("x0", r.x0);
          e.num("y0", r.y0);
        } else if constexpr (std::is_same_v<T, safetrack::Line>) {
          e.kv("start", toml_vec(r.start));
          e.kv("velocity", toml_vec(r.velocity));
        } else if constexpr (std::is_same_v<T, safetrack::Circle>) {
          e.kv("center", toml_vec(r.center));
          e.num("radius", r.radius);
          e.num("omega", r.omega);
          e.num("phase", r.phase);
        } else if constexpr (std::is_same_v<T, safetrack::Lemniscate>) {
          e.kv("center", toml_vec(r.center));
          e.num("a", r.a);
          e.num("omega", r.omega);
        } else {
          std::string times = "[", pos = "[", vel = "[";
          for (double t : r.times()) times += (times.size() > 1 ? ", " : "") + toml_float(t);
          for (const auto& p : r.positions()) pos += (pos.size() > 1 ? ", " : "") + toml_vec(p);
          for (const auto& v : r.velocities()) vel += (vel.size() > 1 ? ", " : "") + toml_vec(v);
          e.kv("times", times + "]");
          e.kv("positions", pos + "]");
          e.kv("velocities", vel + "]");
        }
      },
      c.reference.variant());

  e.section("[robot]");
  if (!c.robot_name.empty()) e.str("name", c.robot_name);
  if (c.initial_pose)
    e.kv("initial_pose", toml_vec({(*c.initial_pose)[0], (*c.initial_pose)[1], (*c.initial_pose)[2]}));
  if (c.wheel_type != WheelType::none) {
    e.section("[robot.wheels]");
    e.str("type", name(c.wheel_type));
  }
  if (c.wheel_type == WheelType::mecanum) {
    e.num("lx", c.mecanum.lx);
    e.num("ly", c.mecanum.ly);
    e.num("radius", c.mecanum.radius);
    e.kv("max_wheel_speed", toml_limit(c.mecanum.max_wheel_speed));
  } else if (c.wheel_type == WheelType::differential) {
    e.num("track_width", c.differential.track_width);
    e.num("radius", c.differential.radius);
    e.kv("max_wheel_speed", toml_limit(c.differential.max_wheel_speed));
  }

  for (const auto& o : c.obstacles) {
    e.section("[[obstacles]]");
    if (!o.name.empty()) e.str("name", o.name);
    e.kv("position", toml_vec(o.obstacle.position));
    e.kv("velocity", toml_vec(o.obstacle.velocity));
    e.num("radius", o.obstacle.radius);
    e.num("margin", o.obstacle.margin);
    e.num("beta", o.obstacle.beta);
  }

  e.section("[controller]");
  safetrack::for_each_field(safetrack::kControllerParamFields,
                            [&](const auto& f) { e.kv(f.name, toml_value(c.params.*(f.member))); });

  e.section("[lcm]");
  e.str("url", c.url);
  e.str("robot_body", c.robot_body);
  std::string tracked = "[";
  for (const auto& o : c.obstacles)
    if (o.tracked) tracked += (tracked.size() > 1 ? ", " : "") + toml_string(o.name);
  e.kv("tracked_obstacles", tracked + "]");
  e.str("mode", name(c.mode));
  e.num("rate_hz", c.rate_hz);
  e.num("watchdog_timeout", c.watchdog_timeout);
  e.str("preset", kBasePreset);  // the selected preset is merged into [controller] above
  e.str("method", c.method);
  e.str("reference_source", name(c.reference_source));
  e.num("reference_timeout", c.reference_timeout);
  e.str("restart", name(c.restart));
  e.str("after_t_final", name(c.after_t_final));
  e.num("velocity_time_constant", c.velocity_time_constant);
  e.num("obstacle_timeout", c.obstacle_timeout);
  e.num("quaternion_tolerance", c.quaternion_tolerance);
  e.kv("max_bodies", std::to_string(c.max_bodies));
  e.str("channel_prefix", "");  // already applied to the channel names below
  e.num("command_expiry", c.command_expiry);
  e.num("time_window", c.time_window);
  e.kv("resync_after", std::to_string(c.resync_after));
  e.num("max_speed", c.max_speed);
  e.num("jump_tolerance", c.jump_tolerance);
  e.num("max_input_speed", c.max_input_speed);
  e.kv("arena", toml_vec({c.arena[0], c.arena[1], c.arena[2], c.arena[3]}));
  e.num("max_obstacle_size", c.max_obstacle_size);
  e.section("[lcm.channels]");
  e.str("mocap_frame", c.channels.mocap_frame);
  e.str("mocap_pose", c.channels.mocap_pose);
  e.str("obstacles", c.channels.obstacles);
  e.str("reference", c.channels.reference);
  e.str("command", c.channels.command);
  e.str("status", c.channels.status);

  return "# Effective safetrack-bridge configuration, from " + c.source + " (preset \"" + c.preset +
         "\"" + (c.method.empty() ? "" : ", method \"" + c.method + "\"") +
         " merged into [controller])\n\n" + e.text();
}

}  // namespace safetrack_bridge
