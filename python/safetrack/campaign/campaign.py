"""A campaign: many runs of some families for one preset, their outputs, resuming, reruns.

:func:`run_campaign` writes into ``out``:

- ``runs.parquet``: one row per run (id, family, seed, every sampled parameter, every metric),
  sorted by preset and id; rows of other presets already in the file are kept;
- ``summary.json``: ``{"preset": P, "families": {LABEL: {"n", "completed", "unsafe",
  "collision", "funnel_exit", "limits" (each {"rate", "lo", "hi"}, Wilson 95 %),
  "clearance_median", "clearance_worst", "mean_e1_median", "lag_per_obstacle_median",
  "lag_over_target", "lag_nominal_over_target" (runs whose lag, or nominal-command lag, per
  obstacle exceeds LAG_TARGET = 3 s; Wilson 95 %)}}}``;
- ``SUMMARY.md``: the same tables, failure kinds, the worst runs and the command rerunning each;
- ``REPORT.md``: every preset in runs.parquet side by side on the same layouts;
- ``clearance.png``, ``failures.png``, ``tracking.png``, ``worst_runs.png``.

Rerunning into the same directory skips the runs already there (same id and preset), so an
interrupted campaign resumes; Ctrl-C saves the finished runs first.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shlex
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .families import Family, load_families
from .metrics import FAILURE_KINDS, wilson
from .runner import (
    DEFAULT_PRESET,
    CampaignError,
    Progress,
    RunTask,
    consume,
    execute,
    format_value,
    parse_run_id,
    preset_params,
    require_dask,
    run_tasks,
    simulate_task,
)

RATE_KEYS: tuple[str, ...] = ("completed", "unsafe", "collision", "funnel_exit", "limits")
N_WORST = 6
#: The safe-law issue's lag target: e1 > 1 m (0.1 m) with the filter inactive at most this long
#: per obstacle [s]; summary.json gives the share of runs above it.
LAG_TARGET = 3.0
_SAVE_EVERY_S = 15.0


@dataclass
class CampaignConfig:
    families: Sequence[str]
    runs: int = 20
    seed: int = 1
    preset: str = DEFAULT_PRESET
    out: Path = Path("out/campaign")
    engine: str = "local"
    scheduler: str | None = None
    workers: int = 1
    sweep: tuple[str, list[float]] | None = None
    progress: bool = True
    figures: bool = True


@dataclass
class CampaignResult:
    out: Path
    summary: dict[str, Any]
    rows: Any  # pandas DataFrame of this campaign's runs
    ran: int = 0
    skipped: int = 0
    wall_time: float = 0.0
    files: list[Path] = field(default_factory=list)


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``KEY=V1,V2,...`` -> (key, values)."""
    key, sep, vals = text.partition("=")
    key = key.strip()
    if not sep or not key or not vals.strip():
        raise CampaignError(f"--sweep {text!r}: expected KEY=V1,V2,... (e.g. iota=6,10,14)")
    values: list[float] = []
    for v in vals.split(","):
        v = v.strip()
        try:
            values.append(math.inf if v.lower() in ("inf", "+inf") else float(v))
        except ValueError:
            raise CampaignError(f"--sweep {text!r}: {v!r} is not a number") from None
        if math.isnan(values[-1]):
            raise CampaignError(f"--sweep {text!r}: nan is not allowed")
    return key, values


def resolve_families(names: Sequence[str]) -> list[tuple[str, Family]]:
    """(argument, Family) for every family (and variant) named; FamilyError for bad ones."""
    if not names:
        raise CampaignError("no FAMILY given; shipped: see `safetrack campaign --list`")
    out: list[tuple[str, Family]] = []
    labels: set[str] = set()
    for name in names:
        for fam in load_families(name):
            if fam.label in labels:
                raise CampaignError(f"family {fam.label!r} is given twice")
            labels.add(fam.label)
            out.append((name, fam))
    return out


