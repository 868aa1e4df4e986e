"""safetrack: safety-critical, performance-guaranteed trajectory tracking for unicycle robots.

Flexible performance funnels (eqs. 3-7), the position-heading control barrier function (9)-(10)
and the closed-form filter of QP (11), implemented in a header-only C++17 library; this package
re-exports its pybind11 bindings (``safetrack._core``). Units: metres, seconds, radians.
"""

from __future__ import annotations

import enum

from . import _core
from ._core import (
    AuxiliaryGains,
    CbfRow,
    Circle,
    Command,
    Controller,
    ControllerParams,
    Diagnostics,
    DifferentialWheels,
    FilterResult,
    InflexibleBounds,
    Integrator,
    JointCbfRow,
    JointFilter,
    JointFilterConfig,
    JointFilterResult,
    JointRowState,
    Lemniscate,
    Line,
    MecanumWheels,
    Method,
    Obstacle,
    PerformanceParams,
    ResetReport,
    SampledTrajectory,
    SensorModel,
    SensorParams,
    SimulationResult,
    Sinusoid,
    SurgeLaw,
    TauCombination,
    TrackingErrors,
    Trajectory,
    Transformed,
    WheelCommand,
    auxiliary_gains,
    cbf_h_dot,
    cbf_joint_h_dot,
    cbf_joint_row,
    cbf_joint_rows,
    cbf_row,
    e1_dot,
    eta_rate,
    eta_step_exact,
    filter_angular_speed,
    guidance_feedback,
    inflexible_bounds,
    initial_sign,
    integrate_exact,
    integrate_rk4,
    performance_rho,
    phi_d_dot,
    proximity_tau,
    reference_radial_speed,
    simulate,
    status,
    tracking_errors,
    transform_error,
    unicycle_derivative,
    wrap_angle,
)
from .funnels import admissible_rho_0, fit_initial_funnels
from .scenarios import Scenario, ScenarioError, list_scenarios, load_scenario

__version__: str = _core.__version__


def __getattr__(name: str) -> object:
    # The continuous-time model imports scipy: loaded on first use only.
    if name in ("simulate_continuous", "ContinuousResult"):
        from . import continuous

        return getattr(continuous, name)
    if name == "plotting":  # matplotlib is imported only when plotting is used
        import importlib

        return importlib.import_module(".plotting", __name__)
    raise AttributeError(f"module 'safetrack' has no attribute {name!r}")


#: Status bits of Command.status / SimulationResult.status (safetrack.status) as an IntFlag,
#: generated from the C++ list (status.hpp); zero_command and guarantee_lost are its multi-bit
#: groups.
Status = enum.IntFlag(  # type: ignore[misc]
    "Status",
    {"ok": status.ok, **status.bits,
     **{k: v for k, v in status.groups.items() if k != "all_bits"}},
    module=__name__,
)


__all__ = [
    "AuxiliaryGains",
    "CbfRow",
    "Circle",
    "Command",
    "Controller",
    "ContinuousResult",
    "ControllerParams",
    "Diagnostics",
    "DifferentialWheels",
    "FilterResult",
    "InflexibleBounds",
    "Integrator",
    "Lemniscate",
    "Line",
    "MecanumWheels",
    "Method",
    "Obstacle",
    "PerformanceParams",
    "ResetReport",
    "SampledTrajectory",
    "Scenario",
    "ScenarioError",
    "SensorModel",
    "SensorParams",
    "SimulationResult",
    "Sinusoid",
    "Status",
    "SurgeLaw",
    "TauCombination",
    "TrackingErrors",
    "Trajectory",
    "Transformed",
    "WheelCommand",
    "__version__",
    "admissible_rho_0",
    "auxiliary_gains",
    "cbf_h_dot",
    "cbf_row",
    "e1_dot",
    "eta_rate",
    "eta_step_exact",
    "filter_angular_speed",
    "fit_initial_funnels",
    "guidance_feedback",
    "inflexible_bounds",
    "initial_sign",
    "integrate_exact",
    "integrate_rk4",
    "list_scenarios",
    "load_scenario",
    "performance_rho",
    "plotting",
    "phi_d_dot",
    "proximity_tau",
    "reference_radial_speed",
    "simulate",
    "simulate_continuous",
    "status",
    "tracking_errors",
    "transform_error",
    "unicycle_derivative",
    "wrap_angle",
]
__all__ += [  # the joint (u, w) filter, docs/safe_law.md
    "JointCbfRow",
    "JointFilter",
    "JointFilterConfig",
    "JointFilterResult",
    "JointRowState",
    "cbf_joint_h_dot",
    "cbf_joint_row",
    "cbf_joint_rows",
]


def __dir__() -> list[str]:
    return sorted(__all__)
