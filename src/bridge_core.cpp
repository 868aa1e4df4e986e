// The transport-independent core of safetrack-bridge; see bridge_core.hpp.
#include "bridge_core.hpp"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <ctime>
#include <exception>

#include "alloc_counter.hpp"
#include "safetrack/simulator.hpp"  // SAFETRACK_STEP_COLUMNS: the telemetry fields
#include "safetrack_msgs/mocap_frame_t.hpp"  // lcm-gen'd: the fingerprints of the input types
#include "safetrack_msgs/mocap_pose_t.hpp"
#include "safetrack_msgs/obstacle_set_t.hpp"
#include "safetrack_msgs/reference_t.hpp"
#include "safetrack/status.hpp"
#include "safetrack/wheels.hpp"

namespace safetrack_bridge {

namespace {
bool finite(const double* v, int n) noexcept {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
std::int64_t to_us(Clock::duration d) noexcept { return steady_us(d, false); }
//! Bound on an obstacle's constant-velocity extrapolation interval [s] (the largest timeout).
constexpr double kMaxExtrapolation = 60.0;
std::int64_t seconds_to_us(double s) noexcept { return static_cast<std::int64_t>(std::llround(s * 1e6)); }
}  // namespace

bool quaternion_yaw(const double q[4], double& yaw) noexcept {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double s = 2.0 * (w * z + x * y);
  const double c = w * w + x * x - y * y - z * z;
  const double n2 = w * w + x * x + y * y + z * z;
  if (!std::isfinite(s) || !std::isfinite(c) || !std::isfinite(n2)) return false;
  // |(s, c)| = n2 cos(pitch): undefined yaw when the body x axis is (nearly) vertical.
  if (!(std::hypot(s, c) > 1e-6 * n2)) return false;
  yaw = std::atan2(s, c);
  return true;
}

SampleCheck check_robot_sample(const wire::BodySample& b, double tol, double& yaw) noexcept {
  if (!b.valid) return SampleCheck::invalid_flag;
  if (!finite(b.position, 3) || !finite(b.orientation, 4)) return SampleCheck::non_finite;
  const double* q = b.orientation;
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(std::abs(norm - 1.0) <= tol)) return SampleCheck::non_unit_quaternion;
  if (!quaternion_yaw(q, yaw)) return SampleCheck::degenerate_yaw;
  return SampleCheck::ok;
}

void VelocityFilter::update(std::int64_t utime, const safetrack::Vec2& p) noexcept {
  if (n_ == 0) {
    v_.setZero();
  } else {
    const double dt = static_cast<double>(sat_sub(utime, utime_)) * 1e-6;
    if (dt > 0.0) {
      const safetrack::Vec2 d = (p - p_) / dt;
      if (n_ == 1 || tau_ <= 0.0) {
        v_ = d;
      } else {
        v_ += (1.0 - std::exp(-dt / tau_)) * (d - v_);
      }
    }
  }
  p_ = p;
  utime_ = utime;
  if (n_ < 2) ++n_;
}

std::int64_t Transport::wall_us() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

void Transport::log(const char* line) noexcept { std::fprintf(stderr, "safetrack-bridge: %s\n", line); }

BridgeCore::BridgeCore(const BridgeConfig& config, Transport& transport)
    : config_(config),
      transport_(transport),
      controller_(config.params),
      period_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / config.rate_hz))),
      watchdog_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config.watchdog_timeout))),
      reference_timeout_us_(seconds_to_us(config.reference_timeout)),
      obstacle_timeout_us_(seconds_to_us(config.obstacle_timeout)),
      command_expiry_us_(seconds_to_us(config.command_expiry)),
      hash_frame_(safetrack_msgs::mocap_frame_t::getHash()),
      hash_pose_(safetrack_msgs::mocap_pose_t::getHash()),
      hash_obstacles_(safetrack_msgs::obstacle_set_t::getHash()),
      hash_reference_(safetrack_msgs::reference_t::getHash()) {
  if (period_ <= Clock::duration::zero()) period_ = Clock::duration(1);
  robot_gate_.window_us = input_gate_.window_us = std::max<std::int64_t>(1, seconds_to_us(config.time_window));
  robot_gate_.resync_after = input_gate_.resync_after = std::max(2, config.resync_after);
  robot_gate_.jump_tolerance = input_gate_.jump_tolerance = config.jump_tolerance;
  robot_gate_.max_speed = config.max_speed;
  input_gate_.max_speed = config.max_input_speed;
  const std::size_t cap = config.params.max_obstacles;
  bodies_.resize(static_cast<std::size_t>(config.max_bodies));
  set_scratch_.resize(cap > config.obstacles.size() ? cap - config.obstacles.size() : 0);
  for (std::size_t i = 0; i < config.obstacles.size(); ++i)
    if (config.obstacles[i].tracked)
      tracked_.push_back(Tracked{i, config.obstacles[i].name, VelocityFilter(config.velocity_time_constant), InputGate()});
  stream_obstacles_.reserve(set_scratch_.size());
  obstacles_.reserve(cap);

  cmd_.nwheels = static_cast<std::int8_t>(config.wheel_count());
  cmd_.wheel_speed.assign(config.wheel_count(), 0.0);
  cmd_buf_.resize(static_cast<std::size_t>(cmd_.getEncodedSize()));

#define SAFETRACK_STATUS_OBSTACLE_RESERVE_(name, value, unit, doc) status_.name.assign(cap, 0.0);
  SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_STATUS_OBSTACLE_RESERVE_)
