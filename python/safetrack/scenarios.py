"""Simulation scenarios: the paper's section A example and helpers to inspect them.

A :class:`Scenario` bundles everything :func:`safetrack.simulate` needs (parameters, reference,
obstacles, initial pose, time span and step). :func:`paper_scenario` is section A of the paper
with every number set explicitly (they equal the C++ defaults of ``ControllerParams``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Union

import numpy as np

from ._core import (
    Circle,
    ControllerParams,
    Lemniscate,
    Line,
    Method,
    Obstacle,
    PerformanceParams,
    SampledTrajectory,
    Sinusoid,
)

#: Any reference trajectory accepted by ``simulate``.
Reference = Union[Sinusoid, Line, Circle, Lemniscate, SampledTrajectory]

#: The controller variants of the paper's comparison, by name.
METHOD_NAMES: tuple[str, ...] = ("proposed", "inflexible", "no_filter")


@dataclass
class Scenario:
    """One closed-loop simulation set-up.

    Obstacle ``position`` is the centre at t = 0; a moving obstacle's centre at time t is
    ``position + velocity * t`` (the convention of ``simulate``).
    """

    name: str
    params: ControllerParams
    reference: Reference
    obstacles: list[Obstacle] = field(default_factory=list)
    initial_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t0: float = 0.0
    t_final: float = 300.0
    dt: float = 1e-3
    description: str = ""

    def __post_init__(self) -> None:
        pose = np.asarray(self.initial_pose, dtype=float)
        if pose.shape != (3,):
            raise ValueError(
                f"initial_pose must have shape (3,) = (x, y, phi), got shape {pose.shape}"
            )
        self.initial_pose = pose
        self.obstacles = list(self.obstacles)

    def safe_radii(self) -> list[float]:
        """R_o + rho_o of each obstacle [m]."""
        return [float(o.radius + o.margin) for o in self.obstacles]


def method_from_name(method: str | Method) -> Method:
    """``Method`` from its name ("proposed", "inflexible", "no_filter") or a ``Method``."""
    if isinstance(method, Method):
        return method
    if not isinstance(method, str) or method not in METHOD_NAMES:
        raise ValueError(
            f"method = {method!r} is unknown; allowed: {', '.join(METHOD_NAMES)}"
        )
    return getattr(Method, method)


def paper_params(method: str | Method = "proposed") -> ControllerParams:
    """Section A parameters of the paper (iota = 4 and mu_2 = 0.2 fixed by the reproduction)."""
    return ControllerParams(
        perf_1=PerformanceParams(rho_0=13.0, rho_inf=0.5, mu=0.2, delta_r=0.6, delta_l=0.6),
        perf_2=PerformanceParams(rho_0=1.0, rho_inf=0.1, mu=0.2, delta_r=0.6, delta_l=0.6),
        kappa_1=0.5,
        kappa_2=1.0,
        l_1=0.2,
        l_2=2.0,
        alpha=0.5,
        iota=4.0,
        method=method_from_name(method),
    )


def paper_obstacles() -> list[Obstacle]:
    """p1 = (40, 5), p2 = (70, -10) static; p3(t) = (170 - 0.2 t, 0); R_o = 1.5, rho_o = 2.5."""
    common = {"radius": 1.5, "margin": 2.5, "beta": 1.0}
    return [
        Obstacle(position=(40.0, 5.0), velocity=(0.0, 0.0), **common),
        Obstacle(position=(70.0, -10.0), velocity=(0.0, 0.0), **common),
        Obstacle(position=(170.0, 0.0), velocity=(-0.2, 0.0), **common),
    ]


def paper_scenario(method: str | Method = "proposed") -> Scenario:
    """Section A of the paper: p_d = (0.5 t, -10 sin(0.05 t)), start (-10, -8, pi/2), 300 s."""
    m = method_from_name(method)
    return Scenario(
        name="paper",
        params=paper_params(m),
        reference=Sinusoid(vx=0.5, amplitude=-10.0, omega=0.05, x0=0.0, y0=0.0),
        obstacles=paper_obstacles(),
        initial_pose=np.array([-10.0, -8.0, 0.5 * math.pi]),
        t0=0.0,
        t_final=300.0,
        dt=1e-3,
        description=(
            "Paper section A: sinusoidal reference, two static obstacles and one moving at "
            f"(-0.2, 0) m/s, R_o = 1.5 m, rho_o = 2.5 m; method {m.name}"
        ),
    )


#: Scenario factories by name (each takes the method).
SCENARIOS: dict[str, Callable[..., Scenario]] = {"paper": paper_scenario}


def get_scenario(name: str, method: str | Method = "proposed") -> Scenario:
    """The scenario called ``name`` for ``method``; ValueError for an unknown name."""
    try:
        factory = SCENARIOS[name]
    except KeyError:
        raise ValueError(
            f"scenario = {name!r} is unknown; allowed: {', '.join(sorted(SCENARIOS))}"
        ) from None
    return factory(method)


def obstacle_centres(obstacle: Obstacle, times: np.ndarray) -> np.ndarray:
    """Centre of a constant-velocity obstacle at each time, shape (N, 2)."""
    ts = np.asarray(times, dtype=float).reshape(-1)
    p = np.asarray(obstacle.position, dtype=float).reshape(2)
    v = np.asarray(obstacle.velocity, dtype=float).reshape(2)
    return p[None, :] + ts[:, None] * v[None, :]


def closest_approach(
    reference: Reference,
    obstacle: Obstacle,
    t0: float,
    t_final: float,
    n: int = 30001,
) -> tuple[float, float]:
    """(distance, time) of the closest approach of the reference to the obstacle centre.

    The reference and the (possibly moving) centre are sampled at ``n`` uniform times on
    [t0, t_final] and the minimum is refined by a parabola through its neighbours.
    """
    if not (math.isfinite(t0) and math.isfinite(t_final) and t_final > t0):
        raise ValueError(f"need finite t0 < t_final, got t0 = {t0}, t_final = {t_final}")
    if n < 3:
        raise ValueError(f"n = {n} is out of range; allowed: [3, inf)")
    ts = np.linspace(t0, t_final, int(n))
    positions, _ = reference.sample_many(ts)
    d = np.linalg.norm(np.asarray(positions) - obstacle_centres(obstacle, ts), axis=1)
    k = int(np.argmin(d))
    best_d, best_t = float(d[k]), float(ts[k])
    if 0 < k < len(ts) - 1:
        # Squared distance is smooth: refine with a parabola through the three samples.
        d2 = d[k - 1 : k + 2] ** 2
        denom = d2[0] - 2.0 * d2[1] + d2[2]
        if denom > 0.0:
            h = ts[1] - ts[0]
            off = 0.5 * h * (d2[0] - d2[2]) / denom
            t_ref = float(ts[k] + off)
            p_ref, _ = reference.sample(t_ref)
            c_ref = obstacle_centres(obstacle, np.array([t_ref]))[0]
            d_ref = float(np.linalg.norm(np.asarray(p_ref, dtype=float) - c_ref))
            if d_ref <= best_d:
                best_d, best_t = d_ref, t_ref
    return best_d, best_t


def closest_approaches(scenario: Scenario, n: int = 30001) -> list[tuple[float, float]]:
    """:func:`closest_approach` for every obstacle of the scenario over [t0, t_final]."""
    return [
        closest_approach(scenario.reference, o, scenario.t0, scenario.t_final, n)
        for o in scenario.obstacles
    ]
