"""safetrack-bridge against bad input, the watchdog and signals, over real LCM.

Each test starts the installed ``safetrack-bridge`` (``$SAFETRACK_BRIDGE`` or next to the
interpreter; missing is a failure) on the shipped experiment scenario with its own loopback udpm
port, plays the motion-capture side itself with the generated Python types, and checks the
commands and the counters of ``controller_status_t``. Poses are stamped with the wall clock (the
clock of the bridge's pose age). In a private network namespace loopback multicast needs
``ip link set lo up; ip route replace 224.0.0.0/4 dev lo`` first.
"""

from __future__ import annotations

import math
import select
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Callable

import lcm
import numpy as np
import pytest
from safetrack.lab import lcmlog
from safetrack.lab.hil import bridge_path, free_udpm_port, udpm_url
from safetrack.lcmtypes import (
    controller_status_t,
    mocap_frame_t,
    mocap_pose_t,
    wheel_command_t,
)
from safetrack.scenarios import load_scenario

SCENARIO = load_scenario("experiment")
CONFIG = Path(str(SCENARIO.source))
START = tuple(float(v) for v in SCENARIO.initial_pose)
BITS = lcmlog.BRIDGE_BITS
SHIFT = lcmlog.BRIDGE_SHIFT
RATE = 100.0  # poses per second sent by the tests


def bridge_bits(status: int) -> int:
    return (int(status) >> SHIFT) & 0xFFFF


def unit_yaw(phi: float) -> list[float]:
    return [math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)]


class Bridge:
    """A safetrack-bridge process and the test's LCM end point (mocap out, commands in)."""

    def __init__(self, log_dir: Path, *args: str, config: Path = CONFIG) -> None:
        self.url = udpm_url(free_udpm_port())
        self.lc = lcm.LCM(self.url)
        self.commands: list[tuple[float, Any]] = []  # (perf_counter at receipt, message)
        self.statuses: list[Any] = []
        self.lc.subscribe("WHEEL_COMMAND", self._on_command)
        self.lc.subscribe("CONTROLLER_STATUS",
                          lambda _c, d: self.statuses.append(controller_status_t.decode(d)))
        self.stderr = log_dir / "bridge.log"
        self._err = open(self.stderr, "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            [str(bridge_path()), "--config", str(config), "--lcm-url", self.url, *args],
            stdout=self._err, stderr=subprocess.STDOUT)
        self.seq = 0
        self.last_utime = 0
        self.published_at = 0.0
        if not self.pump_until(lambda: bool(self.commands), 10.0):
            self.close()
            pytest.fail(f"the bridge published nothing: {self.stderr.read_text()}")

    def _on_command(self, _channel: str, data: bytes) -> None:
        self.commands.append((time.perf_counter(), wheel_command_t.decode(data)))

    def pump(self, seconds: float) -> None:
        end = time.perf_counter() + seconds
        fd = self.lc.fileno()
        while True:
            left = end - time.perf_counter()
            if left <= 0:
                while select.select([fd], [], [], 0)[0]:
                    self.lc.handle()
                return
            if select.select([fd], [], [], left)[0]:
                self.lc.handle()

    def pump_until(self, done: Callable[[], bool], timeout: float) -> bool:
        end = time.perf_counter() + timeout
        while not done() and time.perf_counter() < end:
            self.pump(0.005)
        return done()

    def frame(self, utime: int | None = None, x: float = START[0], y: float = START[1],
              phi: float = START[2], q: list[float] | None = None, valid: bool = True) -> bytes:
        if utime is None:
            utime = max(time.time_ns() // 1000, self.last_utime + 1)
        self.seq += 1
        b = mocap_pose_t()
        b.utime, b.seq, b.body = utime, self.seq, "robot"
        b.position = [x, y, 0.0]
        b.orientation = q if q is not None else unit_yaw(phi)
        b.valid = valid
        f = mocap_frame_t()
        f.utime, f.seq, f.nbodies, f.bodies = utime, self.seq, 1, [b]
        self.last_utime = max(self.last_utime, utime)
        return bytes(f.encode())

    def pose(self, **kw: Any) -> int:
        """Publish one robot frame (keywords of frame()); returns its utime."""
        data = self.frame(**kw)
        utime = int(mocap_frame_t.decode(data).utime)
        self.lc.publish("MOCAP", data)
        self.published_at = time.perf_counter()
        self.pump(1.0 / RATE)
        return utime

    def stream(self, n: int) -> list[int]:
        """n valid poses at the start pose, at RATE."""
        return [self.pose() for _ in range(n)]

    def commands_for(self, utime: int) -> list[Any]:
        return [c for _, c in self.commands if int(c.utime) == utime]

    def control_commands_for(self, utime: int) -> list[Any]:
        """The control (non-zero) commands computed from the pose stamped ``utime``: a loaded
        machine may add a watchdog zero command carrying the last accepted utime."""
        return [c for c in self.commands_for(utime)
                if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]

    def control_commands(self) -> list[Any]:
        return [c for _, c in self.commands
                if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]

    def settle(self) -> Any:
        """Wait for the status of the last command; returns it."""
        self.pump_until(lambda: bool(self.statuses) and bool(self.commands)
                        and self.statuses[-1].seq >= self.commands[-1][1].seq, 2.0)
        return self.statuses[-1]

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 5.0) -> int:
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=timeout)
        finally:
            self.pump(0.1)
        return rc

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5.0)
        self._err.close()