#undef SAFETRACK_STATUS_OBSTACLE_RESERVE_
  status_.nobstacles = static_cast<std::int32_t>(cap);
  status_buf_.resize(static_cast<std::size_t>(status_.getEncodedSize()));
  status_.nobstacles = 0;
  status_.allocations = -1;
}

std::int64_t BridgeCore::allocations() const noexcept {
  return alloc::available() ? alloc::count() - alloc_base_ : -1;
}

void BridgeCore::reset_allocation_baseline() noexcept { alloc_base_ = alloc::count(); }

void BridgeCore::logf(const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(line_, sizeof line_, fmt, ap);
  va_end(ap);
  transport_.log(line_);
}

void BridgeCore::start(Clock::time_point now) noexcept {
  next_tick_ = now;
  alloc_base_ = alloc::count();
}

double BridgeCore::controller_time(std::int64_t utime) const noexcept {
  return config_.t0 + static_cast<double>(sat_sub(utime, utime0_)) * 1e-6;
}

bool BridgeCore::in_arena(double x, double y) const noexcept {
  const auto& a = config_.arena;
  return x >= a[0] && x <= a[1] && y >= a[2] && y <= a[3];
}

bool BridgeCore::multiple_sources() const noexcept {
  return pose_sources_.flagged() || set_sources_.flagged() || reference_sources_.flagged();
}

bool BridgeCore::gate_passed(InputGate::Verdict v, std::int64_t& old_counter, const char* what) noexcept {
  switch (v) {
    case InputGate::Verdict::accept: return true;
    case InputGate::Verdict::old: ++old_counter; return false;
    case InputGate::Verdict::window: ++counters_.time_rejected; return false;
    case InputGate::Verdict::jump: ++counters_.implausible; return false;
    case InputGate::Verdict::resync:
      ++counters_.resyncs;
      logf("%s: %d consistent samples outside the time window / speed bound: adopted", what,
           config_.resync_after);
      return true;
  }
  return false;
}

// ----------------------------------------------------------------------------- inputs ---

