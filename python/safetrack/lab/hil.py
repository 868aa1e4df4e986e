"""Hardware-in-the-loop run over LCM with the simulated arena (``safetrack hil``).

:func:`run_hil` starts three real processes on one isolated loopback LCM URL (a free udpm port,
``ttl=0``, unless one is given): ``lcm-logger`` (the ELF of the lcm wheel), ``safetrack-bridge``
configured by the scenario file, and the arena (``python -m safetrack.cli.lab arena``). It waits
for the bridge's first (waiting) command, runs the arena to the end of the scenario, stops the
bridge with SIGTERM (it publishes a final zero command and exits 0) and the logger with SIGINT,
then reads the log and writes into the output directory:

- ``hil.lcm`` (the log), ``bridge.log``, ``arena.log``, ``logger.log`` (stderr), ``arena.json``;
- the figures of :func:`safetrack.plotting.log.plot_log` (trajectory, errors with their bounds, h,
  wheel speeds, latency histogram);
- ``summary.json`` (see :func:`summarise`), also printed.

Ctrl-C (or SIGTERM) stops everything cleanly the same way (children first terminated, the logger
last with SIGINT) and still writes the summary of what was recorded, with ``completed = false``.
"""

from __future__ import annotations

import errno
import math
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any, Callable

import numpy as np

from ..jsonio import write_json
from ..plotting.log import plot_log
from ..scenarios import Scenario, load_scenario
from . import lcmlog
from .arena import lcm_channels, robot_body
from .shared import latency_summary

#: The multicast group of LCM's default URL; the port makes a run's URL unique.
DEFAULT_GROUP = "239.255.76.67"
#: Controller bits after which a run does not count as completed (as safetrack.simulate's
#: default stop_on: zero_command | bound_violation | e2_singular | e1_floor).
FAILURE_BITS_NAMES = ("zero_command", "bound_violation", "e2_singular", "e1_floor")


class HilError(RuntimeError):
    """A process could not be started or did not behave (the message says which and why)."""


# ---------------------------------------------------------------------------- utilities ---



#: Seconds between the progress lines of a running hil (stderr; --quiet silences them).
PROGRESS_EVERY = 5.0

def udpm_url(port: int, group: str = DEFAULT_GROUP) -> str:
    """The loopback-only LCM URL of a port: ``udpm://GROUP:PORT?ttl=0``."""
    return f"udpm://{group}:{port}?ttl=0"


def free_udpm_port(low: int = 20000, high: int = 60000, rng: random.Random | None = None) -> int:
    """A UDP port no socket is bound to (an LCM instance on it would refuse this exclusive
    bind), chosen at random in [low, high)."""
    r = rng or random.Random()
    for _ in range(200):
        port = r.randrange(low, high)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("", port))
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                continue
            raise
        finally:
            s.close()
        return port
    raise HilError(f"no free UDP port found in [{low}, {high})")


def free_udpm_url() -> str:
    """:func:`udpm_url` of :func:`free_udpm_port`."""
    return udpm_url(free_udpm_port())


