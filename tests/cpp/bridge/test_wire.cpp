// Quaternion -> yaw, sample validation, the velocity filter and the allocation-free decoders
// (checked against lcm-gen'd encodings, truncations, forged counts and random bytes).
#include <doctest/doctest.h>

#include <limits>
#include <random>

#include "bridge_wire.hpp"
#include "helpers.hpp"

namespace sb = safetrack_bridge;
namespace wire = safetrack_bridge::wire;
using safetrack::kPi;

TEST_CASE("quaternion_yaw: heading of planar rotations, any norm") {
  for (double yaw = -3.1; yaw <= 3.1; yaw += 0.1) {
    const double q[4] = {std::cos(yaw / 2), 0.0, 0.0, std::sin(yaw / 2)};
    double out = 99.0;
    REQUIRE(sb::quaternion_yaw(q, out));
    CHECK(out == doctest::Approx(yaw).epsilon(1e-12));
    const double q2[4] = {2.5 * q[0], 0.0, 0.0, 2.5 * q[3]};  // scaled: same yaw
    REQUIRE(sb::quaternion_yaw(q2, out));
    CHECK(out == doctest::Approx(yaw).epsilon(1e-12));
    const double neg[4] = {-q[0], 0.0, 0.0, -q[3]};  // -q is the same rotation
    REQUIRE(sb::quaternion_yaw(neg, out));
    CHECK(out == doctest::Approx(yaw).epsilon(1e-12));
  }
  // Yaw 90 deg composed with a small roll: still ~90 deg (x axis stays horizontal).
  const double r = 0.1, y = kPi / 2;
  // q = q_yaw * q_roll
  const double qw = std::cos(y / 2) * std::cos(r / 2), qx = std::cos(y / 2) * std::sin(r / 2),
               qy = std::sin(y / 2) * std::sin(r / 2), qz = std::sin(y / 2) * std::cos(r / 2);
  const double qr[4] = {qw, qx, qy, qz};
  double out = 0.0;
  REQUIRE(sb::quaternion_yaw(qr, out));
  CHECK(out == doctest::Approx(y).epsilon(1e-12));
  // Pitch 90 deg: body x axis vertical, yaw undefined.
  const double up[4] = {std::cos(kPi / 4), 0.0, std::sin(kPi / 4), 0.0};
  CHECK_FALSE(sb::quaternion_yaw(up, out));
  const double nan[4] = {std::nan(""), 0, 0, 0};
  CHECK_FALSE(sb::quaternion_yaw(nan, out));
  const double zero[4] = {0, 0, 0, 0};
  CHECK_FALSE(sb::quaternion_yaw(zero, out));
}

TEST_CASE("check_robot_sample: valid flag, finiteness, unit quaternion") {
  wire::BodySample s;
  s.valid = true;
  s.position[0] = 1.0;
  s.orientation[0] = std::cos(0.25);
  s.orientation[3] = std::sin(0.25);
  double yaw = 0.0;
  CHECK(sb::check_robot_sample(s, 1e-3, yaw) == sb::SampleCheck::ok);
  CHECK(yaw == doctest::Approx(0.5));
  wire::BodySample b = s;
  b.valid = false;
  CHECK(sb::check_robot_sample(b, 1e-3, yaw) == sb::SampleCheck::invalid_flag);
  for (int i = 0; i < 7; ++i) {
    for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
      b = s;
      (i < 3 ? b.position[i] : b.orientation[i - 3]) = bad;
      CHECK(sb::check_robot_sample(b, 1e-3, yaw) == sb::SampleCheck::non_finite);
    }
  }
  b = s;
  for (double& q : b.orientation) q *= 1.0011;  // | |q| - 1 | = 1.1e-3
  CHECK(sb::check_robot_sample(b, 1e-3, yaw) == sb::SampleCheck::non_unit_quaternion);
  b = s;
  for (double& q : b.orientation) q *= 1.0009;
  CHECK(sb::check_robot_sample(b, 1e-3, yaw) == sb::SampleCheck::ok);
  b = s;
  b.orientation[0] = std::cos(kPi / 4);
  b.orientation[2] = std::sin(kPi / 4);
  b.orientation[3] = 0.0;
  CHECK(sb::check_robot_sample(b, 1e-3, yaw) == sb::SampleCheck::degenerate_yaw);
}