void BridgeCore::on_mocap_frame(const void* data, std::size_t size, Clock::time_point received) noexcept {
  std::int64_t utime = 0, seq = 0;
  int n = 0;
  if (!wire::decode_mocap_frame(data, size, hash_frame_, utime, seq, bodies_.data(),
                                static_cast<int>(bodies_.size()), n)) {
    ++counters_.decode_errors;
    return;
  }
  // Obstacles first, so that the robot's step sees the obstacles of the same frame.
  const std::string_view robot(config_.robot_body);
  for (int i = 0; i < n; ++i)
    if (bodies_[i].body != robot) on_body(bodies_[i], utime, seq, PoseSource::mocap_frame, received);
  for (int i = 0; i < n; ++i)
    if (bodies_[i].body == robot) on_body(bodies_[i], utime, seq, PoseSource::mocap_frame, received);
}

void BridgeCore::on_mocap_pose(const void* data, std::size_t size, Clock::time_point received) noexcept {
  wire::BodySample b;
  if (!wire::decode_mocap_pose(data, size, hash_pose_, b)) {
    ++counters_.decode_errors;
    return;
  }
  on_body(b, 0, 0, PoseSource::mocap_pose, received);
}

void BridgeCore::on_body(const wire::BodySample& b, std::int64_t frame_utime, std::int64_t frame_seq,
                         PoseSource source, Clock::time_point received) noexcept {
  const std::int64_t utime = b.utime != 0 ? b.utime : frame_utime;
  const std::int64_t seq = b.seq != 0 ? b.seq : frame_seq;
  if (b.body == std::string_view(config_.robot_body)) {
    on_robot(b, utime, seq, source, received);
    return;
  }
  for (Tracked& tr : tracked_) {
    if (b.body != std::string_view(tr.body)) continue;
    if (!b.valid || !finite(b.position, 3)) {
      ++counters_.inputs_rejected;
      return;
    }
    if (!in_arena(b.position[0], b.position[1])) {
      ++counters_.implausible;
      return;
    }
    const InputGate::Verdict v = tr.gate.offer(utime, received, b.position, input_gate_);
    if (!gate_passed(v, counters_.inputs_rejected, "tracked obstacle")) return;
    if (v == InputGate::Verdict::resync) tr.filter = VelocityFilter(config_.velocity_time_constant);
    tr.filter.update(utime, safetrack::Vec2(b.position[0], b.position[1]));
    return;
  }
  // Any other rigid body of the lab: not ours.
}

void BridgeCore::on_robot(const wire::BodySample& b, std::int64_t utime, std::int64_t seq,
                          PoseSource source, Clock::time_point received) noexcept {
  ++counters_.poses_received;
  double yaw = 0.0;
  if (check_robot_sample(b, config_.quaternion_tolerance, yaw) != SampleCheck::ok) {
    ++counters_.poses_rejected;
    return;
  }
  if (!in_arena(b.position[0], b.position[1])) {
    ++counters_.implausible;
    return;
  }
  // An exact duplicate of the last accepted pose (the same sample on MOCAP and MOCAP_POSE, or
  // a repeated packet): counted and ignored, before the source monitor sees it (a duplicate is
  // not a second publisher).
  if (pose_gate_.seen() && utime == pose_gate_.utime() && seq == last_seq_) {
    ++counters_.out_of_order;
    return;
  }
  if (pose_sources_.observe(utime, seq)) {
    ++counters_.source_conflicts;
    logf("a second publisher on the robot's pose channel (interleaved seq / utime): zero commands until one remains");
  }
  const InputGate::Verdict v = pose_gate_.offer(utime, received, b.position, robot_gate_);
  if (!gate_passed(v, counters_.out_of_order, "robot pose")) return;
  // Frames that never arrived: the full gap in seq between accepted poses (a restart or a
  // second source is not a gap; a rejected sample's seq is never trusted).
  if (last_seq_ != 0 && seq > last_seq_) counters_.missed_frames = sat_add(counters_.missed_frames, sat_sub(sat_sub(seq, last_seq_), 1));
  last_seq_ = seq;
  if (v == InputGate::Verdict::resync) {
    resynced_ = true;
    if (started_) {
      // Keep the controller time continuous across the mocap's clock step.
      utime0_ = sat_add(utime0_, pose_gate_.shift());
      if (pose_gate_.moved()) need_reset_ = true;
    }
  }
  pose_source_ = source;
  {
    // the arrival interval (steady clock): only a plausible one predicts the next pose
    const Clock::duration gap = have_pose_ && !tripped_ ? received - last_valid_ : Clock::duration::zero();
    const auto watchdog = std::chrono::duration<double>(config_.watchdog_timeout);
    pose_interval_ = gap > Clock::duration::zero() && gap < watchdog ? gap : Clock::duration::zero();
  }
  pose_.utime = utime;
  pose_.pose = safetrack::Pose{b.position[0], b.position[1], yaw};
  pose_.received = received;
  have_pose_ = true;
  last_valid_ = received;
  if (tripped_) {
    tripped_ = false;
    resumed_ = true;
    if (config_.restart == Restart::reset && started_) need_reset_ = true;
    logf("poses back after a watchdog trip: %s", config_.restart == Restart::reset ? "resetting the controller" : "resuming");
  }
  if (config_.mode == Mode::on_pose) control(received);
}

