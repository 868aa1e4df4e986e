"""Python-side benchmarks of safetrack (prints figures; asserts nothing).

(a) per-call overhead of ``Controller.step`` from Python with the paper's 3 obstacles;
(b) ``simulate()`` of the paper scenario, 300 s at 1 ms: past the failure (``stop_on=0``) and
    with the default stop.

Usage: python benchmarks/bench_python.py [--calls N] [--runs N]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import timeit
from typing import Any

import numpy as np
import safetrack
from safetrack.scenarios import DEFAULT_PRESET, Scenario, get_scenario


def machine() -> str:
    proc = platform.processor() or platform.machine()
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{platform.system()} {platform.machine()}, {model or proc}, "
            f"nproc {os.cpu_count()}, Python {platform.python_version()} "
            f"({platform.python_implementation()}), numpy {np.__version__}, "
            f"safetrack {getattr(safetrack, '__version__', '?')}")


def bench_step(sc: Scenario, calls: int, batch: int = 1000) -> dict[str, float]:
    """Per-call time of Controller.step [us]: median and p99 over batches of ``batch`` calls."""
    ctrl = safetrack.Controller(sc.params)
    pose = sc.initial_pose.copy()
    p_d, v_d = sc.reference.sample(sc.t0)
    obstacles = sc.obstacles
    ctrl.reset(sc.t0, pose, p_d, v_d, obstacles)
    dt = sc.dt
    # The state is frozen (the plant is not integrated): this measures the call, not the loop.
    step = ctrl.step
    t = sc.t0

    def one_batch() -> None:
        for _ in range(batch):
            step(t, pose, p_d, v_d, obstacles, dt)

    one_batch()  # warm-up
    timer = timeit.Timer(one_batch)
    n_batches = max(1, calls // batch)
    per_call = np.array(timer.repeat(repeat=n_batches, number=1)) / batch * 1e6
    return {
        "median_us": float(np.median(per_call)),
        "p99_us": float(np.percentile(per_call, 99)),
        "min_us": float(per_call.min()),
        "calls": float(n_batches * batch),
    }


def bench_simulate(sc: Scenario, runs: int, **kwargs: Any) -> tuple[float, Any]:
    times = []
    result = None
    for _ in range(runs):
        start = time.perf_counter()
        result = safetrack.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                                    t_final=sc.t_final, dt=sc.dt, t0=sc.t0, **kwargs)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200_000, help="Controller.step calls (a)")
    ap.add_argument("--runs", type=int, default=5, help="simulate() runs per figure (b)")
    ap.add_argument("--preset", default=DEFAULT_PRESET,
                    help=f"preset of the paper scenario (default: {DEFAULT_PRESET})")
    args = ap.parse_args(argv)
    sc = get_scenario("paper", preset=args.preset)
    print(f"machine: {machine()}; paper scenario, preset {args.preset}")

    s = bench_step(sc, args.calls)
    print(f"(a) Controller.step from Python, 3 obstacles, {int(s['calls'])} calls in batches of "
          f"1000: median {s['median_us']:.3f} us/call, p99 {s['p99_us']:.3f} us/call "
          f"(min {s['min_us']:.3f})")

    steps = int(round((sc.t_final - sc.t0) / sc.dt))
    med, r = bench_simulate(sc, args.runs, stop_on=0)
    print(f"(b) simulate(paper, {sc.t_final:g} s at {sc.dt:g} s, stop_on=0): median of "
          f"{args.runs} runs {med:.3f} s ({r.steps} of {steps} steps, "
          f"{med / max(r.steps, 1) * 1e6:.3f} us/step, completed={r.completed})")
    med, r = bench_simulate(sc, args.runs)
    stop = (f"stopped at {r.failure_time:.3f} s ({safetrack.status.to_string(r.failure_status)})"
            if not r.completed else "completed")
    print(f"    simulate(paper) with the default stop_on: median of {args.runs} runs "
          f"{med:.3f} s ({r.steps} steps, {med / max(r.steps, 1) * 1e6:.3f} us/step, {stop})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
