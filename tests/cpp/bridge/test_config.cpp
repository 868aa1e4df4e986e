// Configuration: the shipped scenario files, the [lcm] table, overrides, and errors that name
// the key.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "helpers.hpp"

namespace sb = safetrack_bridge;
using bt::scenario_toml;

namespace {
std::string error_of(const std::string& text, const sb::Overrides& ov = {}) {
  try {
    sb::parse_config(text, "bad.toml", ov);
  } catch (const sb::ConfigError& e) {
    return e.what();
  }
  return "";
}
std::string read(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
const std::string kData = std::string(SAFETRACK_SOURCE_DIR) + "/python/safetrack/data/";
}  // namespace

TEST_CASE("config: the shipped scenario files load") {
  for (const char* name : {"experiment", "paper"}) {
    CAPTURE(name);
    const sb::BridgeConfig c = sb::load_config(kData + name + ".toml");
    CHECK(c.scenario_name == name);
    CHECK(c.preset == "safe");  // io::kDefaultPreset, as in safetrack simulate / hil / campaign
    CHECK(c.presets.size() >= 3);  // paper + robust + safe
    CHECK(c.rate_hz == doctest::Approx(1.0 / c.dt));
    CHECK(!c.obstacles.empty());
    // Every preset of the shipped files is valid for the bridge too.
    for (const std::string& p : c.presets) {
      sb::Overrides ov;
      ov.preset = p;
      CHECK_NOTHROW(sb::load_config(kData + name + ".toml", ov));
    }
  }
  const sb::BridgeConfig e = sb::load_config(kData + "experiment.toml");
  CHECK(e.wheel_type == sb::WheelType::mecanum);
  CHECK(e.mecanum.radius == 0.04);
  CHECK(e.robot_body == "robot");
  CHECK(e.params.u_max == 0.4);
  CHECK(e.params.method == safetrack::Method::safe);  // the default preset
  sb::Overrides robust;
  robust.preset = "robust";
  CHECK(sb::load_config(kData + "experiment.toml", robust).params.tau_scale[0] == 0.25);
  CHECK(e.reference_type == "line");
  sb::Overrides base;
  base.preset = "paper";  // the file's [controller] itself
  CHECK(sb::load_config(kData + "experiment.toml", base).params.tau_scale[0] == 0.1);
  const sb::BridgeConfig p = sb::load_config(kData + "paper.toml");
  CHECK(p.wheel_type == sb::WheelType::none);  // no [robot.wheels]: body commands only
  CHECK(p.wheel_count() == 0);
  CHECK(p.params.u_max == 3.0);  // robust
  CHECK(std::isinf(sb::load_config(kData + "paper.toml", base).params.u_max));
}

TEST_CASE("config: defaults, [lcm] keys and presets") {
  const sb::BridgeConfig c = bt::config();
  CHECK(c.mode == sb::Mode::on_pose);
  CHECK(c.rate_hz == doctest::Approx(100.0));
  CHECK(c.watchdog_timeout == 0.05);
  CHECK(c.channels.mocap_frame == "MOCAP");
  CHECK(c.channels.command == "WHEEL_COMMAND");
  CHECK(c.params.perf_1.delta_l == 0.2);
  CHECK(c.params.perf_1.mu == 0.2);

  const sb::BridgeConfig d = bt::config(R"(
url = "udpm://239.255.76.67:7701?ttl=0"
robot_body = "rover"
mode = "fixed_rate"
rate_hz = 250
watchdog_timeout = 0.1
preset = "slow"
method = "no_filter"
reference_source = "stream"
restart = "reset"
after_t_final = "continue"
tracked_obstacles = ["post"]
channels = { mocap_frame = "F", command = "C", status = "S", reference = "R" }
)");
  CHECK(d.url == "udpm://239.255.76.67:7701?ttl=0");
  CHECK(d.robot_body == "rover");
  CHECK(d.mode == sb::Mode::fixed_rate);
  CHECK(d.rate_hz == 250.0);
  CHECK(d.preset == "slow");
  CHECK(d.params.perf_1.mu == 0.1);       // the preset's field
  CHECK(d.params.perf_1.delta_l == 0.2);  // merged with the base perf_1
  CHECK(d.params.u_max == 0.2);
  CHECK(d.params.method == safetrack::Method::no_filter);
  CHECK(d.reference_source == sb::ReferenceSource::stream);
  CHECK(d.restart == sb::Restart::reset);
  CHECK(d.after_t_final == sb::AfterFinal::continue_);
  CHECK(d.obstacles[0].tracked);
  CHECK(d.tracked_count() == 1);
  CHECK(d.channels.mocap_frame == "F");
  CHECK(d.channels.mocap_pose == "MOCAP_POSE");

  sb::Overrides ov;
  ov.lcm_url = "memq://";
  ov.preset = "slow";
  ov.method = "inflexible";
  ov.mode = "fixed_rate";
  ov.rate_hz = 30.0;
  ov.watchdog_timeout = 0.2;
  const sb::BridgeConfig o = sb::parse_config(scenario_toml(), "t.toml", ov);
  CHECK(o.url == "memq://");
  CHECK(o.params.u_max == 0.2);
  CHECK(o.params.method == safetrack::Method::inflexible);
  CHECK(o.mode == sb::Mode::fixed_rate);
  CHECK(o.rate_hz == 30.0);
  CHECK(o.watchdog_timeout == 0.2);
}

TEST_CASE("config: --print-config output loads back to the same configuration") {
  for (const std::string& text :
       {read(kData + "experiment.toml"), read(kData + "paper.toml"),
        scenario_toml("tracked_obstacles = [\"post\"]\nmode = \"fixed_rate\"\npreset = \"slow\"",
                      "[[obstacles]]\nname = \"mover\"\nposition = [1.0, 2.0]\nvelocity = [0.1, 0.0]\n"
                      "radius = 0.1\nmargin = 0.1\nbeta = 0.0")}) {
    const sb::BridgeConfig a = sb::parse_config(text, "a.toml");
    const std::string once = sb::to_toml(a);
    const sb::BridgeConfig b = sb::parse_config(once, "b.toml");
    const std::string twice = sb::to_toml(b);
    CHECK(once.substr(once.find('\n')) == twice.substr(twice.find('\n')));
    CHECK(b.params.perf_1.delta_l == a.params.perf_1.delta_l);
    CHECK(b.params.u_max == a.params.u_max);
    CHECK(b.tracked_count() == a.tracked_count());
    CHECK(b.mode == a.mode);
  }
}

TEST_CASE("config: sampled and closed-form references") {
  const std::string head = R"(
[scenario]
name = "s"
t_final = 10.0
dt = 0.01
[robot]
initial_pose = [-10.0, 0.0, -0.8]
[controller]
)";  // a start every preset admits (10 m behind p_d(0), e2 inside its funnel): checked as in Python
  sb::BridgeConfig c = sb::parse_config(head + R"(
[reference]
type = "sampled"
times = [0.0, 1.0, 2.0]
positions = [[0.0, 0.0], [1.0, 0.0], [2.0, 2.0]]
)", "s.toml");
  CHECK(c.reference_type == "sampled");
  // Central differences at the middle sample, one-sided at the ends.
  CHECK(c.reference.sample(1.0).velocity.x() == doctest::Approx(1.0));
  CHECK(c.reference.sample(1.0).velocity.y() == doctest::Approx(1.0));
  CHECK(c.reference.sample(0.0).velocity.x() == doctest::Approx(1.0));
  c = sb::parse_config(head + "[reference]\ntype = \"circle\"\ncenter = [1, 2]\nradius = 3\nomega = 0.5\n", "c.toml");
  CHECK(c.reference.sample(0.0).position.x() == doctest::Approx(4.0));
  c = sb::parse_config(head + "[reference]\ntype = \"lemniscate\"\ncenter = [0, 0]\na = 2\nomega = 0.1\n", "l.toml");
  CHECK(c.reference_type == "lemniscate");
  c = sb::parse_config(head + "[reference]\ntype = \"sinusoid\"\nvx = 0.5\namplitude = -10\nomega = 0.05\nx0 = 0\ny0 = 0\n", "p.toml");
  CHECK(c.reference.sample(10.0).position.x() == doctest::Approx(5.0));
}

