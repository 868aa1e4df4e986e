// Configuration of safetrack-bridge; see bridge_config.hpp for the schema. The scenario part is
// read and written by the project's one scenario-file parser (safetrack/io/scenario_file.hpp);
// this file adds the bridge's own [lcm] table, the command-line overrides and the preset choice.
#include "bridge_config.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <utility>

#include <safetrack/io/scenario_file.hpp>

namespace safetrack_bridge {

namespace io = safetrack::io;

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

using io::detail::join;

const std::vector<std::string> kMethods = io::detail::enum_names<safetrack::Method>();

safetrack::Method method_from(const std::string& s) {
  safetrack::Method m = safetrack::Method::proposed;
  safetrack::enum_parse(s.c_str(), m);
  return m;
}

WheelType wheel_type_of(io::WheelType w) {
  return w == io::WheelType::mecanum ? WheelType::mecanum
         : w == io::WheelType::differential ? WheelType::differential
                                            : WheelType::none;
}

void parse_lcm(const io::TomlReader& rd, const toml::node& node, BridgeConfig& c,
               std::vector<std::string>& tracked, const toml::node*& tracked_node) {
  const toml::table& t = rd.table(node, "lcm");
  rd.keys(t, "lcm",
          {"url", "robot_body", "tracked_obstacles", "mode", "rate_hz", "watchdog_timeout", "preset",
           "method", "reference_source", "reference_timeout", "restart", "after_t_final",
           "velocity_time_constant", "obstacle_timeout", "quaternion_tolerance", "max_bodies",
           "channels", "channel_prefix", "command_expiry", "time_window", "resync_after", "spin_window",
           "max_speed", "jump_tolerance", "max_input_speed", "arena", "max_obstacle_size"});
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    const std::string kp = "lcm." + key;
    if (key == "url") c.url = rd.string(v, kp);
    else if (key == "robot_body") c.robot_body = rd.string(v, kp);
    else if (key == "tracked_obstacles") {
      tracked_node = &v;
      if (!v.is_array()) rd.fail(kp, "expected an array of obstacle names, got " + io::detail::type_name(v), &v);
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
    else if (key == "spin_window") c.spin_window = rd.number(v, kp);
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
          rd.fail(kp + "[" + std::to_string(i) + "]", io::detail::fmt(a[i]) + " is out of range; allowed: [-1e6, 1e6]", &v);
      if (!(a[0] < a[1])) rd.fail(kp, "xmin = " + io::detail::fmt(a[0]) + " must be < xmax = " + io::detail::fmt(a[1]), &v);
      if (!(a[2] < a[3])) rd.fail(kp, "ymin = " + io::detail::fmt(a[2]) + " must be < ymax = " + io::detail::fmt(a[3]), &v);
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
void check_lcm(const io::TomlReader& rd, const BridgeConfig& c) {
  // Closed ranges [lo, hi] (the negated test also catches nan).
  auto range = [&](const char* key, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi))
      rd.fail(std::string("lcm.") + key, io::detail::fmt(v) + " is out of range; allowed: [" + io::detail::fmt(lo) + ", " + io::detail::fmt(hi) + "]");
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
  range("spin_window", c.spin_window, 0.0, 0.05);
  range("velocity_time_constant", c.velocity_time_constant, 0.0, 60.0);
  range("jump_tolerance", c.jump_tolerance, 0.0, 10.0);
  range("max_input_speed", c.max_input_speed, 1e-3, 10000.0);
  range("max_obstacle_size", c.max_obstacle_size, 1e-3, 1e4);
  if (!(c.quaternion_tolerance > 0.0 && c.quaternion_tolerance < 1.0))
    rd.fail("lcm.quaternion_tolerance", io::detail::fmt(c.quaternion_tolerance) + " is out of range; allowed: (0, 1)");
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


BridgeConfig parse_config_impl(std::string_view text, const std::string& source, const Overrides& ov) {
  const io::TomlReader rd(source);
  const toml::table doc = io::parse_toml(text, source);
  // The scenario part: the shared parser (every preset validated and start-checked).
  const io::ScenarioFile sf = io::read_scenario(doc, source, {"lcm"});

  BridgeConfig c;
  c.source = source;
  c.scenario_name = sf.name;
  c.description = sf.description;
  c.t0 = sf.t0;
  c.t_final = sf.t_final;
  c.dt = sf.dt;
  c.rate_hz = 1.0 / c.dt;
  c.reference = sf.reference;
  c.reference_type = sf.reference_type;
  c.initial_pose = sf.initial_pose;
  if (sf.robot_name) {
    c.robot_name = *sf.robot_name;
    if (!c.robot_name.empty()) c.robot_body = c.robot_name;
  }
  c.wheel_type = wheel_type_of(sf.wheel_type);
  c.mecanum = sf.mecanum;
  c.differential = sf.differential;
  for (std::size_t k = 0; k < sf.obstacles.size(); ++k) {
    ObstacleConfig o;
    o.name = sf.obstacle_names[k].value_or("");
    o.obstacle = sf.obstacles[k];
    c.obstacles.push_back(std::move(o));
  }
  c.presets = sf.preset_names();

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
  if (ov.spin_window) c.spin_window = *ov.spin_window;
  if (!c.channel_prefix.empty())
    for (std::string* ch : {&c.channels.mocap_frame, &c.channels.mocap_pose, &c.channels.obstacles,
                            &c.channels.reference, &c.channels.command, &c.channels.status})
      if (!ch->empty()) *ch = c.channel_prefix + *ch;
  // Defaults derived from other settings (0 = not given).
  if (c.command_expiry == 0.0 && std::isfinite(c.rate_hz) && c.rate_hz > 0.0) c.command_expiry = 3.0 / c.rate_hz;
  check_lcm(rd, c);

  // Effective controller parameters: the preset (already merged onto [controller] and
  // validated by the parser), then the method.
  if (c.preset.empty()) c.preset = sf.default_preset();
  const safetrack::ControllerParams* preset = sf.preset(c.preset);
  if (preset == nullptr)
    rd.fail(ov.preset ? "--preset" : "lcm.preset",
            "preset \"" + c.preset + "\" is unknown" + io::did_you_mean(c.preset, c.presets) +
                "; available: " + join(c.presets));
  c.params = *preset;
  if (!c.method.empty()) c.params.method = method_from(c.method);
  if (c.max_speed == 0.0) c.max_speed = std::isfinite(c.params.u_max) ? std::max(2.0 * c.params.u_max, 0.1) : 5.0;
  if (!(c.max_speed >= 1e-3 && c.max_speed <= 1000.0))
    rd.fail("lcm.max_speed", io::detail::fmt(c.max_speed) + " is out of range; allowed: [0.001, 1000]");
  return c;
}

}  // namespace

BridgeConfig parse_config(std::string_view text, const std::string& source, const Overrides& ov) {
  try {
    return parse_config_impl(text, source, ov);
  } catch (const io::ScenarioFileError& e) {
    throw ConfigError(e.source(), e.key(), e.message());
  }
}

BridgeConfig load_config(const std::string& path, const Overrides& overrides) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, "", "cannot read the file");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw ConfigError(path, "", "cannot read the file");
  return parse_config(s.str(), path, overrides);
}

