"""Figures of a simulation run (matplotlib figures without pyplot: the backend is never changed).

The one-run functions take ``ax=`` (draw into your axes) and/or ``path=`` (write a PNG) and
return the ``Figure``; the paper's Figs. 1-5 write one PNG each and return its path. Lines are
downsampled to at most :data:`MAX_POINTS` points so that a 300 s run at 1 ms plots in well
under a second.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Union

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch

from ..scenarios import Scenario, obstacle_centres
from ._figure import new_figure, save_figure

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
    return save_figure(fig, path)


def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    """The caller's axes and their figure, or a new figure with one axes."""
    if ax is None:
        return new_figure(figsize=figsize)
    fig = ax.get_figure()
    if fig is None:
        raise ValueError("ax is not attached to a figure")
    return fig, ax  # type: ignore[return-value]


def _finish(fig: Figure, path: PathLike | None, own: bool) -> Figure:
    if own:
        fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def reference_from_result(result: Any) -> np.ndarray:
    """The reference points p_d(t_k) a run tracked, rebuilt from its record (n, 2) [m]:
    p_d = p + e1 (cos phi_d, sin phi_d) (eq. 2)."""
    e1 = np.asarray(result.e1, dtype=float)
    phi_d = np.asarray(result.phi_d, dtype=float)
    return np.column_stack((np.asarray(result.x) + e1 * np.cos(phi_d),
                            np.asarray(result.y) + e1 * np.sin(phi_d)))


def _mark_failure(ax: Axes, result: Any) -> None:
    if not bool(result.completed):
        ax.axvline(float(result.failure_time), color="k", lw=0.8, ls=":", label="run stopped")


def _obstacle_colour(k: int) -> str:
    return _COLOURS[k % len(_COLOURS)]


def plot_trajectory(
    result: Any,
    scenario: Scenario | None = None,
    path: PathLike | None = None,
    snapshots: Sequence[float] = (0, 50, 150, 200, 250, 300),
    *,
    ax: Axes | None = None,
) -> Figure:
    """Robot path, reference and obstacles (disc R_o, dashed safe circle R_o + rho_o).

    With ``scenario`` the whole reference, the obstacles and snapshot markers are drawn (a
    static obstacle once, a moving one at every snapshot time within [t0, t_final]); without
    it, the robot path and the reference points it tracked (rebuilt from the record).
    """
    t = np.asarray(result.t, dtype=float)
    stride = _stride(t.size)
    own = ax is None
    fig, ax = _axes(ax, (11, 4.8))
    if scenario is None:
        p_ref = reference_from_result(result)
        ax.plot(_down(p_ref[:, 0], stride), _down(p_ref[:, 1], stride), color="tab:blue",
                lw=1.0, ls="--", label="reference $p_d$")
        ax.plot(_down(result.x, stride), _down(result.y, stride), color="tab:orange", lw=1.4,
                label="robot $p$")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="best")
        return _finish(fig, path, own)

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
    return _finish(fig, path, own)


def _plot_error_band(ax: Any, result: Any, i: int, unit: str, colour: str) -> None:
    """Error e_i with its flexible band (solid red) and inflexible bounds of eq. (3) (dashed)."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    ax.plot(td, _down(getattr(result, f"e{i}"), s), color=colour, lw=1.2, label=f"$e_{i}$")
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


def plot_errors(
    result: Any, path: PathLike | None = None, *, axes: Sequence[Axes] | None = None
) -> Figure:
    """e1 and e2 with their flexible bands (solid) and inflexible bounds of eq. (3) (dashed).

    ``axes``: two axes to draw e1 and e2 into (default: a new figure)."""
    own = axes is None
    if axes is None:
        fig, axes = new_figure(2, 1, figsize=(9, 6), sharex=True)
        fig.suptitle("Tracking errors and performance bounds")
    else:
        if len(axes) != 2:
            raise ValueError(f"axes must hold 2 Axes (e1, e2), got {len(axes)}")
        fig = _axes(axes[0], (9, 6))[0]
    for ax, i, unit in zip(axes, (1, 2), ("m", "rad")):
        _plot_error_band(ax, result, i, unit, "tab:blue")
    axes[-1].set_xlabel("t [s]")
    return _finish(fig, path, own)


def plot_eta(result: Any, path: PathLike | None = None, *, ax: Axes | None = None) -> Figure:
    """The four auxiliary states eta_1r, eta_1l, eta_2r, eta_2l of eq. (7)."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    own = ax is None
    fig, ax = _axes(ax, (9, 4))
    for name, label in (("eta_1r", r"$\eta_{1r}$"), ("eta_1l", r"$\eta_{1l}$"),
                        ("eta_2r", r"$\eta_{2r}$"), ("eta_2l", r"$\eta_{2l}$")):
        ax.plot(td, _down(getattr(result, name), s), lw=1.1, label=label)
    _mark_failure(ax, result)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\eta$")
    ax.set_title("Auxiliary system states")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, path, own)


