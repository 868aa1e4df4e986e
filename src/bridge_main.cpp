// safetrack-bridge: motion-capture poses in, wheel commands out, over LCM.
//
// One thread: a poll() loop over LCM's file descriptor and a self-pipe written by the handler of
// SIGINT, SIGTERM, SIGHUP, SIGQUIT and SIGPIPE (each ends the loop with a final zero command), with a timeout up to the core's next deadline (watchdog, fixed-rate tick,
// zero-command tick). Every subscription is raw (lcm::ReceiveBuffer) and decoded by the core's
// bounds-checked decoders, so a malformed packet is counted, never fatal. See bridge_core.hpp
// for the semantics and bridge_config.hpp for the configuration.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "alloc_counter.hpp"
#include "bridge_config.hpp"
#include "bridge_core.hpp"
#include "safetrack/version.hpp"

namespace sb = safetrack_bridge;

namespace {

constexpr int kExitUsage = 2;

//! --config NAME (no '/', no .toml) names a shipped scenario: the package's data directory next
//! to this executable in an installed environment (SAFETRACK_REL_PLATLIB: site-packages relative
//! to the scripts directory), else the source tree's (a build tree). Anything else is a path.
std::string resolve_config(const std::string& arg) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool is_name = arg.find('/') == std::string::npos &&
                       !(arg.size() >= 5 && arg.compare(arg.size() - 5, 5, ".toml") == 0);
  if (!is_name || fs::exists(arg, ec)) return arg;
  std::vector<fs::path> dirs;
#ifdef SAFETRACK_REL_PLATLIB
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) dirs.push_back(exe.parent_path() / SAFETRACK_REL_PLATLIB / "safetrack" / "data");
#endif
#ifdef SAFETRACK_SOURCE_DATA_DIR
  dirs.emplace_back(SAFETRACK_SOURCE_DATA_DIR);
#endif
  for (const fs::path& d : dirs) {
    const fs::path f = d / (arg + ".toml");
    if (fs::is_regular_file(f, ec)) return f.lexically_normal().string();
  }
  return arg;  // load_config reports it, naming the argument
}

const char* const kUsage =
    "usage: safetrack-bridge --config FILE [options]\n"
    "\n"
    "Runs the safetrack controller on motion-capture poses received over LCM and publishes\n"
    "wheel commands and controller telemetry. Configured by a scenario TOML file (the schema of\n"
    "python/safetrack/data/*.toml) with the bridge's settings in its [lcm] table.\n"
    "\n"
    "options:\n"
    "  --config FILE      scenario TOML file, or the name of a shipped one (paper,\n"
    "                     experiment); required\n"
    "  --lcm-url URL      LCM provider, e.g. udpm://239.255.76.67:7667?ttl=0 (overrides lcm.url)\n"
    "  --preset NAME      controller preset: paper ([controller]) or a [presets.NAME] table\n"
    "  --method NAME      proposed | inflexible | no_filter (overrides the preset's method)\n"
    "  --mode MODE        on_pose (a step per robot pose) | fixed_rate (a step per tick)\n"
    "  --rate HZ          fixed-rate / zero-command rate (overrides lcm.rate_hz)\n"
    "  --watchdog S       watchdog timeout in seconds (overrides lcm.watchdog_timeout)\n"
    "  --time-window S    input time window in seconds (overrides lcm.time_window)\n"
    "  --spin-window S    busy-poll window around the next pose in seconds, 0 = never\n"
    "                     (overrides lcm.spin_window)\n"
    "  --channel-prefix P prepended to every channel name (overrides lcm.channel_prefix)\n"
    "  --duration S       exit (with a final zero command, status 0) after S seconds\n"
    "  --print-config     print the effective configuration as TOML and exit\n"
    "  --quiet            no log lines on stderr\n"
    "  --version          print the version and exit\n"
    "  -h, --help         this help\n"
    "\n"
    "SIGINT / SIGTERM publish a zero command and exit with status 0; SIGHUP (a closed terminal or\n"
    "ssh session), SIGQUIT and SIGPIPE publish a zero command and exit with 128 + the signal.\n"
    "Every command carries publish_utime and valid_for_us (lcm.command_expiry): the robot must\n"
    "stop on its own when it expires (SIGKILL, a lost network). Exit status 2: a usage or\n"
    "configuration error (the message names the key); 1: LCM could not be initialised.\n"
    "\n"
    "LCM multicast has no authentication: anyone on the network segment can publish poses. The\n"
    "default URL is udpm://239.255.76.67:7667?ttl=0 (never leaves this host); see the README.\n";

[[noreturn]] void usage_error(const std::string& msg) {
  std::fprintf(stderr, "safetrack-bridge: %s\nTry 'safetrack-bridge --help'.\n", msg.c_str());
  std::exit(kExitUsage);
}

