"""Each schema declared once (issue 10): the C++ field table of ControllerParams drives the
bindings (init, attributes, replace, copy, pickle, repr), validation and both TOML directions;
the step record drives SimulationResult, Diagnostics.record() and the CSV; status bits and
method names come from C++."""

from __future__ import annotations

import copy
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import safetrack as st
from safetrack.metrics import CSV_COLUMNS
from safetrack.scenarios import (
    CONTROLLER_FIELDS,
    METHOD_NAMES,
    ScenarioError,
    controller_toml,
    load_scenario,
)

FIELDS = st.ControllerParams.fields()
NAMES = [f["name"] for f in FIELDS]


def _other_value(f: dict[str, Any]) -> Any:
    """A valid value of the field different from its default."""
    kind, default = f["kind"], f["default"]
    if kind == "perf":  # keeps the paper's initial errors inside their funnels
        return st.PerformanceParams(
            rho_0=default.rho_0, rho_inf=default.rho_inf, mu=0.5 * default.mu,
            delta_r=0.5 * default.delta_r + 0.25, delta_l=default.delta_l,
        )  # fmt: skip
    if kind == "enum":
        return [n for n in f["allowed"] if n != default][-1]
    if kind == "array4":
        return [0.5 + x for x in default]
    if kind == "int":
        return default // 2
    if default == 0.0:  # the declared sensing of the safe law
        return 0.25
    return 7.0 if default == float("inf") else 0.5 * default


def _bad_value(f: dict[str, Any]) -> tuple[Any, str]:
    """An invalid value of the field, and the name the error must carry."""
    kind, name = f["kind"], f["name"]
    if kind == "perf":
        return st.PerformanceParams(mu=-1.0), f"{name}.mu"
    if kind == "array4":
        return [1.0, 1.0, 1.0, -1.0], f"{name}[2l]"
    if kind == "int":
        return 0 if f["lo"] > 0 else int(f["hi"]) + 1, name
    return float("nan"), name


def _same(a: Any, b: Any) -> bool:
    return bool(np.all(np.asarray(a) == np.asarray(b))) if isinstance(a, np.ndarray) else a == b


def _paper_head() -> str:
    """paper.toml up to its [controller] table (scenario, reference, robot, obstacles)."""
    text = load_scenario("paper").source.read_text(encoding="utf-8")  # type: ignore[union-attr]
    return re.split(r"^\[controller\]$", text, flags=re.M)[0]


def _paper_controller_edit(name: str, value: str) -> str:
    """paper.toml with ``name = value`` in its [controller] table."""
    text = load_scenario("paper").source.read_text(encoding="utf-8")  # type: ignore[union-attr]
    head, tail = re.split(r"^\[controller\]$", text, flags=re.M)
    if re.search(rf"^{name} = ", tail, flags=re.M):
        tail = re.sub(rf"^{name} = [^\n]*", f"{name} = {value}", tail, count=1, flags=re.M)
    else:
        tail = f"\n{name} = {value}" + tail
    return head + "[controller]" + tail


def _changed_params() -> st.ControllerParams:
    p = st.ControllerParams()
    for f in FIELDS:
        setattr(p, f["name"], _other_value(f))
    return p


def test_table_matches_the_bound_attributes() -> None:
    public = {k for k in dir(st.ControllerParams()) if not k.startswith("_")}
    attributes = {k for k in public if not callable(getattr(st.ControllerParams(), k))}
    assert set(NAMES) == attributes
    assert list(CONTROLLER_FIELDS) == NAMES
    for f in FIELDS:
        assert f["doc"] and f["unit"] and f["range"]
        assert f["kind"] in ("number", "number_or_inf", "int", "enum", "array4", "perf")
    assert [f["name"] for f in st.PerformanceParams.fields()] == [
        "rho_0", "rho_inf", "mu", "delta_r", "delta_l"]  # fmt: skip
    # Every keyword of __init__ is a field, with the C++ default.
    for f in FIELDS:
        assert _same(getattr(st.ControllerParams(), f["name"]),
                     getattr(st.ControllerParams(**{f["name"]: f["default"]}), f["name"]))


