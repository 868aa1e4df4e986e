"""The README's Python example runs clean: no lost guarantee, positive min h, e1 recovered."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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
    assert abs(e1 - 0.1) < 0.01  # e1 settled on the shifted funnel centre rho_1inf (0.6-0.2)/2
    assert abs(e2) < 1e-3


def test_package_exports_scenarios_and_continuous_model() -> None:
    import safetrack as st

    assert set(st.list_scenarios()) >= {"paper", "experiment"}
    scenario = st.load_scenario("paper")
    assert scenario.preset("robust").iota == 10.0
    assert callable(st.simulate_continuous)
    for name in st.__all__:
        assert hasattr(st, name), name