@pytest.fixture
def bridge(tmp_path: Path) -> Iterator[Callable[..., Bridge]]:
    made: list[Bridge] = []

    def make(*args: str, config: Path = CONFIG) -> Bridge:
        b = Bridge(tmp_path, *args, config=config)
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


def assert_all_finite(b: Bridge) -> None:
    for _, c in b.commands:
        assert all(math.isfinite(v) for v in c.wheel_speed), c.wheel_speed
        assert math.isfinite(c.u) and math.isfinite(c.w)


def assert_zero(c: Any) -> None:
    assert list(c.wheel_speed) == [0.0] * int(c.nwheels)
    assert c.u == 0.0 and c.w == 0.0


# -------------------------------------------------------------------------------- tests ---


def test_nominal_one_command_per_pose(bridge: Callable[..., Bridge]) -> None:
    """Every accepted pose gets exactly one command with its utime; the wheel speeds are the
    mecanum inverse kinematics of (u, w); latency and pose age are measured."""
    b = bridge()
    utimes = b.stream(20)
    st = b.settle()
    for u in utimes:
        cmds = b.commands_for(u)
        assert len(cmds) == 1
        c = cmds[0]
        assert bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND == 0
        assert c.nwheels == 4
        wc = SCENARIO.wheels.command(c.u, c.w)
        np.testing.assert_allclose(list(c.wheel_speed), np.asarray(wc.speeds), atol=1e-12)
    assert abs(b.control_commands()[0].u) > 0.01  # the controller drives from the start
    assert st.poses_received == 20
    assert (st.poses_rejected, st.out_of_order, st.decode_errors, st.watchdog_trips) == (0,) * 4
    assert 0 <= st.latency_us < 20000
    assert 0 <= st.pose_age_us < 100000  # wall clock - pose utime
    assert st.allocations in (0, -1)  # the loop allocates nothing after start-up
    assert_all_finite(b)


@pytest.mark.parametrize("bad", ["nan_x", "inf_y", "nan_quaternion", "valid_false"])
def test_non_finite_or_invalid_pose_is_rejected(bridge: Callable[..., Bridge], bad: str) -> None:
    b = bridge()
    b.stream(10)
    kw: dict[str, Any] = {
        "nan_x": {"x": math.nan},
        "inf_y": {"y": math.inf},
        "nan_quaternion": {"q": [math.nan, 0.0, 0.0, 1.0]},
        "valid_false": {"valid": False},
    }[bad]
    u_bad = b.pose(**kw)
    after = b.stream(10)
    st = b.settle()
    assert st.poses_received == 21
    assert st.poses_rejected == 1
    assert st.out_of_order == 0 and st.watchdog_trips == 0
    assert b.commands_for(u_bad) == []  # ignored: no command from it
    assert all(len(b.control_commands_for(u)) == 1 for u in after)  # and control goes on
    assert len(b.control_commands()) == 20
    assert_all_finite(b)


