"""Shared fixtures for the safetrack Python tests: the paper scenario and one that completes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
import safetrack as st


@dataclass
class Scenario:
    """Inputs of one closed-loop run (simulate() or a Python loop over Controller.step)."""

    params: st.ControllerParams
    reference: st.Trajectory
    obstacles: list[st.Obstacle]
    initial_pose: list[float]
    t_final: float
    dt: float = 1e-3
    options: dict = field(default_factory=dict)

    def simulate(self, **overrides: object) -> st.SimulationResult:
        kwargs = {"t_final": self.t_final, "dt": self.dt, **self.options, **overrides}
        return st.simulate(self.params, self.reference, self.obstacles, self.initial_pose, **kwargs)


def paper_obstacles() -> list[st.Obstacle]:
    """The paper's three obstacles (section A): two static, one moving towards the robot."""
    return [
        st.Obstacle([40.0, 5.0], radius=1.5, margin=2.5),
        st.Obstacle([70.0, -10.0], radius=1.5, margin=2.5),
        st.Obstacle([170.0, 0.0], velocity=[-0.2, 0.0], radius=1.5, margin=2.5),
    ]


@pytest.fixture(scope="session")
def paper_scenario() -> Scenario:
    return Scenario(
        params=st.ControllerParams(),
        reference=st.Trajectory(st.Sinusoid()),
        obstacles=paper_obstacles(),
        initial_pose=[-10.0, -8.0, math.pi / 2],
        t_final=300.0,
    )


@pytest.fixture(scope="session")
def paper_result(paper_scenario: Scenario) -> st.SimulationResult:
    return paper_scenario.simulate()


@pytest.fixture(scope="session")
def completing_scenario() -> Scenario:
    """A straight-line reference with an obstacle 1.65 m beside the path: the CBF filter is
    active for a few seconds while the robot passes it, and the run completes (no guarantee is
    lost). perf_1 uses delta_r = 1, delta_l = 0.2 so that the funnel centre of e1 stays away
    from e1 = 0, where phi_d is singular."""
    return Scenario(
        params=st.ControllerParams(perf_1=st.PerformanceParams(13.0, 0.5, 0.2, 1.0, 0.2)),
        reference=st.Trajectory(st.Line([0.0, 0.0], [0.5, 0.0])),
        obstacles=[st.Obstacle([30.0, 1.65], radius=1.0, margin=0.5)],
        initial_pose=[-10.0, -8.0, math.pi / 2],
        t_final=120.0,
    )


@pytest.fixture(scope="session")
def completing_result(completing_scenario: Scenario) -> st.SimulationResult:
    return completing_scenario.simulate()
