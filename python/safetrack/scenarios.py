"""Simulation scenarios, loaded from TOML files, and helpers to inspect them.

A :class:`Scenario` bundles everything :func:`safetrack.simulate` needs (parameters, reference,
obstacles, initial pose, time span and step) plus the named controller presets of its file and
the robot's wheels. The shipped scenarios live in ``safetrack/data/<name>.toml``:

- ``paper``: section A of the paper with every number explicit (``paper.toml`` documents the
  schema in its header comment);
- ``experiment``: the paper's lab test at lab scale (a mecanum robot, one static obstacle).

:func:`load_scenario` reads a shipped name or any ``.toml`` path and validates it: every problem
raises :class:`ScenarioError` naming the file and the full key path. The parsing, validation and
TOML writing are the C++ ones (``include/safetrack/io/scenario_file.hpp``, toml++), shared with
``safetrack-bridge --config``; this module is a view over them.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Union

import numpy as np

from . import _core
from ._core import (
    Circle,
    ControllerParams,
    DifferentialWheels,
    Lemniscate,
    Line,
    MecanumWheels,
    Method,
    Obstacle,
    SampledTrajectory,
    Sinusoid,
)

#: Any reference trajectory accepted by ``simulate``.
Reference = Union[Sinusoid, Line, Circle, Lemniscate, SampledTrajectory]

#: Wheel kinematics a scenario's robot may declare.
Wheels = Union[MecanumWheels, DifferentialWheels]

#: The controller variants of the paper's comparison, by name (bound from C++, enums.hpp).
METHOD_NAMES: tuple[str, ...] = tuple(Method.__members__)

#: The preset that is the file's [controller] table itself (io::kBasePreset).
BASE_PRESET: str = _core.BASE_PRESET

#: The preset every tool uses when none is named and the file defines it (simulate, hil,
#: campaign, the bridge): io::kDefaultPreset of include/safetrack/io/scenario_file.hpp, the one
#: place it is set, read from the extension.
DEFAULT_PRESET: str = _core.DEFAULT_PRESET

#: Keyword arguments of ``Scenario.simulate`` that are simulation options, not parameters.
SIMULATION_OPTIONS: tuple[str, ...] = (
    "t0", "t_final", "dt", "integrator", "substeps", "record_every", "stop_on",
)

#: Top-level tables reserved for other consumers (the LCM bridge): passed through unvalidated
#: in :attr:`Scenario.extra`.
RESERVED_TABLES: tuple[str, ...] = ("lcm", "bridge")

_DATA = "data"


#: A scenario file (or name) is invalid; the message names the file and the key path. A
#: ValueError, raised by the C++ parser (safetrack._core.ScenarioError) and by this module.
ScenarioError = _core.ScenarioError


# ------------------------------------------------------------------------------ Scenario ---


@dataclass
class Scenario:
    """One closed-loop simulation set-up.

    Obstacle ``position`` is the centre at t = 0; a moving obstacle's centre at time t is
    ``position + velocity * t`` (the convention of ``simulate``). ``params`` is the ``paper``
    preset (the file's [controller] table); ``presets`` holds every preset of the file by name,
    ``"paper"`` included. ``source`` is the TOML file the scenario came from (None when built in
    code). ``obstacle_names`` and ``robot_name`` are the optional names of the file (rigid-body
    names for a motion-capture bridge); ``extra`` holds reserved tables such as ``[lcm]``.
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
    presets: dict[str, ControllerParams] = field(default_factory=dict)
    wheels: MecanumWheels | DifferentialWheels | None = None
    source: Path | None = None
    robot_name: str | None = None
    obstacle_names: list[str | None] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pose = np.asarray(self.initial_pose, dtype=float)
        if pose.shape != (3,):
            raise ValueError(
                f"initial_pose must have shape (3,) = (x, y, phi), got shape {pose.shape}"
            )
        self.initial_pose = pose
        self.obstacles = list(self.obstacles)
        self.presets = dict(self.presets)
        self.presets.setdefault(BASE_PRESET, self.params)
        names = list(self.obstacle_names)
        self.obstacle_names = names + [None] * (len(self.obstacles) - len(names))

    def safe_radii(self) -> list[float]:
        """R_o + rho_o of each obstacle [m]."""
        return [float(o.radius + o.margin) for o in self.obstacles]

    def preset_names(self) -> list[str]:
        """Names of the presets, ``"paper"`` first."""
        return [BASE_PRESET] + sorted(n for n in self.presets if n != BASE_PRESET)

    def preset(
        self, name: str = BASE_PRESET, method: str | Method | None = None
    ) -> ControllerParams:
        """A copy of preset ``name`` with ``method`` set (None: the preset's own method, e.g.
        ``safe`` for the safe preset; ScenarioError for an unknown name)."""
        try:
            params = self.presets[name]
        except (KeyError, TypeError):
            raise ScenarioError(
                f"scenario {self.name!r}: preset {name!r} is unknown; available: "
                f"{', '.join(self.preset_names())}{_did_you_mean(name, self.presets)}"
            ) from None
        out = params.copy()
        if method is not None:
            out.method = method_from_name(method)
        return out

    def default_preset(self) -> str:
        """:data:`DEFAULT_PRESET` when this file defines it, else ``"paper"`` (its [controller]):
        the preset every tool uses when none is named."""
        return DEFAULT_PRESET if DEFAULT_PRESET in self.presets else BASE_PRESET

    def simulate(
        self, preset: str | None = None, method: str | Method | None = None, **overrides: Any
    ) -> Any:
        """Run this scenario with preset ``preset`` (default: :meth:`default_preset`) and return
        the ``SimulationResult``.

        ``overrides`` are simulation options (``dt``, ``t_final``, ``t0``, ``integrator``,
        ``substeps``, ``record_every``, ``stop_on``; default: the scenario's) or fields of
        ``ControllerParams`` set on a copy of the preset (``iota=8.0``, ``u_max=2.0``). An
        unknown name raises ``ValueError`` naming it; a bad value raises ``ValueError`` naming
        the parameter, its value and the allowed range.
        """
        from ._core import simulate as _simulate

        params = self.preset(self.default_preset() if preset is None else preset, method)
        options: dict[str, Any] = {"t0": self.t0, "t_final": self.t_final, "dt": self.dt}
        for key, value in overrides.items():
            if key in SIMULATION_OPTIONS:
                options[key] = value
            elif not key.startswith("_") and hasattr(params, key):
                setattr(params, key, value)
            else:
                names = [*SIMULATION_OPTIONS, *(n for n in dir(params) if not n.startswith("_"))]
                raise ValueError(
                    f"simulate(): {key!r} is neither a simulation option nor a controller "
                    f"parameter{_did_you_mean(key, names)}"
                )
        return _simulate(params, self.reference, self.obstacles, self.initial_pose, **options)


def method_from_name(method: str | Method) -> Method:
    """``Method`` from its name ("proposed", "inflexible", "no_filter") or a ``Method``."""
    if isinstance(method, Method):
        return method
    if not isinstance(method, str) or method not in METHOD_NAMES:
        raise ValueError(
            f"method = {method!r} is unknown; allowed: {', '.join(METHOD_NAMES)}"
        )
    return getattr(Method, method)


# ----------------------------------------------------------------------- shipped files ---


def _data_dir() -> Any:
    return resources.files(__package__ or "safetrack").joinpath(_DATA)


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios (the ``data/*.toml`` files of the package), sorted."""
    return sorted(
        entry.name[: -len(".toml")]
        for entry in _data_dir().iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    )


def _looks_like_path(name: str) -> bool:
    return name.endswith(".toml") or "/" in name or os.sep in name or (
        os.altsep is not None and os.altsep in name
    )


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """The scenario of a shipped name (see :func:`list_scenarios`) or of a ``.toml`` file path.

    Raises :class:`ScenarioError` (a ValueError) for an unknown name, an unreadable file,
    invalid TOML, or any schema violation, with the file and the key path in the message.
    """
    if isinstance(name_or_path, os.PathLike) or (
        isinstance(name_or_path, str) and _looks_like_path(name_or_path)
    ):
        path = Path(os.fspath(name_or_path))
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror}") from None
        return _parse_text(text, path)
    if not isinstance(name_or_path, str):
        raise ScenarioError(
            f"scenario must be a name or a path, got {type(name_or_path).__name__}"
        )
    entry = scenario_path(name_or_path)
    return _parse_text(entry.read_text(encoding="utf-8"), entry)


def scenario_path(name: str) -> Path:
    """Path of the shipped scenario file ``name`` (to read, copy and edit); ScenarioError for
    an unknown name."""
    shipped = list_scenarios()
    if name not in shipped:
        raise ScenarioError(
            f"scenario = {name!r} is unknown; shipped: {', '.join(shipped)}"
            f"{_did_you_mean(name, shipped)} (or give the path of a .toml file)"
        )
    return Path(str(_data_dir().joinpath(f"{name}.toml")))


def get_scenario(
    name: str | os.PathLike[str],
    method: str | Method | None = None,
    preset: str = BASE_PRESET,
) -> Scenario:
    """The scenario ``name`` (shipped name or path) with ``params`` = ``preset`` for ``method``.

    ScenarioError (a ValueError) for an unknown scenario or preset; ValueError for an unknown
    method.
    """
    m = None if method is None else method_from_name(method)
    sc = load_scenario(name)
    sc.params = sc.preset(preset, m)
    return sc


def paper_scenario(method: str | Method = "proposed") -> Scenario:
    """Section A of the paper (``data/paper.toml``): p_d = (0.5 t, -10 sin(0.05 t)),
    start (-10, -8, pi/2), 300 s, three obstacles; ``params`` is the paper preset."""
    return get_scenario("paper", method)


def paper_params(method: str | Method = "proposed") -> ControllerParams:
    """Section A parameters of the paper (iota = 4 and mu_2 = 0.2 fixed by the reproduction)."""
    return load_scenario("paper").preset(BASE_PRESET, method)


def paper_obstacles() -> list[Obstacle]:
    """p1 = (40, 5), p2 = (70, -10) static; p3(t) = (170 - 0.2 t, 0); R_o = 1.5, rho_o = 2.5."""
    return load_scenario("paper").obstacles


#: Scenario factories by shipped name (each takes the method, and optionally the preset).
SCENARIOS: dict[str, Callable[..., Scenario]] = {
    name: functools.partial(get_scenario, name) for name in list_scenarios()
}


# ------------------------------------------------------------------------------ parsing ---
# One parser and one writer, in C++ (include/safetrack/io/scenario_file.hpp, toml++), shared
# with safetrack-bridge --config: this module only turns their result into a Scenario.


def _did_you_mean(key: Any, allowed: Any) -> str:
    """" (did you mean 'x'?)" from the C++ suggestion (_core.closest_match), or ""."""
    if not isinstance(key, str):
        return ""
    close = _core.closest_match(key, [str(a) for a in allowed])
    return f" (did you mean {close!r}?)" if close is not None else ""


#: Every ControllerParams field and how the file spells it (number, number_or_inf, int, enum,
#: array4, perf), in declaration order (from the C++ field table, params.hpp).
CONTROLLER_FIELDS: dict[str, str] = {f["name"]: f["kind"] for f in ControllerParams.fields()}

#: Deepest nesting of tables / arrays a scenario file may have (the schema needs 4; C++ kMaxDepth).
MAX_DEPTH = 16


def controller_toml(params: ControllerParams, table: str = "controller") -> str:
    """``params`` as a TOML table ``[table]`` (e.g. ``"presets.robust"``) with every field,
    written by the C++ writer (toml++); :func:`load_scenario` reads it back to the same bits
    (``u_max = "inf"`` for no limit)."""
    return _core.controller_toml(params, table)


def controller_toml_values(params: ControllerParams) -> dict[str, str]:
    """Every ControllerParams field as its TOML value text, in declaration order (the spelling
    of :func:`controller_toml` and of the bridge's ``--print-config``)."""
    values = dict(
        line.split(" = ", 1) for line in controller_toml(params).splitlines() if " = " in line
    )
    return {key: values[key] for key in CONTROLLER_FIELDS}


def _parse_text(text: str, source: Path) -> Scenario:
    d = _core.parse_scenario_text(text, str(source), list(RESERVED_TABLES))
    return Scenario(
        name=d["name"],
        params=d["presets"][BASE_PRESET].copy(),
        reference=d["reference"],
        obstacles=d["obstacles"],
        initial_pose=d["initial_pose"],
        t0=d["t0"],
        t_final=d["t_final"],
        dt=d["dt"],
        description=d["description"].strip(),
        presets=d["presets"],
        wheels=d["wheels"],
        source=source,
        robot_name=d["robot_name"],
        obstacle_names=d["obstacle_names"],
        extra=d["extra"],
    )


# ------------------------------------------------------------------------------ geometry ---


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