TEST_CASE("config: errors name the file and the key") {
  struct Case {
    std::string lcm, extra, key, text;
  };
  const Case cases[] = {
      {"mdoe = \"on_pose\"", "", "bad.toml: lcm.mdoe: unknown key (did you mean \"mode\"?)", ""},
      {"mode = \"sometimes\"", "", "lcm.mode: \"sometimes\" is unknown; allowed: on_pose, fixed_rate", ""},
      {"rate_hz = -5", "", "lcm.rate_hz: -5 is out of range", ""},
      {"rate_hz = \"fast\"", "", "lcm.rate_hz: expected a number, got string \"fast\"", ""},
      {"watchdog_timeout = 0", "", "lcm.watchdog_timeout: 0 is out of range", ""},
      {"preset = \"fastest\"", "", "lcm.preset: preset \"fastest\" is unknown; available: paper, slow", ""},
      {"method = \"magic\"", "", "lcm.method: \"magic\" is unknown", ""},
      {"tracked_obstacles = [\"ghost\"]", "", "lcm.tracked_obstacles[0]: \"ghost\" is not the name of any [[obstacles]]", ""},
      {"tracked_obstacles = [\"robot\"]", "", "lcm.tracked_obstacles[0]: \"robot\" is the robot's mocap body", ""},
      {"channels = { command = \"X\", status = \"X\" }", "", "lcm.channels.status: \"X\" is also lcm.channels.command", ""},
      {"channels = { comand = \"X\" }", "", "lcm.channels.comand: unknown key (did you mean \"command\"?)", ""},
      {"quaternion_tolerance = 2", "", "lcm.quaternion_tolerance: 2 is out of range", ""},
      {"rate_hz = 10\ncommand_expiry = 0.001", "", "lcm.command_expiry: 0.001 is out of range; allowed: [0.1, 10]", ""},
      {"mode = \"fixed_rate\"\nrate_hz = 10\nwatchdog_timeout = 0.05", "", "lcm.watchdog_timeout: 0.05 is out of range; allowed: [0.1, 10]", ""},
      {"max_bodies = 0", "", "lcm.max_bodies: 0 is out of range", ""},
      {"", "[extra]\nx = 1\n", "bad.toml: extra: unknown key", ""},
  };
  for (const Case& c : cases) {
    CAPTURE(c.key);
    const std::string err = error_of(scenario_toml(c.lcm, c.extra));
    CHECK(err.find(c.key) != std::string::npos);
    if (err.find(c.key) == std::string::npos) MESSAGE(err);
  }
  // Errors in the scenario schema proper (edit the base text).
  auto replaced = [](const std::string& from, const std::string& to) {
    std::string t = scenario_toml();
    const auto at = t.find(from);
    REQUIRE(at != std::string::npos);
    return t.replace(at, from.size(), to);
  };
  const std::pair<std::string, std::string> edits[][1] = {
      {{"iota = 12.0", "iota = 0.5"}}, {{"iota = 12.0", "iotta = 12.0"}},
      {{"u_max = 0.4", "u_max = -1"}}, {{"type = \"mecanum\"", "type = \"tracked\""}},
      {{"lx = 0.1", "lx = 0.0"}},      {{"radius = 0.12", "radius = -0.12"}},
      {{"dt = 0.01", "dt = 0"}},       {{"type = \"line\"", "type = \"spiral\""}},
      {{"margin = 0.18", "margin = \"wide\""}}, {{"perf_1 = { rho_0 = 0.5,", "perf_1 = { rho_zero = 0.5,"}},
  };
  const char* keys[] = {"bad.toml: controller: iota = 0.5 is out of range; allowed: (1, inf)",
                        "controller.iotta: unknown key (did you mean \"iota\"?)",
                        "controller: u_max = -1 is out of range",
                        "robot.wheels.type: \"tracked\" is unknown; allowed: mecanum, differential",
                        "robot.wheels: MecanumWheels.lx",
                        "obstacles[0]: obstacle radius",
                        "scenario.dt: 0 is out of range",
                        "reference.type: \"spiral\" is unknown",
                        "obstacles[0].margin: expected a number, got string \"wide\"",
                        "controller.perf_1.rho_zero: unknown key"};
  for (std::size_t i = 0; i < std::size(edits); ++i) {
    CAPTURE(keys[i]);
    const std::string err = error_of(replaced(edits[i][0].first, edits[i][0].second));
    CHECK(err.find(keys[i]) != std::string::npos);
    if (err.find(keys[i]) == std::string::npos) MESSAGE(err);
  }
  // Invalid TOML: position given.
  const std::string err = error_of("[scenario]\nname = \"x\nt_final = 1\n");
  CHECK(err.find("bad.toml: invalid TOML") != std::string::npos);
  CHECK(err.find("line 2") != std::string::npos);
  CHECK(error_of("[scenario]\nname = \"x\"\n").find("bad.toml: reference: missing required key") !=
        std::string::npos);
  // Line numbers of the offending key.
  CHECK(error_of(scenario_toml("mode = 3")).find("(line ") != std::string::npos);
  // Command-line overrides are checked like the file.
  sb::Overrides ov;
  ov.mode = "never";
  CHECK(error_of(scenario_toml(), ov).find("--mode: \"never\" is unknown") != std::string::npos);
  ov = {};
  ov.preset = "nope";
  CHECK(error_of(scenario_toml(), ov).find("--preset: preset \"nope\" is unknown") != std::string::npos);
  ov = {};
  ov.method = "nope";
  CHECK(error_of(scenario_toml(), ov).find("--method: \"nope\" is unknown") != std::string::npos);
  // An unreadable file.
  try {
    sb::load_config("/nonexistent/x.toml");
    CHECK(false);
  } catch (const sb::ConfigError& e) {
    CHECK(std::string(e.what()) == "/nonexistent/x.toml: cannot read the file");
  }
}

