"""PNG figures of a simulation run (matplotlib, Agg backend: no display needed).

Each function writes one PNG and returns its path. Lines are downsampled to at most
:data:`MAX_POINTS` points so that a 300 s run at 1 ms plots in well under a second.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Union

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402

from .scenarios import Scenario, obstacle_centres  # noqa: E402

PathLike = Union[str, "os.PathLike[str]"]

#: Maximum number of points drawn per line.
MAX_POINTS = 5000

_COLOURS = ("tab:red", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")


def _stride(n: int, max_points: int = MAX_POINTS) -> int:
    return max(1, -(-n // max_points))


def _down(a: Any, stride: int) -> np.ndarray:
    """Every stride-th element along the first axis, always keeping the last one."""
    arr = np.asarray(a)
    if stride <= 1 or arr.shape[0] == 0:
        return arr
    idx = np.arange(0, arr.shape[0], stride)
    if idx[-1] != arr.shape[0] - 1:
        idx = np.append(idx, arr.shape[0] - 1)
    return arr[idx]


def _per_obstacle(result: Any, name: str) -> np.ndarray:
    a = np.asarray(getattr(result, name), dtype=float)
    n_obs = int(result.n_obstacles)
    return a.reshape(-1, n_obs) if a.ndim == 1 and n_obs else a


def _save(fig: Figure, path: PathLike) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def _mark_failure(ax: Axes, result: Any) -> None:
    if not bool(result.completed):
        ax.axvline(float(result.failure_time), color="k", lw=0.8, ls=":", label="run stopped")


def _obstacle_colour(k: int) -> str:
    return _COLOURS[k % len(_COLOURS)]


def plot_trajectory(
    result: Any,
    scenario: Scenario,
    path: PathLike,
    snapshots: Sequence[float] = (0, 50, 150, 200, 250, 300),
) -> Path:
    """Robot path, reference and obstacles (disc R_o, dashed safe circle R_o + rho_o).

    A static obstacle is drawn once; a moving one at its position at every snapshot time within
    [t0, t_final]. Robot and reference markers are placed at the snapshot times the run reached.
    """
    t = np.asarray(result.t, dtype=float)
    stride = _stride(t.size)
    fig, ax = plt.subplots(figsize=(11, 4.8))

    t_ref = np.linspace(scenario.t0, scenario.t_final, 3001)
    p_ref, _ = scenario.reference.sample_many(t_ref)
    p_ref = np.asarray(p_ref)
    ax.plot(p_ref[:, 0], p_ref[:, 1], color="tab:blue", lw=1.0, ls="--", label="reference $p_d$")
    ax.plot(_down(result.x, stride), _down(result.y, stride), color="tab:orange", lw=1.4,
            label="robot $p$")

    snap_times = [float(s) for s in snapshots if scenario.t0 <= s <= scenario.t_final]
    t_last = float(t[-1]) if t.size else scenario.t0
    reached = [s for s in snap_times if t.size and s <= t_last + 1e-9]
    for k, obstacle in enumerate(scenario.obstacles):
        colour = _obstacle_colour(k)
        moving = bool(np.any(np.asarray(obstacle.velocity, dtype=float) != 0.0))
        times = snap_times if moving and snap_times else [scenario.t0]
        centres = obstacle_centres(obstacle, np.asarray(times))
        for j, (c, ts) in enumerate(zip(centres, times)):
            ax.add_patch(CirclePatch(tuple(c), float(obstacle.radius), color=colour, alpha=0.45,
                                     label=f"obstacle {k + 1}" if j == 0 else None))
            ax.add_patch(CirclePatch(tuple(c), float(obstacle.radius + obstacle.margin),
                                     fill=False, ls="--", lw=0.9, color=colour))
            if moving:
                ax.annotate(f"{ts:g} s", tuple(c), xytext=(0, 9), textcoords="offset points",
                            ha="center", fontsize=7, color=colour)

    if reached:
        rows = np.clip(np.searchsorted(t, reached), 0, t.size - 1)
        p_snap, _ = scenario.reference.sample_many(np.asarray(reached))
        p_snap = np.asarray(p_snap)
        x = np.asarray(result.x)[rows]
        y = np.asarray(result.y)[rows]
        ax.scatter(x, y, marker="o", s=22, color="tab:orange", zorder=5, label="robot at snapshot")
        ax.scatter(p_snap[:, 0], p_snap[:, 1], marker="x", s=26, color="tab:blue", zorder=5,
                   label="reference at snapshot")
        for s, xi, yi in zip(reached, x, y):
            ax.annotate(f"{s:g} s", (xi, yi), xytext=(4, -11), textcoords="offset points",
                        fontsize=7)
    if not bool(result.completed):
        ax.plot(float(result.final_pose[0]), float(result.final_pose[1]), marker="*", ms=11,
                color="k", ls="none", label=f"stopped at {float(result.failure_time):.2f} s")

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{scenario.name}: trajectory ({scenario.params.method.name})")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best", ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def plot_errors(result: Any, path: PathLike) -> Path:
    """e1 and e2 with their flexible bands (solid) and inflexible bounds of eq. (3) (dashed)."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, i, unit in zip(axes, (1, 2), ("m", "rad")):
        ax.plot(td, _down(getattr(result, f"e{i}"), s), color="tab:blue", lw=1.2,
                label=f"$e_{i}$")
        ax.plot(td, _down(getattr(result, f"e{i}_upper"), s), color="tab:red", lw=1.0,
                label=rf"flexible $\bar e_{{{i}r}}, -\bar e_{{{i}l}}$")
        ax.plot(td, _down(getattr(result, f"e{i}_lower"), s), color="tab:red", lw=1.0)
        ax.plot(td, _down(getattr(result, f"e{i}_upper_inflexible"), s), color="tab:gray",
                lw=0.9, ls="--", label=f"inflexible $e_{{{i}r}}, -e_{{{i}l}}$")
        ax.plot(td, _down(getattr(result, f"e{i}_lower_inflexible"), s), color="tab:gray",
                lw=0.9, ls="--")
        _mark_failure(ax, result)
        ax.set_ylabel(f"$e_{i}$ [{unit}]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Tracking errors and performance bounds")
    fig.tight_layout()
    return _save(fig, path)