def test_non_unit_quaternion_is_rejected(bridge: Callable[..., Bridge]) -> None:
    """| |q| - 1 | above the tolerance (1e-3) is rejected; within it, the pose is used (the
    yaw does not depend on the norm)."""
    b = bridge()
    b.stream(5)
    q = unit_yaw(START[2])
    u_far = b.pose(q=[1.01 * v for v in q])
    u_zero = b.pose(q=[0.0, 0.0, 0.0, 0.0])
    u_near = b.pose(q=[(1.0 + 5e-4) * v for v in q])
    b.stream(5)
    st = b.settle()
    assert st.poses_rejected == 2
    assert b.commands_for(u_far) == [] and b.commands_for(u_zero) == []
    near = b.commands_for(u_near)
    assert len(near) == 1 and bridge_bits(near[0].status) & lcmlog.BRIDGE_ZERO_COMMAND == 0
    assert_all_finite(b)


def test_out_of_order_and_duplicate_utime(bridge: Callable[..., Bridge]) -> None:
    b = bridge()
    utimes = b.stream(10)
    u_old = b.pose(utime=utimes[-1] - 5000)  # older than the last accepted
    u_dup = b.pose(utime=utimes[-1])  # duplicate
    b.pose(utime=utimes[-1], x=START[0] + 0.05)  # duplicate utime, other content
    after = b.stream(5)
    st = b.settle()
    assert st.out_of_order == 3
    assert st.poses_received == 18 and st.poses_rejected == 0
    assert b.commands_for(u_old) == []
    # The original pose's command only (a loaded machine may add a watchdog zero command
    # carrying the last accepted utime).
    assert len([c for c in b.commands_for(u_dup)
                if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]) == 1
    assert all(len(b.control_commands_for(u)) == 1 for u in after)
    assert len(b.control_commands()) == 15
    assert_all_finite(b)


def test_malformed_packets_are_counted(bridge: Callable[..., Bridge]) -> None:
    """Garbage on the frame and the pose channel, a truncated frame, trailing bytes and a
    frame with a forged body count: each a decode error, never a crash or a command."""
    b = bridge()
    b.stream(5)
    good = b.frame()
    forged = bytearray(b.frame())
    forged[24:28] = (10**6).to_bytes(4, "big")  # nbodies after fingerprint, utime, seq
    bad = [("MOCAP", b"garbage"), ("MOCAP_POSE", b"garbage"), ("MOCAP", good[:-3]),
           ("MOCAP", good + b"\0"), ("MOCAP", bytes(forged)), ("MOCAP_POSE", good)]
    for channel, data in bad:
        b.lc.publish(channel, data)
        b.pump(0.002)
    after = b.stream(5)
    st = b.settle()
    assert st.decode_errors == len(bad)
    assert st.poses_received == 10 and st.poses_rejected == 0
    assert len(b.control_commands()) == 10
    assert all(len(b.control_commands_for(u)) == 1 for u in after)
    assert b.proc.poll() is None
    assert_all_finite(b)


def test_watchdog_zero_command_and_recovery(bridge: Callable[..., Bridge]) -> None:
    timeout = 0.1
    b = bridge("--watchdog", str(timeout))
    before = b.stream(30)
    t_last = b.published_at
    b.pump(0.6)
    tripped = [(t, c) for t, c in b.commands if bridge_bits(c.status) & BITS["watchdog"]]
    assert tripped, "no watchdog command"
    t_trip, first = tripped[0]
    # Zero after the timeout, never before it, and within a few watchdog periods of it (the
    # slack is for a loaded machine; a watchdog that does not trip fails above, one that
    # trips late by more than 2.5 periods fails here).
    assert timeout - 0.005 <= t_trip - t_last <= timeout + 2.5 * timeout, t_trip - t_last
    assert_zero(first)
    # Zero commands go on while tripped.
    assert all(bridge_bits(c.status) & BITS["watchdog"] for t, c in b.commands if t > t_trip)
    assert all(c.u == 0.0 and c.w == 0.0 for _, c in tripped)
    assert len(tripped) >= 10  # at rate_hz = 1 / dt = 100 Hz for >= 0.25 s, ticks may be late
    st = b.settle()
    assert st.watchdog_trips == 1
    t_before = next(s.t for s in b.statuses if int(s.utime) == before[-1]
                    and not bridge_bits(s.status) & lcmlog.BRIDGE_ZERO_COMMAND)

    resumed = b.stream(10)
    b.settle()
    first_back = b.commands_for(resumed[0])
    assert len(first_back) == 1
    bits = bridge_bits(first_back[0].status)
    assert bits & BITS["resumed"] and not bits & BITS["watchdog"]
    assert abs(first_back[0].u) > 0.01  # control resumes
    later = [c for u in resumed[1:] for c in b.commands_for(u)]
    assert all(bridge_bits(c.status) == 0 for c in later)
    # restart = "resume": the controller clock ran on through the gap.
    t_back = next(s.t for s in b.statuses if int(s.utime) == resumed[0]
                  and not bridge_bits(s.status) & lcmlog.BRIDGE_ZERO_COMMAND)
    assert t_back - t_before == pytest.approx((resumed[0] - before[-1]) * 1e-6, abs=1e-9)
    assert b.statuses[-1].watchdog_trips == 1
    assert_all_finite(b)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_publishes_zero_command_and_exits_0(bridge: Callable[..., Bridge],
                                                   sig: int) -> None:
    b = bridge()
    b.stream(10)
    assert abs(b.commands[-1][1].u) > 0.01
    rc = b.stop(sig)
    assert rc == 0
    last = b.commands[-1][1]
    assert bridge_bits(last.status) & BITS["shutdown"]
    assert_zero(last)
    b.pump_until(lambda: bool(b.statuses) and b.statuses[-1].seq == last.seq, 1.0)
    st = b.statuses[-1]
    assert st.seq == last.seq and bridge_bits(st.status) & BITS["shutdown"]
    assert st.poses_received == 10
    assert_all_finite(b)


