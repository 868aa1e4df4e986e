"""Running campaign tasks: one run = sample, simulate, measure; the engines that run many.

A :class:`RunTask` names one run (family, campaign seed, index, preset and an optional sweep
override); :func:`execute` turns it into one row of ``runs.parquet`` in whatever process it is
sent to. Everything a row holds follows from the task alone, so the engines (``local``: a
process pool; ``dask``: dask.distributed) and their worker counts give identical rows.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Callable

from .. import _core
from ..scenarios import DEFAULT_PRESET, load_scenario
from .families import Family, RunSpec, sample_run
from .metrics import metrics_options, refused_metrics, run_metrics

#: DEFAULT_PRESET (safetrack.scenarios, read from the C++ io::kDefaultPreset, the one place it
#: is set) is the preset a campaign uses unless told otherwise.
__all__ = ["DEFAULT_PRESET", "CampaignError", "RunTask", "execute", "run_tasks"]
ENGINES: tuple[str, ...] = ("local", "dask")
#: The scenario file whose presets and wheels each scale uses.
SCALE_SCENARIO = {"paper": "paper", "experiment": "experiment"}
#: Length scale of each scale (tracking thresholds scale with it).
LENGTH_SCALE = {"paper": 1.0, "experiment": 0.1}


class CampaignError(ValueError):
    """Bad campaign input (family, preset, sweep, engine, output directory)."""


@dataclass(frozen=True)
class RunTask:
    """One run of a campaign."""

    family: Family
    seed: int
    index: int
    preset: str
    sweep: tuple[str, float] | None = None

    @property
    def label(self) -> str:
        """The family label of the run's row (with the sweep value, if any)."""
        if self.sweep is None:
            return self.family.label
        return f"{self.family.label}[{self.sweep[0]}={format_value(self.sweep[1])}]"

    @property
    def run_id(self) -> str:
        return make_run_id(self.label, self.seed, self.index)


def make_run_id(label: str, seed: int, index: int) -> str:
    return f"{label}/{seed}/{index:05d}"


def parse_run_id(run_id: str) -> tuple[str, int, int]:
    """(label, seed, index) of a run id ``LABEL/SEED/INDEX``."""
    parts = run_id.rsplit("/", 2)
    try:
        label, seed, index = parts[0], int(parts[1]), int(parts[2])
    except (IndexError, ValueError):
        raise CampaignError(
            f"run id {run_id!r} is malformed; expected FAMILY/SEED/INDEX, e.g. static/1/00042"
        ) from None
    return label, seed, index


def format_value(v: float) -> str:
    return "inf" if math.isinf(v) else f"{v:g}"


# ------------------------------------------------------------------------- presets ------


@functools.cache
def _scenario(scale: str) -> Any:
    return load_scenario(SCALE_SCENARIO[scale])


def set_param(params: _core.ControllerParams, key: str, value: float) -> None:
    """Set a ControllerParams field by name (``perf_1.delta_l`` for performance fields)."""
    if "." in key:
        outer, inner = key.split(".", 1)
        perf = getattr(params, outer, None)
        if not isinstance(perf, _core.PerformanceParams) or not hasattr(perf, inner):
            raise CampaignError(f"--sweep: {key!r} is not a ControllerParams field")
        fields = {f: getattr(perf, f) for f in ("rho_0", "rho_inf", "mu", "delta_r", "delta_l")}
        fields[inner] = value
        setattr(params, outer, _core.PerformanceParams(**fields))
        return
    current = getattr(params, key, None)
    if isinstance(current, bool) or not isinstance(current, (int, float)):
        raise CampaignError(
            f"--sweep: {key!r} is not a numeric ControllerParams field (e.g. iota, kappa_1, "
            "kappa_2, tau_max, alpha, u_max, w_max, l_1, l_2, perf_1.delta_l)")
    setattr(params, key, int(value) if isinstance(current, int) else value)


def preset_params(scale: str, preset: str,
                  sweep: tuple[str, float] | None = None) -> _core.ControllerParams:
    """The preset of a scale's scenario file, with the sweep override; validated."""
    sc = _scenario(scale)
    if preset not in sc.presets:
        raise CampaignError(
            f"preset {preset!r} is unknown for scale {scale!r}; available: "
            f"{', '.join(sc.preset_names())}")
    params = sc.preset(preset)
    if sweep is not None:
        set_param(params, *sweep)
    try:
        _core.Controller(params)
    except ValueError as exc:
        raise CampaignError(f"preset {preset!r}: {exc}") from None
    return params