double parse_number(const std::string& opt, const std::string& text, bool allow_zero = false) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || errno != 0 || end == text.c_str() || *end != '\0' || !std::isfinite(v) ||
      v < 0.0 || (!allow_zero && v == 0.0))
    usage_error(opt + ": \"" + text + "\" is not a positive number");
  return v;
}

struct Options {
  std::string config;
  sb::Overrides overrides;
  std::optional<double> duration;
  bool print_config = false;
  bool quiet = false;
};

Options parse_args(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    std::optional<std::string> inline_value;
    if (arg.rfind("--", 0) == 0) {
      const auto eq = arg.find('=');
      if (eq != std::string::npos) {
        inline_value = arg.substr(eq + 1);
        arg = arg.substr(0, eq);
      }
    }
    auto value = [&]() -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= argc) usage_error(arg + ": missing value");
      return argv[++i];
    };
    auto flag = [&]() {
      if (inline_value) usage_error(arg + ": takes no value");
    };
    if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (arg == "--version") {
      std::printf("safetrack-bridge %s\n", SAFETRACK_VERSION_STRING);
      std::exit(0);
    } else if (arg == "--config") {
      o.config = value();
    } else if (arg == "--lcm-url") {
      o.overrides.lcm_url = value();
    } else if (arg == "--preset") {
      o.overrides.preset = value();
    } else if (arg == "--method") {
      o.overrides.method = value();
    } else if (arg == "--mode") {
      o.overrides.mode = value();
    } else if (arg == "--rate") {
      o.overrides.rate_hz = parse_number(arg, value());
    } else if (arg == "--watchdog") {
      o.overrides.watchdog_timeout = parse_number(arg, value());
    } else if (arg == "--time-window") {
      o.overrides.time_window = parse_number(arg, value());
    } else if (arg == "--spin-window") {
      o.overrides.spin_window = parse_number(arg, value(), true);
    } else if (arg == "--channel-prefix") {
      o.overrides.channel_prefix = value();
    } else if (arg == "--duration") {
      o.duration = parse_number(arg, value(), true);
    } else if (arg == "--print-config") {
      flag();
      o.print_config = true;
    } else if (arg == "--quiet") {
      flag();
      o.quiet = true;
    } else {
      usage_error("unknown argument \"" + arg + "\"");
    }
  }
  if (o.config.empty()) usage_error("--config FILE is required");
  return o;
}

// ----------------------------------------------------------------------- signal handling ---

int g_signal_pipe[2] = {-1, -1};
volatile sig_atomic_t g_signal = 0;
//! Every catchable way of being told to stop; SIGKILL cannot be caught (the command expiry covers it).
constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGPIPE};

extern "C" void on_signal(int sig) {
  const int saved = errno;
  g_signal = sig;
  const char c = static_cast<char>(sig);
  ssize_t r = write(g_signal_pipe[1], &c, 1);  // non-blocking; a full pipe is already signalled
  (void)r;
  errno = saved;
}

bool install_signals() {
  if (pipe(g_signal_pipe) != 0) return false;
  for (int fd : g_signal_pipe) {
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    fcntl(fd, F_SETFD, FD_CLOEXEC);
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;
  for (int sig : kStopSignals)
    if (sigaction(sig, &sa, nullptr) != 0) return false;
  return true;
}

const char* signal_name(int sig) {
  switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    case SIGQUIT: return "SIGQUIT";
    case SIGPIPE: return "SIGPIPE";
    default: return "signal";
  }
}

//! The URL to open: the configured one, else $LCM_DEFAULT_URL, else LCM's default group with
//! ttl=0 spelled out (the packets never leave this host).
std::string effective_url(const std::string& configured) {
  if (!configured.empty()) return configured;
  const char* env = std::getenv("LCM_DEFAULT_URL");
  if (env != nullptr && *env != '\0') return env;
  return "udpm://239.255.76.67:7667?ttl=0";
}

//! The ttl of a udpm URL (0 when absent, as in LCM).
long url_ttl(const std::string& url) {
  if (url.rfind("udpm://", 0) != 0) return 0;
  const auto q = url.find("ttl=");
  if (q == std::string::npos) return 0;
  return std::strtol(url.c_str() + q + 4, nullptr, 10);
}

// ---------------------------------------------------------------------------- transport ---

class LcmTransport final : public sb::Transport {
 public:
  LcmTransport(lcm::LCM& lcm, bool quiet) : lcm_(lcm), quiet_(quiet) {}
  void publish(const std::string& channel, const std::uint8_t* data, std::size_t size) noexcept override {
    if (lcm_.publish(channel, data, static_cast<unsigned int>(size)) != 0) ++publish_errors;
  }
  void log(const char* line) noexcept override {
    if (!quiet_) sb::Transport::log(line);
  }
  long publish_errors = 0;

