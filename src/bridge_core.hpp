#pragma once
//! \file bridge_core.hpp
//! The transport-independent part of safetrack-bridge: input validation, obstacle velocity
//! estimation, the start / watchdog / restart state machine, the control step and the outgoing
//! messages. bridge_main.cpp connects it to LCM; the unit tests drive it with encoded packets
//! and a fake clock.
//!
//! Time. The controller's clock is the motion-capture clock: t = scenario.t0 + (utime - utime0)
//! * 1e-6 s, where utime is the robot pose's utime and utime0 that of the pose at which the
//! controller was first started; the configured reference is sampled at the same t, and fixed
//! obstacles sit at position + velocity * t. The bridge's own steady clock is used only for the
//! watchdog, the fixed-rate ticks, and the measured latencies.
//!
//! Start. The first valid robot pose, once every tracked obstacle has been seen and (for a
//! streamed reference) a reference sample is fresh, calls controller.reset(t = scenario.t0, ...).
//! If reset throws (an initial error outside its funnel, e1 below e1_min, ...) the reason is
//! logged, reset_failures is counted, a zero command with the reset_failed bit is published and
//! the next pose tries again (t0 is the utime of the pose at which reset succeeds).
//!
//! Step. mode = on_pose: one step per accepted robot pose, at its utime. mode = fixed_rate: one
//! step per tick of rate_hz on the latest accepted pose (t = its utime; a pose used twice gives
//! the same command). Each step first advances eta over the interval since the previous step
//! with the previous step's (frozen) gains -- Controller::advance, the exact zero-order-hold
//! solution over the measured interval -- then evaluates the command at t.
//!
//! Watchdog. No accepted robot pose for longer than watchdog_timeout (steady clock, from the
//! receipt of the last one) trips it: a zero command at once, then zero commands at rate_hz, the
//! watchdog bit, watchdog_trips + 1. The next accepted pose clears it: restart = "resume" steps
//! on with eta and the funnel clock running (eta is advanced over the whole gap); restart =
//! "reset" calls controller.reset at that pose (funnels restart from rho_0; t keeps running).
//! Before the first pose zero commands are also published at rate_hz (waiting bit).
//!
//! Bad input is counted and ignored, never applied: a packet that fails to decode
//! (decode_errors); a robot sample with valid = false, a non-finite field, | |q| - 1 | above the
//! tolerance or a degenerate yaw (poses_rejected); a robot utime not after the last accepted one
//! (out_of_order); and any rejected obstacle body, obstacle set or reference sample
//! (inputs_rejected). Every command is finite (the controller guarantees it for finite input;
//! the bridge checks once more and publishes zero otherwise).
//!
//! Hardening (bridge_input.hpp). Every input stream passes an InputGate: its utime must lie
//! within lcm.time_window of the last accepted utime advanced by the steady clock (else
//! time_rejected), and a robot pose may not jump faster than lcm.max_speed, a tracked obstacle
//! or the reference faster than lcm.max_input_speed (else implausible). lcm.resync_after
//! consecutive, mutually consistent rejections are adopted (resyncs): a clock step shifts
//! utime0 by the step, so that the controller time runs on continuously with the bridge's
//! clock; a robot pose that moved further than max_speed allows is adopted with a
//! controller.reset at it (zero commands with reset_failed when the error is outside the
//! funnel). Positions outside lcm.arena, obstacle radii / margins above lcm.max_obstacle_size
//! and velocities above max_input_speed are never adopted (implausible). Gaps in the robot's
//! seq are counted (missed_frames). A SourceMonitor per input channel detects a second
//! publisher (interleaved seq / utime streams): zero commands (multiple_sources) until one
//! source remains. All utime arithmetic saturates; extrapolation ages are clamped to the
//! stream's timeout. Every wheel command carries publish_utime (wall clock) and valid_for_us
//! (lcm.command_expiry): the receiver stops on its own when it expires.

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "bridge_config.hpp"
#include "bridge_input.hpp"
#include "bridge_wire.hpp"
#include "safetrack/controller.hpp"
#include "safetrack_msgs/controller_status_t.hpp"  // lcm-gen'd (build tree)
#include "safetrack_msgs/wheel_command_t.hpp"

