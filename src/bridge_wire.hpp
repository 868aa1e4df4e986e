#pragma once
//! \file bridge_wire.hpp
//! Bounds-checked, allocation-free decoders of the bridge's input messages (LCM wire format:
//! big-endian, an 8-byte type fingerprint, then the fields; variable arrays prefixed by their
//! count field, strings by an int32 length that includes the terminating NUL).
//!
//! Why not the lcm-gen'd decode(): it resizes std::vector and assigns std::string from the wire
//! (heap allocation, unbounded by the packet for a forged count) and, for a string length of 0
//! or a negative one, calls std::string::assign with a huge length, which throws
//! std::length_error out of decode(). These decoders read into fixed-capacity storage, never
//! throw, and reject a packet as a whole (nothing is applied) when it is truncated, has trailing
//! bytes, a wrong fingerprint, a count outside [0, capacity] or a malformed string. The
//! fingerprints are those of the lcm-gen'd types (getHash()), so any change to lcm_types/*.lcm
//! that alters the layout also fails the unit test that round-trips lcm-gen'd encodings.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string_view>

namespace safetrack_bridge {
namespace wire {

//! Sequential big-endian reader over one packet; every read fails (returns false) past the end.
class Reader {
 public:
  Reader(const void* data, std::size_t size) noexcept
      : p_(static_cast<const std::uint8_t*>(data)), n_(size) {}

  bool u64(std::uint64_t& v) noexcept {
    if (n_ - pos_ < 8 || pos_ > n_) return false;
    v = 0;
    for (int i = 0; i < 8; ++i) v = (v << 8) | p_[pos_ + i];
    pos_ += 8;
    return true;
  }
  bool i64(std::int64_t& v) noexcept {
    std::uint64_t u;
    if (!u64(u)) return false;
    v = static_cast<std::int64_t>(u);
    return true;
  }
  bool i32(std::int32_t& v) noexcept {
    if (n_ - pos_ < 4 || pos_ > n_) return false;
    const std::uint32_t u = (std::uint32_t(p_[pos_]) << 24) | (std::uint32_t(p_[pos_ + 1]) << 16) |
                            (std::uint32_t(p_[pos_ + 2]) << 8) | std::uint32_t(p_[pos_ + 3]);
    v = static_cast<std::int32_t>(u);
    pos_ += 4;
    return true;
  }
  bool i8(std::int8_t& v) noexcept {
    if (pos_ >= n_) return false;
    v = static_cast<std::int8_t>(p_[pos_++]);
    return true;
  }
  bool boolean(bool& v) noexcept {
    std::int8_t b;
    if (!i8(b)) return false;
    v = b != 0;
    return true;
  }
  bool f64(double& v) noexcept {
    std::uint64_t u;
    if (!u64(u)) return false;
    std::memcpy(&v, &u, sizeof v);
    return true;
  }
  bool f64s(double* v, int count) noexcept {
    for (int i = 0; i < count; ++i)
      if (!f64(v[i])) return false;
    return true;
  }
  //! An LCM string: int32 length L >= 1 (with the NUL), L - 1 bytes, a NUL. The view points into
  //! the packet.
  bool string(std::string_view& s) noexcept {
    std::int32_t len;
    if (!i32(len)) return false;
    if (len < 1 || static_cast<std::size_t>(len) > n_ - pos_) return false;
    if (p_[pos_ + static_cast<std::size_t>(len) - 1] != 0) return false;
    s = std::string_view(reinterpret_cast<const char*>(p_ + pos_), static_cast<std::size_t>(len) - 1);
    pos_ += static_cast<std::size_t>(len);
    return true;
  }
  bool fingerprint(std::int64_t expected) noexcept {
    std::uint64_t h;
    return u64(h) && h == static_cast<std::uint64_t>(expected);
  }
  bool at_end() const noexcept { return pos_ == n_; }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t pos_ = 0;
};

//! One body of safetrack_msgs.mocap_pose_t (the name views the packet: valid while it lives).
struct BodySample {
  std::int64_t utime = 0;
  std::int64_t seq = 0;
  std::string_view body;
  double position[3] = {0, 0, 0};
  double orientation[4] = {1, 0, 0, 0};  //!< (w, x, y, z)
  bool valid = false;
};

inline bool read_body(Reader& r, BodySample& b) noexcept {
  return r.i64(b.utime) && r.i64(b.seq) && r.string(b.body) && r.f64s(b.position, 3) &&
         r.f64s(b.orientation, 4) && r.boolean(b.valid);
}

//! safetrack_msgs.mocap_frame_t into bodies[0, capacity); *count bodies. False: reject the packet.
inline bool decode_mocap_frame(const void* data, std::size_t size, std::int64_t hash,
                               std::int64_t& utime, std::int64_t& seq, BodySample* bodies,
                               int capacity, int& count) noexcept {
  Reader r(data, size);
  std::int32_t n;
  if (!r.fingerprint(hash) || !r.i64(utime) || !r.i64(seq) || !r.i32(n)) return false;
  if (n < 0 || n > capacity) return false;
  for (int i = 0; i < n; ++i)
    if (!read_body(r, bodies[i])) return false;
  if (!r.at_end()) return false;
  count = n;
  return true;
}

//! safetrack_msgs.mocap_pose_t. False: reject the packet.
inline bool decode_mocap_pose(const void* data, std::size_t size, std::int64_t hash,
                              BodySample& body) noexcept {
  Reader r(data, size);
  return r.fingerprint(hash) && read_body(r, body) && r.at_end();
}

//! One safetrack_msgs.obstacle_t.
struct ObstacleSample {
  std::string_view name;
  double position[2] = {0, 0};
  double velocity[2] = {0, 0};
  double radius = 0, margin = 0, beta = 0;
};

//! safetrack_msgs.obstacle_set_t: the first `capacity` obstacles are stored; `count` is the number in
//! the message (may exceed capacity: the caller decides). False: reject the packet.
inline bool decode_obstacle_set(const void* data, std::size_t size, std::int64_t hash,
                                std::int64_t& utime, ObstacleSample* out, int capacity,
                                int& count) noexcept {
  Reader r(data, size);
  std::int32_t n;
  if (!r.fingerprint(hash) || !r.i64(utime) || !r.i32(n) || n < 0) return false;
  ObstacleSample scratch;
  for (int i = 0; i < n; ++i) {
    ObstacleSample& o = i < capacity ? out[i] : scratch;
    if (!(r.string(o.name) && r.f64s(o.position, 2) && r.f64s(o.velocity, 2) && r.f64(o.radius) &&
          r.f64(o.margin) && r.f64(o.beta)))
      return false;
  }
  if (!r.at_end()) return false;
  count = n;
  return true;
}

//! safetrack_msgs.reference_t.
struct ReferenceSampleMsg {
  std::int64_t utime = 0;
  double position[2] = {0, 0};
  double velocity[2] = {0, 0};
};

inline bool decode_reference(const void* data, std::size_t size, std::int64_t hash,
                             ReferenceSampleMsg& m) noexcept {
  Reader r(data, size);
  return r.fingerprint(hash) && r.i64(m.utime) && r.f64s(m.position, 2) && r.f64s(m.velocity, 2) &&
         r.at_end();
}

}  // namespace wire
}  // namespace safetrack_bridge
