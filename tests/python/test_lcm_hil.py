"""The experiment scenario closed over LCM: safetrack-bridge + the arena + lcm-logger as real
processes (``safetrack.lab.hil.run_hil``), each run on its own loopback udpm port.

- ``realtime``: the whole scenario (45 s, 120 Hz motion capture) as ``safetrack hil`` runs it:
  commands act when the arena receives them. No collision, both errors inside their flexible
  bounds, no lost message; the logged commands equal a Python ``Controller`` replayed on the
  logged poses (to 1e-9), and the run agrees with ``safetrack.simulate`` at the same rate
  (dt = 1/120 s, exact integrator) within 5 mm in position, 0.02 m/s in u and 0.1 rad/s in w
  (measured on a quiet 2-core machine: 0.2 mm, 1e-4 m/s, 4e-3 rad/s; the difference is the
  ~0.1 ms pose -> command latency, during which the previous command still acts).
- ``lockstep``: the first 20 s (the approach and the avoidance) with each command acting from
  its pose's measurement time, the zero-order hold of ``simulate``: agreement within 1e-6 m,
  1e-6 m/s and 1e-4 rad/s (the remainder is the microsecond rounding of the utimes, which the
  safe law's margin also sees through the hold interval the bridge measures).
- The recorded log replays into ``plot-log`` (also renamed as a real robot's log would be).

The bridge's watchdog is 0.25 s here (0.05 s by default) so that a scheduling stall of a loaded
CI machine does not trip it; test_lcm_bridge.py tests the watchdog itself.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import lcm
import numpy as np
import pytest
import safetrack as st
from safetrack.lab import lcmlog
from safetrack.lab.hil import HilOptions, free_udpm_port, run_hil, udpm_url
from safetrack.plotting.log import FIGURES
from safetrack.scenarios import get_scenario, load_scenario

PRESET = st.scenarios.DEFAULT_PRESET  # what hil runs for experiment (hil.default_preset)
RATE = 120.0
LOCKSTEP_DURATION = 20.0
SUMMARY_KEYS = ("completed", "min_clearance", "worst_margin_e1", "worst_margin_e2", "latency_us",
                "poses_published", "commands_received", "lost", "log")


def run(out: Path, **kw: Any) -> dict[str, Any]:
    opts = HilOptions(scenario="experiment", out=out, lcm_url=udpm_url(free_udpm_port()),
                      quiet=True, watchdog=0.25, **kw)
    return run_hil(opts)


@pytest.fixture(scope="module")
def realtime(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return run(tmp_path_factory.mktemp("hil-realtime"))


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return run(tmp_path_factory.mktemp("hil-lockstep"), lockstep=True,
               duration=LOCKSTEP_DURATION, plots=False)


@pytest.fixture(scope="module")
def scenario() -> Any:
    return get_scenario("experiment", preset=PRESET)


def simulated(scenario: Any, t_final: float) -> Any:
    return st.simulate(scenario.params, scenario.reference, scenario.obstacles,
                       scenario.initial_pose, t_final=t_final, dt=1.0 / RATE,
                       integrator="exact", stop_on=0)


def compare(summary: dict[str, Any], scenario: Any, t_final: float) -> dict[str, float]:
    """Max differences of the bridge's steps (pose used, u, w) from simulate's row at the
    same time (a status the logger missed is skipped, not shifted)."""
    log = lcmlog.read_log(summary["log"])
    s = log.status
    assert s is not None
    c = s.control
    sim = simulated(scenario, t_final)
    k = np.rint((s.t[c] - scenario.t0) * RATE).astype(int)
    keep = k < len(sim.t)
    k = k[keep]
    assert k.size >= 0.99 * t_final * RATE
    t, pose, u, w = s.t[c][keep], s.pose[c][keep], s.u[c][keep], s.w[c][keep]
    return {
        "t": float(np.max(np.abs(t - sim.t[k]))),
        "position": float(np.max(np.hypot(pose[:, 0] - sim.x[k], pose[:, 1] - sim.y[k]))),
        "u": float(np.max(np.abs(u - sim.u[k]))),
        "w": float(np.max(np.abs(w - sim.w[k]))),
    }


def test_summary_schema(realtime: dict[str, Any]) -> None:
    for key in SUMMARY_KEYS:
        assert key in realtime, key
    assert set(realtime["latency_us"]) >= {"median", "p99"}
    on_disk = json.loads((Path(realtime["log"]).parent / "summary.json").read_text())
    assert on_disk["completed"] == realtime["completed"]
    assert on_disk["exit_codes"] == {"arena": 0, "bridge": 0, "logger": 0}
    assert Path(realtime["log"]).is_file()
    assert sorted(Path(f).name for f in realtime["figures"]) == sorted(FIGURES)


def test_closed_loop_completes_safely(realtime: dict[str, Any], scenario: Any) -> None:
    """The wall-clock run: safety and honesty hold under any load; completion, no loss, no
    watchdog trip and a low latency are required when the loop was not starved (the arena
    reports its late ticks; the lockstep run below is strict whatever the load)."""
    r = realtime
    assert r["preset"] == PRESET
    # Whatever the load: never a collision, never a non-finite command, no bad input.
    assert len(r["min_clearance"]) == len(scenario.obstacles) == 1
    assert all(c is not None and c > 0.0 for c in r["min_clearance"])  # no collision
    assert r["nonfinite_commands"] == 0
    assert r["bridge_counters"]["poses_rejected"] == 0
    assert r["bridge_counters"]["decode_errors"] == 0
    assert r["status_bits"].get("filter_active", 0) > 0  # the CBF acted
    # A run reported completed has its errors inside the bounds; a failure says why.
    assert r["completed"] == (not r["failure"])
    if r["completed"]:
        assert r["worst_margin_e1"] > 0.0 and r["worst_margin_e2"] > 0.0  # inside the bounds
    if r["starved"]:
        # Only starvation excuses the strict checks: it is reported (late ticks), and a
        # watchdog trip or a lost frame made the run an honest failure, not a completed one.
        assert r["late_ticks"] > 0
        if r["watchdog_trips_during_run"]:
            assert not r["completed"] and any("watchdog" in f for f in r["failure"]), r["failure"]
        return
    assert r["completed"], r["failure"]
    n = int(round((scenario.t_final - scenario.t0) * RATE)) + 1
    assert r["poses_published"] == n
    assert r["commands_received"] >= n
    assert r["lost"] == 0
    assert r["watchdog_trips_during_run"] == 0
    assert r["latency_us"]["median"] < 5000


def test_logged_commands_replay_exactly(realtime: dict[str, Any], scenario: Any) -> None:
    """A Python Controller stepped on the logged poses gives the logged commands."""
    log = lcmlog.read_log(realtime["log"])
    rep = lcmlog.replay(log, scenario, scenario.params)
    info = (realtime["log_missing"], rep.missing_commands, rep.missing_poses)
    assert rep.missing_poses == 0, info
    assert rep.seq.size >= realtime["control_steps"], info
    assert rep.max_pose_diff < 1e-12, info
    assert rep.max_abs_diff < 1e-9, (rep.max_abs_diff, info)
    assert realtime["replay_max_abs_diff"] == pytest.approx(rep.max_abs_diff, abs=1e-15)


def test_realtime_agrees_with_simulate(realtime: dict[str, Any], scenario: Any) -> None:
    if realtime["starved"]:
        pytest.skip(f"the wall-clock run was starved ({realtime['late_ticks']} late ticks): "
                    "test_lockstep_equals_simulate checks the agreement")
    d = compare(realtime, scenario, scenario.t_final - scenario.t0)
    assert d["t"] < 1e-6
    assert d["position"] < 5e-3, d
    assert d["u"] < 0.02, d
    assert d["w"] < 0.1, d


def test_lockstep_equals_simulate(lockstep: dict[str, Any], scenario: Any) -> None:
    assert lockstep["lost"] == 0
    assert all(c > 0 for c in lockstep["min_clearance"])
    d = compare(lockstep, scenario, LOCKSTEP_DURATION)
    assert d["position"] < 1e-6, d
    assert d["u"] < 1e-6, d
    assert d["w"] < 1e-4, d


def plot_log(log: Path, out: Path, *args: str) -> dict[str, Any]:
    r = subprocess.run([sys.executable, "-m", "safetrack.cli.lab", "plot-log", str(log),
                        "--out", str(out), *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "plot-log: reading" in r.stderr and "events read; drawing" in r.stderr  # feedback
    for name in FIGURES:
        assert (out / name).stat().st_size > 1000, name
    return dict(json.loads((out / "log_summary.json").read_text()))


def test_log_round_trip_into_plot_log(realtime: dict[str, Any], tmp_path: Path) -> None:
    summary = plot_log(Path(realtime["log"]), tmp_path / "plots", "--scenario", "experiment")
    assert summary["control_steps"] == realtime["control_steps"]
    assert summary["worst_margin_e1"] == pytest.approx(realtime["worst_margin_e1"], abs=1e-12)
    assert summary["worst_margin_e2"] == pytest.approx(realtime["worst_margin_e2"], abs=1e-12)
    # Every published frame is in the log (or counted missing: the logger is UDP too).
    assert summary["mocap_frames"] + realtime["log_missing"]["mocap"] == realtime["poses_published"]
    assert summary["roles"]["truth"] == "ARENA_TRUTH"


def test_real_robot_log_decodes_by_fingerprint(realtime: dict[str, Any], tmp_path: Path) -> None:
    """A log as a lab records it: other channel names, no arena truth, foreign messages."""
    rename = {"MOCAP": "OPTITRACK_FRAMES", "WHEEL_COMMAND": "ROBOT_CMD",
              "CONTROLLER_STATUS": "SAFETRACK_TELEMETRY"}
    src = lcm.EventLog(realtime["log"], "r")
    path = tmp_path / "lab.lcm"
    dst = lcm.EventLog(str(path), "w", overwrite=True)
    n = 0
    for ev in src:
        if ev.channel == "ARENA_TRUTH":
            continue
        dst.write_event(ev.timestamp, rename.get(ev.channel, ev.channel), ev.data)
        if n % 100 == 0:
            dst.write_event(ev.timestamp, "BATTERY", b"\x01\x02\x03 not an lcm-gen type")
        n += 1
    src.close()
    dst.close()
    summary = plot_log(path, tmp_path / "plots")
    assert summary["roles"] == {"status": "SAFETRACK_TELEMETRY", "command": "ROBOT_CMD",
                                "mocap": "OPTITRACK_FRAMES"}
    assert summary["control_steps"] == realtime["control_steps"]
    assert summary["channels"]["BATTERY"]["undecoded"] == summary["channels"]["BATTERY"]["events"]
    assert summary["logged_latency_us"]["n"] == realtime["logged_latency_us"]["n"] > 0


def test_tracked_moving_obstacle(tmp_path: Path) -> None:
    """A moving obstacle tracked by mocap: the arena publishes it as a body, the bridge waits
    for it, then uses its measured centre (and estimated velocity): the distance it reports
    equals the arena's truth."""
    base = load_scenario("experiment")
    text = Path(str(base.source)).read_text()
    text = text.replace("velocity = [0.0, 0.0]\nradius = 0.12",
                        "velocity = [-0.01, 0.0]\nradius = 0.12")
    assert "velocity = [-0.01, 0.0]" in text
    text += '\n[lcm]\ntracked_obstacles = ["obstacle"]\npreset = "robust"\n'
    cfg = tmp_path / "tracked.toml"
    cfg.write_text(text)
    r = run_hil(HilOptions(scenario=str(cfg), out=tmp_path / "run", duration=3.0, quiet=True,
                           watchdog=0.25, plots=False, lcm_url=udpm_url(free_udpm_port())))
    assert r["completed"], r["failure"]
    assert r["preset"] == "robust"
    log = lcmlog.read_log(r["log"])
    assert log.status is not None and log.truth is not None
    s = log.status
    c = s.control
    truth = log.truth.bodies
    rows = np.flatnonzero(c)[60:]  # after the velocity filter's start-up
    k = np.searchsorted(truth["robot"].utime, s.utime[rows])
    robot = truth["robot"].position[k, :2]
    centre = truth["obstacle"].position[k, :2]
    d_truth = np.hypot(*(robot - centre).T)
    np.testing.assert_allclose(s.distance[rows, 0], d_truth, atol=1e-9)
    assert math.isclose(float(centre[-1, 0] - centre[0, 0]),
                        -0.01 * (s.t[rows[-1]] - s.t[rows[0]]), abs_tol=1e-9)


