"""Campaign families: TOML files describing random scenarios, and the sampler of one run.

A family file (schema in ``docs/campaigns.md``; shipped ones in ``safetrack/data/families``)
describes distributions: the reference (shape and parameter ranges), the obstacles (count,
radius, margin, speed, how close the reference passes), the start pose, dt, the duration, the
sensor and the scale (the scenario file whose presets and wheels apply). :func:`sample_run`
draws run ``index`` of a family for a campaign ``seed``: the draws come from numpy
``SeedSequence([seed, stable_hash(family name), index])``, so a run is the same whatever
engine, worker count or order runs it in.

Every layout satisfies, checked numerically before it is accepted (rejection sampling):

- each obstacle blocks the path: the reference's closest approach to its (moving) centre over
  the run is within ``obstacles.approach`` (default 0.3-0.95) times its safe radius R_o + rho_o;
- the safe discs are pairwise disjoint at every time of the run (exact for constant velocities);
- the start is outside every safe disc.
"""

from __future__ import annotations

import copy
import hashlib
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._core import Circle, Lemniscate, Line, Obstacle, SensorParams, Sinusoid

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.9/3.10 only
    import tomli as tomllib

_TWO_PI = 2.0 * math.pi

#: Shipped family names, in the order the docs and the baseline list them.
SHIPPED_ORDER: tuple[str, ...] = (
    "static", "moving", "shapes", "starts", "sampling", "sensing", "experiment", "latency",
    "mixed",
)
SCALES: tuple[str, ...] = ("paper", "experiment")
REFERENCE_TYPES: dict[str, tuple[str, ...]] = {
    "sinusoid": ("vx", "amplitude", "omega"),
    "line": ("speed", "heading"),
    "circle": ("radius", "speed"),
    "lemniscate": ("a", "speed"),
}
_TABLES: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # table: (required keys, optional keys)
    "family": (("name", "scale", "dt", "duration"), ("description",)),
    "reference": (("type",), tuple(REFERENCE_TYPES)),
    "obstacles": (("count", "radius", "margin", "beta"), ("speed", "approach", "window")),
    "start": (("distance",), ("bearing", "heading_error", "heading")),
    "sensing": ((), ("position_std", "heading_std", "delay", "drop_probability")),
}
_DEFAULTS: dict[str, dict[str, Any]] = {
    "obstacles": {"speed": 0.0, "approach": [0.3, 0.95], "window": [10.0, 10.0]},
    "start": {"bearing": [-math.pi, math.pi]},
    "sensing": {"position_std": 0.0, "heading_std": 0.0, "delay": 0.0, "drop_probability": 0.0},
}
_MAX_LAYOUT_TRIES = 200
_MAX_OBSTACLE_TRIES = 400


class FamilyError(ValueError):
    """A family file or name is invalid; the message names the file and the key path."""


# ------------------------------------------------------------------------------ loading ---


@dataclass(frozen=True)
class Family:
    """One family (or one variant of a family file): the merged tables of the file.

    ``label`` names it in results: the file's name, ``name/variant`` for a variant.
    ``base`` is the file's name (it seeds the layouts, so that the variants of a file share
    them), ``source`` the file it came from.
    """

    label: str
    base: str
    tables: Mapping[str, Any]
    source: str
    description: str = ""
    variant: str | None = None

    @property
    def scale(self) -> str:
        return str(self.tables["family"]["scale"])


def _data_dir() -> Any:
    return resources.files("safetrack").joinpath("data").joinpath("families")


def list_families() -> list[str]:
    """Names of the shipped families (``safetrack/data/families/*.toml``)."""
    names = [e.name[:-5] for e in _data_dir().iterdir() if e.name.endswith(".toml")]
    order = {n: i for i, n in enumerate(SHIPPED_ORDER)}
    return sorted(names, key=lambda n: (order.get(n, len(order)), n))


def _is_path(name: str) -> bool:
    return name.endswith(".toml") or os.sep in name or "/" in name


