"""The README's examples: the Python one runs clean (no lost guarantee, positive min h, e1 at
its stand-off), and both spell out the shipped default preset."""

from __future__ import annotations

import ast
import math
import re
import subprocess
import sys
from pathlib import Path

import safetrack as st

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "minimal.py"


def test_minimal_python_example_runs_clean() -> None:
    out = subprocess.run(
        [sys.executable, str(EXAMPLE)], check=True, capture_output=True, text=True, timeout=300
    ).stdout
    assert not any(line.startswith("t=") for line in out.splitlines()), out
    m = re.search(r"e1 = ([0-9.]+) m, e2 = (-?[0-9.]+) rad, min h over the run = ([-0-9.]+)", out)
    assert m is not None, out
    e1, e2, min_h = (float(g) for g in m.groups())
    assert 0.0 < min_h < 1.0  # the CBF is binding somewhere (min intervention), never violated
    # e1 settled on the safe law's stand-off e1_n = |p_d'(0)| / (standoff_rate_ratio w_max),
    # halved while nothing needs the room (the fast return, docs/safe_law.md 3.18)
    assert abs(e1 - 0.5 * math.hypot(0.5, 10 * 0.05) / (2.0 * 2.0)) < 0.01
    assert abs(e2) < 1e-3


def _cpp_example_params() -> st.ControllerParams:
    """The ControllerParams that examples/minimal.cpp builds: its `params.X = V;` lines applied
    to the defaults."""
    from safetrack.campaign.runner import set_param

    p = st.ControllerParams()
    text = EXAMPLE.with_suffix(".cpp").read_text(encoding="utf-8")
    lines = re.findall(r"^\s*params\.([\w.]+)\s*=\s*([^;]+);", text, flags=re.M)
    assert len(lines) >= 5
    for key, value in lines:
        value = value.strip()
        if value.startswith("Method::"):
            p.method = getattr(st.Method, value.split("::", 1)[1])
        elif value.startswith("{"):
            setattr(p, key, [float(v) for v in value.strip("{}").split(",")])
        else:
            set_param(p, key, float(value))
    return p


def _python_example_params() -> st.ControllerParams:
    """The ControllerParams that examples/minimal.py builds (its `params = ...` statement)."""
    tree = ast.parse(EXAMPLE.read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "params":
            return eval(compile(ast.Expression(node.value), str(EXAMPLE), "eval"), {"st": st})
    raise AssertionError("examples/minimal.py has no `params = ...`")


def test_the_minimal_examples_spell_out_the_shipped_default_preset() -> None:
    """The README's examples write the default preset out; a change of the shipped preset has
    to change them too."""
    shipped = st.load_scenario("paper").preset(st.scenarios.DEFAULT_PRESET)
    assert _python_example_params() == shipped
    assert _cpp_example_params() == shipped


def test_package_exports_scenarios_and_continuous_model() -> None:
    import safetrack as st

    assert set(st.list_scenarios()) >= {"paper", "experiment"}
    scenario = st.load_scenario("paper")
    assert scenario.preset("robust").iota == 10.0
    assert callable(st.simulate_continuous)
    for name in st.__all__:
        assert hasattr(st, name), name
