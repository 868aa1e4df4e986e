"""One run of the comparison, measured: a (preset, method, time model) of a scenario.

:func:`execute` runs it (``zoh``: :func:`safetrack.simulate`; ``continuous``:
:func:`safetrack.simulate_continuous`), :func:`measure` adds what the report needs to
:func:`safetrack.metrics.run_metrics`, :func:`objectives` checks the issue's objectives,
:func:`write_csv` writes the time series.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import _core
from ..jsonio import params_to_json
from ..metrics import CSV_COLUMNS as CSV_COLUMNS  # re-exported: the CSV columns
from ..metrics import json_float, run_metrics, write_timeseries_csv
from ..scenarios import Scenario, closest_approaches

#: The compared methods: ``Method`` names, also their names in metrics.json and file names.
METHODS: tuple[str, ...] = ("proposed", "no_filter", "inflexible")
#: The time models.
TIME_MODELS: tuple[str, ...] = ("zoh", "continuous")

#: Spacing of the CSV rows [s].
CSV_EVERY_S = 0.05
#: Continuous model: solver and tolerances.
CONTINUOUS_METHOD = "Radau"
CONTINUOUS_RTOL = 1e-8
CONTINUOUS_ATOL = 1e-10
CONTINUOUS_SAMPLE_DT = 0.01

#: Objectives of the issue: command limits after the start-up [m/s, rad/s]; "tracking has
#: recovered" means e1 below RECOVERY_FRACTION of the smallest safe radius (1 m for the paper's
#: 4 m), after each closest approach and at the end.
STARTUP_S = 5.0
U_LIMIT = 3.0
W_LIMIT = 2.0
RECOVERY_FRACTION = 0.25


def recovery_threshold(scenario: Scenario) -> float:
    """e1 below which tracking counts as recovered [m]: RECOVERY_FRACTION x min safe radius."""
    radii = scenario.safe_radii()
    return RECOVERY_FRACTION * min(radii) if radii else math.inf

# ---------------------------------------------------------------------------- runs ---


@dataclass
class Run:
    """One closed-loop run and its metrics (the dict written to metrics.json)."""

    preset: str
    method: str
    time_model: str
    dt: float | None
    params: Any
    scenario: Scenario
    result: Any
    wall_time: float
    metrics: dict[str, Any]
    solver: dict[str, Any] | None = None

    @property
    def key(self) -> str:
        return f"{self.preset}-{self.method}-{self.time_model}"

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "preset": self.preset,
            "method": self.method,
            "time_model": self.time_model,
            "dt": json_float(self.dt),
            "t0": json_float(self.scenario.t0),
            "t_final": json_float(self.scenario.t_final),
            "wall_time_s": json_float(self.wall_time),
            "params": params_to_json(self.params),
        }
        if self.solver is not None:
            doc["solver"] = self.solver
        doc.update(self.metrics)
        return doc


def preset_params(scenario: Scenario, preset: str, method: str) -> Any:
    """The scenario's ControllerParams of ``preset`` for ``method`` (a name of METHODS)."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is unknown; allowed: {', '.join(METHODS)}")
    if preset not in scenario.presets:
        raise ValueError(
            f"preset = {preset!r} is unknown for scenario {scenario.name!r}; allowed: "
            f"{', '.join(scenario.presets)}"
        )
    return scenario.preset(preset, method)


def simulate_zoh(scenario: Scenario, params: Any, dt: float, record_every: int = 1) -> Any:
    """The sampled controller (ZOH at dt) with the RK4 plant; stops at the default stop bits."""
    return _core.simulate(
        params, scenario.reference, scenario.obstacles, scenario.initial_pose,
        t_final=scenario.t_final, dt=dt, t0=scenario.t0, record_every=record_every,
    )


def simulate_ode(
    scenario: Scenario, params: Any, progress: Callable[[float], None] | None = None
) -> Any:
    """The continuous closed loop (stiff ODE solver), see :mod:`safetrack.continuous`."""
    from ..continuous import simulate_continuous

    span = scenario.t_final - scenario.t0

    def report(t: float) -> None:
        if progress is not None:
            progress((float(t) - scenario.t0) / span)

    return simulate_continuous(
        params, scenario.reference, scenario.obstacles, scenario.initial_pose,
        t0=scenario.t0, t_final=scenario.t_final, rtol=CONTINUOUS_RTOL, atol=CONTINUOUS_ATOL,
        method=CONTINUOUS_METHOD, sample_dt=CONTINUOUS_SAMPLE_DT,
        progress=report if progress is not None else None,
    )


