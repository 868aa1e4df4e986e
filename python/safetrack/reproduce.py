"""``safetrack reproduce``: the paper's section A comparison, run and measured.

For each preset of a scenario (``paper``: the paper's values; ``robust``: the shipped
configuration) and each time model (``zoh``: the controller sampled at dt and held, the plant
integrated by RK4; ``continuous``: the closed loop as an ODE solved by a stiff solver), the three
compared methods are run: ``proposed``, ``no_cbf`` (``Method.no_filter``: w = w*) and
``inflexible`` (eta = 0). The results are written as ``metrics.json``, one CSV per run, the
paper's Figs. 1-5 per preset, ``sensitivity.json`` (one-at-a-time variations of the robust preset,
the ablations that revert each of its changes, and a dt scan of the paper preset) and
``REPORT.md``, whose every number comes from these runs.

Nothing here tunes a preset: the runs use the scenario's presets as they are.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

import numpy as np

from . import _core
from .metrics import CSV_COLUMNS as CSV_COLUMNS  # re-exported: the CSV columns
from .metrics import json_float, run_metrics, write_timeseries_csv
from .scenarios import Scenario, closest_approaches, load_scenario

#: The compared methods, by their names in metrics.json.
METHODS: tuple[str, ...] = ("proposed", "no_cbf", "inflexible")
#: ``Method`` name of each compared method.
CORE_METHOD: dict[str, str] = {
    "proposed": "proposed", "no_cbf": "no_filter", "inflexible": "inflexible",
}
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

#: The sensitivity study: time steps [s] and factors.
SENSITIVITY_DTS: tuple[float, ...] = (1e-3, 5e-3, 1e-2, 2e-2)
SENSITIVITY_FACTORS: tuple[float, ...] = (0.5, 2.0)
RADIUS_FACTORS: tuple[float, ...] = (0.8, 1.2)
#: dt scan of the paper preset (where the sampled controller breaks).
PAPER_DT_SCAN: tuple[float, ...] = (1e-4, 1e-3, 5e-3, 1e-2, 2e-2)

#: Names of the four tau_scale entries.
TAU_SCALE_NAMES: tuple[str, ...] = ("1r", "1l", "2r", "2l")

_PERF_FIELDS: tuple[str, ...] = ("rho_0", "rho_inf", "mu", "delta_r", "delta_l")


# ---------------------------------------------------------------------- progress bar ---


class ProgressBar:
    """A one-line ``\\r`` progress bar on a text stream (stderr by default).

    The bar advances by whole items (runs) and, within an item, by the fraction reported to
    :meth:`update`. Redraws are throttled to ``min_interval`` seconds.
    """

    def __init__(
        self,
        total: int,
        stream: TextIO | None = None,
        enabled: bool = True,
        width: int = 28,
        min_interval: float = 0.2,
    ) -> None:
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        isatty = getattr(self.stream, "isatty", None)
        # Not a terminal (a log file, a pipe): redraw rarely so the log stays short.
        self.min_interval = min_interval if (callable(isatty) and isatty()) else 5.0
        self.done = 0
        self.fraction = 0.0
        self.label = ""
        self.start_time = time.perf_counter()
        self._last_draw = -math.inf
        self._drawn = False

    def start(self, label: str) -> None:
        self.label = label
        self.fraction = 0.0
        self._draw()

    def update(self, fraction: float) -> None:
        if math.isfinite(fraction):
            self.fraction = min(max(float(fraction), 0.0), 1.0)
        self._draw()

    def finish_item(self) -> None:
        self.done = min(self.done + 1, self.total)
        self.fraction = 0.0
        self._draw()

    def close(self) -> None:
        if self.enabled:
            self.label = "done"
            self._draw(force=True)
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
        self._drawn = False

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last_draw < self.min_interval:
            return
        self._last_draw = now
        total_fraction = min((self.done + self.fraction) / self.total, 1.0)
        filled = int(round(self.width * total_fraction))
        bar = "#" * filled + "." * (self.width - filled)
        line = (f"\r[{bar}] {self.done}/{self.total} {100.0 * total_fraction:5.1f}% "
                f"{now - self.start_time:6.1f} s  {self.label}")
        self.stream.write(f"{line[:110]:<110}")
        self.stream.flush()
        self._drawn = True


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
        from .cli import params_to_json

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
    if method not in CORE_METHOD:
        raise ValueError(f"method = {method!r} is unknown; allowed: {', '.join(METHODS)}")
    if preset not in scenario.presets:
        raise ValueError(
            f"preset = {preset!r} is unknown for scenario {scenario.name!r}; allowed: "
            f"{', '.join(scenario.presets)}"
        )
    return scenario.preset(preset, CORE_METHOD[method])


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
    from .continuous import simulate_continuous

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


# ---------------------------------------------------------------- parameter changes ---


def _params_leaves(params: Any) -> dict[str, Any]:
    """Flat {path: value} of a ControllerParams (perf_i.* and tau_scale[k] as leaves)."""
    from .cli import params_to_json

    flat: dict[str, Any] = {}
    for k, v in params_to_json(params).items():
        if k == "method":
            continue
        if isinstance(v, dict):
            for k2, v2 in v.items():
                flat[f"{k}.{k2}"] = v2
        elif isinstance(v, list):
            for i, v2 in enumerate(v):
                name = TAU_SCALE_NAMES[i] if k == "tau_scale" and i < 4 else str(i)
                flat[f"{k}[{name}]"] = v2
        else:
            flat[k] = v
    return flat


def param_changes(base: Any, other: Any) -> list[dict[str, Any]]:
    """Every leaf where ``other`` differs from ``base``: [{"field", "base", "value"}]."""
    a, b = _params_leaves(base), _params_leaves(other)
    return [{"field": k, "base": a[k], "value": b[k]} for k in a if a[k] != b.get(k)]


def with_leaf(params: Any, leaf: str, source: Any) -> Any:
    """A copy of params with one leaf (as named by :func:`param_changes`) taken from source."""
    p = params.copy()
    if "." in leaf:
        top, sub = leaf.split(".", 1)
        perf = getattr(p, top)
        values = {f: getattr(perf, f) for f in _PERF_FIELDS}
        values[sub] = getattr(getattr(source, top), sub)
        setattr(p, top, _core.PerformanceParams(**values))
        return p
    if "[" in leaf:
        top, idx = leaf[:-1].split("[", 1)
        i = TAU_SCALE_NAMES.index(idx) if top == "tau_scale" else int(idx)
        vec = list(np.asarray(getattr(p, top), dtype=float))
        vec[i] = float(np.asarray(getattr(source, top), dtype=float)[i])
        setattr(p, top, vec)
        return p
    setattr(p, leaf, getattr(source, leaf))
    return p


def with_field(params: Any, top: str, source: Any) -> Any:
    """A copy of params with a whole top-level field taken from source."""
    p = params.copy()
    setattr(p, top, getattr(source, top))
    return p


# ---------------------------------------------------------------- auxiliary studies ---


def _summary_row(name: str, change: str, run: Run) -> dict[str, Any]:
    m = run.metrics
    keys = ("completed", "failure", "first_filter_active_time", "min_h", "min_clearance",
            "worst_margin_e1", "worst_margin_e2", "max_abs_u_after_5s", "max_abs_w_after_5s",
            "max_abs_e2", "peak_e1", "recovery_delay", "final_e1", "infeasible_steps",
            "nonfinite", "saturated_steps_after_5s")
    row: dict[str, Any] = {"name": name, "change": change, "dt": json_float(run.dt),
                           "wall_time_s": json_float(run.wall_time)}
    row.update({k: m[k] for k in keys})
    row["objectives"] = objectives(m)
    return row


def scaled_obstacles(scenario: Scenario, factor: float) -> Scenario:
    """A copy of the scenario with every R_o scaled by factor and rho_o unchanged."""
    sc = copy.copy(scenario)
    sc.obstacles = [
        _core.Obstacle(position=tuple(np.asarray(o.position, dtype=float).reshape(2)),
                       velocity=tuple(np.asarray(o.velocity, dtype=float).reshape(2)),
                       radius=float(o.radius) * factor, margin=float(o.margin),
                       beta=float(o.beta))
        for o in scenario.obstacles
    ]
    return sc


def sensitivity_cases(
    scenario: Scenario, params: Any, dt: float
) -> list[tuple[str, str, Scenario, Any, float]]:
    """(name, change, scenario, params, dt) of each sensitivity row of the robust preset."""
    cases: list[tuple[str, str, Scenario, Any, float]] = [
        ("nominal", "none", scenario, params, dt)
    ]
    for attr, label in (("kappa_1", "kappa_1"), ("iota", "iota"), ("l_1", "L1")):
        base = float(getattr(params, attr))
        for f in SENSITIVITY_FACTORS:
            cases.append((f"{label} x{f:g}", f"{label} = {base * f:g} (nominal {base:g})",
                          scenario, params.replace(**{attr: base * f}), dt))
    for step in SENSITIVITY_DTS:
        cases.append((f"dt {step * 1e3:g} ms", f"dt = {step:g} s", scenario, params, step))
    radii = sorted({float(o.radius) for o in scenario.obstacles})
    for f in RADIUS_FACTORS:
        sc = scaled_obstacles(scenario, f)
        new = sorted({float(o.radius) for o in sc.obstacles})
        cases.append((f"R_o x{f:g}",
                      f"R_o = {', '.join(f'{r:g}' for r in new)} m (nominal "
                      f"{', '.join(f'{r:g}' for r in radii)}), rho_o unchanged",
                      sc, params, dt))
    return cases


def run_sensitivity(
    scenario: Scenario, preset: str, dt: float, bar: ProgressBar | None = None
) -> list[dict[str, Any]]:
    """ZOH runs of the proposed method for each :func:`sensitivity_cases` row."""
    params = preset_params(scenario, preset, "proposed")
    rows = []
    for name, change, sc, p, step in sensitivity_cases(scenario, params, dt):
        if bar is not None:
            bar.start(f"sensitivity: {name}")
        run = execute(sc, preset, "proposed", "zoh", step, params=p)
        rows.append(_summary_row(name, change, run))
        if bar is not None:
            bar.finish_item()
    return rows


def ablation_cases(base: Any, robust: Any) -> list[tuple[str, str, Any]]:
    """(name, change, params): the robust preset with each of its changes reverted.

    One case per changed leaf, plus one per changed vector field as a whole when it has several
    changed entries (e.g. all of tau_scale).
    """
    changes = param_changes(base, robust)
    cases: list[tuple[str, str, Any]] = []
    vectors: dict[str, int] = {}
    for c in changes:
        leaf = c["field"]
        cases.append((f"revert {leaf}", f"{leaf} = {c['base']} (robust {c['value']})",
                      with_leaf(robust, leaf, base)))
        if "[" in leaf:
            top = leaf.split("[", 1)[0]
            vectors[top] = vectors.get(top, 0) + 1
    for top, count in vectors.items():
        if count > 1:
            cases.append((f"revert {top}", f"{top} = {_params_leaves_vector(base, top)}",
                          with_field(robust, top, base)))
    return cases


def _params_leaves_vector(params: Any, top: str) -> list[float]:
    return [float(v) for v in np.asarray(getattr(params, top), dtype=float)]


def run_ablations(
    scenario: Scenario, base_preset: str, preset: str, dt: float, bar: ProgressBar | None = None
) -> list[dict[str, Any]]:
    """ZOH runs (proposed) of the robust preset with each change reverted to the paper value."""
    base = preset_params(scenario, base_preset, "proposed")
    robust = preset_params(scenario, preset, "proposed")
    rows = []
    for name, change, p in ablation_cases(base, robust):
        if bar is not None:
            bar.start(f"ablation: {name}")
        run = execute(scenario, preset, "proposed", "zoh", dt, params=p)
        rows.append(_summary_row(name, change, run))
        if bar is not None:
            bar.finish_item()
    return rows


def fit_e1_decay(result: Any, t0: float, skip: float = 20.0) -> dict[str, Any] | None:
    """Least-squares fit ln e1 = ln C - lambda t over [t0 + skip, end of the obstacle-free part].

    The window ends 1 s before the first row with tau > 0 (an obstacle within iota R_o) or 1 s
    before the end of the run. Returns {"lambda", "C", "t_start", "t_end"} or None.
    """
    t = np.asarray(result.t, dtype=float)
    e1 = np.asarray(result.e1, dtype=float)
    if t.size < 10:
        return None
    t_stop = float(t[-1]) - 1.0
    tau = getattr(result, "tau", None)
    if tau is not None:
        on = np.flatnonzero(np.asarray(tau, dtype=float) > 0.0)
        if on.size:
            t_stop = min(t_stop, float(t[on[0]]) - 1.0)
    sel = (t >= t0 + skip) & (t <= t_stop) & (e1 > 0.0) & np.isfinite(e1)
    if np.count_nonzero(sel) < 10:
        return None
    slope, intercept = np.polyfit(t[sel], np.log(e1[sel]), 1)
    return {"lambda": float(-slope), "C": float(math.exp(intercept)),
            "t_start": float(t[sel][0]), "t_end": float(t[sel][-1])}


def paper_dt_scan(
    scenario: Scenario, preset: str, bar: ProgressBar | None = None
) -> list[dict[str, Any]]:
    """The paper preset (proposed, ZOH) at each dt of PAPER_DT_SCAN: where the sampled loop breaks.

    Per dt: the outcome, e1 and |u| on the last (failing) row, |u| dt / 2 there, and the failure
    time predicted by the fitted decay e1 = C e^(-lambda t) reaching |u| dt / 2.
    """
    params = preset_params(scenario, preset, "proposed")
    rows = []
    for step in PAPER_DT_SCAN:
        if bar is not None:
            bar.start(f"paper dt scan: {step * 1e3:g} ms")
        every = max(1, int(round(1e-3 / step)))
        run = execute(scenario, preset, "proposed", "zoh", step, params=params,
                      record_every=every)
        m = run.metrics
        fit = fit_e1_decay(run.result, scenario.t0)
        e1_end = m["final_e1"]
        u_end = m["abs_u_at_end"]
        half_step = None if u_end is None else 0.5 * u_end * step
        predicted = None
        if fit is not None and half_step is not None and half_step > 0.0:
            predicted = math.log(fit["C"] / half_step) / fit["lambda"] + 0.0
        rows.append({
            "dt": step, "completed": m["completed"], "failure": m["failure"],
            "e1_at_end": e1_end, "abs_u_at_end": u_end, "half_u_dt": half_step,
            "fit": fit, "predicted_failure_time": json_float(predicted),
            "first_filter_active_time": m["first_filter_active_time"],
        })
        if bar is not None:
            bar.finish_item()
    return rows


def paper_finding(runs: Sequence[Run], scenario: Scenario) -> dict[str, Any]:
    """The measured facts behind the finding about the paper's parameters (proposed runs)."""
    out: dict[str, Any] = {"runs": {}}
    for run in runs:
        p = run.params
        out["delta_1r"] = float(p.perf_1.delta_r)
        out["delta_1l"] = float(p.perf_1.delta_l)
        out["rho_1inf"] = float(p.perf_1.rho_inf)
        out["rho_10"] = float(p.perf_1.rho_0)
        out["mu_1"] = float(p.perf_1.mu)
        out["l_1"] = float(p.l_1)
        out["centre_limit"] = 0.5 * float(p.perf_1.rho_inf) * (
            float(p.perf_1.delta_r) - float(p.perf_1.delta_l))
        res = run.result
        t = np.asarray(res.t, dtype=float)
        e1 = np.asarray(res.e1, dtype=float)
        centre = 0.5 * (np.asarray(res.e1_upper, dtype=float)
                        + np.asarray(res.e1_lower, dtype=float))
        samples = {}
        for ts in (10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0):
            ts_abs = scenario.t0 + ts
            if t.size and ts_abs <= t[-1]:
                samples[f"{ts:g}"] = {"e1": json_float(np.interp(ts_abs, t, e1)),
                                      "centre": json_float(np.interp(ts_abs, t, centre))}
        last = -2 if t.size >= 2 and not bool(res.completed) else -1
        out["runs"][f"{run.method}-{run.time_model}"] = {
            "method": run.method,
            "time_model": run.time_model,
            "dt": json_float(run.dt),
            "completed": run.metrics["completed"],
            "failure": run.metrics["failure"],
            "t_end": run.metrics["t_end"],
            "e1_at_end": run.metrics["final_e1"],
            "e1_before_end": json_float(e1[last]) if e1.size else None,
            "abs_u_at_end": run.metrics["abs_u_at_end"],
            "half_u_dt": None if run.dt is None or run.metrics["abs_u_at_end"] is None
            else 0.5 * run.dt * run.metrics["abs_u_at_end"],
            "first_filter_active_time": run.metrics["first_filter_active_time"],
            "e1_at_first_filter_active": run.metrics["e1_at_first_filter_active"],
            "zeta1_pin_error": run.metrics["zeta1_pin_error"],
            "fit": fit_e1_decay(res, scenario.t0),
            "samples": samples,
            "max_abs_e2": run.metrics["max_abs_e2"],
            "worst_margin_e2": run.metrics["worst_margin_e2"],
            "worst_margin_e1": run.metrics["worst_margin_e1"],
            "min_e1": run.metrics["min_e1"],
        }
    return out