# ------------------------------------------------------------------------ one run ------


def declare_sensing(params: _core.ControllerParams, spec: RunSpec) -> _core.ControllerParams:
    """The run's sensor declared to the controller: position_noise, heading_noise and
    sensing_delay from the family's [sensing] table (used by the safe law to size its funnels
    and its safety margin, docs/safe_law.md#design-noise; ignored by the other methods)."""
    s = spec.sensing
    if s:
        params.position_noise = float(s["position_std"])
        params.heading_noise = float(s["heading_std"])
        params.sensing_delay = float(s["delay_steps"]) * spec.dt
    return params


def _measure_kwargs(spec: RunSpec, params: _core.ControllerParams) -> dict[str, Any]:
    """What a run of ``spec`` is measured with: the preset's limits, the scale's wheels and lag
    threshold (docs/campaigns.md, "Metrics")."""
    return {"u_max": params.u_max, "w_max": params.w_max,
            "length_scale": LENGTH_SCALE[spec.scale], "wheels": _scenario(spec.scale).wheels}


def run_metrics_options(spec: RunSpec,
                        params: _core.ControllerParams) -> _core.RunMetricsOptions:
    """The RunMetricsOptions a run of ``spec`` with ``params`` is measured with."""
    return metrics_options(**_measure_kwargs(spec, params))


#: record_every of a measured-only run: row 0 and a stopping step are recorded, nothing else.
_NO_RECORD = 2**62


def _simulate(task: RunTask, record: bool) -> tuple[RunSpec, Any, Any, str]:
    """(spec, params, SimulationResult or None, refusal message) of one run."""
    spec = sample_run(task.family, task.seed, task.index)
    params = declare_sensing(preset_params(spec.scale, task.preset, task.sweep), spec)
    try:
        result = _core.simulate(
            params, spec.reference(), [o.to_core() for o in spec.obstacles],
            list(spec.initial_pose), t_final=spec.duration, dt=spec.dt,
            sensing=spec.sensor(), record_every=1 if record else _NO_RECORD,
            run_metrics=None if record else run_metrics_options(spec, params))
    except ValueError as exc:
        if str(exc).startswith("initial "):
            return spec, params, None, str(exc)
        raise
    return spec, params, result, ""


def simulate_task(task: RunTask, *, record: bool = True) -> tuple[RunSpec, Any, str]:
    """Sample and simulate one run: (spec, SimulationResult or None, refusal message).

    ``record=True`` records every step (the time series of a rerun or a figure); with
    ``record=False`` the run is measured during the simulation instead (``result.run_metrics``,
    bit-identical to the metrics of the recorded run) and hardly recorded: the campaign's way,
    which spares the memory traffic of the time series (about 40 % of a run's time)."""
    spec, _params, result, refusal = _simulate(task, record)
    return spec, result, refusal


def execute(task: RunTask) -> dict[str, Any]:
    """One row of runs.parquet: identity, every sampled parameter, every metric."""
    spec, params, result, refusal = _simulate(task, record=False)
    row: dict[str, Any] = {
        "id": task.run_id,
        "family": task.label,
        "base_family": task.family.base,
        "variant": task.family.variant or "",
        "seed": task.seed,
        "index": task.index,
        "preset": task.preset,
        "sweep_key": task.sweep[0] if task.sweep else "",
        "sweep_value": task.sweep[1] if task.sweep else math.nan,
    }
    row.update(spec.params())
    if result is None:
        row.update(refused_metrics(len(spec.obstacles), refusal))
        return row
    row.update(run_metrics(result, spec.obstacles, t_final=spec.duration,
                           **_measure_kwargs(spec, params)))
    return row


# ------------------------------------------------------------------------- engines ------


