"""Per-run campaign metrics, recomputed from a run's time series (definitions: docs/campaigns.md).

Safety is judged on the TRUE pose (``x``, ``y`` of the record) against the obstacles' true
centres; funnels on the true errors (``e1``, ``e2``) and, separately, on the errors the
controller saw (``e1_measured``, ``e2_measured``), both against the controller's flexible
bounds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import _core
from .families import ObstacleSpec

#: Failure kinds, in the order they are reported.
FAILURE_KINDS: tuple[str, ...] = (
    "refused", "collision", "unsafe", "infeasible", "funnel_exit", "bound_violation",
    "e2_singular", "e1_floor", "zero_command", "limits",
)
#: Transient excluded from the tracking metrics [s].
TRANSIENT = 20.0
#: e1 above this [m] (paper scale) counts as lagging; scaled by the family's length scale.
LAG_E1 = 1.0
#: Tolerance of the command-limit check (relative).
LIMIT_RTOL = 1e-9

_STATUS = _core.status
_INFEASIBLE = int(_STATUS.filter_infeasible)
_ACTIVE = int(_STATUS.filter_active)


def _band_margin(e: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """1 - |q|, q = (2 e - (upper + lower)) / (upper - lower): 1 at the band's centre, 0 on a
    bound, < 0 outside."""
    width = upper - lower
    q = (2.0 * e - (upper + lower)) / np.where(width > 0, width, np.nan)
    return 1.0 - np.abs(q)


def _nanmin(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else math.nan


def refused_metrics(n_obstacles: int, reason: str) -> dict[str, Any]:
    """The metrics row of a run whose start reset refused."""
    out = empty_metrics(n_obstacles)
    out.update({"failure_kind": "refused", "failure_time": 0.0, "failure_detail": reason})
    return out


def empty_metrics(n_obstacles: int) -> dict[str, Any]:
    nan = math.nan
    return {
        "completed": False, "reached_end": False, "failure_kind": "", "failure_time": nan,
        "failure_detail": "", "stop_status": "",
        "unsafe": False, "collision": False, "funnel_exit": False,
        "funnel_exit_measured": False, "limits": False,
        "clearance_min": nan, "margin_min": nan,
        "clearance": [nan] * n_obstacles, "margin": [nan] * n_obstacles,
        "e1_margin_min": nan, "e2_margin_min": nan,
        "e1_margin_measured_min": nan, "e2_margin_measured_min": nan,
        "u_abs_max": nan, "w_abs_max": nan, "wheel_speed_max": nan,
        "infeasible_steps": 0, "filter_active_steps": 0, "steps": 0,
        "mean_e1": nan, "lag_time": nan, "lag_per_obstacle": nan,
        "peak_e1": nan, "final_e1": nan,
    }


def max_wheel_speed(wheels: Any, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """max_i |wheel speed i| [rad/s] of the unicycle command (u, w) (vy = 0), no saturation."""
    if isinstance(wheels, _core.MecanumWheels):
        arm = wheels.lx + wheels.ly
    else:
        arm = 0.5 * wheels.track_width
    return (np.abs(u) + arm * np.abs(w)) / wheels.radius


def run_metrics(result: Any, obstacles: Sequence[ObstacleSpec], *, t_final: float,
                u_max: float, w_max: float, length_scale: float = 1.0,
                wheels: Any = None) -> dict[str, Any]:
    """Every campaign metric of one simulated run (``result`` a SimulationResult recorded at
    every step)."""
    n_obs = len(obstacles)
    out = empty_metrics(n_obs)
    t = np.asarray(result.t)
    x, y = np.asarray(result.x), np.asarray(result.y)
    status = np.asarray(result.status).astype(np.int64)
    u, w = np.asarray(result.u), np.asarray(result.w)
    events: list[tuple[float, int, str, str]] = []  # (time, order, kind, detail)

    def event(kind: str, mask: np.ndarray, detail: str = "") -> None:
        idx = np.flatnonzero(mask)
        if idx.size:
            events.append((float(t[idx[0]]), FAILURE_KINDS.index(kind), kind, detail))

    # safety on the true pose
    clear_all = np.full(t.size, np.inf)
    margin_all = np.full(t.size, np.inf)
    clearance, margin = [], []
    for k, o in enumerate(obstacles):
        cx = o.position[0] + o.velocity[0] * t
        cy = o.position[1] + o.velocity[1] * t
        d = np.hypot(x - cx, y - cy)
        c, m = d - o.safe_radius, d - o.radius
        clearance.append(float(c.min()) if c.size else math.nan)
        margin.append(float(m.min()) if m.size else math.nan)
        clear_all = np.minimum(clear_all, c)
        margin_all = np.minimum(margin_all, m)
        del k
    if n_obs:
        out["clearance"], out["margin"] = clearance, margin
        out["clearance_min"], out["margin_min"] = min(clearance), min(margin)
        out["unsafe"] = bool(out["clearance_min"] < 0.0)
        out["collision"] = bool(out["margin_min"] < 0.0)
        event("collision", margin_all < 0.0)
        event("unsafe", clear_all < 0.0)

    # funnels: true and measured errors against the flexible bounds
    lo1, up1 = np.asarray(result.e1_lower), np.asarray(result.e1_upper)
    lo2, up2 = np.asarray(result.e2_lower), np.asarray(result.e2_upper)
    m1 = _band_margin(np.asarray(result.e1), lo1, up1)
    m2 = _band_margin(np.asarray(result.e2), lo2, up2)
    m1m = _band_margin(np.asarray(result.e1_measured), lo1, up1)
    m2m = _band_margin(np.asarray(result.e2_measured), lo2, up2)
    # zero-command rows carry no bounds (NaN): skipped
    out["e1_margin_min"], out["e2_margin_min"] = _nanmin(m1), _nanmin(m2)
    out["e1_margin_measured_min"], out["e2_margin_measured_min"] = _nanmin(m1m), _nanmin(m2m)
    exit_true = (m1 <= 0.0) | (m2 <= 0.0)
    exit_meas = (m1m <= 0.0) | (m2m <= 0.0)
    out["funnel_exit"] = bool(exit_true.any())
    out["funnel_exit_measured"] = bool(exit_meas.any())
    event("funnel_exit", exit_true)

    # filter
    infeasible = (status & _INFEASIBLE) != 0
    out["infeasible_steps"] = int(infeasible.sum())
    out["filter_active_steps"] = int(((status & _ACTIVE) != 0).sum())
    event("infeasible", infeasible)

    # command limits (and the wheels' limit when the scale has wheels)
    out["u_abs_max"] = float(np.abs(u).max()) if u.size else math.nan
    out["w_abs_max"] = float(np.abs(w).max()) if w.size else math.nan
    over = (np.abs(u) > u_max * (1 + LIMIT_RTOL)) | (np.abs(w) > w_max * (1 + LIMIT_RTOL))
    over |= ~np.isfinite(u) | ~np.isfinite(w)
    if wheels is not None and u.size:
        wmax = max_wheel_speed(wheels, u, w)
        out["wheel_speed_max"] = float(wmax.max())
        over |= wmax > float(wheels.max_wheel_speed) * (1 + LIMIT_RTOL)
    out["limits"] = bool(over.any())
    event("limits", over)

    # controller stop
    out["steps"] = int(result.steps)
    out["reached_end"] = bool(result.completed)
    if not result.completed:
        fs = int(result.failure_status)
        out["stop_status"] = _core.status.to_string(fs)
        kind = "zero_command"
        for name in ("bound_violation", "e2_singular", "e1_floor"):
            if fs & int(getattr(_STATUS, name)):
                kind = name
                break
        events.append((float(result.failure_time), FAILURE_KINDS.index(kind), kind,
                       out["stop_status"]))

    if events:
        events.sort()
        out["failure_time"], _, out["failure_kind"], out["failure_detail"] = events[0]
    out["completed"] = bool(result.completed and not infeasible.any())

    # tracking (true e1), after the transient
    e1 = np.asarray(result.e1)
    after = t >= TRANSIENT
    lag_e1 = LAG_E1 * length_scale
    if after.any():
        ea = e1[after]
        out["mean_e1"] = float(np.mean(np.abs(ea)))
        out["peak_e1"] = float(np.max(ea))
        dt = float(t[1] - t[0]) if t.size > 1 else 0.0
        lag = (ea > lag_e1) & ((status[after] & _ACTIVE) == 0)
        out["lag_time"] = float(lag.sum() * dt)
        out["lag_per_obstacle"] = out["lag_time"] / max(n_obs, 1)
    out["final_e1"] = float(e1[-1]) if e1.size else math.nan
    del t_final
    return out


def wilson(k: int, n: int, z: float = 1.959963984540054) -> dict[str, float]:
    """Rate k / n with its Wilson score interval (95 % for the default z)."""
    if n <= 0:
        return {"rate": math.nan, "lo": math.nan, "hi": math.nan}
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return {"rate": p, "lo": max(0.0, centre - half), "hi": min(1.0, centre + half)}