def plot_eta(result: Any, path: PathLike) -> Path:
    """The four auxiliary states eta_1r, eta_1l, eta_2r, eta_2l of eq. (7)."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    fig, ax = plt.subplots(figsize=(9, 4))
    for name, label in (("eta_1r", r"$\eta_{1r}$"), ("eta_1l", r"$\eta_{1l}$"),
                        ("eta_2r", r"$\eta_{2r}$"), ("eta_2l", r"$\eta_{2l}$")):
        ax.plot(td, _down(getattr(result, name), s), lw=1.1, label=label)
    _mark_failure(ax, result)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\eta$")
    ax.set_title("Auxiliary system states")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_distances(
    result: Any, path: PathLike, safe_radii: Sequence[float] | None = None
) -> Path:
    """Distance |p - p_o| to each obstacle, with its safe line R_o + rho_o when given."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    d = _per_obstacle(result, "distance")
    n_obs = int(result.n_obstacles)
    if safe_radii is not None and len(safe_radii) != n_obs:
        raise ValueError(f"safe_radii has {len(safe_radii)} entries; expected {n_obs}")
    fig, ax = plt.subplots(figsize=(9, 4))
    for k in range(n_obs):
        colour = _obstacle_colour(k)
        ax.plot(td, _down(d[:, k], s), color=colour, lw=1.1, label=f"obstacle {k + 1}")
        if safe_radii is not None:
            ax.axhline(float(safe_radii[k]), color=colour, lw=0.9, ls="--",
                       label=f"$R_{k + 1} + \\rho_{k + 1}$")
    _mark_failure(ax, result)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\|p - p_o\|$ [m]")
    ax.set_title("Distance to each obstacle")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def plot_cbf(result: Any, path: PathLike) -> Path:
    """Position-heading CBF h_o of eq. (9) for each obstacle; safe while h_o >= 0."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    h = _per_obstacle(result, "h")
    fig, ax = plt.subplots(figsize=(9, 4))
    for k in range(int(result.n_obstacles)):
        ax.plot(td, _down(h[:, k], s), color=_obstacle_colour(k), lw=1.1,
                label=f"$h_{k + 1}$")
    ax.axhline(0.0, color="k", lw=0.8)
    _mark_failure(ax, result)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$h_o$ [m$^2$]")
    ax.set_yscale("symlog", linthresh=10.0)
    finite = h[np.isfinite(h)]
    low = float(finite.min()) if finite.size else 0.0
    ax.set_ylim(bottom=min(-10.0, 1.5 * low))  # keep the negative (unsafe) side visible only
    ax.set_title("Position-heading CBFs")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_all(result: Any, scenario: Scenario, out_dir: PathLike) -> list[Path]:
    """Every figure into out_dir: trajectory, errors, eta, distances, cbf (.png)."""
    out = Path(out_dir)
    return [
        plot_trajectory(result, scenario, out / "trajectory.png"),
        plot_errors(result, out / "errors.png"),
        plot_eta(result, out / "eta.png"),
        plot_distances(result, out / "distances.png", scenario.safe_radii()),
        plot_cbf(result, out / "cbf.png"),
    ]
