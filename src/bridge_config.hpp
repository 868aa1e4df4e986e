#pragma once
//! \file bridge_config.hpp
//! Configuration of safetrack-bridge: one scenario TOML file (the schema of
//! python/safetrack/data/*.toml, documented in paper.toml) plus the bridge's own reserved
//! [lcm] table, and command-line overrides. The scenario part is read (and, for --print-config,
//! written) by the project's one scenario-file parser, safetrack/io/scenario_file.hpp, the same
//! one safetrack.scenarios uses: the same files are accepted, with the same messages.
//!
//! The bridge reads [scenario] (t0, t_final, dt), [reference], [robot] (name = the robot's mocap
//! rigid body; wheels: without [robot.wheels] the commands carry the body u, w only), [[obstacles]], [controller] and [presets.<name>]; robot.initial_pose is
//! checked (every preset must be able to start there, as in Python) but not used (the pose
//! comes from motion capture). Its own settings are in [lcm]:
//!
//!   [lcm]
//!   url                = ""          LCM provider URL ("" = LCM's default / $LCM_DEFAULT_URL)
//!   robot_body         = robot.name, else "robot"   mocap rigid-body name of the robot
//!   tracked_obstacles  = []          names of [[obstacles]] whose centre comes from the mocap
//!                                    body of that name (their velocity is estimated; the file's
//!                                    position/velocity are not used); the others are fixed
//!   mode               = "on_pose"   a control step per new robot pose, or "fixed_rate"
//!   rate_hz            = 1 / scenario.dt   fixed-rate step rate, and the rate of the zero
//!                                    commands published while not controlling
//!   watchdog_timeout   = 0.05        [s] no valid robot pose for longer -> zero commands
//!   preset             = ""          "" = "safe" (io::kDefaultPreset) if the file has it, else
//!                                    "paper" ([controller])
//!   method             = ""          overrides the preset's method when not empty
//!   reference_source   = "config"    [reference] of the file, or "stream" (reference_t samples)
//!   reference_timeout  = 0.5         [s] stream only: a sample older than this -> zero command
//!   restart            = "resume"    after a watchdog trip: "resume" (eta and the funnel
//!                                    clock continue) or "reset" (controller.reset at the first
//!                                    pose back, funnels restart from rho_0)
//!   after_t_final      = "stop"      past scenario.t_final: "stop" (zero commands) or "continue"
//!   velocity_time_constant = 0.1     [s] low-pass of the tracked obstacles' velocity estimate
//!   obstacle_timeout   = 0.5         [s] a tracked obstacle not seen for longer is "stale"
//!   quaternion_tolerance = 1e-3      reject a pose with | |q| - 1 | above this
//!   max_bodies         = 64          capacity of a mocap frame (more bodies: decode error)
//!   channel_prefix     = ""          prepended to every channel name (one prefix per robot on a
//!                                    shared network, e.g. "R1_": R1_MOCAP, R1_WHEEL_COMMAND, ...)
//!   command_expiry     = 3 / rate_hz [s] wheel_command_t.valid_for_us: the robot must stop on
//!                                    its own when no newer command arrives within it
//!   time_window        = 0.2         [s] accept an input's utime only within this of the last
//!                                    accepted utime advanced by the bridge's steady clock
//!   resync_after       = 4           consecutive, mutually consistent rejected inputs after
//!                                    which the bridge adopts their time base / position (a
//!                                    mocap restart, a clock step, a robot carried elsewhere)
//!   max_speed          = 2 u_max, else 5   [m/s] robot poses jumping faster are rejected
//!   jump_tolerance     = 0.05        [m] added to max_speed x dt (mocap noise)
//!   max_input_speed    = 10          [m/s] bound on obstacle / reference velocities and jumps
//!   arena              = [-100, 100, -100, 100]   [m] xmin, xmax, ymin, ymax: positions
//!                                    (robot, obstacles, reference) outside are rejected
//!   max_obstacle_size  = 10          [m] bound on a streamed obstacle's radius and margin
//!   spin_window        = 0.0005      [s] busy-poll (no sleep) from spin_window / 2 before the
//!                                    next robot pose is due (the last accepted pose's arrival
//!                                    plus the last interval between two) until spin_window / 2
//!                                    after: the pose then finds the bridge awake and its cache
//!                                    warm (a sleeping process takes longer to wake and to
//!                                    compute, above all at low rates); at most a tenth of
//!                                    the pose period, so the CPU cost is at most 10 % (6 % at
//!                                    120 Hz); 0 = never spin
//!
//! Ranges: rate_hz [1, 10000], watchdog_timeout [0.001, 10], command_expiry [0.001, 10],
//! reference_timeout and obstacle_timeout [0.001, 60], time_window [0.001, 60], resync_after
//! [2, 1000], spin_window [0, 0.05]; a value outside is a ConfigError naming the key, the value and the range.
//!   [lcm.channels]     mocap_frame = "MOCAP", mocap_pose = "MOCAP_POSE",
//!                      obstacles = "OBSTACLES", reference = "REFERENCE",
//!                      command = "WHEEL_COMMAND", status = "CONTROLLER_STATUS"
//!                      ("" disables a subscription; command and status are required)
//!
//! Unknown keys are errors; every error (ConfigError) names the file and the full key path.

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "safetrack/controller.hpp"
#include "safetrack/obstacle.hpp"
#include "safetrack/params.hpp"
#include "safetrack/trajectory.hpp"
#include "safetrack/wheels.hpp"