TEST_CASE("VelocityFilter: exact for constant velocity, low-pass on noise, step response") {
  sb::VelocityFilter f(0.1);
  CHECK_FALSE(f.seen());
  const safetrack::Vec2 v(0.3, -0.2), p0(1.0, 2.0);
  for (int k = 0; k < 50; ++k) {
    // Irregular intervals (8..12 ms): the estimate must stay exact.
    const std::int64_t t = 1000000 + 10000LL * k + (k % 3) * 2000;
    f.update(t, p0 + v * (static_cast<double>(t - 1000000) * 1e-6));
    if (k == 0) CHECK(f.velocity().norm() == 0.0);
    if (k >= 1) CHECK((f.velocity() - v).norm() < 1e-9);
  }
  CHECK((f.position_at(f.utime() + 500000) - (f.position() + 0.5 * v)).norm() < 1e-12);

  // White position noise sigma at 100 Hz: raw differences have sigma * sqrt(2) / dt; the
  // low-pass with tau = 0.1 s reduces the velocity noise by about sqrt(dt / (2 tau)).
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.5e-3);
  sb::VelocityFilter lp(0.1), raw(0.0);
  double sum_lp = 0.0, sum_raw = 0.0;
  int n = 0;
  for (int k = 0; k < 20000; ++k) {
    const std::int64_t t = 10000LL * k;
    const safetrack::Vec2 p(noise(rng), noise(rng));
    lp.update(t, p);
    raw.update(t, p);
    if (k > 100) {
      sum_lp += lp.velocity().squaredNorm();
      sum_raw += raw.velocity().squaredNorm();
      ++n;
    }
  }
  const double rms_lp = std::sqrt(sum_lp / n), rms_raw = std::sqrt(sum_raw / n);
  CHECK(rms_raw == doctest::Approx(0.5e-3 * std::sqrt(2.0) * std::sqrt(2.0) / 0.01).epsilon(0.05));
  CHECK(rms_lp < 0.3 * rms_raw);

  // A velocity step from 0 to 1 m/s: after one time constant 63 % of it (exact discretisation).
  sb::VelocityFilter s(0.1);
  s.update(0, safetrack::Vec2::Zero());
  s.update(10000, safetrack::Vec2::Zero());  // v = 0 established
  double x = 0.0;
  for (int k = 2; k <= 12; ++k) {
    x += 0.01;
    s.update(10000LL * k, safetrack::Vec2(x, 0.0));
  }
  CHECK(s.velocity().x() == doctest::Approx(1.0 - std::exp(-1.1)).epsilon(1e-9));
}

TEST_CASE("decoders: lcm-gen'd encodings round-trip") {
  using bt::encode;
  const auto f = bt::frame(123456789, {bt::body("robot", 123456000, 1.5, -2.0, 0.7),
                                       bt::body("a much longer rigid body name", 0, 3.0, 4.0, -1.0, false)});
  const auto bytes = encode(f);
  std::vector<wire::BodySample> bodies(4);
  std::int64_t utime = 0, seq = 0;
  int n = -1;
  REQUIRE(wire::decode_mocap_frame(bytes.data(), bytes.size(), safetrack_msgs::mocap_frame_t::getHash(), utime,
                                   seq, bodies.data(), 4, n));
  CHECK(utime == 123456789);
  CHECK(seq == f.seq);
  REQUIRE(n == 2);
  CHECK(bodies[0].body == "robot");
  CHECK(bodies[0].utime == 123456000);
  CHECK(bodies[0].position[0] == 1.5);
  CHECK(bodies[0].orientation[3] == f.bodies[0].orientation[3]);
  CHECK(bodies[0].valid);
  CHECK(bodies[1].body == "a much longer rigid body name");
  CHECK_FALSE(bodies[1].valid);
  // Capacity 1 < 2 bodies: rejected as a whole.
  CHECK_FALSE(wire::decode_mocap_frame(bytes.data(), bytes.size(), safetrack_msgs::mocap_frame_t::getHash(),
                                       utime, seq, bodies.data(), 1, n));
  // The wrong type's fingerprint.
  CHECK_FALSE(wire::decode_mocap_frame(bytes.data(), bytes.size(), safetrack_msgs::mocap_pose_t::getHash(),
                                       utime, seq, bodies.data(), 4, n));

  const auto pose = bt::body("robot", 42, 1.0, 2.0, 0.3);
  const auto pb = encode(pose);
  wire::BodySample b;
  REQUIRE(wire::decode_mocap_pose(pb.data(), pb.size(), safetrack_msgs::mocap_pose_t::getHash(), b));
  CHECK(b.utime == 42);
  CHECK(b.position[1] == 2.0);

  safetrack_msgs::obstacle_set_t set;
  set.utime = 77;
  set.nobstacles = 3;
  set.obstacles.resize(3);
  for (int i = 0; i < 3; ++i) {
    set.obstacles[i].name = "o" + std::to_string(i);
    set.obstacles[i].position[0] = i;
    set.obstacles[i].velocity[1] = -i;
    set.obstacles[i].radius = 0.1 * (i + 1);
    set.obstacles[i].margin = 0.2;
    set.obstacles[i].beta = 0.01;
  }
  const auto sbytes = encode(set);
  std::vector<wire::ObstacleSample> out(2);
  std::int64_t su = 0;
  REQUIRE(wire::decode_obstacle_set(sbytes.data(), sbytes.size(), safetrack_msgs::obstacle_set_t::getHash(), su,
                                    out.data(), 2, n));
  CHECK(su == 77);
  CHECK(n == 3);  // more than the capacity: counted, the first two stored
  CHECK(out[1].name == "o1");
  CHECK(out[1].radius == doctest::Approx(0.2));
  CHECK(out[1].velocity[1] == -1.0);

  safetrack_msgs::reference_t ref;
  ref.utime = 5;
  ref.position[0] = 1;
  ref.velocity[1] = 2;
  const auto rbytes = encode(ref);
  wire::ReferenceSampleMsg rm;
  REQUIRE(wire::decode_reference(rbytes.data(), rbytes.size(), safetrack_msgs::reference_t::getHash(), rm));
  CHECK(rm.utime == 5);
  CHECK(rm.velocity[1] == 2.0);
}

