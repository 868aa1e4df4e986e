"""``safetrack campaign``: register(subparsers) adds the subcommand; :data:`COMMANDS` maps its
name to the function (returns the exit code: 0 done, 1 a rerun that differs from runs.parquet,
2 bad input with a one-line ``error:`` reason, 130 interrupted with the finished runs kept)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .runner import DEFAULT_PRESET, ENGINES


def register(sub: Any) -> None:
    p = sub.add_parser(
        "campaign",
        help="validate a preset on many random scenarios of some families (runs.parquet, "
             "summary.json, SUMMARY.md, figures)",
        description="Run FAMILY... (shipped names or TOML files; see docs/campaigns.md) for "
                    "one preset. Rerunning into the same --out resumes.")
    p.add_argument("families", nargs="*", metavar="FAMILY",
                   help="shipped family name or family TOML file")
    p.add_argument("--list", action="store_true", help="list the shipped families and exit")
    p.add_argument("--runs", type=int, default=20, help="runs per family (default: 20)")
    p.add_argument("--seed", type=int, default=1, help="campaign seed (default: 1)")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help=f"controller preset (default: {DEFAULT_PRESET})")
    p.add_argument("--out", type=Path, default=Path("out/campaign"),
                   help="output directory (default: out/campaign)")
    p.add_argument("--engine", default="local", choices=ENGINES,
                   help="local: a process pool (default); dask: dask.distributed")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler to join (default: start a LocalCluster)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: the CPU count)")
    p.add_argument("--sweep", default=None, metavar="KEY=V1,V2,...",
                   help="run the same layouts for each value of a preset parameter")
    p.add_argument("--rerun", default=None, metavar="RUN_ID",
                   help="rerun one run bit for bit (and compare it with runs.parquet)")
    p.add_argument("--no-figures", dest="figures", action="store_false",
                   help="skip the PNG figures")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress output on stderr")


def cmd_campaign(args: argparse.Namespace) -> int:
    import os

    from .campaign import CampaignConfig, parse_sweep, rerun, run_campaign
    from .families import list_families, load_families

    if args.list:
        for name in list_families():
            fams = load_families(name)
            print(f"{name:<12} {fams[0].description}"
                  + (f" (variants: {', '.join(f.variant or '' for f in fams)})"
                     if len(fams) > 1 else ""))
        return 0
    cfg = CampaignConfig(
        families=list(args.families), runs=args.runs, seed=args.seed, preset=args.preset,
        out=args.out, engine=args.engine, scheduler=args.scheduler,
        workers=args.workers if args.workers is not None else (os.cpu_count() or 1),
        sweep=parse_sweep(args.sweep) if args.sweep else None, progress=args.progress,
        figures=args.figures)
    if args.rerun:
        row, diffs, where = rerun(cfg, args.rerun)
        kind = row["failure_kind"] or "none"
        print(f"rerun {args.rerun}: completed={row['completed']}, first failure {kind}, "
              f"clearance {row['clearance_min']:.4f} m; wrote {where}")
        if diffs and diffs[0].startswith("<"):
            print(f"not compared: {diffs[0].strip('<>')}")
            return 0
        if diffs:
            print(f"DIFFERS from runs.parquet in: {', '.join(diffs)}")
            return 1
        print("identical to its row in runs.parquet (every parameter and metric)")
        return 0
    try:
        res = run_campaign(cfg)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are kept in {cfg.out / 'runs.parquet'}; "
              "rerun the same command to resume", file=sys.stderr)
        return 130
    print(f"campaign: {res.ran} runs done, {res.skipped} already in {res.out}, "
          f"{res.wall_time:.1f} s")
    for label, e in res.summary["families"].items():
        c = e["completed"]
        print(f"  {label:<28} n={e['n']:<5} completed {100 * c['rate']:5.1f} % "
              f"[{100 * c['lo']:.1f}-{100 * c['hi']:.1f}]  unsafe "
              f"{100 * e['unsafe']['rate']:.1f} %  collision {100 * e['collision']['rate']:.1f} %")
    print(f"wrote {', '.join(p.name for p in res.files)} into {res.out}")
    return 0


COMMANDS = {"campaign": cmd_campaign}