def robust_facts(
    runs: Sequence[Run],
    scenario: Scenario,
    base_params: Any,
    closest: Sequence[tuple[float, float]],
) -> dict[str, Any]:
    """Numbers derived from the robust preset's parameters, next to the measured ones."""
    proposed = [r for r in runs if r.method == "proposed"]
    if not proposed:
        return {}
    p = proposed[0].params
    ts = np.asarray(p.tau_scale, dtype=float)
    tau_bar = float(p.tau_max)
    kappa_1 = float(p.kappa_1)
    kappa_2 = float(p.kappa_2)
    safe = scenario.safe_radii()
    radii = [float(o.radius) for o in scenario.obstacles]
    rise = (ts[0] - ts[1]) * tau_bar / (2.0 * kappa_1) if math.isfinite(tau_bar) else math.inf
    log_term = math.log1p(tau_bar) if math.isfinite(tau_bar) else math.inf
    iota = float(p.iota)
    d_sat = [(iota * r + r * log_term) / (1.0 + log_term) if math.isfinite(log_term) else r
             for r in radii]
    base_iota = float(base_params.iota)
    # With the base preset's iota and this preset's cap (the ablation that reverts iota alone).
    d_sat_base = [(base_iota * r + r * log_term) / (1.0 + log_term) if math.isfinite(log_term)
                  else r for r in radii]
    tau_uncapped_at_safe = [
        math.expm1((iota * r - s) / (s - r)) if iota * r > s else 0.0 for r, s in zip(radii, safe)
    ]
    alpha = float(p.alpha)
    facts: dict[str, Any] = {
        "centre_limit": 0.5 * float(p.perf_1.rho_inf) * (float(p.perf_1.delta_r)
                                                         - float(p.perf_1.delta_l)),
        "base_centre_limit": 0.5 * float(base_params.perf_1.rho_inf) * (
            float(base_params.perf_1.delta_r) - float(base_params.perf_1.delta_l)),
        "e1_lower_limit": -float(p.perf_1.delta_l) * float(p.perf_1.rho_inf),
        "tau_scale": [float(v) for v in ts],
        "tau_bar": tau_bar,
        "rise": rise,
        "rise_needed": [s - d for s, (d, _) in zip(safe, closest)],
        "e2_band_limit": [
            float(p.perf_2.delta_r) * float(p.perf_2.rho_inf) + ts[2] * tau_bar / kappa_2,
            float(p.perf_2.delta_l) * float(p.perf_2.rho_inf) + ts[3] * tau_bar / kappa_2,
        ],
        "e2_inflexible_limit": [float(p.perf_2.delta_r) * float(p.perf_2.rho_inf),
                                float(p.perf_2.delta_l) * float(p.perf_2.rho_inf)],
        "iota": iota,
        "onset": [iota * r for r in radii],
        "onset_base": [base_iota * r for r in radii],
        "d_sat": d_sat,
        "d_sat_base": d_sat_base,
        "safe_radii": safe,
        "alpha": alpha,
        "tau_uncapped_at_safe": tau_uncapped_at_safe,
        "u_max": float(p.u_max),
        "w_max": float(p.w_max),
        "runs": {},
    }
    for run in runs:
        m = run.metrics
        u_act = None
        res = run.result
        status = np.asarray(res.status, dtype=np.uint32)
        active = np.flatnonzero(status & np.uint32(_core.status.filter_active))
        if active.size:
            u_act = json_float(abs(float(np.asarray(res.u, dtype=float)[active[0]])))
        est = None
        if u_act is not None:
            a = u_act / alpha
            est = a + math.sqrt(a * a + min(safe) ** 2)
        facts["runs"][f"{run.method}-{run.time_model}"] = {
            "final_e1": m["final_e1"], "peak_e1": m["peak_e1"], "max_abs_e2": m["max_abs_e2"],
            "worst_margin_e2": m["worst_margin_e2"], "worst_margin_e1": m["worst_margin_e1"],
            "first_filter_active_distance": m["first_filter_active_distance"],
            "u_at_first_filter_active": u_act, "activation_estimate": est,
            "zeta1_pin_error": m["zeta1_pin_error"], "recovery_delay": m["recovery_delay"],
            "last_saturated_time": m["last_saturated_time"],
            "max_abs_u_after_5s": m["max_abs_u_after_5s"],
            "max_abs_w_after_5s": m["max_abs_w_after_5s"],
        }
    return facts


