"""The one-pass metrics kernel (``_core.run_metrics``, include/safetrack/run_metrics.hpp) against
an independent vectorised numpy computation of the same definitions (docs/campaigns.md), on
real runs: static and moving obstacles, a sensed run, wheels, and a run the controller stops."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from safetrack import _core
from safetrack.campaign import load_families, sample_run
from safetrack.campaign.metrics import LIMIT_RTOL, TRANSIENT, run_metrics
from safetrack.campaign.runner import RunTask, preset_params, simulate_task
from safetrack.scenarios import get_scenario


def _first(t: np.ndarray, mask: np.ndarray) -> float:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if idx.size else math.nan


def reference(res: Any, obstacles: list[_core.Obstacle], *, u_max: float, w_max: float,
              lag_e1: float, wheel: tuple[float, float, float] | None) -> dict[str, Any]:
    """The definitions, column by column with numpy."""
    t, x, y = np.asarray(res.t), np.asarray(res.x), np.asarray(res.y)
    out: dict[str, Any] = {"min_distance": [], "first_unsafe": [], "first_collision": []}
    for o in obstacles:
        cx = o.position[0] + o.velocity[0] * t
        cy = o.position[1] + o.velocity[1] * t
        d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2)
        out["min_distance"].append(float(d.min()))
        out["first_unsafe"].append(_first(t, d < o.radius + o.margin))
        out["first_collision"].append(_first(t, d < o.radius))
    exits = []
    for i in (1, 2):
        lo = np.asarray(getattr(res, f"e{i}_lower"))
        up = np.asarray(getattr(res, f"e{i}_upper"))
        for suffix in ("", "_measured"):
            e = np.asarray(getattr(res, f"e{i}{suffix}"))
            q = np.abs((2 * e - (up + lo)) / (up - lo))
            out[f"e{i}_margin{suffix}"] = 1.0 - float(np.fmax.reduce(q))
            exits.append(q >= 1.0)
    out["first_funnel_exit"] = _first(t, exits[0] | exits[2])
    out["funnel_exit_measured"] = bool((exits[1] | exits[3]).any())
    status = np.asarray(res.status)
    infeasible = (status & int(_core.status.filter_infeasible)) != 0
    active = (status & int(_core.status.filter_active)) != 0
    out["infeasible_steps"] = int(infeasible.sum())
    out["filter_active_steps"] = int(active.sum())
    out["first_infeasible"] = _first(t, infeasible)
    u, w = np.asarray(res.u), np.asarray(res.w)
    out["u_abs_max"], out["w_abs_max"] = float(np.abs(u).max()), float(np.abs(w).max())
    over = (np.abs(u) > u_max * (1 + LIMIT_RTOL)) | (np.abs(w) > w_max * (1 + LIMIT_RTOL))
    out["wheel_speed_max"] = math.nan
    if wheel is not None:
        arm, radius, limit = wheel
        ws = (np.abs(u) + arm * np.abs(w)) / radius
        out["wheel_speed_max"] = float(ws.max())
        over |= ws > limit * (1 + LIMIT_RTOL)
    out["first_limits"] = _first(t, over)
    e1 = np.asarray(res.e1)
    after = t >= TRANSIENT
    out["mean_e1"] = out["peak_e1"] = out["lag_time"] = out["lag_unforced_time"] = math.nan
    out["lag_nominal_time"] = math.nan
    # the nominal command: neither the filter nor the safe law's deadlock escape changed it
    nominal = (status & int(_core.status.filter_active | _core.status.escape)) == 0
    if after.any():
        out["mean_e1"] = float(np.mean(np.abs(e1[after])))
        out["peak_e1"] = float(e1[after].max())
        out["lag_time"] = float(((e1[after] > lag_e1) & ~active[after]).sum() * (t[1] - t[0]))
        # the reference p_d = p + e1 (cos, sin)(phi_d) and its depth in the deepest safe disc
        phi_d = np.asarray(res.phi_d)
        xd, yd = x + e1 * np.cos(phi_d), y + e1 * np.sin(phi_d)
        depth = np.zeros_like(t)
        for o in obstacles:
            cx = o.position[0] + o.velocity[0] * t
            cy = o.position[1] + o.velocity[1] * t
            depth = np.maximum(depth, o.radius + o.margin - np.hypot(xd - cx, yd - cy))
        unforced = (e1 > lag_e1 + depth) & ~active
        out["lag_unforced_time"] = float(unforced[after].sum() * (t[1] - t[0]))
        out["lag_nominal_time"] = float(((e1 > lag_e1) & nominal)[after].sum() * (t[1] - t[0]))
    out["final_e1"] = float(e1[-1])
    return out


# (family, run index, seed, preset); static/3/00029 with safe escapes a deadlock (3.13,
# tests/cpp/test_safe_law.cpp), so its rows carry status::escape.
CASES = [("static", 0, 11, "robust"), ("static", 3, 11, "robust"), ("moving", 1, 11, "robust"),
         ("moving", 4, 11, "robust"), ("sensing", 0, 11, "robust"), ("sensing", 5, 11, "robust"),
         ("experiment", 2, 11, "robust"), ("static", 29, 3, "safe")]


@pytest.mark.parametrize(("family", "index", "seed", "preset"), CASES)
def test_kernel_matches_the_numpy_definitions(family: str, index: int, seed: int,
                                              preset: str) -> None:
    fams = load_families(family)
    fam = fams[index % len(fams)]
    spec, res, refusal = simulate_task(RunTask(fam, seed, index, preset))
    assert res is not None, refusal
    if preset == "safe":
        assert (np.asarray(res.status) & int(_core.status.escape)).any()
    params = preset_params(spec.scale, preset)
    obstacles = [o.to_core() for o in spec.obstacles]
    wheel = None
    kw: dict[str, float] = {}
    if spec.scale == "experiment":
        wh = get_scenario("experiment").wheels
        arm = wh.lx + wh.ly if isinstance(wh, _core.MecanumWheels) else 0.5 * wh.track_width
        wheel = (arm, wh.radius, wh.max_wheel_speed)
        kw = {"wheel_arm": arm, "wheel_radius": wh.radius, "max_wheel_speed": wh.max_wheel_speed}
    lag = 1.0 if spec.scale == "paper" else 0.1
    got = _core.run_metrics(res, obstacles, u_max=params.u_max, w_max=params.w_max,
                            limit_rtol=LIMIT_RTOL, transient=TRANSIENT, lag_e1=lag, **kw)
    want = reference(res, obstacles, u_max=params.u_max, w_max=params.w_max, lag_e1=lag,
                     wheel=wheel)
    assert set(got) == set(want)
    for key, v in want.items():
        g = got[key]
        if isinstance(v, float) and math.isnan(v):
            assert math.isnan(g), key
        elif key == "min_distance":  # sqrt of a running min of squares vs min of square roots
            np.testing.assert_allclose(g, v, rtol=1e-15, atol=0, err_msg=key)
        elif key == "mean_e1":  # a running sum vs numpy's pairwise summation
            assert g == pytest.approx(v, rel=1e-12, abs=0), key
        elif isinstance(v, list):
            np.testing.assert_array_equal(np.asarray(g, float), np.asarray(v, float),
                                          err_msg=key)
        else:
            assert g == v, (key, g, v)


def test_kernel_sees_failures_and_the_row_reports_them() -> None:
    """A run with an obstacle on the path and no filter: the kernel finds the unsafe and
    collision times that the distance itself shows, and the row reports the earliest."""
    fam = load_families("static")[0]
    spec = sample_run(fam, 1, 0)
    params = preset_params(spec.scale, "robust")
    params.method = _core.Method.no_filter
    obstacles = [o.to_core() for o in spec.obstacles]
    res = _core.simulate(params, spec.reference(), obstacles, list(spec.initial_pose),
                         t_final=spec.duration, dt=spec.dt, stop_on=0)
    k = _core.run_metrics(res, obstacles, u_max=params.u_max, w_max=params.w_max)
    t = np.asarray(res.t)
    hit = False
    for j, o in enumerate(obstacles):
        d = np.hypot(np.asarray(res.x) - o.position[0], np.asarray(res.y) - o.position[1])
        inside = np.flatnonzero(d < o.radius + o.margin)
        assert (math.isnan(k["first_unsafe"][j]) if inside.size == 0
                else k["first_unsafe"][j] == t[inside[0]])
        hit = hit or inside.size > 0
    assert hit, "the layout should make the unfiltered robot enter a safe disc"
    row = run_metrics(res, spec.obstacles, u_max=params.u_max, w_max=params.w_max)
    assert row["unsafe"]
    assert row["failure_kind"] in ("unsafe", "collision", "funnel_exit", "limits")
    assert row["failure_time"] <= min(v for v in k["first_unsafe"] if not math.isnan(v))


def test_kernel_without_obstacles_or_transient() -> None:
    """No obstacles: no per-obstacle values; a run shorter than the transient: no tracking
    figures (NaN), but the final e1 and the command maxima."""
    sc = get_scenario("paper", preset="robust")
    res = _core.simulate(sc.params, sc.reference, [], sc.initial_pose, t_final=5.0, dt=1e-3)
    k = _core.run_metrics(res, [], u_max=sc.params.u_max, w_max=sc.params.w_max)
    assert k["min_distance"] == [] and k["first_unsafe"] == [] and k["infeasible_steps"] == 0
    assert math.isnan(k["mean_e1"]) and math.isnan(k["peak_e1"]) and math.isnan(k["lag_time"])
    assert k["final_e1"] == res.e1[-1]
    assert k["u_abs_max"] == float(np.abs(res.u).max()) and math.isnan(k["wheel_speed_max"])


def _same_value(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize(("family", "index"), [c[:2] for c in CASES if c[3] == "robust"])
@pytest.mark.parametrize("preset", ["robust", "safe"])
def test_metrics_reduced_during_the_run_equal_the_recorded_runs(family: str, index: int,
                                                                preset: str) -> None:
    """The campaign measures a run while simulating it (no time series): every metric equals,
    bit for bit, the one of the same run recorded at every step."""
    from safetrack.campaign.metrics import run_metrics
    from safetrack.campaign.runner import LENGTH_SCALE, _scenario

    fams = load_families(family)
    task = RunTask(fams[index % len(fams)], 11, index, preset)
    spec, lean, refusal = simulate_task(task, record=False)
    _, full, _ = simulate_task(task, record=True)
    assert lean is not None and full is not None, refusal
    assert lean.run_metrics is not None and full.run_metrics is None
    assert lean.rows <= 2 < full.rows and lean.steps == full.steps
    params = preset_params(spec.scale, preset)
    kw = {"u_max": params.u_max, "w_max": params.w_max,
          "length_scale": LENGTH_SCALE[spec.scale], "wheels": _scenario(spec.scale).wheels}
    a = run_metrics(lean, spec.obstacles, **kw)
    b = run_metrics(full, spec.obstacles, **kw)
    assert a.keys() == b.keys()
    for key in a:
        assert _same_value(a[key], b[key]), (key, a[key], b[key])
    # the reduced metrics survive pickling (a dask worker returns results that way)
    import pickle

    back = pickle.loads(pickle.dumps(lean))
    assert back.run_metrics.keys() == lean.run_metrics.keys()
    assert all(_same_value(back.run_metrics[k], v) for k, v in lean.run_metrics.items())


def test_run_metrics_options_are_validated() -> None:
    with pytest.raises(ValueError, match=r"wheel_radius = -1 is out of range"):
        _core.RunMetricsOptions(wheel_radius=-1.0)
    o = _core.RunMetricsOptions(u_max=3.0, transient=5.0)
    assert o.u_max == 3.0 and o.transient == 5.0 and o.w_max == math.inf
    o.lag_e1 = math.nan
    with pytest.raises(ValueError, match="lag_e1"):
        o.validate()
