// libFuzzer harness: BridgeCore (src/bridge_core.hpp) driven by a fuzzed sequence of events on
// a fake clock -- raw packets on the four input channels, well-formed robot frames, obstacle
// sets and reference samples with fuzzed utimes / seqs / values (to get past the decoders),
// and timer ticks. Properties after every event: no memory error or undefined behaviour
// (ASan + UBSan), every published command decodes, is finite and within the limits (|u| <=
// u_max, |w| <= w_max, |wheel speed| <= max_wheel_speed), and a command with a zero-command
// bridge bit is exactly zero.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "bridge_config.hpp"
#include "bridge_core.hpp"
#include "fuzz_common.hpp"
#include "safetrack_msgs/mocap_frame_t.hpp"
#include "safetrack_msgs/obstacle_set_t.hpp"
#include "safetrack_msgs/reference_t.hpp"
#include "safetrack_msgs/wheel_command_t.hpp"

namespace sb = safetrack_bridge;

namespace {

[[noreturn]] void fail(const char* what, double v) {
  std::fprintf(stderr, "fuzz_core: %s (%.17g)\n", what, v);
  std::abort();
}

class Transport final : public sb::Transport {
 public:
  sb::Clock::time_point clock{std::chrono::seconds(1000)};
  std::int64_t wall = 1'700'000'000'000'000LL;
  const sb::BridgeConfig* cfg = nullptr;
  void publish(const std::string& channel, const std::uint8_t* data, std::size_t size) noexcept override {
    if (channel != cfg->channels.command) return;
    safetrack_msgs::wheel_command_t c;
    if (c.decode(data, 0, static_cast<int>(size)) != static_cast<int>(size)) fail("command does not decode", 0);
    if (!std::isfinite(c.u) || !std::isfinite(c.w)) fail("non-finite command", c.u);
    if (std::abs(c.u) > cfg->params.u_max + 1e-9) fail("|u| above u_max", c.u);
    if (std::abs(c.w) > cfg->params.w_max + 1e-9) fail("|w| above w_max", c.w);
    for (double s : c.wheel_speed) {
      if (!std::isfinite(s)) fail("non-finite wheel speed", s);
      if (std::abs(s) > cfg->mecanum.max_wheel_speed + 1e-9) fail("wheel speed above its limit", s);
    }
    const std::uint32_t bits = static_cast<std::uint32_t>(c.status) >> sb::kBridgeShift;
    if ((bits & sb::bridge_status::zero_command) && (c.u != 0.0 || c.w != 0.0)) fail("non-zero command with a zero bit", c.u);
    if (c.valid_for_us <= 0) fail("command without expiry", static_cast<double>(c.valid_for_us));
  }
  sb::Clock::time_point now() noexcept override { return clock; }
  std::int64_t wall_us() noexcept override { return wall; }
  void log(const char*) noexcept override {}
};

const sb::BridgeConfig& config() {
  static const sb::BridgeConfig c = sb::parse_config(fuzz::scenario_toml(), "fuzz.toml");
  return c;
}

template <class T>
std::vector<std::uint8_t> encode(const T& m) {
  std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  m.encode(b.data(), 0, static_cast<int>(b.size()));
  return b;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 8192) return 0;
  const sb::BridgeConfig& cfg = config();
  Transport tr;
  tr.cfg = &cfg;
  sb::BridgeCore core(cfg, tr);
  core.start(tr.clock);
  fuzz::Bytes in(data, size);
  std::int64_t utime = 1'700'000'000'000'000LL, seq = 0;
  int events = 0;
  while (!in.empty() && events++ < 256) {
    const std::uint8_t op = in.u8();
    // Clock: 0 .. 65 ms per event (the steady clock only moves forward).
    tr.clock += std::chrono::microseconds(in.u8() * 256);
    tr.wall += 1000;
    switch (op % 8) {
      case 0: case 1: case 2: case 3: {  // raw packet on channel op % 4
        std::size_t got = 0;
        const std::uint8_t* p = in.take(in.u8() * 4u, got);
        if (op % 4 == 0) core.on_mocap_frame(p, got, tr.clock);
        else if (op % 4 == 1) core.on_mocap_pose(p, got, tr.clock);
        else if (op % 4 == 2) core.on_obstacle_set(p, got, tr.clock);
        else core.on_reference(p, got, tr.clock);
        break;
      }
      case 4: {  // a robot (+ walker) frame
        const std::uint8_t how = in.u8();
        utime = (how & 1) ? in.i64() : utime + 8333 + (how >> 4);
        seq = (how & 2) ? in.i64() : seq + 1;
        safetrack_msgs::mocap_frame_t f;
        f.utime = utime;
        f.seq = seq;
        for (const char* name : {"robot", "walker"}) {
          safetrack_msgs::mocap_pose_t b;
          b.utime = (how & 4) ? 0 : utime;
          b.seq = seq;
          b.body = name;
          b.position[0] = in.f64();
          b.position[1] = in.f64() - 0.5;
          b.position[2] = 0.0;
          const double yaw = in.f64() + 1.5707963267948966;
          b.orientation[0] = std::cos(0.5 * yaw);
          b.orientation[1] = (how & 8) ? in.f64() : 0.0;
          b.orientation[2] = 0.0;
          b.orientation[3] = std::sin(0.5 * yaw);
          b.valid = (how & 0x20) == 0;
          f.bodies.push_back(b);
        }
        f.nbodies = static_cast<std::int32_t>(f.bodies.size());
        const auto b = encode(f);
        core.on_mocap_frame(b.data(), b.size(), tr.clock);
        break;
      }
      case 5: {  // an obstacle set
        safetrack_msgs::obstacle_set_t s;
        s.utime = (in.u8() & 1) ? in.i64() : utime;
        const int n = in.u8() % 9;
        for (int i = 0; i < n; ++i) {
          safetrack_msgs::obstacle_t o;
          o.name = "o";
          o.position[0] = in.f64();
          o.position[1] = in.f64();
          o.velocity[0] = in.f64();
          o.velocity[1] = in.f64();
          o.radius = std::abs(in.f64());
          o.margin = std::abs(in.f64());
          o.beta = std::abs(in.f64());
          s.obstacles.push_back(o);
        }
        s.nobstacles = n;
        const auto b = encode(s);
        core.on_obstacle_set(b.data(), b.size(), tr.clock);
        break;
      }
      case 6: {  // a reference sample
        safetrack_msgs::reference_t r;
        r.utime = (in.u8() & 1) ? in.i64() : utime;
        r.position[0] = in.f64() + 0.4;
        r.position[1] = in.f64() - 0.2;
        r.velocity[0] = in.f64();
        r.velocity[1] = in.f64();
        const auto b = encode(r);
        core.on_reference(b.data(), b.size(), tr.clock);
        break;
      }
      default:  // timers up to the next deadline
        if (core.next_deadline() <= tr.clock) core.on_timer(tr.clock);
        break;
    }
  }
  core.shutdown();
  return 0;
}
