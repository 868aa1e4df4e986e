"""Command-line interface: ``safetrack simulate`` runs a scenario and writes figures and metrics.

Exit codes: 0 when the command did what it was asked (``simulate``: the run completed), 1 when
the run failed (``simulate``: the controller stopped early; the reason is the last line), 2 for
bad arguments, paths or parameters (one line ``error: <message>``, never a traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..campaign import cli as campaign_cli
from ..jsonio import params_to_json
from ..metrics import json_float, run_metrics
from ..metrics import write_timeseries_csv as write_csv_rows
from ..scenarios import (
    DEFAULT_PRESET,
    METHOD_NAMES,
    Scenario,
    closest_approaches,
    get_scenario,
    list_scenarios,
    load_scenario,
    scenario_path,
)
from . import lab
from .errors import run_command

#: A control period above this gets a warning: the guarantees assume a fast sampled loop.
DT_WARN = 0.05


def prepare_out_dir(out: Path) -> Path:
    """Create ``out`` (and parents); a one-line ``ValueError`` when it is a file or unwritable."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {out}: cannot create the directory ({exc.strerror})") from None
    return out


def _version() -> str:
    v = getattr(_core, "__version__", None)
    if v is None:
        try:
            from importlib.metadata import version

            v = version("safetrack")
        except Exception:  # noqa: BLE001 - metadata absent in a source tree
            v = "unknown"
    return str(v)


def _positive_float(name: str) -> Any:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: not a number: {text!r}") from None
        if not (math.isfinite(value) and value > 0.0):
            raise argparse.ArgumentTypeError(f"{name} = {text} is out of range; allowed: (0, inf)")
        return value

    return parse


def _positive_int(name: str) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: not an integer: {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} = {text} is out of range; allowed: [1, inf)")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="safetrack",
        description="Safety-critical performance-guaranteed trajectory tracking (simulation).",
    )
    parser.add_argument("--version", action="version", version=f"safetrack {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    sim = sub.add_parser("simulate", help="run a scenario and write figures, metrics and CSV; "
                         "exits 1 when the run stops early")
    sim.add_argument("scenario_file", nargs="?", default=None, metavar="FILE",
                     help="scenario TOML file (instead of --scenario)")
    sim.add_argument("--scenario", default=None, metavar="NAME|FILE",
                     help=f"shipped scenario ({', '.join(list_scenarios())}) or TOML file "
                          "(default: paper)")
    sim.add_argument("--preset", default=None,
                     help=f"controller preset of the scenario (default: {DEFAULT_PRESET} when "
                          "the file defines it, else paper, its [controller])")
    sim.add_argument("--method", default=None, choices=METHOD_NAMES,
                     help="controller variant (default: the preset's own; proposed for paper "
                          "and robust)")
    sim.add_argument("--out", type=Path, default=None,
                     help="output directory (default: out/simulate/<scenario>-<preset>)")
    sim.add_argument("--dt", type=_positive_float("--dt"), default=None,
                     help="control period [s] (default: the scenario's, 1e-3 for paper)")
    sim.add_argument("--t-final", dest="t_final", type=_positive_float("--t-final"),
                     default=None, help="end time [s] (default: the scenario's, 300 for paper)")
    sim.add_argument("--csv-every", dest="csv_every", type=_positive_int("--csv-every"),
                     default=100, help="write every N-th step to the CSV (default: 100)")
    sim.add_argument("--no-plots", dest="plots", action="store_false",
                     help="skip the PNG figures")

    rep = sub.add_parser(
        "reproduce",
        help="run the paper's comparison (3 methods x presets x time models) and write "
             "figures, metrics.json, CSVs, sensitivity.json and REPORT.md",
    )
    rep.add_argument("--scenario", default="paper", metavar="NAME|FILE",
                     help="scenario name or TOML file (default: paper)")
    rep.add_argument("--out", type=Path, default=None,
                     help="output directory (default: out/<scenario>)")
    rep.add_argument("--dt", type=_positive_float("--dt"), default=None,
                     help="ZOH control period [s] (default: the scenario's, 1e-3 for paper)")
    rep.add_argument("--time-model", dest="time_model", default="both",
                     choices=("zoh", "continuous", "both"),
                     help="zoh (sampled controller), continuous (stiff ODE solver) or both "
                          "(default: both)")
    rep.add_argument("--preset", default="all", metavar="paper|robust|all",
                     help="controller preset of the scenario, or all (default: all)")
    rep.add_argument("--sensitivity", action=argparse.BooleanOptionalAction, default=None,
                     help="run the sensitivity table and ablations of the robust preset "
                          "(default: when the robust preset is run)")
    rep.add_argument("--t-final", dest="t_final", type=_positive_float("--t-final"),
                     default=None, help="end time [s] (default: the scenario's, 300 for paper)")
    rep.add_argument("--no-plots", dest="plots", action="store_false",
                     help="skip the PNG figures")
    rep.add_argument("--no-progress", dest="progress", action="store_false",
                     help="no progress bar on stderr")
    path = sub.add_parser("scenario-path",
                          help="print the path of a shipped scenario file (to copy and edit)")
    path.add_argument("name", metavar="NAME", help=f"one of: {', '.join(list_scenarios())}")
    lab.register(sub)  # arena, hil, plot-log (LCM)
    campaign_cli.register(sub)  # campaign
    return parser


