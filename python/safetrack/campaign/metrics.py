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
        "lag_unforced_per_obstacle": nan, "lag_nominal_per_obstacle": nan,
        "peak_e1": nan, "final_e1": nan,
    }


def _wheel_options(wheels: Any) -> dict[str, float]:
    """The wheel arguments of ``_core.run_metrics``: max |wheel speed| = (|u| + arm |w|) /
    radius for the unicycle command (u, w) (vy = 0), no saturation; none without wheels."""
    if wheels is None:
        return {}
    if isinstance(wheels, _core.MecanumWheels):
        arm = wheels.lx + wheels.ly
    else:
        arm = 0.5 * wheels.track_width
    return {"wheel_arm": float(arm), "wheel_radius": float(wheels.radius),
            "max_wheel_speed": float(wheels.max_wheel_speed)}


class _Events:
    """Failure events of one run: the first (earliest; ties in FAILURE_KINDS order) wins."""

    def __init__(self) -> None:
        self.items: list[tuple[float, int, str, str]] = []

    def at(self, kind: str, time: float, detail: str = "") -> None:
        if not math.isnan(time):
            self.items.append((time, FAILURE_KINDS.index(kind), kind, detail))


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


def _option_kwargs(u_max: float, w_max: float, length_scale: float,
                   wheels: Any) -> dict[str, float]:
    """The metrics kernel's options as keywords (of RunMetricsOptions and _core.run_metrics)."""
    return {"u_max": u_max, "w_max": w_max, "limit_rtol": LIMIT_RTOL, "transient": TRANSIENT,
            "lag_e1": LAG_E1 * length_scale, **_wheel_options(wheels)}


def metrics_options(*, u_max: float, w_max: float, length_scale: float = 1.0,
                    wheels: Any = None) -> _core.RunMetricsOptions:
    """The options of the one-pass metrics kernel for a run with these limits, length scale
    and wheels: what ``simulate(run_metrics=...)`` and :func:`run_metrics` reduce with."""
    return _core.RunMetricsOptions(**_option_kwargs(u_max, w_max, length_scale, wheels))


def run_metrics(result: Any, obstacles: Sequence[ObstacleSpec], *, u_max: float,
                w_max: float, length_scale: float = 1.0, wheels: Any = None,
                t_final: float | None = None) -> dict[str, Any]:
    """Every campaign metric of one simulated run (definitions in docs/campaigns.md).
    ``result`` is a SimulationResult recorded at every step, or one simulated with
    ``run_metrics=metrics_options(...)`` (the same limits, scale and wheels as given here),
    whose metrics were reduced during the run: then ``result.run_metrics`` is used as it is.
    Otherwise the time series are reduced in one pass by ``_core.run_metrics``
    (include/safetrack/run_metrics.hpp). This assembles the row and picks the first failure.
    ``t_final`` is accepted for symmetry with the run's options and not needed."""
    del t_final
    out = empty_metrics(len(obstacles))
    k = result.run_metrics
    if k is None:
        k = _core.run_metrics(result, [o.to_core() for o in obstacles],
                              **_option_kwargs(u_max, w_max, length_scale, wheels))
    ev = _Events()
    if obstacles:
        dmin = k["min_distance"]
        out["clearance"] = [d - o.safe_radius for d, o in zip(dmin, obstacles)]
        out["margin"] = [d - o.radius for d, o in zip(dmin, obstacles)]
        out["clearance_min"], out["margin_min"] = min(out["clearance"]), min(out["margin"])
        out["unsafe"] = bool(out["clearance_min"] < 0.0)
        out["collision"] = bool(out["margin_min"] < 0.0)
        for t in k["first_unsafe"]:
            ev.at("unsafe", t)
        for t in k["first_collision"]:
            ev.at("collision", t)
    for i in (1, 2):
        out[f"e{i}_margin_min"] = k[f"e{i}_margin"]
        out[f"e{i}_margin_measured_min"] = k[f"e{i}_margin_measured"]
    out["funnel_exit"] = not math.isnan(k["first_funnel_exit"])
    out["funnel_exit_measured"] = bool(k["funnel_exit_measured"])
    ev.at("funnel_exit", k["first_funnel_exit"])
    out["infeasible_steps"] = int(k["infeasible_steps"])
    out["filter_active_steps"] = int(k["filter_active_steps"])
    ev.at("infeasible", k["first_infeasible"])
    for key in ("u_abs_max", "w_abs_max", "wheel_speed_max", "mean_e1", "peak_e1", "final_e1"):
        out[key] = k[key]
    out["limits"] = not math.isnan(k["first_limits"])
    ev.at("limits", k["first_limits"])
    if not math.isnan(k["lag_time"]):
        out["lag_time"] = k["lag_time"]
        out["lag_per_obstacle"] = k["lag_time"] / max(len(obstacles), 1)
        out["lag_unforced_per_obstacle"] = k["lag_unforced_time"] / max(len(obstacles), 1)
        out["lag_nominal_per_obstacle"] = k["lag_nominal_time"] / max(len(obstacles), 1)
    _stop(result, ev, out)
    if ev.items:
        out["failure_time"], _, out["failure_kind"], out["failure_detail"] = min(ev.items)
    out["completed"] = bool(result.completed and out["infeasible_steps"] == 0)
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
