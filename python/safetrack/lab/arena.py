"""Simulated robot and motion capture over LCM (``safetrack arena``).

The arena stands in for the lab: it receives ``safetrack_msgs.wheel_command_t`` on the command
channel, integrates the robot's motion from the wheel speeds through the wheels' forward
kinematics, and publishes what a motion-capture system would, ``safetrack_msgs.mocap_frame_t``
frames on the frame channel with the robot and the scenario's named obstacles as rigid bodies.

Everything comes from the same scenario TOML as the bridge: the robot's start pose
(``robot.initial_pose``), its wheels (``robot.wheels``), the obstacles (a moving one's centre is
``position + velocity t``), the LCM URL, the channels and the robot's body name (the reserved
``[lcm]`` table: ``url``, ``robot_body``, ``[lcm.channels]`` ``mocap_frame`` and ``command``).

Model
    - Kinematics: mecanum (the wheels' forward kinematics gives the body twist (vx, vy, w)),
      differential / ``unicycle`` (vx, w; a mecanum twist's vy is dropped), or, for a robot
      without ``robot.wheels``, the command's body speeds (u, w). The twist is held between
      commands and integrated exactly (a circular arc for constant body velocity).
    - A command acts ``command_delay`` after its receipt. ``lockstep``: the first command
      answering each published frame acts from that frame's measurement time (+
      ``command_delay``) and every other command (the bridge's waiting / watchdog / shutdown
      zero commands) is ignored -- the ideal zero-latency zero-order hold of
      ``safetrack.simulate``; the arena waits up to ``lockstep_timeout`` for it before the next
      frame. Wheel speeds are clipped to ``wheel_speed_limit`` when given. A
      command with the wrong number of wheels or a non-finite speed is ignored (counted).
    - Command expiry, as a robot's firmware must do it: a command is valid for its
      ``valid_for_us`` after its ``publish_utime`` (wall clock; in lockstep from its pose's
      measurement time); when no newer command has arrived by then the robot stops on its own
      (twist zero, counted in ``commands_expired``). A bridge killed by SIGKILL, a frozen bridge
      or a lost network therefore stops the robot within the expiry. ``valid_for_us <= 0``
      (an older bridge) means no expiry.
    - Motion capture: a frame every ``1 / rate_hz`` s (120 Hz by default) of the state at that
      instant, Gaussian noise on the position (``position_noise`` [m], x and y) and the yaw
      (``yaw_noise`` [rad]) of every body, published ``latency`` s after the measurement; a
      frame is dropped (not published) with probability ``dropout``. ``truth_channel`` (default
      ``ARENA_TRUTH``, "" for none) carries the noiseless state of every frame, dropped ones
      included, stamped with the measurement time.

Time
    Real time, paced with ``time.perf_counter``. A frame's ``utime`` (frame and bodies) is the
    measurement instant on the wall clock (CLOCK_REALTIME, microseconds since the epoch) -- the
    clock the bridge's ``pose_age_us`` and ``lcm-logger`` stamp with -- read once at start-up and
    advanced with the monotonic counter, so that it never steps back. The arena's simulated time
    of frame k is ``scenario.t0 + k / rate_hz``, the same as the bridge's controller time when the
    bridge starts on frame 0.

Quaternions are (w, x, y, z) = (cos(phi / 2), 0, 0, sin(phi / 2)); positions are (x, y, 0).
"""

from __future__ import annotations

import gc
import math
import os
import select
import signal
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, Callable

import numpy as np

from .._core import DifferentialWheels, MecanumWheels, Obstacle
from ..jsonio import write_json
from ..scenarios import Scenario, load_scenario
from .shared import latency_summary, lcm_types

#: Default channel names (the bridge's defaults, bridge_config.hpp).
DEFAULT_FRAME_CHANNEL = "MOCAP"
DEFAULT_COMMAND_CHANNEL = "WHEEL_COMMAND"
DEFAULT_STATUS_CHANNEL = "CONTROLLER_STATUS"
DEFAULT_TRUTH_CHANNEL = "ARENA_TRUTH"
KINEMATICS = ("auto", "mecanum", "unicycle")