def build_tasks(cfg: CampaignConfig,
                families: Sequence[tuple[str, Family]]) -> list[RunTask]:
    sweeps: list[tuple[str, float] | None] = [None]
    if cfg.sweep is not None:
        sweeps = [(cfg.sweep[0], v) for v in cfg.sweep[1]]
    tasks = []
    for _arg, fam in families:
        for sw in sweeps:
            for i in range(cfg.runs):
                tasks.append(RunTask(fam, cfg.seed, i, cfg.preset, sw))
    return tasks


def _check(cfg: CampaignConfig, families: Sequence[tuple[str, Family]]) -> None:
    if cfg.runs < 1:
        raise CampaignError(f"--runs = {cfg.runs} is out of range; allowed: [1, inf)")
    if cfg.workers < 1:
        raise CampaignError(f"--workers = {cfg.workers} is out of range; allowed: [1, inf)")
    if not (0 <= cfg.seed < 2**63):
        raise CampaignError(f"--seed = {cfg.seed} is out of range; allowed: [0, 2^63)")
    if cfg.engine not in ("local", "dask"):
        raise CampaignError(f"--engine {cfg.engine!r} is unknown; allowed: local, dask")
    if cfg.engine == "dask":
        require_dask()
    elif cfg.scheduler:
        raise CampaignError("--scheduler needs --engine dask")
    scales = {fam.scale for _a, fam in families}
    sweeps = [None] if cfg.sweep is None else [(cfg.sweep[0], v) for v in cfg.sweep[1]]
    for scale in sorted(scales):
        for sw in sweeps:
            preset_params(scale, cfg.preset, sw)  # CampaignError naming what is wrong


# ------------------------------------------------------------------------- storage ------


def _pd() -> Any:
    import pandas as pd

    return pd


def read_runs(path: Path) -> Any:
    """The DataFrame of a runs.parquet, or None when there is none (pandas is then not
    imported: a new campaign imports it while its first runs are under way)."""
    if not path.exists():
        return None
    pd = _pd()
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - any reader error is a bad file
        raise CampaignError(f"{path}: cannot read runs.parquet ({exc}); move it away") from None