std::string to_toml(const BridgeConfig& c) {
  // The scenario part through the shared writer, the selected preset as [controller].
  io::ScenarioFile sf;
  sf.name = c.scenario_name;
  sf.description = c.description;
  sf.t0 = c.t0;
  sf.t_final = c.t_final;
  sf.dt = c.dt;
  sf.reference = c.reference;
  sf.reference_type = c.reference_type;
  if (!c.robot_name.empty()) sf.robot_name = c.robot_name;
  if (c.initial_pose) sf.initial_pose = *c.initial_pose;
  sf.wheel_type = c.wheel_type == WheelType::mecanum        ? io::WheelType::mecanum
                  : c.wheel_type == WheelType::differential ? io::WheelType::differential
                                                            : io::WheelType::none;
  sf.mecanum = c.mecanum;
  sf.differential = c.differential;
  for (const auto& o : c.obstacles) {
    sf.obstacles.push_back(o.obstacle);
    sf.obstacle_names.push_back(o.name.empty() ? std::nullopt : std::optional<std::string>(o.name));
  }
  sf.presets.emplace_back(io::kBasePreset, c.params);
  toml::table doc = io::scenario_table(sf);

  toml::table lcm;
  lcm.insert("url", c.url);
  lcm.insert("robot_body", c.robot_body);
  toml::array tracked;
  for (const auto& o : c.obstacles)
    if (o.tracked) tracked.push_back(o.name);
  lcm.insert("tracked_obstacles", std::move(tracked));
  lcm.insert("mode", name(c.mode));
  lcm.insert("rate_hz", c.rate_hz);
  lcm.insert("watchdog_timeout", c.watchdog_timeout);
  lcm.insert("preset", io::kBasePreset);  // the selected preset is merged into [controller]
  lcm.insert("method", c.method);
  lcm.insert("reference_source", name(c.reference_source));
  lcm.insert("reference_timeout", c.reference_timeout);
  lcm.insert("restart", name(c.restart));
  lcm.insert("after_t_final", name(c.after_t_final));
  lcm.insert("velocity_time_constant", c.velocity_time_constant);
  lcm.insert("obstacle_timeout", c.obstacle_timeout);
  lcm.insert("quaternion_tolerance", c.quaternion_tolerance);
  lcm.insert("max_bodies", static_cast<std::int64_t>(c.max_bodies));
  lcm.insert("channel_prefix", "");  // already applied to the channel names below
  lcm.insert("command_expiry", c.command_expiry);
  lcm.insert("time_window", c.time_window);
  lcm.insert("resync_after", static_cast<std::int64_t>(c.resync_after));
  lcm.insert("max_speed", c.max_speed);
  lcm.insert("jump_tolerance", c.jump_tolerance);
  lcm.insert("max_input_speed", c.max_input_speed);
  toml::array arena;
  for (double v : c.arena) arena.push_back(v);
  lcm.insert("arena", std::move(arena));
  lcm.insert("max_obstacle_size", c.max_obstacle_size);
  lcm.insert("spin_window", c.spin_window);
  toml::table channels;
  channels.insert("mocap_frame", c.channels.mocap_frame);
  channels.insert("mocap_pose", c.channels.mocap_pose);
  channels.insert("obstacles", c.channels.obstacles);
  channels.insert("reference", c.channels.reference);
  channels.insert("command", c.channels.command);
  channels.insert("status", c.channels.status);
  lcm.insert("channels", std::move(channels));
  doc.insert("lcm", std::move(lcm));

  return "# Effective safetrack-bridge configuration, from " + c.source + " (preset \"" + c.preset +
         "\"" + (c.method.empty() ? "" : ", method \"" + c.method + "\"") +
         " merged into [controller])\n\n" + io::to_toml_text(doc);
}

}  // namespace safetrack_bridge
