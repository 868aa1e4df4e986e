"""Tests of the TOML scenario files (data/paper.toml, data/experiment.toml) and their loader."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import safetrack as st
from safetrack.metrics import run_metrics
from safetrack.scenarios import (
    CONTROLLER_FIELDS,
    SCENARIOS,
    Scenario,
    ScenarioError,
    closest_approach,
    closest_approaches,
    get_scenario,
    list_scenarios,
    load_scenario,
    paper_scenario,
)


def _shipped_text(name: str) -> str:
    sc = load_scenario(name)
    assert sc.source is not None
    return sc.source.read_text(encoding="utf-8")


def _public_fields(obj: Any) -> set[str]:
    return {k for k in dir(obj) if not k.startswith("_") and not callable(getattr(obj, k))}


# ------------------------------------------------------------------------- shipped files ---


def test_list_and_registry() -> None:
    assert list_scenarios() == ["experiment", "paper"]
    assert sorted(SCENARIOS) == list_scenarios()
    for name in list_scenarios():
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.source is not None and sc.source.name == f"{name}.toml"
        assert sc.preset_names() == ["paper", "robust", "safe"]
        assert SCENARIOS[name]().name == name


def test_schema_covers_every_controller_field() -> None:
    assert set(CONTROLLER_FIELDS) == _public_fields(st.ControllerParams())


def test_paper_preset_is_section_a() -> None:
    sc = load_scenario("paper")
    p = sc.preset("paper")
    assert sc.params == p
    # The file's values equal the library defaults (the paper's section A values) ...
    assert p == st.ControllerParams()
    # ... and each one is the value the paper (docs/derivations.md#paper-scenario) gives.
    assert (p.perf_1.rho_0, p.perf_1.rho_inf, p.perf_1.mu) == (13.0, 0.5, 0.2)
    assert (p.perf_2.rho_0, p.perf_2.rho_inf, p.perf_2.mu) == (1.0, 0.1, 0.2)  # mu_2 fixed
    for perf in (p.perf_1, p.perf_2):
        assert (perf.delta_r, perf.delta_l) == (0.6, 0.6)
    assert (p.kappa_1, p.kappa_2, p.l_1, p.l_2) == (0.5, 1.0, 0.2, 2.0)
    assert p.alpha == 0.5
    assert p.iota == 4.0  # not in the paper: fixed by the reproduction
    np.testing.assert_array_equal(p.tau_scale, [1.0, 1.0, 1.0, 1.0])
    assert p.tau_combination == st.TauCombination.sum
    assert p.surge_law == st.SurgeLaw.exact
    assert p.method == st.Method.proposed
    assert math.isinf(p.u_max) and math.isinf(p.w_max)

    assert (sc.t0, sc.t_final, sc.dt) == (0.0, 300.0, 1e-3)
    np.testing.assert_array_equal(sc.initial_pose, [-10.0, -8.0, 0.5 * math.pi])
    assert sc.reference == st.Sinusoid(vx=0.5, amplitude=-10.0, omega=0.05, x0=0.0, y0=0.0)
    assert sc.wheels is None
    expected = [((40.0, 5.0), (0.0, 0.0)), ((70.0, -10.0), (0.0, 0.0)), ((170.0, 0.0), (-0.2, 0.0))]
    assert len(sc.obstacles) == 3
    for o, (pos, vel) in zip(sc.obstacles, expected):
        np.testing.assert_array_equal(o.position, pos)
        np.testing.assert_array_equal(o.velocity, vel)
        assert (o.radius, o.margin, o.beta) == (1.5, 2.5, 1.0)  # R_o, rho_o fixed; beta_o = 1
    assert sc.safe_radii() == [4.0, 4.0, 4.0]
    assert sc.obstacle_names == ["p1", "p2", "p3"]


def test_paper_robust_preset_values() -> None:
    sc = load_scenario("paper")
    r = sc.preset("robust")
    base = sc.preset("paper")
    assert r.perf_1 == st.PerformanceParams(13.0, 0.5, 0.2, 0.6, 0.2)  # only delta_l merged
    assert r.perf_2 == base.perf_2
    np.testing.assert_array_equal(r.tau_scale, [2.0, 0.0, 1.0, 1.0])
    assert (r.iota, r.tau_max, r.u_max, r.w_max) == (10.0, 2.0, 3.0, 2.0)
    # Every other field is the paper's.
    changed = {"perf_1", "tau_scale", "iota", "tau_max", "u_max", "w_max"}
    for key in _public_fields(base) - changed:
        assert getattr(r, key) == getattr(base, key), key


def test_closest_approaches_round_trip(tmp_path: Path) -> None:
    shipped = load_scenario("paper")
    copy = tmp_path / "copy.toml"
    copy.write_text(_shipped_text("paper"), encoding="utf-8")
    for sc in (shipped, load_scenario(copy), load_scenario(str(copy))):
        got = [d for d, _ in closest_approaches(sc)]
        np.testing.assert_allclose(got, [2.105, 2.811, 3.415], atol=2e-3)
        assert all(d < r for d, r in zip(got, sc.safe_radii()))
    loaded = load_scenario(copy)
    assert loaded.source == copy
    for name in shipped.presets:
        assert loaded.presets[name] == shipped.presets[name]


def test_experiment_scenario() -> None:
    sc = load_scenario("experiment")
    assert len(sc.obstacles) == 1
    o = sc.obstacles[0]
    np.testing.assert_array_equal(o.position, [0.5, 1.2])
    np.testing.assert_array_equal(o.velocity, [0.0, 0.0])
    assert 0.1 <= o.radius <= 0.15 and 0.1 <= o.margin <= 0.2
    assert sc.dt in (0.01, 1.0 / 120.0)
    assert 10.0 <= sc.t_final - sc.t0 < 100.0
    d, t = closest_approach(sc.reference, o, sc.t0, sc.t_final)
    assert d < o.radius + o.margin  # the reference crosses the safe disc
    assert d == pytest.approx(0.1, abs=1e-6) and t == pytest.approx(17.5, abs=1e-3)

    assert isinstance(sc.wheels, st.MecanumWheels)
    w = sc.wheels
    assert (w.lx, w.ly, w.radius, w.max_wheel_speed) == (0.1, 0.1, 0.04, 25.0)
    for name in sc.preset_names():
        p = sc.preset(name)
        assert 0.1 <= p.u_max <= 0.9 and 1.0 <= p.w_max <= 5.0  # lab limits
        # No command within the limits saturates a wheel.
        for su, sw in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            cmd = w.command(su * p.u_max, sw * p.w_max)
            assert not cmd.saturated
            assert cmd.scale == 1.0
    r = sc.preset("robust")
    np.testing.assert_array_equal(r.tau_scale, [0.25, 0.0, 1.0, 1.0])
    assert (r.perf_1.delta_l, r.iota, r.tau_max) == (0.2, 12.0, 2.0)


# ------------------------------------------------------------------ robust presets meet ---


def _assert_objectives(sc: Scenario, params: st.ControllerParams, dt: float,
                       recover_below: float, u_after_5s: float, w_after_5s: float) -> None:
    res = st.simulate(params, sc.reference, sc.obstacles, sc.initial_pose,
                      t_final=sc.t_final, dt=dt, t0=sc.t0)
    m = run_metrics(res, sc)
    assert res.completed, m["failure"]
    assert min(m["min_h"]) >= 0.0
    assert min(m["min_clearance"]) >= 0.0
    assert m["worst_margin_e1"] > 0.0 and m["worst_margin_e2"] > 0.0  # inside flexible bands
    e1, e2 = np.asarray(res.e1), np.asarray(res.e2)
    assert np.all((np.asarray(res.e1_lower) < e1) & (e1 < np.asarray(res.e1_upper)))
    assert np.all((np.asarray(res.e2_lower) < e2) & (e2 < np.asarray(res.e2_upper)))
    status = np.asarray(res.status)
    assert not np.any(status & st.status.filter_infeasible)
    assert not np.any(status & st.status.guarantee_lost)
    assert m["infeasible_steps"] == 0 and not m["nonfinite"]
    assert m["max_abs_u"] <= params.u_max and m["max_abs_w"] <= params.w_max
    assert m["max_abs_u_after_5s"] <= u_after_5s and m["max_abs_w_after_5s"] <= w_after_5s
    # Tracking recovers after each obstacle: e1 gets back below the threshold after the robot's
    # closest approach to it.
    t = np.asarray(res.t)
    dist = np.asarray(res.distance)
    for k in range(len(sc.obstacles)):
        i = int(np.nanargmin(dist[:, k]))
        assert np.any(e1[i:] < recover_below), (k, float(t[i]))
    assert m["final_e1"] < recover_below


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_paper_robust_meets_objectives(dt: float) -> None:
    sc = load_scenario("paper")
    _assert_objectives(sc, sc.preset("robust"), dt, recover_below=1.0, u_after_5s=3.0,
                       w_after_5s=2.0)


@pytest.mark.parametrize("dt", [None, 1e-3, 0.02])
def test_experiment_robust_meets_objectives(dt: float | None) -> None:
    sc = load_scenario("experiment")
    p = sc.preset("robust")
    _assert_objectives(sc, p, sc.dt if dt is None else dt, recover_below=0.03,
                       u_after_5s=p.u_max, w_after_5s=p.w_max)


def test_experiment_paper_preset_loses_e2_bound() -> None:
    # The paper's structure at lab scale shows the paper's failure: e1 decays towards 0, and
    # e2 reaches its bound shortly after the CBF first acts, before any collision.
    sc = load_scenario("experiment")
    res = st.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                      t_final=sc.t_final, dt=sc.dt)
    m = run_metrics(res, sc)
    assert not res.completed
    assert "bound_violation" in m["failure"]["kind"]
    assert m["first_filter_active_time"] is not None
    assert 0.0 < m["failure"]["time"] - m["first_filter_active_time"] < 1.0
    assert m["worst_margin_e2"] <= 0.0
    assert min(m["min_clearance"]) > 0.0


# ---------------------------------------------------------------------------- API compat ---


def test_get_scenario_and_preset() -> None:
    sc = get_scenario("experiment", "inflexible", preset="robust")
    assert sc.params.method == st.Method.inflexible
    assert sc.params.iota == 12.0
    assert paper_scenario("no_filter").params.method == st.Method.no_filter
    p = sc.preset("robust", "no_filter")
    assert p.method == st.Method.no_filter
    p.iota = 99.0  # a copy
    assert sc.presets["robust"].iota == 12.0
    assert sc.presets["robust"].method == st.Method.proposed
    with pytest.raises(ScenarioError, match=r"'robus' is unknown; available: paper, robust, "
                                            r"safe \(did you mean 'robust'\?\)"):
        sc.preset("robus")
    with pytest.raises(ValueError, match="method"):
        sc.preset("robust", "bogus")
    with pytest.raises(ScenarioError, match=r"'papr' is unknown.*did you mean 'paper'"):
        load_scenario("papr")
    with pytest.raises(ValueError, match="unknown"):
        get_scenario("nope")


def test_scenario_built_in_code_has_paper_preset() -> None:
    p = st.ControllerParams(kappa_1=0.7)
    sc = Scenario(name="x", params=p, reference=st.Line(), obstacles=[st.Obstacle([1.0, 1.0])])
    assert sc.preset_names() == ["paper"]
    assert sc.preset().kappa_1 == 0.7
    assert sc.wheels is None and sc.source is None
    assert sc.obstacle_names == [None]


# ---------------------------------------------------------------------------- validation ---


def _write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


EXPERIMENT_EDITS: list[tuple[str, str, str, str]] = [
    # (id, old, new, regex the message must match after the file name)
    ("unknown key", "kappa_1 = 0.5\n", "kapa_1 = 0.5\n",
     r'controller\.kapa_1: unknown key \(did you mean "kappa_1"\?\)'),
    ("unknown perf key", "perf_1 = { delta_l = 0.2 }", "perf_1 = { deltal = 0.2 }",
     r'presets\.robust\.perf_1\.deltal: unknown key \(did you mean "delta_l"\?\)'),
    ("unknown table", "[[obstacles]]", "[[obstacle]]",
     r': obstacle: unknown key \(did you mean "obstacles"\?\)'),
    ("unknown obstacle key", "margin = 0.18", "margn = 0.18",
     r'obstacles\[0\]\.margn: unknown key \(did you mean "margin"\?\)'),
    ("wrong type", "kappa_1 = 0.5\n", "kappa_1 = \"a\"\n",
     r'controller\.kappa_1: expected a number, got string "a"'),
    ("wrong type bool", "perf_1 = { delta_l = 0.2 }", "perf_1 = { delta_l = true }",
     r"presets\.robust\.perf_1\.delta_l: expected a number, got bool true"),
    ("wrong type int", "max_obstacles = 128", "max_obstacles = 12.5",
     r"controller\.max_obstacles: expected an integer, got float 12\.5"),
    ("wrong type table", "[robot.wheels]\ntype = \"mecanum\"\n", "[robot.wheels]\ntype = 3\n",
     r"robot\.wheels\.type: expected a string, got integer 3"),
    ("inf not allowed", "kappa_2 = 1.0", "kappa_2 = \"inf\"",
     r'controller\.kappa_2: expected a number, got string "inf"'),
    ("nan", "alpha = 0.5", "alpha = nan", r"controller\.alpha: expected a number, got nan"),
    ("unknown enum", "method = \"proposed\"", "method = \"propsed\"",
     r'controller\.method: "propsed" is unknown \(did you mean "proposed"\?\); allowed: '
     r"proposed, inflexible, no_filter"),
    ("out of range C++", "kappa_1 = 0.5\n", "kappa_1 = -0.5\n",
     r": controller: kappa_1 = -0\.5 is out of range"),
    ("out of range preset", "iota = 12.0", "iota = 0.5",
     r": presets\.robust: iota = 0\.5 is out of range; allowed: \(1, inf\)"),
    ("out of range merged perf", "perf_1 = { delta_l = 0.2 }", "perf_1 = { delta_l = 1.5 }",
     r": presets\.robust: perf_1\.delta_l = 1\.5 is out of range"),
    ("out of range dt", "dt = 0.01", "dt = -0.01", r"scenario\.dt: -0\.01 is out of range"),
    ("t_final before t0", "t_final = 45.0", "t_final = -1.0",
     r"scenario\.t_final: -1 is out of range; must be > t0 = 0"),
    ("obstacle out of range", "radius = 0.12", "radius = -0.12",
     r"obstacles\[0\]: obstacle radius = -0\.12.* must be in \(0, inf\)"),
    ("wheels out of range", "radius = 0.04", "radius = 0.0", r"robot\.wheels: .*radius"),
    ("start outside funnel", "rho_0 = 0.5,", "rho_0 = 0.1,",
     r": controller: cannot start from robot\.initial_pose: initial e1"),
    ("missing key", "dt = 0.01\n", "", r"scenario\.dt: missing required key"),
    ("missing obstacle key", "beta = 0.0056\n", "", r"obstacles\[0\]\.beta: missing required key"),
    ("missing wheel key", "ly = 0.1\n", "", r"robot\.wheels\.ly: missing required key"),
    ("missing reference key", "velocity = [0.0, 0.08]\n", "",
     r"reference\.velocity: missing required key"),
    ("wrong array length", "initial_pose = [0.0, -0.5, 1.5707963267948966]",
     "initial_pose = [0.0, -0.5]",
     r"robot\.initial_pose: expected an array of 3 numbers, got an array of 2"),
    ("wrong tau_scale length", "tau_scale = [0.25, 0.0, 1.0, 1.0]", "tau_scale = [0.25, 0.0, 1.0]",
     r"presets\.robust\.tau_scale: expected an array of 4 numbers, got an array of 3"),
    ("wrong element type", "start = [0.4, -0.2]", "start = [0.4, \"y\"]",
     r'reference\.start\[1\]: expected a number, got string "y"'),
    ("unknown reference type", "type = \"line\"", "type = \"lines\"",
     r'reference\.type: "lines" is unknown \(did you mean "line"\?\); allowed: sinusoid, line, '
     r"circle, lemniscate, sampled"),
    ("field of another reference type", "start = [0.4, -0.2]", "center = [0.4, -0.2]",
     r'reference\.center: unknown key for type "line"; allowed: type, start, velocity'),
    ("unknown wheel type", "type = \"mecanum\"", "type = \"omni\"",
     r'robot\.wheels\.type: "omni" is unknown; allowed: mecanum, differential'),
    ("paper preset reserved", "[presets.robust]", "[presets.paper]",
     r'presets\.paper: the "paper" preset is the \[controller\] table itself'),
    ("invalid TOML", "kappa_1 = 0.5\n", "kappa_1 = = 0.5\n", r": invalid TOML: "),
]


@pytest.mark.parametrize("old,new,pattern", [e[1:] for e in EXPERIMENT_EDITS],
                         ids=[e[0] for e in EXPERIMENT_EDITS])
def test_validation_errors(tmp_path: Path, old: str, new: str, pattern: str) -> None:
    path = _write(tmp_path, _edit(_shipped_text("experiment"), old, new))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert re.search(pattern, message), message
    assert isinstance(info.value, ValueError)


def test_missing_table_and_unreadable_file(tmp_path: Path) -> None:
    text = _shipped_text("paper")
    start = text.index("\n[controller]\n")
    end = text.index("\n[presets.robust]\n")
    path = _write(tmp_path, text[:start] + text[end:])
    with pytest.raises(ScenarioError, match=r": controller: missing required key"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path / "absent.toml")


def test_optional_keys_and_reserved_table(tmp_path: Path) -> None:
    text = _shipped_text("experiment")
    text = _edit(text, "velocity = [0.0, 0.0]\n", "")  # obstacle velocity defaults to 0
    text = _edit(text, "u_max = 0.4\n", "u_max = \"inf\"\n")
    text = _edit(text, "w_max = 2.0\n", "")  # left out: library default, no limit
    text += '\n[lcm]\npose_channel = "MOCAP"\n'
    sc = load_scenario(_write(tmp_path, text, "ok.toml"))
    np.testing.assert_array_equal(sc.obstacles[0].velocity, [0.0, 0.0])
    assert math.isinf(sc.params.u_max) and math.isinf(sc.params.w_max)
    assert sc.extra == {"lcm": {"pose_channel": "MOCAP"}}


def test_other_reference_types(tmp_path: Path) -> None:
    base = _shipped_text("experiment")
    old = 'type = "line"\nstart = [0.4, -0.2]\nvelocity = [0.0, 0.08]\n'
    cases: list[tuple[str, Any]] = [
        ('type = "circle"\ncenter = [0.5, 0.5]\nradius = 0.7\nomega = 0.1\n',
         st.Circle(center=[0.5, 0.5], radius=0.7, omega=0.1, phase=0.0)),
        ('type = "lemniscate"\ncenter = [0.5, 0.5]\na = 0.8\nomega = 0.1\n',
         st.Lemniscate(center=[0.5, 0.5], a=0.8, omega=0.1)),
        ('type = "sinusoid"\nvx = 0.05\namplitude = 0.3\nomega = 0.2\nx0 = 0.0\ny0 = 0.0\n',
         st.Sinusoid(vx=0.05, amplitude=0.3, omega=0.2, x0=0.0, y0=0.0)),
    ]
    pose_line = "initial_pose = [0.0, -0.5, 1.5707963267948966]"
    for k, (table, want) in enumerate(cases):
        # Start 0.5 m behind-left of p_d(0), as in the shipped file, so both presets can start.
        p0, _ = want.sample(0.0)
        x, y = float(p0[0]) - 0.4, float(p0[1]) - 0.3
        text = _edit(base, old, table)
        text = _edit(text, pose_line, f"initial_pose = [{x!r}, {y!r}, 1.5707963267948966]")
        sc = load_scenario(_write(tmp_path, text, f"ref{k}.toml"))
        assert sc.reference == want
    sampled = ('type = "sampled"\ntimes = [0.0, 20.0, 45.0]\n'
               "positions = [[0.4, -0.2], [0.4, 1.4], [0.4, 3.4]]\n")
    sc = load_scenario(_write(tmp_path, _edit(base, old, sampled), "sampled.toml"))
    assert isinstance(sc.reference, st.SampledTrajectory)
    np.testing.assert_array_equal(sc.reference.times, [0.0, 20.0, 45.0])
    bad = _edit(base, old, 'type = "sampled"\ntimes = [0.0, 0.0]\n'
                           "positions = [[0.4, -0.2], [0.4, 1.4]]\n")
    with pytest.raises(ScenarioError, match=r": reference: .*"):
        load_scenario(_write(tmp_path, bad, "sampled_bad.toml"))


def test_scenario_simulate_runs_a_preset_with_overrides() -> None:
    import safetrack as st

    scenario = st.load_scenario("experiment")
    base = scenario.simulate(t_final=5.0)
    assert base.completed and base.t[-1] == pytest.approx(5.0 - scenario.dt)
    # Same as calling simulate by hand with the default preset.
    by_hand = st.simulate(scenario.preset(st.scenarios.DEFAULT_PRESET), scenario.reference,
                          scenario.obstacles, scenario.initial_pose, t0=scenario.t0,
                          t_final=5.0, dt=scenario.dt)
    np.testing.assert_array_equal(base.x, by_hand.x)
    slow = scenario.simulate(t_final=5.0, u_max=0.05)
    assert np.max(np.abs(slow.u)) <= 0.05 + 1e-12
    assert np.max(np.abs(base.u)) > 0.05


def test_scenario_simulate_rejects_unknown_and_bad_overrides() -> None:
    import safetrack as st

    scenario = st.load_scenario("experiment")
    with pytest.raises(ValueError, match="'iot'.*did you mean 'iota'"):
        scenario.simulate(iot=3.0)
    with pytest.raises(ValueError, match="iota = 0.5 is out of range"):
        scenario.simulate(iota=0.5, t_final=1.0)
    with pytest.raises(ValueError, match="preset 'nope' is unknown"):
        scenario.simulate(preset="nope")
