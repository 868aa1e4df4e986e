"""The studies around the comparison: what changes between presets, the sensitivity of the
robust preset, the ablations that revert each of its changes, the paper preset's dt scan,
and the findings the report explains (:func:`paper_finding`, :func:`robust_facts`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import _core
from ..jsonio import params_to_json
from ..metrics import json_float
from ..scenarios import Scenario
from .progress import ProgressBar
from .runs import Run, execute, objectives, preset_params

#: The sensitivity study: time steps [s] and factors.
SENSITIVITY_DTS: tuple[float, ...] = (1e-3, 5e-3, 1e-2, 2e-2)
SENSITIVITY_FACTORS: tuple[float, ...] = (0.5, 2.0)
RADIUS_FACTORS: tuple[float, ...] = (0.8, 1.2)
#: dt scan of the paper preset (where the sampled controller breaks).
PAPER_DT_SCAN: tuple[float, ...] = (1e-4, 1e-3, 5e-3, 1e-2, 2e-2)

#: Names of the four tau_scale entries (enums.hpp's kBoundNames order).
TAU_SCALE_NAMES: tuple[str, ...] = ("1r", "1l", "2r", "2l")

_PERF_FIELDS: tuple[str, ...] = tuple(f["name"] for f in _core.PerformanceParams.fields())


# ---------------------------------------------------------------- parameter changes ---


def _params_leaves(params: Any) -> dict[str, Any]:
    """Flat {path: value} of a ControllerParams (perf_i.* and tau_scale[k] as leaves)."""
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


def _robust_run_facts(run: Run, alpha: float, min_safe: float) -> dict[str, Any]:
    """One run's measured numbers for the robust facts, with the CBF activation estimate."""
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
        est = a + math.sqrt(a * a + min_safe ** 2)
    return {
        "final_e1": m["final_e1"], "peak_e1": m["peak_e1"], "max_abs_e2": m["max_abs_e2"],
        "worst_margin_e2": m["worst_margin_e2"], "worst_margin_e1": m["worst_margin_e1"],
        "first_filter_active_distance": m["first_filter_active_distance"],
        "u_at_first_filter_active": u_act, "activation_estimate": est,
        "zeta1_pin_error": m["zeta1_pin_error"], "recovery_delay": m["recovery_delay"],
        "last_saturated_time": m["last_saturated_time"],
        "max_abs_u_after_5s": m["max_abs_u_after_5s"],
        "max_abs_w_after_5s": m["max_abs_w_after_5s"],
    }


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
        facts["runs"][f"{run.method}-{run.time_model}"] = _robust_run_facts(run, alpha, min(safe))
    return facts