void BridgeCore::on_obstacle_set(const void* data, std::size_t size, Clock::time_point received) noexcept {
  std::int64_t utime = 0;
  int n = 0;
  const int cap = static_cast<int>(set_scratch_.size());
  if (!wire::decode_obstacle_set(data, size, hash_obstacles_, utime, set_scratch_.data(), cap, n)) {
    ++counters_.decode_errors;
    return;
  }
  if (set_sources_.observe(utime, 0)) {
    ++counters_.source_conflicts;
    logf("a second publisher on the obstacle channel (interleaved utimes): zero commands until one remains");
  }
  if (n <= cap) {
    for (int i = 0; i < n; ++i) {
      const wire::ObstacleSample& o = set_scratch_[static_cast<std::size_t>(i)];
      // The library's one validity check (obstacle.hpp; no allocation).
      safetrack::Obstacle candidate;
      candidate.position = safetrack::Vec2(o.position[0], o.position[1]);
      candidate.velocity = safetrack::Vec2(o.velocity[0], o.velocity[1]);
      candidate.radius = o.radius;
      candidate.margin = o.margin;
      candidate.beta = o.beta;
      if (!safetrack::obstacle_valid(candidate)) {
        ++counters_.inputs_rejected;
        return;
      }
      // Absurd geometry (a radius of 1e300, a centre far outside the arena, ...) is never applied.
      const bool plausible = in_arena(o.position[0], o.position[1]) && o.radius <= config_.max_obstacle_size &&
                             o.margin <= config_.max_obstacle_size && o.beta <= 1e6 &&
                             std::hypot(o.velocity[0], o.velocity[1]) <= config_.max_input_speed;
      if (!plausible) {
        ++counters_.implausible;
        return;
      }
    }
  }
  if (!gate_passed(set_gate_.offer(utime, received, nullptr, input_gate_), counters_.inputs_rejected,
                   "obstacle set"))
    return;
  if (n > cap) {
    // None may be ignored: zero commands (too_many_obstacles) until a set that fits.
    if (!stream_overflow_)
      logf("obstacle set of %d obstacles exceeds the capacity of %d (max_obstacles - config): zero commands", n, cap);
    stream_overflow_ = true;
    stream_seen_ = true;
    stream_utime_ = utime;
    return;
  }
  stream_obstacles_.resize(static_cast<std::size_t>(n));  // within the reserved capacity
  for (int i = 0; i < n; ++i) {
    const wire::ObstacleSample& o = set_scratch_[static_cast<std::size_t>(i)];
    safetrack::Obstacle& d = stream_obstacles_[static_cast<std::size_t>(i)];
    d.position = safetrack::Vec2(o.position[0], o.position[1]);
    d.velocity = safetrack::Vec2(o.velocity[0], o.velocity[1]);
    d.radius = o.radius;
    d.margin = o.margin;
    d.beta = o.beta;
  }
  stream_overflow_ = false;
  stream_seen_ = true;
  stream_utime_ = utime;
}

