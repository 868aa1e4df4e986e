"""Campaign benchmarks (issue 8 targets); prints the figures.

    .venv/bin/python benchmarks/bench_campaign.py [--runs 1000] [--overhead-runs 200] [--rounds 3]
        [--dask-tasks 400] [--skip-1000]

1. sensed vs clean simulate(): the paper scenario (robust preset, 300 s at 1 ms) with noise
   2 mm / 0.2 deg and a 3-step delay against the clean run, fastest of 9 interleaved (target:
   within 10 %), both recorded at every step (simulate()'s default) and as a campaign runs
   them (no record, the metrics reduced during the run);
2. engine overhead: N runs of `static` (default 200) timed as bare simulate() calls (the
   simulation alone: no record, no metrics) in one process and on two plain processes (the
   runs split into two halves of equal time), the campaign's rows of the same runs
   (execute(): sampling, simulation, metrics) on the same two plain processes, and the
   campaign itself (engine, pool, progress, parquet, summaries) with 1 and 2 local workers,
   fastest of R interleaved rounds: engine overhead = wall(2 workers) / wall(rows, 2 plain
   processes) - 1 (target <= 5 %), also against bare simulate(); speed-up wall(1) / wall(2)
   (target >= 1.8); the fixed cost of a campaign; the CPU time of the 1-worker campaign
   against the bare runs, and the share of the per-run metrics;
3. dask: per-task overhead of a LocalCluster (2 workers) on empty tasks, and the same N runs
   through --engine dask; what that overhead means for 100 workers;
4. 1000 runs of `static` with 2 local workers (target <= 180 s).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import safetrack as st
from safetrack import _core
from safetrack.campaign import CampaignConfig, load_families, run_campaign, sample_run
from safetrack.campaign.runner import RunTask, execute, preset_params, run_metrics_options

#: record_every of the bare runs: row 0 only (the simulation without its time series, as a
#: campaign runs it)
NO_RECORD = 2**62

#: Every figure runs this preset, bare and through the campaign alike (the campaign's default
#: is safe; the engine's cost does not depend on the law, and the earlier figures were robust's).
PRESET = "robust"


def _median_time(fn: Callable[[], object], n: int = 5) -> float:
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def bench_sensing() -> None:
    sc = st.scenarios.get_scenario("paper", preset=PRESET)
    args = (sc.params, sc.reference, sc.obstacles, sc.initial_pose)
    sp = _core.SensorParams(position_std=0.002, heading_std=0.0035, delay_steps=3, seed=1)
    mo = _core.RunMetricsOptions(u_max=3.0, w_max=2.0)
    forms: dict[str, dict[str, Any]] = {"recorded at every step": {},
             "as a campaign runs it (no record, metrics during the run)":
                 {"record_every": NO_RECORD, "run_metrics": mo}}
    for name, kw in forms.items():
        def clean(kw: dict[str, Any] = kw) -> None:
            _core.simulate(*args, t_final=300.0, dt=1e-3, stop_on=0, **kw)

        def sensed(kw: dict[str, Any] = kw) -> None:
            _core.simulate(*args, t_final=300.0, dt=1e-3, stop_on=0, sensing=sp, **kw)

        # interleaved, to share the machine's load between the two; the fastest of 9 each (the
        # least disturbed run: a single run's time on this VM varies by +-10 %)
        tc, ts = [], []
        for _ in range(9):
            tc.append(_median_time(clean, 1))
            ts.append(_median_time(sensed, 1))
        c, s = min(tc), min(ts)
        print(f"[sensing] simulate() paper/robust 300 s at 1 ms (300,000 steps, stop_on=0), "
              f"{name}: clean {c:.3f} s, sensed (2 mm / 0.2 deg, delay 3 steps) {s:.3f} s: "
              f"{100 * (s / c - 1):+.1f} % (target <= +10 %)")


def bare_times(indices: Sequence[int]) -> list[float]:
    """simulate() alone (no sampling, record, metrics or engine) of these runs of static."""
    fam = load_families("static")[0]
    times = []
    for i in indices:
        spec = sample_run(fam, 1, i)
        params = preset_params(spec.scale, PRESET)
        obs = [o.to_core() for o in spec.obstacles]
        t = time.perf_counter()
        try:
            _core.simulate(params, spec.reference(), obs, list(spec.initial_pose),
                           t_final=spec.duration, dt=spec.dt, sensing=spec.sensor(),
                           record_every=NO_RECORD)
        except ValueError:
            pass
        times.append(time.perf_counter() - t)
    return times


def execute_times(indices: Sequence[int]) -> float:
    """The campaign's rows of these runs (sampling, simulation, metrics: execute()) computed in
    a plain loop, with no engine."""
    fam = load_families("static")[0]
    t = time.perf_counter()
    for i in indices:
        execute(RunTask(fam, 1, i, PRESET))
    return time.perf_counter() - t


def campaign_wall(n: int, workers: int, engine: str = "local") -> float:
    with tempfile.TemporaryDirectory() as d:
        cfg = CampaignConfig(families=["static"], runs=n, seed=1, out=Path(d), engine=engine,
                             preset=PRESET,
                             workers=workers, progress=False, figures=False)
        t = time.perf_counter()
        run_campaign(cfg)
        return time.perf_counter() - t


def balanced_halves(times: Sequence[float]) -> tuple[list[int], list[int]]:
    """Two index lists of near-equal total time (longest first onto the lighter side): the
    best static split of the runs over two processes."""
    halves: tuple[list[int], list[int]] = ([], [])
    load = [0.0, 0.0]
    for i in sorted(range(len(times)), key=lambda k: -times[k]):
        side = 0 if load[0] <= load[1] else 1
        halves[side].append(i)
        load[side] += times[i]
    return halves


def _bare_sum(indices: list[int]) -> float:
    return sum(bare_times(indices))


def two_processes(fn: Callable[[list[int]], float], halves: tuple[list[int], list[int]]) -> float:
    """Wall time of fn over the two halves in two plain processes (started before the clock)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("forkserver")) as ex:
        list(ex.map(abs, range(2)))
        list(ex.map(execute_times, [[0], [1]]))  # imports and the runner warm in both
        t = time.perf_counter()
        list(ex.map(fn, list(halves)))
        return time.perf_counter() - t


