// BridgeCore on a fake clock: start, validation counters, watchdog and restart, obstacles
// (tracked, streamed), streamed reference, t_final, fixed rate, shutdown, agreement with an
// in-process Controller loop, and no allocation in the loop.
#include <doctest/doctest.h>

#include "alloc_counter.hpp"
#include "helpers.hpp"
#include "safetrack/simulator.hpp"
#include "safetrack/status.hpp"
#include "safetrack/unicycle.hpp"

namespace sb = safetrack_bridge;
namespace bs = safetrack_bridge::bridge_status;
using bt::encode;
using bt::utime_at;
using bt::bridge_bits;
using bt::kHalfPi;
using std::chrono::milliseconds;

namespace {


std::uint32_t controller_bits(std::int32_t status) { return static_cast<std::uint32_t>(status) & 0xffffu; }

//! A core with its transport; feeds robot poses at 100 Hz on the fake clock.
struct Rig : bt::CoreRig {
  using CoreRig::CoreRig;
  void send_frame(const safetrack_msgs::mocap_frame_t& f) {
    const auto b = encode(f);
    core.on_mocap_frame(b.data(), b.size(), tr.clock);
  }
  void send_pose(int k, double x = 0.0, double y = -0.5, double yaw = kHalfPi) {
    send_frame(bt::frame(utime_at(k), {bt::body("robot", utime_at(k), x, y, yaw)}));
  }
  //! Pose k after 10 ms of clock.
  void tick_pose(int k, double x = 0.0, double y = -0.5, double yaw = kHalfPi) {
    advance(milliseconds(10));
    send_pose(k, x, y, yaw);
  }
};

}  // namespace

TEST_CASE("core: zero commands while waiting, start at the first valid pose") {
  Rig r;
  r.core.on_timer(r.tr.clock);  // the first tick
  CHECK(r.tr.commands == 1);
  CHECK(bridge_bits(r.tr.command().status) == bs::waiting);
  CHECK(r.tr.command().nwheels == 4);
  CHECK(r.tr.status().latency_us == -1);
  r.advance(milliseconds(100));  // 100 Hz zero commands
  CHECK(r.tr.commands == 11);
  CHECK(r.tr.command().u == 0.0);
  CHECK_FALSE(r.core.started());

  r.send_pose(0);
  CHECK(r.core.started());
  CHECK(r.tr.commands == 12);
  const auto c = r.tr.command();
  CHECK(c.utime == utime_at(0));
  CHECK(bridge_bits(c.status) == 0);
  CHECK((controller_bits(c.status) & safetrack::status::zero_command) == 0);
  CHECK(c.u != 0.0);
  for (double s : c.wheel_speed) CHECK(std::isfinite(s));
  const auto st = r.tr.status();
  CHECK(st.seq == c.seq);
  CHECK(st.t == 0.0);
  CHECK(st.phi == doctest::Approx(kHalfPi));
  CHECK(st.e1 == doctest::Approx(0.5));
  CHECK(st.x_measured == st.x);  // no sensor model: the controller sees the pose it is given
  CHECK(st.e1_measured == st.e1);
  CHECK(st.nobstacles == 1);
  CHECK(st.distance[0] > 1.0);
  CHECK(st.latency_us == 0);  // fake clock: receipt and publication at the same instant
  CHECK(st.poses_received == 1);
  CHECK(r.tr.logged("started: t0 = 0.000000 s"));
  // Running on poses: no zero ticks in between.
  r.advance(milliseconds(30));
  CHECK(r.tr.commands == 12);
  r.send_pose(1);
  CHECK(r.tr.status().t == doctest::Approx(0.01));
  CHECK(r.tr.commands == 13);
}