def lcm_settings(scenario: Scenario) -> dict[str, Any]:
    """The scenario's reserved ``[lcm]`` table (empty when absent)."""
    table = scenario.extra.get("lcm", {}) if scenario.extra else {}
    return dict(table) if isinstance(table, dict) else {}


def lcm_channels(scenario: Scenario) -> dict[str, str]:
    """Channel names of the scenario (``[lcm.channels]`` over the bridge's defaults)."""
    channels = {
        "mocap_frame": DEFAULT_FRAME_CHANNEL,
        "mocap_pose": "MOCAP_POSE",
        "obstacles": "OBSTACLES",
        "reference": "REFERENCE",
        "command": DEFAULT_COMMAND_CHANNEL,
        "status": DEFAULT_STATUS_CHANNEL,
    }
    settings = lcm_settings(scenario)
    given = settings.get("channels", {})
    if isinstance(given, dict):
        channels.update({str(k): str(v) for k, v in given.items()})
    prefix = settings.get("channel_prefix", "")
    if isinstance(prefix, str) and prefix:
        # The bridge's lcm.channel_prefix: one prefix per robot on a shared network.
        channels = {k: prefix + v if v else v for k, v in channels.items()}
    return channels


def robot_body(scenario: Scenario) -> str:
    """Mocap body name of the robot: ``[lcm].robot_body``, else ``robot.name``, else "robot"."""
    body = lcm_settings(scenario).get("robot_body")
    if isinstance(body, str) and body:
        return body
    return scenario.robot_name or "robot"


def obstacle_bodies(scenario: Scenario) -> list[tuple[str, Obstacle]]:
    """(body name, obstacle) of every named obstacle: the arena publishes each as a mocap body
    (the bridge uses those listed in ``[lcm].tracked_obstacles`` and ignores the others)."""
    out: list[tuple[str, Obstacle]] = []
    for name, obstacle in zip(scenario.obstacle_names, scenario.obstacles):
        if name:
            out.append((name, obstacle))
    return out


@dataclass
class ArenaOptions:
    """Settings of one arena run (see the module docstring for the model)."""

    rate_hz: float = 120.0
    duration: float | None = None  #: [s] of simulated time; None: scenario t_final - t0
    position_noise: float = 0.0  #: std of x, y [m]
    yaw_noise: float = 0.0  #: std of the yaw [rad]
    latency: float = 0.0  #: measurement -> publication [s]
    dropout: float = 0.0  #: probability that a frame is not published
    command_delay: float = 0.0  #: receipt (lockstep: measurement) -> applied [s]
    wheel_speed_limit: float | None = None  #: clip |wheel speed| [rad/s]; None: no clipping
    kinematics: str = "auto"  #: auto (from robot.wheels) | mecanum | unicycle
    lockstep: bool = False  #: apply each command from its pose's measurement time
    lockstep_timeout: float = 0.5  #: [s] wait for a frame's command before going on
    seed: int | None = None  #: noise and dropout random seed
    lcm_url: str | None = None  #: None: [lcm].url of the scenario, else LCM's default
    frame_channel: str | None = None  #: None: [lcm.channels].mocap_frame, else MOCAP
    command_channel: str | None = None  #: None: [lcm.channels].command, else WHEEL_COMMAND
    truth_channel: str = DEFAULT_TRUTH_CHANNEL  #: "" disables
    robot_body: str | None = None  #: None: see robot_body()
    initial_pose: tuple[float, float, float] | None = None  #: None: robot.initial_pose
    stats_path: Path | None = None  #: write ArenaStats as JSON here at the end
    quiet: bool = False

    def validate(self) -> None:
        def check(name: str, ok: bool, allowed: str) -> None:
            if not ok:
                raise ValueError(f"{name} = {getattr(self, name)!r} is out of range; "
                                 f"allowed: {allowed}")

        check("rate_hz", math.isfinite(self.rate_hz) and self.rate_hz > 0, "(0, inf)")
        check("duration", self.duration is None or (math.isfinite(self.duration)
                                                     and self.duration >= 0), "[0, inf)")
        for name in ("position_noise", "yaw_noise", "latency", "command_delay"):
            v = getattr(self, name)
            check(name, math.isfinite(v) and v >= 0, "[0, inf)")
        check("dropout", 0.0 <= self.dropout < 1.0, "[0, 1)")
        check("wheel_speed_limit", self.wheel_speed_limit is None or self.wheel_speed_limit > 0,
              "(0, inf]")
        check("kinematics", self.kinematics in KINEMATICS, ", ".join(KINEMATICS))
        check("lockstep_timeout", self.lockstep_timeout > 0, "(0, inf)")