namespace safetrack_bridge {

//! Bits of the bridge, sent shifted left by kBridgeShift in the status fields (the controller's
//! bits of safetrack/status.hpp occupy the low 16 bits).
namespace bridge_status {
inline constexpr std::uint32_t waiting = 1u << 0;          //!< not started: no pose yet, a tracked obstacle never seen, or no reference sample
inline constexpr std::uint32_t watchdog = 1u << 1;         //!< no valid robot pose within watchdog_timeout: zero command
inline constexpr std::uint32_t reset_failed = 1u << 2;     //!< controller.reset threw at this pose: zero command, retried at the next
inline constexpr std::uint32_t obstacle_stale = 1u << 3;   //!< a tracked obstacle not seen for obstacle_timeout (extrapolated)
inline constexpr std::uint32_t reference_stale = 1u << 4;  //!< streamed reference older than reference_timeout: zero command
inline constexpr std::uint32_t finished = 1u << 5;         //!< t > t_final with after_t_final = "stop": zero command
inline constexpr std::uint32_t shutdown = 1u << 6;         //!< the final zero command (SIGINT / SIGTERM / --duration)
inline constexpr std::uint32_t resumed = 1u << 7;          //!< the first command after a watchdog trip
inline constexpr std::uint32_t multiple_sources = 1u << 8; //!< a second publisher on an input channel: zero command
inline constexpr std::uint32_t resynced = 1u << 9;         //!< the first command after an input resync (clock step, ...)
//! Bits after which the command is zero.
inline constexpr std::uint32_t zero_command =
    waiting | watchdog | reset_failed | reference_stale | finished | shutdown | multiple_sources;
}  // namespace bridge_status
inline constexpr int kBridgeShift = 16;
// The same bits are published as constants of the message type (lcm_types/wheel_command_t.lcm),
// for the robot's firmware and for Python; they must agree.
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_WAITING ==
              static_cast<std::int32_t>(bridge_status::waiting << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_WATCHDOG ==
              static_cast<std::int32_t>(bridge_status::watchdog << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_RESET_FAILED ==
              static_cast<std::int32_t>(bridge_status::reset_failed << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_OBSTACLE_STALE ==
              static_cast<std::int32_t>(bridge_status::obstacle_stale << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_REFERENCE_STALE ==
              static_cast<std::int32_t>(bridge_status::reference_stale << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_FINISHED ==
              static_cast<std::int32_t>(bridge_status::finished << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_SHUTDOWN ==
              static_cast<std::int32_t>(bridge_status::shutdown << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_RESUMED ==
              static_cast<std::int32_t>(bridge_status::resumed << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_MULTIPLE_SOURCES ==
              static_cast<std::int32_t>(bridge_status::multiple_sources << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::BRIDGE_RESYNCED ==
              static_cast<std::int32_t>(bridge_status::resynced << kBridgeShift));
static_assert(safetrack_msgs::wheel_command_t::ZERO_COMMAND_BITS ==
              static_cast<std::int32_t>(bridge_status::zero_command << kBridgeShift));

//! Yaw [rad] of a quaternion (w, x, y, z): atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2), which
//! equals atan2(2 (w z + x y), 1 - 2 (y^2 + z^2)) for a unit quaternion and does not depend on
//! its norm. False (yaw untouched) when the yaw is undefined (body axis vertical) or q is not
//! finite.
bool quaternion_yaw(const double q[4], double& yaw) noexcept;

enum class SampleCheck { ok, invalid_flag, non_finite, non_unit_quaternion, degenerate_yaw };
//! Validation of a robot sample (with its yaw on success).
SampleCheck check_robot_sample(const wire::BodySample& s, double quaternion_tolerance,
                               double& yaw) noexcept;

//! Velocity estimate of a mocap-tracked obstacle: a first-order low-pass (time constant tau) on
//! the finite differences of successive positions, discretised exactly for the actual interval:
//!   v_k = v_{k-1} + (1 - exp(-dt_k / tau)) ((p_k - p_{k-1}) / dt_k - v_{k-1}).
//! The first sample gives v = 0, the second initialises v with its finite difference (no start-up
//! lag); tau = 0 uses the raw finite differences. The position used is the latest measured one
//! (no lag); between samples the centre is extrapolated at the estimated velocity.
class VelocityFilter {
 public:
  explicit VelocityFilter(double tau = 0.1) : tau_(tau) {}
  //! Feed a sample; utime must increase (the caller rejects the others).
  void update(std::int64_t utime, const safetrack::Vec2& p) noexcept;
  bool seen() const noexcept { return n_ > 0; }
  std::int64_t utime() const noexcept { return utime_; }
  const safetrack::Vec2& position() const noexcept { return p_; }
  const safetrack::Vec2& velocity() const noexcept { return v_; }
  //! Centre at `utime` (constant-velocity extrapolation from the last sample).
  safetrack::Vec2 position_at(std::int64_t utime) const noexcept {
    return p_ + v_ * (static_cast<double>(sat_sub(utime, utime_)) * 1e-6);
  }
  //! Same, with the extrapolation interval clamped to [-limit_s, limit_s].
  safetrack::Vec2 position_at(std::int64_t utime, double limit_s) const noexcept {
    return p_ + v_ * clamped_age_s(utime, utime_, limit_s);
  }

 private:
  double tau_;
  int n_ = 0;
  std::int64_t utime_ = 0;
  safetrack::Vec2 p_ = safetrack::Vec2::Zero();
  safetrack::Vec2 v_ = safetrack::Vec2::Zero();
};

struct Counters {
  std::int64_t poses_received = 0;   //!< robot samples received (accepted or not)
  std::int64_t poses_rejected = 0;   //!< robot samples: valid = false, non-finite, non-unit q
  std::int64_t out_of_order = 0;     //!< robot samples with a utime not after the last accepted
  std::int64_t decode_errors = 0;    //!< packets on any input channel that failed to decode
  std::int64_t watchdog_trips = 0;
  std::int64_t inputs_rejected = 0;  //!< obstacle bodies, obstacle sets, reference samples
  std::int64_t reset_failures = 0;
  std::int64_t commands = 0;         //!< wheel commands published
  std::int64_t missed_frames = 0;    //!< gaps in the robot body's seq
  std::int64_t time_rejected = 0;    //!< inputs outside the time window
  std::int64_t implausible = 0;      //!< inputs rejected as physically implausible
  std::int64_t resyncs = 0;          //!< time bases / positions adopted after consistent rejections
  std::int64_t source_conflicts = 0; //!< second publishers detected
};

//! Which channel the robot poses come from (controller_status_t.pose_source).
enum class PoseSource : std::int8_t { none = 0, mocap_frame = 1, mocap_pose = 2 };

//! What the core needs from its environment.
class Transport {
 public:
  virtual ~Transport() = default;
  virtual void publish(const std::string& channel, const std::uint8_t* data, std::size_t size) noexcept = 0;
  virtual Clock::time_point now() noexcept { return Clock::now(); }
  //! Wall clock [us since the epoch] (for the pose age).
  virtual std::int64_t wall_us() noexcept;
  //! A line for the operator (state changes only; never on every step).
  virtual void log(const char* line) noexcept;
};

class BridgeCore {
 public:
  //! Allocates everything the loop needs. Throws std::invalid_argument for parameters the
  //! controller rejects (parse_config has validated them already).
  BridgeCore(const BridgeConfig& config, Transport& transport);

  //! Start the timers at `now` (and publish the first zero command).
  void start(Clock::time_point now) noexcept;

  // Input packets, with the steady time at which they were received.
  void on_mocap_frame(const void* data, std::size_t size, Clock::time_point received) noexcept;
  void on_mocap_pose(const void* data, std::size_t size, Clock::time_point received) noexcept;
  void on_obstacle_set(const void* data, std::size_t size, Clock::time_point received) noexcept;
  void on_reference(const void* data, std::size_t size, Clock::time_point received) noexcept;

  //! When on_timer must next run (watchdog deadline, fixed-rate or zero-command tick).
  Clock::time_point next_deadline() const noexcept;
  //! When the next robot pose is due: the last accepted pose's arrival plus the last interval
  //! between two accepted poses (steady clock); time_point::max() when unknown (fewer than two
  //! poses, a gap longer than the watchdog, a trip). The loop's busy-poll window is centred on it.
  Clock::time_point next_pose_due() const noexcept;
  //! The last interval between two accepted robot poses (steady clock; zero when unknown).
  Clock::duration pose_interval() const noexcept { return pose_interval_; }
  void on_timer(Clock::time_point now) noexcept;

  //! Publish the final zero command (shutdown bit) and its status.
  void shutdown() noexcept;
  //! Whether a second publisher is currently detected on an input channel.
  bool multiple_sources() const noexcept;

  const Counters& counters() const noexcept { return counters_; }
  const safetrack::Controller& controller() const noexcept { return controller_; }
  const safetrack_msgs::wheel_command_t& last_command() const noexcept { return cmd_; }
  const safetrack_msgs::controller_status_t& last_status() const noexcept { return status_; }
  bool running() const noexcept { return started_ && have_pose_ && !tripped_; }
  bool tripped() const noexcept { return tripped_; }
  bool started() const noexcept { return started_; }
  //! Controller time of the last step [s].
  double time() const noexcept { return t_last_; }
  //! Heap allocations counted on this thread since start() or the last
  //! reset_allocation_baseline() (-1 when not measurable).
  std::int64_t allocations() const noexcept;
  void reset_allocation_baseline() noexcept;

 private:
  struct Tracked {
    std::size_t index;  //!< in config_.obstacles
    std::string body;
    VelocityFilter filter;
    InputGate gate;
  };
  struct RobotPose {
    std::int64_t utime = 0;
    safetrack::Pose pose;
    Clock::time_point received{};
  };

  void on_body(const wire::BodySample& b, std::int64_t frame_utime, std::int64_t frame_seq,
               PoseSource source, Clock::time_point received) noexcept;
  void on_robot(const wire::BodySample& b, std::int64_t utime, std::int64_t seq, PoseSource source,
                Clock::time_point received) noexcept;
  bool in_arena(double x, double y) const noexcept;
  //! Count a gate verdict (old -> `old_counter`); true when the sample is to be applied.
  bool gate_passed(InputGate::Verdict v, std::int64_t& old_counter, const char* what) noexcept;
  void control(Clock::time_point trigger) noexcept;
  //! Fill obstacles_ for the pose at `utime`; false when too many.
  bool gather_obstacles(std::int64_t utime, double t, std::uint32_t& bridge_bits) noexcept;
  void publish_zero(std::uint32_t controller_bits, std::uint32_t bridge_bits, bool from_pose,
                    Clock::time_point trigger) noexcept;
  void publish(std::uint32_t status, double u, double w, const double* speeds,
               bool from_pose, Clock::time_point trigger, bool with_diagnostics,
               std::int64_t compute_ns) noexcept;
  double controller_time(std::int64_t utime) const noexcept;
  void logf(const char* fmt, ...) noexcept __attribute__((format(printf, 2, 3)));

  const BridgeConfig& config_;
  Transport& transport_;
  safetrack::Controller controller_;
  Clock::duration period_;
  Clock::duration watchdog_;
  std::int64_t reference_timeout_us_;
  std::int64_t obstacle_timeout_us_;
  std::int64_t command_expiry_us_;
  GateSettings robot_gate_, input_gate_;
  std::int64_t hash_frame_, hash_pose_, hash_obstacles_, hash_reference_;

  // Inputs.
  std::vector<wire::BodySample> bodies_;       //!< decode scratch (max_bodies)
  std::vector<wire::ObstacleSample> set_scratch_;
  std::vector<Tracked> tracked_;
  std::vector<safetrack::Obstacle> stream_obstacles_;
  std::int64_t stream_utime_ = 0;
  bool stream_seen_ = false;
  bool stream_overflow_ = false;
  wire::ReferenceSampleMsg reference_msg_;
  bool reference_seen_ = false;
  RobotPose pose_;
  bool have_pose_ = false;
  InputGate pose_gate_, set_gate_, reference_gate_;
  SourceMonitor pose_sources_, set_sources_, reference_sources_;
  std::int64_t last_seq_ = 0;
  PoseSource pose_source_ = PoseSource::none;
  bool resynced_ = false;

  // Controller state.
  std::vector<safetrack::Obstacle> obstacles_;  //!< the step's obstacles (capacity max_obstacles)
  bool started_ = false;       //!< utime0 fixed
  bool need_reset_ = true;
  bool pending_advance_ = false;
  double hold_estimate_ = 0.01;  //!< [s] the hold interval given to the controller (set at reset)
  bool tripped_ = false;
  bool resumed_ = false;
  bool logged_reset_failure_ = false;
  bool logged_finished_ = false;
  bool logged_waiting_ = false;
  std::int64_t utime0_ = 0;
  double t_last_ = 0.0;
  safetrack::ReferenceSample ref_;
  Clock::time_point next_tick_{};
  Clock::time_point last_valid_{};
  Clock::duration pose_interval_{};  //!< last interval between two accepted poses (0: unknown)
  std::int64_t alloc_base_ = 0;

  // Outgoing messages and their encode buffers (sized once).
  safetrack_msgs::wheel_command_t cmd_;
  safetrack_msgs::controller_status_t status_;
  std::vector<std::uint8_t> cmd_buf_, status_buf_;
  Counters counters_;
  char line_[512];
};

}  // namespace safetrack_bridge