 private:
  lcm::LCM& lcm_;
  bool quiet_;
};

timespec to_timespec(sb::Clock::duration d) {
  if (d < sb::Clock::duration::zero()) d = sb::Clock::duration::zero();
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(d).count();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  return ts;
}

}  // namespace

// LCM subscription targets (named namespace: LCM's handler templates are instantiated on it).
namespace safetrack_bridge_main {
struct Handlers {
  sb::BridgeCore* core;
  //! The packet's arrival on the gate's steady clock (LCM's recv_utime is wall-clock [us]).
  static sb::Clock::time_point arrival(const lcm::ReceiveBuffer* rb) {
    const auto now = sb::Clock::now();
    const auto wall = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::system_clock::now().time_since_epoch()).count();
    return sb::arrival_time(rb->recv_utime, static_cast<std::int64_t>(wall), now);
  }
  void frame(const lcm::ReceiveBuffer* rb, const std::string&) {
    core->on_mocap_frame(rb->data, rb->data_size, arrival(rb));
  }
  void pose(const lcm::ReceiveBuffer* rb, const std::string&) {
    core->on_mocap_pose(rb->data, rb->data_size, arrival(rb));
  }
  void obstacles(const lcm::ReceiveBuffer* rb, const std::string&) {
    core->on_obstacle_set(rb->data, rb->data_size, arrival(rb));
  }
  void reference(const lcm::ReceiveBuffer* rb, const std::string&) {
    core->on_reference(rb->data, rb->data_size, arrival(rb));
  }
};

}  // namespace safetrack_bridge_main