def _local(tasks: Sequence[RunTask], workers: int) -> Iterator[dict[str, Any]]:
    if workers == 1:
        for t in tasks:
            yield execute(t)
        return
    import concurrent.futures as cf
    import multiprocessing as mp

    # forkserver: the parent already runs threads (tqdm's monitor, pyarrow's pools on resume),
    # and forking a multi-threaded process can deadlock; the server forks from a clean process.
    ctx = mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")
    if sys.platform.startswith("linux"):
        # the server imports safetrack once and its children start with it (not K imports of
        # ~0.2 s each); a no-op once this process's server runs
        ctx.set_forkserver_preload([__name__])
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        futures = [ex.submit(execute, t) for t in tasks]
        for f in cf.as_completed(futures):
            yield f.result()
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def dask_available() -> bool:
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return False
    return True


def require_dask() -> None:
    if not dask_available():
        raise CampaignError(
            "the dask engine needs dask.distributed, which is not installed: "
            "pip install safetrack[cluster]")


#: At most this many runs per dask task (a chunk's rows arrive together: progress and Ctrl-C
#: act on whole chunks).
MAX_CHUNK = 16


def chunk_size(n_tasks: int, n_workers: int) -> int:
    """Runs per dask task: the scheduler costs about 2 ms per task (docs/campaigns.md), a few
    percent of a run, and one scheduler serves some 500 tasks/s, fewer than 100 workers ask for
    at one run per task. So the runs go in chunks: at least 4 chunks per worker (the
    last chunks balance the load), at most MAX_CHUNK runs each."""
    if n_tasks <= 0:
        return 1
    return max(1, min(MAX_CHUNK, n_tasks // (4 * max(1, n_workers))))


def execute_chunk(tasks: Sequence[RunTask]) -> list[dict[str, Any]]:
    """The rows of several runs, in one task (the dask engine's unit of work)."""
    return [execute(t) for t in tasks]


def _dask(tasks: Sequence[RunTask], workers: int,
          scheduler: str | None) -> Iterator[dict[str, Any]]:
    require_dask()
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()  # no cluster left behind when the client cannot connect
            raise
    try:
        n_workers = sum(client.nthreads().values()) or workers
        size = chunk_size(len(tasks), n_workers)
        chunks = [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]
        futures = client.map(execute_chunk, chunks, pure=False)
        try:
            for f in as_completed(futures):
                yield from f.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_tasks(tasks: Sequence[RunTask], *, engine: str = "local", workers: int = 1,
              scheduler: str | None = None) -> Iterator[dict[str, Any]]:
    """Rows of ``tasks`` in completion order."""
    if engine == "local":
        if scheduler:
            raise CampaignError("--scheduler needs --engine dask")
        return _local(tasks, workers)
    if engine == "dask":
        return _dask(tasks, workers, scheduler)
    raise CampaignError(f"engine {engine!r} is unknown; allowed: {', '.join(ENGINES)}")


# ------------------------------------------------------------------------ progress ------


@dataclass
class Progress:
    """Progress with ETA and the failures so far: a tqdm bar on a TTY, plain lines otherwise
    (every 10 % or 30 s), nothing when disabled."""

    total: int
    enabled: bool = True
    stream: Any = None
    failures: int = 0
    done: int = 0
    _bar: Any = None
    _t0: float = field(default_factory=time.monotonic)
    _last: float = 0.0
    _next_line: int = 0

    def __post_init__(self) -> None:
        self.stream = self.stream or sys.stderr
        if self.enabled and self.total and _isatty(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, unit="run", file=self.stream, dynamic_ncols=True,
                             desc="campaign")
        self._next_line = max(1, self.total // 10)

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failures += int(failed)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.set_postfix_str(f"failures={self.failures}", refresh=False)
            self._bar.update(1)
            return
        now = time.monotonic()
        if self.done >= self._next_line or now - self._last >= 30.0 or self.done == self.total:
            self._next_line = self.done + max(1, self.total // 10)
            self._last = now
            el = now - self._t0
            eta = el / self.done * (self.total - self.done) if self.done else math.nan
            print(f"campaign: {self.done}/{self.total} runs, {self.failures} failures, "
                  f"{el:.0f} s elapsed, ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def consume(rows: Iterable[dict[str, Any]], sink: Callable[[dict[str, Any]], None],
            progress: Progress) -> None:
    for row in rows:
        sink(row)
        progress.update(not row["completed"])
