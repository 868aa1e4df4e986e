"""Smoke test of safetrack-bridge over real LCM (loopback multicast, its own udpm port).

Starts the installed ``safetrack-bridge`` on the shipped experiment scenario, publishes
``mocap_frame_t`` poses with the generated Python types (``safetrack.lcmtypes``), checks that
``wheel_command_t`` commands and ``controller_status_t`` telemetry come back, then stops it with
SIGTERM (a final zero command, exit status 0). The bridge must be installed (``pip install .``
puts it next to the interpreter): a missing executable is a failure, not a skip.

In a private network namespace loopback multicast needs ``ip link set lo up; ip route replace
224.0.0.0/4 dev lo`` first.
"""

from __future__ import annotations

import math
import select
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import lcm
import pytest
from safetrack.lcmtypes import (
    controller_status_t,
    mocap_frame_t,
    mocap_pose_t,
    wheel_command_t,
)

URL = "udpm://239.255.76.67:7701?ttl=0"
EXPERIMENT = (
    Path(__file__).resolve().parents[2] / "python" / "safetrack" / "data" / "experiment.toml"
)
BRIDGE_SHIFT = 16
WAITING, WATCHDOG, SHUTDOWN = 1 << 0, 1 << 1, 1 << 6


def bridge_executable() -> str:
    """safetrack-bridge next to this interpreter (the environment's scripts dir), else on PATH."""
    here = Path(sys.executable).parent / "safetrack-bridge"
    if here.is_file():
        return str(here)
    found = shutil.which("safetrack-bridge")
    if found is None:
        pytest.fail(
            "safetrack-bridge is not installed next to the interpreter nor on PATH "
            "(pip install . builds and installs it; see SAFETRACK_BUILD_BRIDGE)"
        )
    return found


class Link:
    """A Python LCM end point that records the bridge's commands and status messages."""

    def __init__(self, url: str) -> None:
        self.lc = lcm.LCM(url)
        self.commands: list[wheel_command_t] = []
        self.statuses: list[controller_status_t] = []
        self.lc.subscribe(
            "WHEEL_COMMAND", lambda _c, d: self.commands.append(wheel_command_t.decode(d))
        )
        self.lc.subscribe(
            "CONTROLLER_STATUS", lambda _c, d: self.statuses.append(controller_status_t.decode(d))
        )

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            ready, _, _ = select.select([self.lc.fileno()], [], [], left)
            if ready:
                self.lc.handle()

    def publish_pose(self, seq: int, x: float, y: float, yaw: float) -> int:
        body = mocap_pose_t()
        body.utime = int(time.time() * 1e6)
        body.seq = seq
        body.body = "robot"
        body.position = [x, y, 0.05]
        body.orientation = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]  # (w, x, y, z)
        body.valid = True
        frame = mocap_frame_t()
        frame.utime = body.utime
        frame.seq = seq
        frame.bodies = [body]
        frame.nbodies = 1
        self.lc.publish("MOCAP", frame.encode())
        return body.utime


@pytest.fixture
def bridge(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], Path]]:
    assert EXPERIMENT.is_file(), EXPERIMENT
    log = tmp_path / "bridge.log"
    with log.open("w") as err:
        proc = subprocess.Popen(
            [
                bridge_executable(),
                "--config",
                str(EXPERIMENT),
                "--lcm-url",
                URL,
                "--duration",
                "60",
            ],
            stdout=subprocess.DEVNULL,
            stderr=err,
            text=True,
        )
    try:
        yield proc, log
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def test_bridge_commands_come_back_and_sigterm_stops_it(
    bridge: tuple[subprocess.Popen[str], Path],
) -> None:
    proc, log = bridge
    link = Link(URL)
    # Before any pose: zero commands at rate_hz (1 / scenario.dt = 100 Hz), "waiting".
    deadline = time.monotonic() + 5.0
    while not link.commands and time.monotonic() < deadline:
        link.pump(0.05)
    assert link.commands, f"no command from the bridge within 5 s; log:\n{log.read_text()}"
    assert all(c.status >> BRIDGE_SHIFT == WAITING and c.u == 0.0 for c in link.commands)

    # 1 s of poses at 100 Hz, the robot held at the scenario's initial pose.
    link.commands.clear()
    link.statuses.clear()
    sent: list[int] = []
    for k in range(100):
        sent.append(link.publish_pose(k, 0.0, -0.5, math.pi / 2))
        link.pump(0.01)
    link.pump(0.2)

    controlled = [c for c in link.commands if c.status >> BRIDGE_SHIFT == 0]
    assert len(controlled) >= 95, (
        f"{len(controlled)} commands for 100 poses; log:\n{log.read_text()}"
    )
    assert {c.utime for c in controlled} <= set(sent)
    for c in controlled:
        assert c.nwheels == 4
        assert all(math.isfinite(s) for s in c.wheel_speed)
        assert math.isfinite(c.u) and math.isfinite(c.w)
    assert any(c.u > 0.0 for c in controlled)  # the reference is ahead: drive
    # After the poses stopped: the watchdog (50 ms) gave zero commands.
    assert link.commands[-1].status >> BRIDGE_SHIFT == WATCHDOG
    assert link.commands[-1].u == 0.0

    by_seq = {s.seq: s for s in link.statuses}
    for c in controlled:
        s = by_seq[c.seq]
        assert s.utime == c.utime
        assert 0 <= s.latency_us < 100_000
        assert s.compute_us >= 0
        assert s.nobstacles == 1 and s.h[0] > 0.0
    last = link.statuses[-1]
    assert last.poses_received == 100
    assert last.poses_rejected == last.out_of_order == last.decode_errors == 0
    assert last.watchdog_trips == 1

    # SIGTERM: a final zero command (shutdown bit) and exit status 0.
    link.commands.clear()
    link.statuses.clear()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0
    link.pump(0.3)
    assert link.commands, "no final command after SIGTERM"
    final = link.commands[-1]
    assert final.status >> BRIDGE_SHIFT & SHUTDOWN
    assert final.u == 0.0 and final.w == 0.0 and all(s == 0.0 for s in final.wheel_speed)
    # The loop allocated nothing after start-up (LCM's receive and publish paths included).
    assert link.statuses[-1].allocations == 0, log.read_text()
    assert "SIGTERM" in log.read_text()


def test_bridge_bad_config_exits_2_naming_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(EXPERIMENT.read_text() + '\n[lcm]\nmdoe = "on_pose"\n')
    run = subprocess.run(
        [bridge_executable(), "--config", str(bad)], capture_output=True, text=True, timeout=30
    )
    assert run.returncode == 2
    assert "lcm.mdoe: unknown key" in run.stderr
    assert 'did you mean "mode"' in run.stderr

    run = subprocess.run(
        [bridge_executable(), "--help"], capture_output=True, text=True, timeout=30
    )
    assert run.returncode == 0 and "--config FILE" in run.stdout
    run = subprocess.run(
        [bridge_executable(), "--config", str(EXPERIMENT), "--print-config", "--preset", "robust"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert run.returncode == 0, run.stderr
    assert "iota = 12.0" in run.stdout  # the robust preset merged into [controller]
