"""Tests of the paper scenario, the metrics and the ``safetrack`` command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import safetrack
from safetrack import status
from safetrack.cli import main
from safetrack.metrics import CSV_COLUMNS, METRIC_KEYS, band_margin, run_metrics
from safetrack.scenarios import Scenario, closest_approach, closest_approaches, paper_scenario

PLOTS = ("trajectory.png", "errors.png", "eta.png", "distances.png", "cbf.png")


# ----------------------------------------------------------------------------- scenario ---


def test_paper_scenario_values() -> None:
    sc = paper_scenario()
    p = sc.params
    assert sc.name == "paper"
    assert p.method == safetrack.Method.proposed
    for perf in (p.perf_1, p.perf_2):
        assert perf.delta_r == 0.6
        assert perf.delta_l == 0.6
    assert p.perf_1.rho_0 == 13.0
    assert p.perf_2.rho_0 == 1.0
    assert p.perf_1.rho_inf == 0.5
    assert p.perf_2.rho_inf == 0.1
    assert p.perf_1.mu == 0.2
    assert p.perf_2.mu == 0.2
    assert (p.kappa_1, p.kappa_2) == (0.5, 1.0)
    assert (p.l_1, p.l_2) == (0.2, 2.0)
    assert p.alpha == 0.5
    assert p.iota == 4.0
    assert (sc.t0, sc.t_final, sc.dt) == (0.0, 300.0, 1e-3)
    np.testing.assert_array_equal(sc.initial_pose, [-10.0, -8.0, 0.5 * math.pi])

    # Reference p_d = (0.5 t, -10 sin(0.05 t)) and its derivative.
    for t in (0.0, 17.0, 123.4):
        pos, vel = sc.reference.sample(t)
        np.testing.assert_allclose(pos, [0.5 * t, -10.0 * math.sin(0.05 * t)], atol=1e-12)
        np.testing.assert_allclose(vel, [0.5, -0.5 * math.cos(0.05 * t)], atol=1e-12)

    assert len(sc.obstacles) == 3
    expected = [((40.0, 5.0), (0.0, 0.0)), ((70.0, -10.0), (0.0, 0.0)), ((170.0, 0.0), (-0.2, 0.0))]
    for o, (pos, vel) in zip(sc.obstacles, expected):
        np.testing.assert_array_equal(np.asarray(o.position), pos)
        np.testing.assert_array_equal(np.asarray(o.velocity), vel)
        assert o.radius == 1.5
        assert o.margin == 2.5
        assert o.beta == 1.0
    assert sc.safe_radii() == [4.0, 4.0, 4.0]


def test_paper_scenario_methods() -> None:
    for name in ("proposed", "inflexible", "no_filter"):
        assert paper_scenario(name).params.method == getattr(safetrack.Method, name)
    with pytest.raises(ValueError, match="method"):
        paper_scenario("bogus")


def test_closest_approaches() -> None:
    sc = paper_scenario()
    got = closest_approaches(sc)
    for (d, _), want in zip(got, (2.1, 2.8, 3.4)):
        assert abs(d - want) < 0.1
    # The moving obstacle: its centre at the time of closest approach is (170 - 0.2 t, 0).
    d3, t3 = got[2]
    pos, _ = sc.reference.sample(t3)
    assert math.hypot(pos[0] - (170.0 - 0.2 * t3), pos[1]) == pytest.approx(d3, abs=1e-9)
    # A static obstacle on the reference itself is approached to zero.
    on_path = safetrack.Obstacle(position=(50.0, -10.0 * math.sin(5.0)))
    d, t = closest_approach(sc.reference, on_path, 0.0, 300.0)
    assert d < 1e-3
    assert t == pytest.approx(100.0, abs=1e-2)
    with pytest.raises(ValueError):
        closest_approach(sc.reference, on_path, 10.0, 5.0)


# ------------------------------------------------------------------------------ metrics ---


def _synthetic_result() -> SimpleNamespace:
    t = np.array([0.0, 1.0, 6.0, 7.0])
    zeros = np.zeros(4)
    st = np.array([0, status.filter_active, status.filter_infeasible | status.filter_active,
                   status.bound_violation], dtype=np.uint32)
    return SimpleNamespace(
        t=t, x=np.arange(4.0), y=np.zeros(4), phi=np.zeros(4),
        u=np.array([3.0, -1.0, 0.5, -0.7]), w=np.array([0.1, -2.0, 0.2, 0.3]),
        # e1 band (lower, upper) = (-1, 3): q = (2 e - 2) / 4.
        e1=np.array([1.0, 2.0, 0.0, 2.8]),
        e1_upper=np.full(4, 3.0), e1_lower=np.full(4, -1.0),
        # e2 band (-0.5, 0.5): q = 2 e.
        e2=np.array([0.1, -0.3, 0.45, 0.0]),
        e2_upper=np.full(4, 0.5), e2_lower=np.full(4, -0.5),
        eta_1r=np.array([0.0, 0.2, 0.1, 0.0]), eta_1l=zeros, eta_2r=zeros, eta_2l=zeros,
        status=st, n_obstacles=1,
        h=np.array([[5.0], [1.5], [-0.25], [np.nan]]),
        distance=np.array([[6.0], [4.5], [3.9], [np.nan]]),
        completed=False, failure_status=int(status.bound_violation), failure_time=7.0,
        steps=8,
    )


def _one_obstacle_scenario() -> Scenario:
    sc = paper_scenario()
    sc.obstacles = sc.obstacles[:1]
    return sc


def test_run_metrics_synthetic() -> None:
    m = run_metrics(_synthetic_result(), _one_obstacle_scenario())
    assert set(METRIC_KEYS) <= set(m)
    # e1 margins: 1 - |2e - 2| / 4 = 1, 0.5, 0.5, 0.1  -> 0.1
    assert m["worst_margin_e1"] == pytest.approx(0.1)
    # e2 margins: 1 - |2 e| = 0.8, 0.4, 0.1, 1  -> 0.1
    assert m["worst_margin_e2"] == pytest.approx(0.1)
    assert m["completed"] is False
    assert m["failure"] == {"time": 7.0, "kind": "bound_violation"}
    assert m["first_filter_active_time"] == 1.0
    assert m["infeasible_steps"] == 1
    assert m["min_h"] == [-0.25]
    assert m["min_clearance"] == [pytest.approx(3.9 - 4.0)]
    assert m["max_abs_u"] == 3.0
    assert m["max_abs_w"] == 2.0
    assert m["max_abs_u_after_5s"] == 0.7
    assert m["max_abs_w_after_5s"] == 0.3
    assert m["final_e1"] == 2.8
    assert m["final_e2"] == 0.0
    assert m["min_eta"] == 0.0
    assert m["nonfinite"] is False
    assert m["steps"] == 8
    assert m["t_end"] == 7.0
    json.dumps(m, allow_nan=False)


def test_run_metrics_nonfinite_and_nan_to_null() -> None:
    r = _synthetic_result()
    r.u = np.array([1.0, np.nan, 0.0, 0.0])
    r.h = np.full((4, 1), np.nan)
    r.completed = True
    m = run_metrics(r, _one_obstacle_scenario())
    assert m["nonfinite"] is True
    assert m["min_h"] == [None]
    assert m["failure"] is None
    json.dumps(m, allow_nan=False)
    with pytest.raises(ValueError, match="obstacles"):
        run_metrics(r, paper_scenario())


def test_band_margin_outside_band() -> None:
    m = band_margin(np.array([3.5, -1.0, 1.0]), np.full(3, 3.0), np.full(3, -1.0))
    np.testing.assert_allclose(m, [1.0 - 1.25, 0.0, 1.0])


def test_run_metrics_real_result_matches_hand_computation() -> None:
    sc = paper_scenario()
    r = safetrack.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                           t_final=10.0, dt=1e-2)
    m = run_metrics(r, sc)
    e2, up, lo = np.asarray(r.e2), np.asarray(r.e2_upper), np.asarray(r.e2_lower)
    # Here (lower, upper) = (-ebar_2l, ebar_2r); q = N / S of eq. (6).
    ebar_r, ebar_l = up, -lo
    q = (2.0 * e2 - ebar_r + ebar_l) / (ebar_r + ebar_l)
    assert m["worst_margin_e2"] == pytest.approx(float(np.min(1.0 - np.abs(q))))
    assert 0.0 < m["worst_margin_e2"] <= 1.0
    assert m["min_clearance"][0] == pytest.approx(float(np.min(np.asarray(r.distance)[:, 0]))
                                                  - 4.0)


# ---------------------------------------------------------------------------------- CLI ---


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, str]:
    out = tmp_path_factory.mktemp("paper")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["simulate", "--preset", "paper", "--out", str(out), "--t-final", "60"])
    return rc, out, buf.getvalue()


def test_simulate_writes_every_file(paper_run: tuple[int, Path, str]) -> None:
    rc, out, stdout = paper_run
    assert rc == 1  # the paper preset stops at 53.4 s: a failed run exits 1
    assert stdout.rstrip().splitlines()[-1].startswith("run failed: the controller stopped at")
    for name in (*PLOTS, "metrics.json", "timeseries-proposed.csv"):
        f = out / name
        assert f.is_file(), name
        assert f.stat().st_size > 0, name
    for name in PLOTS:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "closest approach" in stdout
    assert "wall-clock" in stdout


def test_simulate_metrics_json(paper_run: tuple[int, Path, str]) -> None:
    _, out, _ = paper_run
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "paper"
    assert len(doc["runs"]) == 1
    run: dict[str, Any] = doc["runs"][0]
    assert run["method"] == "proposed"
    assert run["dt"] == 1e-3
    for key in METRIC_KEYS:
        assert key in run, key
    params = run["params"]
    for key in ("perf_1", "perf_2", "kappa_1", "kappa_2", "l_1", "l_2", "iota",
                "tau_combination", "tau_scale", "tau_max", "alpha", "surge_law", "method",
                "u_max", "w_max", "e1_min", "cos_e2_min", "q_max", "max_obstacles"):
        assert key in params, key
    assert params["method"] == "proposed"
    assert params["surge_law"] == "exact"
    assert params["tau_combination"] == "sum"
    assert params["perf_1"]["rho_0"] == 13.0
    assert params["tau_scale"] == [1.0, 1.0, 1.0, 1.0]

    # The paper's parameters are known to lose the e2 bound at about 53 s.
    assert run["completed"] is False
    assert "bound_violation" in run["failure"]["kind"]
    assert 45.0 <= run["failure"]["time"] <= 60.0
    assert run["t_end"] == pytest.approx(run["failure"]["time"])
    assert run["min_eta"] >= 0.0
    assert run["nonfinite"] is False
    assert len(run["min_clearance"]) == 3
    assert run["worst_margin_e2"] <= 0.0 or run["worst_margin_e1"] <= 0.0


def test_simulate_csv(paper_run: tuple[int, Path, str]) -> None:
    _, out, _ = paper_run
    path = out / "timeseries-proposed.csv"
    header = path.read_text().splitlines()[0].split(",")
    assert header[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)
    assert CSV_COLUMNS[:4] == ("t", "x", "y", "phi")
    for col in ("e1_upper", "e1_lower", "e2_upper", "e2_lower", "eta_1r", "eta_1l", "eta_2r",
                "eta_2l", "h_1", "h_2", "h_3"):
        assert col in header
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape[1] == len(header)
    assert np.all(np.diff(data[:, 0]) > 0)
    np.testing.assert_allclose(data[1, 0] - data[0, 0], 0.1, rtol=1e-9)  # every 100 steps


def test_bad_dt_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["simulate", "--out", str(tmp_path), "--dt", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--dt" in err
    assert not (tmp_path / "metrics.json").exists()


def test_bad_arguments_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["simulate", "--method", "bogus"]) == 2
    assert "--method" in capsys.readouterr().err
    assert main(["simulate", "--out", str(tmp_path), "--csv-every", "0"]) == 2
    assert "--csv-every" in capsys.readouterr().err
    assert main([]) == 2


def test_library_value_error_exits_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # 1e10 steps: the library rejects (t_final - t0) / dt (std::invalid_argument -> ValueError).
    rc = main(["simulate", "--out", str(tmp_path), "--t-final", "10", "--dt", "1e-9"])
    assert rc == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("safetrack ")


def test_python_dash_m(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "safetrack", "--version"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "safetrack" in proc.stdout
    proc = subprocess.run([sys.executable, "-m", "safetrack", "simulate", "--dt", "nan"],
                          capture_output=True, text=True, check=False, cwd=tmp_path)
    assert proc.returncode == 2
    assert "--dt" in proc.stderr


def test_simulate_default_preset_completes_and_exits_0(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from safetrack.scenarios import DEFAULT_PRESET, scenario_path

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--scenario", "experiment", "--no-plots"]) == 0
    out = tmp_path / "out" / "simulate" / f"experiment-{DEFAULT_PRESET}"  # not reproduce's out/
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["preset"] == DEFAULT_PRESET and doc["runs"][0]["completed"] is True
    # The same scenario given as a FILE (positional).
    capsys.readouterr()
    assert main(["simulate", str(scenario_path("experiment")), "--no-plots",
                 "--out", str(tmp_path / "f")]) == 0
    assert json.loads((tmp_path / "f" / "metrics.json").read_text())["runs"][0]["completed"]


def test_bad_paths_give_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for argv in (["simulate", "--out", str(a_file), "--t-final", "1"],
                 ["simulate", "--out", str(a_file / "sub"), "--t-final", "1"],
                 ["reproduce", "--out", str(a_file), "--no-progress"],
                 ["simulate", str(tmp_path / "missing.toml")],
                 ["simulate", "--preset", "nope", "--t-final", "1"]):
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and err.count("\n") == 1, (argv, err)
        assert "Traceback" not in err


def test_slow_dt_warns(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    main(["simulate", "--scenario", "experiment", "--dt", "0.2", "--t-final", "1",
          "--no-plots", "--out", str(tmp_path)])
    assert "warning: dt = 0.2 s is a slow control loop" in capsys.readouterr().err


def test_scenario_path(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenario-path", "paper"]) == 0
    path = Path(capsys.readouterr().out.strip())
    assert path.name == "paper.toml" and path.is_file()
    assert main(["scenario-path", "papr"]) == 2
    assert "did you mean 'paper'" in capsys.readouterr().err


def test_plot_log_on_a_file_that_is_not_a_log(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    bogus = tmp_path / "notes.txt"
    bogus.write_text("this is not an LCM log\n" * 50)
    assert main(["plot-log", str(bogus), "--out", str(tmp_path / "plots")]) == 2
    last = capsys.readouterr().err.rstrip().splitlines()[-1]  # the reason is the last line
    assert last.startswith("error: ") and "not an LCM log" in last
    assert not (tmp_path / "plots").exists()


def test_lab_commands_report_bad_paths_in_one_line(tmp_path: Path) -> None:
    """``python -m safetrack.cli.lab`` shares the error handling of ``safetrack``."""
    proc = subprocess.run([sys.executable, "-m", "safetrack.cli.lab", "plot-log",
                           str(tmp_path / "missing.lcm")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.rstrip().splitlines()[-1]
    assert last.startswith("error: ") and "Traceback" not in proc.stderr


def test_lab_module_runs_without_a_runpy_warning() -> None:
    """``python -m safetrack.cli.lab`` imports the lab module once (as ``__main__``): the
    package does not import it beforehand, so runpy has nothing to warn about."""
    proc = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m",
                           "safetrack.cli.lab", "--help"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "RuntimeWarning" not in proc.stderr and "usage:" in proc.stdout


def test_console_entry_point_is_the_function() -> None:
    """``safetrack = safetrack.cli:main`` resolves to the function, not the submodule."""
    import safetrack.cli as cli

    assert callable(cli.main) and cli.main.__module__ == "safetrack.cli.main"
    assert callable(cli.build_parser)