TEST_CASE("core: bad robot samples are counted and ignored") {
  Rig r;
  r.send_pose(0);
  const int n0 = r.tr.commands;
  auto bad = bt::body("robot", utime_at(1), std::nan(""), -0.5, kHalfPi);
  r.send_frame(bt::frame(utime_at(1), {bad}));
  bad = bt::body("robot", utime_at(1), 0.0, -0.5, kHalfPi);
  bad.orientation[0] *= 1.01;  // non-unit quaternion
  r.send_frame(bt::frame(utime_at(1), {bad}));
  bad = bt::body("robot", utime_at(1), 0.0, -0.5, kHalfPi, false);  // mocap lost the body
  r.send_frame(bt::frame(utime_at(1), {bad}));
  r.send_pose(0);   // duplicate utime
  r.send_pose(-1);  // older
  const std::uint8_t junk[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  r.core.on_mocap_frame(junk, sizeof junk, r.tr.clock);
  r.core.on_mocap_pose(junk, sizeof junk, r.tr.clock);
  r.core.on_obstacle_set(junk, 3, r.tr.clock);
  CHECK(r.tr.commands == n0);  // none of them produced a command
  const auto& c = r.core.counters();
  CHECK(c.poses_received == 6);
  CHECK(c.poses_rejected == 3);
  CHECK(c.out_of_order == 2);
  CHECK(c.decode_errors == 3);
  r.send_pose(1);
  const auto st = r.tr.status();
  CHECK(st.poses_received == 7);
  CHECK(st.poses_rejected == 3);
  CHECK(st.out_of_order == 2);
  CHECK(st.decode_errors == 3);
  CHECK(std::isfinite(r.tr.command().u));
  // A pose on the single-pose channel counts the same way.
  const auto single = encode(bt::body("robot", utime_at(2), 0.0, -0.49, kHalfPi));
  r.core.on_mocap_pose(single.data(), single.size(), r.tr.clock);
  CHECK(r.tr.status().poses_received == 8);
  CHECK(r.tr.command().utime == utime_at(2));
  // Other bodies of the lab are ignored (not counted).
  r.send_frame(bt::frame(utime_at(3), {bt::body("wand", utime_at(3), 9, 9, 0)}));
  CHECK(r.core.counters().poses_received == 8);
}

TEST_CASE("core: watchdog trips, publishes zeros at the rate, resumes") {
  Rig r;
  for (int k = 0; k < 10; ++k) r.tick_pose(k, 0.0, -0.5 + 0.001 * k);
  const int n0 = r.tr.commands;
  const auto eta_before = r.core.controller().eta();
  // No pose for 49 ms: nothing; at 50 ms: a zero command at once.
  r.advance(milliseconds(49));
  CHECK(r.tr.commands == n0);
  r.advance(milliseconds(1));
  CHECK(r.tr.commands == n0 + 1);
  CHECK(bridge_bits(r.tr.command().status) == bs::watchdog);
  CHECK(r.tr.command().u == 0.0);
  for (double s : r.tr.command().wheel_speed) CHECK(s == 0.0);
  CHECK(r.tr.status().watchdog_trips == 1);
  CHECK(r.core.tripped());
  r.advance(milliseconds(100));  // zeros at 100 Hz while tripped
  CHECK(r.tr.commands == n0 + 11);
  CHECK(bridge_bits(r.tr.command().status) == bs::watchdog);
  CHECK(r.core.counters().watchdog_trips == 1);
  // Poses back: resume (eta and funnel clock continue).
  r.send_pose(20, 0.0, -0.49);
  CHECK_FALSE(r.core.tripped());
  CHECK(bridge_bits(r.tr.command().status) == bs::resumed);
  CHECK(r.tr.command().u != 0.0);
  CHECK(r.tr.status().t == doctest::Approx(0.2));
  const auto eta_after = r.core.controller().eta();
  CHECK(eta_after[0] == doctest::Approx(eta_before[0]).epsilon(0.5));  // not reset to zero by a reset
  r.tick_pose(21, 0.0, -0.49);
  CHECK(bridge_bits(r.tr.command().status) == 0);
  CHECK(r.tr.logged("watchdog: no valid robot pose"));
  // A second trip counts again.
  r.advance(milliseconds(60));
  CHECK(r.core.counters().watchdog_trips == 2);
}

TEST_CASE("core: the telemetry is the step record, column by column") {
  Rig r;
  for (int k = 0; k < 50; ++k) r.tick_pose(k, 0.01 * k, -0.5 + 0.002 * k, kHalfPi - 0.001 * k);
  const auto st = r.tr.status();
  const auto c = r.tr.command();
  REQUIRE(bridge_bits(st.status) == 0);
  // The values of SimulationResult's columns for this step (simulator.hpp's expressions).
  const safetrack::Diagnostics& d = r.core.controller().diagnostics();
  const safetrack::Pose p = d.pose, seen = d.pose;
  const safetrack::TrackingErrors* truth = nullptr;
  int checked = 0;
#define ST_CHECK_COLUMN_(name, value, unit, doc)                            \
  if (std::string(#name) != "u" && std::string(#name) != "w") /* below */ \
    CHECK_MESSAGE(st.name == (value), #name);                             \
  ++checked;
  SAFETRACK_STEP_COLUMNS(ST_CHECK_COLUMN_)
#undef ST_CHECK_COLUMN_
  (void)truth;
  CHECK(checked == static_cast<int>(std::size(safetrack::kStepColumns)));
  CHECK(st.t == r.core.time());  // the bridge's controller time, also d.t
  CHECK(st.u == c.u);  // the command after the wheel saturation (d.u, d.w scaled)
  CHECK(st.w == c.w);
  CHECK(st.u * d.w == doctest::Approx(st.w * d.u));
  CHECK(st.e1 != 0.0);
  CHECK(st.eta_1r >= 0.0);
  REQUIRE(st.nobstacles == 1);
  const std::size_t k = 0;
#define ST_CHECK_OBSTACLE_COLUMN_(name, value, unit, doc) CHECK_MESSAGE(st.name[k] == (value), #name);
  SAFETRACK_OBSTACLE_COLUMNS(ST_CHECK_OBSTACLE_COLUMN_)
#undef ST_CHECK_OBSTACLE_COLUMN_
}

TEST_CASE("core: restart = reset restarts the funnels at the first pose back") {
  Rig r("restart = \"reset\"\ntime_window = 60");  // mocap time jumps ahead of the fake clock
  for (int k = 0; k < 300; ++k) r.tick_pose(k, 0.0, -0.5 + 0.002 * k);
  const double upper_before = r.tr.status().e1_upper_inflexible;
  r.advance(milliseconds(200));
  CHECK(r.core.tripped());
  // The start geometry again, relative to the reference at t = 4 s: e1 = 0.5 m, e2 = -0.93 rad.
  r.send_pose(400, 0.0, -0.2 + 0.08 * 4.0 - 0.3);
  CHECK(r.tr.logged("controller reset at t = 4.000 s"));
  const auto st = r.tr.status();
  CHECK(st.t == doctest::Approx(4.0));  // t keeps running (the reference did)
  // The funnel restarted from rho_0: e_1r = delta_r rho_10 (at the new t0) > before.
  CHECK(st.e1_upper_inflexible > upper_before);
  CHECK(st.eta_1r == 0.0);
}

TEST_CASE("core: a failed reset publishes zero and retries at the next pose") {
  Rig r("max_speed = 1000\njump_tolerance = 10");  // the robot is "carried" 10 m in 10 ms
  // Far from the reference: e1(t0) = 10 m is outside the funnel (rho_10 = 0.5 m).
  r.send_pose(0, 0.4, 9.8);
  CHECK_FALSE(r.core.started());
  CHECK(bridge_bits(r.tr.command().status) == bs::reset_failed);
  CHECK(r.tr.command().u == 0.0);
  CHECK(r.tr.status().reset_failures == 1);
  CHECK(r.tr.status().latency_us >= 0);
  CHECK(r.tr.logged("controller.reset failed"));
  CHECK(r.tr.logged("outside its funnel"));
  r.tick_pose(1, 0.4, 9.8);
  CHECK(r.core.counters().reset_failures == 2);
  // Placed correctly: starts; t0 is this pose.
  r.tick_pose(2, 0.0, -0.5);
  CHECK(r.core.started());
  CHECK(r.tr.status().t == 0.0);
  r.tick_pose(3, 0.0, -0.5);
  CHECK(r.tr.status().t == doctest::Approx(0.01));
}

TEST_CASE("core: tracked obstacle velocity, waiting for it, stale") {
  Rig r("tracked_obstacles = [\"mover\"]\nvelocity_time_constant = 0.05\nobstacle_timeout = 0.2",
        "[[obstacles]]\nname = \"mover\"\nposition = [50.0, 50.0]\nradius = 0.1\nmargin = 0.1\nbeta = 0.001\n");
  r.send_pose(0);
  CHECK(bridge_bits(r.tr.command().status) == bs::waiting);  // mover never seen
  CHECK_FALSE(r.core.started());
  const safetrack::Vec2 v(-0.1, 0.05), p0(1.0, 0.5);
  for (int k = 1; k <= 50; ++k) {
    r.advance(milliseconds(10));
    const auto p = p0 + v * (0.01 * k);
    r.send_frame(bt::frame(utime_at(k), {bt::body("robot", utime_at(k), 0.0, -0.5, kHalfPi),
                                         bt::body("mover", utime_at(k), p.x(), p.y(), 0.3)}));
  }
  CHECK(r.core.started());
  const auto st = r.tr.status();
  REQUIRE(st.nobstacles == 2);
  const auto p50 = p0 + v * 0.5;
  // Distance to the tracked mover at the frame's own position (the file's [50, 50] is unused).
  CHECK(st.distance[1] == doctest::Approx(std::hypot(p50.x() - 0.0, p50.y() + 0.5)).epsilon(1e-9));
  CHECK(bridge_bits(r.tr.command().status) == 0);
  // The mover disappears: after obstacle_timeout (mocap clock) the stale bit, extrapolated.
  for (int k = 51; k <= 80; ++k) r.tick_pose(k);
  CHECK((bridge_bits(r.tr.command().status) & bs::obstacle_stale) != 0);
  const auto p80 = p50 + v * 0.3;  // constant-velocity extrapolation from the estimate
  CHECK(r.tr.status().distance[1] == doctest::Approx(std::hypot(p80.x(), p80.y() + 0.5)).epsilon(1e-6));
  // A bad mover sample is counted in inputs_rejected.
  auto bad = bt::body("mover", utime_at(81), std::nan(""), 0, 0);
  r.send_frame(bt::frame(utime_at(81), {bad, bt::body("robot", utime_at(81), 0.0, -0.5, kHalfPi)}));
  CHECK(r.tr.status().inputs_rejected == 1);
}

TEST_CASE("core: streamed obstacle set adds obstacles; too many gives zero") {
  Rig r("time_window = 60", "");  // mocap time jumps ahead of the fake clock
  safetrack_msgs::obstacle_set_t set;
  set.utime = utime_at(0);
  set.nobstacles = 1;
  set.obstacles.resize(1);
  set.obstacles[0].name = "box";
  set.obstacles[0].position[0] = 2.0;
  set.obstacles[0].position[1] = 0.0;
  set.obstacles[0].velocity[0] = -1.0;
  set.obstacles[0].radius = 0.2;
  set.obstacles[0].margin = 0.1;
  set.obstacles[0].beta = 0.01;
  auto b = encode(set);
  r.core.on_obstacle_set(b.data(), b.size(), r.tr.clock);
  r.send_pose(100);  // 1 s after the set: the box moved to x = 1
  REQUIRE(r.tr.status().nobstacles == 2);
  CHECK(r.tr.status().distance[1] == doctest::Approx(std::hypot(1.0, 0.5)));
  // An invalid set (negative radius) is rejected and the previous one kept.
  set.utime = utime_at(101);
  set.obstacles[0].radius = -1.0;
  b = encode(set);
  r.core.on_obstacle_set(b.data(), b.size(), r.tr.clock);
  CHECK(r.core.counters().inputs_rejected == 1);
  r.send_pose(101);
  CHECK(r.tr.status().nobstacles == 2);
  // More than max_obstacles - 1 (the config obstacle): zero commands, too_many_obstacles.
  set.utime = utime_at(102);
  set.obstacles[0].radius = 0.2;
  set.nobstacles = 128;
  set.obstacles.assign(128, set.obstacles[0]);
  b = encode(set);
  r.core.on_obstacle_set(b.data(), b.size(), r.tr.clock);
  r.send_pose(102);
  CHECK((controller_bits(r.tr.command().status) & safetrack::status::too_many_obstacles) != 0);
  CHECK(r.tr.command().u == 0.0);
  // An empty set clears the streamed obstacles.
  set.utime = utime_at(103);
  set.nobstacles = 0;
  set.obstacles.clear();
  b = encode(set);
  r.core.on_obstacle_set(b.data(), b.size(), r.tr.clock);
  r.send_pose(103);
  CHECK(r.tr.status().nobstacles == 1);
  CHECK(r.tr.command().u != 0.0);
}

TEST_CASE("core: streamed reference: waiting, extrapolated, stale") {
  Rig r("reference_source = \"stream\"\nreference_timeout = 0.1");
  r.send_pose(0);
  CHECK(bridge_bits(r.tr.command().status) == bs::waiting);
  safetrack_msgs::reference_t ref;
  ref.utime = utime_at(0);
  ref.position[0] = 0.4;
  ref.position[1] = -0.2;
  ref.velocity[1] = 0.08;
  auto b = encode(ref);
  r.core.on_reference(b.data(), b.size(), r.tr.clock);
  r.tick_pose(5);
  CHECK(r.core.started());
  CHECK(r.tr.status().p_d[1] == doctest::Approx(-0.2 + 0.08 * 0.05));
  for (int k = 6; k <= 16; ++k) r.tick_pose(k);  // 0.16 s after the sample > timeout
  CHECK(bridge_bits(r.tr.command().status) == bs::reference_stale);
  CHECK(r.tr.command().u == 0.0);
  // Out-of-order sample: rejected.
  b = encode(ref);
  r.core.on_reference(b.data(), b.size(), r.tr.clock);
  CHECK(r.core.counters().inputs_rejected == 1);
  ref.utime = utime_at(16);
  b = encode(ref);
  r.core.on_reference(b.data(), b.size(), r.tr.clock);
  r.tick_pose(17);
  CHECK(bridge_bits(r.tr.command().status) == 0);
}

TEST_CASE("core: after t_final: stop or continue") {
  {
    Rig r;
    r.cfg.t_final = 0.05;  // (the core keeps a reference to cfg)
    for (int k = 0; k <= 5; ++k) r.tick_pose(k);
    CHECK(bridge_bits(r.tr.command().status) == 0);
    r.tick_pose(6);
    CHECK(bridge_bits(r.tr.command().status) == bs::finished);
    CHECK(r.tr.command().u == 0.0);
  }
  {
    Rig r("after_t_final = \"continue\"");
    r.cfg.t_final = 0.05;
    for (int k = 0; k <= 6; ++k) r.tick_pose(k);
    CHECK(bridge_bits(r.tr.command().status) == 0);
  }
}

TEST_CASE("core: fixed rate steps on the latest pose") {
  Rig r("mode = \"fixed_rate\"\nrate_hz = 50");
  r.core.on_timer(r.tr.clock);
  CHECK(bridge_bits(r.tr.command().status) == bs::waiting);
  r.send_pose(0);
  CHECK(r.tr.commands == 1);  // no step on receipt in fixed-rate mode
  r.advance(milliseconds(5));
  r.send_pose(1);
  r.advance(milliseconds(15));  // tick at 20 ms
  CHECK(r.tr.commands == 2);
  CHECK(r.tr.command().utime == utime_at(1));
  CHECK(r.tr.status().latency_us == 15000);  // pose receipt -> tick
  CHECK(r.core.started());
  r.advance(milliseconds(20));  // same pose again (before the watchdog)
  CHECK(r.tr.commands == 3);
  CHECK(r.tr.command().utime == utime_at(1));
  r.advance(milliseconds(40));
  CHECK(r.core.tripped());
}

TEST_CASE("core: shutdown publishes a zero command") {
  Rig r;
  r.send_pose(0);
  r.core.shutdown();
  CHECK(bridge_bits(r.tr.command().status) == bs::shutdown);
  CHECK(r.tr.command().u == 0.0);
  CHECK(r.tr.command().w == 0.0);
  for (double s : r.tr.command().wheel_speed) CHECK(s == 0.0);
  CHECK(r.tr.status().latency_us == -1);
}

TEST_CASE("core: differential wheels and no wheel model") {
  const std::string base = bt::scenario_toml();
  std::string diff = base;
  diff.replace(diff.find("type = \"mecanum\""), std::string("type = \"mecanum\"\nlx = 0.1\nly = 0.1").size(),
               "type = \"differential\"\ntrack_width = 0.3");
  {
    const sb::BridgeConfig cfg = sb::parse_config(diff, "d.toml");
    bt::FakeTransport tr;
    sb::BridgeCore core(cfg, tr);
    core.start(tr.clock);
    const auto b = encode(bt::frame(utime_at(0), {bt::body("robot", utime_at(0), 0.0, -0.5, kHalfPi)}));
    core.on_mocap_frame(b.data(), b.size(), tr.clock);
    const auto c = tr.command();
    REQUIRE(c.nwheels == 2);
    const safetrack::DifferentialWheels dw = cfg.differential;
    CHECK(c.wheel_speed[0] == doctest::Approx((c.u - 0.5 * dw.track_width * c.w) / dw.radius));
  }
  std::string none = base;
  const auto at = none.find("[robot.wheels]");
  none.erase(at, none.find("[[obstacles]]") - at);
  {
    const sb::BridgeConfig cfg = sb::parse_config(none, "n.toml");
    bt::FakeTransport tr;
    sb::BridgeCore core(cfg, tr);
    core.start(tr.clock);
    const auto b = encode(bt::frame(utime_at(0), {bt::body("robot", utime_at(0), 0.0, -0.5, kHalfPi)}));
    core.on_mocap_frame(b.data(), b.size(), tr.clock);
    CHECK(tr.command().nwheels == 0);
    CHECK(tr.command().u == doctest::Approx(tr.status().u));
    CHECK(tr.command().u != 0.0);
  }
}

TEST_CASE("core: commands equal an in-process Controller loop on the same poses") {
  // The closed loop: unicycle integrated from the bridge's commands; the reference loop steps a
  // Controller directly (step = evaluate + advance(dt)) on the same poses.
  Rig r;
  safetrack::Controller ref_ctl(r.cfg.params);
  safetrack::Pose pose{0.0, -0.5, kHalfPi};
  std::vector<safetrack::Obstacle> obstacles = {r.cfg.obstacles[0].obstacle};
  const double dt = 0.01;
  double max_du = 0.0, max_dw = 0.0, min_h = 1e9;
  for (int k = 0; k < 3000; ++k) {  // 30 s: approach, avoidance, recovery
    const double t = k * dt;
    if (k == 0) ref_ctl.reset(t, pose, r.cfg.reference.sample(t), obstacles);
    const safetrack::Command c = ref_ctl.step(t, pose, r.cfg.reference.sample(t), obstacles, dt);
    r.tick_pose(k, pose.x, pose.y, pose.phi);
    const auto cmd = r.tr.command();
    REQUIRE(cmd.utime == utime_at(k));
    max_du = std::max(max_du, std::abs(cmd.u - c.u));
    max_dw = std::max(max_dw, std::abs(cmd.w - c.w));
    min_h = std::min(min_h, r.tr.status().h[0]);
    REQUIRE(bridge_bits(cmd.status) == 0);
    pose = safetrack::integrate_rk4(pose, cmd.u, cmd.w, dt);
  }
  CHECK(max_du < 1e-9);
  CHECK(max_dw < 1e-9);
  CHECK(min_h > 0.0);  // safe all along
}

#if !defined(SAFETRACK_BRIDGE_NO_ALLOC_COUNTER) && defined(__GLIBC__)
TEST_CASE("core: the loop allocates nothing after start-up") {
  Rig r("tracked_obstacles = [\"mover\"]",
        "[[obstacles]]\nname = \"mover\"\nposition = [5.0, 5.0]\nradius = 0.1\nmargin = 0.1\nbeta = 0.001\n");
  r.tr.keep_logs = false;
  REQUIRE(sb::alloc::available());
  // Pre-encode every packet (encoding allocates; the bridge receives bytes).
  std::vector<std::vector<std::uint8_t>> frames, singles, bad;
  for (int k = 0; k < 600; ++k) {
    frames.push_back(encode(bt::frame(utime_at(k), {bt::body("robot", utime_at(k), 0.0, -0.5 + 0.001 * k, kHalfPi),
                                                    bt::body("mover", utime_at(k), 5.0, 5.0 - 0.001 * k, 0.0),
                                                    bt::body("a rigid body with a long name", utime_at(k), 1, 1, 0)})));
  }
  auto nanpose = bt::body("robot", utime_at(700), std::nan(""), 0, 0);
  bad.push_back(encode(bt::frame(utime_at(700), {nanpose})));
  bad.push_back(std::vector<std::uint8_t>(37, 0xab));
  safetrack_msgs::obstacle_set_t set;
  set.utime = utime_at(1);
  set.nobstacles = 2;
  set.obstacles.resize(2);
  for (auto& o : set.obstacles) {
    o.name = "streamed obstacle with a long name";
    o.position[0] = 3.0;
    o.radius = 0.1;
    o.margin = 0.1;
  }
  const auto set_bytes = encode(set);
  // Warm-up: start, a few steps (first use of every path).
  r.send_frame(bt::frame(utime_at(-2), {bt::body("mover", utime_at(-2), 5, 5, 0)}));
  for (int k = 0; k < 5; ++k) {
    r.advance(milliseconds(10));
    r.core.on_mocap_frame(frames[k].data(), frames[k].size(), r.tr.clock);
  }
  std::int64_t allocations = 0;
  {
    sb::alloc::Scope scope;
    r.core.reset_allocation_baseline();
    r.core.on_obstacle_set(set_bytes.data(), set_bytes.size(), r.tr.clock);
    for (int k = 5; k < 600; ++k) {
      r.advance(milliseconds(10));
      r.core.on_mocap_frame(frames[k].data(), frames[k].size(), r.tr.clock);
      if (k % 50 == 0)
        for (const auto& b : bad) r.core.on_mocap_frame(b.data(), b.size(), r.tr.clock);
      if (k == 300) r.advance(milliseconds(200));  // a watchdog trip and zero ticks
    }
    r.core.shutdown();
    allocations = scope.allocations();
    CHECK(r.core.allocations() == allocations);
  }
  CHECK(r.core.counters().watchdog_trips == 1);
  CHECK(r.core.counters().poses_rejected > 0);
  CHECK(r.core.counters().decode_errors > 0);
  CHECK(allocations == 0);
  // The counter itself works.
  {
    sb::alloc::Scope scope;
    std::vector<int>* v = new std::vector<int>(100);
    delete v;
    CHECK(scope.allocations() == 2);
  }
}
#endif

TEST_CASE("core: the next pose is due one arrival interval after the last accepted one") {
  Rig r;
  const auto none = sb::Clock::time_point::max();
  CHECK(r.core.next_pose_due() == none);  // no pose yet
  r.tick_pose(0);
  CHECK(r.core.next_pose_due() == none);  // one pose: no interval yet
  r.tick_pose(1);
  CHECK(r.core.next_pose_due() == r.tr.clock + milliseconds(10));
  CHECK(r.core.pose_interval() == milliseconds(10));
  r.advance(milliseconds(7));  // a shorter interval is the new prediction
  r.send_pose(2);
  CHECK(r.core.next_pose_due() == r.tr.clock + milliseconds(7));
  // A rejected pose changes nothing (a NaN position).
  const auto due = r.core.next_pose_due();
  r.advance(milliseconds(3));
  r.send_frame(bt::frame(utime_at(3), {bt::body("robot", utime_at(3), std::nan(""), 0.0, kHalfPi)}));
  CHECK(r.core.next_pose_due() == due);
  // A watchdog trip: unknown until two poses arrive again.
  r.advance(milliseconds(60));
  REQUIRE(r.core.tripped());
  CHECK(r.core.next_pose_due() == none);
  r.send_pose(20);
  CHECK(r.core.next_pose_due() == none);  // the gap (> watchdog) predicts nothing
  r.tick_pose(21);
  CHECK(r.core.next_pose_due() == r.tr.clock + milliseconds(10));
}
