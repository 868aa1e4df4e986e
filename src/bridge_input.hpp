#pragma once
//! \file bridge_input.hpp
//! The bridge's defences on every input stream (robot poses, tracked obstacles, the obstacle
//! set, the streamed reference): overflow-safe time arithmetic, the time window with
//! resynchronisation (InputGate) and the detection of a second publisher (SourceMonitor).
//! Allocation-free and noexcept: they run in the control loop.

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>

namespace safetrack_bridge {

using Clock = std::chrono::steady_clock;

// ------------------------------------------------------------------- saturating time ---

inline constexpr std::int64_t kInt64Max = std::numeric_limits<std::int64_t>::max();
inline constexpr std::int64_t kInt64Min = std::numeric_limits<std::int64_t>::min();

//! a - b, saturated to [INT64_MIN, INT64_MAX] (utimes come from the network: any value).
inline std::int64_t sat_sub(std::int64_t a, std::int64_t b) noexcept {
  std::int64_t r;
  if (__builtin_sub_overflow(a, b, &r)) return b < 0 ? kInt64Max : kInt64Min;
  return r;
}
//! a + b, saturated.
inline std::int64_t sat_add(std::int64_t a, std::int64_t b) noexcept {
  std::int64_t r;
  if (__builtin_add_overflow(a, b, &r)) return b > 0 ? kInt64Max : kInt64Min;
  return r;
}
//! |a|, saturated (|INT64_MIN| = INT64_MAX).
inline std::int64_t sat_abs(std::int64_t a) noexcept { return a == kInt64Min ? kInt64Max : (a < 0 ? -a : a); }
//! A steady-clock interval in [us], saturated (and >= 0 when `non_negative`).
inline std::int64_t steady_us(Clock::duration d, bool non_negative = true) noexcept {
  const auto us = std::chrono::duration_cast<std::chrono::microseconds>(d).count();
  return non_negative && us < 0 ? 0 : static_cast<std::int64_t>(us);
}
//! utime difference a - b [s] as a double, with |.| clamped to `limit_s` (extrapolation ages).
inline double clamped_age_s(std::int64_t a, std::int64_t b, double limit_s) noexcept {
  const double s = static_cast<double>(sat_sub(a, b)) * 1e-6;
  return s > limit_s ? limit_s : (s < -limit_s ? -limit_s : s);
}

// ------------------------------------------------------------------------ InputGate ---

struct GateSettings {
  std::int64_t window_us = 200000;  //!< |utime - predicted| allowed [us]
  int resync_after = 4;             //!< consecutive consistent rejections -> adopt them
  double max_speed = std::numeric_limits<double>::infinity();  //!< [m/s] position jumps
  double jump_tolerance = 0.05;     //!< [m]
};

//! Time (and, optionally, position) gate of one input stream.
//!
//! A sample (utime, received, p) is accepted when
//!   - utime is after the last accepted utime u_a (else Verdict::old),
//!   - |utime - (u_a + (received - received_a))| <= window: its clock agrees with the last
//!     accepted one advanced by the bridge's steady clock (else Verdict::window: a bit flip, a
//!     spoofer, a clock step, a sample that sat in a queue for longer than the window),
//!   - |p - p_a| <= max_speed * dt + jump_tolerance with dt = max(utime - u_a, received -
//!     received_a) (else Verdict::jump).
//! A rejected sample becomes a candidate; rejected samples that are consistent with the
//! previous candidate by the same three tests form a chain, and the resync_after-th sample of
//! a chain is accepted (Verdict::resync): the stream's new time base (shift() = utime minus
//! its predicted value) and position are adopted. A single bad sample therefore costs nothing
//! (the next genuine one is within the window of the last accepted), and a mocap restart, a
//! clock step of any size, or a robot really carried elsewhere is followed within
//! resync_after samples instead of locking the input out.
class InputGate {
 public:
  enum class Verdict { accept, old, window, jump, resync };