void BridgeCore::on_reference(const void* data, std::size_t size, Clock::time_point received) noexcept {
  wire::ReferenceSampleMsg m;
  if (!wire::decode_reference(data, size, hash_reference_, m)) {
    ++counters_.decode_errors;
    return;
  }
  if (!finite(m.position, 2) || !finite(m.velocity, 2)) {
    ++counters_.inputs_rejected;
    return;
  }
  if (!in_arena(m.position[0], m.position[1]) ||
      !(std::hypot(m.velocity[0], m.velocity[1]) <= config_.max_input_speed)) {
    ++counters_.implausible;
    return;
  }
  if (reference_sources_.observe(m.utime, 0)) {
    ++counters_.source_conflicts;
    logf("a second publisher on the reference channel (interleaved utimes): zero commands until one remains");
  }
  if (!gate_passed(reference_gate_.offer(m.utime, received, m.position, input_gate_), counters_.inputs_rejected,
                   "reference"))
    return;
  reference_msg_ = m;
  reference_seen_ = true;
}

// ------------------------------------------------------------------------------ timers ---

Clock::time_point BridgeCore::next_pose_due() const noexcept {
  if (pose_interval_ <= Clock::duration::zero() || tripped_ || !have_pose_) return Clock::time_point::max();
  return last_valid_ + pose_interval_;
}

Clock::time_point BridgeCore::next_deadline() const noexcept {
  Clock::time_point d = Clock::time_point::max();
  if (config_.mode == Mode::fixed_rate || !have_pose_ || tripped_) d = next_tick_;
  if (have_pose_ && !tripped_) d = std::min(d, last_valid_ + watchdog_);
  return d;
}

void BridgeCore::on_timer(Clock::time_point now) noexcept {
  if (have_pose_ && !tripped_ && now - last_valid_ >= watchdog_) {
    tripped_ = true;
    resumed_ = false;
    ++counters_.watchdog_trips;
    logf("watchdog: no valid robot pose for %.1f ms: zero commands",
         std::chrono::duration<double, std::milli>(now - last_valid_).count());
    publish_zero(0, bridge_status::watchdog, false, now);
    next_tick_ = now + period_;
    return;
  }
  if (now < next_tick_) return;
  if (config_.mode == Mode::fixed_rate && have_pose_ && !tripped_) {
    control(pose_.received);
  } else if (!have_pose_ || tripped_) {
    publish_zero(0, have_pose_ ? bridge_status::watchdog : bridge_status::waiting, false, now);
  }
  next_tick_ += period_;
  if (next_tick_ <= now) next_tick_ = now + period_;  // late: skip the missed ticks
}

void BridgeCore::shutdown() noexcept {
  publish_zero(0, bridge_status::shutdown, false, transport_.now());
}

// ------------------------------------------------------------------------------ control ---

bool BridgeCore::gather_obstacles(std::int64_t utime, double t, std::uint32_t& bits) noexcept {
  const std::size_t n = config_.obstacles.size() + stream_obstacles_.size();
  if (stream_overflow_ || n > config_.params.max_obstacles) return false;
  obstacles_.resize(n);  // within the reserved capacity
  std::size_t ti = 0;
  for (std::size_t i = 0; i < config_.obstacles.size(); ++i) {
    const safetrack::Obstacle& c = config_.obstacles[i].obstacle;
    safetrack::Obstacle& o = obstacles_[i];
    o = c;
    if (config_.obstacles[i].tracked) {
      const Tracked& tr = tracked_[ti++];
      o.position = tr.filter.position_at(utime, kMaxExtrapolation);
      o.velocity = tr.filter.velocity();
      if (sat_sub(utime, tr.filter.utime()) > obstacle_timeout_us_) bits |= bridge_status::obstacle_stale;
    } else {
      o.position = c.position_at(t);
    }
  }
  const double age = clamped_age_s(utime, stream_utime_, kMaxExtrapolation);
  for (std::size_t j = 0; j < stream_obstacles_.size(); ++j) {
    safetrack::Obstacle& o = obstacles_[config_.obstacles.size() + j];
    o = stream_obstacles_[j];
    o.position += o.velocity * age;
  }
  return true;
}

