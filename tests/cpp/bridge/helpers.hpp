#pragma once
// Shared helpers of safetrack_bridge_tests: encoders built on the lcm-gen'd types, a fake
// transport with a settable clock, and scenario TOML text.

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "../../common/experiment_scenario.hpp"
#include "bridge_config.hpp"
#include "bridge_core.hpp"
#include "safetrack_msgs/controller_status_t.hpp"
#include "safetrack_msgs/mocap_frame_t.hpp"
#include "safetrack_msgs/mocap_pose_t.hpp"
#include "safetrack_msgs/obstacle_set_t.hpp"
#include "safetrack_msgs/reference_t.hpp"
#include "safetrack_msgs/wheel_command_t.hpp"

namespace bt {

namespace sb = safetrack_bridge;

template <class T>
std::vector<std::uint8_t> encode(const T& m) {
  std::vector<std::uint8_t> b(static_cast<std::size_t>(m.getEncodedSize()));
  const int n = m.encode(b.data(), 0, static_cast<int>(b.size()));
  b.resize(static_cast<std::size_t>(n < 0 ? 0 : n));
  return b;
}

inline safetrack_msgs::mocap_pose_t body(const std::string& name, std::int64_t utime, double x, double y,
                                    double yaw, bool valid = true) {
  safetrack_msgs::mocap_pose_t p;
  p.utime = utime;
  p.seq = utime / 1000;
  p.body = name;
  p.position[0] = x;
  p.position[1] = y;
  p.position[2] = 0.05;
  p.orientation[0] = std::cos(0.5 * yaw);
  p.orientation[1] = 0.0;
  p.orientation[2] = 0.0;
  p.orientation[3] = std::sin(0.5 * yaw);
  p.valid = valid;
  return p;
}

inline safetrack_msgs::mocap_frame_t frame(std::int64_t utime, std::vector<safetrack_msgs::mocap_pose_t> bodies) {
  safetrack_msgs::mocap_frame_t f;
  f.utime = utime;
  f.seq = utime / 1000;
  f.nbodies = static_cast<std::int32_t>(bodies.size());
  f.bodies = std::move(bodies);
  return f;
}

//! Captures the last command and status (into fixed buffers: no allocation) and counts them.
class FakeTransport : public sb::Transport {
 public:
  sb::Clock::time_point clock{std::chrono::seconds(1000)};
  std::int64_t wall = 0;
  bool keep_logs = true;
  std::vector<std::string> logs;
  int commands = 0, statuses = 0;

  void publish(const std::string& channel, const std::uint8_t* data, std::size_t size) noexcept override {
    if (channel == "WHEEL_COMMAND") {
      std::memcpy(cmd_.data(), data, size);
      cmd_len_ = size;
      ++commands;
    } else if (channel == "CONTROLLER_STATUS") {
      std::memcpy(status_.data(), data, size);
      status_len_ = size;
      ++statuses;
    }
  }
  sb::Clock::time_point now() noexcept override { return clock; }
  std::int64_t wall_us() noexcept override { return wall; }
  void log(const char* line) noexcept override {
    if (keep_logs) logs.emplace_back(line);
  }

  safetrack_msgs::wheel_command_t command() const {
    safetrack_msgs::wheel_command_t m;
    REQUIRE(m.decode(cmd_.data(), 0, static_cast<int>(cmd_len_)) == static_cast<int>(cmd_len_));
    return m;
  }
  safetrack_msgs::controller_status_t status() const {
    safetrack_msgs::controller_status_t m;
    REQUIRE(m.decode(status_.data(), 0, static_cast<int>(status_len_)) == static_cast<int>(status_len_));
    return m;
  }
  bool logged(const std::string& needle) const {
    for (const auto& l : logs)
      if (l.find(needle) != std::string::npos) return true;
    return false;
  }

 private:
  std::array<std::uint8_t, 1 << 16> cmd_{}, status_{};
  std::size_t cmd_len_ = 0, status_len_ = 0;
};

//! The experiment scenario (line reference, one static obstacle, mecanum wheels) with `lcm`
//! appended to its [lcm] table and `extra` appended to the document.
inline std::string scenario_toml(const std::string& lcm = "", const std::string& extra = "") {
  return safetrack_test::experiment_scenario_toml("test") + R"(
[presets.slow]
perf_1 = { mu = 0.1 }
u_max = 0.2
)" + extra + "\n[lcm]\n" + lcm + "\n";
}

inline sb::BridgeConfig config(const std::string& lcm = "", const std::string& extra = "") {
  return sb::parse_config(scenario_toml(lcm, extra), "test.toml");
}

constexpr double kHalfPi = 1.5707963267948966;

//! The bridge bits (upper half) of a command's status word.
inline std::uint32_t bridge_bits(std::int32_t status) {
  return static_cast<std::uint32_t>(status) >> sb::kBridgeShift;
}

//! A BridgeCore on a FakeTransport whose clock the test drives; started at construction.
struct CoreRig {
  sb::BridgeConfig cfg;
  FakeTransport tr;
  sb::BridgeCore core;
  explicit CoreRig(const std::string& lcm = "", const std::string& extra = "")
      : cfg(config(lcm, extra)), core(cfg, tr) {
    core.start(tr.clock);
  }
  //! Runs the core's timers up to `d` from now.
  void advance(sb::Clock::duration d) {
    const auto end = tr.clock + d;
    while (core.next_deadline() <= end) {
      tr.clock = std::max(tr.clock, core.next_deadline());
      core.on_timer(tr.clock);
    }
    tr.clock = end;
  }
};

//! utime [us] of sample k at 100 Hz, from an arbitrary mocap epoch.
inline std::int64_t utime_at(int k) { return 1'700'000'000'000'000LL + 10'000LL * k; }

}  // namespace bt