def plot_distances(
    result: Any,
    path: PathLike | None = None,
    safe_radii: Sequence[float] | None = None,
    *,
    ax: Axes | None = None,
) -> Figure:
    """Distance |p - p_o| to each obstacle, with its safe line R_o + rho_o when given."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    d = _per_obstacle(result, "distance")
    n_obs = int(result.n_obstacles)
    if safe_radii is not None and len(safe_radii) != n_obs:
        raise ValueError(f"safe_radii has {len(safe_radii)} entries; expected {n_obs}")
    own = ax is None
    fig, ax = _axes(ax, (9, 4))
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
    return _finish(fig, path, own)


def plot_cbf(result: Any, path: PathLike | None = None, *, ax: Axes | None = None) -> Figure:
    """Position-heading CBF h_o of eq. (9) for each obstacle; safe while h_o >= 0."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    h = _per_obstacle(result, "h")
    own = ax is None
    fig, ax = _axes(ax, (9, 4))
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
    return _finish(fig, path, own)


def plot_all(result: Any, scenario: Scenario, out_dir: PathLike) -> list[Path]:
    """Every figure into out_dir: trajectory, errors, eta, distances, cbf (.png)."""
    out = Path(out_dir)
    paths = [out / name for name in ("trajectory.png", "errors.png", "eta.png",
                                     "distances.png", "cbf.png")]
    plot_trajectory(result, scenario, paths[0])
    plot_errors(result, paths[1])
    plot_eta(result, paths[2])
    plot_distances(result, paths[3], scenario.safe_radii())
    plot_cbf(result, paths[4])
    return paths


# ------------------------------------------------------------ the paper's Figs. 1-5 ---
#
# Each function takes the runs of one preset and time model keyed by method name
# ("proposed", "no_filter", "inflexible"); a method that was not run is drawn as "not run".

#: Colour and legend label of each compared method.
METHOD_STYLE: dict[str, tuple[str, str]] = {
    "proposed": ("tab:orange", "proposed"),
    "no_filter": ("tab:cyan", "no CBF (w = w*)"),
    "inflexible": ("tab:blue", "inflexible PPC (eta = 0)"),
}


def _method_label(method: str) -> str:
    return METHOD_STYLE.get(method, ("k", method))[1]


def _method_colour(method: str) -> str:
    return METHOD_STYLE.get(method, ("k", method))[0]


def _outcome(result: Any) -> str:
    if bool(result.completed):
        return "completed"
    kind = getattr(result, "failure_kind", None)
    if not isinstance(kind, str) or not kind:
        from .. import _core

        kind = _core.status.to_string(int(result.failure_status))
    return f"stopped at {float(result.failure_time):.2f} s ({kind})"


def _not_run(ax: Axes, method: str) -> None:
    ax.text(0.5, 0.5, f"{_method_label(method)}: not run", transform=ax.transAxes,
            ha="center", va="center", color="0.4")


