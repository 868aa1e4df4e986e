# Type stub of the extension module safetrack._core. Generated with pybind11-stubgen and
# merged into one file (the `status` submodule is typed as a class namespace: use it as
# safetrack.status.<name> or `from safetrack._core import status`). Regenerate with:
#   pybind11-stubgen safetrack._core -o OUT \
#     --enum-class-locations "Method|SurgeLaw|TauCombination|Integrator:safetrack._core" \
#     --print-safe-value-reprs "PerformanceParams\(.*\)"
# then merge OUT/safetrack/_core/{__init__,status}.pyi the same way and run ruff format.
# ruff: noqa: E501, B008
"""
safetrack._core: safety-critical, performance-guaranteed trajectory tracking for unicycle robots (flexible performance funnels, auxiliary system, position-heading CBF, analytic filter). Units: metres, seconds, radians. Equation numbers refer to the paper.
"""

from __future__ import annotations

import collections.abc
import typing

import numpy
import numpy.typing

__all__: list[str] = [
    "AuxiliaryGains",
    "CbfRow",
    "Circle",
    "Command",
    "Controller",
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
    "SimulationResult",
    "Sinusoid",
    "SurgeLaw",
    "TauCombination",
    "TrackingErrors",
    "Trajectory",
    "Transformed",
    "WheelCommand",
    "auxiliary_gains",
    "cbf_h_dot",
    "cbf_row",
    "e1_dot",
    "eta_rate",
    "eta_step_exact",
    "filter_angular_speed",
    "guidance_feedback",
    "inflexible_bounds",
    "initial_sign",
    "integrate_exact",
    "integrate_rk4",
    "performance_rho",
    "phi_d_dot",
    "proximity_tau",
    "reference_radial_speed",
    "simulate",
    "status",
    "tracking_errors",
    "transform_error",
    "unicycle_derivative",
    "wrap_angle",
]

class status:
    """
    Status bits returned with every Command (status.hpp); several may be set at once. safetrack.Status is the same set as an enum.IntFlag.
    """

    all_bits: typing.ClassVar[int]  # = 2047
    bits: typing.ClassVar[dict[str, int]]
    bound_violation: typing.ClassVar[int]  # = 32
    e1_floor: typing.ClassVar[int]  # = 8
    e2_singular: typing.ClassVar[int]  # = 16
    filter_active: typing.ClassVar[int]  # = 512
    filter_infeasible: typing.ClassVar[int]  # = 64
    guarantee_lost: typing.ClassVar[int]  # = 1151
    invalid_input: typing.ClassVar[int]  # = 1
    not_reset: typing.ClassVar[int]  # = 2
    numerical_failure: typing.ClassVar[int]  # = 1024
    ok: typing.ClassVar[int]  # = 0
    too_many_obstacles: typing.ClassVar[int]  # = 4
    u_saturated: typing.ClassVar[int]  # = 128
    w_saturated: typing.ClassVar[int]  # = 256
    zero_command: typing.ClassVar[int]  # = 1031
    @staticmethod
    def bit_name(bit: typing.SupportsInt | typing.SupportsIndex) -> str:
        """
        Name of a single status bit ('unknown' for anything else).
        """
    @staticmethod
    def to_string(bits: typing.SupportsInt | typing.SupportsIndex) -> str:
        """
        'ok' or the names of the set bits joined by '|', e.g. 'bound_violation|u_saturated'.
        """