def lcm_logger_path() -> Path:
    """The lcm-logger executable of the lcm wheel (site-packages/bin, not a wrapper script)."""
    import lcm

    candidates = [Path(getattr(lcm, "LCM_BIN_DIR", "")) / "lcm-logger",
                  Path(lcm.__file__).resolve().parent.parent / "bin" / "lcm-logger"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c.resolve()
    found = shutil.which("lcm-logger")
    if found:
        return Path(found)
    raise HilError("lcm-logger not found (install the lcm wheel: pip install lcm)")


def bridge_path() -> Path:
    """safetrack-bridge: $SAFETRACK_BRIDGE, else next to this Python, else the scripts
    directory, else on PATH (HilError when absent)."""
    env = os.environ.get("SAFETRACK_BRIDGE")
    if env:
        p = Path(env)
        if not (p.is_file() and os.access(p, os.X_OK)):
            raise HilError(f"SAFETRACK_BRIDGE={env} is not an executable file")
        return p
    candidates = [Path(sys.executable).parent / "safetrack-bridge",
                  Path(sysconfig.get_path("scripts")) / "safetrack-bridge"]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    found = shutil.which("safetrack-bridge")
    if found:
        return Path(found)
    raise HilError("safetrack-bridge not found: install the package with the bridge "
                   "(pip install .), or set SAFETRACK_BRIDGE to the executable")


def scenario_file(scenario: Scenario) -> Path:
    """The TOML file of a loaded scenario (the bridge reads the same file)."""
    if scenario.source is None or not Path(scenario.source).is_file():
        raise HilError(f"scenario {scenario.name!r} has no file the bridge could read")
    return Path(scenario.source)


class Child:
    """A child process with its stderr (and stdout) in a file."""

    def __init__(self, name: str, argv: list[str], log_path: Path,
                 env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = argv
        self.log_path = log_path
        self._log: IO[bytes] = open(log_path, "wb")  # noqa: SIM115 - closed in close()
        try:
            # A session of its own: a Ctrl-C in the terminal reaches only the hil process,
            # which then stops the children in order.
            self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT,
                                         stdin=subprocess.DEVNULL, env=env,
                                         start_new_session=True)
        except OSError as exc:
            self._log.close()
            raise HilError(f"cannot start {name} ({argv[0]}): {exc}") from exc
        self.returncode: int | None = None

    def alive(self) -> bool:
        return self.proc.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:  # pragma: no cover - exited meanwhile
                pass

    def wait(self, timeout: float) -> int | None:
        """Wait up to timeout; kill it (by its pid) when it does not exit. Returns the code."""
        try:
            self.returncode = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.returncode = self.proc.wait(timeout=5.0)
        return self.returncode

    def stop(self, sig: int, timeout: float = 5.0) -> int | None:
        self.signal(sig)
        return self.wait(timeout)

    def close(self) -> None:
        if not self._log.closed:
            self._log.close()

    def tail(self, lines: int = 20) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])


def wait_for_message(url: str, channel: str, timeout: float, alive: Any = None) -> bool:
    """True once a message arrives on channel (False after timeout or when alive() is False)."""
    import lcm

    lc = lcm.LCM(url)
    got: list[bool] = []
    sub = lc.subscribe(channel, lambda ch, data: got.append(True))
    end = time.monotonic() + timeout
    try:
        while not got and time.monotonic() < end:
            if alive is not None and not alive():
                return False
            lc.handle_timeout(50)
    finally:
        lc.unsubscribe(sub)
    return bool(got)


# ------------------------------------------------------------------------------- run ---


@dataclass
class HilOptions:
    """Settings of :func:`run_hil` (None: the scenario's or the tool's default)."""

    scenario: str | os.PathLike[str] = "experiment"
    out: Path | None = None  #: default out/hil/<scenario name>
    duration: float | None = None  #: simulated seconds; default t_final - t0
    lcm_url: str | None = None  #: default a free loopback udpm port
    preset: str | None = None
    method: str | None = None
    mode: str | None = None  #: on_pose | fixed_rate
    watchdog: float | None = None  #: bridge watchdog timeout [s]; default the scenario's
    rate_hz: float = 120.0  #: motion-capture rate of the arena
    position_noise: float = 0.0
    yaw_noise: float = 0.0
    latency: float = 0.0
    dropout: float = 0.0
    command_delay: float = 0.0
    wheel_speed_limit: float | None = None
    lockstep: bool = False
    seed: int | None = 1
    plots: bool = True
    bridge: Path | None = None  #: default bridge_path()
    ready_timeout: float = 10.0
    quiet: bool = False
    extra_bridge_args: list[str] = field(default_factory=list)