void BridgeCore::control(Clock::time_point trigger) noexcept {
  namespace bs = bridge_status;
  const std::int64_t utime = pose_.utime;
  std::uint32_t bits = (resumed_ ? bs::resumed : 0u) | (resynced_ ? bs::resynced : 0u);
  if (multiple_sources()) bits |= bs::multiple_sources;

  for (const Tracked& tr : tracked_)
    if (!tr.filter.seen()) bits |= bs::waiting;
  const bool stream = config_.reference_source == ReferenceSource::stream;
  if (stream) {
    if (!reference_seen_)
      bits |= bs::waiting;
    else if (sat_abs(sat_sub(utime, reference_msg_.utime)) > reference_timeout_us_)
      bits |= bs::reference_stale;
  }
  if (bits & bs::zero_command) {
    if ((bits & bs::waiting) && !logged_waiting_) {
      logf("waiting for %s before starting", stream && !reference_seen_ ? "a reference sample" : "every tracked obstacle");
      logged_waiting_ = true;
    }
    publish_zero(0, bits, true, trigger);
    return;
  }

  const double t = started_ ? controller_time(utime) : config_.t0;
  if (started_ && t > config_.t_final && config_.after_t_final == AfterFinal::stop) {
    if (!logged_finished_) {
      logf("t = %.3f s is past t_final = %.3f s: zero commands (after_t_final = \"stop\")", t, config_.t_final);
      logged_finished_ = true;
    }
    publish_zero(0, bits | bs::finished, true, trigger);
    return;
  }

  if (stream) {
    const double age = clamped_age_s(utime, reference_msg_.utime, config_.reference_timeout);
    ref_.position = safetrack::Vec2(reference_msg_.position[0], reference_msg_.position[1]);
    ref_.velocity = safetrack::Vec2(reference_msg_.velocity[0], reference_msg_.velocity[1]);
    ref_.position += ref_.velocity * age;
  } else {
    ref_ = config_.reference.sample(t);
  }
  if (!gather_obstacles(utime, t, bits)) {
    publish_zero(safetrack::status::too_many_obstacles, bits, true, trigger);
    return;
  }
  const safetrack::Span<safetrack::Obstacle> obstacles(obstacles_.data(), obstacles_.size());

  const Clock::time_point c0 = transport_.now();
  const bool first_after_reset = need_reset_;
  if (need_reset_) {
    try {
      const safetrack::ResetReport rep = controller_.reset(t, pose_.pose, ref_, obstacles);
      if (!rep.in_safe_sets)
        logf("started with obstacle %d's h = %.4g < 0 (outside its safe set)", rep.first_unsafe, rep.min_h);
    } catch (const std::exception& e) {
      ++counters_.reset_failures;
      if (!logged_reset_failure_) {
        logf("controller.reset failed at pose (%.3f, %.3f, %.3f): %s; zero commands, retrying at every pose",
             pose_.pose.x, pose_.pose.y, pose_.pose.phi, e.what());
        logged_reset_failure_ = true;
      }
      publish_zero(0, bits | bs::reset_failed, true, trigger);
      return;
    } catch (...) {
      ++counters_.reset_failures;
      publish_zero(0, bits | bs::reset_failed, true, trigger);
      return;
    }
    if (!started_) {
      started_ = true;
      utime0_ = utime;
      logf("started: t0 = %.6f s at pose utime %lld (%.3f, %.3f, %.3f)", t,
           static_cast<long long>(utime), pose_.pose.x, pose_.pose.y, pose_.pose.phi);
    } else {
      logf("controller reset at t = %.3f s", t);
    }
    need_reset_ = false;
    pending_advance_ = false;
    logged_reset_failure_ = false;
    hold_estimate_ = 1.0 / config_.rate_hz;  // no interval measured yet
  } else if (pending_advance_ && t > t_last_) {
    controller_.advance(t - t_last_);
  }
  // The command acts until the next pose: its hold interval (the safe law's sampled-time
  // margin) is taken to be the last measured one, the configured period at a (re)start.
  // (at most the watchdog timeout: a longer gap zero-commands the robot anyway)
  if (t > t_last_ && !first_after_reset)
    hold_estimate_ = std::min(t - t_last_, config_.watchdog_timeout);
  controller_.set_hold_interval(hold_estimate_);
  const safetrack::Command c = controller_.evaluate(t, pose_.pose, ref_, obstacles);
  pending_advance_ = (c.status & safetrack::status::zero_command) == 0;
  t_last_ = t;

  double speeds[4] = {0, 0, 0, 0};
  double u = 0.0, w = 0.0;
  if (config_.wheel_type == WheelType::mecanum) {
    const auto wc = safetrack::wheel_command(config_.mecanum, c.u, c.w);
    std::copy(wc.speeds.begin(), wc.speeds.end(), speeds);
    u = wc.u;
    w = wc.w;
  } else if (config_.wheel_type == WheelType::differential) {
    const auto wc = safetrack::wheel_command(config_.differential, c.u, c.w);
    std::copy(wc.speeds.begin(), wc.speeds.end(), speeds);
    u = wc.u;
    w = wc.w;
  } else {
    u = c.u;
    w = c.w;
  }
  std::uint32_t st = c.status;
  if (!finite(speeds, 4) || !std::isfinite(u) || !std::isfinite(w)) {
    st |= safetrack::status::numerical_failure;
    std::fill(speeds, speeds + 4, 0.0);
    u = w = 0.0;
    pending_advance_ = false;
  }
  const std::int64_t compute_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(transport_.now() - c0).count();
  publish(st | (bits << kBridgeShift), u, w, speeds, true, trigger, true, compute_ns);
}