def test_bad_config_is_a_clear_error(tmp_path: Path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(CONFIG.read_text() + "\n[lcm]\nwatchdog_timeout = -1\n")
    r = subprocess.run([str(bridge_path()), "--config", str(cfg)], capture_output=True,
                       text=True, timeout=10)
    assert r.returncode == 2
    assert "lcm.watchdog_timeout" in r.stderr


# ------------------------------------------------------------- hardening (issue 9) ---
# The rerun of the table against the real bridge process: each bad input or clock
# step, then genuine poses; 0 lockouts (control within 1 s), no command caused by an
# implausible input, zero commands on every stop path, every rejected or lost input counted.

U_MAX, W_MAX = 0.4, 2.0  # experiment.toml [controller]


def controlled_once(b: Bridge, utimes: list[int]) -> bool:
    """Each pose got exactly one control command (a loaded machine may add a watchdog zero
    command carrying the last accepted utime: not counted)."""
    return all(len([c for c in b.commands_for(u)
                    if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]) == 1
               for u in utimes)


def stream_config(tmp_path: Path, extra: str = "") -> Path:
    cfg = tmp_path / "stream.toml"
    cfg.write_text(CONFIG.read_text() + '\n[lcm]\nreference_source = "stream"\n' + extra)
    return cfg


def publish_reference(b: Bridge, utime: int, x: float = 0.4, y: float = -0.2,
                      vx: float = 0.0, vy: float = 0.08) -> None:
    from safetrack.lcmtypes import reference_t

    r = reference_t()
    r.utime, r.position, r.velocity = utime, [x, y], [vx, vy]
    b.lc.publish("REFERENCE", bytes(r.encode()))


def publish_obstacle(b: Bridge, utime: int, radius: float, x: float = 1.5) -> None:
    from safetrack.lcmtypes import obstacle_set_t, obstacle_t

    o = obstacle_t()
    o.name, o.position, o.velocity = "box", [x, 1.0], [0.0, 0.0]
    o.radius, o.margin, o.beta = radius, 0.1, 0.01
    s = obstacle_set_t()
    s.utime, s.nobstacles, s.obstacles = utime, 1, [o]
    b.lc.publish("OBSTACLES", bytes(s.encode()))


def caused_commands(b: Bridge, after: float) -> list[Any]:
    """Control commands received after perf_counter `after` that jump by more than 50 % of a
    limit from the previous control command (the robot sits at its start pose in these tests,
    so that genuine input changes the command by a few percent per step at most: a jump is a
    command caused by the bad input)."""
    control = [(t, c) for t, c in b.commands
               if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]
    out = []
    for (_, prev), (t, c) in zip(control, control[1:]):
        if t > after and (abs(c.u - prev.u) > 0.5 * U_MAX or abs(c.w - prev.w) > 0.5 * W_MAX):
            out.append(c)
    return out


def test_future_stamped_pose_is_not_a_lockout(bridge: Callable[..., Bridge]) -> None:
    """A pose stamped one hour ahead (a bit flip, a spoofer): rejected (time_rejected), and
    every later genuine pose is controlled (today: none until a restart)."""
    b = bridge()
    b.stream(20)
    now = time.time_ns() // 1000
    u_bad = b.pose(utime=now + 3_600_000_000)
    b.last_utime = now  # genuine poses go on from the wall clock
    after = b.stream(50)
    st = b.settle()
    assert b.commands_for(u_bad) == []
    assert controlled_once(b, after)
    assert st.time_rejected == 1 and st.resyncs == 0
    assert_all_finite(b)


@pytest.mark.parametrize("step_s", [-2.0, -5.0, 5.0])
def test_mocap_clock_step_recovers_within_a_second(bridge: Callable[..., Bridge],
                                                   step_s: float) -> None:
    """The mocap clock steps back 2 s / 5 s or forward 5 s: control resumes after
    resync_after (4) poses (today: zero commands for 2.007 s / 5.002 s, or never)."""
    b = bridge()
    b.stream(20)
    offset = int(step_s * 1e6)
    t_step = time.perf_counter()
    stepped: list[int] = []
    for _ in range(100):
        u = time.time_ns() // 1000 + offset
        stepped.append(b.pose(utime=u))
    b.settle()
    controlled = [t for t, c in b.commands if int(c.utime) in set(stepped)
                  and not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]
    assert controlled, "no control after the clock step"
    outage = controlled[0] - t_step
    assert outage < 1.0, outage
    st = b.statuses[-1]
    assert st.resyncs == 1
    assert st.out_of_order + st.time_rejected == 3
    assert not caused_commands(b, t_step)
    assert_all_finite(b)


def test_second_publisher_is_detected_and_stops_the_robot(bridge: Callable[..., Bridge]) -> None:
    """A second publisher on MOCAP 20 ms ahead of the mocap (today it gets 300 of 300
    commands): at most the few commands before the detection, then zero commands with
    multiple_sources and pose_publishers = 2 until it stops; control back within 1 s."""
    b = bridge()
    b.stream(20)
    spoof_seq = 100_000
    spoofed: list[int] = []
    for _ in range(300):
        b.pose()
        now = time.time_ns() // 1000
        spoof_seq += 1
        f = mocap_frame_t()
        p = mocap_pose_t()
        p.utime, p.seq, p.body = now + 20_000, spoof_seq, "robot"
        p.position = [START[0] + 0.02, START[1], 0.0]
        p.orientation, p.valid = unit_yaw(START[2]), True
        f.utime, f.seq, f.nbodies, f.bodies = p.utime, spoof_seq, 1, [p]
        b.lc.publish("MOCAP", bytes(f.encode()))
        spoofed.append(p.utime)
    b.pump(0.05)
    driven = [c for u in spoofed for c in b.commands_for(u)
              if not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]
    assert len(driven) <= 4, len(driven)
    st = b.settle()
    assert st.source_conflicts >= 1
    assert st.pose_publishers == 2
    # (the last status may be a watchdog one once the poses stop)
    assert any(bridge_bits(s.status) & BITS["multiple_sources"] for s in b.statuses)
    t_stop = time.perf_counter()
    after = b.stream(120)
    back = [t for t, c in b.commands if t > t_stop and int(c.utime) in set(after)
            and not bridge_bits(c.status) & lcmlog.BRIDGE_ZERO_COMMAND]
    assert back and back[0] - t_stop < 1.0
    assert b.settle().pose_publishers == 1
    assert_all_finite(b)


@pytest.mark.parametrize("bad", ["teleport_10m", "x_1e300", "y_minus_1e300"])
def test_implausible_pose_never_moves_the_robot(bridge: Callable[..., Bridge], bad: str) -> None:
    """A 10 m pose teleport and positions of 1e300 (today: a saturated full-speed command):
    no command from them, counted in implausible, control goes on."""
    b = bridge()
    b.stream(20)
    t_bad = time.perf_counter()
    kw: dict[str, Any] = {"teleport_10m": {"x": START[0] + 10.0},
                          "x_1e300": {"x": 1e300}, "y_minus_1e300": {"y": -1e300}}[bad]
    u_bad = b.pose(**kw)
    after = b.stream(20)
    st = b.settle()
    assert b.commands_for(u_bad) == []
    assert st.implausible == 1
    assert controlled_once(b, after)
    assert not caused_commands(b, t_bad)
    assert_all_finite(b)


def test_absurd_obstacle_and_reference_are_rejected(bridge: Callable[..., Bridge],
                                                    tmp_path: Path) -> None:
    """An obstacle radius of 1e300, a reference at 1e300 or with a speed of 1e300 (today: a
    saturated command): rejected (implausible), the commands are those of the genuine input."""
    b = bridge(config=stream_config(tmp_path))
    for _ in range(20):
        publish_reference(b, time.time_ns() // 1000)
        b.pose()
    ok = b.settle()
    assert not bridge_bits(ok.status) & lcmlog.BRIDGE_ZERO_COMMAND
    t_bad = time.perf_counter()
    now = time.time_ns() // 1000
    publish_obstacle(b, now, 1e300)
    publish_obstacle(b, now + 1, 50.0)
    publish_reference(b, now + 2, x=1e300)
    publish_reference(b, now + 3, vx=1e300)
    publish_reference(b, now + 4, x=40.0)  # inside the arena, a 40 m jump
    for _ in range(20):
        publish_reference(b, time.time_ns() // 1000)
        b.pose()
    st = b.settle()
    assert st.implausible == 5
    assert st.nobstacles == 1  # only the configured obstacle
    assert abs(st.p_d[0] - 0.4) < 1e-9
    assert not caused_commands(b, t_bad)
    assert not bridge_bits(st.status) & lcmlog.BRIDGE_ZERO_COMMAND
    assert_all_finite(b)


def test_extreme_utimes_are_harmless(bridge: Callable[..., Bridge]) -> None:
    """utimes near INT64_MIN / MAX (today: signed overflow in 5 differences): rejected or
    resynchronised, never a crash or a non-finite command."""
    b = bridge()
    b.stream(10)
    for u in (2**63 - 1, -(2**63), 2**63 - 2, -(2**63) + 1, 0, 1):
        b.pose(utime=u)
    b.last_utime = time.time_ns() // 1000
    after = b.stream(20)
    st = b.settle()
    assert b.proc.poll() is None
    assert controlled_once(b, after[-10:])
    assert st.time_rejected + st.out_of_order >= 5
    assert_all_finite(b)


def test_a_stalled_bridge_keeps_the_mocap_time_base(bridge: Callable[..., Bridge]) -> None:
    """The bridge process stops for 0.3 s (SIGSTOP: a loaded machine) while the mocap streams at
    100 Hz: the queued poses are a backlog, not a mocap clock step. The controller time stays
    t = t0 + (utime - utime0) * 1e-6 (before: shifted by about -0.26 s for the rest of the run)."""
    b = bridge("--watchdog", "1.0")
    b.stream(30)
    b.proc.send_signal(signal.SIGSTOP)
    try:
        b.stream(30)  # 0.3 s of poses queue up in the socket
    finally:
        b.proc.send_signal(signal.SIGCONT)
    b.stream(30)
    st = b.settle()
    assert st.watchdog_trips == 0
    control = [s for s in b.statuses if not bridge_bits(s.status) & lcmlog.BRIDGE_ZERO_COMMAND]
    assert len(control) >= 60
    offsets = [s.t - int(s.utime) * 1e-6 for s in control]
    assert max(offsets) - min(offsets) < 1e-3, (min(offsets), max(offsets))
    assert b.control_commands()[-1].utime == b.last_utime


def test_flood_losses_are_counted_from_seq(bridge: Callable[..., Bridge]) -> None:
    """Poses that never reach the bridge (a 20 kHz flood, or gaps in seq): missed_frames +
    poses_received = frames sent."""
    b = bridge()
    b.stream(5)
    b.seq += 7  # 7 frames lost upstream
    b.stream(5)
    st = b.settle()
    assert st.missed_frames == 7
    assert st.pose_source == 1  # the mocap_frame channel
    n = 4000
    t0 = time.perf_counter()
    for k in range(n):
        b.lc.publish("MOCAP", b.frame())  # stamped with the wall clock, seq + 1
        if k % 200 == 0:
            b.pump(0)
    rate = n / (time.perf_counter() - t0)
    b.pump(0.3)
    b.last_utime = time.time_ns() // 1000
    b.stream(3)
    st = b.settle()
    # Every frame sent is received or counted missing; a received frame counted twice (received,
    # then within the seq gap of the next accepted one) was rejected: bounded by the rejections.
    sent = 10 + n + 3 + 7
    total = st.poses_received + st.missed_frames
    rejected = st.poses_rejected + st.out_of_order + st.time_rejected + st.implausible
    assert sent <= total <= sent + rejected, (st.poses_received, st.missed_frames, rejected, rate)
    assert st.poses_received > 0 and st.missed_frames >= 7
    assert_all_finite(b)


def test_commands_carry_publish_time_and_expiry(bridge: Callable[..., Bridge]) -> None:
    b = bridge()
    b.stream(10)
    for _, c in b.commands:
        assert c.valid_for_us == 30_000  # 3 / rate_hz, rate_hz = 1 / dt = 100 Hz
        assert abs(c.publish_utime - time.time_ns() // 1000) < 10_000_000
    last = b.commands[-1][1]
    assert 0 <= time.time_ns() // 1000 - last.publish_utime < 2_000_000


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGQUIT, signal.SIGPIPE])
def test_every_stop_signal_publishes_zero(bridge: Callable[..., Bridge], sig: int) -> None:
    """SIGHUP (ssh disconnect), SIGQUIT and SIGPIPE (today: the last non-zero command stands):
    a zero command with the shutdown bit within one watchdog period, exit 128 + signal."""
    b = bridge()
    b.stream(10)
    assert abs(b.commands[-1][1].u) > 0.01
    t_sig = time.perf_counter()
    b.proc.send_signal(sig)
    assert b.pump_until(lambda: bool(bridge_bits(b.commands[-1][1].status) & BITS["shutdown"]),
                        2.0)
    t_zero = next(t for t, c in b.commands if bridge_bits(c.status) & BITS["shutdown"])
    # Within one watchdog period (0.05 s) of the signal's delivery; the wall-clock bound allows
    # for a loaded machine (delivery and scheduling), a lost zero command fails above.
    assert t_zero - t_sig < 0.5, t_zero - t_sig
    assert_zero(b.commands[-1][1])
    assert b.proc.wait(5.0) == 128 + sig


def test_sigkill_leaves_an_expiring_command(bridge: Callable[..., Bridge]) -> None:
    """SIGKILL cannot publish: the last command expires 30 ms after its publication (the
    arena test checks that the simulated robot stops on its own)."""
    b = bridge()
    b.stream(10)
    b.proc.kill()
    b.proc.wait(5.0)
    last = b.commands[-1][1]
    assert abs(last.u) > 0.01 and last.valid_for_us == 30_000


@pytest.mark.parametrize("setting,key", [("rate_hz = 1e-12", "lcm.rate_hz"),
                                         ("watchdog_timeout = 1e9", "lcm.watchdog_timeout"),
                                         ("watchdog_timeout = 1e12", "lcm.watchdog_timeout"),
                                         ("command_expiry = 1e6", "lcm.command_expiry")])
def test_timing_settings_are_bounded(tmp_path: Path, setting: str, key: str) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(CONFIG.read_text() + f"\n[lcm]\n{setting}\n")
    r = subprocess.run([str(bridge_path()), "--config", str(cfg)], capture_output=True,
                       text=True, timeout=10)
    assert r.returncode == 2
    assert key in r.stderr and "out of range; allowed: [" in r.stderr
    r = subprocess.run([str(bridge_path()), "--config", str(CONFIG), "--rate", "1e-12"],
                       capture_output=True, text=True, timeout=10)
    assert r.returncode == 2 and "lcm.rate_hz" in r.stderr


def test_channel_prefix(bridge: Callable[..., Bridge], tmp_path: Path) -> None:
    """lcm.channel_prefix puts a robot's traffic on its own channels: the default channels
    stay silent, R1_* carry it."""
    url = udpm_url(free_udpm_port())
    lc = lcm.LCM(url)
    got: dict[str, int] = {"R1_WHEEL_COMMAND": 0, "WHEEL_COMMAND": 0}
    for ch in got:
        lc.subscribe(ch, lambda c, _d: got.__setitem__(c, got[c] + 1))
    p = subprocess.Popen([str(bridge_path()), "--config", str(CONFIG), "--lcm-url", url,
                          "--channel-prefix", "R1_", "--quiet"])
    try:
        end = time.monotonic() + 5
        while got["R1_WHEEL_COMMAND"] < 5 and time.monotonic() < end:
            lc.handle_timeout(50)
    finally:
        p.terminate()
        p.wait(5)
    assert got["R1_WHEEL_COMMAND"] >= 5 and got["WHEEL_COMMAND"] == 0