# ------------------------------------------------------------------------------- CSV ---


def write_timeseries_csv(result: Any, path: Path, every: int) -> int:
    """Every ``every``-th recorded row (and the last one) as CSV; returns the row count."""
    n = len(result.t)
    rows = np.arange(0, n, every)
    if n and rows[-1] != n - 1:
        rows = np.append(rows, n - 1)
    return write_csv_rows(result, path, rows)


# --------------------------------------------------------------------------------- output ---


def _fmt(v: float | None, spec: str = ".3f", unit: str = "") -> str:
    return "n/a" if v is None else f"{v:{spec}}{unit}"


def print_summary(metrics: dict[str, Any], scenario: Scenario, wall: float) -> None:
    print(f"method          : {scenario.params.method.name}")
    if metrics["completed"]:
        print(f"outcome         : completed to t = {metrics['t_end']:.3f} s")
    else:
        f = metrics["failure"]
        print(f"outcome         : stopped at t = {_fmt(f['time'])} s ({f['kind']})")
    print(f"steps           : {metrics['steps']} (dt = {scenario.dt:g} s)")
    fa = metrics["first_filter_active_time"]
    print(f"CBF filter      : first active at {_fmt(fa, unit=' s')}, "
          f"{metrics['infeasible_steps']} infeasible steps")
    for k, (c, h) in enumerate(zip(metrics["min_clearance"], metrics["min_h"])):
        print(f"obstacle {k + 1}      : min clearance {_fmt(c, unit=' m')} "
              f"(d - R_o - rho_o), min h {_fmt(h, '.3f')}")
    print(f"worst margin    : e1 {_fmt(metrics['worst_margin_e1'], '.4f')}, "
          f"e2 {_fmt(metrics['worst_margin_e2'], '.4f')} (1 - |q|; <= 0 is a bound violation)")
    print(f"final errors    : e1 {_fmt(metrics['final_e1'], unit=' m')}, "
          f"e2 {_fmt(metrics['final_e2'], '.4f', ' rad')}")
    print(f"max |u|, |w|    : {_fmt(metrics['max_abs_u'])} m/s, {_fmt(metrics['max_abs_w'])} "
          f"rad/s (after 5 s: {_fmt(metrics['max_abs_u_after_5s'])}, "
          f"{_fmt(metrics['max_abs_w_after_5s'])})")
    print(f"min eta         : {_fmt(metrics['min_eta'], '.3g')}; non-finite: "
          f"{metrics['nonfinite']}")
    print(f"wall-clock      : {wall:.3f} s simulation")