  //! Test, and on accept / resync commit, a sample. `p` (x, y) may be null (no jump test).
  Verdict offer(std::int64_t utime, Clock::time_point received, const double* p,
                const GateSettings& s) noexcept {
    if (!have_) {
      commit(utime, received, p);
      shift_ = 0;
      return Verdict::accept;
    }
    const std::int64_t elapsed = steady_us(received - received_);
    Verdict v = Verdict::accept;
    if (utime <= utime_) {
      v = Verdict::old;
    } else if (sat_abs(sat_sub(utime, sat_add(utime_, elapsed))) > s.window_us) {
      v = Verdict::window;
    } else if (p != nullptr && has_p_ && jumped(p_, p, sat_sub(utime, utime_), elapsed, s)) {
      v = Verdict::jump;
    }
    if (v == Verdict::accept) {
      commit(utime, received, p);
      chain_ = 0;
      return v;
    }
    // A candidate chain of mutually consistent rejected samples.
    bool consistent = false;
    if (chain_ > 0) {
      const std::int64_t ce = steady_us(received - cand_received_);
      consistent = utime > cand_utime_ &&
                   sat_abs(sat_sub(sat_sub(utime, cand_utime_), ce)) <= s.window_us &&
                   !(p != nullptr && cand_has_p_ && jumped(cand_p_, p, sat_sub(utime, cand_utime_), ce, s));
    }
    chain_ = consistent ? chain_ + 1 : 1;
    cand_utime_ = utime;
    cand_received_ = received;
    cand_has_p_ = p != nullptr;
    if (p != nullptr) cand_p_[0] = p[0], cand_p_[1] = p[1];
    if (chain_ < s.resync_after) return v;
    shift_ = sat_sub(utime, sat_add(utime_, elapsed));
    moved_ = p != nullptr && has_p_ && jumped(p_, p, 0, elapsed, s);
    commit(utime, received, p);
    chain_ = 0;
    return Verdict::resync;
  }

  bool seen() const noexcept { return have_; }
  std::int64_t utime() const noexcept { return utime_; }
  //! Time shift of the last resync [us]: new utime - the utime predicted by the old time base.
  std::int64_t shift() const noexcept { return shift_; }
  //! Whether the last resync moved the position further than max_speed allows.
  bool moved() const noexcept { return moved_; }
  void clear() noexcept { have_ = has_p_ = false, chain_ = 0; }

 private:
  static bool jumped(const double* a, const double* b, std::int64_t dt_us, std::int64_t elapsed_us,
                     const GateSettings& s) noexcept {
    const double dt = static_cast<double>(dt_us > elapsed_us ? dt_us : elapsed_us) * 1e-6;
    const double d = std::hypot(b[0] - a[0], b[1] - a[1]);
    return !(d <= s.max_speed * dt + s.jump_tolerance);
  }
  void commit(std::int64_t utime, Clock::time_point received, const double* p) noexcept {
    have_ = true;
    utime_ = utime;
    received_ = received;
    has_p_ = p != nullptr;
    if (p != nullptr) p_[0] = p[0], p_[1] = p[1];
  }

  bool have_ = false, has_p_ = false, cand_has_p_ = false, moved_ = false;
  std::int64_t utime_ = 0, cand_utime_ = 0, shift_ = 0;
  Clock::time_point received_{}, cand_received_{};
  double p_[2] = {0, 0}, cand_p_[2] = {0, 0};
  int chain_ = 0;
};

// -------------------------------------------------------------------- SourceMonitor ---

//! Detects a second publisher on one input channel. A single source's stream only moves
//! forward: utime increases and, when the stream carries a sequence number, so does seq. Two
//! interleaved sources make every other transition a step back in utime or seq, whatever their
//! offsets. Over the last 16 transitions, 4 steps back raise the flag (a single reordered,
//! bit-flipped or restarted sample makes one or two); it drops after 32 transitions in a row
//! with none (one source left).
class SourceMonitor {
 public:
  //! Observe a received sample (seq = 0 when the stream has none). True when the flag rose.
  bool observe(std::int64_t utime, std::int64_t seq) noexcept {
    bool rose = false;
    if (have_) {
      const bool with_seq = seq != 0 || prev_seq_ != 0;
      const bool back = utime <= prev_utime_ || (with_seq && seq <= prev_seq_);
      history_ = (history_ << 1) | (back ? 1u : 0u);
      const int recent = __builtin_popcount(history_ & 0xFFFFu);
      if (!flagged_ && recent >= 4) {
        flagged_ = true;
        rose = true;
      } else if (flagged_ && history_ == 0u) {
        flagged_ = false;
      }
    }
    have_ = true;
    prev_utime_ = utime;
    prev_seq_ = seq;
    return rose;
  }
  bool flagged() const noexcept { return flagged_; }

 private:
  bool have_ = false, flagged_ = false;
  std::uint32_t history_ = 0;
  std::int64_t prev_utime_ = 0, prev_seq_ = 0;
};

}  // namespace safetrack_bridge