def bench_engines(n: int, rounds: int) -> float:
    """Wall times, interleaved over `rounds` rounds and the fastest of each kept (this VM's
    speed drifts by +-20 % over minutes, so that back-to-back single timings mislead)."""
    first = bare_times(range(n))
    halves = balanced_halves(first)
    total = sum(first)
    bare2 = rows2 = w1 = w2 = fixed = math.inf
    for _ in range(rounds):
        total = min(total, sum(bare_times(range(n))))
        bare2 = min(bare2, two_processes(_bare_sum, halves))
        rows2 = min(rows2, two_processes(execute_times, halves))
        w1 = min(w1, campaign_wall(n, 1))
        w2 = min(w2, campaign_wall(n, 2))
        fixed = min(fixed, campaign_wall(2, 2) - max(first[0], first[1]))
    print(f"[engine] {n} runs of static, fastest of {rounds} interleaved rounds: bare simulate() "
          f"(no record) {total:.2f} s in one process ({1000 * total / n:.0f} ms per run), "
          f"{bare2:.2f} s on two plain processes ({total / bare2:.2f}x: what 2 cores give); the "
          f"campaign's rows (sampling + simulation + metrics, execute()) on two plain processes "
          f"{rows2:.2f} s ({100 * (rows2 / bare2 - 1):+.1f} %: the work besides the simulation)")
    print(f"[engine] local, 1 worker: {w1:.2f} s: {100 * (w1 / total - 1):+.1f} % over bare "
          "simulate() (sampling, metrics, parquet; in process)")
    print(f"[engine] local, 2 workers: {w2:.2f} s: engine overhead {100 * (w2 / rows2 - 1):+.1f} %"
          f" over the same rows on two plain processes (target <= 5 %); "
          f"{100 * (w2 / bare2 - 1):+.1f} % over bare simulate() on two processes; speed-up "
          f"1 -> 2 workers {w1 / w2:.2f}x (target >= 1.8x; bare: {total / bare2:.2f}x); the fixed "
          f"cost of a campaign (pool, imports, outputs; a 2-run campaign less its runs) "
          f"{fixed:.2f} s")
    return total / n