TEST_CASE("decoders: malformed packets are rejected, never read out of bounds") {
  using bt::encode;
  const auto good = encode(bt::frame(1, {bt::body("robot", 1, 0, 0, 0), bt::body("other", 1, 0, 0, 0)}));
  std::vector<wire::BodySample> bodies(8);
  std::int64_t u = 0, s = 0;
  int n = 0;
  const auto h = safetrack_msgs::mocap_frame_t::getHash();
  // Every truncation, and one trailing byte.
  for (std::size_t len = 0; len < good.size(); ++len)
    CHECK_FALSE(wire::decode_mocap_frame(good.data(), len, h, u, s, bodies.data(), 8, n));
  auto longer = good;
  longer.push_back(0);
  CHECK_FALSE(wire::decode_mocap_frame(longer.data(), longer.size(), h, u, s, bodies.data(), 8, n));

  // Forged counts and string lengths (offsets: hash 8, utime 8, seq 8, nbodies 4, then body 0:
  // utime 8, seq 8, string length 4 at offset 44).
  auto forged = [&](std::size_t at, std::uint32_t v) {
    auto b = good;
    b[at] = static_cast<std::uint8_t>(v >> 24);
    b[at + 1] = static_cast<std::uint8_t>(v >> 16);
    b[at + 2] = static_cast<std::uint8_t>(v >> 8);
    b[at + 3] = static_cast<std::uint8_t>(v);
    return b;
  };
  for (std::uint32_t count : {0xffffffffu, 0x7fffffffu, 3u, 9u}) {
    const auto b = forged(24, count);
    CHECK_FALSE(wire::decode_mocap_frame(b.data(), b.size(), h, u, s, bodies.data(), 8, n));
  }
  for (std::uint32_t len : {0u, 0xffffffffu, 0x80000000u, 1000u, 5u}) {
    const auto b = forged(44, len);
    CHECK_FALSE(wire::decode_mocap_frame(b.data(), b.size(), h, u, s, bodies.data(), 8, n));
    if (len == 0u || len == 0xffffffffu) {
      // The lcm-gen'd decode throws std::length_error out of decode() here (std::string::assign
      // with length - 1 = SIZE_MAX): the reason the bridge does not use it.
      safetrack_msgs::mocap_frame_t m;
      CHECK_THROWS_AS(m.decode(b.data(), 0, static_cast<int>(b.size())), std::length_error);
    }
  }
  // A string without its NUL terminator.
  {
    auto b = good;
    b[48 + 5] = 'X';  // "robot\0" starts at offset 48: overwrite its terminator
    CHECK_FALSE(wire::decode_mocap_frame(b.data(), b.size(), h, u, s, bodies.data(), 8, n));
  }
  // Random bytes (with a valid fingerprint prefix half of the time): never accepted past the
  // end, never crash (run under ASan/UBSan to make "never out of bounds" strict).
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> byte(0, 255), len(0, 400);
  int accepted = 0;
  for (int k = 0; k < 20000; ++k) {
    std::vector<std::uint8_t> b(static_cast<std::size_t>(len(rng)));
    for (auto& x : b) x = static_cast<std::uint8_t>(byte(rng));
    if (k % 2 == 0 && b.size() >= 8)
      for (int i = 0; i < 8; ++i) b[i] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(h) >> (56 - 8 * i));
    if (wire::decode_mocap_frame(b.data(), b.size(), h, u, s, bodies.data(), 8, n)) ++accepted;
    wire::BodySample one;
    (void)wire::decode_mocap_pose(b.data(), b.size(), safetrack_msgs::mocap_pose_t::getHash(), one);
    std::vector<wire::ObstacleSample> os(4);
    (void)wire::decode_obstacle_set(b.data(), b.size(), safetrack_msgs::obstacle_set_t::getHash(), u, os.data(), 4, n);
    wire::ReferenceSampleMsg rm;
    (void)wire::decode_reference(b.data(), b.size(), safetrack_msgs::reference_t::getHash(), rm);
  }
  CHECK(accepted < 200);  // only frames that happen to be well formed (e.g. nbodies = 0)
}