namespace {
// A valid value of a [controller] field different from the default (params.hpp's table).
template <class M>
void other_value(M& v) {
  if constexpr (std::is_same_v<M, double>) {
    v = std::isinf(v) ? 7.0 : (v == 0.0 ? 0.25 : 0.5 * v);
  } else if constexpr (std::is_same_v<M, std::size_t>) {
    v = v / 2;
  } else if constexpr (std::is_same_v<M, safetrack::BoundArray>) {
    for (double& x : v) x += 0.5;
  } else if constexpr (std::is_same_v<M, safetrack::PerformanceParams>) {
    v.mu *= 0.5;
    v.delta_r = 0.5 * v.delta_r + 0.25;
  } else {
    v = safetrack::EnumInfo<M>::values[safetrack::EnumInfo<M>::size - 1].value;
  }
}
template <class M>
bool same(const M& a, const M& b) {
  if constexpr (std::is_same_v<M, safetrack::PerformanceParams>) {
    return a.rho_0 == b.rho_0 && a.rho_inf == b.rho_inf && a.mu == b.mu && a.delta_r == b.delta_r &&
           a.delta_l == b.delta_l;
  } else {
    return a == b;
  }
}
}  // namespace

TEST_CASE("config: every [controller] field of the table round-trips and is checked by name") {
  sb::Overrides paper;
  paper.preset = "paper";  // the [controller] table itself (the default preset is safe)
  const sb::BridgeConfig base = sb::parse_config(read(kData + "paper.toml"), "paper.toml", paper);
  std::size_t n = 0;
  safetrack::for_each_field(safetrack::kControllerParamFields, [&](const auto& f) {
    CAPTURE(f.name);
    // Written by to_toml from the table, read back by parse_config through the table.
    sb::BridgeConfig c = base;
    other_value(c.params.*(f.member));
    CHECK(!same(c.params.*(f.member), base.params.*(f.member)));
    const sb::BridgeConfig back = sb::parse_config(sb::to_toml(c), "back.toml");
    CHECK(same(back.params.*(f.member), c.params.*(f.member)));
    // A value of the wrong type names the key path.
    const std::string text = read(kData + "paper.toml");
    const std::size_t at = text.find("\n[controller]\n");
    REQUIRE(at != std::string::npos);
    std::string bad = text;
    const std::string key = "\n" + std::string(f.name) + " = ";
    const std::size_t k = bad.find(key, at);
    REQUIRE(k != std::string::npos);
    bad.replace(k, bad.find('\n', k + 1) - k, key + "true");
    const std::string msg = error_of(bad);
    CAPTURE(msg);
    CHECK(msg.find("controller." + std::string(f.name) + ": expected") != std::string::npos);
    ++n;
  });
  CHECK(n == safetrack::field_count(safetrack::kControllerParamFields));
  // A preset naming an unknown field gets the table's names as the allowed keys.
  const std::string msg =
      error_of(bt::scenario_toml("preset = \"x\"", "[presets.x]\nkapa_1 = 1.0\n"));
  CAPTURE(msg);
  CHECK(msg.find("presets.x.kapa_1: unknown key (did you mean \"kappa_1\"?)") != std::string::npos);
}