def load_families(name_or_path: str | os.PathLike[str]) -> list[Family]:
    """The families of a shipped name or a TOML file: one per ``[[variants]]`` entry, or one.

    FamilyError (a ValueError) names the file and key path of any problem.
    """
    if isinstance(name_or_path, os.PathLike) or _is_path(str(name_or_path)):
        path = Path(os.fspath(name_or_path))
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise FamilyError(f"{path}: cannot read family file: {exc.strerror}") from None
        source = str(path)
    else:
        shipped = list_families()
        if name_or_path not in shipped:
            raise FamilyError(
                f"family = {name_or_path!r} is unknown; shipped: {', '.join(shipped)} "
                "(or give the path of a .toml file)"
            )
        entry = _data_dir().joinpath(f"{name_or_path}.toml")
        text = entry.read_text(encoding="utf-8")
        source = str(entry)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FamilyError(f"{source}: invalid TOML: {exc}") from None
    return parse_family(doc, source)


def parse_family(doc: Mapping[str, Any], source: str = "<family>") -> list[Family]:
    """Validate a parsed family document; one Family per variant (or the file itself)."""
    doc = dict(doc)
    variants = doc.pop("variants", None)
    for key in doc:
        if key not in _TABLES:
            _fail(source, key, f"unknown table; allowed: {', '.join(_TABLES)}, variants")
    base = _check_tables(doc, source, "")
    name = base["family"]["name"]
    desc = str(base["family"].get("description", ""))
    if variants is None:
        return [Family(name, name, base, source, desc)]
    if not isinstance(variants, list) or not variants:
        _fail(source, "variants", "expected a non-empty array of tables ([[variants]])")
    out: list[Family] = []
    seen: set[str] = set()
    for k, v in enumerate(variants):
        path = f"variants[{k}]"
        if not isinstance(v, dict):
            _fail(source, path, "expected a table")
        v = dict(v)
        vname = v.pop("name", None)
        if not isinstance(vname, str) or not vname or "/" in vname:
            _fail(source, f"{path}.name", "expected a non-empty string without '/'")
        if vname in seen:
            _fail(source, f"{path}.name", f"duplicate variant {vname!r}")
        seen.add(vname)
        for key in v:
            if key not in _TABLES:
                _fail(source, f"{path}.{key}", f"unknown table; allowed: {', '.join(_TABLES)}")
            if not isinstance(v[key], dict):
                _fail(source, f"{path}.{key}", "expected a table")
        if "name" in v.get("family", {}):
            _fail(source, f"{path}.family.name", "a variant cannot rename the family")
        merged = copy.deepcopy(dict(doc))
        for key, table in v.items():
            merged.setdefault(key, {})
            merged[key] = {**merged[key], **table}
        tables = _check_tables(merged, source, f"{path} (merged): ")
        out.append(Family(f"{name}/{vname}", name, tables, source, desc, vname))
    return out


def _fail(source: str, path: str, message: str) -> None:
    raise FamilyError(f"{source}: {path}: {message}")


def _check_value(source: str, path: str, v: Any, *, low: float = -math.inf,
                 low_open: bool = False, integer: bool = False) -> None:
    """A number, [lo, hi] with lo <= hi, or {choice = [numbers]}; every number >= low."""
    def num(x: Any, p: str) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            _fail(source, p, f"expected a finite number, got {x!r}")
        if integer and not float(x).is_integer():
            _fail(source, p, f"expected an integer, got {x!r}")
        if x < low or (low_open and x == low):
            rng = f"({low:g}, inf)" if low_open else f"[{low:g}, inf)"
            _fail(source, p, f"{x!r} is out of range; allowed: {rng}")
        return float(x)

    if isinstance(v, dict):
        if set(v) != {"choice"} or not isinstance(v["choice"], list) or not v["choice"]:
            _fail(source, path, "expected { choice = [values...] } with a non-empty array")
        for k, x in enumerate(v["choice"]):
            num(x, f"{path}.choice[{k}]")
    elif isinstance(v, list):
        if len(v) != 2:
            _fail(source, path, f"expected [lo, hi], got an array of {len(v)}")
        lo, hi = num(v[0], f"{path}[0]"), num(v[1], f"{path}[1]")
        if lo > hi:
            _fail(source, path, f"[lo, hi] = {v!r} has lo > hi")
    else:
        num(v, path)


