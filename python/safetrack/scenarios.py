"""Simulation scenarios, loaded from TOML files, and helpers to inspect them.

A :class:`Scenario` bundles everything :func:`safetrack.simulate` needs (parameters, reference,
obstacles, initial pose, time span and step) plus the named controller presets of its file and
the robot's wheels. The shipped scenarios live in ``safetrack/data/<name>.toml``:

- ``paper``: section A of the paper with every number explicit (``paper.toml`` documents the
  schema in its header comment);
- ``experiment``: the paper's lab test at lab scale (a mecanum robot, one static obstacle).

:func:`load_scenario` reads a shipped name or any ``.toml`` path and validates it: every problem
raises :class:`ScenarioError` naming the file and the full key path.
"""

from __future__ import annotations

import difflib
import functools
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, NoReturn, Union

import numpy as np

from . import _core
from ._core import (
    Circle,
    Controller,
    ControllerParams,
    DifferentialWheels,
    Lemniscate,
    Line,
    MecanumWheels,
    Method,
    Obstacle,
    PerformanceParams,
    SampledTrajectory,
    Sinusoid,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.9/3.10 only
    import tomli as tomllib

#: Any reference trajectory accepted by ``simulate``.
Reference = Union[Sinusoid, Line, Circle, Lemniscate, SampledTrajectory]

#: Wheel kinematics a scenario's robot may declare.
Wheels = Union[MecanumWheels, DifferentialWheels]

#: The controller variants of the paper's comparison, by name (bound from C++, enums.hpp).
METHOD_NAMES: tuple[str, ...] = tuple(Method.__members__)

#: The preset that is the file's [controller] table itself.
BASE_PRESET = "paper"

#: The preset every tool uses when none is named (simulate, hil, campaign, the bridge).
DEFAULT_PRESET = "robust"

#: Keyword arguments of ``Scenario.simulate`` that are simulation options, not parameters.
SIMULATION_OPTIONS: tuple[str, ...] = (
    "t0", "t_final", "dt", "integrator", "substeps", "record_every", "stop_on",
)

#: Top-level tables reserved for other consumers (the LCM bridge): passed through unvalidated
#: in :attr:`Scenario.extra`.
RESERVED_TABLES: tuple[str, ...] = ("lcm", "bridge")

_DATA = "data"


class ScenarioError(ValueError):
    """A scenario file (or name) is invalid; the message names the file and the key path."""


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


def _did_you_mean(key: str, allowed: Any) -> str:
    if not isinstance(key, str):
        return ""
    close = difflib.get_close_matches(key, [str(a) for a in allowed], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, dict):
        return "table"
    if isinstance(value, list):
        return "array"
    return type(value).__name__


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Reader:
    """Typed access to the parsed TOML with errors that name the file and the key path."""

    def __init__(self, source: Path) -> None:
        self.source = source

    def fail(self, path: str, message: str) -> NoReturn:
        where = f"{path}: " if path else ""
        raise ScenarioError(f"{self.source}: {where}{message}")

    def table(self, value: Any, path: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(path, f"expected a table, got {_type_name(value)} {_show(value)}")
        return value

    def keys(
        self,
        table: Mapping[str, Any],
        path: str,
        allowed: Sequence[str],
        required: Sequence[str] = (),
        context: str = "",
    ) -> None:
        prefix = f"{path}." if path else ""
        for key in table:
            if key not in allowed:
                self.fail(
                    f"{prefix}{key}",
                    f"unknown key{context}{_did_you_mean(key, allowed)}; allowed: "
                    f"{', '.join(allowed)}",
                )
        for key in required:
            if key not in table:
                self.fail(f"{prefix}{key}", "missing required key")

    def number(self, value: Any, path: str, *, allow_inf: bool = False) -> float:
        if isinstance(value, str) and allow_inf and value.strip().lower() in ("inf", "+inf"):
            return math.inf
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ' or "inf"' if allow_inf else ""
            self.fail(path, f"expected a number{hint}, got {_type_name(value)} {_show(value)}")
        f = float(value)
        if math.isnan(f):
            self.fail(path, "expected a number, got nan")
        if math.isinf(f) and not (allow_inf and f > 0):
            self.fail(path, f"expected a finite number, got {f}")
        return f

    def integer(self, value: Any, path: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, f"expected an integer, got {_type_name(value)} {_show(value)}")
        return int(value)

    def string(self, value: Any, path: str) -> str:
        if not isinstance(value, str):
            self.fail(path, f"expected a string, got {_type_name(value)} {_show(value)}")
        return value

    def vector(self, value: Any, path: str, n: int | None) -> np.ndarray:
        what = f"an array of {n} numbers" if n is not None else "an array of numbers"
        if not isinstance(value, list):
            self.fail(path, f"expected {what}, got {_type_name(value)} {_show(value)}")
        if n is not None and len(value) != n:
            self.fail(path, f"expected {what}, got an array of {len(value)}")
        return np.array([self.number(v, f"{path}[{k}]") for k, v in enumerate(value)])

    def points(self, value: Any, path: str) -> np.ndarray:
        if not isinstance(value, list):
            self.fail(path, f"expected an array of [x, y] pairs, got {_type_name(value)}")
        rows = [self.vector(v, f"{path}[{k}]", 2) for k, v in enumerate(value)]
        return np.array(rows).reshape(len(rows), 2)

    def choice(self, value: Any, path: str, allowed: Sequence[str]) -> str:
        text = self.string(value, path)
        if text not in allowed:
            self.fail(
                path,
                f"{text!r} is unknown{_did_you_mean(text, allowed)}; allowed: "
                f"{', '.join(allowed)}",
            )
        return text


# Schema of [controller] / [presets.<name>]: generated from the C++ field table (params.hpp).
_PERF_FIELDS: tuple[str, ...] = tuple(f["name"] for f in PerformanceParams.fields())
_ENUMS: dict[str, Any] = {
    f["name"]: getattr(_core, f["type"]) for f in ControllerParams.fields() if f["kind"] == "enum"
}
#: Every ControllerParams field and how the file spells it (number, number_or_inf, int, enum,
#: array4, perf), in declaration order.
CONTROLLER_FIELDS: dict[str, str] = {f["name"]: f["kind"] for f in ControllerParams.fields()}
_FIELDS: dict[str, dict[str, Any]] = {f["name"]: f for f in ControllerParams.fields()}


def _toml_float(v: float) -> str:
    if math.isinf(v) and v > 0:
        return '"inf"'
    text = repr(float(v))
    return text if any(c in text for c in ".en") else text + ".0"


def controller_toml_values(params: ControllerParams) -> dict[str, str]:
    """Every ControllerParams field as its TOML value text, in declaration order (the same
    spelling as the bridge's ``--print-config``; ``u_max = "inf"`` for no limit)."""
    out: dict[str, str] = {}
    for key, kind in CONTROLLER_FIELDS.items():
        value = getattr(params, key)
        if kind == "perf":
            inner = ", ".join(f"{f} = {_toml_float(getattr(value, f))}" for f in _PERF_FIELDS)
            out[key] = f"{{ {inner} }}"
        elif kind == "enum":
            out[key] = f'"{value.name}"'
        elif kind == "array4":
            out[key] = "[" + ", ".join(_toml_float(float(x)) for x in value) + "]"
        elif kind == "int":
            out[key] = str(int(value))
        else:
            out[key] = _toml_float(float(value))
    return out


def controller_toml(params: ControllerParams, table: str = "controller") -> str:
    """``params`` as a TOML table ``[table]`` (e.g. ``"presets.robust"``) with every field,
    readable again by :func:`load_scenario`."""
    body = "".join(f"{k} = {v}\n" for k, v in controller_toml_values(params).items())
    return f"[{table}]\n{body}"


def _apply_controller(
    rd: _Reader, table: dict[str, Any], path: str, base: ControllerParams
) -> ControllerParams:
    """``base`` with the fields of ``table`` changed (perf_1 / perf_2 fields merge)."""
    rd.keys(table, path, list(CONTROLLER_FIELDS))
    params = base.copy()
    for key, value in table.items():
        kp = f"{path}.{key}"
        kind = CONTROLLER_FIELDS[key]
        if kind == "perf":
            perf = rd.table(value, kp)
            rd.keys(perf, kp, _PERF_FIELDS)
            old = getattr(params, key)
            merged = {f: getattr(old, f) for f in _PERF_FIELDS}
            merged.update({f: rd.number(v, f"{kp}.{f}") for f, v in perf.items()})
            setattr(params, key, PerformanceParams(**merged))
        elif kind == "enum":
            enum = _ENUMS[key]
            name = rd.choice(value, kp, list(enum.__members__))
            setattr(params, key, getattr(enum, name))
        elif kind == "array4":
            params.tau_scale = rd.vector(value, kp, 4)
        elif kind == "int":
            n = rd.integer(value, kp)
            f = _FIELDS[key]
            if not f["lo"] <= n <= f["hi"]:  # the table's closed range (max_obstacles)
                rd.fail(kp, f"{n} is out of range; allowed: {f['range']}")
            setattr(params, key, n)
        else:
            setattr(params, key, rd.number(value, kp, allow_inf=(kind == "number_or_inf")))
    return params


_REFERENCE_FIELDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # type: (required fields, optional fields); names as in the Python classes.
    "sinusoid": (("vx", "amplitude", "omega", "x0", "y0"), ()),
    "line": (("start", "velocity"), ()),
    "circle": (("center", "radius", "omega"), ("phase",)),
    "lemniscate": (("center", "a", "omega"), ()),
    "sampled": (("times", "positions"), ("velocities",)),
}
_VECTOR2_FIELDS = ("start", "velocity", "center")


def _parse_reference(rd: _Reader, value: Any) -> Reference:
    table = rd.table(value, "reference")
    if "type" not in table:
        rd.fail("reference.type", "missing required key")
    kind = rd.choice(table["type"], "reference.type", list(_REFERENCE_FIELDS))
    required, optional = _REFERENCE_FIELDS[kind]
    fields = {k: v for k, v in table.items() if k != "type"}
    rd.keys(fields, "reference", ["type", *required, *optional], required,
            context=f" for type {kind!r}")
    args: dict[str, Any] = {}
    for key, v in fields.items():
        kp = f"reference.{key}"
        if key in _VECTOR2_FIELDS:
            args[key] = rd.vector(v, kp, 2)
        elif key == "times":
            args[key] = rd.vector(v, kp, None)
        elif key in ("positions", "velocities"):
            args[key] = rd.points(v, kp)
        else:
            args[key] = rd.number(v, kp)
    try:
        if kind == "sinusoid":
            return Sinusoid(**args)
        if kind == "line":
            return Line(**args)
        if kind == "circle":
            return Circle(**args)
        if kind == "lemniscate":
            return Lemniscate(**args)
        return SampledTrajectory(args["times"], args["positions"], args.get("velocities"))
    except ValueError as exc:
        rd.fail("reference", str(exc))


_WHEEL_FIELDS: dict[str, tuple[str, ...]] = {
    "mecanum": ("lx", "ly", "radius", "max_wheel_speed"),
    "differential": ("track_width", "radius", "max_wheel_speed"),
}


def _parse_wheels(rd: _Reader, value: Any) -> Wheels:
    path = "robot.wheels"
    table = rd.table(value, path)
    if "type" not in table:
        rd.fail(f"{path}.type", "missing required key")
    kind = rd.choice(table["type"], f"{path}.type", list(_WHEEL_FIELDS))
    names = _WHEEL_FIELDS[kind]
    fields = {k: v for k, v in table.items() if k != "type"}
    rd.keys(fields, path, ["type", *names], names, context=f" for type {kind!r}")
    args = {
        k: rd.number(v, f"{path}.{k}", allow_inf=(k == "max_wheel_speed"))
        for k, v in fields.items()
    }
    wheels: Wheels = MecanumWheels(**args) if kind == "mecanum" else DifferentialWheels(**args)
    try:
        wheels.validate()
    except ValueError as exc:
        rd.fail(path, str(exc))
    return wheels


def _parse_obstacles(rd: _Reader, value: Any) -> tuple[list[Obstacle], list[str | None]]:
    if not isinstance(value, list):
        rd.fail("obstacles", f"expected an array of tables ([[obstacles]]), got "
                             f"{_type_name(value)} {_show(value)}")
    obstacles: list[Obstacle] = []
    names: list[str | None] = []
    allowed = ("name", "position", "velocity", "radius", "margin", "beta")
    for k, item in enumerate(value):
        path = f"obstacles[{k}]"
        table = rd.table(item, path)
        rd.keys(table, path, allowed, ("position", "radius", "margin", "beta"))
        names.append(rd.string(table["name"], f"{path}.name") if "name" in table else None)
        velocity = (
            rd.vector(table["velocity"], f"{path}.velocity", 2)
            if "velocity" in table
            else np.zeros(2)
        )
        obstacle = Obstacle(
            position=rd.vector(table["position"], f"{path}.position", 2),
            velocity=velocity,
            radius=rd.number(table["radius"], f"{path}.radius"),
            margin=rd.number(table["margin"], f"{path}.margin"),
            beta=rd.number(table["beta"], f"{path}.beta"),
        )
        try:
            obstacle.validate()
        except ValueError as exc:
            rd.fail(path, str(exc))
        obstacles.append(obstacle)
    return obstacles, names


def _check_preset(
    rd: _Reader,
    name: str,
    section: str,
    params: ControllerParams,
    reference: Reference,
    obstacles: Sequence[Obstacle],
    pose: np.ndarray,
    t0: float,
) -> None:
    """Run the library's validation and the start-up check of ``reset`` on one preset."""
    try:
        controller = Controller(params)
    except ValueError as exc:
        raise ScenarioError(f"{rd.source}: preset {name!r} ([{section}]): {exc}") from None
    p_d, v_d = reference.sample(t0)
    try:
        controller.reset(t0, pose, p_d, v_d, [o.at(t0) for o in obstacles])
    except ValueError as exc:
        raise ScenarioError(
            f"{rd.source}: preset {name!r} ([{section}]) cannot start from robot.initial_pose: "
            f"{exc}"
        ) from None


_TOP_LEVEL: tuple[str, ...] = (
    "scenario", "reference", "robot", "obstacles", "controller", "presets", *RESERVED_TABLES,
)  # fmt: skip


#: Deepest nesting of tables / arrays a scenario file may have (the schema needs 4).
MAX_DEPTH = 16


def _check_depth(rd: _Reader, doc: Mapping[str, Any]) -> None:
    """ScenarioError naming the key path when tables / arrays nest deeper than MAX_DEPTH
    (iterative: a hostile file cannot exhaust the stack here or in an error message)."""
    stack: list[tuple[Any, str, int]] = [(doc, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if depth > MAX_DEPTH:
            rd.fail(path, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(value, dict):
            stack.extend((v, f"{path}.{k}" if path else str(k), depth + 1)
                         for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(value))


def _parse_text(text: str, source: Path) -> Scenario:
    rd = _Reader(source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: invalid TOML: nested too deeply") from None
    _check_depth(rd, doc)
    rd.keys(doc, "", _TOP_LEVEL, ("scenario", "reference", "robot", "controller"))

    sc = rd.table(doc["scenario"], "scenario")
    rd.keys(sc, "scenario", ("name", "description", "t0", "t_final", "dt"),
            ("name", "t_final", "dt"))
    name = rd.string(sc["name"], "scenario.name")
    description = rd.string(sc.get("description", ""), "scenario.description").strip()
    t0 = rd.number(sc.get("t0", 0.0), "scenario.t0")
    t_final = rd.number(sc["t_final"], "scenario.t_final")
    dt = rd.number(sc["dt"], "scenario.dt")
    if not dt > 0.0:
        rd.fail("scenario.dt", f"{dt:g} is out of range; allowed: (0, inf)")
    if not t_final > t0:
        rd.fail("scenario.t_final", f"{t_final:g} is out of range; must be > t0 = {t0:g}")

    reference = _parse_reference(rd, doc["reference"])

    robot = rd.table(doc["robot"], "robot")
    rd.keys(robot, "robot", ("name", "initial_pose", "wheels"), ("initial_pose",))
    pose = rd.vector(robot["initial_pose"], "robot.initial_pose", 3)
    robot_name = rd.string(robot["name"], "robot.name") if "name" in robot else None
    wheels = _parse_wheels(rd, robot["wheels"]) if "wheels" in robot else None

    obstacles, obstacle_names = _parse_obstacles(rd, doc.get("obstacles", []))

    base = _apply_controller(rd, rd.table(doc["controller"], "controller"), "controller",
                             ControllerParams())
    presets: dict[str, ControllerParams] = {BASE_PRESET: base}
    for pname, ptable in rd.table(doc.get("presets", {}), "presets").items():
        path = f"presets.{pname}"
        if pname == BASE_PRESET:
            rd.fail(path, f"the {BASE_PRESET!r} preset is the [controller] table itself; "
                          "put its values there")
        presets[pname] = _apply_controller(rd, rd.table(ptable, path), path, base)
    for pname, params in presets.items():
        section = "controller" if pname == BASE_PRESET else f"presets.{pname}"
        _check_preset(rd, pname, section, params, reference, obstacles, pose, t0)

    extra = {key: doc[key] for key in RESERVED_TABLES if key in doc}
    return Scenario(
        name=name,
        params=base.copy(),
        reference=reference,
        obstacles=obstacles,
        initial_pose=pose,
        t0=t0,
        t_final=t_final,
        dt=dt,
        description=description,
        presets=presets,
        wheels=wheels,
        source=source,
        robot_name=robot_name,
        obstacle_names=obstacle_names,
        extra=extra,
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
