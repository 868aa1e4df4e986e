// libFuzzer harness: safetrack::Controller (include/safetrack/controller.hpp) on fuzzed poses,
// references, obstacles, times and hold intervals, with any double (NaN, inf, 1e300,
// denormals) in any field. Properties: reset either succeeds or throws std::invalid_argument;
// step / evaluate never throw, never read out of bounds, and every command is finite and
// within the limits (|u| <= u_max, |w| <= w_max); a zero_command status means a zero command.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <vector>

#include "bridge_config.hpp"
#include "fuzz_common.hpp"
#include "safetrack/controller.hpp"
#include "safetrack/status.hpp"

namespace sb = safetrack_bridge;

namespace {

[[noreturn]] void fail(const char* what, double v) {
  std::fprintf(stderr, "fuzz_controller: %s (%.17g)\n", what, v);
  std::abort();
}

const safetrack::ControllerParams& params() {
  static const safetrack::ControllerParams p = sb::parse_config(fuzz::scenario_toml(), "fuzz.toml").params;
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 4096) return 0;
  fuzz::Bytes in(data, size);
  safetrack::ControllerParams p = params();
  const std::uint8_t m = in.u8();
  p.method = m % 3 == 0 ? safetrack::Method::proposed : m % 3 == 1 ? safetrack::Method::inflexible
                                                                    : safetrack::Method::no_filter;
  safetrack::Controller c(p);
  std::vector<safetrack::Obstacle> obstacles(static_cast<std::size_t>(in.u8() % 4));
  auto fill = [&]() {
    for (auto& o : obstacles) {
      o.position = safetrack::Vec2(in.f64(), in.f64());
      o.velocity = safetrack::Vec2(in.f64() * 0.1, in.f64() * 0.1);
      o.radius = 0.1 + std::abs(in.f64()) * 0.1;
      o.margin = std::abs(in.f64()) * 0.1;
      o.beta = std::abs(in.f64()) * 0.01;
    }
  };
  fill();
  double t = 0.0;
  safetrack::Pose pose{in.f64() * 0.1, in.f64() * 0.1 - 0.5, in.f64() + 1.5707963267948966};
  safetrack::ReferenceSample ref;
  ref.position = safetrack::Vec2(0.4 + in.f64() * 0.1, -0.2 + in.f64() * 0.1);
  ref.velocity = safetrack::Vec2(in.f64() * 0.1, 0.08 + in.f64() * 0.1);
  const safetrack::Span<safetrack::Obstacle> span(obstacles.data(), obstacles.size());
  try {
    c.reset(t, pose, ref, span);
  } catch (const std::invalid_argument&) {
    // rejected initial state: step must still be safe (not_reset)
  }
  int steps = 0;
  while (!in.empty() && steps++ < 200) {
    const std::uint8_t op = in.u8();
    const double dt = (op & 1) ? in.f64() : 0.01;
    t += (op & 2) ? in.f64() : 0.01;
    pose.x += (op & 4) ? in.f64() : 0.001 * in.f64();
    pose.y += (op & 4) ? in.f64() : 0.001 * in.f64();
    pose.phi += (op & 8) ? in.f64() : 0.01 * in.f64();
    ref.position += ref.velocity * 0.01;
    if (op & 16) ref.position = safetrack::Vec2(in.f64(), in.f64());
    if (op & 32) fill();
    const safetrack::Command cmd =
        (op & 64) ? c.evaluate(t, pose, ref, span) : c.step(t, pose, ref, span, dt);
    if (!std::isfinite(cmd.u) || !std::isfinite(cmd.w)) fail("non-finite command", cmd.u);
    if (std::abs(cmd.u) > p.u_max + 1e-9) fail("|u| above u_max", cmd.u);
    if (std::abs(cmd.w) > p.w_max + 1e-9) fail("|w| above w_max", cmd.w);
    if ((cmd.status & safetrack::status::zero_command) && (cmd.u != 0.0 || cmd.w != 0.0))
      fail("zero_command status with a non-zero command", cmd.u);
    if (op & 128) {
      try {
        c.reset(t, pose, ref, span);
      } catch (const std::invalid_argument&) {
      }
    }
  }
  return 0;
}