def _check_reference(ref: Mapping[str, Any], source: str, prefix: str) -> None:
    types = ref["type"] if isinstance(ref["type"], list) else [ref["type"]]
    if not types:
        _fail(source, prefix + "reference.type", "expected a type or a non-empty array")
    for ty in types:
        if ty not in REFERENCE_TYPES:
            _fail(source, prefix + "reference.type",
                  f"{ty!r} is unknown; allowed: {', '.join(REFERENCE_TYPES)}")
        table = ref.get(ty)
        p = f"{prefix}reference.{ty}"
        if not isinstance(table, dict):
            _fail(source, p, f"missing table [reference.{ty}] for type {ty!r}")
        for key in table:
            if key not in REFERENCE_TYPES[ty]:
                _fail(source, f"{p}.{key}",
                      f"unknown key; allowed: {', '.join(REFERENCE_TYPES[ty])}")
        for key in REFERENCE_TYPES[ty]:
            if key not in table:
                _fail(source, f"{p}.{key}", "missing required key")
            positive = key in ("vx", "speed", "radius", "a", "omega")
            _check_value(source, f"{p}.{key}", table[key], low=0.0 if positive else -math.inf,
                         low_open=positive)


def _check_tables(doc: Mapping[str, Any], source: str, prefix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for table, (required, optional) in _TABLES.items():
        t = doc.get(table)
        if t is None:
            if table in ("family", "reference", "obstacles", "start"):
                _fail(source, prefix + table, "missing required table")
            t = {}
        if not isinstance(t, dict):
            _fail(source, prefix + table, "expected a table")
        for key in t:
            if key not in required + optional:
                _fail(source, f"{prefix}{table}.{key}",
                      f"unknown key; allowed: {', '.join(required + optional)}")
        for key in required:
            if key not in t:
                _fail(source, f"{prefix}{table}.{key}", "missing required key")
        out[table] = {**_DEFAULTS.get(table, {}), **copy.deepcopy(t)}
    fam = out["family"]
    if not isinstance(fam["name"], str) or not fam["name"] or "/" in fam["name"]:
        _fail(source, prefix + "family.name", "expected a non-empty string without '/'")
    if fam["scale"] not in SCALES:
        _fail(source, prefix + "family.scale",
              f"{fam['scale']!r} is unknown; allowed: {', '.join(SCALES)}")
    _check_value(source, prefix + "family.dt", fam["dt"], low=0.0, low_open=True)
    _check_value(source, prefix + "family.duration", fam["duration"], low=0.0, low_open=True)
    _check_reference(out["reference"], source, prefix)
    obs = out["obstacles"]
    _check_value(source, prefix + "obstacles.count", obs["count"], low=0.0, integer=True)
    _check_value(source, prefix + "obstacles.radius", obs["radius"], low=0.0, low_open=True)
    _check_value(source, prefix + "obstacles.margin", obs["margin"], low=0.0)
    _check_value(source, prefix + "obstacles.beta", obs["beta"], low=0.0)
    _check_value(source, prefix + "obstacles.speed", obs["speed"], low=0.0)
    for key in ("approach", "window"):
        v = obs[key]
        if not (isinstance(v, list) and len(v) == 2):
            _fail(source, f"{prefix}obstacles.{key}", f"expected [lo, hi], got {v!r}")
        for j, x in enumerate(v):
            _check_value(source, f"{prefix}obstacles.{key}[{j}]", x, low=0.0)
    if obs["approach"][0] > obs["approach"][1]:
        _fail(source, prefix + "obstacles.approach", f"{obs['approach']!r} has lo > hi")
    if obs["approach"][1] >= 1.0:
        _fail(source, prefix + "obstacles.approach",
              f"{obs['approach']!r}: hi must be < 1 (the reference must enter the safe disc)")
    st = out["start"]
    _check_value(source, prefix + "start.distance", st["distance"], low=0.0, low_open=True)
    _check_value(source, prefix + "start.bearing", st["bearing"])
    has_e2, has_phi = "heading_error" in st, "heading" in st
    if has_e2 == has_phi:
        _fail(source, prefix + "start",
              "give exactly one of heading_error (|e2(0)| range) or heading = \"any\"")
    if has_phi and st["heading"] != "any":
        _fail(source, prefix + "start.heading", f"{st['heading']!r}: allowed: \"any\"")
    if has_e2:
        _check_value(source, prefix + "start.heading_error", st["heading_error"], low=0.0)
    sen = out["sensing"]
    for key in ("position_std", "heading_std", "delay"):
        _check_value(source, f"{prefix}sensing.{key}", sen[key], low=0.0)
    _check_value(source, prefix + "sensing.drop_probability", sen["drop_probability"], low=0.0)
    p = sen["drop_probability"]
    vals = p["choice"] if isinstance(p, dict) else (p if isinstance(p, list) else [p])
    if any(x >= 1.0 for x in vals):
        _fail(source, prefix + "sensing.drop_probability", f"{p!r}: allowed: [0, 1)")
    return out


# ----------------------------------------------------------------------------- sampling ---


def stable_hash(text: str) -> int:
    """A 64-bit hash of ``text`` that is the same on every platform and Python run."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little")


def run_seed_sequence(seed: int, family: str, index: int) -> np.random.SeedSequence:
    """The SeedSequence of run ``index`` of ``family`` in a campaign seeded ``seed``."""
    h = stable_hash(family)
    return np.random.SeedSequence([int(seed), h & 0xFFFFFFFF, h >> 32, int(index)])


def _draw(rng: np.random.Generator, v: Any, integer: bool = False) -> float:
    if isinstance(v, dict):
        return float(v["choice"][int(rng.integers(len(v["choice"])))])
    if isinstance(v, list):
        lo, hi = float(v[0]), float(v[1])
        if integer:
            return float(rng.integers(int(lo), int(hi) + 1))
        return lo if lo == hi else float(rng.uniform(lo, hi))
    return float(v)


@dataclass
class ObstacleSpec:
    """A constant-velocity obstacle: centre(t) = position + velocity t."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    radius: float
    margin: float
    beta: float

    def to_core(self) -> Obstacle:
        return Obstacle(list(self.position), velocity=list(self.velocity), radius=self.radius,
                        margin=self.margin, beta=self.beta)

    @property
    def safe_radius(self) -> float:
        return self.radius + self.margin


@dataclass
class RunSpec:
    """Everything one run needs, and every sampled parameter (``params()``)."""

    family: str
    seed: int
    index: int
    scale: str
    dt: float
    duration: float
    reference_type: str
    reference_args: dict[str, Any]
    obstacles: list[ObstacleSpec]
    initial_pose: tuple[float, float, float]
    start_distance: float
    start_bearing: float
    start_e2: float
    sensing: dict[str, float] = field(default_factory=dict)
    closest_approach: list[float] = field(default_factory=list)  #: / safe radius

    def reference(self) -> Sinusoid | Line | Circle | Lemniscate:
        return make_reference(self.reference_type, self.reference_args)

    def sensor(self) -> SensorParams | None:
        s = self.sensing
        if not s or (s["position_std"] == 0.0 and s["heading_std"] == 0.0
                     and s["delay_steps"] == 0 and s["drop_probability"] == 0.0):
            return None
        return SensorParams(position_std=s["position_std"], heading_std=s["heading_std"],
                            delay_steps=int(s["delay_steps"]),
                            drop_probability=s["drop_probability"], seed=int(s["seed"]))

    def params(self) -> dict[str, Any]:
        """The sampled parameters as flat columns (lists for per-obstacle values)."""
        ra = self.reference_args
        out: dict[str, Any] = {
            "scale": self.scale,
            "dt": self.dt,
            "duration": self.duration,
            "ref_type": self.reference_type,
        }
        for key in ("vx", "amplitude", "omega", "speed", "heading", "radius", "a"):
            out[f"ref_{key}"] = float(ra.get(key, math.nan))
        out.update({
            "n_obstacles": len(self.obstacles),
            "obs_x": [o.position[0] for o in self.obstacles],
            "obs_y": [o.position[1] for o in self.obstacles],
            "obs_vx": [o.velocity[0] for o in self.obstacles],
            "obs_vy": [o.velocity[1] for o in self.obstacles],
            "obs_radius": [o.radius for o in self.obstacles],
            "obs_margin": [o.margin for o in self.obstacles],
            "obs_beta": [o.beta for o in self.obstacles],
            "obs_approach": list(self.closest_approach),
            "x0": self.initial_pose[0],
            "y0": self.initial_pose[1],
            "phi0": self.initial_pose[2],
            "start_distance": self.start_distance,
            "start_bearing": self.start_bearing,
            "start_e2": self.start_e2,
        })
        s = self.sensing
        out.update({
            "position_std": float(s.get("position_std", 0.0)),
            "heading_std": float(s.get("heading_std", 0.0)),
            "delay_steps": int(s.get("delay_steps", 0)),
            "drop_probability": float(s.get("drop_probability", 0.0)),
            "sensor_seed": int(s.get("seed", 0)),
        })
        return out


def make_reference(kind: str, args: Mapping[str, Any]) -> Sinusoid | Line | Circle | Lemniscate:
    """The _core trajectory of a sampled reference."""
    if kind == "sinusoid":
        return Sinusoid(vx=args["vx"], amplitude=args["amplitude"], omega=args["omega"],
                        x0=0.0, y0=0.0)
    if kind == "line":
        h = args["heading"]
        return Line(start=[0.0, 0.0],
                    velocity=[args["speed"] * math.cos(h), args["speed"] * math.sin(h)])
    if kind == "circle":
        ph = args["phase"]
        c = [-args["radius"] * math.cos(ph), -args["radius"] * math.sin(ph)]
        return Circle(center=c, radius=args["radius"], omega=args["omega"], phase=ph)
    if kind == "lemniscate":
        return Lemniscate(center=[0.0, 0.0], a=args["a"], omega=args["omega"])
    raise FamilyError(f"reference type {kind!r} is unknown")


def _sample_reference(rng: np.random.Generator, ref: Mapping[str, Any]) -> tuple[str, dict]:
    types = ref["type"] if isinstance(ref["type"], list) else [ref["type"]]
    kind = str(types[int(rng.integers(len(types)))])
    t = ref[kind]
    if kind == "sinusoid":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return kind, {"vx": _draw(rng, t["vx"]), "amplitude": sign * _draw(rng, t["amplitude"]),
                      "omega": _draw(rng, t["omega"])}
    if kind == "line":
        return kind, {"speed": _draw(rng, t["speed"]), "heading": _draw(rng, t["heading"])}
    if kind == "circle":
        radius, speed = _draw(rng, t["radius"]), _draw(rng, t["speed"])
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return kind, {"radius": radius, "speed": speed, "omega": sign * speed / radius,
                      "phase": float(rng.uniform(-math.pi, math.pi))}
    a, speed = _draw(rng, t["a"]), _draw(rng, t["speed"])
    sign = 1.0 if rng.random() < 0.5 else -1.0
    return kind, {"a": a, "speed": speed, "omega": sign * speed / a}


def _reference_path(kind: str, args: Mapping[str, Any],
                    times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """p_d and p_d' on a time grid (numpy forms of the _core trajectories, for the layout
    checks only)."""
    t = times
    if kind == "sinusoid":
        w, amp, vx = args["omega"], args["amplitude"], args["vx"]
        pos = np.stack([vx * t, amp * np.sin(w * t)], axis=1)
        vel = np.stack([np.full_like(t, vx), amp * w * np.cos(w * t)], axis=1)
    elif kind == "line":
        h, sp = args["heading"], args["speed"]
        v = np.array([sp * math.cos(h), sp * math.sin(h)])
        pos, vel = np.outer(t, v), np.tile(v, (t.size, 1))
    elif kind == "circle":
        r, w, ph = args["radius"], args["omega"], args["phase"]
        a = w * t + ph
        c = np.array([-r * math.cos(ph), -r * math.sin(ph)])
        pos = c + r * np.stack([np.cos(a), np.sin(a)], axis=1)
        vel = r * w * np.stack([-np.sin(a), np.cos(a)], axis=1)
    else:
        a, w = args["a"], args["omega"]
        pos = np.stack([a * np.sin(w * t), 0.5 * a * np.sin(2 * w * t)], axis=1)
        vel = np.stack([a * w * np.cos(w * t), a * w * np.cos(2 * w * t)], axis=1)
    return pos, vel


def _min_linear_distance(dp: np.ndarray, dv: np.ndarray, t_end: float) -> float:
    """min over t in [0, t_end] of |dp + dv t|."""
    vv = float(dv @ dv)
    t = 0.0 if vv == 0.0 else min(max(-float(dp @ dv) / vv, 0.0), t_end)
    return float(np.hypot(*(dp + dv * t)))


def _sample_start(rng: np.random.Generator, st: Mapping[str, Any], p0: np.ndarray,
                  ref_heading: float) -> tuple[float, float, float, float, float, float]:
    """(x0, y0, phi0, distance, bearing, e2(0)) of a start pose."""
    dist = _draw(rng, st["distance"])
    bearing = _draw(rng, st["bearing"])
    ang = ref_heading + bearing
    x0, y0 = p0[0] + dist * math.cos(ang), p0[1] + dist * math.sin(ang)
    phi_d0 = math.atan2(p0[1] - y0, p0[0] - x0)
    if "heading" in st:
        phi0 = float(rng.uniform(-math.pi, math.pi))
        e2 = math.remainder(phi_d0 - phi0, _TWO_PI)
    else:
        e2 = _draw(rng, st["heading_error"]) * (1.0 if rng.random() < 0.5 else -1.0)
        phi0 = math.remainder(phi_d0 - e2, _TWO_PI)
    return float(x0), float(y0), float(phi0), dist, bearing, float(e2)


@dataclass
class _Path:
    kind: str
    args: Mapping[str, Any]
    times: np.ndarray
    points: np.ndarray
    duration: float


def _closest_approach(path: _Path, c0: np.ndarray, v: np.ndarray) -> float:
    """min over the run of |p_d(t) - (c0 + v t)| (exact for a line, on the grid otherwise)."""
    if path.kind == "line":
        p = path.points
        return _min_linear_distance(p[0] - c0, (p[1] - p[0]) / path.duration - v,
                                    path.duration)
    centres = c0 + np.outer(path.times, v)
    return float(np.hypot(*(path.points - centres).T).min())


def _place_obstacles(rng: np.random.Generator, obs_t: Mapping[str, Any], path: _Path,
                     start: np.ndarray, window: tuple[float, float]
                     ) -> tuple[list[ObstacleSpec], list[float]] | None:
    """The obstacles of one layout (None when one cannot be placed in its tries)."""
    a_lo, a_hi = float(obs_t["approach"][0]), float(obs_t["approach"][1])
    count = int(_draw(rng, obs_t["count"], integer=True))
    placed: list[ObstacleSpec] = []
    approaches: list[float] = []
    for _k in range(count):
        for _try in range(_MAX_OBSTACLE_TRIES):
            ob, _ = _draw_obstacle(rng, obs_t, path.kind, path.args, *window, a_lo, a_hi)
            c0, v = np.array(ob.position), np.array(ob.velocity)
            frac = _closest_approach(path, c0, v) / ob.safe_radius
            if not (a_lo <= frac <= a_hi):
                continue
            if _min_linear_distance(start - c0, -v, 0.0) <= ob.safe_radius:
                continue
            if any(_min_linear_distance(c0 - np.array(q.position), v - np.array(q.velocity),
                                        path.duration) <= ob.safe_radius + q.safe_radius
                   for q in placed):
                continue
            placed.append(ob)
            approaches.append(frac)
            break
        else:
            return None
    return placed, approaches


def _sample_sensing(rng: np.random.Generator, sen: Mapping[str, Any],
                    dt: float) -> dict[str, float]:
    delay = _draw(rng, sen["delay"])
    return {
        "position_std": _draw(rng, sen["position_std"]),
        "heading_std": _draw(rng, sen["heading_std"]),
        "delay_steps": int(round(delay / dt)),
        "drop_probability": _draw(rng, sen["drop_probability"]),
        "seed": int(rng.integers(0, 2**63)),
    }


def sample_run(family: Family, seed: int, index: int) -> RunSpec:
    """Run ``index`` of ``family`` for campaign ``seed`` (deterministic; see module doc).

    The layout draws are seeded from the file's name (``family.base``), so the variants of a
    file share their layouts; the sensor's seed is drawn from the variant's own label.
    """
    ss = run_seed_sequence(seed, family.base, index)
    r_ref, r_obs, r_start, r_time = (np.random.default_rng(s) for s in ss.spawn(4))
    sensor_rng = np.random.default_rng(run_seed_sequence(seed, family.label, index))
    tb = family.tables
    fam, obs_t = tb["family"], tb["obstacles"]
    dt = _draw(r_time, fam["dt"])
    duration = _draw(r_time, fam["duration"])
    kind, args = _sample_reference(r_ref, tb["reference"])
    n_grid = 2 if kind == "line" else max(2, int(round(duration / 0.05)) + 1)
    times = np.linspace(0.0, duration, n_grid)
    points, vel = _reference_path(kind, args, times)
    path = _Path(kind, args, times, points, duration)
    v0 = vel[0]
    ref_heading = math.atan2(v0[1], v0[0]) if np.hypot(*v0) > 0 else 0.0
    window = (float(obs_t["window"][0]), duration - float(obs_t["window"][1]))
    if window[1] <= window[0]:
        raise FamilyError(
            f"{family.source}: obstacles.window {obs_t['window']!r} leaves no time for an "
            f"obstacle in a run of {duration:g} s")
    for _attempt in range(_MAX_LAYOUT_TRIES):
        x0, y0, phi0, dist, bearing, e2 = _sample_start(r_start, tb["start"], points[0],
                                                        ref_heading)
        layout = _place_obstacles(r_obs, obs_t, path, np.array([x0, y0]), window)
        if layout is not None:
            break
    else:
        raise FamilyError(
            f"{family.source}: family {family.label!r}: could not place the obstacles of run "
            f"{index} in {_MAX_LAYOUT_TRIES} layouts (too many or too large for the path?)")
    return RunSpec(
        family=family.label, seed=int(seed), index=int(index), scale=family.scale, dt=dt,
        duration=duration, reference_type=kind, reference_args=args, obstacles=layout[0],
        initial_pose=(x0, y0, phi0), start_distance=dist, start_bearing=bearing, start_e2=e2,
        sensing=_sample_sensing(sensor_rng, tb["sensing"], dt), closest_approach=layout[1],
    )


def _draw_obstacle(rng: np.random.Generator, t: Mapping[str, Any], kind: str,
                   args: Mapping[str, Any], lo_w: float, hi_w: float, a_lo: float,
                   a_hi: float) -> tuple[ObstacleSpec, float]:
    radius = _draw(rng, t["radius"])
    margin = _draw(rng, t["margin"])
    beta = _draw(rng, t["beta"])
    speed = _draw(rng, t["speed"])
    heading = float(rng.uniform(-math.pi, math.pi))
    tc = float(rng.uniform(lo_w, hi_w))
    frac = float(rng.uniform(a_lo, a_hi))
    side = 1.0 if rng.random() < 0.5 else -1.0
    pv, vv = _reference_path(kind, args, np.array([tc]))
    p, v = pv[0], vv[0]
    n = np.array([-v[1], v[0]])
    nn = float(np.hypot(*n))
    n = n / nn if nn > 0 else np.array([0.0, 1.0])
    vel = np.array([speed * math.cos(heading), speed * math.sin(heading)])
    centre_tc = np.asarray(p) + side * frac * (radius + margin) * n
    c0 = centre_tc - vel * tc
    return ObstacleSpec((float(c0[0]), float(c0[1])), (float(vel[0]), float(vel[1])),
                        radius, margin, beta), tc


def describe_schema() -> Sequence[str]:
    """The tables and keys a family file may have (for error messages and docs)."""
    return [f"[{t}] {', '.join(r + o)}" for t, (r, o) in _TABLES.items()]
