"""The simulated arena (``safetrack arena``) as a real process over LCM, the test playing the
robot's controller: kinematics from the wheel speeds, wheel-speed limits, command delay, and the
motion-capture model (noise, latency, dropouts). Each test on its own loopback udpm port."""

from __future__ import annotations

import json
import math
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import pytest
import safetrack as st
from safetrack.lab.arena import integrate_twist
from safetrack.lab.hil import free_udpm_port, udpm_url
from safetrack.lab.lcmlog import yaw_from_quaternion
from safetrack.lcmtypes import mocap_frame_t, wheel_command_t
from safetrack.scenarios import load_scenario

SCENARIO = load_scenario("experiment")
START = np.asarray(SCENARIO.initial_pose, dtype=float)
WHEELS = SCENARIO.wheels


class Lab:
    """The arena process and the test's end point: records frames (with their wall-clock
    receipt) and answers each frame with `speeds` (None: no answer)."""

    def __init__(self, tmp_path: Path, *args: str, speeds: Any = None,
                 bad_first_at: int | None = None, valid_for_us: int = 0,
                 answer_until: int | None = None) -> None:
        self.url = udpm_url(free_udpm_port())
        self.lc = lcm.LCM(self.url)
        self.frames: list[tuple[int, Any]] = []
        self.truth: list[Any] = []
        self.speeds = speeds
        self.bad_first_at = bad_first_at
        self.valid_for_us = valid_for_us  # 0: commands without expiry (an older bridge)
        self.answer_until = answer_until  # stop answering after this frame (a killed bridge)
        self.seq = 0
        self.lc.subscribe("MOCAP", self._on_frame)
        self.lc.subscribe("ARENA_TRUTH", lambda _c, d: self.truth.append(mocap_frame_t.decode(d)))
        self.stats_path = tmp_path / "arena.json"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "safetrack.cli.lab", "arena", "--scenario", "experiment",
             "--lcm-url", self.url, "--stats", str(self.stats_path), "--quiet", *args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

    def _command(self, utime: int, speeds: Any) -> bytes:
        self.seq += 1
        c = wheel_command_t()
        c.utime, c.seq = utime, self.seq
        c.nwheels = len(speeds)
        c.wheel_speed = [float(v) for v in speeds]
        c.publish_utime = time.time_ns() // 1000
        c.valid_for_us = self.valid_for_us
        return bytes(c.encode())

    def _on_frame(self, _channel: str, data: bytes) -> None:
        f = mocap_frame_t.decode(data)
        self.frames.append((time.time_ns() // 1000, f))
        if self.speeds is None or (self.answer_until is not None and f.seq > self.answer_until):
            return
        if self.bad_first_at is not None and f.seq == self.bad_first_at:
            self.lc.publish("WHEEL_COMMAND", self._command(f.utime, [1.0, 1.0]))  # 2 wheels
        self.lc.publish("WHEEL_COMMAND", self._command(f.utime, self.speeds))

    def run(self, timeout: float = 30.0) -> dict[str, Any]:
        end = time.monotonic() + timeout
        fd = self.lc.fileno()
        while self.proc.poll() is None and time.monotonic() < end:
            if select.select([fd], [], [], 0.01)[0]:
                self.lc.handle()
        while select.select([fd], [], [], 0.05)[0]:
            self.lc.handle()
        if self.proc.poll() is None:
            self.proc.kill()
            pytest.fail("the arena did not finish")
        out = self.proc.stdout.read().decode() if self.proc.stdout else ""
        # The arena exits 1 when the robot was never controlled (no command answered a frame).
        assert self.proc.returncode == (0 if self.speeds is not None else 1), out
        return dict(json.loads(self.stats_path.read_text()))


def body(frame: Any, name: str) -> Any:
    return next(b for b in frame.bodies if b.body == name)


def pose_of(b: Any) -> np.ndarray:
    return np.array([b.position[0], b.position[1], yaw_from_quaternion(b.orientation)[0]])


@pytest.mark.parametrize("kinematics", ["mecanum", "unicycle"])
def test_lockstep_kinematics_and_wheel_limit(tmp_path: Path, kinematics: str) -> None:
    """Wheel speeds -> forward kinematics -> exact integration; a wheel above the limit is
    clipped; a command with the wrong wheel count is ignored."""
    limit = 8.0
    speeds = np.asarray(WHEELS.inverse(0.3, 0.1, 0.5))  # vx, vy (mecanum slides), w
    assert np.max(np.abs(speeds)) > limit
    lab = Lab(tmp_path, "--duration", "1.0", "--rate", "100", "--lockstep",
              "--wheel-speed-limit", str(limit), "--kinematics", kinematics,
              speeds=speeds, bad_first_at=5)
    stats = lab.run()
    assert stats["published"] == stats["frames"] == 101
    assert stats["lost"] == 0 and stats["commands_rejected"] == 1
    vx, vy, w = (float(v) for v in WHEELS.forward(np.clip(speeds, -limit, limit)))
    if kinematics == "unicycle":
        vy = 0.0
    assert len(lab.truth) == 101
    for k, f in enumerate(lab.truth):
        expected = integrate_twist(START, vx, vy, w, k / 100.0)
        got = pose_of(body(f, "robot"))
        assert got[:2] == pytest.approx(expected[:2], abs=1e-12)
        assert math.remainder(got[2] - expected[2], 2 * math.pi) == pytest.approx(0, abs=1e-12)


def test_integrate_twist_is_the_unicycle_arc() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        pose = rng.uniform(-3, 3, 3)
        u, w, dt = rng.uniform(-1, 1), rng.choice([0.0, 1e-12, rng.uniform(-2, 2)]), 0.1
        np.testing.assert_allclose(integrate_twist(pose, u, 0.0, w, dt),
                                   st.integrate_exact(pose, u, w, dt), atol=1e-12)


def test_command_delay(tmp_path: Path) -> None:
    """Not lockstep: a command acts command_delay after its receipt."""
    delay = 0.2
    speeds = np.asarray(WHEELS.inverse(0.2, 0.0, 0.0))
    lab = Lab(tmp_path, "--duration", "0.6", "--rate", "100", "--command-delay", str(delay),
              speeds=speeds)
    stats = lab.run()
    assert stats["lost"] == 0
    moved = [k for k, f in enumerate(lab.truth)
             if np.linalg.norm(pose_of(body(f, "robot"))[:2] - START[:2]) > 0]
    t_first = moved[0] / 100.0
    assert delay < t_first <= delay + 0.03, t_first  # frame 0's command, + delay, + latency
    # Then at 0.2 m/s along the start heading.
    last = pose_of(body(lab.truth[-1], "robot"))
    travelled = float(np.linalg.norm(last[:2] - START[:2]))
    assert travelled == pytest.approx(0.2 * (0.6 - t_first), abs=0.2 * 0.02)


def test_noise_latency_dropout(tmp_path: Path) -> None:
    noise, yaw_noise, dropout, latency = 0.01, 0.02, 0.3, 0.02
    lab = Lab(tmp_path, "--duration", "2.0", "--rate", "100", "--position-noise", str(noise),
              "--yaw-noise", str(yaw_noise), "--dropout", str(dropout), "--latency",
              str(latency), "--seed", "5")
    stats = lab.run()
    n = 201
    assert stats["frames"] == n == len(lab.truth)
    assert stats["published"] + stats["dropped"] == n
    assert stats["published"] == len(lab.frames)
    assert 0.18 < stats["dropped"] / n < 0.42
    # Truth: the robot stays at its start pose (no command); the obstacle body is there too.
    for f in lab.truth:
        assert pose_of(body(f, "robot")) == pytest.approx(START, abs=1e-12)
        assert list(body(f, "obstacle").position[:2]) == pytest.approx(
            list(SCENARIO.obstacles[0].position), abs=1e-12)
    meas = np.array([pose_of(body(f, "robot")) for _, f in lab.frames])
    err = meas - START
    err[:, 2] = np.remainder(err[:, 2] + np.pi, 2 * np.pi) - np.pi
    assert np.std(err[:, 0]) == pytest.approx(noise, rel=0.3)
    assert np.std(err[:, 1]) == pytest.approx(noise, rel=0.3)
    assert np.std(err[:, 2]) == pytest.approx(yaw_noise, rel=0.3)
    assert np.all(np.abs(np.mean(err, axis=0)) < 0.005)
    # Published `latency` after the measurement instant (the utime, wall clock).
    delays = np.array([rx - f.utime for rx, f in lab.frames]) * 1e-6
    assert latency <= np.median(delays) < latency + 0.01
    # Frame numbers: the truth's, with the dropped ones missing.
    seqs = [f.seq for _, f in lab.frames]
    assert seqs == sorted(seqs) and set(seqs) <= set(range(n))
    assert [f.utime for f in lab.truth] == sorted(f.utime for f in lab.truth)


@pytest.mark.parametrize("lockstep", [False, True])
def test_stale_command_stops_the_robot(tmp_path: Path, lockstep: bool) -> None:
    """The commands stop after frame 30 (a bridge killed by SIGKILL): with valid_for_us =
    30 ms the arena stops the robot on its own 30 ms after the last command, as the README asks
    of a robot's firmware; without an expiry it would drive on at the last speed."""
    rate, speed, last_frame = 100.0, 0.3, 30
    speeds = np.asarray(WHEELS.inverse(speed, 0.0, 0.0))
    args = ["--duration", "0.8", "--rate", str(rate)] + (["--lockstep"] if lockstep else [])
    lab = Lab(tmp_path, *args, speeds=speeds, valid_for_us=30_000, answer_until=last_frame)
    stats = lab.run()
    assert stats["commands_expired"] == 1
    x = np.array([pose_of(body(f, "robot"))[1] for f in lab.truth])  # heading +y
    # Moving until the last command + its validity, then standing still.
    t_stop = last_frame / rate + 0.03
    k_stop = int(math.ceil(t_stop * rate)) + (0 if lockstep else 3)  # + receipt latency
    assert x[k_stop] - x[last_frame] > 0.5 * speed * 0.03
    assert np.all(x[k_stop:] == x[k_stop])
    travelled = x[-1] - x[0]
    assert travelled == pytest.approx(speed * t_stop, abs=speed * (0.005 if lockstep else 0.04))

    lab2 = Lab(tmp_path, *args, speeds=speeds, valid_for_us=0, answer_until=last_frame)
    stats2 = lab2.run()
    assert stats2["commands_expired"] == 0
    y2 = [pose_of(body(f, "robot"))[1] for f in lab2.truth]
    assert y2[-1] - y2[0] == pytest.approx(speed * 0.8, abs=0.05)  # drives on


def test_arena_without_a_bridge_says_what_to_check() -> None:
    """No command ever arrives (no bridge on this URL): the arena says to check the URL."""
    import subprocess
    import sys

    url = udpm_url(free_udpm_port())
    proc = subprocess.run(
        [sys.executable, "-m", "safetrack.cli.lab", "arena", "--scenario", "experiment",
         "--lcm-url", url, "--duration", "0.3"],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert "no command arrived on 'WHEEL_COMMAND'" in proc.stderr, proc.stderr
    assert url in proc.stderr
    assert proc.returncode == 1  # the robot was never controlled: a failed run