# --------------------------------------------------------------------- orchestration ---


@dataclass
class ReproduceConfig:
    """Options of ``safetrack reproduce`` (see :func:`reproduce`)."""

    scenario: str = "paper"
    out: Path | None = None
    dt: float | None = None
    time_models: tuple[str, ...] = TIME_MODELS
    presets: tuple[str, ...] | None = None
    sensitivity: bool | None = None
    t_final: float | None = None
    plots: bool = True
    progress: bool = True
    command: str = "safetrack reproduce"
    stream: TextIO | None = None


@dataclass
class Reproduction:
    """What :func:`reproduce` wrote and measured."""

    out: Path
    scenario: Scenario
    runs: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    sensitivity: list[dict[str, Any]] | None = None
    ablations: list[dict[str, Any]] | None = None
    paper_dt_scan: list[dict[str, Any]] | None = None
    wall_time: float = 0.0


def _info(cfg: ReproduceConfig, text: str) -> None:
    stream = cfg.stream if cfg.stream is not None else sys.stdout
    stream.write(text + "\n")
    stream.flush()


def reproduce(cfg: ReproduceConfig) -> Reproduction:
    """Run every (preset, time model, method) and write the files into cfg.out."""
    start = time.perf_counter()
    scenario = load_scenario(cfg.scenario)
    if cfg.dt is not None:
        scenario.dt = float(cfg.dt)
    if cfg.t_final is not None:
        scenario.t_final = float(cfg.t_final)
    if not scenario.t_final > scenario.t0:
        raise ValueError(f"t_final = {scenario.t_final:g} must be > t0 = {scenario.t0:g}")
    all_presets = list(scenario.preset_names())
    presets = list(all_presets if cfg.presets is None else cfg.presets)
    for name in presets:
        if name not in scenario.presets:
            raise ValueError(
                f"preset = {name!r} is unknown for scenario {scenario.name!r}; allowed: "
                f"{', '.join(all_presets)}, all"
            )
    for tm in cfg.time_models:
        if tm not in TIME_MODELS:
            raise ValueError(f"time model = {tm!r} is unknown; allowed: zoh, continuous, both")
    time_models = [tm for tm in TIME_MODELS if tm in cfg.time_models]
    base_preset = "paper" if "paper" in scenario.presets else all_presets[0]
    robust_preset = "robust" if "robust" in scenario.presets else None
    do_sens = cfg.sensitivity
    if do_sens is None:
        do_sens = robust_preset is not None and robust_preset in presets
    if do_sens and robust_preset is None:
        raise ValueError(f"scenario {scenario.name!r} has no 'robust' preset for --sensitivity")

    out = cfg.out if cfg.out is not None else Path("out") / scenario.name
    out.mkdir(parents=True, exist_ok=True)
    closest = closest_approaches(scenario)

    _info(cfg, f"scenario {scenario.name!r}: {scenario.description}")
    _info(cfg, f"closest approach of the reference to each obstacle centre over "
               f"[{scenario.t0:g}, {scenario.t_final:g}] s:")
    for k, ((d, tc), safe) in enumerate(zip(closest, scenario.safe_radii())):
        inside = "inside" if d < safe else "outside"
        _info(cfg, f"  obstacle {k + 1}: {d:.3f} m at t = {tc:.2f} s ({inside} the safe radius "
                   f"{safe:g} m)")

    n_items = len(presets) * len(time_models) * len(METHODS)
    robust_params = None
    base_params = preset_params(scenario, base_preset, "proposed")
    if robust_preset is not None:
        robust_params = preset_params(scenario, robust_preset, "proposed")
    if do_sens and robust_params is not None:
        n_items += len(sensitivity_cases(scenario, robust_params, scenario.dt))
        n_items += len(ablation_cases(base_params, robust_params))
    if base_preset in presets and "zoh" in time_models:
        n_items += len(PAPER_DT_SCAN)
    bar = ProgressBar(n_items, enabled=cfg.progress)

    rep = Reproduction(out=out, scenario=scenario)
    findings: dict[str, Any] = {}
    facts: dict[str, Any] = {}
    try:
        for preset in presets:
            for tm in time_models:
                group: dict[str, Run] = {}
                for method in METHODS:
                    label = f"{preset} / {method} / {tm}"
                    bar.start(label)
                    run = execute(scenario, preset, method, tm, scenario.dt,
                                  progress=bar.update, closest=closest)
                    bar.finish_item()
                    group[method] = run
                    rep.runs.append(run.to_json())
                    csv = out / f"timeseries-{run.key}.csv"
                    write_csv(run.result, csv)
                    rep.files.append(csv)
                if cfg.plots:
                    from .plotting import plot_paper_figures

                    suffix = f"-{preset}" if tm == "zoh" else f"-{preset}-continuous"
                    dt_label = (f"ZOH dt = {scenario.dt * 1e3:g} ms" if tm == "zoh"
                                else "continuous")
                    bar.label = f"figures {preset} / {tm}"
                    bar.update(0.0)
                    rep.files += plot_paper_figures(
                        {m: r.result for m, r in group.items()}, scenario, out, suffix,
                        title=f"({scenario.name}, preset {preset}, {dt_label})",
                        dt=scenario.dt if tm == "zoh" else None,
                    )
                if preset == base_preset:
                    findings.setdefault("runs", {})
                    f = paper_finding([group["proposed"], group["inflexible"], group["no_cbf"]],
                                      scenario)
                    findings["runs"].update(f.pop("runs"))
                    findings.update(f)
                if preset == robust_preset:
                    f = robust_facts(list(group.values()), scenario, base_params, closest)
                    runs_f = f.pop("runs", {})
                    facts.setdefault("runs", {}).update(runs_f)
                    facts.update(f)
                del group
        if base_preset in presets and "zoh" in time_models:
            rep.paper_dt_scan = paper_dt_scan(scenario, base_preset, bar)
        if do_sens and robust_preset is not None:
            rep.sensitivity = run_sensitivity(scenario, robust_preset, scenario.dt, bar)
            rep.ablations = run_ablations(scenario, base_preset, robust_preset, scenario.dt, bar)
    finally:
        bar.close()

    doc = {"scenario": scenario.name, "runs": rep.runs}
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    rep.files.insert(0, metrics_path)
    if rep.sensitivity is not None or rep.paper_dt_scan is not None:
        sens_doc = {
            "scenario": scenario.name,
            "preset": robust_preset if rep.sensitivity is not None else None,
            "method": "proposed",
            "time_model": "zoh",
            "dt": scenario.dt,
            "limits": {"u_after_5s": U_LIMIT, "w_after_5s": W_LIMIT,
                       "recovery_e1": recovery_threshold(scenario)},
            "rows": rep.sensitivity or [],
            "ablations": rep.ablations or [],
            "paper_dt_scan": rep.paper_dt_scan or [],
        }
        sens_path = out / "sensitivity.json"
        sens_path.write_text(json.dumps(_jsonable(sens_doc), indent=2, allow_nan=False) + "\n")
        rep.files.append(sens_path)
    rep.wall_time = time.perf_counter() - start

    from .report import render_report

    report_path = out / "REPORT.md"
    report_path.write_text(render_report({
        "scenario": scenario.name,
        "description": scenario.description,
        "command": cfg.command,
        "version": str(getattr(_core, "__version__", "unknown")),
        "t0": scenario.t0,
        "t_final": scenario.t_final,
        "dt": scenario.dt,
        "closest": [{"distance": d, "time": tc, "safe_radius": s}
                    for (d, tc), s in zip(closest, scenario.safe_radii())],
        "obstacles": [{"position": [float(v) for v in np.asarray(o.position).reshape(2)],
                       "velocity": [float(v) for v in np.asarray(o.velocity).reshape(2)],
                       "radius": float(o.radius), "margin": float(o.margin)}
                      for o in scenario.obstacles],
        "base_preset": base_preset,
        "robust_preset": robust_preset,
        "presets": presets,
        "time_models": time_models,
        "runs": rep.runs,
        "objectives": {f"{r['preset']}-{r['method']}-{r['time_model']}": objectives(r)
                       for r in rep.runs},
        "paper_finding": findings,
        "paper_dt_scan": rep.paper_dt_scan,
        "robust_facts": facts,
        "changes": param_changes(base_params, robust_params) if robust_params is not None
        else [],
        "sensitivity": rep.sensitivity,
        "ablations": rep.ablations,
        "continuous": {"method": CONTINUOUS_METHOD, "rtol": CONTINUOUS_RTOL,
                       "atol": CONTINUOUS_ATOL, "sample_dt": CONTINUOUS_SAMPLE_DT},
        "limits": {"startup": STARTUP_S, "u": U_LIMIT, "w": W_LIMIT,
                   "recovery_e1": recovery_threshold(scenario)},
        "files": sorted(p.name for p in rep.files) + ["REPORT.md"],
        "wall_time": rep.wall_time,
    }))
    rep.files.append(report_path)
    return rep


def _jsonable(value: Any) -> Any:
    """Replace non-finite floats by None (recursively) so that json.dumps(allow_nan=False) works."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return json_float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