def _fig1_limits(scenario: Scenario, snaps: Sequence[float],
                 p_ref: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits of Fig. 1 that hold the reference, the start and every safe disc."""
    xs = [p_ref[:, 0]]
    ys = [p_ref[:, 1]]
    for o in scenario.obstacles:
        c = obstacle_centres(o, np.asarray(snaps))
        r = float(o.radius + o.margin)
        xs += [c[:, 0] - r, c[:, 0] + r]
        ys += [c[:, 1] - r, c[:, 1] + r]
    xs.append(np.array([scenario.initial_pose[0]]))
    ys.append(np.array([scenario.initial_pose[1]]))
    x_lim = (float(min(a.min() for a in xs)) - 2.0, float(max(a.max() for a in xs)) + 2.0)
    y_lim = (float(min(a.min() for a in ys)) - 2.0, float(max(a.max() for a in ys)) + 2.0)

    return x_lim, y_lim


def _fig1_panel(ax: Axes, snap: float, scenario: Scenario, t_ref: np.ndarray,
               p_ref: np.ndarray, series: dict[str, Any],
               limits: tuple[tuple[float, float], tuple[float, float]]) -> None:
    """One snapshot of Fig. 1: the paths so far and the obstacles at that time."""
    x_lim, y_lim = limits
    sel = t_ref <= snap + 1e-9
    ax.plot(p_ref[:, 0], p_ref[:, 1], color="0.85", lw=0.8)
    ax.plot(p_ref[sel, 0], p_ref[sel, 1], color="k", lw=0.9, ls="--",
            label="reference $p_d$")
    p_now = np.asarray(scenario.reference.sample(snap)[0], dtype=float)
    ax.plot(p_now[0], p_now[1], marker="x", color="k", ms=6, ls="none")
    for k, obstacle in enumerate(scenario.obstacles):
        c = obstacle_centres(obstacle, np.array([snap]))[0]
        colour = _obstacle_colour(k)
        ax.add_patch(CirclePatch(tuple(c), float(obstacle.radius), color=colour, alpha=0.45,
                                 label=f"obstacle {k + 1}"))
        ax.add_patch(CirclePatch(tuple(c), float(obstacle.radius + obstacle.margin),
                                 fill=False, ls="--", lw=0.8, color=colour))
    for method, (completed, t, td, xd, yd) in series.items():
        colour = _method_colour(method)
        keep = td <= snap + 1e-9
        if not keep.any():
            continue
        ax.plot(xd[keep], yd[keep], color=colour, lw=1.8 if method == "proposed" else 1.2,
                label=_method_label(method))
        t_end = float(t[-1])
        if not completed and t_end < snap - 1e-9:
            ax.plot(xd[keep][-1], yd[keep][-1], marker="*", ms=10, color=colour, ls="none",
                    markeredgecolor="k", markeredgewidth=0.5)
            ax.annotate(f"stopped at {t_end:.1f} s", (xd[keep][-1], yd[keep][-1]),
                        xytext=(5, 5), textcoords="offset points", fontsize=7, color=colour)
        else:
            ax.plot(xd[keep][-1], yd[keep][-1], marker="o", ms=4, color=colour, ls="none")
    ax.set_xlim(*x_lim)
    ax.set_ylim(*y_lim)
    ax.set_aspect("equal", adjustable="box")
    ax.set_ylabel("y [m]")
    ax.text(0.005, 0.93, f"t = {snap:g} s", transform=ax.transAxes, fontsize=8,
            va="top", bbox={"fc": "white", "ec": "none", "alpha": 0.7})
    ax.grid(True, lw=0.3)


def plot_fig1_trajectory(
    runs: dict[str, Any],
    scenario: Scenario,
    path: PathLike,
    snapshots: Sequence[float] = (0, 50, 150, 200, 250, 300),
    title: str = "",
) -> Path:
    """Fig. 1: one panel per snapshot time with the paths so far and the obstacles then.

    Each panel shows the reference path up to the snapshot (dashed), every run's path up to the
    snapshot or to where it stopped (a star and "stopped at" when the run ended earlier), the
    robot and reference positions, and each obstacle (disc R_o, dashed circle R_o + rho_o) at its
    position at that time (the moving obstacle moves from panel to panel).
    """
    snaps = [float(s) for s in snapshots if scenario.t0 <= s <= scenario.t_final]
    if not snaps:
        snaps = [scenario.t0]
    fig, axes = new_figure(len(snaps), 1, figsize=(11, 2.0 * len(snaps) + 0.8), sharex=True)
    axes_list: list[Axes] = list(np.atleast_1d(axes))

    t_ref = np.linspace(scenario.t0, scenario.t_final, 3001)
    p_ref = np.asarray(scenario.reference.sample_many(t_ref)[0])
    limits = _fig1_limits(scenario, snaps, p_ref)

    series = {}
    # The proposed method last, so that it is drawn on top.
    for method in sorted(runs, key=lambda m: m == "proposed"):
        result = runs[method]
        t = np.asarray(result.t, dtype=float)
        s = _stride(t.size)
        series[method] = (bool(result.completed), t, _down(t, s), _down(result.x, s),
                          _down(result.y, s))

    for ax, snap in zip(axes_list, snaps):
        _fig1_panel(ax, snap, scenario, t_ref, p_ref, series, limits)
    axes_list[-1].set_xlabel("x [m]")
    seen: dict[str, Any] = {}
    for ax in axes_list:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    handles, labels = list(seen.values()), list(seen.keys())
    fig.suptitle(f"Fig. 1 snapshots {title}".strip(), y=0.995, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.955))
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.975),
               ncol=min(len(labels), 7), fontsize=7, frameon=False)
    return _save(fig, path)


def plot_fig2_errors(runs: dict[str, Any], path: PathLike, title: str = "") -> Path:
    """Fig. 2: e1 (top) and e2 (bottom) with flexible bands (solid) and inflexible bounds (dashed).

    Left column the proposed method, right column the inflexible method (the paper's (a)/(c) and
    (b)/(d)).
    """
    fig, axes = new_figure(2, 2, figsize=(12, 6.5), sharex="col")
    for col, method in enumerate(("proposed", "inflexible")):
        result = runs.get(method)
        for row, (i, unit) in enumerate(((1, "m"), (2, "rad"))):
            ax = axes[row][col]
            if result is None:
                _not_run(ax, method)
                continue
            _plot_error_band(ax, result, i, unit, _method_colour(method))
            letter = "abcd"[2 * row + col]
            ax.set_title(f"({letter}) $e_{i}$, {_method_label(method)}: {_outcome(result)}",
                         fontsize=8)
        axes[1][col].set_xlabel("t [s]")
    fig.suptitle(f"Fig. 2 tracking errors and performance bounds {title}".strip(), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_fig3_eta(runs: dict[str, Any], path: PathLike, title: str = "") -> Path:
    """Fig. 3: the four auxiliary states of the proposed method."""
    result = runs.get("proposed")
    if result is None:
        fig, ax = new_figure(figsize=(9, 4))
        _not_run(ax, "proposed")
        return _save(fig, path)
    fig = plot_eta_figure(result)
    fig.suptitle(f"Fig. 3 auxiliary states, proposed {title}".strip(), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_eta_figure(result: Any) -> Figure:
    """Two panels: eta_1r, eta_1l [m] and eta_2r, eta_2l [rad]."""
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    fig, axes = new_figure(2, 1, figsize=(9, 5.5), sharex=True)
    for ax, i, unit in zip(axes, (1, 2), ("m", "rad")):
        for side in ("r", "l"):
            ax.plot(td, _down(getattr(result, f"eta_{i}{side}"), s), lw=1.1,
                    label=rf"$\eta_{{{i}{side}}}$")
        _mark_failure(ax, result)
        ax.set_ylabel(rf"$\eta_{i}$ [{unit}]")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    return fig


def plot_fig4_distances(
    runs: dict[str, Any], path: PathLike, safe_radii: Sequence[float], title: str = ""
) -> Path:
    """Fig. 4: distance to each obstacle, (a) with the CBF (proposed), (b) without (no_filter)."""
    fig, axes = new_figure(1, 2, figsize=(13, 4.5), sharey=True)
    for ax, method, letter in zip(axes, ("proposed", "no_filter"), "ab"):
        result = runs.get(method)
        if result is None:
            _not_run(ax, method)
            continue
        t = np.asarray(result.t, dtype=float)
        s = _stride(t.size)
        td = _down(t, s)
        d = _per_obstacle(result, "distance")
        for k in range(int(result.n_obstacles)):
            colour = _obstacle_colour(k)
            ax.plot(td, _down(d[:, k], s), color=colour, lw=1.1, label=f"obstacle {k + 1}")
            ax.axhline(float(safe_radii[k]), color=colour, lw=0.9, ls="--",
                       label=f"$R_{k + 1} + \\rho_{k + 1}$ = {float(safe_radii[k]):g} m")
        _mark_failure(ax, result)
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7, ncol=2, loc="upper right")
        with_without = "with" if method == "proposed" else "without"
        ax.set_title(f"({letter}) {with_without} CBF ({_method_label(method)}): {_outcome(result)}",
                     fontsize=8)
    axes[0].set_ylabel(r"$\|p - p_o\|$ [m] (log)")
    fig.suptitle(f"Fig. 4 distances to the obstacles {title}".strip(), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_fig5_cbf(runs: dict[str, Any], path: PathLike, title: str = "") -> Path:
    """Fig. 5: h_o of eq. (9) for each obstacle, proposed method (safe while h_o >= 0)."""
    result = runs.get("proposed")
    fig, ax = new_figure(figsize=(9, 4))
    if result is None:
        _not_run(ax, "proposed")
        return _save(fig, path)
    t = np.asarray(result.t, dtype=float)
    s = _stride(t.size)
    td = _down(t, s)
    h = _per_obstacle(result, "h")
    for k in range(int(result.n_obstacles)):
        ax.plot(td, _down(h[:, k], s), color=_obstacle_colour(k), lw=1.1, label=f"$h_{k + 1}$")
    ax.axhline(0.0, color="k", lw=0.8)
    _mark_failure(ax, result)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$h_o$ [m$^2$] (symlog)")
    ax.set_yscale("symlog", linthresh=1.0)
    finite = h[np.isfinite(h)]
    low = float(finite.min()) if finite.size else 0.0
    ax.set_ylim(bottom=min(-1.0, 1.5 * low))
    ax.set_title(f"Fig. 5 position-heading CBFs, proposed: {_outcome(result)} {title}".strip(),
                 fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def plot_e1_decay(
    runs: dict[str, Any], path: PathLike, dt: float | None, title: str = ""
) -> Path:
    """e1 of every run on a log scale with the e1 funnel centre and, when sampled, |u| dt / 2.

    The centre of the flexible band, (ebar_1r - ebar_1l) / 2, is where eq. (12) drives e1; a
    sampled controller overshoots the reference point once e1 < |u| dt / 2.
    """
    fig, ax = new_figure(figsize=(9, 4.5))
    for method, result in runs.items():
        t = np.asarray(result.t, dtype=float)
        s = _stride(t.size)
        td = _down(t, s)
        ax.plot(td, np.abs(_down(result.e1, s)), color=_method_colour(method), lw=1.2,
                label=f"$e_1$ {_method_label(method)}: {_outcome(result)}")
    first = runs.get("proposed") or next(iter(runs.values()), None)
    if first is not None:
        t = np.asarray(first.t, dtype=float)
        s = _stride(t.size)
        centre = 0.5 * (np.asarray(first.e1_upper, dtype=float)
                        + np.asarray(first.e1_lower, dtype=float))
        ax.plot(_down(t, s), np.abs(_down(centre, s)), color="tab:red", lw=0.9, ls="--",
                label=r"funnel centre $(\bar e_{1r} - \bar e_{1l})/2$")
        if dt is not None:
            ax.plot(_down(t, s), 0.5 * dt * np.abs(_down(first.u, s)), color="k", lw=0.9,
                    ls=":", label=rf"$|u|\,\Delta t/2$ ($\Delta t$ = {dt * 1e3:g} ms)")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$e_1$ [m] (log)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f"$e_1$ on a log scale {title}".strip(), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


#: Base names of the figures written by :func:`plot_paper_figures`, in order.
PAPER_FIGURES: tuple[str, ...] = (
    "fig1_trajectory", "fig2_errors", "fig3_eta", "fig4_distances", "fig5_cbf", "e1_decay",
)


def plot_paper_figures(
    runs: dict[str, Any],
    scenario: Scenario,
    out_dir: PathLike,
    suffix: str,
    title: str = "",
    dt: float | None = None,
) -> list[Path]:
    """Figs. 1-5 (and the log-scale e1 figure) as ``<name><suffix>.png`` in out_dir."""
    out = Path(out_dir)
    return [
        plot_fig1_trajectory(runs, scenario, out / f"fig1_trajectory{suffix}.png", title=title),
        plot_fig2_errors(runs, out / f"fig2_errors{suffix}.png", title=title),
        plot_fig3_eta(runs, out / f"fig3_eta{suffix}.png", title=title),
        plot_fig4_distances(runs, out / f"fig4_distances{suffix}.png", scenario.safe_radii(),
                            title=title),
        plot_fig5_cbf(runs, out / f"fig5_cbf{suffix}.png", title=title),
        plot_e1_decay(runs, out / f"e1_decay{suffix}.png", dt, title=title),
    ]
