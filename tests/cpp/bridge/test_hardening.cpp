// The bridge's input defences (issue "Harden the bridge"): saturating time arithmetic, the
// time window with resynchronisation, plausibility bounds, second-publisher detection, the
// missed-frames counter, the command expiry fields and the bounds on the timing settings.
#include <doctest/doctest.h>

#include <array>
#include <limits>

#include "bridge_input.hpp"
#include "helpers.hpp"
#include "safetrack/status.hpp"

namespace sb = safetrack_bridge;
namespace bs = safetrack_bridge::bridge_status;
using bt::encode;
using bt::bridge_bits;
using bt::kHalfPi;
using std::chrono::milliseconds;

namespace {

constexpr std::int64_t kT0 = 1'700'000'000'000'000LL;  // mocap epoch [us]
constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
constexpr std::int64_t kMin = std::numeric_limits<std::int64_t>::min();


//! A core fed with 100 Hz frames whose seq is +1 per frame and whose clock we control.
struct Rig : bt::CoreRig {
  std::int64_t seq = 0;
  using CoreRig::CoreRig;
  //! One robot frame with utime `utime` and seq `s` (default: the next seq).
  void frame(std::int64_t utime, double x = 0.0, double y = -0.5, std::int64_t s = -1) {
    seq = s >= 0 ? s : seq + 1;
    auto b = bt::body("robot", utime, x, y, kHalfPi);
    b.seq = seq;
    auto f = bt::frame(utime, {b});
    f.seq = seq;
    const auto data = encode(f);
    core.on_mocap_frame(data.data(), data.size(), tr.clock);
  }
  //! 10 ms of clock, then a genuine frame at mocap time kT0 + 10 ms k + offset.
  void genuine(int k, std::int64_t offset = 0) {
    advance(milliseconds(10));
    frame(kT0 + 10'000LL * k + offset);
  }
  bool controlled() const {
    const auto c = tr.command();
    return (bridge_bits(c.status) & bs::zero_command) == 0;
  }
  std::int64_t last_utime() const { return tr.command().utime; }
};

}  // namespace

TEST_CASE("saturating utime arithmetic") {
  CHECK(sb::sat_sub(kMax, -1) == kMax);
  CHECK(sb::sat_sub(kMin, 1) == kMin);
  CHECK(sb::sat_sub(kMax, kMin) == kMax);
  CHECK(sb::sat_sub(kMin, kMax) == kMin);
  CHECK(sb::sat_sub(5, 7) == -2);
  CHECK(sb::sat_add(kMax, 1) == kMax);
  CHECK(sb::sat_add(kMin, -1) == kMin);
  CHECK(sb::sat_add(3, 4) == 7);
  CHECK(sb::sat_abs(kMin) == kMax);
  CHECK(sb::sat_abs(-3) == 3);
  CHECK(sb::clamped_age_s(kMax, kMin, 0.5) == 0.5);
  CHECK(sb::clamped_age_s(kMin, kMax, 0.5) == -0.5);
  CHECK(sb::clamped_age_s(1'100'000, 1'000'000, 0.5) == doctest::Approx(0.1));
}

TEST_CASE("InputGate: a single bad sample costs nothing, a clock step is adopted") {
  sb::GateSettings s;
  s.window_us = 200'000;
  s.resync_after = 4;
  s.max_speed = 1.0;
  s.jump_tolerance = 0.05;
  using V = sb::InputGate::Verdict;
  sb::InputGate g;
  sb::Clock::time_point now{std::chrono::seconds(10)};
  double p[2] = {0.0, 0.0};
  std::int64_t u = kT0;
  CHECK(g.offer(u, now, p, s) == V::accept);
  for (int k = 0; k < 10; ++k) {
    now += milliseconds(10);
    u += 10'000;
    CHECK(g.offer(u, now, p, s) == V::accept);
  }
  // A bit flip into the future (and the extremes): rejected, the next genuine one accepted.
  for (const std::int64_t bad : std::array<std::int64_t, 4>{u + 3'600'000'000LL, kMax, kMin, 0}) {
    now += milliseconds(10);
    u += 10'000;
    CHECK(g.offer(bad, now, p, s) != V::accept);
    CHECK(g.offer(u, now, p, s) == V::accept);
  }
  // The clock steps back 2 s: 3 rejections (old), the 4th consistent one is adopted.
  u -= 2'000'000;
  for (int k = 0; k < 3; ++k) {
    now += milliseconds(10);
    u += 10'000;
    CHECK(g.offer(u, now, p, s) == V::old);
  }
  now += milliseconds(10);
  u += 10'000;
  CHECK(g.offer(u, now, p, s) == V::resync);
  CHECK(g.shift() == doctest::Approx(-2'000'000).epsilon(0.01));
  CHECK_FALSE(g.moved());
  now += milliseconds(10);
  u += 10'000;
  CHECK(g.offer(u, now, p, s) == V::accept);
  // Forward 5 s: window rejections, then adopted.
  u += 5'000'000;
  int rejected = 0;
  for (;;) {
    now += milliseconds(10);
    u += 10'000;
    const V v = g.offer(u, now, p, s);
    if (v == V::resync) break;
    CHECK(v == V::window);
    ++rejected;
    REQUIRE(rejected < 10);
  }
  CHECK(rejected == 3);
  // A 10 m teleport: rejected as a jump; back at the old place: accepted.
  double far[2] = {10.0, 0.0};
  now += milliseconds(10);
  u += 10'000;
  CHECK(g.offer(u, now, far, s) == V::jump);
  now += milliseconds(10);
  u += 10'000;
  CHECK(g.offer(u, now, p, s) == V::accept);
  // Carried there for real: adopted after 4 consistent samples, flagged as moved.
  V v = V::accept;
  for (int k = 0; k < 4; ++k) {
    now += milliseconds(10);
    u += 10'000;
    v = g.offer(u, now, far, s);
  }
  CHECK(v == V::resync);
  CHECK(g.moved());
  // Interleaved bad samples never complete a chain: the genuine ones reset it.
  for (int k = 0; k < 50; ++k) {
    now += milliseconds(10);
    u += 10'000;
    CHECK(g.offer(u + 1'000'000'000LL, now, far, s) == V::window);
    CHECK(g.offer(u, now, far, s) == V::accept);
  }
}

TEST_CASE("SourceMonitor: one stream, a glitch, two interleaved streams") {
  sb::SourceMonitor m;
  std::int64_t u = kT0, q = 100;
  for (int k = 0; k < 100; ++k) CHECK_FALSE(m.observe(u += 8333, ++q));
  CHECK_FALSE(m.flagged());
  // One reordered pair and a seq reset (a mocap restart): not a second source.
  CHECK_FALSE(m.observe(u - 20000, q - 3));
  CHECK_FALSE(m.observe(u += 8333, ++q));
  CHECK_FALSE(m.observe(u += 8333, 1));
  q = 1;
  for (int k = 0; k < 40; ++k) CHECK_FALSE(m.observe(u += 8333, ++q));
  CHECK_FALSE(m.flagged());
  // A second publisher 20 ms ahead with its own seq: flagged within 8 samples.
  int rose_at = -1;
  for (int k = 0; k < 16; ++k) {
    u += 8333;
    ++q;
    const bool a = m.observe(u + 20000, q + 5000);
    const bool b = m.observe(u, q);
    if ((a || b) && rose_at < 0) rose_at = k;
  }
  CHECK(m.flagged());
  CHECK(rose_at >= 0);
  CHECK(rose_at <= 4);
  // It stops: cleared after 32 clean transitions.
  int cleared_after = 0;
  while (m.flagged()) {
    m.observe(u += 8333, ++q);
    ++cleared_after;
    REQUIRE(cleared_after < 100);
  }
  CHECK(cleared_after == 32);
  // Seq-less streams (obstacle sets, references): utime alone.
  sb::SourceMonitor r;
  for (int k = 0; k < 20; ++k) {
    u += 10000;
    r.observe(u + 20000, 0);
    r.observe(u, 0);
  }
  CHECK(r.flagged());
}

TEST_CASE("core: a future-stamped pose is not a lockout") {
  Rig r;
  for (int k = 0; k < 20; ++k) r.genuine(k);
  REQUIRE(r.controlled());
  const int before = r.tr.commands;
  r.advance(milliseconds(5));
  r.frame(kT0 + 3'600'000'000LL);  // one hour ahead
  CHECK(r.tr.commands == before);  // no command from it
  CHECK(r.core.counters().time_rejected == 1);
  for (int k = 20; k < 40; ++k) {
    r.genuine(k);
    CHECK(r.controlled());
    CHECK(r.last_utime() == kT0 + 10'000LL * k);
  }
  CHECK(r.core.counters().resyncs == 0);
}

TEST_CASE("core: mocap clock steps back / forward are recovered within resync_after poses") {
  for (const std::int64_t step : std::array<std::int64_t, 4>{-2'000'000, -5'000'000, 5'000'000, -kT0}) {
    CAPTURE(step);
    Rig r;
    for (int k = 0; k < 20; ++k) r.genuine(k);
    const double t_before = r.core.time();
    int zero = 0, k = 20;
    for (; k < 60; ++k) {
      r.genuine(k, step);
      if (!r.controlled() || r.last_utime() != kT0 + 10'000LL * k + step) ++zero;
    }
    CHECK(zero == 3);  // resync_after - 1 poses without control: 30 ms at 100 Hz
    CHECK(r.core.counters().resyncs == 1);
    CHECK(r.core.counters().watchdog_trips == 0);
    // The controller clock ran on with the bridge's clock: 40 poses x 10 ms.
    CHECK(r.core.time() - t_before == doctest::Approx(0.40).epsilon(1e-6));
    CHECK(r.tr.logged("adopted"));
  }
}

TEST_CASE("core: implausible robot poses never move the robot") {
  Rig r;
  for (int k = 0; k < 20; ++k) r.genuine(k);
  const auto ref = r.tr.command();
  const int before = r.tr.commands;
  struct Bad { double x, y; };
  int k = 20;
  for (const Bad b : {Bad{10.0, -0.5}, Bad{1e300, -0.5}, Bad{0.0, -1e300}, Bad{-150.0, 0.0}}) {
    r.advance(milliseconds(10));
    r.frame(kT0 + 10'000LL * k++, b.x, b.y);
    CHECK(r.tr.commands == before);
  }
  CHECK(r.core.counters().implausible == 4);
  r.genuine(k++);
  CHECK(r.controlled());
  CHECK(std::abs(r.tr.command().u - ref.u) < 0.05);
}

TEST_CASE("core: a robot really carried elsewhere is adopted with a controller reset") {
  Rig r;
  for (int k = 0; k < 20; ++k) r.genuine(k);
  int k = 20;
  for (int i = 0; i < 4; ++i) {
    r.advance(milliseconds(10));
    r.frame(kT0 + 10'000LL * k++, 3.0, 3.0);
  }
  CHECK(r.core.counters().resyncs == 1);
  // Reset at a pose far outside the funnel fails: zero commands, never a full-speed one.
  const auto c = r.tr.command();
  CHECK((bridge_bits(c.status) & bs::reset_failed) != 0);
  CHECK(c.u == 0.0);
  CHECK(c.w == 0.0);
}

TEST_CASE("core: absurd obstacles and references are rejected, the command unchanged") {
  Rig r;
  for (int k = 0; k < 10; ++k) r.genuine(k);
  const std::int64_t implausible0 = r.core.counters().implausible;
  for (double radius : {1e300, 50.0}) {
    safetrack_msgs::obstacle_set_t set;
    set.utime = kT0 + 100'000;
    safetrack_msgs::obstacle_t o;
    o.name = "box";
    o.position[0] = 0.0;
    o.position[1] = -0.3;
    o.velocity[0] = o.velocity[1] = 0.0;
    o.radius = radius;
    o.margin = 0.1;
    o.beta = 0.01;
    set.obstacles = {o};
    set.nobstacles = 1;
    const auto b = encode(set);
    r.core.on_obstacle_set(b.data(), b.size(), r.tr.clock);
  }
  CHECK(r.core.counters().implausible - implausible0 == 2);
  r.genuine(10);
  CHECK(r.controlled());
  CHECK(r.tr.status().nobstacles == 1);  // the configured post only

  Rig s("reference_source = \"stream\"");
  auto ref = [&](std::int64_t utime, double x, double vx) {
    safetrack_msgs::reference_t m;
    m.utime = utime;
    m.position[0] = x;
    m.position[1] = -0.2;
    m.velocity[0] = vx;
    m.velocity[1] = 0.08;
    const auto b = encode(m);
    s.core.on_reference(b.data(), b.size(), s.tr.clock);
  };
  for (int k = 0; k < 10; ++k) {
    ref(kT0 + 10'000LL * (k + 1), 0.4, 0.0);
    s.genuine(k + 1);
  }
  REQUIRE(s.controlled());
  const double u_ok = s.tr.command().u;
  ref(kT0 + 115'000, 1e300, 0.0);
  ref(kT0 + 116'000, 0.4, 1e300);
  ref(kT0 + 117'000, 20.0, 0.0);  // inside the arena, but a 20 m jump in 2 ms
  CHECK(s.core.counters().implausible == 3);
  s.genuine(11);
  CHECK(s.controlled());
  CHECK(std::abs(s.tr.command().u - u_ok) < 0.05);
}

TEST_CASE("core: a second publisher on the pose channel stops the robot until it is gone") {
  Rig r;
  for (int k = 0; k < 20; ++k) r.genuine(k);
  REQUIRE(r.controlled());
  // The case: a second publisher 20 ms ahead of the mocap, at a plausible position
  // (today it would get every command: the genuine poses are all "out of order").
  int spoof_commands = 0;
  std::int64_t spoof_seq = 90000;
  for (int k = 20; k < 60; ++k) {
    r.genuine(k);
    const std::int64_t genuine_seq = r.seq;
    const int before = r.tr.commands;
    r.frame(kT0 + 10'000LL * k + 20'000, 0.01, -0.5, ++spoof_seq);
    if (r.tr.commands > before && r.controlled()) ++spoof_commands;
    r.seq = genuine_seq;
  }
  CHECK(r.core.counters().source_conflicts == 1);
  CHECK(r.tr.status().pose_publishers == 2);
  CHECK((bridge_bits(r.tr.command().status) & bs::multiple_sources) != 0);
  CHECK(spoof_commands <= 4);  // only until the detection (4 steps back in 16)
  // The spoofer stops: control again after 32 clean frames.
  int k = 60;
  while (!r.controlled()) {
    r.genuine(k++);
    REQUIRE(k < 120);
  }
  CHECK(k - 60 <= 36);
  CHECK(r.tr.status().pose_publishers == 1);
  CHECK(r.tr.command().utime == kT0 + 10'000LL * (k - 1));
}

TEST_CASE("core: missed frames from seq, pose source, command expiry fields") {
  Rig r;
  r.tr.wall = kT0 + 1000;
  for (int k = 0; k < 10; ++k) r.genuine(k);
  r.seq += 7;  // 7 frames lost in transit
  r.genuine(10);
  const auto st = r.tr.status();
  CHECK(st.missed_frames == 7);
  CHECK(st.pose_source == 1);
  CHECK(st.pose_publishers == 1);
  const auto c = r.tr.command();
  CHECK(c.publish_utime == kT0 + 1000);
  CHECK(c.valid_for_us == 30000);  // 3 / rate_hz = 3 / 100 Hz
  Rig e("command_expiry = 0.02");
  e.genuine(0);
  CHECK(e.tr.command().valid_for_us == 20000);
}

TEST_CASE("core: utimes at the int64 extremes do not overflow") {
  // Run under UBSan (bash .ci/dev.sh sanitize): any signed overflow is reported there.
  Rig r("reference_source = \"stream\"", "");
  const std::int64_t extremes[] = {kMin, kMin + 1, -1, 0, 1, kMax - 1, kMax};
  for (std::int64_t a : extremes) {
    safetrack_msgs::reference_t m;
    m.utime = a;
    m.position[0] = 0.4;
    m.position[1] = -0.2;
    m.velocity[0] = m.velocity[1] = 0.0;
    const auto b = encode(m);
    r.core.on_reference(b.data(), b.size(), r.tr.clock);
    for (std::int64_t u : extremes) {
      r.advance(milliseconds(10));
      r.frame(u);
      const auto c = r.tr.command();
      CHECK(std::isfinite(c.u));
      CHECK(std::isfinite(c.w));
      CHECK(std::abs(c.u) <= 0.4 + 1e-12);
    }
  }
  r.core.shutdown();
  CHECK((bridge_bits(r.tr.command().status) & bs::shutdown) != 0);
}

TEST_CASE("config: every timing setting is bounded, with the named error") {
  struct Case { const char* lcm; const char* key; const char* range; };
  const Case cases[] = {
      {"rate_hz = 1e-12", "lcm.rate_hz", "[1, 10000]"},
      {"rate_hz = 1e6", "lcm.rate_hz", "[1, 10000]"},
      {"watchdog_timeout = 1e9", "lcm.watchdog_timeout", "[0.001, 10]"},
      {"watchdog_timeout = 1e12", "lcm.watchdog_timeout", "[0.001, 10]"},
      {"watchdog_timeout = 1e-9", "lcm.watchdog_timeout", "[0.001, 10]"},
      {"command_expiry = 100.0", "lcm.command_expiry", "[0.001, 10]"},
      {"command_expiry = -1.0", "lcm.command_expiry", "[0.001, 10]"},
      {"reference_timeout = 1e300", "lcm.reference_timeout", "[0.001, 60]"},
      {"obstacle_timeout = 0.0", "lcm.obstacle_timeout", "[0.001, 60]"},
      {"time_window = 1e9", "lcm.time_window", "[0.001, 60]"},
      {"spin_window = 0.1", "lcm.spin_window", "[0, 0.05]"},
      {"spin_window = -1e-3", "lcm.spin_window", "[0, 0.05]"},
      {"resync_after = 1", "lcm.resync_after", "[2, 1000]"},
      {"max_speed = 1e9", "lcm.max_speed", "[0.001, 1000]"},
      {"max_input_speed = -1.0", "lcm.max_input_speed", "[0.001, 10000]"},
      {"arena = [1.0, 0.0, -1.0, 1.0]", "lcm.arena", "xmin"},
      {"arena = [-1e300, 0.0, -1.0, 1.0]", "lcm.arena[0]", "[-1e6, 1e6]"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.lcm);
    try {
      bt::config(c.lcm);
      FAIL("accepted");
    } catch (const sb::ConfigError& e) {
      const std::string what = e.what();
      CHECK(what.find(c.key) != std::string::npos);
      CHECK(what.find(c.range) != std::string::npos);
    }
  }
  sb::Overrides ov;
  ov.rate_hz = 1e-12;
  CHECK_THROWS_AS(sb::parse_config(bt::scenario_toml(), "t.toml", ov), sb::ConfigError);
  // Defaults: expiry 3 periods, max_speed 2 u_max, the prefix on every channel.
  const auto d = bt::config("channel_prefix = \"R1_\"");
  CHECK(d.command_expiry == doctest::Approx(0.03));
  CHECK(d.max_speed == doctest::Approx(0.8));
  CHECK(d.channels.mocap_frame == "R1_MOCAP");
  CHECK(d.channels.command == "R1_WHEEL_COMMAND");
  CHECK(d.channels.status == "R1_CONTROLLER_STATUS");
  CHECK(d.spin_window == 0.0005);
  CHECK(bt::config("spin_window = 0.0").spin_window == 0.0);
  sb::Overrides spin;
  spin.spin_window = 0.002;
  CHECK(sb::parse_config(bt::scenario_toml(), "t.toml", spin).spin_window == 0.002);
  // And the printed configuration loads again to the same values.
  const auto again = sb::parse_config(sb::to_toml(d), "again.toml");
  CHECK(again.channels.command == "R1_WHEEL_COMMAND");
  CHECK(again.command_expiry == d.command_expiry);
  CHECK(again.arena == d.arena);
  CHECK(again.spin_window == d.spin_window);
}

TEST_CASE("arrival_time: LCM's wall-clock receive stamp on the steady clock") {
  const auto now = sb::Clock::time_point(std::chrono::seconds(1000));
  CHECK(sb::arrival_time(kT0 - 300'000, kT0, now) == now - milliseconds(300));
  CHECK(sb::arrival_time(kT0 + 5, kT0, now) == now);         // a stamp after now: a wall step
  CHECK(sb::arrival_time(0, kT0, now) == now);               // no receive stamp
  CHECK(sb::arrival_time(kT0 - 20'000'000, kT0, now) == now);  // older than 10 s: not trusted
}

TEST_CASE("core: a backlog after a stall of the bridge is not a mocap clock step") {
  Rig r;
  for (int k = 0; k < 20; ++k) r.genuine(k);
  // The bridge stalls 300 ms; 30 genuine poses queue up and are handled at once.
  r.tr.clock += milliseconds(300);
  for (int k = 20; k < 50; ++k) r.frame(kT0 + 10'000LL * k);
  for (int k = 50; k < 70; ++k) r.genuine(k);
  // The controller clock is the mocap clock: never shifted by the stall.
  CHECK(r.core.time() == doctest::Approx(0.69).epsilon(1e-9));
  CHECK(r.controlled());
  CHECK(r.last_utime() == kT0 + 10'000LL * 69);
}

TEST_CASE("core: the same pose on MOCAP and MOCAP_POSE is a duplicate, not a second publisher") {
  Rig r;
  for (int k = 0; k < 60; ++k) {
    r.genuine(k);
    auto b = bt::body("robot", kT0 + 10'000LL * k, 0.0, -0.5, kHalfPi);
    b.seq = r.seq;
    const auto data = encode(b);
    r.core.on_mocap_pose(data.data(), data.size(), r.tr.clock);
  }
  CHECK(r.core.counters().source_conflicts == 0);
  CHECK((bridge_bits(r.tr.command().status) & bs::multiple_sources) == 0);
  CHECK(r.controlled());
  CHECK(r.core.counters().out_of_order == 60);  // counted and ignored
  CHECK(r.core.counters().missed_frames == 0);
}

TEST_CASE("core: missed frames are counted on accepted poses only, the full gap") {
  Rig r;
  for (int k = 0; k < 10; ++k) r.genuine(k);
  // A rejected pose (out of the time window) with a bit-flipped seq: no phantom frames.
  const std::int64_t s = r.seq;
  r.frame(kT0 + 10'000LL * 9 + 5'000'000, 0.0, -0.5, s + 1 + (1LL << 40));
  r.seq = s;
  r.genuine(10);
  CHECK(r.core.counters().missed_frames == 0);
  // A real gap of 5000 frames is counted in full.
  r.seq += 5000;
  r.genuine(11);
  CHECK(r.core.counters().missed_frames == 5000);
}