def default_preset(scenario: Scenario) -> str | None:
    """The bridge preset of a hil run without --preset: ``[lcm].preset`` when the file sets
    it (None: the bridge reads it itself), else :meth:`Scenario.default_preset` (the
    ``DEFAULT_PRESET`` of every tool when the file defines it, else ``"paper"``)."""
    settings = scenario.extra.get("lcm", {}) if scenario.extra else {}
    if isinstance(settings, dict) and settings.get("preset"):
        return None
    return scenario.default_preset()


def arena_argv(cfg: Path, url: str, o: HilOptions, stats: Path, duration: float) -> list[str]:
    argv = [sys.executable, "-m", "safetrack.cli.lab", "arena", "--scenario", str(cfg),
            "--lcm-url", url, "--stats", str(stats), "--duration", repr(duration),
            "--rate", repr(o.rate_hz)]
    for flag, value in (("--position-noise", o.position_noise), ("--yaw-noise", o.yaw_noise),
                        ("--latency", o.latency), ("--dropout", o.dropout),
                        ("--command-delay", o.command_delay)):
        if value:
            argv += [flag, repr(float(value))]
    if o.wheel_speed_limit is not None:
        argv += ["--wheel-speed-limit", repr(float(o.wheel_speed_limit))]
    if o.lockstep:
        argv.append("--lockstep")
    if o.seed is not None:
        argv += ["--seed", str(o.seed)]
    return argv


def _bridge_argv(bridge: Path, cfg: Path, url: str, o: HilOptions,
                 preset: str | None) -> list[str]:
    """The command line of safetrack-bridge for this run."""
    argv = [str(bridge), "--config", str(cfg), "--lcm-url", url]
    for flag, value in (("--preset", preset), ("--method", o.method), ("--mode", o.mode)):
        if value:
            argv += [flag, value]
    if o.watchdog is not None:
        argv += ["--watchdog", repr(float(o.watchdog))]
    elif o.lockstep:
        # Lockstep runs on the arena's simulated clock (the robot does not move while the arena
        # waits for a command): a late frame on a busy machine is no danger there, so the
        # bridge's real-time watchdog gets the arena's lockstep timeout and more.
        argv += ["--watchdog", "1.0"]
    if o.lockstep:
        # The frames' utimes are simulated time, not the wall clock: only a stall longer than
        # this may count as a clock step.
        argv += ["--time-window", "10"]
    argv += list(o.extra_bridge_args)
    return argv


def _run_children(children: dict[str, Child], o: HilOptions, cfg: Path, url: str,
                  out: Path, log_path: Path, stats_path: Path, bridge_argv: list[str],
                  duration: float, env: dict[str, str], channels: dict[str, str],
                  say: Callable[[str], None]) -> None:
    """Start the logger, the bridge (ready when it publishes a command) and the arena, and wait
    for the arena to end; HilError when a process fails. ``children`` collects the started
    processes for the caller to stop."""
    children["logger"] = Child("lcm-logger", [str(lcm_logger_path()), "-q", "-f",
                                              f"--lcm-url={url}", str(log_path)],
                               out / "logger.log", env)
    time.sleep(0.5)  # lcm-logger has no readiness signal
    if not children["logger"].alive():
        raise HilError(f"lcm-logger exited: {children['logger'].tail()}")
    children["bridge"] = Child("safetrack-bridge", bridge_argv, out / "bridge.log", env)
    if not wait_for_message(url, channels["command"], o.ready_timeout,
                            children["bridge"].alive):
        b = children["bridge"]
        raise HilError(
            f"safetrack-bridge did not publish on {channels['command']} within "
            f"{o.ready_timeout:g} s (exit code {b.proc.poll()}):\n{b.tail()}")
    children["arena"] = Child("arena", arena_argv(cfg, url, o, stats_path, duration),
                              out / "arena.log", env)
    arena = children["arena"]
    deadline = time.monotonic() + duration + 60.0
    started = time.monotonic()
    next_report = started + PROGRESS_EVERY
    while arena.alive():
        now = time.monotonic()
        if now >= next_report:  # a line every few seconds: the run is alive
            say(f"hil: running, {now - started:.0f} s of about {duration:g} s")
            next_report = now + PROGRESS_EVERY
        if not children["bridge"].alive():
            raise HilError(f"safetrack-bridge exited during the run "
                           f"(code {children['bridge'].proc.poll()}):\n"
                           f"{children['bridge'].tail()}")
        if time.monotonic() > deadline:
            raise HilError("the arena did not finish in time")
        time.sleep(0.05)
    arena.wait(1.0)
    if arena.returncode != 0:
        raise HilError(f"the arena failed (code {arena.returncode}):\n{arena.tail()}")