void BridgeCore::publish_zero(std::uint32_t controller_bits, std::uint32_t bridge_bits, bool from_pose,
                              Clock::time_point trigger) noexcept {
  const double zeros[4] = {0, 0, 0, 0};
  publish(controller_bits | (bridge_bits << kBridgeShift), 0.0, 0.0, zeros, from_pose, trigger, false, 0);
}

void BridgeCore::publish(std::uint32_t st, double u, double w, const double* speeds, bool from_pose,
                         Clock::time_point trigger, bool with_diagnostics, std::int64_t compute_ns) noexcept {
  const std::int64_t seq = counters_.commands + 1;
  cmd_.utime = have_pose_ ? pose_.utime : 0;
  cmd_.seq = seq;
  for (std::size_t i = 0; i < cmd_.wheel_speed.size(); ++i) cmd_.wheel_speed[i] = speeds[i];
  cmd_.u = u;
  cmd_.w = w;
  cmd_.status = static_cast<std::int32_t>(st);
  cmd_.publish_utime = transport_.wall_us();
  cmd_.valid_for_us = command_expiry_us_;
  const int n = cmd_.encode(cmd_buf_.data(), 0, static_cast<int>(cmd_buf_.size()));
  if (n > 0) transport_.publish(config_.channels.command, cmd_buf_.data(), static_cast<std::size_t>(n));
  counters_.commands = seq;
  resumed_ = false;
  resynced_ = false;
  const Clock::time_point done = transport_.now();

  safetrack_msgs::controller_status_t& s = status_;
  s.utime = cmd_.utime;
  s.seq = seq;
  // The step record, by its one column list (simulator.hpp): value expressions of the pose p,
  // the diagnostics d, the pose `seen` by the controller and the true errors `truth` (none
  // here: no sensor model, the controller sees the pose it is given).
  const safetrack::Pose p = have_pose_ ? pose_.pose : safetrack::Pose{};
  if (with_diagnostics) {
    const safetrack::Diagnostics& d = controller_.diagnostics();
    const safetrack::Pose& seen = p;
    const safetrack::TrackingErrors* truth = nullptr;
#define SAFETRACK_STATUS_COLUMN_(name, value, unit, doc) s.name = value;
    SAFETRACK_STEP_COLUMNS(SAFETRACK_STATUS_COLUMN_)
#undef SAFETRACK_STATUS_COLUMN_
    (void)truth;
    s.t = t_last_;
    const std::size_t no = std::min(d.n_obstacles, s.h.size());
    for (std::size_t k = 0; k < no; ++k) {
#define SAFETRACK_STATUS_OBSTACLE_COLUMN_(name, value, unit, doc) s.name[k] = value;
      SAFETRACK_OBSTACLE_COLUMNS(SAFETRACK_STATUS_OBSTACLE_COLUMN_)
#undef SAFETRACK_STATUS_OBSTACLE_COLUMN_
    }
    s.nobstacles = static_cast<std::int32_t>(no);
    s.p_d[0] = ref_.position.x();
    s.p_d[1] = ref_.position.y();
    s.v_d[0] = ref_.velocity.x();
    s.v_d[1] = ref_.velocity.y();
  } else {  // a bridge zero command: the time and the pose, the controller's fields 0
#define SAFETRACK_STATUS_ZERO_(name, value, unit, doc) s.name = 0.0;
    SAFETRACK_STEP_COLUMNS(SAFETRACK_STATUS_ZERO_)
#undef SAFETRACK_STATUS_ZERO_
    s.t = started_ && have_pose_ ? controller_time(pose_.utime) : 0.0;
    s.x = s.x_measured = p.x;
    s.y = s.y_measured = p.y;
    s.phi = s.phi_measured = p.phi;
    s.nobstacles = 0;
    s.p_d[0] = s.p_d[1] = s.v_d[0] = s.v_d[1] = 0.0;
  }
  s.u = u;
  s.w = w;
  s.status = cmd_.status;
  s.compute_us = (compute_ns + 500) / 1000;
  s.latency_us = from_pose ? to_us(done - trigger) : -1;
  s.pose_age_us = have_pose_ ? sat_sub(cmd_.publish_utime, pose_.utime) : -1;
  s.poses_received = counters_.poses_received;
  s.poses_rejected = counters_.poses_rejected;
  s.out_of_order = counters_.out_of_order;
  s.decode_errors = counters_.decode_errors;
  s.watchdog_trips = counters_.watchdog_trips;
  s.inputs_rejected = counters_.inputs_rejected;
  s.reset_failures = counters_.reset_failures;
  s.allocations = allocations();
  s.missed_frames = counters_.missed_frames;
  s.time_rejected = counters_.time_rejected;
  s.implausible = counters_.implausible;
  s.resyncs = counters_.resyncs;
  s.source_conflicts = counters_.source_conflicts;
  s.pose_source = static_cast<std::int8_t>(pose_source_);
  s.pose_publishers = static_cast<std::int8_t>(pose_sources_.flagged() ? 2 : (have_pose_ ? 1 : 0));
  const int m = s.encode(status_buf_.data(), 0, static_cast<int>(status_buf_.size()));
  if (m > 0) transport_.publish(config_.channels.status, status_buf_.data(), static_cast<std::size_t>(m));
}

}  // namespace safetrack_bridge
