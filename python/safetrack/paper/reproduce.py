"""``safetrack reproduce``: the paper's section A comparison, run and measured.

For each preset of a scenario (``paper``: the paper's values; ``robust``: the shipped
configuration) and each time model (``zoh``: the controller sampled at dt and held, the plant
integrated by RK4; ``continuous``: the closed loop as an ODE solved by a stiff solver), the three
compared methods are run: ``proposed``, ``no_filter`` (``Method.no_filter``: w = w*) and
``inflexible`` (eta = 0). The results are written as ``metrics.json``, one CSV per run, the
paper's Figs. 1-5 per preset, ``sensitivity.json`` (one-at-a-time variations of the robust preset,
the ablations that revert each of its changes, and a dt scan of the paper preset) and
``REPORT.md``, whose every number comes from these runs.

This module is the orchestration; one run and its measurement are in :mod:`.runs`, the studies
around the comparison (sensitivity, ablations, dt scan, findings) in :mod:`.studies`, the text of
``REPORT.md`` in :mod:`.report`. Nothing here tunes a preset: the runs use the scenario's presets
as they are.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .. import _core
from ..jsonio import plain
from ..scenarios import Scenario, closest_approaches, load_scenario
from .progress import ProgressBar
from .runs import (
    CONTINUOUS_ATOL,
    CONTINUOUS_METHOD,
    CONTINUOUS_RTOL,
    CONTINUOUS_SAMPLE_DT,
    METHODS,
    STARTUP_S,
    TIME_MODELS,
    U_LIMIT,
    W_LIMIT,
    Run,
    execute,
    objectives,
    preset_params,
    recovery_threshold,
    write_csv,
)
from .studies import (
    PAPER_DT_SCAN,
    ablation_cases,
    paper_dt_scan,
    paper_finding,
    param_changes,
    robust_facts,
    run_ablations,
    run_sensitivity,
    sensitivity_cases,
)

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


@dataclass
class _Plan:
    """What one reproduction runs: the scenario with the options applied, and the selection."""

    scenario: Scenario
    out: Path
    presets: list[str]
    time_models: list[str]
    base_preset: str
    robust_preset: str | None
    sensitivity: bool
    closest: list[tuple[float, float]]
    base_params: Any
    robust_params: Any


def _plan(cfg: ReproduceConfig) -> _Plan:
    """Load the scenario, apply the options and check every name (ValueError)."""
    scenario = load_scenario(cfg.scenario)
    if cfg.dt is not None:
        scenario.dt = float(cfg.dt)
    if cfg.t_final is not None:
        scenario.t_final = float(cfg.t_final)
    if not scenario.t_final > scenario.t0:
        raise ValueError(f"t_final = {scenario.t_final:g} must be > t0 = {scenario.t0:g}")
    # The paper's comparison (three methods per preset) is of the presets of the paper's method;
    # a preset with its own method (the safe law) is not part of the reproduction.
    all_presets = [n for n in scenario.preset_names()
                   if scenario.presets[n].method == _core.Method.proposed]
    presets = list(all_presets if cfg.presets is None else cfg.presets)
    for name in presets:
        if name not in all_presets:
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
    base_params = preset_params(scenario, base_preset, "proposed")
    robust_params = (preset_params(scenario, robust_preset, "proposed")
                     if robust_preset is not None else None)
    return _Plan(scenario, out, presets, time_models, base_preset, robust_preset, bool(do_sens),
                 closest_approaches(scenario), base_params, robust_params)


def _print_closest(cfg: ReproduceConfig, plan: _Plan) -> None:
    scenario = plan.scenario
    _info(cfg, f"scenario {scenario.name!r}: {scenario.description}")
    _info(cfg, f"closest approach of the reference to each obstacle centre over "
               f"[{scenario.t0:g}, {scenario.t_final:g}] s:")
    for k, ((d, tc), safe) in enumerate(zip(plan.closest, scenario.safe_radii())):
        inside = "inside" if d < safe else "outside"
        _info(cfg, f"  obstacle {k + 1}: {d:.3f} m at t = {tc:.2f} s ({inside} the safe radius "
                   f"{safe:g} m)")


def _item_count(plan: _Plan) -> int:
    """Runs the progress bar counts: the comparison, sensitivity, ablations, the dt scan."""
    n_items = len(plan.presets) * len(plan.time_models) * len(METHODS)
    if plan.sensitivity and plan.robust_params is not None:
        n_items += len(sensitivity_cases(plan.scenario, plan.robust_params, plan.scenario.dt))
        n_items += len(ablation_cases(plan.base_params, plan.robust_params))
    if plan.base_preset in plan.presets and "zoh" in plan.time_models:
        n_items += len(PAPER_DT_SCAN)
    return n_items


def _run_group(cfg: ReproduceConfig, plan: _Plan, preset: str, tm: str, bar: ProgressBar,
               rep: Reproduction) -> dict[str, Run]:
    """The three methods of one preset and time model: run, write their CSVs and figures."""
    scenario, out = plan.scenario, plan.out
    group: dict[str, Run] = {}
    for method in METHODS:
        bar.start(f"{preset} / {method} / {tm}")
        run = execute(scenario, preset, method, tm, scenario.dt,
                      progress=bar.update, closest=plan.closest)
        bar.finish_item()
        group[method] = run
        rep.runs.append(run.to_json())
        csv = out / f"timeseries-{run.key}.csv"
        write_csv(run.result, csv)
        rep.files.append(csv)
    if cfg.plots:
        from ..plotting.simulation import plot_paper_figures

        suffix = f"-{preset}" if tm == "zoh" else f"-{preset}-continuous"
        dt_label = f"ZOH dt = {scenario.dt * 1e3:g} ms" if tm == "zoh" else "continuous"
        bar.label = f"figures {preset} / {tm}"
        bar.update(0.0)
        rep.files += plot_paper_figures(
            {m: r.result for m, r in group.items()}, scenario, out, suffix,
            title=f"({scenario.name}, preset {preset}, {dt_label})",
            dt=scenario.dt if tm == "zoh" else None,
        )
    return group


def _collect(plan: _Plan, preset: str, group: dict[str, Run], findings: dict[str, Any],
             facts: dict[str, Any]) -> None:
    """Add one group's paper finding (base preset) or robust facts (robust preset)."""
    if preset == plan.base_preset:
        findings.setdefault("runs", {})
        f = paper_finding([group["proposed"], group["inflexible"], group["no_filter"]],
                          plan.scenario)
        findings["runs"].update(f.pop("runs"))
        findings.update(f)
    if preset == plan.robust_preset:
        f = robust_facts(list(group.values()), plan.scenario, plan.base_params, plan.closest)
        runs_f = f.pop("runs", {})
        facts.setdefault("runs", {}).update(runs_f)
        facts.update(f)