def _output_paths(o: HilOptions, sc: Scenario) -> tuple[Path, Path, Path]:
    """The output directory (created), the log and the arena's stats; stale results removed."""
    out = Path(o.out) if o.out is not None else Path("out") / "hil" / sc.name
    out.mkdir(parents=True, exist_ok=True)
    stats_path = out / "arena.json"
    for stale in (stats_path, out / "summary.json"):
        stale.unlink(missing_ok=True)
    return out, out / "hil.lcm", stats_path


def run_hil(options: HilOptions | None = None) -> dict[str, Any]:
    """Run the scenario closed over LCM (see the module docstring); returns the summary."""
    o = options or HilOptions()
    sc = load_scenario(o.scenario)
    cfg = scenario_file(sc)
    duration = o.duration if o.duration is not None else sc.t_final - sc.t0
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} is out of range; allowed: (0, inf)")
    out, log_path, stats_path = _output_paths(o, sc)
    url = o.lcm_url or free_udpm_url()
    channels = lcm_channels(sc)
    bridge = Path(o.bridge) if o.bridge is not None else bridge_path()
    preset = default_preset(sc) if o.preset is None else o.preset
    settings = sc.extra.get("lcm", {}) if sc.extra else {}
    effective_preset = str(preset or settings.get("preset") or "paper")
    bridge_argv = _bridge_argv(bridge, cfg, url, o, preset)
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")

    def say(text: str) -> None:
        if not o.quiet:
            print(text, file=sys.stderr, flush=True)

    children: dict[str, Child] = {}
    interrupted = False
    error: str | None = None
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def on_signal(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    # Ctrl-C / SIGINT and SIGTERM end the run the same way (also where SIGINT was ignored, as
    # in a background job of a shell script).
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    t_wall = time.monotonic()
    try:
        say(f"hil: scenario {sc.name!r} ({cfg}), preset {effective_preset!r}, {duration:g} s, "
            f"lcm {url}, out {out}")
        _run_children(children, o, cfg, url, out, log_path, stats_path, bridge_argv, duration,
                      env, channels, say)
    except KeyboardInterrupt:
        interrupted = True
        say("hil: interrupted; stopping")
    except HilError as exc:
        error = str(exc)
        say(f"hil: error: {exc}")
    finally:
        try:
            codes = _stop_all(children)
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            for c in children.values():
                c.close()
    wall = time.monotonic() - t_wall

    summary = summarise(sc, out, log_path if log_path.is_file() else None, stats_path,
                        plots=o.plots, params=bridge_params(sc, preset, o.method))
    summary.update({
        "scenario": sc.name,
        "scenario_file": str(cfg),
        "preset": effective_preset,
        "lcm_url": url,
        "duration": duration,
        "wall_time": wall,
        "interrupted": interrupted,
        "error": error,
        "exit_codes": codes,
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(o).items()},
    })
    if interrupted or error or codes.get("bridge") not in (0, None) or codes.get("arena") != 0:
        summary["completed"] = False
    write_json(out / "summary.json", summary)
    if not o.quiet:
        print(format_summary(summary))
    return summary


