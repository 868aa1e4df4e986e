#pragma once
// Shared by the libFuzzer harnesses: a byte reader over the fuzz input and the scenario the
// BridgeCore and controller harnesses run (the experiment scenario of the unit tests).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace fuzz {

//! Consumes the fuzz input front to back; past the end every read returns 0.
class Bytes {
 public:
  Bytes(const std::uint8_t* d, std::size_t n) : d_(d), n_(n) {}
  bool empty() const { return pos_ >= n_; }
  std::size_t left() const { return n_ - pos_; }
  std::uint8_t u8() { return pos_ < n_ ? d_[pos_++] : 0; }
  std::uint16_t u16() { return static_cast<std::uint16_t>(u8() << 8 | u8()); }
  std::int64_t i64() {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v = v << 8 | u8();
    return static_cast<std::int64_t>(v);
  }
  //! Any double (NaN, inf, 1e300, denormals) -- or, for low first bytes, a small "sane" value so
  //! that the fuzzer also reaches the paths behind the validation.
  double f64() {
    const std::uint8_t mode = u8();
    if (mode < 160) return (static_cast<double>(static_cast<std::int16_t>(u16())) / 8192.0);
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v = v << 8 | u8();
    double x;
    std::memcpy(&x, &v, sizeof x);
    return x;
  }
  const std::uint8_t* take(std::size_t k, std::size_t& got) {
    got = k < left() ? k : left();
    const std::uint8_t* p = d_ + pos_;
    pos_ += got;
    return p;
  }

 private:
  const std::uint8_t* d_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

inline const char* scenario_toml() {
  return R"(
[scenario]
name = "fuzz"
t0 = 0.0
t_final = 45.0
dt = 0.01

[reference]
type = "line"
start = [0.4, -0.2]
velocity = [0.0, 0.08]

[robot]
name = "robot"
initial_pose = [0.0, -0.5, 1.5707963267948966]

[robot.wheels]
type = "mecanum"
lx = 0.1
ly = 0.1
radius = 0.04
max_wheel_speed = 25.0

[[obstacles]]
name = "post"
position = [0.5, 1.2]
radius = 0.12
margin = 0.18
beta = 0.0056

[[obstacles]]
name = "walker"
position = [0.0, 0.0]
radius = 0.1
margin = 0.1
beta = 0.005

[controller]
perf_1 = { rho_0 = 0.5, rho_inf = 0.05, mu = 0.2, delta_r = 0.6, delta_l = 0.2 }
perf_2 = { rho_0 = 1.0, rho_inf = 0.1, mu = 0.2, delta_r = 0.6, delta_l = 0.6 }
tau_scale = [0.25, 0.0, 1.0, 1.0]
iota = 12.0
tau_max = 2.0
u_max = 0.4
w_max = 2.0
max_obstacles = 8

[lcm]
tracked_obstacles = ["walker"]
reference_source = "stream"
max_bodies = 8
)";
}

}  // namespace fuzz
