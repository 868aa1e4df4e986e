#pragma once
// Shared by the libFuzzer harnesses: a byte reader over the fuzz input and the scenario the
// BridgeCore and controller harnesses run (the experiment scenario of the unit tests).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "../common/experiment_scenario.hpp"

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

//! The experiment scenario of the unit tests, with a second obstacle ("walker") tracked over LCM.
inline const std::string& scenario_toml() {
  static const std::string text = safetrack_test::experiment_scenario_toml(
                                      "fuzz", R"(
[[obstacles]]
name = "walker"
position = [0.0, 0.0]
radius = 0.1
margin = 0.1
beta = 0.005
)",
                                      "max_obstacles = 8\n") +
                                  R"(
[lcm]
tracked_obstacles = ["walker"]
reference_source = "stream"
max_bodies = 8
)";
  return text;
}

}  // namespace fuzz