def _stop_all(children: dict[str, Child]) -> dict[str, int | None]:
    """Arena (SIGTERM), then the bridge (SIGTERM: final zero command), then the logger
    (SIGINT) once it has had time to record the last messages."""
    codes: dict[str, int | None] = {}
    if "arena" in children:
        codes["arena"] = children["arena"].stop(signal.SIGTERM, 10.0)
    if "bridge" in children:
        time.sleep(0.1)
        codes["bridge"] = children["bridge"].stop(signal.SIGTERM, 5.0)
    if "logger" in children:
        time.sleep(0.3)
        codes["logger"] = children["logger"].stop(signal.SIGINT, 5.0)
    return codes


# ---------------------------------------------------------------------------- summary ---


def clearances(log: lcmlog.LcmLog, scenario: Scenario) -> list[float | None]:
    """Per obstacle, min over the run of |p - p_o| - (R_o + rho_o) [m], from the arena's truth
    (else the motion capture, else the bridge's poses); an obstacle with a body in the same
    frames is taken from it, otherwise at position + velocity t (controller time)."""
    utime, pose, _ = lcmlog.robot_track(log, robot_body(scenario))
    out: list[float | None] = []
    if not utime.size:
        return [None] * len(scenario.obstacles)
    t = lcmlog.controller_time_of(log, utime)
    source = log.truth if log.truth is not None else log.mocap
    for k, ob in enumerate(scenario.obstacles):
        name = scenario.obstacle_names[k] if k < len(scenario.obstacle_names) else None
        safe = float(ob.radius + ob.margin)
        centre: np.ndarray | None = None
        if name and source is not None and name in source.bodies:
            tr = source.bodies[name]
            ok = tr.valid
            if np.any(ok):
                xs = np.interp(utime.astype(float), tr.utime[ok].astype(float),
                               tr.position[ok, 0])
                ys = np.interp(utime.astype(float), tr.utime[ok].astype(float),
                               tr.position[ok, 1])
                centre = np.column_stack([xs, ys])
        if centre is None:
            if t is None:
                out.append(None)
                continue
            p0 = np.asarray(ob.position, dtype=float).reshape(2)
            v0 = np.asarray(ob.velocity, dtype=float).reshape(2)
            centre = p0[None, :] + t[:, None] * v0[None, :]
        d = np.hypot(pose[:, 0] - centre[:, 0], pose[:, 1] - centre[:, 1]) - safe
        out.append(float(np.min(d)) if d.size else None)
    return out


def bridge_params(scenario: Scenario, preset: str | None = None,
                  method: str | None = None) -> Any:
    """The ControllerParams the bridge runs: ``preset`` (else ``[lcm].preset``, else paper)
    with ``method`` (else ``[lcm].method``, else the preset's)."""
    settings = scenario.extra.get("lcm", {}) if scenario.extra else {}
    name = preset or settings.get("preset") or "paper"
    base = scenario.preset(name, scenario.presets.get(name, scenario.params).method)
    m = method or settings.get("method") or None
    return scenario.preset(name, m) if m else base