def execute(
    scenario: Scenario,
    preset: str,
    method: str,
    time_model: str,
    dt: float | None = None,
    params: Any = None,
    progress: Callable[[float], None] | None = None,
    closest: Sequence[tuple[float, float]] | None = None,
    record_every: int = 1,
) -> Run:
    """Run one (preset, method, time model) and measure it.

    ``params`` overrides the preset's parameters (the sensitivity study); ``dt`` defaults to the
    scenario's and is ignored (None in the record) for the continuous model.
    """
    if params is None:
        params = preset_params(scenario, preset, method)
    solver: dict[str, Any] | None = None
    start = time.perf_counter()
    if time_model == "zoh":
        step = float(scenario.dt if dt is None else dt)
        result = simulate_zoh(scenario, params, step, record_every)
        run_dt: float | None = step
    elif time_model == "continuous":
        result = simulate_ode(scenario, params, progress)
        run_dt = None
        solver = {
            "method": CONTINUOUS_METHOD, "rtol": CONTINUOUS_RTOL, "atol": CONTINUOUS_ATOL,
            "sample_dt": CONTINUOUS_SAMPLE_DT,
            "nfev": _int_or_none(getattr(result, "nfev", None)),
            "solver_wall_time_s": json_float(getattr(result, "wall_time", None)),
        }
    else:
        raise ValueError(
            f"time_model = {time_model!r} is unknown; allowed: {', '.join(TIME_MODELS)}"
        )
    wall = time.perf_counter() - start
    metrics = measure(result, scenario, closest, params)
    return Run(preset, method, time_model, run_dt, params, scenario, result, wall, metrics,
               solver)


def _int_or_none(v: Any) -> int | None:
    return None if v is None else int(v)


# ------------------------------------------------------------------------ metrics ---


def measure(
    result: Any,
    scenario: Scenario,
    closest: Sequence[tuple[float, float]] | None = None,
    params: Any = None,
) -> dict[str, Any]:
    """:func:`safetrack.metrics.run_metrics` plus the quantities the report needs.

    Extra keys: ``max_abs_e2``, ``min_e1``, ``abs_u_at_end`` (|u| on the last row),
    ``saturated_steps_after_5s`` and ``last_saturated_time`` (u or w clipped by u_max/w_max),
    ``first_filter_active_distance`` (distance to the nearest obstacle then) and
    ``e1_at_first_filter_active``, ``zeta1_pin_error`` (relative deviation of
    zeta_1 from eq. (12), see :func:`_zeta1_pin_error`), and per obstacle
    ``reference_closest_time`` (when the reference is closest to its centre),
    ``e1_at_reference_closest``, ``peak_e1`` (max e1 over the obstacle's segment, see
    :func:`_segments`) and ``recovery_delay`` (time after the closest approach until e1 first
    drops below ``recovery_e1`` = :func:`recovery_threshold`; None if it never does).
    """
    m = run_metrics(result, scenario)
    kind = getattr(result, "failure_kind", None)
    if m["failure"] is not None and isinstance(kind, str) and kind:
        m["failure"]["kind"] = kind

    t = np.asarray(result.t, dtype=float)
    e1 = np.asarray(result.e1, dtype=float)
    e2 = np.asarray(result.e2, dtype=float)
    u = np.asarray(result.u, dtype=float)
    status = np.asarray(result.status, dtype=np.uint32)
    n_obs = int(result.n_obstacles)

    m["max_abs_e2"] = _finite_max(np.abs(e2))
    m["min_e1"] = _finite_min(e1)
    m["abs_u_at_end"] = json_float(abs(u[-1])) if u.size else None

    sat_bits = np.uint32(_core.status.u_saturated | _core.status.w_saturated)
    sat = (status & sat_bits) != 0
    late = t >= scenario.t0 + STARTUP_S
    m["saturated_steps_after_5s"] = int(np.count_nonzero(sat & late))
    m["last_saturated_time"] = json_float(t[sat][-1]) if sat.any() else None

    active = np.flatnonzero(status & np.uint32(_core.status.filter_active))
    if active.size and n_obs:
        d = np.asarray(result.distance, dtype=float).reshape(t.size, n_obs)
        m["first_filter_active_distance"] = json_float(np.nanmin(d[active[0]]))
        m["e1_at_first_filter_active"] = json_float(e1[active[0]])
    else:
        m["first_filter_active_distance"] = None
        m["e1_at_first_filter_active"] = None

    l1 = math.nan if params is None else float(params.l_1)
    m["zeta1_pin_error"] = _zeta1_pin_error(result, scenario, l1)

    if closest is None:
        closest = closest_approaches(scenario)
    t_close = [float(tc) for _, tc in closest]
    m["reference_closest_time"] = t_close
    m["e1_at_reference_closest"] = [
        json_float(np.interp(tc, t, e1)) if t.size and tc <= t[-1] else None for tc in t_close
    ]
    threshold = recovery_threshold(scenario)
    m["recovery_e1"] = json_float(threshold)
    bounds = _segments(t_close, scenario.t0, scenario.t_final)
    peaks: list[float | None] = []
    delays: list[float | None] = []
    for tc, (lo, hi) in zip(t_close, bounds):
        seg = (t >= lo) & (t <= hi)
        peaks.append(_finite_max(e1[seg]) if seg.any() else None)
        after = np.flatnonzero((t > tc) & (e1 < threshold))
        delays.append(json_float(t[after[0]] - tc) if after.size else None)
    m["peak_e1"] = peaks
    m["recovery_delay"] = delays
    return m


