"""Python API hardening (issue 9): no unfiltered command from a forgotten obstacle list,
bounded simulate(substeps=...), and scenario files that cannot crash the loader."""

from __future__ import annotations

import re
from pathlib import Path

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