@dataclass
class ArenaStats:
    """What one arena run did; ``latency_us`` is pose publication -> command receipt in the
    arena (perf_counter), for the first command carrying each published frame's utime."""

    frames: int = 0  #: frames measured (ticks)
    published: int = 0  #: frames published (poses_published)
    dropped: int = 0  #: frames dropped by the dropout model
    commands_received: int = 0  #: wheel commands decoded (any utime)
    commands_rejected: int = 0  #: undecodable, wrong wheel count or non-finite speed
    commands_expired: int = 0  #: times the robot stopped because its command expired
    commands_matched: int = 0  #: published frames answered by a command with their utime
    lost: int = 0  #: published frames that no command answered
    late_ticks: int = 0  #: ticks handled more than 1 ms after their time
    max_lateness_us: float = 0.0
    latency_us: dict[str, float | None] = field(default_factory=dict)
    duration: float = 0.0  #: simulated seconds run
    completed: bool = False  #: ran to the end (not interrupted)
    start_utime: int = 0  #: utime of frame 0
    rate_hz: float = 0.0
    lockstep: bool = False
    final_pose: list[float] = field(default_factory=list)
    lcm_url: str = ""


def _yaw_quaternion(phi: float) -> list[float]:
    return [math.cos(0.5 * phi), 0.0, 0.0, math.sin(0.5 * phi)]


def integrate_twist(pose: np.ndarray, vx: float, vy: float, w: float, dt: float) -> np.ndarray:
    """Exact pose after dt for a constant body twist (vx forward, vy left [m/s], w [rad/s])."""
    x, y, phi = float(pose[0]), float(pose[1]), float(pose[2])
    if dt <= 0.0:
        return np.array([x, y, phi])
    phi1 = phi + w * dt
    if abs(w * dt) < 1e-9:
        # Second-order expansion around the mid-heading (error O(w^2 dt^3)).
        pm = phi + 0.5 * w * dt
        c, s = math.cos(pm), math.sin(pm)
        dx = (vx * c - vy * s) * dt
        dy = (vx * s + vy * c) * dt
    else:
        s0, c0, s1, c1 = math.sin(phi), math.cos(phi), math.sin(phi1), math.cos(phi1)
        dx = (vx * (s1 - s0) + vy * (c1 - c0)) / w
        dy = (vx * (c0 - c1) + vy * (s1 - s0)) / w
    return np.array([x + dx, y + dy, phi1])