def _finite_max(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else None


def _finite_min(a: np.ndarray) -> float | None:
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else None


def _segments(t_close: Sequence[float], t0: float, t1: float) -> list[tuple[float, float]]:
    """Per obstacle, the interval between the midpoints to the neighbouring closest approaches
    (from t0 for the first, to t1 for the last)."""
    order = np.argsort(t_close)
    ts = [float(t_close[i]) for i in order]
    if not ts:
        return []
    # The first segment starts half-way to the first closest approach: the start-up transient
    # (e1 from its initial value) is not part of any obstacle's passage.
    edges = [0.5 * (t0 + ts[0])] + [0.5 * (a + b) for a, b in zip(ts[:-1], ts[1:])] + [t1]
    out: list[tuple[float, float]] = [(t0, t1)] * len(ts)
    for rank, i in enumerate(order):
        out[int(i)] = (edges[rank], edges[rank + 1])
    return out


def _zeta1_pin_error(result: Any, scenario: Scenario, l1: float) -> dict[str, Any] | None:
    """How far zeta_1 strays from eq. (12): zeta_1(t) = zeta_1(t_ref) e^(-L1 (t - t_ref)).

    t_ref is the first row after the last step with u or w clipped (eq. 12 assumes u = u*; t0
    when nothing was clipped). Returns {"max_abs", "t_ref", "zeta_ref"}: the largest absolute
    deviation over [t_ref, end], the end being 1 s before the stop of a stopped run (its last
    steps are the breakdown itself). Absolute, not relative: zeta_1 decays to below what its
    computation from the position of e1 in its band resolves.
    """
    zeta = getattr(result, "zeta_1", None)
    if zeta is None or not math.isfinite(l1):
        return None
    zeta = np.asarray(zeta, dtype=float)
    t = np.asarray(result.t, dtype=float)
    status = np.asarray(result.status, dtype=np.uint32)
    sat = np.flatnonzero(status & np.uint32(_core.status.u_saturated | _core.status.w_saturated))
    k0 = int(sat[-1]) + 1 if sat.size else 0
    if k0 >= zeta.size - 1 or not math.isfinite(zeta[k0]):
        return None
    t_last = float(t[-1]) - (0.0 if bool(result.completed) else 1.0)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        predicted = zeta[k0] * np.exp(-l1 * (t - t[k0]))
        sel = (t >= t[k0]) & (t <= t_last)
        dev = np.abs(zeta[sel] - predicted[sel])
    dev = dev[np.isfinite(dev)]
    if not dev.size:
        return None
    return {"max_abs": float(dev.max()), "t_ref": float(t[k0]), "zeta_ref": float(zeta[k0])}


def objectives(m: dict[str, Any]) -> dict[str, bool]:
    """The issue's five objectives for one run's metrics (see REPORT.md for the wording).

    safe: min_h >= 0 and min_clearance >= 0 for every obstacle; inside_bounds: completed and both
    worst margins > 0; bounded_commands: |u| <= U_LIMIT and |w| <= W_LIMIT after the start-up and
    no clipping by u_max/w_max then; recovers: e1 < recovery_e1 after each closest approach and
    at the end; feasible: no infeasible step and no non-finite value.
    """

    def nonneg(values: Sequence[float | None]) -> bool:
        return all(v is not None and v >= 0.0 for v in values)

    def positive(v: float | None) -> bool:
        return v is not None and v > 0.0

    def at_most(v: float | None, limit: float) -> bool:
        return v is not None and v <= limit

    out = {
        "safe": nonneg(m["min_h"]) and nonneg(m["min_clearance"]),
        "inside_bounds": bool(m["completed"]) and positive(m["worst_margin_e1"])
        and positive(m["worst_margin_e2"]),
        "bounded_commands": at_most(m["max_abs_u_after_5s"], U_LIMIT)
        and at_most(m["max_abs_w_after_5s"], W_LIMIT)
        and int(m.get("saturated_steps_after_5s", 0)) == 0,
        "recovers": all(d is not None for d in m["recovery_delay"])
        and m["final_e1"] is not None and m["final_e1"] < float(m["recovery_e1"]),
        "feasible": int(m["infeasible_steps"]) == 0 and not bool(m["nonfinite"]),
    }
    out["all"] = all(out.values())
    return out


# ------------------------------------------------------------------------------ CSV ---

def grid_rows(t: np.ndarray, every_s: float) -> np.ndarray:
    """Indices of the first rows at or after each multiple of every_s from t[0], plus the last."""
    t = np.asarray(t, dtype=float)
    n = t.size
    if n == 0:
        return np.zeros(0, dtype=int)
    grid = t[0] + every_s * np.arange(int(math.floor((t[-1] - t[0]) / every_s + 1e-9)) + 1)
    idx = np.searchsorted(t, grid - 1e-9 * max(1.0, abs(float(t[-1]))), side="left")
    idx = np.unique(np.clip(idx, 0, n - 1))
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return np.asarray(idx, dtype=int)


def write_csv(result: Any, path: Path, every_s: float = CSV_EVERY_S) -> int:
    """The run's time series every ``every_s`` seconds (and its last row); returns the rows."""
    return write_timeseries_csv(result, path, grid_rows(np.asarray(result.t, dtype=float), every_s))


