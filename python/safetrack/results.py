"""Notebook-friendly views of a ``SimulationResult``: a DataFrame, the metrics, an overview plot.

The bindings expose them as methods of ``SimulationResult``: ``result.to_dataframe()``,
``result.columns()``, ``result.metrics(scenario=None)`` and ``result.plot()``. pandas is an
optional dependency (``pip install safetrack[pandas]``, also pulled in by the campaign tool);
matplotlib is imported only by ``plot``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["columns", "metrics", "plot", "to_dataframe"]

#: Attributes that are not per-row signals.
_NOT_SIGNALS = frozenset({"n_obstacles", "steps", "failure_time", "failure_status", "completed",
                          "final_pose", "reset_report", "obstacles"})


def columns(result: Any) -> dict[str, np.ndarray]:
    """Every recorded signal as a 1-D array of ``len(result.t)`` rows, by name: the scalar
    signals under their own names (``t``, ``x``, ``e1``, ``e1_upper``, ``status`` ...) and each
    per-obstacle signal as ``<name>_<k>`` for obstacle k = 1, 2, ... (``h_1``, ``distance_2``)."""
    n = len(result.t)
    m = int(getattr(result, "n_obstacles", 0))
    out: dict[str, np.ndarray] = {}
    for name in sorted(dir(result), key=lambda a: (a != "t", a)):
        if name.startswith("_") or name in _NOT_SIGNALS:
            continue
        try:
            value = getattr(result, name)
        except Exception:  # noqa: BLE001 - a property that does not apply to this result
            continue
        if callable(value):
            continue
        try:
            arr = np.asarray(value)
        except Exception:  # noqa: BLE001
            continue
        if arr.dtype.kind not in "biuf" or arr.ndim == 0:
            continue
        if arr.ndim == 1 and arr.shape[0] == n:
            out[name] = arr
        elif m and arr.size == n * m:
            per = arr.reshape(n, m)
            for k in range(m):
                out[f"{name}_{k + 1}"] = per[:, k]
    return out


def to_dataframe(result: Any) -> Any:
    """A pandas DataFrame with one column per signal and per obstacle (see :func:`columns`)."""
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            "result.to_dataframe() needs pandas: pip install 'safetrack[pandas]' (or pandas)"
        ) from None
    return pd.DataFrame(columns(result))


def metrics(result: Any, scenario: Any = None, **kwargs: Any) -> dict[str, Any]:
    """The run's metrics (``safetrack.metrics.run_metrics``): completion, clearances, funnel
    margins, command limits. ``scenario`` gives the safe radii; without it they come from
    ``safe_radii=`` or from the obstacles the result carries."""
    from .metrics import run_metrics

    return run_metrics(result, scenario, **kwargs)


def plot(result: Any, scenario: Any = None) -> Any:
    """An overview ``Figure``: trajectory, e1 and e2 in their funnels, and the CBFs."""
    from .plotting._figure import new_figure
    from .plotting.simulation import plot_cbf, plot_errors, plot_trajectory

    fig, axes = new_figure(2, 2, figsize=(13, 7.5))
    plot_trajectory(result, scenario, ax=axes[0, 0])
    plot_errors(result, axes=[axes[0, 1], axes[1, 1]])
    plot_cbf(result, ax=axes[1, 0])
    fig.tight_layout()
    return fig