class Method:
    """
    Which controller of the paper's comparison.

    Members:

      proposed : flexible bounds (eta from eq. 7) + CBF filter (11): the paper's method

      inflexible : eta = 0 (standard PPC, the paper's comparison [9]) + CBF filter

      no_filter : flexible bounds, w = w* (no CBF): the paper's Fig. 4(b)
    """

    __members__: typing.ClassVar[dict[str, Method]]
    inflexible: typing.ClassVar[Method]
    no_filter: typing.ClassVar[Method]
    proposed: typing.ClassVar[Method]
    @typing.overload
    def __eq__(self, other: Method) -> bool: ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool: ...
    def __getstate__(self) -> int: ...
    def __hash__(self) -> int: ...
    def __index__(self) -> int: ...
    @typing.overload
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @typing.overload
    def __init__(self, name: str) -> None:
        """
        Construct from the name of a value (ValueError for unknown names).
        """
    def __int__(self) -> int: ...
    @typing.overload
    def __ne__(self, other: Method) -> bool: ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __str__(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class SurgeLaw:
    """
    Form of u* in eq. (8).

    Members:

      exact : u* = A / cos(e2), exact while |e2| < pi/2

      previous_u : u* = A + 2 u_prev sin^2(e2 / 2), the printed form with the last u
    """

    __members__: typing.ClassVar[dict[str, SurgeLaw]]
    exact: typing.ClassVar[SurgeLaw]
    previous_u: typing.ClassVar[SurgeLaw]
    @typing.overload
    def __eq__(self, other: SurgeLaw) -> bool: ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool: ...
    def __getstate__(self) -> int: ...
    def __hash__(self) -> int: ...
    def __index__(self) -> int: ...
    @typing.overload
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @typing.overload
    def __init__(self, name: str) -> None:
        """
        Construct from the name of a value (ValueError for unknown names).
        """
    def __int__(self) -> int: ...
    @typing.overload
    def __ne__(self, other: SurgeLaw) -> bool: ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __str__(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class TauCombination:
    """
    How the eq. (7) inputs of several obstacles are combined into tau.

    Members:

      sum : tau = sum of the per-obstacle inputs

      max : tau = max of the per-obstacle inputs
    """

    __members__: typing.ClassVar[dict[str, TauCombination]]
    max: typing.ClassVar[TauCombination]
    sum: typing.ClassVar[TauCombination]
    @typing.overload
    def __eq__(self, other: TauCombination) -> bool: ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool: ...
    def __getstate__(self) -> int: ...
    def __hash__(self) -> int: ...
    def __index__(self) -> int: ...
    @typing.overload
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @typing.overload
    def __init__(self, name: str) -> None:
        """
        Construct from the name of a value (ValueError for unknown names).
        """
    def __int__(self) -> int: ...
    @typing.overload
    def __ne__(self, other: TauCombination) -> bool: ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __str__(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class Integrator:
    """
    Plant integration of eq. (1) over one zero-order hold in simulate().

    Members:

      rk4 : classical 4th-order Runge-Kutta

      exact : exact circular arc for constant (u, w)
    """

    __members__: typing.ClassVar[dict[str, Integrator]]
    exact: typing.ClassVar[Integrator]
    rk4: typing.ClassVar[Integrator]
    @typing.overload
    def __eq__(self, other: Integrator) -> bool: ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool: ...
    def __getstate__(self) -> int: ...
    def __hash__(self) -> int: ...
    def __index__(self) -> int: ...
    @typing.overload
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @typing.overload
    def __init__(self, name: str) -> None:
        """
        Construct from the name of a value (ValueError for unknown names).
        """
    def __int__(self) -> int: ...
    @typing.overload
    def __ne__(self, other: Integrator) -> bool: ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool: ...
    def __repr__(self) -> str: ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    def __str__(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def value(self) -> int: ...

class PerformanceParams:
    """
    Parameters of one error's performance function, eq. (3):
      rho(t) = (rho_0 - rho_inf) exp(-mu (t - t0)) + rho_inf,
      e_r = (delta_r + s) rho - rho_inf s,  e_l = (delta_l - s) rho + rho_inf s,
    with s = sign(e(t0)). Plain struct: validated by ControllerParams.validate() / Controller.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> PerformanceParams: ...
    def __deepcopy__(self, memo: dict) -> PerformanceParams: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        rho_0: typing.SupportsFloat | typing.SupportsIndex = 1.0,
        rho_inf: typing.SupportsFloat | typing.SupportsIndex = 0.1,
        mu: typing.SupportsFloat | typing.SupportsIndex = 0.2,
        delta_r: typing.SupportsFloat | typing.SupportsIndex = 0.6,
        delta_l: typing.SupportsFloat | typing.SupportsIndex = 0.6,
    ) -> None:
        """
        Create performance parameters (not validated here).
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def delta_l(self) -> float:
        """
        delta_l in [0, 1] (lower side)
        """
    @delta_l.setter
    def delta_l(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def delta_r(self) -> float:
        """
        delta_r in [0, 1] (upper side)
        """
    @delta_r.setter
    def delta_r(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def mu(self) -> float:
        """
        decay rate mu [1/s], > 0
        """
    @mu.setter
    def mu(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def rho_0(self) -> float:
        """
        rho(t0) [m or rad], > rho_inf
        """
    @rho_0.setter
    def rho_0(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def rho_inf(self) -> float:
        """
        lim rho(t) [m or rad], >= 0
        """
    @rho_inf.setter
    def rho_inf(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class ControllerParams:
    """
    Controller parameters (defaults: the paper's section A values). Plain struct: constructing does not validate; validate() or Controller(params) raise ValueError naming the parameter, its value and the allowed range. Enum fields also accept their names.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> ControllerParams: ...
    def __deepcopy__(self, memo: dict) -> ControllerParams: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
        typing.Any,
    ]: ...
    def __init__(
        self,
        *,
        perf_1: PerformanceParams = PerformanceParams(
            rho_0=13.0, rho_inf=0.5, mu=0.2, delta_r=0.6, delta_l=0.6
        ),
        perf_2: PerformanceParams = PerformanceParams(
            rho_0=1.0, rho_inf=0.1, mu=0.2, delta_r=0.6, delta_l=0.6
        ),
        kappa_1: typing.SupportsFloat | typing.SupportsIndex = 0.5,
        kappa_2: typing.SupportsFloat | typing.SupportsIndex = 1.0,
        l_1: typing.SupportsFloat | typing.SupportsIndex = 0.2,
        l_2: typing.SupportsFloat | typing.SupportsIndex = 2.0,
        iota: typing.SupportsFloat | typing.SupportsIndex = 4.0,
        tau_combination: TauCombination | str = TauCombination.sum,
        tau_scale: numpy.typing.ArrayLike = (1.0, 1.0, 1.0, 1.0),
        tau_max: typing.SupportsFloat | typing.SupportsIndex = 1000000.0,
        alpha: typing.SupportsFloat | typing.SupportsIndex = 0.5,
        surge_law: SurgeLaw | str = SurgeLaw.exact,
        method: Method | str = Method.proposed,
        u_max: typing.SupportsFloat | typing.SupportsIndex = ...,
        w_max: typing.SupportsFloat | typing.SupportsIndex = ...,
        e1_min: typing.SupportsFloat | typing.SupportsIndex = 1e-06,
        cos_e2_min: typing.SupportsFloat | typing.SupportsIndex = 0.001,
        q_max: typing.SupportsFloat | typing.SupportsIndex = 0.999999999,
        max_obstacles: typing.SupportsInt | typing.SupportsIndex = 128,
    ) -> None:
        """
        Create parameters; every field is a keyword argument with the C++ default (not validated here).
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def copy(self) -> ControllerParams:
        """
        A copy.
        """
    def replace(self, **kwargs: typing.Any) -> ControllerParams:
        """
        A copy with the given fields changed, e.g. p.replace(alpha=1.0, method='inflexible').
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first invalid parameter, its value and the allowed range.
        """
    @property
    def alpha(self) -> float:
        """
        class-K gain, alpha(h) = alpha h in (10) [1/s], > 0
        """
    @alpha.setter
    def alpha(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def cos_e2_min(self) -> float:
        """
        floor on cos(e2) in u* = A / cos(e2), in (0, 1)
        """
    @cos_e2_min.setter
    def cos_e2_min(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e1_min(self) -> float:
        """
        e1 floor for phi_d, phi_d' [m], > 0
        """
    @e1_min.setter
    def e1_min(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def iota(self) -> float:
        """
        iota of eq. (7): tau > 0 while d_o < iota R_o; > 1
        """
    @iota.setter
    def iota(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def kappa_1(self) -> float:
        """
        kappa_1 of eq. (7) [1/s], > 0
        """
    @kappa_1.setter
    def kappa_1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def kappa_2(self) -> float:
        """
        kappa_2 of eq. (7) [1/s], > 0
        """
    @kappa_2.setter
    def kappa_2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def l_1(self) -> float:
        """
        L_1 of eq. (8) [1/s], > 0
        """
    @l_1.setter
    def l_1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def l_2(self) -> float:
        """
        L_2 of eq. (8) [1/s], > 0
        """
    @l_2.setter
    def l_2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_obstacles(self) -> int:
        """
        capacity preallocated for step(), in [1, 1e6]
        """
    @max_obstacles.setter
    def max_obstacles(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def method(self) -> Method:
        """
        which controller (Method or its name)
        """
    @method.setter
    def method(self, arg1: Method | str) -> None: ...
    @property
    def perf_1(self) -> PerformanceParams:
        """
        Performance function of e1, eq. (3) [m]: rho_0 = 13, rho_inf = 0.5, mu = 0.2, delta = 0.6
        """
    @perf_1.setter
    def perf_1(self, arg0: PerformanceParams) -> None: ...
    @property
    def perf_2(self) -> PerformanceParams:
        """
        Performance function of e2, eq. (3) [rad]: rho_0 = 1, rho_inf = 0.1, mu = 0.2, delta = 0.6
        """
    @perf_2.setter
    def perf_2(self, arg0: PerformanceParams) -> None: ...
    @property
    def q_max(self) -> float:
        """
        saturation of |N/S| in (6), in (0, 1)
        """
    @q_max.setter
    def q_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def surge_law(self) -> SurgeLaw:
        """
        form of u* in eq. (8) (SurgeLaw or its name)
        """
    @surge_law.setter
    def surge_law(self, arg1: SurgeLaw | str) -> None: ...
    @property
    def tau_combination(self) -> TauCombination:
        """
        several obstacles: TauCombination.sum or .max (or its name)
        """
    @tau_combination.setter
    def tau_combination(self, arg1: TauCombination | str) -> None: ...
    @property
    def tau_max(self) -> float:
        """
        cap on each obstacle's tau (finite inside R_o) [-], > 0
        """
    @tau_max.setter
    def tau_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def tau_scale(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        factor on tau for each bound, order (1r, 1l, 2r, 2l); the paper: all 1; >= 0. Reads as a read-only ndarray (4,) copy; assign a sequence of 4 to change it.
        """
    @tau_scale.setter
    def tau_scale(self, arg1: numpy.typing.ArrayLike) -> None: ...
    @property
    def u_max(self) -> float:
        """
        |u| <= u_max [m/s], > 0 (inf: no limit)
        """
    @u_max.setter
    def u_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def w_max(self) -> float:
        """
        |w| <= w_max [rad/s], > 0 (inf: no limit); a hard box in (11)
        """
    @w_max.setter
    def w_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Obstacle:
    """
    A circular obstacle: centre p_o, radius R_o, safety margin rho_o and heading weight beta_o of the position-heading CBF (9). Constant velocity: the centre at time t is position + velocity t. Plain struct: validate() or Controller.reset() check it.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Obstacle: ...
    def __deepcopy__(self, memo: dict) -> Obstacle: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        position: numpy.typing.ArrayLike,
        velocity: numpy.typing.ArrayLike = (0.0, 0.0),
        radius: typing.SupportsFloat | typing.SupportsIndex = 1.0,
        margin: typing.SupportsFloat | typing.SupportsIndex = 0.5,
        beta: typing.SupportsFloat | typing.SupportsIndex = 1.0,
    ) -> None:
        """
        position, velocity: array-likes of 2 [m], [m/s]; radius R_o [m] > 0; margin rho_o [m] >= 0; beta beta_o [m^2] >= 0.
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def at(self, t: typing.SupportsFloat | typing.SupportsIndex) -> Obstacle:
        """
        A copy whose position is the centre at time t (what Controller.step expects at t).
        """
    def position_at(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        Centre at time t [s]: position + velocity t [m], ndarray (2,).
        """
    def safe_radius(self) -> float:
        """
        R_o + rho_o [m].
        """
    def validate(self) -> None:
        """
        Raise ValueError if a parameter is out of range (finite position/velocity, radius > 0, margin >= 0, beta >= 0).
        """
    @property
    def beta(self) -> float:
        """
        beta_o [m^2], >= 0, weight of the heading term in (9)
        """
    @beta.setter
    def beta(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def margin(self) -> float:
        """
        rho_o [m], >= 0; the safe distance is R_o + rho_o
        """
    @margin.setter
    def margin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def position(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        centre p_o at t = 0 [m], ndarray (2,)
        """
    @position.setter
    def position(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...
    @property
    def radius(self) -> float:
        """
        R_o [m], > 0
        """
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def velocity(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        p_o' [m/s], ndarray (2,)
        """
    @velocity.setter
    def velocity(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...

class Sinusoid:
    """
    The paper's reference (section A): p_d = (x0 + vx t, y0 + amplitude sin(omega t)). Paper values are the defaults.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Sinusoid: ...
    def __deepcopy__(self, memo: dict) -> Sinusoid: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        vx: typing.SupportsFloat | typing.SupportsIndex = 0.5,
        amplitude: typing.SupportsFloat | typing.SupportsIndex = -10.0,
        omega: typing.SupportsFloat | typing.SupportsIndex = 0.05,
        x0: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        y0: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    ) -> None:
        """
        vx [m/s], amplitude [m], omega [rad/s], x0, y0 [m].
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def amplitude(self) -> float:
        """
        [m]
        """
    @amplitude.setter
    def amplitude(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def omega(self) -> float:
        """
        [rad/s]
        """
    @omega.setter
    def omega(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def vx(self) -> float:
        """
        [m/s]
        """
    @vx.setter
    def vx(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def x0(self) -> float:
        """
        [m]
        """
    @x0.setter
    def x0(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def y0(self) -> float:
        """
        [m]
        """
    @y0.setter
    def y0(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Line:
    """
    Straight line p_d = start + velocity t.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Line: ...
    def __deepcopy__(self, memo: dict) -> Line: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any]: ...
    def __init__(
        self,
        start: numpy.typing.ArrayLike = (0.0, 0.0),
        velocity: numpy.typing.ArrayLike = (1.0, 0.0),
    ) -> None:
        """
        start [m], velocity [m/s]: array-likes of 2.
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def start(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        [m], ndarray (2,)
        """
    @start.setter
    def start(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...
    @property
    def velocity(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        [m/s], ndarray (2,)
        """
    @velocity.setter
    def velocity(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...

class Circle:
    """
    Circle p_d = center + radius (cos(omega t + phase), sin(omega t + phase)); omega < 0 is clockwise.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Circle: ...
    def __deepcopy__(self, memo: dict) -> Circle: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        center: numpy.typing.ArrayLike = (0.0, 0.0),
        radius: typing.SupportsFloat | typing.SupportsIndex = 1.0,
        omega: typing.SupportsFloat | typing.SupportsIndex = 0.1,
        phase: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    ) -> None:
        """
        center [m] (array-like of 2), radius [m], omega [rad/s], phase [rad].
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        [m], ndarray (2,)
        """
    @center.setter
    def center(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...
    @property
    def omega(self) -> float:
        """
        [rad/s]
        """
    @omega.setter
    def omega(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def phase(self) -> float:
        """
        [rad]
        """
    @phase.setter
    def phase(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def radius(self) -> float:
        """
        [m]
        """
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Lemniscate:
    """
    Lemniscate of Gerono (figure eight): p_d = center + (a sin(omega t), (a / 2) sin(2 omega t)); width 2a, height a.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Lemniscate: ...
    def __deepcopy__(self, memo: dict) -> Lemniscate: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        center: numpy.typing.ArrayLike = (0.0, 0.0),
        a: typing.SupportsFloat | typing.SupportsIndex = 1.0,
        omega: typing.SupportsFloat | typing.SupportsIndex = 0.1,
    ) -> None:
        """
        center [m] (array-like of 2), a half width [m], omega [rad/s].
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def a(self) -> float:
        """
        half width [m]
        """
    @a.setter
    def a(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def center(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        [m], ndarray (2,)
        """
    @center.setter
    def center(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]
    ) -> None: ...
    @property
    def omega(self) -> float:
        """
        [rad/s]
        """
    @omega.setter
    def omega(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class SampledTrajectory:
    """
    A C1 trajectory through samples (t_k, p_k, v_k): cubic Hermite interpolation per interval. Before the first time the first sample is held, after the last the last one, both with zero velocity.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __eq__(self, other: typing.Any) -> bool:
        """
        Sample-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[
        numpy.typing.NDArray[numpy.float64],
        numpy.typing.NDArray[numpy.float64],
        numpy.typing.NDArray[numpy.float64],
    ]: ...
    def __init__(
        self,
        times: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
        positions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
        velocities: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None,
    ) -> None:
        """
        times (N,) strictly increasing [s], positions (N, 2) [m], velocities (N, 2) [m/s] (None: central differences). ValueError for inconsistent or non-finite input.
        """
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def positions(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Sample positions (N, 2) [m] (a copy).
        """
    @property
    def times(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Sample times (N,) [s] (a copy).
        """
    @property
    def velocities(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Sample velocities (N, 2) [m/s] (a copy).
        """

class Trajectory:
    """
    Any reference trajectory (Sinusoid, Line, Circle, Lemniscate, SampledTrajectory). Every function taking a Trajectory also accepts those types directly (implicit conversion).
    """
    def __getstate__(self) -> tuple[typing.Any]: ...
    @typing.overload
    def __init__(self) -> None:
        """
        The paper's Sinusoid().
        """
    @typing.overload
    def __init__(self, trajectory: Sinusoid) -> None: ...
    @typing.overload
    def __init__(self, trajectory: Line) -> None: ...
    @typing.overload
    def __init__(self, trajectory: Circle) -> None: ...
    @typing.overload
    def __init__(self, trajectory: Lemniscate) -> None: ...
    @typing.overload
    def __init__(self, trajectory: SampledTrajectory) -> None: ...
    @typing.overload
    def __init__(self, trajectory: Trajectory) -> None:
        """
        A copy.
        """
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    def sample(
        self, t: typing.SupportsFloat | typing.SupportsIndex
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (p_d, p_d') at time t [s]: two ndarrays (2,) [m], [m/s].
        """
    def sample_many(
        self, ts: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]
    ) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (positions, velocities) at the times ts [s]: two ndarrays (N, 2), N = ts.size.
        """
    @property
    def kind(self) -> str:
        """
        Class name of the held trajectory, e.g. 'Sinusoid'.
        """
    @property
    def value(self) -> Sinusoid | Line | Circle | Lemniscate | SampledTrajectory:
        """
        A copy of the held trajectory object.
        """

class TrackingErrors:
    """
    Tracking errors of eq. (2) at one instant.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> TrackingErrors: ...
    def __deepcopy__(self, memo: dict) -> TrackingErrors: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def e1(self) -> float:
        """
        distance error hypot(xe, ye) [m], eq. (2)
        """
    @e1.setter
    def e1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e2(self) -> float:
        """
        heading error wrap(phi_d - phi) in (-pi, pi] [rad], eq. (2)
        """
    @e2.setter
    def e2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def phi_d(self) -> float:
        """
        desired heading atan2(ye, xe) [rad]
        """
    @phi_d.setter
    def phi_d(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def xe(self) -> float:
        """
        x_d - x [m]
        """
    @xe.setter
    def xe(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def ye(self) -> float:
        """
        y_d - y [m]
        """
    @ye.setter
    def ye(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class InflexibleBounds:
    """
    The inflexible bounds of eq. (3) at one instant, with their time derivatives; the constraint is -e_l < e < e_r.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> InflexibleBounds: ...
    def __deepcopy__(self, memo: dict) -> InflexibleBounds: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def e_l(self) -> float:
        """
        lower bound is -e_l
        """
    @e_l.setter
    def e_l(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e_l_dot(self) -> float:
        """
        e_l' [1/s]
        """
    @e_l_dot.setter
    def e_l_dot(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e_r(self) -> float:
        """
        upper bound +e_r
        """
    @e_r.setter
    def e_r(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e_r_dot(self) -> float:
        """
        e_r' [1/s]
        """
    @e_r_dot.setter
    def e_r_dot(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def rho(self) -> float:
        """
        rho(t), eq. (3)
        """
    @rho.setter
    def rho(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def rho_dot(self) -> float:
        """
        rho'(t)
        """
    @rho_dot.setter
    def rho_dot(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Transformed:
    """
    Result of the error transformation (5)-(6) for one error.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Transformed: ...
    def __deepcopy__(self, memo: dict) -> Transformed: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def lam(self) -> float:
        """
        Lambda = d zeta / d e
        """
    @lam.setter
    def lam(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def lam_l(self) -> float:
        """
        Lambda_l = d zeta / d ebar_l (> 0)
        """
    @lam_l.setter
    def lam_l(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def lam_r(self) -> float:
        """
        Lambda_r = d zeta / d ebar_r (< 0)
        """
    @lam_r.setter
    def lam_r(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def q(self) -> float:
        """
        normalised position N / S in (-1, 1) (clipped when saturated)
        """
    @q.setter
    def q(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def saturated(self) -> bool:
        """
        the error is at or beyond a flexible bound (or the band is empty)
        """
    @saturated.setter
    def saturated(self, arg0: bool) -> None: ...
    @property
    def zeta(self) -> float:
        """
        transformed error, eq. (6)
        """
    @zeta.setter
    def zeta(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class AuxiliaryGains:
    """
    Gains of eq. (7): c_r = S / (e + ebar_l) = -Lam / Lam_r, c_l = S / (ebar_r - e) = Lam / Lam_l (+inf outside the band).
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> AuxiliaryGains: ...
    def __deepcopy__(self, memo: dict) -> AuxiliaryGains: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def c_l(self) -> float:
        """
        c_l [-]
        """
    @c_l.setter
    def c_l(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def c_r(self) -> float:
        """
        c_r [-]
        """
    @c_r.setter
    def c_r(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class CbfRow:
    """
    The CBF (9) of one obstacle and its row A w <= b of QP (11).
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> CbfRow: ...
    def __deepcopy__(self, memo: dict) -> CbfRow: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def a(self) -> float:
        """
        A_o = -beta_o sin(2 (phi - phi_o)) [m^2]
        """
    @a.setter
    def a(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def b(self) -> float:
        """
        b_o = 2 (p - p_o).(p' - p_o') - beta_o sin(2 (phi - phi_o)) phi_o' + alpha h_o [m^2/s]
        """
    @b.setter
    def b(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def distance(self) -> float:
        """
        d_o = |p - p_o| [m]
        """
    @distance.setter
    def distance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def h(self) -> float:
        """
        h_o, eq. (9) [m^2]
        """
    @h.setter
    def h(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def phi_o(self) -> float:
        """
        bearing atan2(yo - y, xo - x) [rad]
        """
    @phi_o.setter
    def phi_o(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def phi_o_dot(self) -> float:
        """
        phi_o' [rad/s]
        """
    @phi_o_dot.setter
    def phi_o_dot(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class FilterResult:
    """
    Solution of the one-variable QP (11).
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> FilterResult: ...
    def __deepcopy__(self, memo: dict) -> FilterResult: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(
        self,
    ) -> tuple[
        typing.Any, typing.Any, typing.Any, typing.Any, typing.Any, typing.Any, typing.Any
    ]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def feasible(self) -> bool:
        """
        QP (11) with the box has a solution
        """
    @feasible.setter
    def feasible(self, arg0: bool) -> None: ...
    @property
    def lower(self) -> float:
        """
        max over A<0 rows of b/A (-inf when none) [rad/s]
        """
    @lower.setter
    def lower(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_violation(self) -> float:
        """
        max_k (A_k w - b_k)_+ at the returned w [m^2/s]
        """
    @max_violation.setter
    def max_violation(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def modified(self) -> bool:
        """
        w != w*
        """
    @modified.setter
    def modified(self, arg0: bool) -> None: ...
    @property
    def upper(self) -> float:
        """
        min over A>0 rows of b/A (+inf when none) [rad/s]
        """
    @upper.setter
    def upper(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def violated(self) -> int:
        """
        rows with A w - b > tol (1 + |b|)
        """
    @violated.setter
    def violated(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def w(self) -> float:
        """
        filtered angular speed w_opt [rad/s]
        """
    @w.setter
    def w(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Command:
    """
    Body command sent to the robot, with status bits.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> Command: ...
    def __deepcopy__(self, memo: dict) -> Command: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        u: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        w: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        status: typing.SupportsInt | typing.SupportsIndex = 0,
    ) -> None: ...
    def __iter__(self) -> collections.abc.Iterator:
        """
        Unpack as u, w, status = command.
        """
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def status(self) -> int:
        """
        status bits (safetrack.status / Status)
        """
    @status.setter
    def status(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def status_string(self) -> str:
        """
        'ok' or the names of the set status bits joined by '|'.
        """
    @property
    def u(self) -> float:
        """
        surge speed [m/s]
        """
    @u.setter
    def u(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def w(self) -> float:
        """
        angular speed [rad/s]
        """
    @w.setter
    def w(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class ResetReport:
    """
    What Controller.reset() found at t0.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> ResetReport: ...
    def __deepcopy__(self, memo: dict) -> ResetReport: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def e1(self) -> float:
        """
        initial distance error [m]
        """
    @e1.setter
    def e1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def e2(self) -> float:
        """
        initial heading error [rad]
        """
    @e2.setter
    def e2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def first_unsafe(self) -> int:
        """
        index of the first obstacle with h_o(t0) < 0, or -1
        """
    @first_unsafe.setter
    def first_unsafe(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def in_safe_sets(self) -> bool:
        """
        h_o(t0) >= 0 for every obstacle (Theorem 1's condition)
        """
    @in_safe_sets.setter
    def in_safe_sets(self, arg0: bool) -> None: ...
    @property
    def min_h(self) -> float:
        """
        min_o h_o(t0) [m^2] (inf: no obstacle)
        """
    @min_h.setter
    def min_h(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class Diagnostics:
    """
    A copy of every signal computed by the last Controller.step()/evaluate(). Pairs are (e1, e2) [m, rad]; 4-arrays are in the order (1r, 1l, 2r, 2l); per-obstacle arrays have n_obstacles entries.
    """
    def __repr__(self) -> str: ...
    def as_dict(self) -> dict[str, typing.Any]:
        """
        Every attribute as a dict name -> value.
        """
    @property
    def a(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        A_o of (11) [m^2]
        """
    @property
    def a_surge(self) -> float:
        """
        A of u* = A / cos(e2) [m/s], eq. (8)
        """
    @property
    def active(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        row binding at the applied w
        """
    @property
    def b(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        b_o of (11) [m^2/s]
        """
    @property
    def distance(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        d_o [m]
        """
    @property
    def e(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        errors (e1 [m], e2 [rad]), eq. (2)
        """
    @property
    def e_dot(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        error rates with the applied (u, w)
        """
    @property
    def e_l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible lower bounds e_l (the bound is -e_l), eq. (3)
        """
    @property
    def e_l_dot(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        e_l'
        """
    @property
    def e_r(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible upper bounds e_r, eq. (3)
        """
    @property
    def e_r_dot(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        e_r'
        """
    @property
    def ebar_l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible lower bounds: band is (-ebar_l, ebar_r), eq. (4)
        """
    @property
    def ebar_r(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible upper bounds ebar_r = e_r + eta_r, eq. (4)
        """
    @property
    def eta(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        auxiliary states eta at t (1r, 1l, 2r, 2l), eq. (7)
        """
    @property
    def eta_dot(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        eta' from the right-hand side of eq. (7) at t (inf when saturated)
        """
    @property
    def filter(self) -> FilterResult:
        """
        the FilterResult of the step
        """
    @property
    def filter_feasible(self) -> bool:
        """
        QP (11) feasible
        """
    @property
    def filter_lower(self) -> float:
        """
        max lower bound b/A of the rows with A < 0 [rad/s]
        """
    @property
    def filter_max_violation(self) -> float:
        """
        max_k (A_k w - b_k)_+ [m^2/s]
        """
    @property
    def filter_modified(self) -> bool:
        """
        the filter (or the w_max box) changed w*
        """
    @property
    def filter_upper(self) -> float:
        """
        min upper bound b/A of the rows with A > 0 [rad/s]
        """
    @property
    def filter_violated(self) -> int:
        """
        number of violated rows
        """
    @property
    def gains(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        gains c_r = -Lam/Lam_r, c_l = Lam/Lam_l of eq. (7)
        """
    @property
    def h(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        h_o, eq. (9) [m^2]
        """
    @property
    def infeasible(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        row violated at the applied w
        """
    @property
    def lam(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Lambda = d zeta / d e
        """
    @property
    def lam_l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Lambda_l = d zeta / d ebar_l
        """
    @property
    def lam_r(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Lambda_r = d zeta / d ebar_r
        """
    @property
    def n_obstacles(self) -> int:
        """
        number of obstacles of the step (0 after a zero command)
        """
    @property
    def phi_d(self) -> float:
        """
        desired heading (held while e1 < e1_min) [rad]
        """
    @property
    def phi_d_dot(self) -> float:
        """
        phi_d' with the applied u [rad/s]
        """
    @property
    def q(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        N / S in (-1, 1)
        """
    @property
    def rho(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        performance functions rho(t), eq. (3)
        """
    @property
    def rho_dot(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        rho'(t)
        """
    @property
    def saturated(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        error at or beyond its flexible bound (e1, e2)
        """
    @property
    def sign(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        s = sign(e(t0))
        """
    @property
    def status(self) -> int:
        """
        status bits of the step
        """
    @property
    def t(self) -> float:
        """
        time of the step [s]
        """
    @property
    def tau(self) -> float:
        """
        combined obstacle input before tau_scale
        """
    @property
    def tau_bounds(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inputs tau of eq. (7) per bound (tau * tau_scale)
        """
    @property
    def tau_o(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        per-obstacle tau of eq. (7)
        """
    @property
    def u(self) -> float:
        """
        applied surge speed (after u_max) [m/s]
        """
    @property
    def u_star(self) -> float:
        """
        u* of eq. (8) [m/s]
        """
    @property
    def violation(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        (A_o w - b_o)_+ at the applied w [m^2/s]
        """
    @property
    def w(self) -> float:
        """
        applied angular speed [rad/s]
        """
    @property
    def w_opt(self) -> float:
        """
        filtered w of QP (11) [rad/s]
        """
    @property
    def w_star(self) -> float:
        """
        w* of eq. (8) [rad/s]
        """
    @property
    def zeta(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        transformed errors, eq. (6)
        """

class Controller:
    """
    The safety-critical performance-guaranteed tracking controller, eqs. (2)-(11). step(t, ...) computes the command from the state at t and advances eta exactly over the hold interval dt (the next call is expected at t + dt). step() never raises and never returns a non-finite command: problems are reported in Command.status.
    """
    def __init__(self, params: ControllerParams) -> None:
        """
        Validate the parameters (ValueError naming parameter, value and allowed range).
        """
    def __repr__(self) -> str: ...
    def advance(self, dt: typing.SupportsFloat | typing.SupportsIndex) -> None:
        """
        Advance eta over dt [s] with the exact frozen-coefficient solution of eq. (7), using the last evaluate().
        """
    def evaluate(
        self,
        t: typing.SupportsFloat | typing.SupportsIndex,
        pose: numpy.typing.ArrayLike,
        p_d: numpy.typing.ArrayLike,
        v_d: numpy.typing.ArrayLike,
        obstacles: collections.abc.Sequence[Obstacle] | None = (),
    ) -> Command:
        """
        Command and diagnostics at (t, pose) from the current eta without changing the state.
        """
    def reset(
        self,
        t0: typing.SupportsFloat | typing.SupportsIndex,
        pose: numpy.typing.ArrayLike,
        p_d: numpy.typing.ArrayLike,
        v_d: numpy.typing.ArrayLike,
        obstacles: collections.abc.Sequence[Obstacle] | None = (),
    ) -> ResetReport:
        """
        Start tracking at t0 [s] from pose [x, y, phi] with reference p_d [m], v_d [m/s]: fixes s = sign(e(t0)), sets eta = 0. ValueError for non-finite input, e1(t0) < e1_min, an initial error outside its funnel, or an invalid obstacle. Reports whether p(t0) is in every safe set.
        """
    def set_eta(self, eta: numpy.typing.ArrayLike) -> None:
        """
        Overwrite eta (1r, 1l, 2r, 2l), each finite and >= 0 (ValueError otherwise).
        """
    def step(
        self,
        t: typing.SupportsFloat | typing.SupportsIndex,
        pose: numpy.typing.ArrayLike,
        p_d: numpy.typing.ArrayLike,
        v_d: numpy.typing.ArrayLike,
        obstacles: collections.abc.Sequence[Obstacle] | None,
        dt: typing.SupportsFloat | typing.SupportsIndex,
    ) -> Command:
        """
        One control step at t [s] with hold interval dt [s] > 0: evaluate() then advance(dt). pose [x, y, phi]; p_d [m], v_d [m/s]; obstacles at their current centres (None or [] for none). Never raises.
        """
    @property
    def diagnostics(self) -> Diagnostics:
        """
        A copy (Diagnostics) of every signal of the last step.
        """
    @property
    def eta(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Auxiliary states eta (1r, 1l, 2r, 2l), eq. (7), for the next step's time.
        """
    @property
    def is_reset(self) -> bool:
        """
        reset() has been called.
        """
    @property
    def params(self) -> ControllerParams:
        """
        A copy of the parameters.
        """
    @property
    def t0(self) -> float:
        """
        Start time of the last reset() [s].
        """

class WheelCommand:
    """
    Wheel speeds for a unicycle command after saturation.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    def __copy__(self) -> WheelCommand: ...
    def __deepcopy__(self, memo: dict) -> WheelCommand: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(self) -> None: ...
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    @property
    def saturated(self) -> bool:
        """
        a wheel hit max_wheel_speed
        """
    @saturated.setter
    def saturated(self, arg0: bool) -> None: ...
    @property
    def scale(self) -> float:
        """
        common factor applied (1: none)
        """
    @scale.setter
    def scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def speeds(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        wheel speeds [rad/s], ndarray
        """
    @speeds.setter
    def speeds(
        self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"]
    ) -> None: ...
    @property
    def u(self) -> float:
        """
        surge speed actually commanded [m/s]
        """
    @u.setter
    def u(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def w(self) -> float:
        """
        angular speed actually commanded [rad/s]
        """
    @w.setter
    def w(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class MecanumWheels:
    """
    Mecanum platform (the paper's experiment robot). Wheel order FL, FR, RL, RR; body x forward, y left; w_FL = (vx - vy - k w) / r, w_FR = (vx + vy + k w) / r, w_RL = (vx + vy - k w) / r, w_RR = (vx - vy + k w) / r, k = lx + ly. Plain struct: validate() checks it.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    count: typing.ClassVar[int] = 4
    def __copy__(self) -> MecanumWheels: ...
    def __deepcopy__(self, memo: dict) -> MecanumWheels: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        lx: typing.SupportsFloat | typing.SupportsIndex = 0.1,
        ly: typing.SupportsFloat | typing.SupportsIndex = 0.1,
        radius: typing.SupportsFloat | typing.SupportsIndex = 0.03,
        max_wheel_speed: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> None:
        """
        lx, ly: half wheelbase / half track [m]; radius [m]; max_wheel_speed [rad/s].
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def command(
        self,
        u: typing.SupportsFloat | typing.SupportsIndex,
        w: typing.SupportsFloat | typing.SupportsIndex,
    ) -> WheelCommand:
        """
        Wheel speeds for the unicycle command (u [m/s], w [rad/s]), saturated by one common scale so that u / w (the path curvature) is kept.
        """
    def forward(self, speeds: numpy.typing.ArrayLike) -> numpy.typing.NDArray[numpy.float64]:
        """
        Forward kinematics: body (vx, vy, w) from the wheel speeds [rad/s] in the order (FL, FR, RL, RR); ndarray (3,).
        """
    def inverse(
        self,
        vx: typing.SupportsFloat | typing.SupportsIndex,
        vy: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        w: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    ) -> numpy.typing.NDArray[numpy.float64]:
        """
        Inverse kinematics for a body twist (vx, vy [m/s], w [rad/s]) without saturation: wheel speeds [rad/s], ndarray in the order (FL, FR, RL, RR).
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first parameter out of range.
        """
    @property
    def lx(self) -> float:
        """
        half the wheelbase [m], > 0
        """
    @lx.setter
    def lx(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def ly(self) -> float:
        """
        half the track width [m], > 0
        """
    @ly.setter
    def ly(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def max_wheel_speed(self) -> float:
        """
        [rad/s], > 0
        """
    @max_wheel_speed.setter
    def max_wheel_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def radius(self) -> float:
        """
        wheel radius [m], > 0
        """
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class DifferentialWheels:
    """
    Differential drive, wheel order (left, right): w_L = (u - w b / 2) / r, w_R = (u + w b / 2) / r. Plain struct: validate() checks it. vy of inverse() is ignored.
    """

    __hash__: typing.ClassVar[None]  # type: ignore[assignment]
    count: typing.ClassVar[int] = 2
    def __copy__(self) -> DifferentialWheels: ...
    def __deepcopy__(self, memo: dict) -> DifferentialWheels: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        track_width: typing.SupportsFloat | typing.SupportsIndex = 0.3,
        radius: typing.SupportsFloat | typing.SupportsIndex = 0.05,
        max_wheel_speed: typing.SupportsFloat | typing.SupportsIndex = ...,
    ) -> None:
        """
        track_width b [m]; radius [m]; max_wheel_speed [rad/s].
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def command(
        self,
        u: typing.SupportsFloat | typing.SupportsIndex,
        w: typing.SupportsFloat | typing.SupportsIndex,
    ) -> WheelCommand:
        """
        Wheel speeds for the unicycle command (u [m/s], w [rad/s]), saturated by one common scale so that u / w (the path curvature) is kept.
        """
    def forward(self, speeds: numpy.typing.ArrayLike) -> numpy.typing.NDArray[numpy.float64]:
        """
        Forward kinematics: body (vx, vy, w) from the wheel speeds [rad/s] in the order (left, right); ndarray (3,).
        """
    def inverse(
        self,
        vx: typing.SupportsFloat | typing.SupportsIndex,
        vy: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        w: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    ) -> numpy.typing.NDArray[numpy.float64]:
        """
        Inverse kinematics for a body twist (vx, vy [m/s], w [rad/s]) without saturation: wheel speeds [rad/s], ndarray in the order (left, right).
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first parameter out of range.
        """
    @property
    def max_wheel_speed(self) -> float:
        """
        [rad/s], > 0
        """
    @max_wheel_speed.setter
    def max_wheel_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def radius(self) -> float:
        """
        wheel radius [m], > 0
        """
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def track_width(self) -> float:
        """
        distance between the wheels [m], > 0
        """
    @track_width.setter
    def track_width(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...

class SensorParams:
    """
    Seeded pose sensor of simulate() (sensing.hpp): per control step the true pose plus N(0, position_std^2) on x and y and N(0, heading_std^2) on phi, delivered delay_steps steps late; a delivered frame is lost with probability drop_probability and the controller keeps the last pose it received. Deterministic per seed (xoshiro256**).
    """

    __hash__: typing.ClassVar[None] = None
    def __copy__(self) -> SensorParams: ...
    def __deepcopy__(self, memo: dict) -> SensorParams: ...
    def __eq__(self, other: typing.Any) -> bool:
        """
        Field-wise equality (NotImplemented for other types).
        """
    def __getstate__(self) -> tuple[typing.Any, typing.Any, typing.Any, typing.Any, typing.Any]: ...
    def __init__(
        self,
        *,
        position_std: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        heading_std: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        delay_steps: typing.SupportsInt | typing.SupportsIndex = 0,
        drop_probability: typing.SupportsFloat | typing.SupportsIndex = 0.0,
        seed: typing.SupportsInt | typing.SupportsIndex = 0,
    ) -> None:
        """
        Create and validate (ValueError naming the field, its value and the allowed range).
        """
    def __repr__(self) -> str:
        """
        Readable representation listing every field.
        """
    def __setstate__(self, arg0: tuple) -> None: ...
    def validate(self) -> None:
        """
        ValueError naming the field, its value and the allowed range.
        """
    @property
    def delay_steps(self) -> int:
        """
        delay [control steps], >= 0
        """
    @delay_steps.setter
    def delay_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...
    @property
    def drop_probability(self) -> float:
        """
        probability that a delivered frame is lost, [0, 1)
        """
    @drop_probability.setter
    def drop_probability(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def heading_std(self) -> float:
        """
        std of measured phi [rad], >= 0
        """
    @heading_std.setter
    def heading_std(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def position_std(self) -> float:
        """
        std of measured x and y [m], >= 0
        """
    @position_std.setter
    def position_std(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None: ...
    @property
    def seed(self) -> int:
        """
        RNG seed (uint64)
        """
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None: ...

class SensorModel:
    """
    The sensor's state over one run (what simulate() uses): measure(true_pose) once per control step, the first call being step 0.
    """
    def __init__(self, params: SensorParams) -> None: ...
    def measure(self, true_pose: numpy.typing.ArrayLike) -> numpy.typing.NDArray[numpy.float64]:
        """
        The pose the controller sees at this step, ndarray (3,).
        """
    def restart(self) -> None:
        """
        Back to step 0 (the same measurements again).
        """
    @property
    def params(self) -> SensorParams:
        """
        the SensorParams
        """

class SimulationResult:
    """
    Recorded signals of simulate(): row k is the state at t[k] and the command held on [t[k], t[k] + dt). Arrays are read-only views of the C++ buffers (no copy); per-obstacle arrays have shape (rows, n_obstacles) and are NaN on zero-command rows.
    """
    def __getstate__(self) -> dict: ...
    def __len__(self) -> int:
        """
        Number of recorded rows.
        """
    def __repr__(self) -> str: ...
    def __setstate__(self, arg0: dict) -> None: ...
    def as_dict(self) -> dict[str, numpy.ndarray]:
        """
        Every recorded signal as a dict name -> ndarray (read-only views).
        """
    @property
    def e1_measured(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        e1 the controller saw [m], ndarray float64 (rows,)
        """
    @property
    def e2_measured(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        e2 the controller saw [rad], ndarray float64 (rows,)
        """
    @property
    def phi_measured(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        heading the controller saw [rad], ndarray float64 (rows,)
        """
    @property
    def x_measured(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        x the controller saw [m] (sensing), ndarray float64 (rows,)
        """
    @property
    def y_measured(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        y the controller saw [m] (sensing), ndarray float64 (rows,)
        """
    @property
    def active(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        CBF row binding at the applied w, ndarray bool (rows, n_obstacles)
        """
    @property
    def cbf_a(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        A_o of (11) [m^2], (rows, n_obstacles), ndarray float64
        """
    @property
    def cbf_b(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        b_o of (11) [m^2/s], (rows, n_obstacles), ndarray float64
        """
    @property
    def completed(self) -> bool:
        """
        reached t_final without a stop_on status
        """
    @property
    def distance(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        d_o [m], (rows, n_obstacles), ndarray float64
        """
    @property
    def e1(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        distance error e1 [m], eq. (2), ndarray float64 (rows,)
        """
    @property
    def e1_lower(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible lower bound -ebar_1l [m], eq. (4), ndarray float64 (rows,)
        """
    @property
    def e1_lower_inflexible(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible lower bound -e_1l [m], eq. (3), ndarray float64 (rows,)
        """
    @property
    def e1_upper(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible upper bound ebar_1r [m], eq. (4), ndarray float64 (rows,)
        """
    @property
    def e1_upper_inflexible(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible upper bound e_1r [m], eq. (3), ndarray float64 (rows,)
        """
    @property
    def e2(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        heading error e2 [rad], eq. (2), ndarray float64 (rows,)
        """
    @property
    def e2_lower(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible lower bound -ebar_2l [rad], eq. (4), ndarray float64 (rows,)
        """
    @property
    def e2_lower_inflexible(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible lower bound -e_2l [rad], eq. (3), ndarray float64 (rows,)
        """
    @property
    def e2_upper(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        flexible upper bound ebar_2r [rad], eq. (4), ndarray float64 (rows,)
        """
    @property
    def e2_upper_inflexible(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        inflexible upper bound e_2r [rad], eq. (3), ndarray float64 (rows,)
        """
    @property
    def eta_1l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        auxiliary state eta_1l, eq. (7), ndarray float64 (rows,)
        """
    @property
    def eta_1r(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        auxiliary state eta_1r, eq. (7), ndarray float64 (rows,)
        """
    @property
    def eta_2l(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        auxiliary state eta_2l, eq. (7), ndarray float64 (rows,)
        """
    @property
    def eta_2r(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        auxiliary state eta_2r, eq. (7), ndarray float64 (rows,)
        """
    @property
    def failure_status(self) -> int:
        """
        status of the stopping step (0 when completed)
        """
    @property
    def failure_time(self) -> float:
        """
        t of the stopping step [s] (0 when completed)
        """
    @property
    def final_pose(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        pose [x, y, phi] at the end of the run, ndarray (3,)
        """
    @property
    def h(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        h_o of eq. (9) [m^2], (rows, n_obstacles), ndarray float64
        """
    @property
    def n_obstacles(self) -> int:
        """
        number of obstacles
        """
    @property
    def phi(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        heading [rad] (not wrapped), ndarray float64 (rows,)
        """
    @property
    def phi_d(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        desired heading [rad], ndarray float64 (rows,)
        """
    @property
    def reset_report(self) -> ResetReport:
        """
        what Controller.reset() found at t0
        """
    @property
    def rows(self) -> int:
        """
        number of recorded rows
        """
    @property
    def status(self) -> numpy.typing.NDArray[numpy.uint32]:
        """
        status bits of each recorded step, ndarray uint32 (rows,)
        """
    @property
    def steps(self) -> int:
        """
        control steps taken
        """
    @property
    def t(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        time of each recorded step [s], ndarray float64 (rows,)
        """
    @property
    def tau(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        combined obstacle input tau, eq. (7), ndarray float64 (rows,)
        """
    @property
    def u(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        applied surge speed [m/s], ndarray float64 (rows,)
        """
    @property
    def u_star(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        u* of eq. (8) [m/s], ndarray float64 (rows,)
        """
    @property
    def w(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        applied angular speed [rad/s], ndarray float64 (rows,)
        """
    @property
    def w_opt(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        filtered w of QP (11) [rad/s], ndarray float64 (rows,)
        """
    @property
    def w_star(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        w* of eq. (8) [rad/s], ndarray float64 (rows,)
        """
    @property
    def x(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        x [m], ndarray float64 (rows,)
        """
    @property
    def y(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        y [m], ndarray float64 (rows,)
        """
    @property
    def zeta_1(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        transformed error zeta_1, eq. (6), ndarray float64 (rows,)
        """
    @property
    def zeta_2(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        transformed error zeta_2, eq. (6), ndarray float64 (rows,)
        """

def auxiliary_gains(
    e: typing.SupportsFloat | typing.SupportsIndex,
    ebar_r: typing.SupportsFloat | typing.SupportsIndex,
    ebar_l: typing.SupportsFloat | typing.SupportsIndex,
) -> AuxiliaryGains:
    """
    Gains (c_r, c_l) of eq. (7).
    """

def cbf_h_dot(
    row: CbfRow,
    w: typing.SupportsFloat | typing.SupportsIndex,
    alpha: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    h_o' along the motion for angular speed w: b - A w - alpha h [m^2/s].
    """

def cbf_row(
    pose: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
    obstacle: Obstacle,
    alpha: typing.SupportsFloat | typing.SupportsIndex,
) -> CbfRow:
    """
    CBF (9) and the row A w <= b of QP (11) for the robot at pose moving with surge u [m/s] (the obstacle's position is its current centre); alpha [1/s].
    """

def e1_dot(
    phi_d: typing.SupportsFloat | typing.SupportsIndex,
    e2: typing.SupportsFloat | typing.SupportsIndex,
    v_d: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    e1' = xd' cos(phi_d) + yd' sin(phi_d) - u cos(e2) [m/s].
    """

def eta_rate(
    c: typing.SupportsFloat | typing.SupportsIndex,
    kappa: typing.SupportsFloat | typing.SupportsIndex,
    eta: typing.SupportsFloat | typing.SupportsIndex,
    tau: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    eta' of eq. (7) in gain form: c (-kappa eta + tau).
    """

def eta_step_exact(
    eta: typing.SupportsFloat | typing.SupportsIndex,
    c: typing.SupportsFloat | typing.SupportsIndex,
    kappa: typing.SupportsFloat | typing.SupportsIndex,
    tau: typing.SupportsFloat | typing.SupportsIndex,
    dt: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    Exact step of eta' = c (-kappa eta + tau) with frozen c, tau over dt [s]; never negative.
    """

def filter_angular_speed(
    w_star: typing.SupportsFloat | typing.SupportsIndex,
    a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    b: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
    w_max: typing.SupportsFloat | typing.SupportsIndex = ...,
    tol: typing.SupportsFloat | typing.SupportsIndex = 1e-09,
) -> FilterResult:
    """
    Closed-form QP (11): argmin 0.5 (w - w*)^2 s.t. a_k w <= b_k, |w| <= w_max. Infeasible: least summed squared violation over the box (feasible = False).
    """

def guidance_feedback(
    gain_L: typing.SupportsFloat | typing.SupportsIndex,
    kappa: typing.SupportsFloat | typing.SupportsIndex,
    transform: Transformed,
    bounds: InflexibleBounds,
    eta_r: typing.SupportsFloat | typing.SupportsIndex,
    eta_l: typing.SupportsFloat | typing.SupportsIndex,
    tau_r: typing.SupportsFloat | typing.SupportsIndex,
    tau_l: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    Speed-independent part of eq. (8): (L zeta + Lam_r e_r' + Lam_l e_l') / Lam + kappa (eta_r - eta_l) + tau_l - tau_r.
    """

def inflexible_bounds(
    perf: PerformanceParams,
    s: typing.SupportsFloat | typing.SupportsIndex,
    elapsed: typing.SupportsFloat | typing.SupportsIndex,
) -> InflexibleBounds:
    """
    Eq. (3) bounds and their derivatives; s = sign(e(t0)) in {-1, +1}; elapsed = t - t0 [s].
    """

def initial_sign(e0: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    s = sign(e(t0)) of eq. (3) with sign(0) = +1.
    """

def integrate_exact(
    pose: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
    w: typing.SupportsFloat | typing.SupportsIndex,
    dt: typing.SupportsFloat | typing.SupportsIndex,
) -> numpy.typing.NDArray[numpy.float64]:
    """
    Exact solution of eq. (1) for constant (u, w) over dt (a circular arc); -> ndarray (3,).
    """

def integrate_rk4(
    pose: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
    w: typing.SupportsFloat | typing.SupportsIndex,
    dt: typing.SupportsFloat | typing.SupportsIndex,
) -> numpy.typing.NDArray[numpy.float64]:
    """
    One RK4 step of eq. (1) with (u [m/s], w [rad/s]) held over dt [s]; pose [x, y, phi] -> ndarray (3,).
    """

def performance_rho(
    perf: PerformanceParams, elapsed: typing.SupportsFloat | typing.SupportsIndex
) -> float:
    """
    rho(t) of eq. (3); elapsed = t - t0 [s].
    """

def phi_d_dot(
    e1: typing.SupportsFloat | typing.SupportsIndex,
    phi_d: typing.SupportsFloat | typing.SupportsIndex,
    e2: typing.SupportsFloat | typing.SupportsIndex,
    v_d: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
) -> float:
    """
    phi_d' = (yd' cos(phi_d) - xd' sin(phi_d) + u sin(e2)) / e1 [rad/s]; e1 > 0.
    """

def proximity_tau(
    distance: typing.SupportsFloat | typing.SupportsIndex,
    radius: typing.SupportsFloat | typing.SupportsIndex,
    iota: typing.SupportsFloat | typing.SupportsIndex,
    tau_max: typing.SupportsFloat | typing.SupportsIndex = 1000000.0,
) -> float:
    """
    Obstacle input of eq. (7): 0.5 (sign(r) + 1)(exp(r / (d - R)) - 1), r = iota R - d, capped at tau_max.
    """

def reference_radial_speed(
    phi_d: typing.SupportsFloat | typing.SupportsIndex, v_d: numpy.typing.ArrayLike
) -> float:
    """
    xd' cos(phi_d) + yd' sin(phi_d) [m/s].
    """

def simulate(
    params: ControllerParams,
    reference: Trajectory | Sinusoid | Line | Circle | Lemniscate | SampledTrajectory,
    obstacles: collections.abc.Sequence[Obstacle] | None,
    initial_pose: numpy.typing.ArrayLike,
    *,
    t_final: typing.SupportsFloat | typing.SupportsIndex = 300.0,
    dt: typing.SupportsFloat | typing.SupportsIndex = 0.001,
    t0: typing.SupportsFloat | typing.SupportsIndex = 0.0,
    integrator: Integrator | str = Integrator.rk4,
    substeps: typing.SupportsInt | typing.SupportsIndex = 1,
    record_every: typing.SupportsInt | typing.SupportsIndex = 1,
    stop_on: typing.SupportsInt | typing.SupportsIndex | None = None,
    sensing: SensorParams | None = None,
) -> SimulationResult:
    """
    Closed-loop simulation: the Controller as a zero-order hold at dt [s], the unicycle (1) integrated over each hold (Integrator.rk4 or .exact, `substeps` steps), constant-velocity obstacles (position is the centre at t = 0), every signal recorded every `record_every` steps. Stops at the first step whose status has a bit of stop_on (None: zero_command | bound_violation | e2_singular | e1_floor; 0: never). `sensing` (a SensorParams) makes the controller see measured poses; x, y, phi, e1, e2 stay the true ones and x_measured ... e2_measured record what it saw. ValueError for invalid parameters, options, obstacles or an initial state outside the funnels. The GIL is released during the run.
    """

def tracking_errors(pose: numpy.typing.ArrayLike, p_d: numpy.typing.ArrayLike) -> TrackingErrors:
    """
    Errors of eq. (2) for pose [x, y, phi] and reference position p_d [m].
    """

def transform_error(
    e: typing.SupportsFloat | typing.SupportsIndex,
    ebar_r: typing.SupportsFloat | typing.SupportsIndex,
    ebar_l: typing.SupportsFloat | typing.SupportsIndex,
    q_max: typing.SupportsFloat | typing.SupportsIndex = 0.999999999,
) -> Transformed:
    """
    Eqs. (5)-(6) with saturation at |N/S| >= q_max: zeta = tan(pi N / (2 S)) and the Lambdas.
    """

def unicycle_derivative(
    pose: numpy.typing.ArrayLike,
    u: typing.SupportsFloat | typing.SupportsIndex,
    w: typing.SupportsFloat | typing.SupportsIndex,
) -> numpy.typing.NDArray[numpy.float64]:
    """
    Right-hand side of eq. (1): (x', y', phi') = (u cos phi, u sin phi, w), ndarray (3,).
    """

@typing.overload
def wrap_angle(a: numpy.typing.NDArray[numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:  # type: ignore[overload-overlap]
    """
    Element-wise wrap of an array of angles [rad] to (-pi, pi].
    """

@typing.overload
def wrap_angle(a: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    Wrap an angle [rad] to (-pi, pi].
    """

@typing.overload
def wrap_angle(
    a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64],
) -> numpy.typing.NDArray[numpy.float64]:
    """
    Element-wise wrap of an array-like of angles [rad] to (-pi, pi].
    """

__version__: str = "0.1.0"