def cmd_simulate(args: argparse.Namespace) -> int:
    if args.scenario_file is not None and args.scenario is not None:
        raise ValueError("give the scenario either as FILE or as --scenario, not both")
    name = args.scenario_file or args.scenario or "paper"
    if args.preset is None:
        args.preset = load_scenario(name).default_preset()
    scenario = get_scenario(name, args.method, args.preset)
    if args.dt is not None:
        scenario.dt = args.dt
    if args.t_final is not None:
        scenario.t_final = args.t_final
    if not scenario.t_final > scenario.t0:
        raise ValueError(f"t_final = {scenario.t_final:g} must be > t0 = {scenario.t0:g}")
    if scenario.dt > DT_WARN:
        print(f"warning: dt = {scenario.dt:g} s is a slow control loop (above {DT_WARN:g} s): "
              "the funnels and the CBF assume a fast sampled controller", file=sys.stderr)
    out: Path = (args.out if args.out is not None
                 else Path("out") / "simulate" / f"{scenario.name}-{args.preset}")
    prepare_out_dir(out)

    print(f"scenario {scenario.name!r}: {scenario.description}")
    print(f"closest approach of the reference to each obstacle centre over "
          f"[{scenario.t0:g}, {scenario.t_final:g}] s:")
    for k, ((d, t_at), safe) in enumerate(zip(closest_approaches(scenario),
                                              scenario.safe_radii())):
        print(f"  obstacle {k + 1}: {d:.3f} m at t = {t_at:.2f} s (safe radius {safe:g} m)")

    start = time.perf_counter()
    result = _core.simulate(
        scenario.params, scenario.reference, scenario.obstacles, scenario.initial_pose,
        t_final=scenario.t_final, dt=scenario.dt, t0=scenario.t0,
    )
    wall = time.perf_counter() - start
    metrics = run_metrics(result, scenario)
    print_summary(metrics, scenario, wall)

    written: list[Path] = []
    if args.plots:
        from ..plotting.simulation import plot_all  # matplotlib is imported only when plotting

        written += plot_all(result, scenario, out)
    run = {
        "method": scenario.params.method.name,
        "dt": json_float(scenario.dt),
        "t_final": json_float(scenario.t_final),
        "wall_clock_s": json_float(wall),
        "params": params_to_json(scenario.params),
        **metrics,
    }
    doc = {"scenario": scenario.name, "preset": args.preset, "runs": [run]}
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    csv_path = out / f"timeseries-{run['method']}.csv"
    write_timeseries_csv(result, csv_path, args.csv_every)
    written += [metrics_path, csv_path]
    print("wrote           : " + ", ".join(str(p) for p in written))
    if not metrics["completed"]:
        f = metrics["failure"]
        print(f"run failed: the controller stopped at t = {_fmt(f['time'])} s ({f['kind']})")
        return 1
    return 0


def cmd_scenario_path(args: argparse.Namespace) -> int:
    print(scenario_path(args.name))
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from ..paper.reproduce import ReproduceConfig, reproduce

    time_models = ("zoh", "continuous") if args.time_model == "both" else (args.time_model,)
    presets = None if args.preset == "all" else (args.preset,)
    command = "safetrack reproduce " + " ".join(
        a for a in (
            f"--scenario {args.scenario}",
            f"--out {args.out}" if args.out is not None else "",
            f"--dt {args.dt:g}" if args.dt is not None else "",
            f"--time-model {args.time_model}",
            f"--preset {args.preset}",
            {None: "", True: "--sensitivity", False: "--no-sensitivity"}[args.sensitivity],
            f"--t-final {args.t_final:g}" if args.t_final is not None else "",
        ) if a
    )
    cfg = ReproduceConfig(
        scenario=args.scenario, out=args.out, dt=args.dt, time_models=time_models,
        presets=presets, sensitivity=args.sensitivity, t_final=args.t_final, plots=args.plots,
        progress=args.progress, command=command,
    )
    if args.out is not None:
        prepare_out_dir(args.out)
    rep = reproduce(cfg)
    print(f"{'preset':<8} {'model':<11} {'method':<10} {'outcome':<44} {'min clearance [m]':<26}"
          " objectives")
    from ..paper.runs import objectives

    for r in rep.runs:
        if r["completed"]:
            oc = "completed"
        else:
            oc = f"stopped at {r['failure']['time']:.2f} s ({r['failure']['kind']})"
        model = "zoh" if r["time_model"] == "zoh" else "continuous"
        clear = " ".join(_fmt(c, "+.3f") for c in r["min_clearance"])
        obj = objectives(r)
        failed = [k for k, v in obj.items() if k != "all" and not v]
        print(f"{r['preset']:<8} {model:<11} {r['method']:<10} {oc:<44} {clear:<26} "
              f"{'all met' if not failed else 'fail: ' + ','.join(failed)}")
    if rep.sensitivity is not None:
        n_ok = sum(1 for row in rep.sensitivity if row["objectives"]["all"])
        print(f"sensitivity     : {n_ok}/{len(rep.sensitivity)} rows meet every objective")
    print(f"wall-clock      : {rep.wall_time:.1f} s")
    print(f"wrote           : {len(rep.files)} files into {rep.out} (REPORT.md, metrics.json, "
          "...)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safetrack`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as exc:  # argparse: --help/--version (0) or a usage error (2)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)
    commands = {"simulate": cmd_simulate, "reproduce": cmd_reproduce,
                "scenario-path": cmd_scenario_path, **lab.COMMANDS, **campaign_cli.COMMANDS}
    return run_command(commands[args.command], args)


if __name__ == "__main__":
    sys.exit(main())
