"""Tests of the continuous time model (safetrack.continuous): the closed loop as a stiff ODE.

Measured with the defaults (Radau, rtol 1e-8, atol 1e-10) on the paper scenario:
- robust preset, 300 s: completes; 2942 steps, 24658 RHS evaluations, 1.2 s to integrate
  (+ 0.6 s to re-evaluate the controller on 30001 rows). BDF / LSODA: 8626 / 8443 evaluations,
  0.6 / 0.3 s, but 8x / 6x the position error of Radau against a rtol 1e-11 reference
  (7.0e-7 / 5.3e-7 m vs 8.3e-8 m).
- ZOH -> continuous: max |dx| + |dy| over 300 s = 1.57e-2, 7.85e-3, 1.57e-3, 7.84e-4 m for
  dt = 10, 5, 1, 0.5 ms (first order, ~1.57 dt m/s).
- paper preset: tau starts at 68.75 s with e1 = 13 um; the CBF first acts at 69.507 s with
  e1 = 11.5 um; e2 reaches its lower flexible bound at 69.5220 s (bound_violation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import safetrack as st
from safetrack.continuous import FAILURE_KINDS, ContinuousResult, simulate_continuous

START = [-10.0, -8.0, math.pi / 2]
FILTER_ACTIVE = np.uint32(st.status.filter_active)
GUARANTEE_LOST = np.uint32(st.status.guarantee_lost)


def paper_obstacles() -> list[st.Obstacle]:
    return [
        st.Obstacle([40.0, 5.0], radius=1.5, margin=2.5, beta=1.0),
        st.Obstacle([70.0, -10.0], radius=1.5, margin=2.5, beta=1.0),
        st.Obstacle([170.0, 0.0], velocity=[-0.2, 0.0], radius=1.5, margin=2.5, beta=1.0),
    ]


def robust_params() -> st.ControllerParams:
    """The robust preset of /work/notes/robust-preset.md: four changes to the paper values."""
    paper = st.ControllerParams()
    p1 = paper.perf_1
    return paper.replace(
        perf_1=st.PerformanceParams(
            rho_0=p1.rho_0, rho_inf=p1.rho_inf, mu=p1.mu, delta_r=p1.delta_r, delta_l=0.2
        ),
        tau_scale=(2.0, 0.0, 1.0, 1.0),
        iota=10.0,
        tau_max=2.0,
    )


def band_margin(e: np.ndarray, upper: np.ndarray, lower: np.ndarray) -> np.ndarray:
    """1 - |q|: 1 at the band centre, 0 on a flexible bound."""
    return 1.0 - np.abs((2.0 * e - upper - lower) / (upper - lower))


@pytest.fixture(scope="module")
def robust_run() -> ContinuousResult:
    return simulate_continuous(
        robust_params(), st.Sinusoid(), paper_obstacles(), START, t_final=300.0
    )


@pytest.fixture(scope="module")
def paper_run() -> ContinuousResult:
    return simulate_continuous(
        st.ControllerParams(), st.Sinusoid(), paper_obstacles(), START, t_final=100.0
    )


# --------------------------------------------------------------------------------------------
# (a) the robust preset meets the objectives along the continuous solution
# --------------------------------------------------------------------------------------------


def test_robust_preset_completes_safely(robust_run: ContinuousResult) -> None:
    r = robust_run
    assert r.completed and r.failure_kind is None and r.failure_status == 0
    assert r.rows == 30001 and r.t[-1] == 300.0
    assert np.allclose(np.diff(r.t), 0.01)
    assert r.solver == "Radau" and r.steps > 0 and r.nfev > r.steps
    assert r.wall_time < 60.0
    signals = [r.x, r.y, r.phi, r.u, r.w, r.e1, r.e2, r.h, r.distance]
    assert all(np.isfinite(a).all() for a in signals)
    # (1) safety: h_o >= 0 and clearance >= 0 for every obstacle at every row
    assert r.h.shape == (r.rows, 3)
    assert (r.h >= 0.0).all(), r.h.min(axis=0)
    safe = np.array([o.safe_radius() for o in paper_obstacles()])
    assert (r.distance - safe >= 0.0).all()
    # (2) errors strictly inside their flexible bands
    assert band_margin(r.e1, r.e1_upper, r.e1_lower).min() > 0.3
    assert band_margin(r.e2, r.e2_upper, r.e2_lower).min() > 0.3
    assert not (r.status & GUARANTEE_LOST).any()
    # eta >= 0 and actually used (the e1 band widens to pass each obstacle)
    eta = np.stack([r.eta_1r, r.eta_1l, r.eta_2r, r.eta_2l])
    assert (eta >= 0.0).all()
    assert r.eta_1r.max() > 3.0 and r.eta_1l.max() == 0.0
    # the CBF acts (the avoidance is not free) and tracking recovers at the end
    assert (r.status & FILTER_ACTIVE).any()
    assert r.active.dtype == np.bool_ and r.active.any()
    assert abs(r.e1[-1] - 0.1) < 1e-3


def test_result_has_simulation_result_attributes(robust_run: ContinuousResult) -> None:
    zoh = st.simulate(robust_params(), st.Sinusoid(), paper_obstacles(), START, t_final=0.1)
    for name, value in zoh.as_dict().items():
        got = getattr(robust_run, name)
        assert isinstance(got, np.ndarray), name
        assert got.dtype == value.dtype, name
        assert got.shape[1:] == value.shape[1:], name
        assert got.shape[0] == robust_run.rows, name
    for name in ("completed", "failure_status", "failure_time", "final_pose", "steps",
                 "n_obstacles", "reset_report"):
        assert hasattr(robust_run, name), name
    assert robust_run.status.dtype == np.uint32
    assert np.array_equal(robust_run.final_pose,
                          [robust_run.x[-1], robust_run.y[-1], robust_run.phi[-1]])
    # row 0 is the same controller evaluation as the ZOH's first step
    for name in ("e1", "e2", "u", "w", "u_star", "w_star", "zeta_1", "zeta_2", "e1_upper"):
        assert getattr(robust_run, name)[0] == pytest.approx(getattr(zoh, name)[0], rel=1e-12)


# --------------------------------------------------------------------------------------------
# (b) eq. (12): zeta_1(t) = zeta_1(0) exp(-L1 t)
# --------------------------------------------------------------------------------------------


def test_eq12_zeta1_decays_exactly(robust_run: ContinuousResult) -> None:
    r = robust_run
    l1 = robust_params().l_1
    pred = r.zeta_1[0] * np.exp(-l1 * (r.t - r.t[0]))
    assert abs(r.zeta_1[0]) > 0.5
    # u is never clipped (u_max = inf), so (12) holds throughout, also while the CBF acts
    assert not (r.status & np.uint32(st.status.u_saturated)).any()
    first_active = r.t[np.flatnonzero(r.status & FILTER_ACTIVE)[0]]
    assert 70.0 < first_active < 80.0
    # relative 1e-6 while zeta_1 is well above the solver tolerance (|zeta_1| > 2e-3 to 30 s)
    early = r.t <= 30.0
    rel = np.abs(r.zeta_1[early] / pred[early] - 1.0)
    assert rel.max() < 1e-6, rel.max()
    # absolute (relative to zeta_1(0)) 1e-7 over all 300 s, through every filter interval
    assert np.abs(r.zeta_1 - pred).max() < 1e-7 * abs(r.zeta_1[0])


# --------------------------------------------------------------------------------------------
# (c) the ZOH model converges to the continuous one as dt shrinks
# --------------------------------------------------------------------------------------------


def test_zoh_converges_to_continuous(robust_run: ContinuousResult) -> None:
    c = robust_run
    sample = 0.01
    errors = []
    dts = [10e-3, 5e-3, 1e-3, 0.5e-3]
    for dt in dts:
        z = st.simulate(robust_params(), st.Sinusoid(), paper_obstacles(), START,
                        t_final=300.0, dt=dt, record_every=round(sample / dt))
        assert z.completed
        # the ZOH records the start of each hold (no row at t_final); the continuous run has one
        n = len(z.t)
        assert n == c.rows - 1 and np.allclose(z.t, c.t[:n], atol=1e-9)
        err = np.abs(np.asarray(z.x) - c.x[:n]) + np.abs(np.asarray(z.y) - c.y[:n])
        errors.append(float(err.max()))
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    # first order: err / dt constant within 20 %
    slopes = [e / dt for e, dt in zip(errors, dts)]
    assert max(slopes) < 1.2 * min(slopes), slopes
    assert errors[-1] < 2e-3, errors


# --------------------------------------------------------------------------------------------
# (d) the paper preset in continuous time: e1 decays to microns, e2 hits its bound at the CBF
# --------------------------------------------------------------------------------------------


def test_paper_preset_fails_at_first_obstacle(paper_run: ContinuousResult) -> None:
    r = paper_run
    assert not r.completed
    assert r.failure_kind == "bound_violation" and r.failure_kind in FAILURE_KINDS
    assert r.failure_detail is not None and "e2" in r.failure_detail
    assert 69.45 < r.failure_time < 69.60, r.failure_time
    assert r.failure_status & st.status.bound_violation
    assert r.t[-1] == r.failure_time
    # e1 has decayed exponentially to microns before the first obstacle is met
    near = np.flatnonzero(r.tau > 0.0)[0]
    assert 68.0 < r.t[near] < 69.5
    assert 1e-6 < r.e1[near] < 3e-5
    first_active = np.flatnonzero(r.status & FILTER_ACTIVE)[0]
    assert 69.3 < r.t[first_active] < r.failure_time
    assert r.e1[first_active] < 3e-5
    assert r.failure_time - r.t[first_active] < 0.1
    # at the stop e2 sits on its lower flexible bound; no obstacle has been touched
    assert r.e2[-1] == pytest.approx(r.e2_lower[-1], abs=1e-6)
    assert (r.h >= 0.0).all()
    # the sampled controller breaks earlier than the continuous one
    z = st.simulate(st.ControllerParams(), st.Sinusoid(), paper_obstacles(), START,
                    t_final=100.0, dt=1e-3)
    assert not z.completed and z.failure_time < r.failure_time - 5.0


# --------------------------------------------------------------------------------------------
# Methods, options, errors
# --------------------------------------------------------------------------------------------


def test_other_stiff_solvers_agree(robust_run: ContinuousResult) -> None:
    for method in ("BDF", "LSODA"):
        r = simulate_continuous(robust_params(), st.Sinusoid(), paper_obstacles(), START,
                                t_final=100.0, method=method)
        n = r.rows
        assert r.completed and r.solver == method
        err = np.abs(r.x - robust_run.x[:n]) + np.abs(r.y - robust_run.y[:n])
        assert err.max() < 1e-5, (method, err.max())


def test_inflexible_method_keeps_eta_zero() -> None:
    r = simulate_continuous(robust_params().replace(method="inflexible"), st.Sinusoid(),
                            paper_obstacles(), START, t_final=80.0)
    for name in ("eta_1r", "eta_1l", "eta_2r", "eta_2l"):
        assert (getattr(r, name) == 0.0).all()
    assert np.array_equal(r.e1_upper, r.e1_upper_inflexible)
    # with the fixed +-0.06 rad e2 band the CBF-forced heading error cannot be held
    assert r.failure_kind == "bound_violation" and 69.0 < r.failure_time < 71.0


def test_no_obstacles_progress_and_grid() -> None:
    seen: list[float] = []
    r = simulate_continuous(robust_params(), st.Line([0.0, 0.0], [0.5, 0.0]), None, START,
                            t_final=20.0, sample_dt=0.05, progress=seen.append)
    assert r.completed and r.n_obstacles == 0
    assert r.h.shape == (r.rows, 0) and r.active.shape == (r.rows, 0)
    assert r.rows == 401 and r.t[-1] == 20.0
    assert seen and seen[-1] == 20.0 and all(a <= b for a, b in zip(seen, seen[1:]))


def test_invalid_arguments() -> None:
    p, ref = robust_params(), st.Sinusoid()
    with pytest.raises(ValueError, match="method"):
        simulate_continuous(p, ref, [], START, method="Euler")
    with pytest.raises(ValueError, match="t_final"):
        simulate_continuous(p, ref, [], START, t0=5.0, t_final=5.0)
    with pytest.raises(ValueError, match="sample_dt"):
        simulate_continuous(p, ref, [], START, sample_dt=0.0)
    with pytest.raises(ValueError, match="e1"):
        simulate_continuous(p, ref, [], [0.0, 0.0, 0.0])  # starts on the reference point
    with pytest.raises(ValueError):
        simulate_continuous(p.replace(kappa_1=-1.0), ref, [], START)


def test_start_beyond_pi_half_stops_at_t0() -> None:
    # a wide e2 band admits |e2(t0)| = 2 rad > pi/2, where u* = A / cos(e2) is singular
    p = robust_params().replace(perf_2=st.PerformanceParams(3.0, 0.1, 0.2, 0.6, 0.6))
    phi0 = math.atan2(8.0, 10.0) + 2.0
    r = simulate_continuous(p, st.Sinusoid(), paper_obstacles(), [-10.0, -8.0, phi0])
    assert not r.completed and r.failure_kind == "e2_singular" and r.failure_time == 0.0
    assert r.rows == 1 and r.e2[0] == pytest.approx(-2.0)
    assert r.failure_status & st.status.e2_singular