def bench_cpu(n: int) -> None:
    """CPU time (not wall time: independent of the other jobs on a shared machine) of the same
    runs bare and through the campaign, with the per-run metrics cost alone."""
    import resource

    fam = load_families("static")[0]
    bare = rec = met = bare10 = 0.0
    for i in range(n):
        spec = sample_run(fam, 1, i)
        params = preset_params(spec.scale, PRESET)
        args = (params, spec.reference(), [o.to_core() for o in spec.obstacles],
                list(spec.initial_pose))
        kw = {"t_final": spec.duration, "dt": spec.dt}
        c0 = time.process_time()
        _core.simulate(*args, **kw, record_every=NO_RECORD)
        c1 = time.process_time()
        _core.simulate(*args, **kw, record_every=NO_RECORD,
                       run_metrics=run_metrics_options(spec, params))
        c2 = time.process_time()
        if i < 10:
            _core.simulate(*args, **kw)
            rec += time.process_time() - c2
            bare10 += c1 - c0
        bare += c1 - c0
        met += c2 - c1
    print(f"[cpu] {n} static runs: the metrics reduced during the run cost "
          f"{100 * (met / bare - 1):+.1f} % of the simulation CPU time; recording every step "
          f"(simulate()'s default, what the campaign used to do) costs "
          f"{100 * (rec / bare10 - 1):+.0f} % (first 10 runs)")
    for workers in (1,):  # a pool's workers are the forkserver's children, not ours
        with tempfile.TemporaryDirectory() as d:
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            s0 = resource.getrusage(resource.RUSAGE_SELF)
            run_campaign(CampaignConfig(families=["static"], runs=n, seed=1, out=Path(d),
                                        preset=PRESET,
                                        workers=workers, progress=False, figures=False))
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            s1 = resource.getrusage(resource.RUSAGE_SELF)
        cpu = sum(getattr(b, f) - getattr(a, f) for a, b in ((r0, r1), (s0, s1))
                  for f in ("ru_utime", "ru_stime"))
        print(f"[cpu] {n} static runs, {workers} worker(s): campaign {cpu:.2f} s CPU vs bare "
              f"simulate() {bare:.2f} s: {100 * (cpu / bare - 1):+.1f} % (includes ~0.4 s of "
              "pandas/pyarrow import and the parquet writes)")


def bench_dask(n: int, tasks: int, mean_run: float) -> None:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("[dask] not installed (pip install safetrack[cluster]); skipped")
        return
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.gather(client.map(abs, range(20), pure=False))  # warm up
        t = time.perf_counter()
        client.gather(client.map(abs, range(tasks), pure=False))
        per = (time.perf_counter() - t) / tasks
    print(f"[dask] LocalCluster (2 worker processes): {1000 * per:.2f} ms per empty task "
          f"({tasks} tasks, scheduler round trip included)")
    w = campaign_wall(n, 2, "dask")
    l2 = campaign_wall(n, 2, "local")
    print(f"[dask] {n} runs of static, 2 workers: dask {w:.2f} s vs local {l2:.2f} s "
          f"(cluster start included: {w - l2:+.2f} s)")
    from safetrack.campaign.runner import MAX_CHUNK

    rate = 100 / mean_run
    print(f"[dask] 100 workers at {1000 * mean_run:.0f} ms per run (measured above), one run per "
          f"task, would need {rate:.0f} tasks/s from the scheduler; at {1000 * per:.2f} ms per "
          f"task it serves ~{1 / per:.0f}/s: "
          f"{'enough' if 1 / per >= rate else 'the scheduler would limit'}. The engine sends "
          f"chunks of up to {MAX_CHUNK} runs (at least 4 chunks per worker): at {MAX_CHUNK} "
          f"runs per task {rate / MAX_CHUNK:.0f} tasks/s, the scheduler's cost "
          f"{100 * per / (MAX_CHUNK * mean_run):.2f} % of a run")


def bench_1000(n: int) -> None:
    w = campaign_wall(n, 2)
    print(f"[1000] {n} runs of static (150-300 s at 1 ms each) with 2 local workers: {w:.1f} s "
          f"({w / 60:.2f} min; target <= 3 min for 1000)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--overhead-runs", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dask-tasks", type=int, default=400)
    ap.add_argument("--skip-1000", action="store_true")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f} at start; Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    bench_sensing()
    bench_cpu(args.overhead_runs)
    mean_run = bench_engines(args.overhead_runs, args.rounds)
    bench_dask(args.overhead_runs, args.dask_tasks, mean_run)
    if not args.skip_1000:
        bench_1000(args.runs)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
