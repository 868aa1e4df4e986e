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
_INFEASIBLE = np.uint32(int(_STATUS.filter_infeasible))
_ACTIVE = np.uint32(int(_STATUS.filter_active))


def _abs_q(e: np.ndarray, centre2: np.ndarray, inv_width: np.ndarray) -> np.ndarray:
    """|q|, q = (2 e - (upper + lower)) / (upper - lower): 0 at the band's centre, 1 on a bound,
    > 1 outside (NaN where the row has no bounds). The funnel margin is 1 - |q|."""
    q = 2.0 * e
    q -= centre2
    q *= inv_width
    return np.abs(q, out=q)


def _margin(absq: np.ndarray) -> float:
    m = float(np.fmax.reduce(absq)) if absq.size else math.nan  # NaN rows ignored
    return 1.0 - m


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


class _Events:
    """Failure events of one run: the first (earliest; ties in FAILURE_KINDS order) wins."""

    def __init__(self, t: np.ndarray) -> None:
        self.t = t
        self.items: list[tuple[float, int, str, str]] = []

    def at(self, kind: str, time: float, detail: str = "") -> None:
        self.items.append((time, FAILURE_KINDS.index(kind), kind, detail))

    def first_of(self, kind: str, mask: np.ndarray, detail: str = "") -> None:
        idx = np.flatnonzero(mask)
        if idx.size:
            self.at(kind, float(self.t[idx[0]]), detail)


def _min_distance(result: Any, o: ObstacleSpec, k: int, dist: np.ndarray | None,
                  ev: _Events) -> float:
    """min over the run of the true distance to obstacle k's centre; records the first
    unsafe / collision steps. Without a sensor the recorded distance column is the distance
    from the true pose (NaN on zero-command rows, recomputed there); with one it is the
    controller's, so it is recomputed from x, y."""
    t, x, y = ev.t, np.asarray(result.x), np.asarray(result.y)
    if dist is not None:
        d = dist[:, k]
        bad = np.flatnonzero(np.isnan(d))
        if bad.size:
            d = d.copy()
            d[bad] = np.hypot(x[bad] - (o.position[0] + o.velocity[0] * t[bad]),
                              y[bad] - (o.position[1] + o.velocity[1] * t[bad]))
        dmin = float(d.min()) if d.size else math.nan
        if dmin < o.safe_radius:
            ev.first_of("unsafe", d < o.safe_radius)
        if dmin < o.radius:
            ev.first_of("collision", d < o.radius)
        return dmin
    if o.velocity == (0.0, 0.0):
        dx, dy = x - o.position[0], y - o.position[1]
    else:
        dx = x - (o.position[0] + o.velocity[0] * t)
        dy = y - (o.position[1] + o.velocity[1] * t)
    d2 = dx * dx
    d2 += dy * dy
    dmin = math.sqrt(float(d2.min())) if d2.size else math.nan
    if dmin < o.safe_radius:
        ev.first_of("unsafe", d2 < o.safe_radius ** 2)
    if dmin < o.radius:
        ev.first_of("collision", d2 < o.radius ** 2)
    return dmin


def _safety(result: Any, obstacles: Sequence[ObstacleSpec], sensed: bool, ev: _Events,
            out: dict[str, Any]) -> None:
    if not obstacles:
        return
    dist = None if sensed else np.asarray(result.distance)
    dmin = [_min_distance(result, o, k, dist, ev) for k, o in enumerate(obstacles)]
    out["clearance"] = [d - o.safe_radius for d, o in zip(dmin, obstacles)]
    out["margin"] = [d - o.radius for d, o in zip(dmin, obstacles)]
    out["clearance_min"], out["margin_min"] = min(out["clearance"]), min(out["margin"])
    out["unsafe"] = bool(out["clearance_min"] < 0.0)
    out["collision"] = bool(out["margin_min"] < 0.0)


def _funnels(result: Any, sensed: bool, ev: _Events, out: dict[str, Any]) -> None:
    """True and measured errors against the flexible bounds."""
    exit_true = exit_meas = None
    for i, (lo, up) in enumerate(((result.e1_lower, result.e1_upper),
                                  (result.e2_lower, result.e2_upper))):
        lo, up = np.asarray(lo), np.asarray(up)
        centre2 = up + lo
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_width = 1.0 / (up - lo)
        q_true = _abs_q(np.asarray(result.e1 if i == 0 else result.e2), centre2, inv_width)
        out[f"e{i + 1}_margin_min"] = _margin(q_true)
        exit_true = q_true >= 1.0 if exit_true is None else exit_true | (q_true >= 1.0)
        if sensed:
            e_meas = np.asarray(result.e1_measured if i == 0 else result.e2_measured)
            q_meas = _abs_q(e_meas, centre2, inv_width)
            out[f"e{i + 1}_margin_measured_min"] = _margin(q_meas)
            exit_meas = q_meas >= 1.0 if exit_meas is None else exit_meas | (q_meas >= 1.0)
        else:
            out[f"e{i + 1}_margin_measured_min"] = out[f"e{i + 1}_margin_min"]
    assert exit_true is not None
    out["funnel_exit"] = bool(exit_true.any())
    out["funnel_exit_measured"] = (
        bool(exit_meas.any()) if exit_meas is not None else out["funnel_exit"])
    if out["funnel_exit"]:
        ev.first_of("funnel_exit", exit_true)


