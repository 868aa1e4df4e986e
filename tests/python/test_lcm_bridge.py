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

    def __init__(self, log_dir: Path, *args: str) -> None:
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
            [str(bridge_path()), "--config", str(CONFIG), "--lcm-url", self.url, *args],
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

    def make(*args: str) -> Bridge:
        b = Bridge(tmp_path, *args)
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
    assert all(len(b.commands_for(u)) == 1 for u in after)  # and control goes on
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
    assert len(b.commands_for(u_dup)) == 1  # the original pose's command only
    assert all(len(b.commands_for(u)) == 1 for u in after)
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
    assert all(len(b.commands_for(u)) == 1 for u in after)
    assert b.proc.poll() is None
    assert_all_finite(b)


def test_watchdog_zero_command_and_recovery(bridge: Callable[..., Bridge]) -> None:
    timeout = 0.1
    b = bridge("--watchdog", str(timeout))
    before = b.stream(30)
    t_last = b.published_at
    b.pump(0.4)
    tripped = [(t, c) for t, c in b.commands if bridge_bits(c.status) & BITS["watchdog"]]
    assert tripped, "no watchdog command"
    t_trip, first = tripped[0]
    # Zero within the timeout (+ scheduling slack), not before it.
    assert timeout - 0.005 <= t_trip - t_last <= timeout + 0.04, t_trip - t_last
    assert_zero(first)
    # Zero commands go on while tripped.
    assert all(bridge_bits(c.status) & BITS["watchdog"] for t, c in b.commands if t > t_trip)
    assert all(c.u == 0.0 and c.w == 0.0 for _, c in tripped)
    assert len(tripped) >= 20  # at rate_hz = 1 / dt = 100 Hz for ~0.3 s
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