class Arena:
    """One arena run: ``Arena(scenario, options).run()`` (blocks until the end or stop())."""

    def __init__(self, scenario: Scenario, options: ArenaOptions | None = None) -> None:
        import lcm


        self.scenario = scenario
        self.options = opts = options or ArenaOptions()
        opts.validate()
        self.types = lcm_types()
        settings = lcm_settings(scenario)
        channels = lcm_channels(scenario)
        url = opts.lcm_url if opts.lcm_url is not None else str(settings.get("url", ""))
        self.lcm_url = url
        self.frame_channel = opts.frame_channel or channels["mocap_frame"]
        self.command_channel = opts.command_channel or channels["command"]
        if not self.frame_channel or not self.command_channel:
            raise ValueError("the arena needs a mocap_frame and a command channel")
        self.truth_channel = opts.truth_channel
        self.body = opts.robot_body or robot_body(scenario)
        self.obstacles = obstacle_bodies(scenario)
        self.duration = (opts.duration if opts.duration is not None
                         else scenario.t_final - scenario.t0)

        wheels = scenario.wheels
        kin = opts.kinematics
        if kin == "auto":
            kin = ("mecanum" if isinstance(wheels, MecanumWheels)
                   else "unicycle" if wheels is not None else "body")
        elif kin == "mecanum" and not isinstance(wheels, MecanumWheels):
            raise ValueError("kinematics = 'mecanum' needs [robot.wheels] type = \"mecanum\"")
        self.kinematics = kin
        self.wheels: MecanumWheels | DifferentialWheels | None = wheels
        self.nwheels = 0 if wheels is None else int(type(wheels).count)

        pose = opts.initial_pose if opts.initial_pose is not None else scenario.initial_pose
        self.pose = np.asarray(pose, dtype=float).reshape(3).copy()
        self.twist = (0.0, 0.0, 0.0)
        self.rng = np.random.default_rng(opts.seed)
        self.lc = lcm.LCM(url) if url else lcm.LCM()
        self.stats = ArenaStats(rate_hz=opts.rate_hz, lcm_url=url, lockstep=opts.lockstep)
        self._stop = False
        # (apply time, expiry time [s since start], twist) in arrival order.
        self._pending: deque[tuple[float, float, tuple[float, float, float]]] = deque()
        self._expires = math.inf  # [s since start] of the current twist
        self._state_time = 0.0  # [s since start] of self.pose
        self._awaiting: dict[int, float] = {}  # utime -> perf_counter at publication
        self._latencies: list[float] = []
        self._answered: set[int] = set()
        self._t_start = 0.0
        self._utime0 = 0
        self._sub = self.lc.subscribe(self.command_channel, self._on_command)

    # ----------------------------------------------------------------------- commands ---

    def _twist_of(self, cmd: Any) -> tuple[float, float, float] | None:
        if self.kinematics == "body":
            u, w = float(cmd.u), float(cmd.w)
            return (u, 0.0, w) if math.isfinite(u) and math.isfinite(w) else None
        speeds = np.asarray(cmd.wheel_speed, dtype=float)
        if int(cmd.nwheels) != self.nwheels or speeds.shape != (self.nwheels,):
            return None
        if not np.all(np.isfinite(speeds)):
            return None
        limit = self.options.wheel_speed_limit
        if limit is not None:
            speeds = np.clip(speeds, -limit, limit)
        assert self.wheels is not None
        vx, vy, w = (float(v) for v in self.wheels.forward(speeds))
        if self.kinematics == "unicycle":
            vy = 0.0
        return (vx, vy, w)

    def _on_command(self, channel: str, data: bytes) -> None:
        now = time.perf_counter()
        try:
            cmd = self.types.wheel_command_t.decode(data)
        except Exception:  # noqa: BLE001 - any malformed packet is counted, never fatal
            self.stats.commands_rejected += 1
            return
        self.stats.commands_received += 1
        twist = self._twist_of(cmd)
        if twist is None:
            self.stats.commands_rejected += 1
            return
        utime = int(cmd.utime)
        valid_for = int(getattr(cmd, "valid_for_us", 0)) * 1e-6
        sent = self._awaiting.pop(utime, None)
        if sent is not None:
            self._latencies.append((now - sent) * 1e6)
            self._answered.add(utime)
        if self.options.lockstep:
            if sent is None:
                return  # not the first command of a published frame (a bridge zero command)
            at = (utime - self._utime0) * 1e-6 + self.options.command_delay
            expires = at + valid_for if valid_for > 0 else math.inf
        else:
            at = now - self._t_start + self.options.command_delay
            if valid_for > 0:
                # The validity left at receipt (same wall clock as the bridge on one host).
                sent_us = int(getattr(cmd, "publish_utime", 0))
                age = max(0.0, time.time_ns() // 1000 - sent_us) * 1e-6
                expires = at + max(0.0, valid_for - age)
            else:
                expires = math.inf
        self._pending.append((at, expires, twist))

    def _advance_to(self, t: float) -> None:
        """Integrate the robot up to t [s since start], switching twists at their apply times."""
        while self._pending and self._pending[0][0] <= t:
            at, expires, twist = self._pending.popleft()
            at = max(at, self._state_time)
            self._hold_until(at)
            self._state_time = at
            self.twist = twist
            self._expires = expires
        self._hold_until(t)

    def _hold_until(self, t: float) -> None:
        """Integrate the current twist from the state time to t, stopping at its expiry."""
        if t <= self._state_time:
            return
        if self._expires < t:
            if self._expires > self._state_time:
                self.pose = integrate_twist(self.pose, *self.twist,
                                            self._expires - self._state_time)
            if self.twist != (0.0, 0.0, 0.0):
                self.stats.commands_expired += 1
            self.twist = (0.0, 0.0, 0.0)
            self._expires = math.inf
        else:
            self.pose = integrate_twist(self.pose, *self.twist, t - self._state_time)
        self._state_time = t

    # ------------------------------------------------------------------------- frames ---

    def _body(self, name: str, utime: int, seq: int, x: float, y: float, phi: float) -> Any:
        b = self.types.mocap_pose_t()
        b.utime = utime
        b.seq = seq
        b.body = name
        b.position = [x, y, 0.0]
        b.orientation = _yaw_quaternion(phi)
        b.valid = True
        return b

    def _frame(self, k: int, utime: int, t_sim: float, noisy: bool) -> bytes:
        f = self.types.mocap_frame_t()
        f.utime = utime
        f.seq = k
        o = self.options
        x, y, phi = (float(v) for v in self.pose)
        if noisy and (o.position_noise > 0 or o.yaw_noise > 0):
            nx, ny = self.rng.normal(0.0, o.position_noise, 2) if o.position_noise > 0 else (0, 0)
            x, y = x + float(nx), y + float(ny)
            if o.yaw_noise > 0:
                phi += float(self.rng.normal(0.0, o.yaw_noise))
        bodies = [self._body(self.body, utime, k, x, y, math.remainder(phi, 2 * math.pi))]
        for name, ob in self.obstacles:
            p = np.asarray(ob.position_at(t_sim), dtype=float)
            ox, oy = float(p[0]), float(p[1])
            if noisy and o.position_noise > 0:
                nx, ny = self.rng.normal(0.0, o.position_noise, 2)
                ox, oy = ox + float(nx), oy + float(ny)
            bodies.append(self._body(name, utime, k, ox, oy, 0.0))
        f.nbodies = len(bodies)
        f.bodies = bodies
        return bytes(f.encode())

    def _handle_until(self, deadline: float) -> None:
        """Handle incoming LCM messages until perf_counter() reaches deadline."""
        fd = self.lc.fileno()
        while not self._stop:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                # Drain what is already there without waiting.
                while select.select([fd], [], [], 0)[0]:
                    self.lc.handle()
                return
            try:
                ready = select.select([fd], [], [], remaining)[0]
            except InterruptedError:  # pragma: no cover - PEP 475 retries
                continue
            if ready:
                self.lc.handle()

    def stop(self) -> None:
        """Ask run() to finish after the current frame (safe from a signal handler)."""
        self._stop = True

    def run(self) -> ArenaStats:
        """Run to the end (or stop()); the garbage collector is paused meanwhile (the loop
        creates no reference cycles) to avoid its pauses."""
        enabled = gc.isenabled()
        gc.disable()
        try:
            return self._run()
        finally:
            if enabled:
                gc.enable()

    def _run(self) -> ArenaStats:
        o = self.options
        period = 1.0 / o.rate_hz
        n_frames = int(math.floor(self.duration * o.rate_hz + 1e-9)) + 1
        outbox: deque[tuple[float, int, bytes]] = deque()  # (publish time, utime, data)
        self._t_start = time.perf_counter()
        self._utime0 = time.time_ns() // 1000
        self.stats.start_utime = self._utime0
        prev_published: int | None = None
        k = 0
        while k < n_frames and not self._stop:
            t_k = k * period
            tick = self._t_start + t_k
            # Publish the frames due before this tick while handling commands.
            while outbox and outbox[0][0] <= tick and not self._stop:
                self._handle_until(outbox[0][0])
                self._publish(*outbox.popleft()[1:])
            self._handle_until(tick)
            if self._stop:
                break
            if o.lockstep and prev_published is not None and prev_published not in self._answered:
                # Zero-latency loop: the previous frame's command acts from its measurement.
                give_up = time.perf_counter() + o.lockstep_timeout
                while (prev_published not in self._answered and not self._stop
                       and time.perf_counter() < give_up):
                    self._handle_until(min(give_up, time.perf_counter() + 1e-3))
            lateness = time.perf_counter() - tick
            if lateness > 1e-3:
                self.stats.late_ticks += 1
            self.stats.max_lateness_us = max(self.stats.max_lateness_us, lateness * 1e6)

            self._advance_to(t_k)
            utime = self._utime0 + int(round(t_k * 1e6))
            t_sim = self.scenario.t0 + t_k
            self.stats.frames += 1
            if self.truth_channel:
                self.lc.publish(self.truth_channel, self._frame(k, utime, t_sim, noisy=False))
            if o.dropout > 0 and self.rng.random() < o.dropout:
                self.stats.dropped += 1
                prev_published = None
            else:
                data = self._frame(k, utime, t_sim, noisy=True)
                if o.latency > 0:
                    outbox.append((tick + o.latency, utime, data))
                else:
                    self._publish(utime, data)
                prev_published = utime
            k += 1
        while outbox and not self._stop:
            self._handle_until(outbox[0][0])
            self._publish(*outbox.popleft()[1:])
        # Wait briefly for the last commands.
        end = time.perf_counter() + (o.lockstep_timeout if o.lockstep else 0.05)
        while self._awaiting and not self._stop and time.perf_counter() < end:
            self._handle_until(min(end, time.perf_counter() + 1e-3))
        self.stats.completed = not self._stop and k >= n_frames
        self.stats.duration = (k - 1) * period if k else 0.0
        self.stats.commands_matched = len(self._answered)
        self.stats.lost = self.stats.published - self.stats.commands_matched
        self.stats.latency_us = latency_summary(self._latencies)
        self.stats.final_pose = [float(v) for v in self.pose]
        if o.stats_path is not None:
            write_json(o.stats_path, asdict(self.stats))
        return self.stats

    def _publish(self, utime: int, data: bytes) -> None:
        self._awaiting[utime] = time.perf_counter()
        self.lc.publish(self.frame_channel, data)
        self.stats.published += 1

    def latencies_us(self) -> np.ndarray:
        """Every pose -> command latency sample of the run [us]."""
        return np.asarray(self._latencies, dtype=float)


def install_stop_handlers(stop: Callable[[], None]) -> dict[int, Any]:
    """SIGINT and SIGTERM call stop(); returns the previous handlers."""

    def handler(signum: int, frame: FrameType | None) -> None:
        stop()

    old: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old[sig] = signal.signal(sig, handler)
    return old


def run_arena(scenario: str | os.PathLike[str] | Scenario,
              options: ArenaOptions | None = None) -> ArenaStats:
    """Load the scenario (name, path or Scenario) and run the arena until the end or a
    SIGINT / SIGTERM (handled: the run ends cleanly and the stats are written)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    arena = Arena(sc, options)
    old = install_stop_handlers(arena.stop)
    try:
        stats = arena.run()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    if not arena.options.quiet:
        lat = stats.latency_us
        med = lat.get("median")
        p99 = lat.get("p99")
        print(
            f"arena: {stats.frames} frames ({stats.published} published, {stats.dropped} "
            f"dropped) at {stats.rate_hz:g} Hz, {stats.commands_received} commands, "
            f"{stats.lost} frames without a command"
            + (f", latency median {med:.0f} us, p99 {p99:.0f} us" if med is not None
               and p99 is not None else ""),
            file=sys.stderr,
        )
        if stats.frames > 0 and stats.commands_received == 0:
            print(
                f"arena: no command arrived on {arena.command_channel!r}: is safetrack-bridge "
                f"running on the same LCM URL ({arena.lcm_url or 'LCM default'}) with the same "
                "channels? Check the bridge's --lcm-url / [lcm] url and [lcm.channels].",
                file=sys.stderr,
            )
    return stats