@pytest.mark.parametrize("name", NAMES)
def test_every_field_round_trips(name: str, tmp_path: Path) -> None:
    f = next(f for f in FIELDS if f["name"] == name)
    value = _other_value(f)
    default = st.ControllerParams()
    p = default.replace(**{name: value})
    assert not _same(getattr(p, name), getattr(default, name))
    p.validate()
    assert _same(getattr(st.ControllerParams(**{name: value}), name), getattr(p, name))
    assert pickle.loads(pickle.dumps(p)) == p
    assert copy.deepcopy(p) == p and p.copy() == p
    assert p != default
    assert f"{name}=" in repr(p)
    # TOML: written from the table, read back by the scenario loader.
    path = tmp_path / "p.toml"
    path.write_text(_paper_head() + controller_toml(p), encoding="utf-8")
    assert load_scenario(path).params == p


@pytest.mark.parametrize("name", NAMES)
def test_every_field_rejects_a_bad_value(name: str, tmp_path: Path) -> None:
    f = next(f for f in FIELDS if f["name"] == name)
    if f["kind"] == "enum":
        with pytest.raises(ValueError, match=rf"^{name} = 'nope' is not a valid name; allowed: "):
            st.ControllerParams(**{name: "nope"})
    else:
        value, shown = _bad_value(f)
        p = st.ControllerParams(**{name: value})
        with pytest.raises(ValueError, match=rf"^{re.escape(shown)} = .* is out of range; "
                                             r"allowed: "):
            p.validate()
        with pytest.raises(ValueError, match=re.escape(shown)):
            st.Controller(p)
    # A value of the wrong type in a file names the key path.
    path = tmp_path / "bad.toml"
    path.write_text(_paper_controller_edit(name, "true"), encoding="utf-8")
    with pytest.raises(ScenarioError, match=rf"controller\.{name}: expected"):
        load_scenario(path)


def test_all_fields_at_once_through_toml(tmp_path: Path) -> None:
    p = _changed_params()
    p.validate()
    path = tmp_path / "all.toml"
    path.write_text(_paper_head() + controller_toml(p) + "\n" + controller_toml(p, "presets.same"),
                    encoding="utf-8")
    sc = load_scenario(path)
    assert sc.params == p
    assert sc.presets["same"] == p


def test_enums_and_status_bits_come_from_cpp() -> None:
    assert METHOD_NAMES == ("proposed", "inflexible", "no_filter", "safe")
    assert tuple(st.Method.__members__) == METHOD_NAMES
    bits = st.status.bits
    assert tuple(bits) == ("invalid_input", "not_reset", "too_many_obstacles", "e1_floor",
                           "e2_singular", "bound_violation", "filter_infeasible", "u_saturated",
                           "w_saturated", "filter_active", "numerical_failure", "escape")
    assert sorted(bits.values()) == [1 << i for i in range(len(bits))]
    for name, value in bits.items():
        assert st.Status[name] == value
        assert st.status.bit_name(value) == name
        assert st.status.docs[name]
    assert st.Status.zero_command == st.status.zero_command
    assert st.Status.guarantee_lost == st.status.guarantee_lost


def test_one_spelling_per_signal() -> None:
    sc = load_scenario("paper")
    r = st.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose, t_final=0.02,
                    dt=1e-3)
    columns = st.SimulationResult.schema()
    names = [c["name"] for c in columns]
    assert set(names) == set(r.as_dict())
    assert CSV_COLUMNS == tuple(c["name"] for c in columns if not c["per_obstacle"])
    # Re-run the steps by hand: Diagnostics.record() is SimulationResult's row.
    ctrl = st.Controller(sc.params)
    pose = np.array(sc.initial_pose, dtype=float)
    ctrl.reset(0.0, pose, *sc.reference.sample(0.0), sc.obstacles)
    for k in range(3):
        t = k * 1e-3
        cmd = ctrl.step(t, pose, *sc.reference.sample(t), [o.at(t) for o in sc.obstacles], 1e-3)
        d = ctrl.diagnostics
        row = d.record()
        assert list(row) == [c["name"] for c in columns
                             if not c["per_obstacle"] and c["dtype"] == "float64"]
        for name, value in row.items():
            assert getattr(r, name)[k] == value, name
            assert getattr(d, name) == value
        for c in columns:
            if c["per_obstacle"] and c["dtype"] == "float64":
                np.testing.assert_array_equal(getattr(d, c["name"]), getattr(r, c["name"])[k])
        assert r.status[k] == cmd.status
        pose = st.integrate_rk4(pose, cmd.u, cmd.w, 1e-3)
