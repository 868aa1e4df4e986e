"""Bit-exact fingerprint of a Scenario (every number as float.hex), for the parser regression
test of test_scenario_parser.py and its fixture data/scenario_fingerprints.json."""

from __future__ import annotations

from typing import Any

import numpy as np
import safetrack as st


def _h(x: float) -> str:
    return float(x).hex()


def _vec(a: Any) -> list[str]:
    return [_h(v) for v in np.asarray(a, dtype=float).reshape(-1)]


def params_fingerprint(p: st.ControllerParams) -> dict[str, Any]:
    out: dict[str, Any] = {}
    perf_fields = [f["name"] for f in st.PerformanceParams.fields()]
    for f in st.ControllerParams.fields():
        name, kind = f["name"], f["kind"]
        v = getattr(p, name)
        if kind == "perf":
            out[name] = {g: _h(getattr(v, g)) for g in perf_fields}
        elif kind == "enum":
            out[name] = v.name
        elif kind == "array4":
            out[name] = _vec(v)
        elif kind == "int":
            out[name] = int(v)
        else:
            out[name] = _h(v)
    return out


def fingerprint(sc: Any) -> dict[str, Any]:
    times = np.linspace(sc.t0, sc.t_final, 7)
    positions, velocities = sc.reference.sample_many(times)
    wheels = None
    if sc.wheels is not None:
        wheels = {"type": type(sc.wheels).__name__}
        for k in ("lx", "ly", "track_width", "radius", "max_wheel_speed"):
            if hasattr(sc.wheels, k):
                wheels[k] = _h(getattr(sc.wheels, k))
    return {
        "name": sc.name,
        "description": sc.description,
        "times": [_h(sc.t0), _h(sc.t_final), _h(sc.dt)],
        "initial_pose": _vec(sc.initial_pose),
        "reference": {"type": type(sc.reference).__name__, "positions": _vec(positions),
                      "velocities": _vec(velocities)},
        "robot_name": sc.robot_name,
        "wheels": wheels,
        "obstacles": [
            {"name": n, "position": _vec(o.position), "velocity": _vec(o.velocity),
             "radius": _h(o.radius), "margin": _h(o.margin), "beta": _h(o.beta)}
            for o, n in zip(sc.obstacles, sc.obstacle_names)
        ],
        "presets": {k: params_fingerprint(v) for k, v in sorted(sc.presets.items())},
        "extra": sc.extra,
    }


_LINE = 'type = "line"\nstart = [0.4, -0.2]\nvelocity = [0.0, 0.08]\n'
_WHEELS = 'type = "mecanum"\nlx = 0.1\nly = 0.1\nradius = 0.04\nmax_wheel_speed = 25.0\n'


def variants(experiment: str) -> dict[str, str]:
    """Edited copies of experiment.toml that exercise the other branches of the schema."""

    def edit(text: str, old: str, new: str) -> str:
        assert text.count(old) == 1, old
        return text.replace(old, new)

    return {
        "sampled": edit(experiment, _LINE, 'type = "sampled"\ntimes = [0.0, 20.0, 45.0]\n'
                        "positions = [[0.4, -0.2], [0.4, 1.4], [0.4, 3.4]]\n"),
        "sampled_velocities": edit(experiment, _LINE, 'type = "sampled"\ntimes = [0, 20, 45]\n'
                                   "positions = [[0.4, -0.2], [0.4, 1.4], [0.4, 3.4]]\n"
                                   "velocities = [[0.0, 0.08], [0.0, 0.1], [0.0, 0.3]]\n"),
        "circle": edit(experiment, _LINE, 'type = "circle"\ncenter = [0.4, 0.5]\nradius = 0.7\n'
                       "omega = 0.1\nphase = -1.5707963267948966\n"),
        "differential": edit(edit(experiment, _WHEELS, 'type = "differential"\n'
                                  'track_width = 0.3\nradius = 0.05\nmax_wheel_speed = "inf"\n'),
                             "u_max = 0.4\n", 'u_max = "inf"\n'),
        "integers": edit(edit(experiment, "t_final = 45.0", "t_final = 45"),
                         "radius = 0.12", "radius = 1"),
    }