def _commands(result: Any, u_max: float, w_max: float, wheels: Any, ev: _Events,
              out: dict[str, Any]) -> None:
    """Command limits (and the wheels' limit when the scale has wheels)."""
    u, w = np.asarray(result.u), np.asarray(result.w)
    if not u.size:
        return
    out["u_abs_max"] = float(np.abs(u).max())
    out["w_abs_max"] = float(np.abs(w).max())
    over = (np.abs(u) > u_max * (1 + LIMIT_RTOL)) | (np.abs(w) > w_max * (1 + LIMIT_RTOL))
    over |= ~np.isfinite(u) | ~np.isfinite(w)
    if wheels is not None:
        wmax = max_wheel_speed(wheels, u, w)
        out["wheel_speed_max"] = float(wmax.max())
        over |= wmax > float(wheels.max_wheel_speed) * (1 + LIMIT_RTOL)
    out["limits"] = bool(over.any())
    ev.first_of("limits", over)


def _stop(result: Any, ev: _Events, out: dict[str, Any]) -> None:
    """The controller's stop (a stop_on status), if any."""
    out["steps"] = int(result.steps)
    out["reached_end"] = bool(result.completed)
    if result.completed:
        return
    fs = int(result.failure_status)
    out["stop_status"] = _core.status.to_string(fs)
    kind = "zero_command"
    for name in ("bound_violation", "e2_singular", "e1_floor"):
        if fs & int(getattr(_STATUS, name)):
            kind = name
            break
    ev.at(kind, float(result.failure_time), out["stop_status"])


def _tracking(result: Any, status: np.ndarray, n_obs: int, lag_e1: float,
              out: dict[str, Any]) -> None:
    """Tracking of the true e1 after the transient."""
    t, e1 = np.asarray(result.t), np.asarray(result.e1)
    after = t >= TRANSIENT
    if after.any():
        ea = e1[after]
        out["mean_e1"] = float(np.mean(np.abs(ea)))
        out["peak_e1"] = float(np.max(ea))
        dt = float(t[1] - t[0]) if t.size > 1 else 0.0
        lag = (ea > lag_e1) & ((status[after] & _ACTIVE) == 0)
        out["lag_time"] = float(lag.sum() * dt)
        out["lag_per_obstacle"] = out["lag_time"] / max(n_obs, 1)
    out["final_e1"] = float(e1[-1]) if e1.size else math.nan


def run_metrics(result: Any, obstacles: Sequence[ObstacleSpec], *, u_max: float,
                w_max: float, length_scale: float = 1.0, wheels: Any = None,
                t_final: float | None = None) -> dict[str, Any]:
    """Every campaign metric of one simulated run (``result`` a SimulationResult recorded at
    every step; definitions in docs/campaigns.md). ``t_final`` is accepted for symmetry with
    the run's options and not needed."""
    del t_final
    out = empty_metrics(len(obstacles))
    ev = _Events(np.asarray(result.t))
    status = np.asarray(result.status)
    sensed = not (np.array_equal(result.x, result.x_measured)
                  and np.array_equal(result.phi, result.phi_measured)
                  and np.array_equal(result.y, result.y_measured))
    _safety(result, obstacles, sensed, ev, out)
    _funnels(result, sensed, ev, out)
    infeasible = (status & _INFEASIBLE) != 0
    out["infeasible_steps"] = int(infeasible.sum())
    out["filter_active_steps"] = int(((status & _ACTIVE) != 0).sum())
    ev.first_of("infeasible", infeasible)
    _commands(result, u_max, w_max, wheels, ev, out)
    _stop(result, ev, out)
    if ev.items:
        out["failure_time"], _, out["failure_kind"], out["failure_detail"] = min(ev.items)
    out["completed"] = bool(result.completed and not infeasible.any())
    _tracking(result, status, len(obstacles), LAG_E1 * length_scale, out)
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
