"""Tests of ``safetrack reproduce``: the reproduction's measured outcomes and its files.

The outcomes asserted here are the measurements (see REPORT.md of a run): the paper preset stops
early in both time models, the robust preset meets every objective in continuous time and
sampled at 1 ms and 10 ms, and the sampled loop converges to the continuous one as dt shrinks.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from safetrack import status
from safetrack.cli import main
from safetrack.metrics import METRIC_KEYS
from safetrack.paper.progress import ProgressBar
from safetrack.paper.runs import (
    CSV_COLUMNS,
    METHODS,
    Run,
    _segments,
    execute,
    grid_rows,
    objectives,
    recovery_threshold,
)
from safetrack.paper.studies import fit_e1_decay, paper_dt_scan, sensitivity_cases
from safetrack.scenarios import Scenario, closest_approaches, load_scenario

FIGURES = ("fig1_trajectory", "fig2_errors", "fig3_eta", "fig4_distances", "fig5_cbf")
REQUIRED_RUN_KEYS = (
    "preset", "method", "time_model", "dt", "params",
    "completed", "failure", "first_filter_active_time", "min_h", "min_clearance",
    "worst_margin_e1", "worst_margin_e2", "max_abs_u", "max_abs_w", "max_abs_u_after_5s",
    "max_abs_w_after_5s", "final_e1", "final_e2", "infeasible_steps", "nonfinite",
)  # fmt: skip
PARAM_KEYS = (
    "perf_1", "perf_2", "kappa_1", "kappa_2", "l_1", "l_2", "iota", "tau_combination",
    "tau_scale", "tau_max", "alpha", "surge_law", "method", "u_max", "w_max", "e1_min",
    "cos_e2_min", "q_max", "max_obstacles",
)  # fmt: skip


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("paper")


@pytest.fixture(scope="module")
def closest(scenario: Scenario) -> list[tuple[float, float]]:
    return closest_approaches(scenario)


@pytest.fixture(scope="module")
def paper_zoh(scenario: Scenario) -> Run:
    return execute(scenario, "paper", "proposed", "zoh", 1e-3)


@pytest.fixture(scope="module")
def paper_continuous(scenario: Scenario) -> Run:
    return execute(scenario, "paper", "proposed", "continuous")


@pytest.fixture(scope="module")
def robust_runs(scenario: Scenario) -> dict[str, Run]:
    return {
        "zoh-1ms": execute(scenario, "robust", "proposed", "zoh", 1e-3),
        "zoh-10ms": execute(scenario, "robust", "proposed", "zoh", 1e-2),
        "continuous": execute(scenario, "robust", "proposed", "continuous"),
    }


# ------------------------------------------------------------------ the paper preset ---


def test_paper_preset_zoh_stops_with_bound_violation(paper_zoh: Run) -> None:
    m = paper_zoh.metrics
    assert m["completed"] is False
    assert "bound_violation" in m["failure"]["kind"]
    assert 45.0 <= m["failure"]["time"] <= 60.0
    # It stops before the first obstacle is reached: the CBF never acted.
    assert m["first_filter_active_time"] is None
    assert min(m["min_clearance"]) > 10.0
    # ... and when e1 has fallen to about half a step's travel, |u| dt / 2.
    half_step = 0.5 * 1e-3 * m["abs_u_at_end"]
    assert 0.5 * half_step <= m["final_e1"] <= 2.0 * half_step
    assert m["nonfinite"] is False
    assert m["infeasible_steps"] == 0


def test_paper_preset_continuous_stops_soon_after_the_cbf_acts(paper_continuous: Run) -> None:
    m = paper_continuous.metrics
    assert m["completed"] is False
    # Measured: e2 reaches its flexible bound at 69.52 s, 0.01 s after the CBF first acts.
    assert m["failure"]["kind"] == "bound_violation"
    assert 69.0 <= m["failure"]["time"] <= 70.0
    acted = m["first_filter_active_time"]
    assert acted is not None
    assert 0.0 <= m["failure"]["time"] - acted <= 0.5
    # The robot sits microns from the reference point when it first meets the obstacle.
    assert m["e1_at_first_filter_active"] < 1e-4
    assert m["worst_margin_e2"] <= 1e-6
    assert m["worst_margin_e1"] > 0.5
    assert m["nonfinite"] is False


def test_paper_preset_continuous_without_cbf_reaches_e1_zero(scenario: Scenario) -> None:
    m = execute(scenario, "paper", "no_filter", "continuous").metrics
    assert m["failure"]["kind"] == "e1_zero"
    assert 80.0 <= m["failure"]["time"] <= 86.0
    assert m["min_clearance"][0] < 0.0  # w = w* drives through obstacle 1's safe disc


def test_paper_preset_e1_decays_at_l1(paper_continuous: Run, scenario: Scenario) -> None:
    fit = fit_e1_decay(paper_continuous.result, scenario.t0)
    assert fit is not None
    assert fit["lambda"] == pytest.approx(paper_continuous.params.l_1, rel=0.01)
    # Eq. (12): zeta_1 = zeta_1(0) e^(-L1 t), to the solver's tolerance.
    pin = paper_continuous.metrics["zeta1_pin_error"]
    assert pin["t_ref"] == 0.0
    assert pin["max_abs"] < 1e-6
    # The e1 funnel is centred on rho_1 - rho_1inf + (eta_1r - eta_1l) / 2 (delta_1r =
    # delta_1l), and rho_1 - rho_1inf -> 0.
    r = paper_continuous.result
    t = np.asarray(r.t)
    centre = 0.5 * (np.asarray(r.e1_upper) + np.asarray(r.e1_lower))
    p1 = paper_continuous.params.perf_1
    assert p1.delta_r == p1.delta_l
    expected = (p1.rho_0 - p1.rho_inf) * np.exp(-p1.mu * t) + 0.5 * (
        np.asarray(r.eta_1r) - np.asarray(r.eta_1l))
    np.testing.assert_allclose(centre, expected, rtol=1e-9, atol=1e-12)
    e1 = np.asarray(r.e1)
    np.testing.assert_allclose(e1[t >= 30.0], centre[t >= 30.0], rtol=0.05)


def test_paper_preset_zoh_converges_to_continuous_stop(scenario: Scenario,
                                                       paper_continuous: Run) -> None:
    scan = paper_dt_scan(scenario, "paper")
    times = [row["failure"]["time"] for row in sorted(scan, key=lambda r: -r["dt"])]
    # dt from 20 ms down to 0.1 ms: the sampled loop lasts longer, towards the continuous stop.
    assert all(b > a for a, b in zip(times, times[1:])), times
    assert times[-1] < paper_continuous.metrics["failure"]["time"]
    for row in scan:
        assert 0.5 <= row["e1_at_end"] / row["half_u_dt"] <= 2.0
        assert abs(row["predicted_failure_time"] - row["failure"]["time"]) < 3.0


# ----------------------------------------------------------------- the robust preset ---


@pytest.mark.parametrize("key", ["zoh-1ms", "zoh-10ms", "continuous"])
def test_robust_preset_meets_every_objective(
    robust_runs: dict[str, Run], key: str, closest: list[tuple[float, float]]
) -> None:
    run = robust_runs[key]
    m = run.metrics
    # (1) safety, every obstacle
    assert len(m["min_h"]) == len(m["min_clearance"]) == 3
    for h, c in zip(m["min_h"], m["min_clearance"]):
        assert h is not None and h >= 0.0
        assert c is not None and c >= 0.0
    # (2) errors strictly inside their flexible bounds, all the way to t_final
    assert m["completed"] is True
    assert m["failure"] is None
    assert m["worst_margin_e1"] > 0.0
    assert m["worst_margin_e2"] > 0.0
    # (3) bounded commands after the start-up, not by clipping
    assert m["max_abs_u_after_5s"] <= 3.0
    assert m["max_abs_w_after_5s"] <= 2.0
    assert m["saturated_steps_after_5s"] == 0
    # (4) tracking recovers after each obstacle (checked on the raw signals)
    r = run.result
    t = np.asarray(r.t)
    e1 = np.asarray(r.e1)
    for _, t_close in closest:
        assert np.any((t > t_close) & (e1 < 1.0)), t_close
    assert all(d is not None for d in m["recovery_delay"])
    assert m["final_e1"] < 0.2
    # ... and e1 really grew while passing each obstacle (the avoidance needs it)
    assert all(p > 2.0 for p in m["peak_e1"])
    # (5) no infeasible step, no NaN
    assert m["infeasible_steps"] == 0
    assert m["nonfinite"] is False
    assert int(np.bitwise_or.reduce(np.asarray(r.status))) & status.guarantee_lost == 0
    obj = objectives(m)
    assert obj["all"], obj


def test_robust_preset_safety_on_raw_distances(robust_runs: dict[str, Run],
                                                scenario: Scenario) -> None:
    for run in robust_runs.values():
        d = np.asarray(run.result.distance).reshape(-1, 3)
        assert np.all(d >= np.asarray(scenario.safe_radii())[None, :])
        assert np.all(np.asarray(run.result.h) >= 0.0)


def test_zoh_converges_to_continuous(robust_runs: dict[str, Run], scenario: Scenario) -> None:
    c = robust_runs["continuous"].result
    tc = np.asarray(c.t)
    errors = {}
    for dt in (2e-2, 1e-2, 1e-3):
        key = {1e-2: "zoh-10ms", 1e-3: "zoh-1ms"}.get(dt)
        run = robust_runs[key] if key else execute(scenario, "robust", "proposed", "zoh", dt)
        z = run.result
        t = np.asarray(z.t)
        ex = np.interp(tc, t, z.x) - np.asarray(c.x)
        ey = np.interp(tc, t, z.y) - np.asarray(c.y)
        errors[dt] = float(np.hypot(ex, ey).max())
    # First order in dt: measured max position error ~ 1.1 dt [m/s x s].
    assert errors[2e-2] > errors[1e-2] > errors[1e-3]
    for dt, err in errors.items():
        assert 0.5 * dt <= err <= 2.0 * dt, (dt, err)
    # The metrics converge too.
    mz, mc = robust_runs["zoh-1ms"].metrics, robust_runs["continuous"].metrics
    for a, b in zip(mz["min_clearance"], mc["min_clearance"]):
        assert a == pytest.approx(b, abs=5e-4)
    assert mz["worst_margin_e2"] == pytest.approx(mc["worst_margin_e2"], abs=5e-3)


# ---------------------------------------------------------------------- helpers ---


def test_grid_rows_spacing() -> None:
    t = np.arange(0, 10001) * 1e-3
    rows = grid_rows(t, 0.05)
    np.testing.assert_allclose(np.diff(t[rows]), 0.05, atol=1e-9)
    assert rows[-1] == t.size - 1
    t2 = np.arange(0, 1234) * 1e-2  # ends off the grid: the last row is kept
    rows2 = grid_rows(t2, 0.05)
    assert rows2[-1] == t2.size - 1
    assert grid_rows(np.zeros(0), 0.05).size == 0


def test_segments_exclude_start_up() -> None:
    seg = _segments([80.0, 140.0, 245.0], 0.0, 300.0)
    assert seg == [(40.0, 110.0), (110.0, 192.5), (192.5, 300.0)]
    assert _segments([140.0, 80.0], 0.0, 300.0) == [(110.0, 300.0), (40.0, 110.0)]


def test_recovery_threshold_scales_with_safe_radius(scenario: Scenario) -> None:
    assert recovery_threshold(scenario) == pytest.approx(1.0)
    exp = load_scenario("experiment")
    assert recovery_threshold(exp) == pytest.approx(0.25 * min(exp.safe_radii()))


def test_sensitivity_cases(scenario: Scenario) -> None:
    params = scenario.preset("robust")
    cases = sensitivity_cases(scenario, params, scenario.dt)
    names = [c[0] for c in cases]
    assert names == ["nominal", "kappa_1 x0.5", "kappa_1 x2", "iota x0.5", "iota x2",
                     "L1 x0.5", "L1 x2", "dt 1 ms", "dt 5 ms", "dt 10 ms", "dt 20 ms",
                     "R_o x0.8", "R_o x1.2"]
    by_name = {c[0]: c for c in cases}
    assert by_name["kappa_1 x2"][3].kappa_1 == pytest.approx(2.0 * params.kappa_1)
    assert by_name["dt 20 ms"][4] == 2e-2
    small = by_name["R_o x0.8"][2]
    for o_new, o in zip(small.obstacles, scenario.obstacles):
        assert o_new.radius == pytest.approx(0.8 * o.radius)
        assert o_new.margin == o.margin  # the margin is unchanged
    assert scenario.obstacles[0].radius == 1.5  # the original is untouched


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar() -> None:
    buf = _Tty()
    bar = ProgressBar(4, stream=buf, min_interval=0.0)
    bar.start("first")
    bar.update(0.5)
    bar.finish_item()
    bar.close()
    text = buf.getvalue()
    assert "\r[" in text and "first" in text and text.endswith("\n")
    # Not a terminal (a log file): whole lines, never a carriage return.
    log = io.StringIO()
    bar = ProgressBar(4, stream=log)
    bar.start("first")
    bar.finish_item()
    bar.close()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and lines[0].startswith("[") and "done" in lines[-1]
    quiet = io.StringIO()
    bar = ProgressBar(4, stream=quiet, enabled=False)
    bar.start("x")
    bar.finish_item()
    bar.close()
    assert quiet.getvalue() == ""


# -------------------------------------------------------------------------- the CLI ---


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, str, str]:
    out = tmp_path_factory.mktemp("reproduce")
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(["reproduce", "--out", str(out)])
    return rc, out, so.getvalue(), se.getvalue()


def test_cli_writes_every_file(cli_run: tuple[int, Path, str, str]) -> None:
    rc, out, stdout, _ = cli_run
    assert rc == 0
    expected = ["metrics.json", "sensitivity.json", "REPORT.md"]
    for preset in ("paper", "robust"):
        for suffix in (f"-{preset}", f"-{preset}-continuous"):
            expected += [f"{f}{suffix}.png" for f in FIGURES]
        for method in METHODS:
            for tm in ("zoh", "continuous"):
                expected.append(f"timeseries-{preset}-{method}-{tm}.csv")
    for name in expected:
        f = out / name
        assert f.is_file(), name
        assert f.stat().st_size > 0, name
        if name.endswith(".png"):
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert "closest approach" in stdout
    for d in ("2.105", "2.811", "3.415"):
        assert d in stdout


def test_cli_metrics_json_schema(cli_run: tuple[int, Path, str, str]) -> None:
    _, out, _, _ = cli_run
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc) == {"scenario", "runs"}
    assert doc["scenario"] == "paper"
    runs: list[dict[str, Any]] = doc["runs"]
    assert len(runs) == 12
    combos = {(r["preset"], r["method"], r["time_model"]) for r in runs}
    assert combos == {(p, m, tm) for p in ("paper", "robust") for m in METHODS
                      for tm in ("zoh", "continuous")}
    for r in runs:
        for key in (*REQUIRED_RUN_KEYS, *METRIC_KEYS):
            assert key in r, key
        assert r["dt"] == (1e-3 if r["time_model"] == "zoh" else None)
        for key in PARAM_KEYS:
            assert key in r["params"], key
        assert r["params"]["method"] == r["method"]
        assert isinstance(r["completed"], bool) and isinstance(r["nonfinite"], bool)
        if r["completed"]:
            assert r["failure"] is None
        else:
            assert set(r["failure"]) == {"time", "kind"}
            assert isinstance(r["failure"]["kind"], str) and r["failure"]["kind"]
        assert len(r["min_h"]) == len(r["min_clearance"]) == 3
    robust = {(r["method"], r["time_model"]): r for r in runs if r["preset"] == "robust"}
    assert robust[("proposed", "zoh")]["params"]["iota"] == 10.0
    assert robust[("proposed", "zoh")]["params"]["tau_scale"] == [2.0, 0.0, 1.0, 1.0]
    # The comparison as measured: without the CBF every safe line is crossed, the inflexible
    # method stops at its e2 bound, the proposed one meets every objective.
    for tm in ("zoh", "continuous"):
        assert objectives(robust[("proposed", tm)])["all"]
        assert all(c < 0.0 for c in robust[("no_filter", tm)]["min_clearance"])
        assert robust[("no_filter", tm)]["completed"] is True
        inflex = robust[("inflexible", tm)]
        assert inflex["completed"] is False
        assert "bound_violation" in inflex["failure"]["kind"]
        assert 65.0 <= inflex["failure"]["time"] <= 75.0
    paper = {(r["method"], r["time_model"]): r for r in runs if r["preset"] == "paper"}
    for method in METHODS:  # the sampled paper preset stops before any obstacle, all methods
        assert 45.0 <= paper[(method, "zoh")]["failure"]["time"] <= 60.0


def test_cli_csv(cli_run: tuple[int, Path, str, str]) -> None:
    _, out, _, _ = cli_run
    for path in sorted(out.glob("timeseries-*.csv")):
        header = path.read_text().splitlines()[0].split(",")
        for col in (*CSV_COLUMNS, "h_1", "h_2", "h_3", "d_1", "d_2", "d_3"):
            assert col in header, (path.name, col)
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        assert data.shape[1] == len(header)
        dt = np.diff(data[:-1, 0])
        np.testing.assert_allclose(dt, 0.05, atol=1.5e-3, err_msg=path.name)
    robust = np.loadtxt(out / "timeseries-robust-proposed-zoh.csv", delimiter=",", skiprows=1)
    assert robust[-1, 0] == pytest.approx(300.0, abs=2e-3)  # the last control step
    assert np.all(robust[:, CSV_COLUMNS.index("e1")] < robust[:, CSV_COLUMNS.index("e1_upper")])


def test_cli_sensitivity(cli_run: tuple[int, Path, str, str]) -> None:
    _, out, _, _ = cli_run
    doc = json.loads((out / "sensitivity.json").read_text())
    assert doc["preset"] == "robust"
    rows = doc["rows"]
    assert len(rows) == 13
    for row in rows:  # measured: every row meets every objective
        assert row["objectives"]["all"], row["name"]
        assert min(row["min_clearance"]) >= 0.0, row["name"]
        assert row["completed"] is True
    # Each change of the robust preset reverted alone: measured outcomes.
    abl = {a["name"]: a for a in doc["ablations"]}
    assert not abl["revert perf_1.delta_l"]["objectives"]["all"]
    assert not abl["revert iota"]["objectives"]["all"]
    assert not abl["revert tau_max"]["objectives"]["recovers"]
    assert not abl["revert tau_scale"]["objectives"]["all"]
    assert len(doc["paper_dt_scan"]) == 5


def test_cli_report(cli_run: tuple[int, Path, str, str]) -> None:
    _, out, _, _ = cli_run
    text = (out / "REPORT.md").read_text()
    doc = json.loads((out / "metrics.json").read_text())
    for heading in ("## Summary", "### What reproduced", "### What did not reproduce",
                    "## What happens with the paper's parameters", "## Comparison of the three",
                    "## The `robust` preset", "## Sensitivity of the `robust` preset"):
        assert heading in text, heading
    # Numbers in the report are the measured ones.
    for r in doc["runs"]:
        if not r["completed"]:
            assert f"{r['failure']['time']:.2f} s" in text
    for d in ("2.105", "2.811", "3.415"):
        assert d in text
    assert "**not** reproduced" in text
    assert "All 13 rows meet every objective." in text
    assert text.count("**confirmed**") == 3
    for field in ("perf_1.delta_l", "tau_scale[1r]", "tau_scale[1l]", "iota", "tau_max"):
        assert f"`{field}`" in text
    assert "no derivation of this change" not in text


def test_cli_subset(tmp_path: Path) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        rc = main(["reproduce", "--out", str(tmp_path), "--preset", "robust", "--time-model",
                   "zoh", "--dt", "0.01", "--t-final", "100", "--no-sensitivity",
                   "--no-plots", "--no-progress"])
    assert rc == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert [(r["preset"], r["method"], r["time_model"]) for r in doc["runs"]] == [
        ("robust", m, "zoh") for m in METHODS]
    assert all(r["dt"] == 0.01 and r["t_final"] == 100.0 for r in doc["runs"])
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == sorted(
        f"timeseries-robust-{m}-zoh.csv" for m in METHODS)
    assert not (tmp_path / "sensitivity.json").exists()
    assert not list(tmp_path.glob("*.png"))
    assert (tmp_path / "REPORT.md").is_file()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--preset", "bogus"], "preset"),
        (["--time-model", "bogus"], "--time-model"),
        (["--scenario", "nonexistent"], "nonexistent"),
        (["--dt", "0"], "--dt"),
    ],
)
def test_cli_bad_arguments_exit_2(args: list[str], needle: str, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--no-progress", *args]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_finite_json_values(cli_run: tuple[int, Path, str, str]) -> None:
    _, out, _, _ = cli_run
    for name in ("metrics.json", "sensitivity.json"):
        json.loads((out / name).read_text(), parse_constant=_reject)


def _reject(value: str) -> float:
    raise AssertionError(f"non-finite JSON constant {value}")


def test_progress_bar_on_stderr(cli_run: tuple[int, Path, str, str]) -> None:
    _, _, _, stderr = cli_run
    assert "\r" not in stderr and "done" in stderr  # stderr is not a terminal here
