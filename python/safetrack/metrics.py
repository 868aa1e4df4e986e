"""Summary metrics of one simulation run, as a JSON-serialisable dict.

Every value is a Python ``bool``, ``int``, ``float``, ``str``, ``None``, list or dict; a NaN or
infinite float becomes ``None``. Metrics computed over recorded rows (margins, maxima, counts)
cover the rows that ``simulate`` recorded (every row with the default ``record_every=1``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import _core
from .scenarios import Scenario

#: Keys of the dict returned by :func:`run_metrics`.
METRIC_KEYS: tuple[str, ...] = (
    "completed",
    "failure",
    "first_filter_active_time",
    "min_h",
    "min_clearance",
    "worst_margin_e1",
    "worst_margin_e2",
    "max_abs_u",
    "max_abs_w",
    "max_abs_u_after_5s",
    "max_abs_w_after_5s",
    "final_e1",
    "final_e2",
    "infeasible_steps",
    "nonfinite",
    "min_eta",
    "steps",
    "t_end",
)


def json_float(value: Any) -> float | None:
    """``float(value)``, or None when it is NaN, infinite or None."""
    if value is None:
        return None
    f = float(value)
    return f if math.isfinite(f) else None


def _nanmin(a: np.ndarray) -> float | None:
    a = np.asarray(a, dtype=float)
    finite = a[np.isfinite(a)]
    return float(finite.min()) if finite.size else None


def _nanmax_abs(a: np.ndarray) -> float | None:
    a = np.abs(np.asarray(a, dtype=float))
    finite = a[np.isfinite(a)]
    return float(finite.max()) if finite.size else None


def band_margin(e: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """1 - |q| with q = (2 e - upper - lower) / (upper - lower), element-wise.

    ``(lower, upper) = (-ebar_l, ebar_r)`` is the flexible band: the margin is 1 at the band's
    centre, 0 on a bound and negative outside. A row with an empty band gives -inf (NaN stays
    NaN: such rows are the zero-command rows and are skipped by the metrics).
    """
    e = np.asarray(e, dtype=float)
    upper = np.asarray(upper, dtype=float)
    lower = np.asarray(lower, dtype=float)
    width = upper - lower
    with np.errstate(divide="ignore", invalid="ignore"):
        q = (2.0 * e - upper - lower) / width
    margin = 1.0 - np.abs(q)
    empty = np.isfinite(width) & (width <= 0.0) & np.isfinite(e)
    margin[empty] = -np.inf
    return margin


def _worst_margin(e: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> float | None:
    m = band_margin(e, upper, lower)
    m = m[~np.isnan(m)]
    if m.size == 0:
        return None
    worst = float(m.min())
    # -inf (empty band) is a real, reportable failure: keep it distinguishable from "no data".
    return worst if math.isfinite(worst) else None


def _per_obstacle(result: Any, name: str) -> np.ndarray:
    a = np.asarray(getattr(result, name), dtype=float)
    n_obs = int(result.n_obstacles)
    if a.ndim == 1:
        a = a.reshape(-1, max(n_obs, 1))[:, :n_obs]
    if a.shape[1] != n_obs:
        raise ValueError(
            f"result.{name} has shape {a.shape}; expected (rows, n_obstacles = {n_obs})"
        )
    return a


def _safe_radii_and_t0(
    result: Any, scenario: Scenario | None, safe_radii: Any, t0: float | None
) -> tuple[np.ndarray, float]:
    """R_o + rho_o per obstacle and t0, from the scenario, the arguments or the result."""
    n_obs = int(result.n_obstacles)
    if scenario is not None:
        if n_obs != len(scenario.obstacles):
            raise ValueError(
                f"result has {n_obs} obstacles but scenario {scenario.name!r} has "
                f"{len(scenario.obstacles)}"
            )
        safe_radii = scenario.safe_radii()
        t0 = scenario.t0
    elif safe_radii is None:
        carried = getattr(result, "obstacles", None)
        if carried is None and n_obs:
            raise ValueError("run_metrics needs scenario= or safe_radii= (R_o + rho_o of each "
                             "obstacle): this result does not carry its obstacles")
        safe_radii = [float(o.radius + o.margin) for o in (carried or [])]
    if len(safe_radii) != n_obs:
        raise ValueError(f"safe_radii has {len(safe_radii)} entries; expected {n_obs}")
    if t0 is None:
        t = np.asarray(result.t, dtype=float)
        t0 = float(t[0]) if t.size else 0.0
    return np.asarray(safe_radii, dtype=float), float(t0)


def run_metrics(
    result: Any,
    scenario: Scenario | None = None,
    *,
    safe_radii: Any = None,
    t0: float | None = None,
) -> dict[str, Any]:
    """Metrics of one ``SimulationResult`` of ``scenario`` (see :data:`METRIC_KEYS`).

    Without ``scenario``, the safe radii R_o + rho_o come from ``safe_radii`` or from the
    obstacles the result carries (``result.obstacles``), and t0 from ``t0`` or the first row.

    - ``failure``: None when completed, else ``{"time", "kind"}`` with the status bits of the
      stopping step as names (``status.to_string``).
    - ``min_h``, ``min_clearance``: per obstacle, clearance = distance - (R_o + rho_o) [m].
    - ``worst_margin_e1/e2``: min over the run of 1 - |q| (see :func:`band_margin`).
    - ``max_abs_*_after_5s``: over rows with t >= t0 + 5 s (the initial transient excluded).
    - ``infeasible_steps``: recorded rows whose status has ``filter_infeasible``.
    - ``nonfinite``: any NaN or inf in the recorded x, y, phi, u, w.
    """
    n_obs = int(result.n_obstacles)
    t = np.asarray(result.t, dtype=float)
    safe, t0 = _safe_radii_and_t0(result, scenario, safe_radii, t0)
    status = np.asarray(result.status, dtype=np.uint32)
    u = np.asarray(result.u, dtype=float)
    w = np.asarray(result.w, dtype=float)

    failure: dict[str, Any] | None = None
    if not bool(result.completed):
        failure = {
            "time": json_float(result.failure_time),
            "kind": _core.status.to_string(int(result.failure_status)),
        }

    active_rows = np.flatnonzero(status & np.uint32(_core.status.filter_active))
    first_active = json_float(t[active_rows[0]]) if active_rows.size else None

    h = _per_obstacle(result, "h")
    distance = _per_obstacle(result, "distance")
    clearance = distance - safe[None, :] if n_obs else distance
    min_h = [_nanmin(h[:, k]) for k in range(n_obs)]
    min_clearance = [_nanmin(clearance[:, k]) for k in range(n_obs)]

    late = t >= t0 + 5.0
    eta = np.concatenate(
        [np.asarray(getattr(result, n), dtype=float) for n in ("eta_1r", "eta_1l", "eta_2r",
                                                               "eta_2l")]
    )
    recorded = [np.asarray(getattr(result, n), dtype=float) for n in ("x", "y", "phi", "u", "w")]
    nonfinite = any(bool((~np.isfinite(a)).any()) for a in recorded)
    e1 = np.asarray(result.e1, dtype=float)
    e2 = np.asarray(result.e2, dtype=float)
    infeasible = int(np.count_nonzero(status & np.uint32(_core.status.filter_infeasible)))

    return {
        "completed": bool(result.completed),
        "failure": failure,
        "first_filter_active_time": first_active,
        "min_h": min_h,
        "min_clearance": min_clearance,
        "worst_margin_e1": _worst_margin(e1, result.e1_upper, result.e1_lower),
        "worst_margin_e2": _worst_margin(e2, result.e2_upper, result.e2_lower),
        "max_abs_u": _nanmax_abs(u),
        "max_abs_w": _nanmax_abs(w),
        "max_abs_u_after_5s": _nanmax_abs(u[late]),
        "max_abs_w_after_5s": _nanmax_abs(w[late]),
        "final_e1": json_float(e1[-1]) if e1.size else None,
        "final_e2": json_float(e2[-1]) if e2.size else None,
        "infeasible_steps": infeasible,
        "nonfinite": nonfinite,
        "min_eta": _nanmin(eta),
        "steps": int(result.steps),
        "t_end": json_float(t[-1]) if t.size else json_float(t0),
    }


# ------------------------------------------------------------------------------ CSV ---

#: Scalar columns of every time-series CSV, in order: the step record of the C++ simulator
#: (SimulationResult.schema(), the same names as the SimulationResult attributes) and status;
#: h_<k> and d_<k> (distance) per obstacle k = 1..n follow.
CSV_COLUMNS: tuple[str, ...] = tuple(
    c["name"] for c in _core.SimulationResult.schema() if not c["per_obstacle"]
)


def write_timeseries_csv(result: Any, path: Any, rows: np.ndarray) -> int:
    """The recorded ``rows`` of a SimulationResult (or ContinuousResult) as CSV (columns
    :data:`CSV_COLUMNS`, then h_<k>, d_<k>); returns the number of rows written."""
    rows = np.asarray(rows, dtype=int)
    n = len(result.t)
    n_obs = int(result.n_obstacles)
    cols = []
    for c in CSV_COLUMNS:
        a = getattr(result, c, None)
        cols.append(np.full(rows.size, np.nan) if a is None else np.asarray(a, dtype=float)[rows])
    h = np.asarray(result.h, dtype=float).reshape(n, n_obs)
    d = np.asarray(result.distance, dtype=float).reshape(n, n_obs)
    cols += [h[rows, k] for k in range(n_obs)] + [d[rows, k] for k in range(n_obs)]
    header = list(CSV_COLUMNS) + [f"h_{k + 1}" for k in range(n_obs)] + [
        f"d_{k + 1}" for k in range(n_obs)
    ]
    table = np.column_stack(cols) if cols else np.empty((0, 0))
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return int(rows.size)
