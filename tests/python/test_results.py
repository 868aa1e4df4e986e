"""Notebook-friendly results: DataFrame export, metrics and plots on the result, plotting that
never touches the user's matplotlib backend."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import safetrack as st
from safetrack.metrics import run_metrics


@pytest.fixture(scope="module")
def run() -> tuple[st.Scenario, st.SimulationResult]:
    scenario = st.load_scenario("paper")
    return scenario, scenario.simulate(preset="robust", t_final=80.0)


def test_to_dataframe_has_a_column_per_signal_and_obstacle(
    run: tuple[st.Scenario, st.SimulationResult],
) -> None:
    pd = pytest.importorskip("pandas")
    _, res = run
    df = res.to_dataframe()
    assert isinstance(df, pd.DataFrame)
    assert len(df) == len(res.t) and df.columns[0] == "t"
    for name in ("x", "y", "phi", "e1", "e2", "e1_upper", "e1_lower", "eta_1r", "u", "w",
                 "status", "h_1", "h_2", "h_3", "distance_3"):
        assert name in df.columns, name
    np.testing.assert_array_equal(df["e1"].to_numpy(), np.asarray(res.e1))
    np.testing.assert_array_equal(df["h_2"].to_numpy(), np.asarray(res.h).reshape(-1, 3)[:, 1])


def test_metrics_on_the_result(run: tuple[st.Scenario, st.SimulationResult]) -> None:
    scenario, res = run
    assert res.metrics(scenario) == run_metrics(res, scenario)
    by_radii = res.metrics(safe_radii=scenario.safe_radii(), t0=scenario.t0)
    assert by_radii == run_metrics(res, scenario)
    if getattr(res, "obstacles", None) is None:
        with pytest.raises(ValueError, match="safe_radii"):
            res.metrics()
    with pytest.raises(ValueError, match="safe_radii has 1 entries; expected 3"):
        res.metrics(safe_radii=[4.0])


def test_plots_take_axes_return_figures_and_need_no_scenario(
    run: tuple[st.Scenario, st.SimulationResult], tmp_path: Path
) -> None:
    from matplotlib.figure import Figure

    scenario, res = run
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    mine = Figure()
    ax = mine.subplots()
    out = st.plotting.plot_cbf(res, ax=ax)
    assert out is mine and len(ax.lines) >= 3
    path = tmp_path / "t.png"
    assert isinstance(st.plotting.plot_trajectory(res, path=path), Figure)
    assert path.read_bytes()[:4] == b"\x89PNG"
    # The rebuilt reference is the scenario's reference at the recorded times.
    p_ref, _ = scenario.reference.sample_many(np.asarray(res.t))
    np.testing.assert_allclose(st.plotting.reference_from_result(res), p_ref, atol=1e-9)
    with pytest.raises(ValueError, match="axes must hold 2"):
        st.plotting.plot_errors(res, axes=[ax])


def test_importing_and_plotting_leave_the_backend_alone(tmp_path: Path) -> None:
    code = (
        "import sys, matplotlib\n"
        "import safetrack as st\n"
        "res = st.load_scenario('experiment').simulate(t_final=2.0)\n"
        "st.plotting.plot_errors(res, path=sys.argv[1]); res.plot()\n"
        "assert matplotlib.get_backend().lower() == 'svg', matplotlib.get_backend()\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "e.png")], env=env,
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "e.png").is_file()


def test_dir_lists_the_api_only() -> None:
    names = dir(st)
    assert "annotations" not in names and "enum" not in names
    assert "simulate" in names and "plotting" in names