// ------------------------------------------------------------- the shared scenario parser ---

#include <safetrack/io/scenario_file.hpp>

namespace {
bool same_params(const safetrack::ControllerParams& a, const safetrack::ControllerParams& b) {
  bool ok = true;
  safetrack::for_each_field(safetrack::kControllerParamFields,
                            [&](const auto& f) { ok = ok && same(a.*(f.member), b.*(f.member)); });
  return ok;
}
}  // namespace

TEST_CASE("scenario_file: the bridge and the parser read the same scenario") {
  for (const char* name : {"experiment", "paper"}) {
    CAPTURE(name);
    const std::string text = read(kData + name + ".toml");
    const safetrack::io::ScenarioFile s = safetrack::io::parse_scenario(text, name);
    const sb::BridgeConfig c = sb::parse_config(text, name);
    CHECK(s.name == c.scenario_name);
    CHECK(s.preset_names() == c.presets);
    CHECK(same_params(*s.preset(c.preset), c.params));
    REQUIRE(s.obstacles.size() == c.obstacles.size());
    for (std::size_t k = 0; k < s.obstacles.size(); ++k) {
      CHECK(s.obstacles[k].position == c.obstacles[k].obstacle.position);
      CHECK(s.obstacles[k].radius == c.obstacles[k].obstacle.radius);
    }
  }
}

