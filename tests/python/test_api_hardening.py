"""Python API hardening (issue 9): no unfiltered command from a forgotten obstacle list,
bounded simulate(substeps=...), scenario files that cannot crash the loader, and shape or value
errors of the bindings that name the function and the argument."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import safetrack as st
from safetrack.scenarios import ScenarioError, get_scenario, load_scenario


def test_step_with_obstacles_none_is_an_error() -> None:
    sc = get_scenario("experiment")
    c = st.Controller(sc.params)
    pose, p_d, v_d = [0.0, -0.5, 1.5707963267948966], [0.4, -0.2], [0.0, 0.08]
    c.reset(0.0, pose, p_d, v_d, sc.obstacles)
    with pytest.raises(TypeError, match="obstacles = None"):
        c.step(0.0, pose, p_d, v_d, None, 0.01)
    c.step(0.0, pose, p_d, v_d, [], 0.01)  # [] is "no obstacles"
    cmd = c.step(0.01, pose, p_d, v_d, sc.obstacles, 0.01)
    assert abs(cmd.u) > 0.0 and abs(cmd.u) <= 0.4  # the filtered command, within u_max


def test_simulate_substeps_is_bounded() -> None:
    sc = get_scenario("experiment")
    for bad in (0, -1, 10**6, 2**31 - 1):
        with pytest.raises(ValueError, match="substeps"):
            st.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose, t_final=0.1,
                        dt=0.01, substeps=bad)
    r = st.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose, t_final=0.1,
                    dt=0.01, substeps=100000)
    assert r.steps > 0


def _scenario_text(extra_controller: str = "", extra: str = "") -> str:
    text = Path(str(load_scenario("experiment").source)).read_text()
    text = text.replace("[controller]\n", "[controller]\n" + extra_controller, 1)
    return text + extra


@pytest.mark.parametrize("value", ["-1", "0", "10000000000"])
def test_max_obstacles_out_of_range_is_a_scenario_error(tmp_path: Path, value: str) -> None:
    p = tmp_path / "bad.toml"
    text = re.sub(r"^max_obstacles = .*$", "", _scenario_text(), flags=re.M)
    p.write_text(text.replace("[controller]\n", f"[controller]\nmax_obstacles = {value}\n", 1))
    with pytest.raises(ScenarioError, match=r"controller\.max_obstacles.*allowed: \[1, 1000000\]"):
        load_scenario(p)


@pytest.mark.parametrize("depth", [40, 100_000])
def test_deep_nesting_is_a_scenario_error(tmp_path: Path, depth: int) -> None:
    p = tmp_path / "deep.toml"
    p.write_text(_scenario_text(extra="\n[bridge]\nx = " + "[" * depth + "]" * depth + "\n"))
    with pytest.raises(ScenarioError, match="nested"):
        load_scenario(p)


# ---- shape and value errors name the argument (issue 9) --------------------------------------

_POSE, _P_D, _V_D = [-10.0, -8.0, math.pi / 2], [0.0, 0.0], [0.5, -0.5]


def _controller() -> st.Controller:
    c = st.Controller(st.ControllerParams())
    c.reset(0.0, _POSE, _P_D, _V_D)
    return c


def _call(fn: str, arg: str, value: Any) -> Any:
    """Call the bound function `fn` with `value` for argument `arg` (the others valid)."""
    pose, p_d, v_d = _POSE, _P_D, _V_D
    if fn.startswith("Controller."):
        args = {"pose": pose, "p_d": p_d, "v_d": v_d, arg: value}
        method = fn.split(".")[1].rstrip("()")
        c = _controller() if method != "reset" else st.Controller(st.ControllerParams())
        if method == "set_eta":
            return c.set_eta(value)
        if method == "step":
            return c.step(0.0, args["pose"], args["p_d"], args["v_d"], [], 1e-3)
        return getattr(c, method)(0.0, args["pose"], args["p_d"], args["v_d"])
    calls: dict[str, Callable[[Any], Any]] = {
        "simulate(): initial_pose": lambda v: st.simulate(
            st.ControllerParams(), st.Sinusoid(), [], v, t_final=0.01, dt=1e-3),
        "Obstacle(): position": lambda v: st.Obstacle(v),
        "Obstacle(): velocity": lambda v: st.Obstacle([0.0, 0.0], velocity=v),
        "Obstacle.position: position": lambda v: setattr(st.Obstacle([0.0, 0.0]), "position", v),
        "Line(): start": lambda v: st.Line(v),
        "Line(): velocity": lambda v: st.Line([0.0, 0.0], v),
        "Circle(): center": lambda v: st.Circle(v),
        "Lemniscate(): center": lambda v: st.Lemniscate(v),
        "tracking_errors(): pose": lambda v: st.tracking_errors(v, p_d),
        "tracking_errors(): p_d": lambda v: st.tracking_errors(pose, v),
        "unicycle_derivative(): pose": lambda v: st.unicycle_derivative(v, 1.0, 0.0),
        "integrate_rk4(): pose": lambda v: st.integrate_rk4(v, 1.0, 0.0, 0.1),
        "integrate_exact(): pose": lambda v: st.integrate_exact(v, 1.0, 0.0, 0.1),
        "reference_radial_speed(): v_d": lambda v: st.reference_radial_speed(0.0, v),
        "e1_dot(): v_d": lambda v: st.e1_dot(0.0, 0.0, v, 1.0),
        "phi_d_dot(): v_d": lambda v: st.phi_d_dot(1.0, 0.0, 0.0, v, 1.0),
        "cbf_row(): pose": lambda v: st.cbf_row(v, 1.0, st.Obstacle([5.0, 0.0]), 0.5),
        "cbf_joint_row(): pose": lambda v: st.cbf_joint_row(v, st.Obstacle([5.0, 0.0]), 0.5),
        "cbf_joint_rows(): pose": lambda v: st.cbf_joint_rows(v, [st.Obstacle([5.0, 0.0])], 0.5),
        "MecanumWheels.forward(): speeds": lambda v: st.MecanumWheels().forward(v),
        "DifferentialWheels.forward(): speeds": lambda v: st.DifferentialWheels().forward(v),
        "ControllerParams: tau_scale": lambda v: st.ControllerParams(tau_scale=v),
        "ControllerParams: tau_scale=": lambda v: setattr(st.ControllerParams(), "tau_scale", v),
    }
    return calls[f"{fn}: {arg}"](value)


#: (function, argument, length) of every bound array argument of a fixed length.
FIXED = [
    ("Controller.reset()", "pose", 3), ("Controller.reset()", "p_d", 2),
    ("Controller.reset()", "v_d", 2), ("Controller.step()", "pose", 3),
    ("Controller.step()", "p_d", 2), ("Controller.step()", "v_d", 2),
    ("Controller.evaluate()", "pose", 3), ("Controller.evaluate()", "p_d", 2),
    ("Controller.evaluate()", "v_d", 2), ("Controller.set_eta()", "eta", 4),
    ("simulate()", "initial_pose", 3), ("Obstacle()", "position", 2),
    ("Obstacle()", "velocity", 2), ("Obstacle.position", "position", 2),
    ("Line()", "start", 2), ("Line()", "velocity", 2), ("Circle()", "center", 2),
    ("Lemniscate()", "center", 2), ("tracking_errors()", "pose", 3),
    ("tracking_errors()", "p_d", 2), ("unicycle_derivative()", "pose", 3),
    ("integrate_rk4()", "pose", 3), ("integrate_exact()", "pose", 3),
    ("reference_radial_speed()", "v_d", 2), ("e1_dot()", "v_d", 2),
    ("phi_d_dot()", "v_d", 2), ("cbf_row()", "pose", 3), ("cbf_joint_row()", "pose", 3),
    ("cbf_joint_rows()", "pose", 3), ("MecanumWheels.forward()", "speeds", 4),
    ("DifferentialWheels.forward()", "speeds", 2), ("ControllerParams", "tau_scale", 4),
    ("ControllerParams", "tau_scale=", 4),
]


@pytest.mark.parametrize(("fn", "arg", "n"), FIXED, ids=[f"{f}:{a}" for f, a, _ in FIXED])
def test_wrong_shape_names_the_argument(fn: str, arg: str, n: int) -> None:
    name = arg.rstrip("=")
    for bad, got in (([1.0] * (n - 1), f"shape ({n - 1},)"), ([1.0] * (n + 1), f"shape ({n + 1},)"),
                     (np.zeros((n, 1)), f"shape ({n}, 1)"), ("abc", "str"), (None, "None"),
                     (1.0, "float")):
        with pytest.raises(TypeError) as err:
            _call(fn, arg, bad)
        msg = str(err.value)
        assert msg.startswith(f"{fn}: {name} must be a sequence of {n} "), msg
        assert msg.endswith(f"got {got}"), msg
    try:  # the right shape is accepted (the values may be refused later, not for the shape)
        _call(fn, arg, np.ones(n))
    except ValueError as exc:
        assert f"{name} must be" not in str(exc)


#: Arguments whose values must be finite at the call (ValueError naming them).
FINITE = [("Controller.reset()", "pose", 3), ("Controller.reset()", "p_d", 2),
          ("Controller.reset()", "v_d", 2), ("simulate()", "initial_pose", 3),
          ("Line()", "start", 2), ("Line()", "velocity", 2), ("Circle()", "center", 2),
          ("Lemniscate()", "center", 2)]


@pytest.mark.parametrize(("fn", "arg", "n"), FINITE, ids=[f"{f}:{a}" for f, a, _ in FINITE])
def test_non_finite_value_names_the_argument(fn: str, arg: str, n: int) -> None:
    for bad in (math.nan, math.inf, -math.inf):
        value = [0.5] * n
        value[n - 1] = bad
        with pytest.raises(ValueError) as err:
            _call(fn, arg, value)
        msg = str(err.value)
        assert msg.startswith(f"{fn}: {arg} must be a sequence of {n} finite numbers"), msg
        assert msg.endswith(f"got [{', '.join(['0.5'] * (n - 1) + [repr(bad)])}]"), msg


def test_non_finite_values_elsewhere_are_reported_by_their_contract() -> None:
    """The other array arguments take any values: the controller's step and evaluate give the
    invalid_input status (real-time contract), Obstacle and ControllerParams are checked by
    validate() / reset() / Controller() naming the field, set_eta names the element, and the
    pure math functions propagate NaN like numpy."""
    c = _controller()
    for method in ("step", "evaluate"):
        args = (0.0, [math.nan, 0.0, 0.0], _P_D, _V_D, [])
        cmd = c.step(*args, 1e-3) if method == "step" else c.evaluate(*args)
        assert cmd.status & st.status.invalid_input and (cmd.u, cmd.w) == (0.0, 0.0)
    with pytest.raises(ValueError, match="position"):
        st.Obstacle([math.nan, 0.0]).validate()
    with pytest.raises(ValueError, match="velocity"):
        c.reset(0.0, _POSE, _P_D, _V_D, [st.Obstacle([5.0, 5.0], velocity=[0.0, math.inf])])
    with pytest.raises(ValueError, match="tau_scale"):
        st.Controller(st.ControllerParams(tau_scale=[1.0, math.nan, 1.0, 1.0]))
    with pytest.raises(ValueError, match=r"eta\[1\] = nan"):
        c.set_eta([0.0, math.nan, 0.0, 0.0])
    assert np.isnan(st.integrate_rk4([math.nan, 0.0, 0.0], 1.0, 0.0, 0.1)).any()


@pytest.mark.parametrize(("fn", "call"), [
    ("Controller.step()", lambda c, o: c.step(0.0, _POSE, _P_D, _V_D, o, 1e-3)),
    ("Controller.evaluate()", lambda c, o: c.evaluate(0.0, _POSE, _P_D, _V_D, o)),
    ("Controller.reset()", lambda c, o: c.reset(0.0, _POSE, _P_D, _V_D, o)),
    ("simulate()", lambda c, o: st.simulate(st.ControllerParams(), st.Sinusoid(), o, _POSE,
                                            t_final=0.01, dt=1e-3)),
    ("cbf_joint_rows()", lambda c, o: st.cbf_joint_rows(_POSE, o, 0.5)),
])
def test_bad_obstacle_sequence_names_the_argument(fn: str, call: Callable[..., Any]) -> None:
    c = _controller()
    for bad, got in (([st.Obstacle([5.0, 0.0]), 1.0], "list"), ("abc", "str"), (3, "int")):
        with pytest.raises(TypeError, match=re.escape(f"{fn}: obstacles must be a sequence of "
                                                      f"Obstacle") + ".*" + f"got {got}$"):
            call(c, bad)


def test_bad_reference_names_the_argument() -> None:
    def run(ref: Any) -> Any:
        return st.simulate(st.ControllerParams(), ref, [], _POSE, t_final=0.01, dt=1e-3)

    for bad, got in (("sinusoid", "str"), (None, "NoneType"), ([1.0, 2.0], "list"),
                     (st.Obstacle([5.0, 0.0]), "Obstacle")):
        with pytest.raises(TypeError, match=re.escape("simulate(): reference must be a "
                                                      "trajectory (Sinusoid") + f".*got {got}$"):
            run(bad)
    for good in (st.Sinusoid(), st.Line(), st.Trajectory(st.Circle())):
        assert len(run(good)) == 10


def _solve(*rows: Any) -> Any:
    return st.JointFilter(capacity=2).solve(0.0, 0.0, *rows)


@pytest.mark.parametrize(("fn", "arg", "call"), [
    ("JointFilter.solve()", "a_u", lambda v: _solve(v, [0.0], [0.0])),
    ("JointFilter.solve()", "a_w", lambda v: _solve([0.0], v, [0.0])),
    ("JointFilter.solve()", "b", lambda v: _solve([0.0], [0.0], v)),
    ("filter_angular_speed()", "a", lambda v: st.filter_angular_speed(0.0, v, [0.0])),
    ("filter_angular_speed()", "b", lambda v: st.filter_angular_speed(0.0, [0.0], v)),
])
def test_bad_row_arrays_name_the_argument(fn: str, arg: str, call: Callable[[Any], Any]) -> None:
    for bad, got in ((np.zeros((1, 1)), "shape (1, 1)"), ("abc", "str"), (None, "None"),
                     (0.0, "float")):
        with pytest.raises(TypeError, match=re.escape(f"{fn}: {arg} must be a 1-D sequence of "
                                                      f"numbers, got {got}") + "$"):
            call(bad)
    call([0.0])  # accepted
    with pytest.raises(ValueError, match=r"not finite"):
        call([math.nan])
