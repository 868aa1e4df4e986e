"""safetrack.funnels: the admissible rho_0 interval agrees with Controller.reset, and a fitted
preset accepts starts that the unfitted one refuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import safetrack as st
from safetrack.funnels import admissible_rho_0, fit_initial_funnels, initial_errors


def _accepts(params: st.ControllerParams, pose: np.ndarray, pd: np.ndarray) -> bool:
    try:
        st.Controller(params).reset(0.0, pose, pd, np.zeros(2), [])
    except ValueError:
        return False
    return True


def _random_start(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    r = rng.uniform(0.05, 25.0)
    a = rng.uniform(-math.pi, math.pi)
    pose = np.array([r * math.cos(a), r * math.sin(a), rng.uniform(-math.pi, math.pi)])
    return pose, np.zeros(2)


def test_interval_matches_reset_at_both_ends() -> None:
    rng = np.random.default_rng(7)
    base = st.load_scenario("paper").preset("robust")
    checked = 0
    for _ in range(300):
        pose, pd = _random_start(rng)
        e1, e2 = initial_errors(pose, pd)
        lo1, hi1 = admissible_rho_0(base.perf_1, e1)
        lo2, hi2 = admissible_rho_0(base.perf_2, e2)
        fitted = fit_initial_funnels(base, pose, pd)
        assert lo1 < fitted.perf_1.rho_0 < hi1 and lo2 < fitted.perf_2.rho_0 < hi2
        assert _accepts(fitted, pose, pd)
        # Just outside either end of e1's interval (e2 fitted): refused; just inside: accepted.
        for rho, ok in ((lo1 * (1 - 1e-6), False), (lo1 * (1 + 1e-6), True),
                        (hi1 * (1 + 1e-6), False), (hi1 * (1 - 1e-6), True)):
            if not math.isfinite(rho) or rho <= base.perf_1.rho_inf:
                continue
            p = fitted.copy()
            perf = p.perf_1
            perf.rho_0 = rho
            p.perf_1 = perf
            assert _accepts(p, pose, pd) == ok, (pose, rho, lo1, hi1)
            checked += 1
    assert checked > 500


def test_fit_accepts_starts_the_preset_refuses() -> None:
    rng = np.random.default_rng(3)
    base = st.load_scenario("paper").preset("robust")
    refused = 0
    for _ in range(200):
        pose, pd = _random_start(rng)
        refused += not _accepts(base, pose, pd)
        assert _accepts(fit_initial_funnels(base, pose, pd), pose, pd)
    assert refused > 50  # the fixed preset refuses most random starts


def test_fitted_start_runs_inside_its_funnels() -> None:
    scenario = st.load_scenario("experiment")
    pose = scenario.initial_pose + np.array([0.3, -0.2, 1.0])
    ref = scenario.reference.sample(scenario.t0)[0]
    params = fit_initial_funnels(scenario.preset("robust"), pose, ref)
    res = st.simulate(params, scenario.reference, scenario.obstacles, pose,
                      t0=scenario.t0, t_final=scenario.t0 + 10.0, dt=scenario.dt)
    assert res.reset_report.e1 == pytest.approx(initial_errors(pose, ref)[0])
    e1 = np.asarray(res.e1)
    assert np.all(e1 < np.asarray(res.e1_upper)) and np.all(e1 > np.asarray(res.e1_lower))


def test_errors_name_the_problem() -> None:
    perf = st.PerformanceParams(rho_0=1.0, rho_inf=0.1, mu=0.2, delta_r=0.6, delta_l=0.0)
    with pytest.raises(ValueError, match="no rho_0 admits e0 = 0"):
        admissible_rho_0(perf, 0.0)
    with pytest.raises(ValueError, match="pose must have shape"):
        initial_errors(np.zeros(2), np.zeros(2))


def test_reset_error_says_which_rho_0_admits_the_start() -> None:
    import re

    base = st.load_scenario("paper").preset("robust")
    pose, pd = np.array([0.5, 0.0, math.pi]), np.zeros(2)  # e1 = 0.5 m: refused
    with pytest.raises(ValueError, match="initial e1 = 0.5 is outside its funnel") as exc:
        st.Controller(base).reset(0.0, pose, pd, np.zeros(2), [])
    m = re.search(r"admit it, rho_0 in \(([^,]+), ([^)]+)\) does", str(exc.value))
    assert m is not None, str(exc.value)
    lo, hi = admissible_rho_0(base.perf_1, 0.5)
    assert float(m.group(1)) == pytest.approx(lo, rel=1e-9)
    assert float(m.group(2)) == pytest.approx(hi, rel=1e-9)