int main(int argc, char** argv) {
  const Options opt = parse_args(argc, argv);

  sb::BridgeConfig config;
  try {
    config = sb::load_config(resolve_config(opt.config), opt.overrides);
  } catch (const sb::ConfigError& e) {
    std::fprintf(stderr, "safetrack-bridge: configuration error: %s\n", e.what());
    return kExitUsage;
  }
  if (opt.print_config) {
    std::cout << sb::to_toml(config);
    return 0;
  }

  // Block SIGINT / SIGTERM while LCM starts its receive thread, so that only this thread takes
  // them (the handler only writes the self-pipe, but a signal must not interrupt LCM's thread).
  sigset_t block, old;
  sigemptyset(&block);
  for (int sig : kStopSignals) sigaddset(&block, sig);
  pthread_sigmask(SIG_BLOCK, &block, &old);
  if (!install_signals()) {
    std::perror("safetrack-bridge: signal set-up");
    return 1;
  }
  config.url = effective_url(config.url);
  lcm::LCM lcm(config.url);
  if (!lcm.good()) {
    std::fprintf(stderr, "safetrack-bridge: cannot initialise LCM with url \"%s\"\n", config.url.c_str());
    return 1;
  }
  if (url_ttl(config.url) > 0 && !opt.quiet)
    std::fprintf(stderr,
                 "safetrack-bridge: warning: %s has ttl > 0: poses and commands cross routers, and LCM "
                 "has no authentication (anyone on those networks can drive the robot)\n",
                 config.url.c_str());

  LcmTransport transport(lcm, opt.quiet);
  sb::BridgeCore core(config, transport);
  safetrack_bridge_main::Handlers h{&core};
  const sb::Channels& ch = config.channels;
  if (!ch.mocap_frame.empty()) lcm.subscribe(ch.mocap_frame, &safetrack_bridge_main::Handlers::frame, &h);
  if (!ch.mocap_pose.empty()) lcm.subscribe(ch.mocap_pose, &safetrack_bridge_main::Handlers::pose, &h);
  if (!ch.obstacles.empty()) lcm.subscribe(ch.obstacles, &safetrack_bridge_main::Handlers::obstacles, &h);
  if (config.reference_source == sb::ReferenceSource::stream)
    lcm.subscribe(ch.reference, &safetrack_bridge_main::Handlers::reference, &h);
  pthread_sigmask(SIG_SETMASK, &old, nullptr);

  std::string subscribed;
  for (const std::string* c : {&ch.mocap_frame, &ch.mocap_pose, &ch.obstacles})
    if (!c->empty()) subscribed += (subscribed.empty() ? "" : ", ") + *c;
  if (config.reference_source == sb::ReferenceSource::stream) subscribed += ", " + ch.reference;
  if (!opt.quiet)
    std::fprintf(stderr,
                 "safetrack-bridge %s: scenario \"%s\" (%s), preset \"%s\", method %s, %s%s, robot body "
                 "\"%s\", %zu obstacle(s) (%zu tracked), watchdog %.3f s; lcm \"%s\"; in: %s; out: %s, %s\n",
                 SAFETRACK_VERSION_STRING, config.scenario_name.c_str(), config.source.c_str(),
                 config.preset.c_str(),
                 safetrack::enum_name(config.params.method),
                 sb::name(config.mode),
                 config.mode == sb::Mode::fixed_rate ? (" at " + std::to_string(config.rate_hz) + " Hz").c_str() : "",
                 config.robot_body.c_str(), config.obstacles.size(), config.tracked_count(),
                 config.watchdog_timeout, config.url.c_str(), subscribed.c_str(), ch.command.c_str(),
                 ch.status.c_str());

  const int lcm_fd = lcm.getFileno();
  const auto begin = sb::Clock::now();
  const auto end = opt.duration
                       ? begin + std::chrono::duration_cast<sb::Clock::duration>(std::chrono::duration<double>(*opt.duration))
                       : sb::Clock::time_point::max();
  core.start(begin);
  core.on_timer(begin);  // the first (waiting) zero command: LCM's publish path is set up here
  // Start-up is over: count this thread's heap allocations from here on.
  sb::alloc::enable(true);
  core.reset_allocation_baseline();

  pollfd fds[2] = {{lcm_fd, POLLIN, 0}, {g_signal_pipe[0], POLLIN, 0}};
  const auto spin_half = std::chrono::duration_cast<sb::Clock::duration>(
      std::chrono::duration<double>(0.5 * config.spin_window));
  int rc = 0;
  while (g_signal == 0) {
    auto now = sb::Clock::now();
    if (now >= end) break;
    const auto deadline = core.next_deadline();
    if (now >= deadline) {
      core.on_timer(now);
      continue;
    }
    // Sleep until the next deadline, or until the busy-poll window before the next pose opens;
    // inside the window poll without sleeping (lcm.spin_window).
    auto wake = std::min(deadline, end);
    if (spin_half.count() > 0) {
      const auto due = core.next_pose_due();
      if (due != sb::Clock::time_point::max()) {
        // at most a tenth of the pose period spent spinning (1 kHz: 0.1 ms around each pose)
        const auto half = std::min(spin_half, core.pose_interval() / 20);
        if (now >= due - half && now < due + half) wake = now;
        else if (now < due - half) wake = std::min(wake, due - half);
      }
    }
    const timespec ts = to_timespec(wake - now);
    fds[0].revents = fds[1].revents = 0;
    const int n = ppoll(fds, 2, &ts, nullptr);
    if (n < 0) {
      if (errno == EINTR) continue;
      std::perror("safetrack-bridge: ppoll");
      rc = 1;
      break;
    }
    if (fds[1].revents != 0) break;
    if (fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      std::fprintf(stderr, "safetrack-bridge: the LCM file descriptor failed\n");
      rc = 1;
      break;
    }
    if (fds[0].revents & POLLIN) {
      if (lcm.handleTimeout(0) < 0) {
        std::fprintf(stderr, "safetrack-bridge: lcm handle failed\n");
        rc = 1;
        break;
      }
    }
  }
  const std::int64_t allocations = core.allocations();
  sb::alloc::enable(false);
  core.shutdown();

  const sb::Counters& c = core.counters();
  if (!opt.quiet)
    std::fprintf(stderr,
                 "safetrack-bridge: %s: %lld commands, %lld poses received, %lld rejected, %lld out of "
                 "order, %lld decode errors, %lld other inputs rejected, %lld watchdog trips, %lld reset "
                 "failures, %lld loop allocations%s\n",
                 g_signal != 0 ? signal_name(g_signal) : rc ? "error" : "done",
                 static_cast<long long>(c.commands), static_cast<long long>(c.poses_received),
                 static_cast<long long>(c.poses_rejected), static_cast<long long>(c.out_of_order),
                 static_cast<long long>(c.decode_errors), static_cast<long long>(c.inputs_rejected),
                 static_cast<long long>(c.watchdog_trips), static_cast<long long>(c.reset_failures),
                 static_cast<long long>(allocations), sb::alloc::available() ? "" : " (not measured)");
  if (!opt.quiet)
    std::fprintf(stderr,
                 "safetrack-bridge: %lld missed frames, %lld outside the time window, %lld implausible, "
                 "%lld resyncs, %lld second-publisher detections\n",
                 static_cast<long long>(c.missed_frames), static_cast<long long>(c.time_rejected),
                 static_cast<long long>(c.implausible), static_cast<long long>(c.resyncs),
                 static_cast<long long>(c.source_conflicts));
  if (transport.publish_errors > 0)
    std::fprintf(stderr, "safetrack-bridge: %ld publish errors\n", transport.publish_errors);
  const int sig = g_signal;
  if (rc == 0 && sig != 0 && sig != SIGINT && sig != SIGTERM) rc = 128 + sig;
  return rc;
}