def _control_summary(summary: dict[str, Any], s: lcmlog.StatusLog, stats: dict[str, Any],
                     scenario: Scenario, late: int) -> None:
    """The bridge's telemetry of a run with control steps: margins, failure bits, the end of
    the run, counters, watchdog trips, latency and command extremes."""
    from .._core import status as core_status

    failure: list[str] = summary["failure"]
    summary["worst_margin_e1"], summary["worst_margin_e2"] = lcmlog.worst_margins(s)
    c = s.control
    bad_bits = 0
    for name in FAILURE_BITS_NAMES:
        bad_bits |= int(getattr(core_status, name))
    bad = c & ((s.controller_bits & bad_bits) != 0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        bits = core_status.to_string(int(s.controller_bits[i]))
        failure.append(f"t = {s.t[i]:.3f} s: {bits}")
    t_end = float(s.t[c][-1])
    period = 1.0 / float(stats.get("rate_hz", 120.0) or 120.0)
    expected = scenario.t0 + float(stats.get("duration", 0.0))
    if stats and t_end < min(expected, scenario.t_final) - 2.5 * period:
        failure.append(f"the last control step is at t = {t_end:.3f} s, before "
                       f"{min(expected, scenario.t_final):.3f} s")
    counters = s.final_counters()
    summary["bridge_counters"] = counters
    # Watchdog trips while the arena ran: the counter of the last pose's command (the
    # bridge trips once more when the stream ends, before it is stopped).
    last = int(np.flatnonzero(c)[-1])
    trips = int(s.counters["watchdog_trips"][last])
    summary["watchdog_trips_during_run"] = trips
    if trips:
        failure.append(f"{trips} watchdog trip(s) during the run"
                       + (f" (the loop was starved: {late} late arena ticks, up to "
                          f"{summary['max_lateness_ms']:.0f} ms late)" if late else ""))
    lat = s.latency_us[s.latency_us >= 0].astype(float)
    summary["bridge_latency_us"] = latency_summary(lat)
    summary["pose_age_us"] = latency_summary(s.pose_age_us[c].astype(float))
    summary["status_bits"] = lcmlog.status_bit_counts(s)
    summary["max_abs_u"] = float(np.max(np.abs(s.u[c])))
    summary["max_abs_w"] = float(np.max(np.abs(s.w[c])))
    summary["final_e1"] = float(s.e1[c][-1])
    summary["control_steps"] = int(np.count_nonzero(c))


def _replay_summary(summary: dict[str, Any], log: lcmlog.LcmLog, scenario: Scenario,
                    params: Any) -> None:
    """The logged commands against a Python Controller replayed on the logged poses."""
    try:
        rep = lcmlog.replay(log, scenario, params, robot_body(scenario))
        summary["replay_max_abs_diff"] = rep.max_abs_diff
        summary["replay_steps"] = int(rep.seq.size)
        summary["replay_missing_commands"] = rep.missing_commands
    except (ValueError, KeyError) as exc:
        summary["replay_max_abs_diff"] = None
        summary["replay_note"] = str(exc)


def summarise(scenario: Scenario, out: Path, log_path: Path | None, stats_path: Path,
              plots: bool = True, params: Any = None) -> dict[str, Any]:
    """summary.json of a run: completed, min_clearance (per obstacle), worst_margin_e1/e2,
    latency_us (median, p99: the arena's pose publication -> command receipt),
    bridge_latency_us, poses_published, commands_received, lost, the bridge's counters, the
    log and the figures; ``replay_max_abs_diff``: the largest difference between the logged
    commands and those of a Python Controller (``params``) replayed on the logged poses."""
    import json

    stats: dict[str, Any] = {}
    if stats_path.is_file():
        stats = json.loads(stats_path.read_text(encoding="utf-8"))
    summary: dict[str, Any] = {
        "completed": False,
        "failure": [],
        "obstacles": [n or f"obstacle {k}" for k, n in enumerate(scenario.obstacle_names)],
        "min_clearance": [None] * len(scenario.obstacles),
        "worst_margin_e1": None,
        "worst_margin_e2": None,
        "latency_us": stats.get("latency_us", latency_summary([])),
        "poses_published": int(stats.get("published", 0)),
        "commands_received": int(stats.get("commands_received", 0)),
        "lost": int(stats.get("lost", 0)),
        "frames_dropped": int(stats.get("dropped", 0)),
        "log": str(log_path.resolve()) if log_path is not None else None,
        "arena": stats,
        "figures": [],
    }
    failure: list[str] = summary["failure"]
    if not stats.get("completed", False):
        failure.append("the arena did not run to the end")
    # Starvation: the arena's ticks ran late (the machine did not give the loop its CPU time)
    # -- reported, and a failure when it lost frames or let the bridge's watchdog trip.
    late = int(stats.get("late_ticks", 0))
    summary["late_ticks"] = late
    summary["max_lateness_ms"] = float(stats.get("max_lateness_us", 0.0)) * 1e-3
    summary["commands_expired"] = int(stats.get("commands_expired", 0))
    summary["starved"] = bool(late) and not bool(stats.get("lockstep", False))
    if log_path is None:
        failure.append("no log")
        return summary
    log = lcmlog.read_log(log_path)
    summary["min_clearance"] = clearances(log, scenario)
    s = log.status
    if s is None or not np.any(s.control):
        failure.append("no control step in the log")
    else:
        _control_summary(summary, s, stats, scenario, late)
    if any(m is not None and m < 0 for m in summary["min_clearance"]):
        failure.append("collision: a clearance is negative")
    for key in ("worst_margin_e1", "worst_margin_e2"):
        if summary[key] is not None and summary[key] <= 0:
            failure.append(f"{key} = {summary[key]:.4f}: an error left its flexible bound")
    if params is not None and s is not None and np.any(s.control):
        _replay_summary(summary, log, scenario, params)
    # Messages the logger missed (seq gaps): the log is then not a complete record.
    summary["log_missing"] = {
        "status": lcmlog.seq_gaps(s.seq) if s is not None else None,
        "commands": lcmlog.seq_gaps(log.commands.seq) if log.commands is not None else None,
        "mocap": lcmlog.seq_gaps(log.mocap.frame_seq) if log.mocap is not None else None,
    }
    logged = lcmlog.logged_latency_us(log)
    summary["logged_latency_us"] = latency_summary(logged)
    summary["nonfinite_commands"] = (lcmlog.nonfinite_commands(log.commands)
                                     if log.commands is not None else 0)
    if plots:
        figures = plot_log(log, out, scenario, robot_body(scenario))
        summary["figures"] = [str(p) for p in figures]
    summary["completed"] = not failure
    return summary


def _fmt(v: Any, spec: str = ".4f") -> str:
    return "n/a" if v is None else format(v, spec)


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a few aligned lines."""
    lat = summary.get("latency_us") or {}
    blat = summary.get("bridge_latency_us") or {}
    names = summary.get("obstacles", [])
    clear = ", ".join(f"{n} {_fmt(c, '+.4f')}" for n, c in
                      zip(names, summary.get("min_clearance", [])))
    lines = [
        f"completed        : {summary.get('completed')}"
        + (f" ({'; '.join(summary['failure'])})" if summary.get("failure") else ""),
        f"min clearance [m]: {clear or 'no obstacles'}",
        f"worst margin     : e1 {_fmt(summary.get('worst_margin_e1'))}, "
        f"e2 {_fmt(summary.get('worst_margin_e2'))}  (1 - |q|; > 0: inside the flexible bounds)",
        f"latency [us]     : pose published -> command received median "
        f"{_fmt(lat.get('median'), '.0f')}, p99 {_fmt(lat.get('p99'), '.0f')}; bridge "
        f"receipt -> publication median {_fmt(blat.get('median'), '.0f')}, p99 "
        f"{_fmt(blat.get('p99'), '.0f')}",
        f"messages         : {summary.get('poses_published')} poses published, "
        f"{summary.get('commands_received')} commands received, {summary.get('lost')} lost",
        f"log              : {summary.get('log')}",
    ]
    if summary.get("late_ticks"):
        lines.insert(-1, f"timing           : {summary['late_ticks']} arena ticks more than 1 ms "
                         f"late (max {summary.get('max_lateness_ms', 0.0):.1f} ms)"
                         + ("; the loop was starved of CPU" if summary.get("starved") else ""))
    if summary.get("replay_max_abs_diff") is not None:
        lines.insert(-1, f"replay           : the logged commands equal a Python Controller on "
                         f"the logged poses within {summary['replay_max_abs_diff']:.1e}")
    if summary.get("figures"):
        lines.append(f"figures          : {len(summary['figures'])} PNG in "
                     f"{Path(summary['figures'][0]).parent}")
    return "\n".join(lines)