namespace safetrack_bridge {

//! A bad configuration; what() is "<file>: <key path>: <message>".
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& source, const std::string& key, const std::string& message)
      : std::runtime_error(source + ": " + (key.empty() ? "" : key + ": ") + message),
        key_(key) {}
  const std::string& key() const noexcept { return key_; }

 private:
  std::string key_;
};

enum class Mode { on_pose, fixed_rate };
enum class ReferenceSource { config, stream };
enum class Restart { resume, reset };
enum class AfterFinal { stop, continue_ };
//! none: no [robot.wheels]; the commands carry the body (u, w) only (nwheels = 0).
enum class WheelType { none, mecanum, differential };

const char* name(Mode m) noexcept;
const char* name(ReferenceSource s) noexcept;
const char* name(Restart r) noexcept;
const char* name(AfterFinal a) noexcept;
const char* name(WheelType w) noexcept;

struct Channels {
  std::string mocap_frame = "MOCAP";        //!< safetrack_msgs.mocap_frame_t
  std::string mocap_pose = "MOCAP_POSE";    //!< safetrack_msgs.mocap_pose_t (one body per message)
  std::string obstacles = "OBSTACLES";      //!< safetrack_msgs.obstacle_set_t (untracked obstacles)
  std::string reference = "REFERENCE";      //!< safetrack_msgs.reference_t (reference_source=stream)
  std::string command = "WHEEL_COMMAND";    //!< published safetrack_msgs.wheel_command_t
  std::string status = "CONTROLLER_STATUS"; //!< published safetrack_msgs.controller_status_t
};

struct ObstacleConfig {
  std::string name;             //!< "" when the file gives none
  safetrack::Obstacle obstacle; //!< centre at t = 0 and velocity (fixed obstacles), geometry
  bool tracked = false;         //!< centre from the mocap body `name`
};

struct BridgeConfig {
  std::string source;  //!< the file read

  // [scenario]
  std::string scenario_name;
  std::string description;
  double t0 = 0.0;
  double t_final = 0.0;
  double dt = 0.0;

  // [reference]
  safetrack::Trajectory reference;
  std::string reference_type;  //!< sinusoid | line | circle | lemniscate | sampled

  // [robot]
  std::string robot_name;                  //!< robot.name as given ("" when absent)
  std::optional<std::array<double, 3>> initial_pose;
  WheelType wheel_type = WheelType::none;
  safetrack::MecanumWheels mecanum;
  safetrack::DifferentialWheels differential;

  std::vector<ObstacleConfig> obstacles;

  // [controller] + [presets.<preset>] + method override: the effective parameters.
  std::vector<std::string> presets;  //!< every preset of the file, "paper" first
  safetrack::ControllerParams params;

  // [lcm]
  std::string url;
  std::string robot_body = "robot";
  Mode mode = Mode::on_pose;
  double rate_hz = 100.0;
  double watchdog_timeout = 0.05;
  //! "" (the default) = io::kDefaultPreset ("safe") when the file defines it, else "paper"
  //! ([controller]): the same default preset as safetrack simulate, hil and campaign.
  std::string preset;
  std::string method;  //!< "" = the preset's
  ReferenceSource reference_source = ReferenceSource::config;
  double reference_timeout = 0.5;
  Restart restart = Restart::resume;
  AfterFinal after_t_final = AfterFinal::stop;
  double velocity_time_constant = 0.1;
  double obstacle_timeout = 0.5;
  double quaternion_tolerance = 1e-3;
  int max_bodies = 64;
  std::string channel_prefix;     //!< already applied to `channels`
  double command_expiry = 0.0;    //!< [s]; 0 in the file = 3 / rate_hz (resolved by parse_config)
  double time_window = 0.2;       //!< [s]
  int resync_after = 4;
  double max_speed = 0.0;         //!< [m/s]; 0 in the file = 2 u_max, else 5 (resolved)
  double jump_tolerance = 0.05;   //!< [m]
  double max_input_speed = 10.0;  //!< [m/s]
  std::array<double, 4> arena{{-100.0, 100.0, -100.0, 100.0}};  //!< xmin, xmax, ymin, ymax [m]
  double max_obstacle_size = 10.0;  //!< [m]
  double spin_window = 0.0005;      //!< [s] busy-poll window around the next pose (0: never)
  Channels channels;

  std::size_t wheel_count() const {
    return wheel_type == WheelType::mecanum ? 4 : wheel_type == WheelType::differential ? 2 : 0;
  }
  std::size_t tracked_count() const;
};

//! Command-line overrides (applied after the file; same validation).
struct Overrides {
  std::optional<std::string> lcm_url;
  std::optional<std::string> preset;
  std::optional<std::string> method;
  std::optional<std::string> mode;
  std::optional<double> rate_hz;
  std::optional<double> watchdog_timeout;
  std::optional<std::string> channel_prefix;
  std::optional<double> time_window;
  std::optional<double> spin_window;
};

//! Parse TOML text; `source` names it in error messages. Throws ConfigError.
BridgeConfig parse_config(std::string_view text, const std::string& source,
                          const Overrides& overrides = {});
//! Read and parse a file. Throws ConfigError (also for an unreadable file).
BridgeConfig load_config(const std::string& path, const Overrides& overrides = {});
//! The effective configuration as TOML (loadable again by parse_config and by
//! safetrack.scenarios; the selected preset is merged into [controller]).
std::string to_toml(const BridgeConfig& config);

}  // namespace safetrack_bridge