def test_ctrl_c_stops_everything_cleanly(tmp_path: Path) -> None:
    """SIGINT to ``safetrack hil``: the arena and the bridge (final zero command) stop with
    status 0, then the logger; the summary of what was recorded is written."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "safetrack.cli.lab", "hil", "--duration",
                             "30", "--out", str(out), "--quiet", "--no-plots", "--watchdog",
                             "0.25", "--lcm-url", udpm_url(free_udpm_port())])
    arena = out / "arena.log"
    end = time.monotonic() + 20
    while not (arena.is_file() and (out / "hil.lcm").stat().st_size > 100_000):
        assert time.monotonic() < end and proc.poll() is None
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] and not s["completed"]
    assert s["exit_codes"] == {"arena": 0, "bridge": 0, "logger": 0}
    assert 0 < s["poses_published"] < 30 * RATE
    log = lcmlog.read_log(s["log"])
    assert log.commands is not None
    last = int(log.commands.status[-1]) >> lcmlog.BRIDGE_SHIFT
    assert last & lcmlog.BRIDGE_BITS["shutdown"]  # the bridge's final zero command is logged
    assert log.commands.u[-1] == 0.0 and log.commands.w[-1] == 0.0


# ------------------------------------------------------------- under load (issue 9) ---


class CpuHog:
    """A busy process for the duration of a test (``python -c 'while 1: pass'``)."""

    def __enter__(self) -> CpuHog:
        self.proc = subprocess.Popen([sys.executable, "-c", "while 1: pass"])
        return self

    def __exit__(self, *exc: Any) -> None:
        self.proc.kill()
        self.proc.wait(5.0)


def hil_cli(out: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "safetrack.cli.lab", "hil", "--out", str(out),
                           "--quiet", "--no-plots", "--lcm-url", udpm_url(free_udpm_port()),
                           *args], capture_output=True, text=True, timeout=600)


def test_lockstep_hil_under_cpu_load_equals_simulate(tmp_path: Path, scenario: Any) -> None:
    """With another busy process on the machine, ``safetrack hil --lockstep`` (the arena waits
    for each frame's command; the bridge's watchdog and time window follow the simulated
    clock) completes, exits 0 saying so, and its run is still simulate's."""
    duration = 6.0
    with CpuHog():
        r = hil_cli(tmp_path, "--lockstep", "--duration", str(duration))
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "hil: completed"
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["completed"] and summary["lost"] == 0
    assert summary["watchdog_trips_during_run"] == 0
    d = compare(summary, scenario, duration)
    assert d["position"] < 1e-6, d
    assert d["u"] < 1e-6, d


def test_failed_hil_exits_nonzero_saying_why(tmp_path: Path) -> None:
    """A run that fails (here: frames dropped so often that a 20 ms watchdog trips) exits 1
    and its last line says why (today: exit 0)."""
    with CpuHog():
        r = hil_cli(tmp_path, "--duration", "2", "--dropout", "0.8", "--watchdog", "0.02")
    assert r.returncode == 1, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("hil: FAILED: ") and "watchdog trip" in last, last
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert not summary["completed"]
    assert summary["watchdog_trips_during_run"] > 0
    assert "late_ticks" in summary and "starved" in summary


def test_hil_reports_progress_while_it_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import safetrack.lab.hil as hil_module

    monkeypatch.setattr(hil_module, "PROGRESS_EVERY", 0.5)
    opts = HilOptions(scenario="experiment", out=tmp_path, lcm_url=udpm_url(free_udpm_port()),
                      quiet=False, lockstep=True, duration=3.0, plots=False)
    run_hil(opts)
    err = capsys.readouterr().err
    assert "hil: running, " in err and "of about 3 s" in err, err
