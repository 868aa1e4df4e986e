// libFuzzer harness: the bridge's bounds-checked decoders (src/bridge_wire.hpp) against
// lcm-gen's decode() of the same bytes. Properties, for each of the four input types:
//   - the bridge's decoder never reads out of bounds (ASan) and never throws;
//   - when it accepts a packet, lcm-gen's decode accepts it too, consumes every byte and
//     yields the same field values (bit for bit);
//   - when lcm-gen's decode consumes the whole packet, with every string NUL-terminated and
//     non-empty-length and the counts within the bridge's capacities, the bridge accepts it.
// lcm-gen's decode is only run on packets whose counts fit the packet (a forged count makes it
// allocate without bound, the reason the bridge has its own decoders).
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <vector>

#include "bridge_wire.hpp"
#include "safetrack_msgs/mocap_frame_t.hpp"
#include "safetrack_msgs/mocap_pose_t.hpp"
#include "safetrack_msgs/obstacle_set_t.hpp"
#include "safetrack_msgs/reference_t.hpp"

namespace w = safetrack_bridge::wire;

namespace {

constexpr int kCapacity = 16;

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_wire: %s\n", what);
  std::abort();
}
bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_body(const w::BodySample& a, const safetrack_msgs::mocap_pose_t& b) {
  if (a.utime != b.utime || a.seq != b.seq || a.body != std::string_view(b.body) ||
      a.valid != (b.valid != 0))
    return false;
  for (int i = 0; i < 3; ++i)
    if (!same(a.position[i], b.position[i])) return false;
  for (int i = 0; i < 4; ++i)
    if (!same(a.orientation[i], b.orientation[i])) return false;
  return true;
}
std::int32_t be32(const std::uint8_t* p) {
  return static_cast<std::int32_t>(std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 |
                                   std::uint32_t(p[2]) << 8 | std::uint32_t(p[3]));
}
//! lcm-gen decode into m; true when it consumed exactly `size` bytes (exceptions: false).
template <class T>
bool lcm_decode(T& m, const std::uint8_t* data, std::size_t size) {
  try {
    return m.decode(data, 0, static_cast<int>(size)) == static_cast<int>(size);
  } catch (const std::exception&) {
    return false;
  }
}
//! Whether every LCM string in the packet would satisfy the bridge (length >= 1, NUL last):
//! approximated by re-encoding lcm-gen's result and comparing the bytes.
template <class T>
bool reencodes(const T& m, const std::uint8_t* data, std::size_t size) {
  std::vector<std::uint8_t> out(size + 64);
  const int n = m.encode(out.data(), 0, static_cast<int>(out.size()));
  return n == static_cast<int>(size) && std::memcmp(out.data(), data, size) == 0;
}

