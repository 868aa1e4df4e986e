"""Figures of an LCM log of a safetrack-bridge run (``safetrack plot-log``, ``safetrack hil``).

:func:`plot_log` writes the figures of a run -- the same for a simulated arena and for a real
robot: ``trajectory.png`` (robot path, reference, obstacles), ``errors.png`` (e1, e2 with their
flexible and inflexible bounds), ``h.png`` (the CBF h_o and the distances), ``wheel_speeds.png``
and ``latency.png`` (the bridge's pose receipt -> command publication, and pose -> command as seen
by the logger when the log has both). The log is read by :mod:`safetrack.lab.lcmlog`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..lab.lcmlog import (
    LcmLog,
    PathLike,
    controller_time_of,
    logged_latency_us,
    read_log,
    robot_body_name,
    robot_track,
)


def _save(fig: Any, path: Path) -> Path:
    from ._figure import save_figure

    return save_figure(fig, path, dpi=110)


def _safe_radii(scenario: Any) -> list[float]:
    return [float(o.radius + o.margin) for o in scenario.obstacles] if scenario is not None else []


def _obstacle_label(scenario: Any, k: int) -> str:
    if scenario is not None and k < len(scenario.obstacle_names) and scenario.obstacle_names[k]:
        return str(scenario.obstacle_names[k])
    return f"obstacle {k}"


def plot_trajectory(log: LcmLog, path: Path, scenario: Any = None,
                    robot: str | None = None) -> Path:
    from matplotlib.patches import Circle

    from ._figure import new_figure

    fig, ax = new_figure(figsize=(6.5, 6.5))
    utime, pose, source = robot_track(log, robot)
    if pose.size:
        ax.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=1.4, label=f"robot ({source})")
        ax.plot(pose[0, 0], pose[0, 1], "o", color="tab:blue", ms=4)
    s = log.status
    if source != "status" and s is not None and np.any(s.control) and log.mocap is not None:
        ax.plot(s.pose[s.control, 0], s.pose[s.control, 1], color="tab:cyan", lw=0.6, ls=":",
                label="pose used by the bridge")
    if s is not None and np.any(s.control):
        ref = s.p_d[s.control]
        ax.plot(ref[:, 0], ref[:, 1], color="k", lw=1.0, ls="--", label="reference")
    colours = ("tab:red", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
    drawn: set[str] = set()
    if scenario is not None:
        t_end = float(s.t[s.control][-1]) if s is not None and np.any(s.control) else float(
            scenario.t_final)
        t_ = np.linspace(float(scenario.t0), t_end, 6)
        for k, ob in enumerate(scenario.obstacles):
            col = colours[k % len(colours)]
            moving = bool(np.any(np.asarray(ob.velocity) != 0))
            for j, tt in enumerate(t_ if moving else t_[:1]):
                c = np.asarray(ob.position_at(float(tt)), dtype=float)
                a = 0.25 if moving and j < len(t_) - 1 else 0.5
                ax.add_patch(Circle((c[0], c[1]), float(ob.radius), color=col, alpha=a,
                                    label=_obstacle_label(scenario, k) if j == 0 else None))
                ax.add_patch(Circle((c[0], c[1]), float(ob.radius + ob.margin), fill=False,
                                    ls="--", color=col, lw=0.8))
            name = scenario.obstacle_names[k] if k < len(scenario.obstacle_names) else None
            if name:
                drawn.add(str(name))
    for mc in (log.truth, log.mocap):
        if mc is None:
            continue
        skip = robot_body_name(mc, robot)
        for j, (name, tr) in enumerate(sorted(mc.bodies.items())):
            if name in drawn or name == skip:
                continue
            ok = tr.valid
            if np.any(ok):
                ax.plot(tr.position[ok, 0], tr.position[ok, 1], ".", ms=2,
                        color=colours[(j + 3) % len(colours)], label=f"body {name}")
            drawn.add(name)
    for ob_set in log.obstacle_sets[-1:]:
        for o in ob_set.obstacles:
            ax.add_patch(Circle((o.position[0], o.position[1]), o.radius, color="grey", alpha=0.4))
            ax.add_patch(Circle((o.position[0], o.position[1]), o.radius + o.margin, fill=False,
                                ls="--", color="grey", lw=0.8))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Trajectory")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def plot_errors(log: LcmLog, path: Path) -> Path:
    from ._figure import new_figure

    fig, axes = new_figure(2, 1, figsize=(8, 6), sharex=True)
    s = log.status
    labels = (("e1 [m]", "e_1"), ("e2 [rad]", "e_2"))
    if s is not None and np.any(s.control):
        c = s.control
        t = s.t[c]
        for i, ax in enumerate(axes):
            e = f"e{i + 1}"
            ax.plot(t, getattr(s, e)[c], color="tab:blue", lw=1.2, label=f"${labels[i][1]}$")
            ax.plot(t, getattr(s, f"{e}_upper")[c], color="tab:red", lw=1.0,
                    label="flexible bounds")
            ax.plot(t, getattr(s, f"{e}_lower")[c], color="tab:red", lw=1.0)
            ax.plot(t, getattr(s, f"{e}_upper_inflexible")[c], color="grey", lw=0.8, ls="--",
                    label="inflexible bounds")
            ax.plot(t, getattr(s, f"{e}_lower_inflexible")[c], color="grey", lw=0.8, ls="--")
            ax.set_ylabel(labels[i][0])
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("controller time t [s]")
    axes[0].set_title("Tracking errors and their bounds")
    return _save(fig, path)


def plot_h(log: LcmLog, path: Path, scenario: Any = None) -> Path:
    from ._figure import new_figure

    fig, axes = new_figure(2, 1, figsize=(8, 6), sharex=True)
    s = log.status
    radii = _safe_radii(scenario)
    if s is not None and np.any(s.control) and s.h.size:
        c = s.control
        t = s.t[c]
        for k in range(s.h.shape[1]):
            label = _obstacle_label(scenario, k)
            axes[0].plot(t, s.h[c, k], lw=1.1, label=label)
            axes[1].plot(t, s.distance[c, k], lw=1.1, label=label)
            if k < len(radii):
                axes[1].axhline(radii[k], color=axes[1].lines[-1].get_color(), ls="--", lw=0.8)
        axes[0].axhline(0.0, color="k", lw=0.8)
        axes[0].legend(loc="best", fontsize=8)
    axes[0].set_ylabel("$h_o$ [m$^2$]")
    axes[0].set_title("CBF h and obstacle distances" + (" (dashed: R_o + rho_o)" if radii else ""))
    axes[1].set_ylabel("distance [m]")
    axes[1].set_xlabel("controller time t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def _command_time(log: LcmLog) -> tuple[np.ndarray, str]:
    cm = log.commands
    assert cm is not None
    t = controller_time_of(log, cm.utime)
    if t is not None:
        started = cm.utime > 0
        t = np.where(started, t, np.nan)
        return t, "controller time t [s]"
    return log.log_time(cm.log_utime), "log time [s]"


def plot_wheel_speeds(log: LcmLog, path: Path) -> Path:
    from ._figure import new_figure

    fig, axes = new_figure(2, 1, figsize=(8, 6), sharex=True)
    cm = log.commands
    xlabel = "t [s]"
    if cm is not None and len(cm):
        t, xlabel = _command_time(log)
        n = cm.wheel_speed.shape[1]
        names = ("FL", "FR", "RL", "RR") if n == 4 else ("left", "right") if n == 2 else tuple(
            str(i) for i in range(n))
        for i in range(n):
            axes[0].plot(t, cm.wheel_speed[:, i], lw=0.9, label=names[i])
        axes[0].legend(loc="upper right", fontsize=8, ncol=n)
        axes[1].plot(t, cm.u, lw=1.0, label="u [m/s]")
        axes[1].plot(t, cm.w, lw=1.0, label="w [rad/s]")
        axes[1].legend(loc="upper right", fontsize=8)
    axes[0].set_ylabel("wheel speed [rad/s]")
    axes[0].set_title("Wheel commands")
    axes[1].set_ylabel("body command")
    axes[1].set_xlabel(xlabel)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_latency(log: LcmLog, path: Path, extra_us: np.ndarray | None = None,
                 extra_label: str = "") -> Path:
    from ._figure import new_figure

    series: list[tuple[str, np.ndarray]] = []
    s = log.status
    if s is not None and len(s):
        lat = s.latency_us[s.latency_us >= 0].astype(float)
        if lat.size:
            series.append(("bridge: pose receipt -> command published", lat))
    logged = logged_latency_us(log)
    if logged.size:
        series.append(("logger: pose -> command", logged))
    if extra_us is not None and np.asarray(extra_us).size:
        series.append((extra_label or "extra", np.asarray(extra_us, dtype=float)))
    fig, axes = new_figure(max(1, len(series)), 1, figsize=(8, 2.4 * max(1, len(series))),
                             squeeze=False)
    for ax, (label, a) in zip(axes[:, 0], series):
        a = a[np.isfinite(a)]
        hi = float(np.percentile(a, 99.9)) if a.size else 1.0
        bins = np.linspace(0.0, max(hi, 1.0) * 1.05, 60)
        ax.hist(np.clip(a, 0, bins[-1]), bins=bins, color="tab:blue", alpha=0.8)
        med, p99 = float(np.median(a)), float(np.percentile(a, 99))
        ax.axvline(med, color="k", lw=1.0, label=f"median {med:.0f} us")
        ax.axvline(p99, color="tab:red", lw=1.0, ls="--", label=f"p99 {p99:.0f} us")
        ax.set_title(f"{label} (n = {a.size})", fontsize=9)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("latency [us]")
    fig.tight_layout()
    return _save(fig, path)


#: File names of the figures of :func:`plot_log`, in order.
FIGURES: tuple[str, ...] = ("trajectory.png", "errors.png", "h.png", "wheel_speeds.png",
                            "latency.png")


def plot_log(log: LcmLog | PathLike, out_dir: PathLike, scenario: Any = None,
             robot: str | None = None, extra_latency_us: np.ndarray | None = None,
             extra_latency_label: str = "") -> list[Path]:
    """Write the figures of :data:`FIGURES` into out_dir; returns their paths. ``scenario``
    (optional) draws the obstacles and their safe radii; ``robot`` is the robot's body name."""
    data = log if isinstance(log, LcmLog) else read_log(log)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectory(data, out / FIGURES[0], scenario, robot),
        plot_errors(data, out / FIGURES[1]),
        plot_h(data, out / FIGURES[2], scenario),
        plot_wheel_speeds(data, out / FIGURES[3]),
        plot_latency(data, out / FIGURES[4], extra_latency_us, extra_latency_label),
    ]