TEST_CASE("scenario_file: write -> read gives the same bits") {
  const std::string text = read(kData + "experiment.toml");
  safetrack::io::ScenarioFile s = safetrack::io::parse_scenario(text, "experiment.toml");
  // Awkward doubles: not short in decimal, tiny, huge, subnormal.
  safetrack::ControllerParams p = s.presets.back().second;
  p.kappa_1 = 0.1 + 0.2;
  p.kappa_2 = 1.0 / 3.0;
  p.alpha = 1e-300;
  p.tau_max = 1.7976931348623157e308;
  p.e1_min = 4.9e-324;
  p.tau_scale = {0.1, 2.0 / 3.0, 1e-17, 123456789.125};
  p.u_max = safetrack::kInf;
  p.perf_1.mu = std::nextafter(0.2, 1.0);
  s.presets.emplace_back("awkward", p);
  s.obstacles[0].beta = 0.1 + 0.7;
  const std::string once = safetrack::io::to_toml_text(safetrack::io::scenario_table(s));
  const safetrack::io::ScenarioFile back = safetrack::io::parse_scenario(once, "back.toml");
  REQUIRE(back.presets.size() == s.presets.size());
  for (const auto& named : s.presets) {
    CAPTURE(named.first);
    REQUIRE(back.preset(named.first) != nullptr);
    CHECK(same_params(*back.preset(named.first), named.second));
  }
  CHECK(back.obstacles[0].beta == s.obstacles[0].beta);
  CHECK(back.t_final == s.t_final);
  CHECK(back.dt == s.dt);
  CHECK(back.initial_pose == s.initial_pose);
  CHECK(back.mecanum.radius == s.mecanum.radius);
  CHECK(once.find("u_max = \"inf\"") != std::string::npos);  // the reader's spelling of no limit
  // The same text again (the writer is deterministic).
  CHECK(safetrack::io::to_toml_text(safetrack::io::scenario_table(back)) == once);
#if defined(TOML_FLOAT_CHARCONV) && TOML_FLOAT_CHARCONV
  CHECK(once.find("0.30000000000000004") != std::string::npos);  // shortest round trip
  CHECK(once.find("dt = 0.01\n") != std::string::npos);
#endif
}

TEST_CASE("scenario_file: did you mean") {
  using safetrack::io::closest_match;
  CHECK(closest_match("kapa_1", {"kappa_1", "kappa_2", "l_1"}) == "kappa_1");
  CHECK(closest_match("propsed", {"proposed", "inflexible", "no_filter"}) == "proposed");
  CHECK(closest_match("omni", {"mecanum", "differential"}).empty());
  CHECK(closest_match("x", {}).empty());
}