//! lcm-gen's string decoder computes `len - 1` and assigns that many bytes: a length field of
//! INT32_MIN overflows (UBSan reports it; found by this harness) and 0 or a negative length
//! throws std::length_error. Those packets are malformed and the bridge rejects them; lcm-gen's
//! decode is not run on them. This walks a packet of the given layout and says whether every
//! string length field it reaches is >= 1 (a truncated packet: true, lcm-gen stops there).
struct Walk {
  const std::uint8_t* p;
  std::size_t n, pos = 8;  // after the fingerprint
  bool skip(std::size_t k) {
    if (n - pos < k || pos > n) return false;
    pos += k;
    return true;
  }
  bool i32(std::int32_t& v) {
    if (n - pos < 4 || pos > n) return false;
    v = be32(p + pos);
    pos += 4;
    return true;
  }
  //! false: stop (truncated); sets bad on a length < 1.
  bool string(bool& bad) {
    std::int32_t len;
    if (!i32(len)) return false;
    if (len < 1) {
      bad = true;
      return false;
    }
    return skip(static_cast<std::size_t>(len));
  }
  bool body(bool& bad) { return skip(16) && string(bad) && skip(56 + 1); }
};
bool strings_ok(int type, const std::uint8_t* p, std::size_t n) {
  Walk w{p, n};
  bool bad = false;
  std::int32_t count = 0;
  if (type == 0) {
    if (w.skip(16) && w.i32(count))
      for (std::int32_t i = 0; i < count && w.body(bad); ++i) {
      }
  } else if (type == 1) {
    w.body(bad);
  } else if (type == 2) {
    if (w.skip(8) && w.i32(count))
      for (std::int32_t i = 0; i < count && w.string(bad) && w.skip(56); ++i) {
      }
  }
  return !bad;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1 || size > 4096) return 0;
  // Byte 0 selects the type; the rest is the packet, with the type's fingerprint forced in
  // when byte 0 is even (so that most inputs get past the fingerprint).
  const int type = data[0] % 4;
  std::vector<std::uint8_t> pkt(data + 1, data + size);
  std::int64_t hash = 0;
  switch (type) {
    case 0: hash = safetrack_msgs::mocap_frame_t::getHash(); break;
    case 1: hash = safetrack_msgs::mocap_pose_t::getHash(); break;
    case 2: hash = safetrack_msgs::obstacle_set_t::getHash(); break;
    default: hash = safetrack_msgs::reference_t::getHash(); break;
  }
  if ((data[0] & 4) == 0 && pkt.size() >= 8)
    for (int i = 0; i < 8; ++i) pkt[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(static_cast<std::uint64_t>(hash) >> (56 - 8 * i));
  const std::uint8_t* p = pkt.data();
  const std::size_t n = pkt.size();
  if (!strings_ok(type, p, n)) {
    // lcm-gen's decode would overflow / throw on it; the bridge must reject it.
    bool ours = true;
    std::int64_t utime = 0, seq = 0;
    int count = 0;
    w::BodySample bodies[kCapacity];
    w::ObstacleSample obs[kCapacity];
    if (type == 0) ours = w::decode_mocap_frame(p, n, hash, utime, seq, bodies, kCapacity, count);
    else if (type == 1) ours = w::decode_mocap_pose(p, n, hash, bodies[0]);
    else ours = w::decode_obstacle_set(p, n, hash, utime, obs, kCapacity, count);
    if (ours) fail("a packet with a string length < 1 was accepted");
    return 0;
  }

  if (type == 0) {
    std::int64_t utime = 0, seq = 0;
    w::BodySample bodies[kCapacity];
    int count = -1;
    const bool ours = w::decode_mocap_frame(p, n, hash, utime, seq, bodies, kCapacity, count);
    // nbodies at offset 24; each body takes at least 78 bytes.
    const bool count_fits = n >= 28 && be32(p + 24) >= 0 &&
                            static_cast<std::size_t>(be32(p + 24)) <= n / 78;
    if (!count_fits) {
      if (ours) fail("frame accepted with a count that cannot fit the packet");
      return 0;
    }
    safetrack_msgs::mocap_frame_t m;
    const bool theirs = lcm_decode(m, p, n);
    if (ours) {
      if (!theirs) fail("frame: bridge accepts, lcm-gen rejects");
      if (m.utime != utime || m.seq != seq || m.nbodies != count) fail("frame: header differs");
      for (int i = 0; i < count; ++i)
        if (!same_body(bodies[i], m.bodies[static_cast<std::size_t>(i)])) fail("frame: body differs");
    } else if (theirs && m.nbodies <= kCapacity && reencodes(m, p, n)) {
      fail("frame: lcm-gen accepts a well-formed packet the bridge rejects");
    }
  } else if (type == 1) {
    w::BodySample b;
    const bool ours = w::decode_mocap_pose(p, n, hash, b);
    safetrack_msgs::mocap_pose_t m;
    const bool theirs = lcm_decode(m, p, n);
    if (ours) {
      if (!theirs) fail("pose: bridge accepts, lcm-gen rejects");
      if (!same_body(b, m)) fail("pose: fields differ");
    } else if (theirs && reencodes(m, p, n)) {
      fail("pose: lcm-gen accepts a well-formed packet the bridge rejects");
    }
  } else if (type == 2) {
    std::int64_t utime = 0;
    w::ObstacleSample obs[kCapacity];
    int count = -1;
    const bool ours = w::decode_obstacle_set(p, n, hash, utime, obs, kCapacity, count);
    const bool count_fits = n >= 20 && be32(p + 16) >= 0 &&
                            static_cast<std::size_t>(be32(p + 16)) <= n / 61;
    if (!count_fits) {
      if (ours) fail("obstacle set accepted with a count that cannot fit the packet");
      return 0;
    }
    safetrack_msgs::obstacle_set_t m;
    const bool theirs = lcm_decode(m, p, n);
    if (ours) {
      if (!theirs) fail("obstacles: bridge accepts, lcm-gen rejects");
      if (m.utime != utime || m.nobstacles != count) fail("obstacles: header differs");
      for (int i = 0; i < count && i < kCapacity; ++i) {
        const auto& a = obs[i];
        const auto& o = m.obstacles[static_cast<std::size_t>(i)];
        if (a.name != std::string_view(o.name) || !same(a.position[0], o.position[0]) ||
            !same(a.position[1], o.position[1]) || !same(a.velocity[0], o.velocity[0]) ||
            !same(a.velocity[1], o.velocity[1]) || !same(a.radius, o.radius) ||
            !same(a.margin, o.margin) || !same(a.beta, o.beta))
          fail("obstacles: an obstacle differs");
      }
    } else if (theirs && reencodes(m, p, n)) {
      fail("obstacles: lcm-gen accepts a well-formed packet the bridge rejects");
    }
  } else {
    w::ReferenceSampleMsg r;
    const bool ours = w::decode_reference(p, n, hash, r);
    safetrack_msgs::reference_t m;
    const bool theirs = lcm_decode(m, p, n);
    if (ours != theirs) fail("reference: bridge and lcm-gen disagree");
    if (ours && (r.utime != m.utime || !same(r.position[0], m.position[0]) || !same(r.position[1], m.position[1]) ||
                 !same(r.velocity[0], m.velocity[0]) || !same(r.velocity[1], m.velocity[1])))
      fail("reference: fields differ");
  }
  return 0;
}