def _write_json_files(plan: _Plan, rep: Reproduction) -> None:
    """metrics.json and, when anything was scanned, sensitivity.json."""
    scenario, out = plan.scenario, plan.out
    doc = {"scenario": scenario.name, "runs": rep.runs}
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    rep.files.insert(0, metrics_path)
    if rep.sensitivity is None and rep.paper_dt_scan is None:
        return
    sens_doc = {
        "scenario": scenario.name,
        "preset": plan.robust_preset if rep.sensitivity is not None else None,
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
    sens_path.write_text(json.dumps(plain(sens_doc), indent=2, allow_nan=False) + "\n")
    rep.files.append(sens_path)


def _report_context(cfg: ReproduceConfig, plan: _Plan, rep: Reproduction,
                    findings: dict[str, Any], facts: dict[str, Any]) -> dict[str, Any]:
    """The dict :func:`safetrack.paper.report.render_report` renders."""
    scenario = plan.scenario
    return {
        "scenario": scenario.name,
        "description": scenario.description,
        "command": cfg.command,
        "version": str(getattr(_core, "__version__", "unknown")),
        "t0": scenario.t0,
        "t_final": scenario.t_final,
        "dt": scenario.dt,
        "closest": [{"distance": d, "time": tc, "safe_radius": s}
                    for (d, tc), s in zip(plan.closest, scenario.safe_radii())],
        "obstacles": [{"position": [float(v) for v in np.asarray(o.position).reshape(2)],
                       "velocity": [float(v) for v in np.asarray(o.velocity).reshape(2)],
                       "radius": float(o.radius), "margin": float(o.margin)}
                      for o in scenario.obstacles],
        "base_preset": plan.base_preset,
        "robust_preset": plan.robust_preset,
        "presets": plan.presets,
        "time_models": plan.time_models,
        "runs": rep.runs,
        "objectives": {f"{r['preset']}-{r['method']}-{r['time_model']}": objectives(r)
                       for r in rep.runs},
        "paper_finding": findings,
        "paper_dt_scan": rep.paper_dt_scan,
        "robust_facts": facts,
        "changes": (param_changes(plan.base_params, plan.robust_params)
                    if plan.robust_params is not None else []),
        "sensitivity": rep.sensitivity,
        "ablations": rep.ablations,
        "continuous": {"method": CONTINUOUS_METHOD, "rtol": CONTINUOUS_RTOL,
                       "atol": CONTINUOUS_ATOL, "sample_dt": CONTINUOUS_SAMPLE_DT},
        "limits": {"startup": STARTUP_S, "u": U_LIMIT, "w": W_LIMIT,
                   "recovery_e1": recovery_threshold(scenario)},
        "files": sorted(p.name for p in rep.files) + ["REPORT.md"],
        "wall_time": rep.wall_time,
    }


def reproduce(cfg: ReproduceConfig) -> Reproduction:
    """Run every (preset, time model, method) and write the files into cfg.out."""
    start = time.perf_counter()
    plan = _plan(cfg)
    _print_closest(cfg, plan)
    bar = ProgressBar(_item_count(plan), enabled=cfg.progress)
    scenario = plan.scenario
    rep = Reproduction(out=plan.out, scenario=scenario)
    findings: dict[str, Any] = {}
    facts: dict[str, Any] = {}
    try:
        for preset in plan.presets:
            for tm in plan.time_models:
                group = _run_group(cfg, plan, preset, tm, bar, rep)
                _collect(plan, preset, group, findings, facts)
                del group
        if plan.base_preset in plan.presets and "zoh" in plan.time_models:
            rep.paper_dt_scan = paper_dt_scan(scenario, plan.base_preset, bar)
        if plan.sensitivity and plan.robust_preset is not None:
            rep.sensitivity = run_sensitivity(scenario, plan.robust_preset, scenario.dt, bar)
            rep.ablations = run_ablations(scenario, plan.base_preset, plan.robust_preset,
                                          scenario.dt, bar)
    finally:
        bar.close()
    _write_json_files(plan, rep)
    rep.wall_time = time.perf_counter() - start

    from .report import render_report

    report_path = plan.out / "REPORT.md"
    report_path.write_text(render_report(_report_context(cfg, plan, rep, findings, facts)))
    rep.files.append(report_path)
    return rep