def write_runs(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Sorted by (preset, id), written atomically."""
    pd = _pd()
    df = pd.DataFrame(list(rows))
    if len(df):
        df = df.sort_values(["preset", "id"], kind="stable").reset_index(drop=True)
    tmp = path.with_suffix(".parquet.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


def _records(df: Any) -> list[dict[str, Any]]:
    out = []
    for rec in df.to_dict("records"):
        out.append({k: (list(v) if isinstance(v, np.ndarray) else v) for k, v in rec.items()})
    return out


# ---------------------------------------------------------------------------- run -------


def task_fingerprint(task: RunTask) -> str:
    """What a finished run depends on besides its seed: the family's tables, the preset's
    parameters (with the sweep value) and the package version (sha256, 16 hex digits)."""
    from .. import __version__
    from ..jsonio import params_to_json

    params = preset_params(task.family.scale, task.preset, task.sweep)
    doc = {"tables": task.family.tables, "params": params_to_json(params),
           "sweep": list(task.sweep) if task.sweep else None, "version": __version__}
    text = json.dumps(doc, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def run_campaign(cfg: CampaignConfig) -> CampaignResult:
    """Run (or resume) a campaign; KeyboardInterrupt after saving the finished runs."""
    t_start = time.monotonic()
    families = resolve_families(cfg.families)
    _check(cfg, families)
    out = Path(cfg.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CampaignError(f"--out {out}: cannot create the directory: {exc.strerror}") from None
    path = out / "runs.parquet"
    existing = read_runs(path)
    rows: dict[tuple[str, str], dict[str, Any]] = {
        (r["preset"], r["id"]): r for r in _records(existing)} if existing is not None else {}
    tasks = build_tasks(cfg, families)
    # one fingerprint per family, preset and sweep value (a run's index is not part of it)
    by_kind: dict[tuple[int, str, Any], str] = {}
    prints = {}
    for t in tasks:
        kind = (id(t.family), t.preset, t.sweep)
        if kind not in by_kind:
            by_kind[kind] = task_fingerprint(t)
        prints[(t.preset, t.run_id)] = by_kind[kind]
    stale = [k for k, fp in prints.items() if k in rows and rows[k].get("fingerprint") != fp]
    if stale:
        raise CampaignError(
            f"--out {out}: {len(stale)} finished run(s) there, e.g. {stale[0][1]!r}, were made "
            "with another family definition, preset, sweep or safetrack version; resuming "
            "would mix them in: give a new --out (or delete runs.parquet)")
    todo = [t for t in tasks if (t.preset, t.run_id) not in rows]
    skipped = len(tasks) - len(todo)

    progress = Progress(len(todo), enabled=cfg.progress)
    last_save = [time.monotonic()]

    def sink(row: dict[str, Any]) -> None:
        row["fingerprint"] = prints[(row["preset"], row["id"])]
        rows[(row["preset"], row["id"])] = row
        if time.monotonic() - last_save[0] > _SAVE_EVERY_S:
            write_runs(path, list(rows.values()))
            last_save[0] = time.monotonic()

    # pandas (0.3-0.5 s to import) is needed for the outputs only: imported on a thread while
    # the workers start and run, not before them (imports are thread-safe; the pool's
    # processes come from a forkserver, never from a fork of this one).
    threading.Thread(target=_pd, name="safetrack-import-pandas", daemon=True).start()
    try:
        if todo:
            consume(run_tasks(todo, engine=cfg.engine, workers=cfg.workers,
                              scheduler=cfg.scheduler), sink, progress)
    finally:
        progress.close()
        write_runs(path, list(rows.values()))

    pd = _pd()
    wanted = {(t.preset, t.run_id) for t in tasks}
    df = pd.DataFrame([rows[k] for k in sorted(wanted)])
    df = df.sort_values("id", kind="stable").reset_index(drop=True)
    order = list(dict.fromkeys(t.label for t in tasks))
    summary = summarize(df, cfg.preset, order)
    res = CampaignResult(out, summary, df, ran=len(todo), skipped=skipped)
    files = [path]
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    files.append(out / "summary.json")
    arg_of = {fam.label: arg for arg, fam in families}
    worst = worst_runs(df)
    commands = {rid: rerun_command(cfg, arg_of, rid) for rid in worst}
    if cfg.figures:
        files += write_figures(df, order, worst, families, cfg, out)
    md = summary_markdown(df, summary, order, cfg, worst, commands)
    (out / "SUMMARY.md").write_text(md, encoding="utf-8")
    files.append(out / "SUMMARY.md")
    ids = {t.run_id for t in tasks}
    everyone = pd.DataFrame([r for (_p, rid), r in rows.items() if rid in ids])
    (out / "REPORT.md").write_text(report_markdown(everyone, order, cfg), encoding="utf-8")
    files.append(out / "REPORT.md")
    res.files = files
    res.wall_time = time.monotonic() - t_start
    return res


# ------------------------------------------------------------------------- summary ------


def _median(values: Any) -> float | None:
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else None


def _min(values: Any) -> float | None:
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else None


def summarize(df: Any, preset: str, order: Sequence[str]) -> dict[str, Any]:
    """summary.json's content (Wilson 95 % intervals for every rate)."""
    fams: dict[str, Any] = {}
    for label in order:
        g = df[df["family"] == label]
        n = int(len(g))
        entry: dict[str, Any] = {"n": n}
        for key in RATE_KEYS:
            entry[key] = wilson(int(g[key].astype(bool).sum()), n)
        entry["clearance_median"] = _median(g["clearance_min"])
        entry["clearance_worst"] = _min(g["clearance_min"])
        entry["mean_e1_median"] = _median(g["mean_e1"])
        entry["lag_per_obstacle_median"] = _median(g["lag_per_obstacle"])
        for key, col in (("lag_over_target", "lag_per_obstacle"),
                         ("lag_nominal_over_target", "lag_nominal_per_obstacle")):
            entry[key] = wilson(int((g[col].fillna(0.0) > LAG_TARGET).sum()), n)
        fams[label] = entry
    return {"preset": preset, "families": fams}


def worst_runs(df: Any, n: int = N_WORST) -> list[str]:
    """Ids of the n worst simulated runs: not completed first, then by clearance, peak e1."""
    sim = df[df["failure_kind"] != "refused"]
    if not len(sim):
        return []
    key = sim.assign(
        _c=sim["completed"].astype(int),
        _cl=sim["clearance_min"].fillna(np.inf),
        _pk=-sim["peak_e1"].fillna(0.0),
    ).sort_values(["_c", "_cl", "_pk", "id"], kind="stable")
    return list(key["id"].head(n))


def rerun_command(cfg: CampaignConfig, arg_of: dict[str, str], run_id: str) -> str:
    label, seed, _index = parse_run_id(run_id)
    base = label.split("[", 1)[0]
    parts = ["safetrack", "campaign", arg_of.get(base, base.split("/", 1)[0]),
             "--seed", str(seed), "--preset", cfg.preset]
    if "[" in label and cfg.sweep is not None:
        value = label.split("=", 1)[1].rstrip("]")
        parts += ["--sweep", f"{cfg.sweep[0]}={value}"]
    parts += ["--out", str(cfg.out), "--rerun", run_id]
    return " ".join(shlex.quote(p) for p in parts)


def _pct(r: dict[str, float]) -> str:
    if r["rate"] is None or not math.isfinite(r["rate"]):
        return "-"
    return f"{100 * r['rate']:.1f} % [{100 * r['lo']:.1f}-{100 * r['hi']:.1f}]"


def _num(v: float | None, spec: str = ".3f") -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def summary_markdown(df: Any, summary: dict[str, Any], order: Sequence[str],
                     cfg: CampaignConfig, worst: Sequence[str],
                     commands: dict[str, str]) -> str:
    lines = [
        f"# Campaign summary: preset `{summary['preset']}`",
        "",
        f"Families: {', '.join(order)}; {cfg.runs} runs each, seed {cfg.seed}. Rates with "
        "Wilson 95 % intervals; definitions in docs/campaigns.md. Clearance = distance to the "
        "obstacle centre - (R_o + rho_o) on the true pose [m]; mean e1 after 20 s [m]; lag = "
        "time with e1 > 1 m (0.1 m at lab scale) while the filter is inactive, per obstacle [s]; "
        f"lag > {LAG_TARGET:g} s: runs above it, and (nominal) counting only steps whose command "
        "neither the filter nor a deadlock escape changed.",
        "",
        "| family | n | completed | unsafe | collision | funnel exit | limits | "
        "clearance median / worst | mean e1 median | lag per obstacle median | "
        f"lag > {LAG_TARGET:g} s | lag > {LAG_TARGET:g} s (nominal) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label in order:
        e = summary["families"][label]
        lines.append(
            f"| {label} | {e['n']} | " + " | ".join(_pct(e[k]) for k in RATE_KEYS)
            + f" | {_num(e['clearance_median'])} / {_num(e['clearance_worst'])} | "
            f"{_num(e['mean_e1_median'])} | {_num(e['lag_per_obstacle_median'], '.1f')} | "
            f"{_pct(e['lag_over_target'])} | {_pct(e['lag_nominal_over_target'])} |")
    lines += ["", "## First failure kinds (runs)", "",
              "| family | " + " | ".join(FAILURE_KINDS) + " | infeasible steps (runs) |",
              "|---|" + "---|" * (len(FAILURE_KINDS) + 1)]
    for label in order:
        g = df[df["family"] == label]
        counts = g["failure_kind"].value_counts()
        cells = [str(int(counts.get(k, 0))) for k in FAILURE_KINDS]
        lines.append(f"| {label} | " + " | ".join(cells)
                     + f" | {int((g['infeasible_steps'] > 0).sum())} |")
    if cfg.sweep is not None:
        key = cfg.sweep[0]
        lines += ["", f"## Sweep of `{key}`", "",
                  f"| family | {key} | n | completed | unsafe | collision | funnel exit |",
                  "|---|---|---|---|---|---|---|"]
        for label in order:
            e = summary["families"][label]
            base, _, val = label.partition("[")
            lines.append(f"| {base} | {val.split('=', 1)[-1].rstrip(']')} | {e['n']} | "
                         + " | ".join(_pct(e[k]) for k in RATE_KEYS[:4]) + " |")
    if worst:
        lines += ["", "## Worst runs", "",
                  "Each command reruns its run bit for bit (and compares it with runs.parquet).",
                  "", "| run | first failure | clearance [m] | peak e1 [m] | command |",
                  "|---|---|---|---|---|"]
        by_id = df.set_index("id")
        for rid in worst:
            r = by_id.loc[rid]
            fail = (f"{r['failure_kind']} at {r['failure_time']:.2f} s"
                    if r["failure_kind"] else "none")
            lines.append(f"| {rid} | {fail} | {_num(r['clearance_min'])} | "
                         f"{_num(r['peak_e1'], '.2f')} | `{commands[rid]}` |")
    return "\n".join(lines) + "\n"


#: Presets first in this order in REPORT.md (others follow alphabetically).
_PRESET_ORDER = ("paper", "robust", "safe")
#: A run "parks" (report column): it reaches the end with its final e1 above this many length
#: scales (2 m at the paper's scale, 0.2 m at the lab's), the robot left behind on a safe circle.
PARKED_E1 = 2.0


def _preset_key(p: str) -> tuple[int, str]:
    return (_PRESET_ORDER.index(p) if p in _PRESET_ORDER else len(_PRESET_ORDER), p)


def report_markdown(all_rows: Any, order: Sequence[str], cfg: CampaignConfig) -> str:
    """REPORT.md: every preset whose runs of these families are in runs.parquet, side by side
    (the same layouts: a run id names one layout whatever the preset). Rates in % with Wilson
    95 % intervals."""
    from .runner import LENGTH_SCALE

    presets = sorted({str(p) for p in all_rows["preset"]}, key=_preset_key)
    lines = [
        "# Campaign report: presets side by side",
        "",
        f"Families: {', '.join(order)}; seed {cfg.seed}; the presets whose runs of these layouts "
        f"are in runs.parquet ({', '.join(presets)}; a campaign into the same --out with another "
        "--preset adds its rows). Rates in % with Wilson 95 % intervals; definitions in "
        "docs/campaigns.md. unsafe > 1 mm: the true pose more than 1 mm inside a safe disc at "
        "some step; funnel exit: a true error outside its flexible band; infeasible: runs with a "
        "`filter_infeasible` step (never counted as completed); mean e1: the run's mean |e1| "
        f"after 20 s, median over the runs [m]; parked: reached the end with the final e1 above "
        f"{PARKED_E1:g} m x the family's length scale (paper 1, lab 0.1).",
        "",
        "| family | preset | n | completed | unsafe > 1 mm | collision | funnel exit | refused | "
        "infeasible | parked | mean e1 median |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label in order:
        fam = all_rows[all_rows["family"] == label]
        for preset in presets:
            g = fam[fam["preset"] == preset]
            n = int(len(g))
            if n == 0:
                continue
            scale = LENGTH_SCALE.get(str(g["scale"].iloc[0]), 1.0) if "scale" in g else 1.0
            counts = [
                g["completed"].astype(bool).sum(),
                (g["clearance_min"].fillna(np.inf) < -0.001).sum(),
                g["collision"].astype(bool).sum(),
                g["funnel_exit"].astype(bool).sum(),
                (g["failure_kind"] == "refused").sum(),
                (g["infeasible_steps"] > 0).sum(),
                (g["reached_end"].astype(bool)
                 & (g["final_e1"].fillna(-np.inf) > PARKED_E1 * scale)).sum(),
            ]
            lines.append(f"| {label} | {preset} | {n} | "
                         + " | ".join(_pct(wilson(int(k), n)) for k in counts)
                         + f" | {_num(_median(g['mean_e1']))} |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------- figures ------


def write_figures(df: Any, order: Sequence[str], worst: Sequence[str],
                  families: Sequence[tuple[str, Family]], cfg: CampaignConfig,
                  out: Path) -> list[Path]:
    from ..plotting._figure import new_figure

    files: list[Path] = []
    labels = list(order)
    h = max(3.0, 0.45 * len(labels) + 1.5)

    def data(col: str) -> list[np.ndarray]:
        out_ = []
        for label in labels:
            a = df.loc[df["family"] == label, col].to_numpy(dtype=float)
            a = a[np.isfinite(a)]
            out_.append(a if a.size else np.array([np.nan]))
        return out_

    fig, ax = new_figure(figsize=(8, h))
    _hbox(ax, data("clearance_min"), labels)
    ax.axvline(0.0, color="r", lw=1)
    ax.set_xlabel("min clearance to the safe radius over the run [m] (true pose)")
    ax.set_title(f"Clearance per family ({cfg.preset})")
    fig.tight_layout()
    files.append(out / "clearance.png")
    fig.savefig(files[-1], dpi=110)

    fig, ax = new_figure(figsize=(8, h))
    left = np.zeros(len(labels))
    kinds = [k for k in FAILURE_KINDS if (df["failure_kind"] == k).any()]
    for kind in kinds:
        cnt = np.array([float(((df["family"] == lb) & (df["failure_kind"] == kind)).sum())
                        for lb in labels])
        n = np.array([max(1.0, float((df["family"] == lb).sum())) for lb in labels])
        ax.barh(labels, 100 * cnt / n, left=left, label=kind)
        left += 100 * cnt / n
    ax.set_xlabel("runs [%] by first failure kind")
    ax.set_xlim(0, 100)
    if kinds:
        ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"Failures ({cfg.preset})")
    fig.tight_layout()
    files.append(out / "failures.png")
    fig.savefig(files[-1], dpi=110)

    fig, axs = new_figure(1, 2, figsize=(11, h), sharey=True)
    _hbox(axs[0], data("mean_e1"), labels)
    axs[0].set_xlabel("mean |e1| after 20 s [m]")
    _hbox(axs[1], data("lag_per_obstacle"), labels)
    axs[1].set_xlabel("time with e1 > 1 m, filter inactive, per obstacle [s]")
    fig.suptitle(f"Tracking lag ({cfg.preset})")
    fig.tight_layout()
    files.append(out / "tracking.png")
    fig.savefig(files[-1], dpi=110)

    if worst:
        fam_of = {fam.label: fam for _a, fam in families}
        fig, axs = new_figure(2, 3, figsize=(14, 8.5))
        for ax, rid in zip(axs.flat, worst):
            task = task_for(rid, fam_of, cfg)
            plot_run(ax, task)
        for ax in list(axs.flat)[len(worst):]:
            ax.axis("off")
        fig.suptitle(f"The {len(worst)} worst runs ({cfg.preset})")
        fig.tight_layout()
        files.append(out / "worst_runs.png")
        fig.savefig(files[-1], dpi=100)
    return files


def _hbox(ax: Any, data: Sequence[np.ndarray], labels: Sequence[str]) -> None:
    """Horizontal box plot, one box per label (matplotlib 3.6 to 3.11+ spellings)."""
    import inspect

    kw: dict[str, Any] = (
        {"orientation": "horizontal"}
        if "orientation" in inspect.signature(ax.boxplot).parameters else {"vert": False})
    pos = np.arange(1, len(labels) + 1)
    ax.boxplot(list(data), positions=pos, manage_ticks=False, **kw)
    ax.set_yticks(pos)
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_ylim(0.5, len(labels) + 0.5)
    ax.invert_yaxis()


def task_for(run_id: str, fam_of: dict[str, Family], cfg: CampaignConfig) -> RunTask:
    """The task of a run id among the given families (CampaignError when not found)."""
    label, seed, index = parse_run_id(run_id)
    base, _, rest = label.partition("[")
    sweep = None
    if rest:
        key, _, value = rest.rstrip("]").partition("=")
        sweep = (key, math.inf if value == "inf" else float(value))
    if base not in fam_of:
        raise CampaignError(
            f"--rerun {run_id!r}: family {base!r} is not among the families given "
            f"({', '.join(fam_of)})")
    return RunTask(fam_of[base], seed, index, cfg.preset, sweep)


def plot_run(ax: Any, task: RunTask) -> None:
    spec, result, refusal = simulate_task(task)
    ax.set_title(task.run_id, fontsize=8)
    ax.set_aspect("equal")
    if result is None:
        ax.text(0.5, 0.5, f"refused:\n{refusal}", ha="center", va="center", fontsize=7,
                transform=ax.transAxes, wrap=True)
        return
    t = np.asarray(result.t)
    ref = spec.reference()
    pd_ = np.array([ref.sample(float(s))[0] for s in t[:: max(1, t.size // 2000)]])
    ax.plot(pd_[:, 0], pd_[:, 1], "k--", lw=0.8, label="reference")
    ax.plot(result.x, result.y, "b", lw=1.0, label="robot")
    for o in spec.obstacles:
        cx = o.position[0] + o.velocity[0] * t
        cy = o.position[1] + o.velocity[1] * t
        d = np.hypot(np.asarray(result.x) - cx, np.asarray(result.y) - cy)
        k = int(np.argmin(d))
        for r, style in ((o.radius, "r-"), (o.safe_radius, "r:")):
            a = np.linspace(0, 2 * np.pi, 80)
            ax.plot(cx[k] + r * np.cos(a), cy[k] + r * np.sin(a), style, lw=0.8)
        if o.velocity != (0.0, 0.0):
            ax.plot(cx[[0, -1]], cy[[0, -1]], "r-", lw=0.4, alpha=0.5)
    ax.plot(*spec.initial_pose[:2], "bo", ms=3)
    if not result.completed:
        ax.plot(result.x[-1], result.y[-1], "rx", ms=6)
    ax.tick_params(labelsize=7)


# --------------------------------------------------------------------------- rerun -------


def rerun(cfg: CampaignConfig, run_id: str) -> tuple[dict[str, Any], list[str], Path]:
    """Rerun one run: (its row, the fields that differ from runs.parquet, the directory with its
    time series, metrics and figure). An empty difference list means identical bit for bit."""
    families = resolve_families(cfg.families)
    _check(cfg, families)
    fam_of = {fam.label: fam for _a, fam in families}
    task = task_for(run_id, fam_of, cfg)
    row = execute(task)
    out = Path(cfg.out) / "rerun" / run_id.replace("/", "_").replace("[", "_").replace("]", "")
    out.mkdir(parents=True, exist_ok=True)
    (out / "row.json").write_text(json.dumps(_jsonable(row), indent=2) + "\n", encoding="utf-8")
    spec, result, _refusal = simulate_task(task)
    if result is not None:
        import csv

        cols = ["t", "x", "y", "phi", "e1", "e2", "e1_measured", "e2_measured", "e1_lower",
                "e1_upper", "e2_lower", "e2_upper", "u", "w"]
        arrays = [np.asarray(getattr(result, c)) for c in cols]
        step = max(1, int(round(0.01 / spec.dt)))
        with open(out / "timeseries.csv", "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(cols + ["status"])
            st = np.asarray(result.status)
            for k in range(0, len(arrays[0]), step):
                wr.writerow([repr(float(a[k])) for a in arrays] + [int(st[k])])
    if cfg.figures:
        from ..plotting._figure import new_figure

        fig, ax = new_figure(figsize=(7, 6))
        plot_run(ax, task)
        fig.tight_layout()
        fig.savefig(out / "trajectory.png", dpi=110)
    diffs: list[str] = []
    stored = read_runs(Path(cfg.out) / "runs.parquet")
    if stored is not None and len(stored):
        sel = stored[(stored["id"] == run_id) & (stored["preset"] == cfg.preset)]
        if len(sel):
            old = _records(sel)[0]
            for k, v in row.items():
                if not _same(old.get(k), v):
                    diffs.append(k)
        else:
            diffs = ["<not in runs.parquet>"]
    else:
        diffs = ["<no runs.parquet>"]
    return row, diffs, out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple, np.ndarray)) or isinstance(b, (list, tuple, np.ndarray)):
        a, b = list(a if a is not None else []), list(b if b is not None else [])
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


__all__ = [
    "CampaignConfig", "CampaignResult", "parse_sweep", "run_campaign", "rerun", "summarize",
    "format_value",
]
