"""Tests of the safetrack Python bindings (safetrack._core re-exported by safetrack)."""

from __future__ import annotations

import copy
import math
import pickle
import re
import threading
import time
from typing import TYPE_CHECKING

import numpy as np
import pytest
import safetrack as st

if TYPE_CHECKING:
    from conftest import Scenario

INF = math.inf


# --------------------------------------------------------------------------------------------
# Package, status, enums
# --------------------------------------------------------------------------------------------


def test_version_and_exports() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", st.__version__)
    assert st.__version__ == st._core.__version__
    for name in st.__all__:
        assert hasattr(st, name), name


def test_status_constants_match_header() -> None:
    s = st.status
    expected = {
        "invalid_input": 1 << 0,
        "not_reset": 1 << 1,
        "too_many_obstacles": 1 << 2,
        "e1_floor": 1 << 3,
        "e2_singular": 1 << 4,
        "bound_violation": 1 << 5,
        "filter_infeasible": 1 << 6,
        "u_saturated": 1 << 7,
        "w_saturated": 1 << 8,
        "filter_active": 1 << 9,
        "numerical_failure": 1 << 10,
        "escape": 1 << 11,
    }
    for name, value in expected.items():
        assert getattr(s, name) == value
        assert s.bit_name(value) == name
    assert s.bits == expected
    assert s.ok == 0
    assert s.zero_command == (
        s.invalid_input | s.not_reset | s.too_many_obstacles | s.numerical_failure
    )
    assert s.guarantee_lost == (
        s.zero_command | s.e1_floor | s.e2_singular | s.bound_violation | s.filter_infeasible
    )
    assert s.to_string(0) == "ok"
    assert s.to_string(s.bound_violation | s.u_saturated) == "bound_violation|u_saturated"


def test_status_intflag() -> None:
    flags = st.Status(st.status.bound_violation | st.status.filter_active)
    assert st.Status.bound_violation in flags
    assert st.Status.e1_floor not in flags
    assert int(flags) == st.status.bound_violation | st.status.filter_active
    assert st.Status.zero_command & st.Status.invalid_input
    assert st.Status.ok == 0
    for name, value in st.status.bits.items():
        assert st.Status[name] == value


@pytest.mark.parametrize(
    ("enum", "names"),
    [
        (st.Method, ["proposed", "inflexible", "no_filter", "safe"]),
        (st.SurgeLaw, ["exact", "previous_u"]),
        (st.TauCombination, ["sum", "max"]),
        (st.Integrator, ["rk4", "exact"]),
    ],
)
def test_enums_and_names(enum: type, names: list[str]) -> None:
    assert list(enum.__members__) == names
    for i, n in enumerate(names):
        assert enum(n) == getattr(enum, n)
        assert int(getattr(enum, n)) == i
    with pytest.raises(ValueError, match="allowed"):
        enum("no_such_value")


def test_enum_fields_accept_names() -> None:
    p = st.ControllerParams(method="inflexible", surge_law="previous_u", tau_combination="max")
    assert p.method == st.Method.inflexible
    assert p.surge_law == st.SurgeLaw.previous_u
    assert p.tau_combination == st.TauCombination.max
    p.method = "no_filter"
    assert p.method == st.Method.no_filter
    p.method = st.Method.proposed
    assert p.method == st.Method.proposed
    with pytest.raises(ValueError, match=r"method = 'bogus'.*proposed, inflexible, no_filter"):
        p.method = "bogus"
    with pytest.raises(ValueError, match="surge_law"):
        st.ControllerParams(surge_law="nope")


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def test_params_defaults_are_the_papers() -> None:
    p = st.ControllerParams()
    assert p.perf_1 == st.PerformanceParams(13.0, 0.5, 0.2, 0.6, 0.6)
    assert p.perf_2 == st.PerformanceParams(1.0, 0.1, 0.2, 0.6, 0.6)
    assert (p.kappa_1, p.kappa_2, p.l_1, p.l_2, p.iota) == (0.5, 1.0, 0.2, 2.0, 4.0)
    assert p.alpha == 0.5 and p.tau_max == 1e6
    assert p.u_max == INF and p.w_max == INF
    assert p.method == st.Method.proposed and p.surge_law == st.SurgeLaw.exact
    np.testing.assert_array_equal(p.tau_scale, [1.0, 1.0, 1.0, 1.0])
    assert p.max_obstacles == 128
    p.validate()  # the defaults are valid


def test_params_repr_lists_every_field() -> None:
    text = repr(st.ControllerParams(alpha=0.75))
    fields = [
        "perf_1", "perf_2", "kappa_1", "kappa_2", "l_1", "l_2", "iota", "tau_combination",
        "tau_scale", "tau_max", "alpha", "surge_law", "method", "u_max", "w_max", "e1_min",
        "cos_e2_min", "q_max", "max_obstacles",
    ]  # fmt: skip
    for f in fields:
        assert f"{f}=" in text, f
    assert "alpha=0.75" in text
    assert repr(st.PerformanceParams()) == (
        "PerformanceParams(rho_0=1.0, rho_inf=0.1, mu=0.2, delta_r=0.6, delta_l=0.6)"
    )


def test_params_fields_read_write_and_copy() -> None:
    p = st.ControllerParams()
    p.perf_1.mu = 0.3  # nested struct is a reference into p
    assert p.perf_1.mu == 0.3
    p.tau_scale = (1.0, 0.5, 2.0, 0.0)
    np.testing.assert_array_equal(p.tau_scale, [1.0, 0.5, 2.0, 0.0])
    with pytest.raises(ValueError):  # read-only copy: a silent no-op would be worse
        p.tau_scale[0] = 3.0
    p.tau_scale = np.array([1.0, 1.0, 1.0, 1.0])
    q = p.replace(alpha=2.0, method="inflexible")
    assert q.alpha == 2.0 and q.method == st.Method.inflexible
    assert p.alpha == 0.5 and p.method == st.Method.proposed
    assert q != p and q.replace(alpha=0.5, method="proposed") == p
    c = p.copy()
    assert c == p and c is not p
    c.kappa_1 = 9.0
    assert p.kappa_1 == 0.5
    with pytest.raises(TypeError, match="unexpected keyword"):
        p.replace(not_a_field=1.0)
    with pytest.raises(TypeError):
        st.ControllerParams(0.5)  # keyword-only


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kappa_1": 0.0}, "kappa_1"),
        ({"kappa_2": -1.0}, "kappa_2"),
        ({"l_1": math.nan}, "l_1"),
        ({"l_2": 0.0}, "l_2"),
        ({"iota": 1.0}, "iota"),
        ({"tau_scale": [1.0, -1.0, 1.0, 1.0]}, "tau_scale[1l]"),
        ({"tau_max": 0.0}, "tau_max"),
        ({"alpha": -0.5}, "alpha"),
        ({"u_max": 0.0}, "u_max"),
        ({"w_max": -1.0}, "w_max"),
        ({"e1_min": 0.0}, "e1_min"),
        ({"cos_e2_min": 1.0}, "cos_e2_min"),
        ({"q_max": 1.0}, "q_max"),
        ({"max_obstacles": 0}, "max_obstacles"),
        ({"perf_1": st.PerformanceParams(rho_0=0.05, rho_inf=0.1)}, "perf_1.rho_0"),
        ({"perf_2": st.PerformanceParams(mu=0.0)}, "perf_2.mu"),
        ({"perf_2": st.PerformanceParams(delta_r=1.5)}, "perf_2.delta_r"),
        ({"perf_1": st.PerformanceParams(rho_inf=-1.0)}, "perf_1.rho_inf"),
    ],
)
def test_invalid_params_raise_value_error_naming_parameter(kwargs: dict, name: str) -> None:
    p = st.ControllerParams(**kwargs)  # constructing does not validate
    with pytest.raises(ValueError, match=re.escape(name) + r" = .* is out of range; allowed"):
        p.validate()
    with pytest.raises(ValueError, match=re.escape(name)):
        st.Controller(p)


# --------------------------------------------------------------------------------------------
# Pickling
# --------------------------------------------------------------------------------------------


def _picklable_objects() -> list[object]:
    times = np.linspace(0.0, 10.0, 11)
    circle = st.Circle([1.0, 2.0], 3.0, 0.2, 0.1)
    pos, vel = circle.sample_many(times)
    return [
        st.PerformanceParams(2.0, 0.2, 0.3, 0.5, 0.4),
        st.ControllerParams(
            perf_1=st.PerformanceParams(9.0, 0.4, 0.1, 0.7, 0.3),
            kappa_1=0.7,
            tau_scale=[1.0, 0.5, 0.25, 0.0],
            method="no_filter",
            surge_law="previous_u",
            tau_combination="max",
            u_max=2.0,
            w_max=1.5,
            max_obstacles=7,
        ),  # fmt: skip
        st.Obstacle([1.0, 2.0], velocity=[0.1, -0.2], radius=0.7, margin=0.3, beta=2.0),
        st.Sinusoid(0.4, -5.0, 0.1, 1.0, 2.0),
        st.Line([1.0, 2.0], [0.3, 0.4]),
        circle,
        st.Lemniscate([1.0, -1.0], 4.0, 0.05),
        st.SampledTrajectory(times, pos, vel),
        st.Trajectory(st.Sinusoid(vx=0.3)),
        st.Trajectory(st.Lemniscate(a=2.0)),
        st.Trajectory(st.SampledTrajectory(times, pos, vel)),
        st.MecanumWheels(0.2, 0.15, 0.04, 30.0),
        st.DifferentialWheels(0.4, 0.06, 20.0),
        st.MecanumWheels(0.2, 0.15, 0.04, 5.0).command(1.0, 0.5),
        st.Command(0.5, -0.2, st.status.filter_active),
        st.ResetReport(),
        st.tracking_errors([0.0, 0.0, 0.3], [1.0, 2.0]),
        st.inflexible_bounds(st.PerformanceParams(), -1.0, 2.0),
        st.transform_error(0.1, 0.5, 0.4),
        st.cbf_row([0.0, 0.0, 0.3], 0.5, st.Obstacle([3.0, 1.0]), 0.5),
        st.filter_angular_speed(1.0, [1.0, -1.0], [0.5, 2.0]),
        st.auxiliary_gains(0.1, 0.5, 0.4),
    ]


@pytest.mark.parametrize("obj", _picklable_objects(), ids=lambda o: type(o).__name__)
def test_pickle_round_trip(obj: object) -> None:
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        back = pickle.loads(pickle.dumps(obj, protocol=protocol))
        assert type(back) is type(obj)
        if not isinstance(obj, st.Trajectory):  # Trajectory has no __eq__; checked by sampling
            assert back == obj
            assert back != 42  # other types compare unequal (NotImplemented), no TypeError
        assert repr(back) == repr(obj)
    if hasattr(obj, "sample"):
        for t in (0.0, 1.3, 7.7):
            a, b = obj.sample(t), pickle.loads(pickle.dumps(obj)).sample(t)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])
    c = copy.deepcopy(obj)
    assert repr(c) == repr(obj)


def test_pickle_simulation_result(completing_scenario: Scenario) -> None:
    r = completing_scenario.simulate(t_final=5.0, record_every=10)
    back = pickle.loads(pickle.dumps(r))
    assert (back.completed, back.steps, back.n_obstacles) == (r.completed, r.steps, r.n_obstacles)
    assert back.reset_report == r.reset_report
    np.testing.assert_array_equal(back.final_pose, r.final_pose)
    a, b = r.as_dict(), back.as_dict()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        assert a[k].dtype == b[k].dtype


# --------------------------------------------------------------------------------------------
# Obstacles and trajectories
# --------------------------------------------------------------------------------------------


def test_obstacle_fields() -> None:
    o = st.Obstacle([40.0, 5.0], radius=1.5, margin=2.5)
    np.testing.assert_array_equal(o.velocity, [0.0, 0.0])
    assert o.safe_radius() == 4.0 and o.beta == 1.0
    m = st.Obstacle(np.array([170.0, 0.0]), velocity=(-0.2, 0.0))
    np.testing.assert_allclose(m.position_at(10.0), [168.0, 0.0])
    np.testing.assert_allclose(m.at(10.0).position, [168.0, 0.0])
    with pytest.raises(ValueError):
        o.position[0] = 1.0  # view of a member: read-only, assign the whole vector instead
    o.position = [1.0, 2.0]
    np.testing.assert_array_equal(o.position, [1.0, 2.0])
    assert "radius=1.5" in repr(o)
    with pytest.raises(ValueError, match="radius"):
        st.Obstacle([0.0, 0.0], radius=-1.0).validate()
    with pytest.raises(TypeError):
        st.Obstacle([1.0, 2.0, 3.0])


def _all_trajectories() -> list[object]:
    times = np.linspace(-1.0, 40.0, 400)
    lem = st.Lemniscate([1.0, -1.0], 4.0, 0.15)
    pos, vel = lem.sample_many(times)
    return [
        st.Sinusoid(),
        st.Line([1.0, 2.0], [0.3, -0.4]),
        st.Circle([1.0, 2.0], 3.0, -0.2, 0.5),
        lem,
        st.SampledTrajectory(times, pos, vel),
    ]


@pytest.mark.parametrize("traj", _all_trajectories(), ids=lambda o: type(o).__name__)
def test_trajectory_sampling(traj: object) -> None:
    ts = np.linspace(0.0, 35.0, 71)
    pos, vel = traj.sample_many(ts)
    assert pos.shape == (71, 2) and vel.shape == (71, 2)
    wrapped = st.Trajectory(traj)
    for k, t in enumerate(ts):
        p, v = traj.sample(t)
        assert p.shape == (2,) and v.shape == (2,)
        np.testing.assert_array_equal(p, pos[k])
        np.testing.assert_array_equal(v, vel[k])
        pw, vw = wrapped.sample(t)
        np.testing.assert_array_equal(pw, p)
        np.testing.assert_array_equal(vw, v)
        # velocity is the derivative of position
        h = 1e-5
        fd = (traj.sample(t + h)[0] - traj.sample(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(v, fd, rtol=1e-6, atol=1e-6)
    assert wrapped.kind == type(traj).__name__
    assert type(wrapped.value) is type(traj)


def test_trajectory_formulas() -> None:
    p, v = st.Sinusoid().sample(10.0)
    np.testing.assert_allclose(p, [5.0, -10.0 * math.sin(0.5)])
    np.testing.assert_allclose(v, [0.5, -10.0 * 0.05 * math.cos(0.5)])
    p, v = st.Circle([1.0, 2.0], 3.0, 0.5, 0.25).sample(2.0)
    np.testing.assert_allclose(p, [1.0 + 3.0 * math.cos(1.25), 2.0 + 3.0 * math.sin(1.25)])
    p, v = st.Line([1.0, 2.0], [0.5, 0.0]).sample(4.0)
    np.testing.assert_allclose(p, [3.0, 2.0])


def test_sampled_trajectory_interpolates_and_validates() -> None:
    circle = st.Circle([0.0, 0.0], 5.0, 0.3)
    times = np.linspace(0.0, 20.0, 201)
    pos, vel = circle.sample_many(times)
    s = st.SampledTrajectory(times, pos, vel)
    for t in np.linspace(0.05, 19.95, 57):
        np.testing.assert_allclose(s.sample(t)[0], circle.sample(t)[0], atol=1e-4)
    # velocities estimated when omitted
    s2 = st.SampledTrajectory(times, pos)
    np.testing.assert_allclose(s2.velocities[1:-1], vel[1:-1], atol=5e-3)
    # held with zero velocity outside the samples
    p, v = s.sample(-5.0)
    np.testing.assert_array_equal(p, pos[0])
    np.testing.assert_array_equal(v, [0.0, 0.0])
    np.testing.assert_array_equal(s.times, times)
    with pytest.raises(ValueError, match="times"):
        st.SampledTrajectory([0.0, 2.0, 1.0], np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="rows"):
        st.SampledTrajectory([0.0, 1.0], np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="not finite"):
        st.SampledTrajectory([0.0, 1.0], [[0.0, math.nan], [1.0, 1.0]], np.zeros((2, 2)))


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------


def test_wrap_angle_scalar_and_array() -> None:
    assert st.wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert st.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert st.wrap_angle(0.5) == 0.5
    a = np.linspace(-20.0, 20.0, 1001).reshape(7, 143)
    w = st.wrap_angle(a)
    assert w.shape == a.shape
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert isinstance(st.wrap_angle(7.0), float) and isinstance(st.wrap_angle(7), float)
    np.testing.assert_allclose(st.wrap_angle([7, -7]), [7 - 2 * math.pi, -7 + 2 * math.pi])
    np.testing.assert_allclose(st.wrap_angle(np.array([7, 0])), [7 - 2 * math.pi, 0.0])


def test_tracking_errors_and_rates() -> None:
    rng = np.random.default_rng(1)
    traj = st.Sinusoid()
    for _ in range(200):
        pose = rng.uniform([-20, -20, -4], [20, 20, 4])
        u, w, t = rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(0, 100)
        pd, vd = traj.sample(t)
        te = st.tracking_errors(pose, pd)
        assert te.e1 == pytest.approx(np.hypot(*(pd - pose[:2])))
        assert te.phi_d == pytest.approx(math.atan2(pd[1] - pose[1], pd[0] - pose[0]))
        assert te.e2 == pytest.approx(st.wrap_angle(te.phi_d - pose[2]))
        if te.e1 < 0.5:
            continue
        h = 1e-6

        def at(
            s: float, pose: np.ndarray = pose, u: float = u, w: float = w, t: float = t
        ) -> st.TrackingErrors:
            return st.tracking_errors(st.integrate_exact(pose, u, w, s), traj.sample(t + s)[0])

        plus, minus = at(h), at(-h)
        e1_fd = (plus.e1 - minus.e1) / (2 * h)
        phid_fd = st.wrap_angle(plus.phi_d - minus.phi_d) / (2 * h)
        assert st.e1_dot(te.phi_d, te.e2, vd, u) == pytest.approx(e1_fd, rel=1e-5, abs=1e-6)
        assert st.phi_d_dot(te.e1, te.phi_d, te.e2, vd, u) == pytest.approx(
            phid_fd, rel=1e-5, abs=1e-6
        )


def test_inflexible_bounds_formula() -> None:
    perf = st.PerformanceParams(13.0, 0.5, 0.2, 0.6, 0.4)
    for s in (-1.0, 1.0):
        for t in (0.0, 3.0, 50.0):
            b = st.inflexible_bounds(perf, s, t)
            rho = (13.0 - 0.5) * math.exp(-0.2 * t) + 0.5
            assert b.rho == pytest.approx(rho)
            assert st.performance_rho(perf, t) == pytest.approx(rho)
            assert b.e_r == pytest.approx((0.6 + s) * rho - 0.5 * s)
            assert b.e_l == pytest.approx((0.4 - s) * rho + 0.5 * s)
            h = 1e-6
            fd = st.inflexible_bounds(perf, s, t + h).e_r - st.inflexible_bounds(perf, s, t).e_r
            assert b.e_r_dot == pytest.approx(fd / h, rel=1e-4, abs=1e-8)
    assert st.initial_sign(0.0) == 1.0 and st.initial_sign(-0.1) == -1.0


def test_transform_error_and_lambdas() -> None:
    def z(e: float, ebar_r: float, ebar_l: float) -> float:
        return st.transform_error(e, ebar_r, ebar_l).zeta

    rng = np.random.default_rng(2)
    for _ in range(300):
        er, el = rng.uniform(0.1, 3.0, size=2)
        e = rng.uniform(-el * 0.99, er * 0.99)
        tr = st.transform_error(e, er, el)
        assert not tr.saturated
        S = er + el
        assert tr.zeta == pytest.approx(math.tan(math.pi * (2 * e - er + el) / (2 * S)))
        h = 1e-7 * S
        assert tr.lam == pytest.approx((z(e + h, er, el) - z(e - h, er, el)) / (2 * h), rel=1e-4)
        assert tr.lam_r == pytest.approx((z(e, er + h, el) - z(e, er - h, el)) / (2 * h), rel=1e-4)
        assert tr.lam_l == pytest.approx((z(e, er, el + h) - z(e, er, el - h)) / (2 * h), rel=1e-4)
        assert tr.lam > 0 and tr.lam_r < 0 < tr.lam_l
        g = st.auxiliary_gains(e, er, el)
        assert g.c_r == pytest.approx(-tr.lam / tr.lam_r)
        assert g.c_l == pytest.approx(tr.lam / tr.lam_l)
    sat = st.transform_error(2.0, 1.0, 1.0)
    assert sat.saturated and math.isfinite(sat.zeta) and sat.q == pytest.approx(1 - 1e-9)
    assert st.transform_error(2.0, 1.0, 1.0, q_max=0.9).q == pytest.approx(0.9)


def test_proximity_tau_and_eta_step() -> None:
    assert st.proximity_tau(10.0, 1.0, 4.0) == 0.0
    d, R, iota = 2.0, 1.0, 4.0
    assert st.proximity_tau(d, R, iota) == pytest.approx(math.expm1((iota * R - d) / (d - R)))
    assert st.proximity_tau(0.5, 1.0, 4.0) == 1e6
    assert st.proximity_tau(1.01, 1.0, 4.0, tau_max=10.0) == 10.0
    eta, c, kappa, tau, dt = 0.3, 2.0, 0.5, 0.4, 0.7
    x = c * kappa * dt
    expected = eta * math.exp(-x) + tau / kappa * (1 - math.exp(-x))
    assert st.eta_step_exact(eta, c, kappa, tau, dt) == pytest.approx(expected)
    assert st.eta_step_exact(eta, INF, kappa, tau, dt) == pytest.approx(tau / kappa)
    assert st.eta_rate(c, kappa, eta, tau) == pytest.approx(c * (-kappa * eta + tau))


def test_unicycle_integrators_agree() -> None:
    pose = np.array([1.0, -2.0, 0.4])
    exact = st.integrate_exact(pose, 1.3, 0.7, 0.5)
    p = pose.copy()
    for _ in range(1000):
        p = st.integrate_rk4(p, 1.3, 0.7, 0.5 / 1000)
    assert exact.shape == (3,)
    np.testing.assert_allclose(p, exact, atol=1e-10)
    np.testing.assert_allclose(st.unicycle_derivative(pose, 2.0, 0.3), [
        2 * math.cos(0.4), 2 * math.sin(0.4), 0.3])  # fmt: skip
    # straight line (w = 0) is exact too
    np.testing.assert_allclose(
        st.integrate_exact([0.0, 0.0, 0.0], 2.0, 0.0, 3.0), [6.0, 0.0, 0.0], atol=1e-12
    )


def test_pose_and_vector_inputs() -> None:
    ref = st.tracking_errors([1.0, 2.0, 0.3], [4.0, 6.0])
    for pose in ((1, 2, 0.3), np.array([1.0, 2.0, 0.3]), np.array([1, 2, 0.3], dtype=np.float32),
                 np.array([[1.0, 9.0], [2.0, 9.0], [0.3, 9.0]])[:, 0]):  # fmt: skip
        te = st.tracking_errors(pose, np.array([4, 6]))
        assert te.e1 == pytest.approx(ref.e1) and te.e2 == pytest.approx(ref.e2, rel=1e-6)
    with pytest.raises(TypeError):
        st.tracking_errors([1.0, 2.0], [4.0, 6.0])
    with pytest.raises(TypeError):
        st.tracking_errors("abc", [4.0, 6.0])
    with pytest.raises(TypeError):
        st.tracking_errors(np.zeros((3, 1)), [4.0, 6.0])


def test_cbf_row_h_dot_finite_difference() -> None:
    """h' from the constraint row (b - A w - alpha h) equals the time derivative of h (9) along
    the unicycle motion with a moving obstacle (central differences)."""
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(500):
        pose = rng.uniform([-10, -10, -math.pi], [10, 10, math.pi])
        u, w = rng.uniform(-2, 2), rng.uniform(-1.5, 1.5)
        obs = st.Obstacle(
            rng.uniform(-10, 10, 2), velocity=rng.uniform(-1, 1, 2),
            radius=rng.uniform(0.2, 2), margin=rng.uniform(0, 1), beta=rng.uniform(0, 5),
        )  # fmt: skip
        alpha = rng.uniform(0.1, 2.0)
        row = st.cbf_row(pose, u, obs, alpha)
        if row.distance < 0.5:
            continue
        h = 1e-6

        def h_at(s: float, pose: np.ndarray = pose, u: float = u, w: float = w,
                 obs: st.Obstacle = obs, alpha: float = alpha) -> st.CbfRow:  # fmt: skip
            return st.cbf_row(st.integrate_exact(pose, u, w, s), u, obs.at(s), alpha)

        plus, minus = h_at(h), h_at(-h)
        h_fd = (plus.h - minus.h) / (2 * h)
        scale = 1.0 + abs(row.b) + abs(row.a * w) + abs(alpha * row.h)
        assert st.cbf_h_dot(row, w, alpha) == pytest.approx(h_fd, abs=1e-6 * scale)
        assert row.b - row.a * w - alpha * row.h == pytest.approx(st.cbf_h_dot(row, w, alpha))
        phi_o_fd = st.wrap_angle(plus.phi_o - minus.phi_o) / (2 * h)
        assert row.phi_o_dot == pytest.approx(phi_o_fd, abs=1e-6 * (1 + abs(phi_o_fd)))
        d = np.hypot(*(obs.position - pose[:2]))
        phi_o = math.atan2(obs.position[1] - pose[1], obs.position[0] - pose[0])
        expected_h = d**2 - obs.beta * math.cos(pose[2] - phi_o) ** 2 - obs.safe_radius() ** 2
        assert row.h == pytest.approx(expected_h, abs=1e-9 * (1 + d**2))
        checked += 1
    assert checked > 400


# --------------------------------------------------------------------------------------------
# Filter (11)
# --------------------------------------------------------------------------------------------


def _violation(a: np.ndarray, b: np.ndarray, w: float) -> float:
    return float(np.sum(np.maximum(0.0, a * w - b) ** 2))


def _brute_force(w_star: float, a: np.ndarray, b: np.ndarray, w_max: float) -> tuple:
    """(feasible, w) by enumeration: the QP optimum is w*, a row's b/A, or a box end; if
    infeasible, the least summed squared violation over the box (piecewise quadratic: the
    minimiser is a breakpoint, a box end, or a stationary point of one piece)."""
    nz = a != 0
    knots = b[nz] / a[nz]
    lo, hi = (-w_max, w_max) if math.isfinite(w_max) else (-1e12, 1e12)
    cands = np.concatenate([[w_star, lo, hi], knots])
    cands = np.clip(cands, lo, hi)

    def ok(w: float) -> bool:
        return bool(np.all(a * w <= b + 1e-12 * (1 + np.abs(b))))

    feas = [c for c in cands if ok(c)]
    if feas:
        return True, min(feas, key=lambda c: (abs(c - w_star), c))
    pts = np.unique(np.clip(np.concatenate([[lo, hi], knots]), lo, hi))
    extra = []
    for x0, x1 in zip(pts[:-1], pts[1:]):
        mid = 0.5 * (x0 + x1)
        act = (a * mid - b > 0) & nz
        saa = np.sum(a[act] ** 2)
        if saa > 0:
            extra.append(np.clip(np.sum(a[act] * b[act]) / saa, x0, x1))
    allc = np.concatenate([pts, extra])
    f = np.array([_violation(a, b, c) for c in allc])
    return False, allc[np.argmin(f)]


def _random_instance(rng: np.random.Generator, feasible: bool) -> tuple:
    n = int(rng.integers(1, 7))
    a = rng.normal(0.0, 2.0, n)
    a[rng.random(n) < 0.1] = 0.0
    w_max = INF if rng.random() < 0.4 else float(rng.uniform(0.2, 3.0))
    if feasible:
        w0 = rng.uniform(-1.0, 1.0) * (w_max if math.isfinite(w_max) else 3.0)
        b = a * w0 + rng.exponential(1.0, n)
    else:
        b = rng.normal(0.0, 3.0, n)
    return float(rng.normal(0.0, 3.0)), a, b, w_max


def test_filter_against_brute_force() -> None:
    rng = np.random.default_rng(4)
    n_infeasible = 0
    for i in range(4000):
        w_star, a, b, w_max = _random_instance(rng, feasible=i % 2 == 0)
        r = st.filter_angular_speed(w_star, a, b, w_max)
        feasible, w_bf = _brute_force(w_star, a, b, w_max)
        assert r.feasible == feasible, (w_star, a, b, w_max)
        assert abs(r.w) <= w_max
        assert r.modified == (r.w != w_star)
        viol = np.maximum(0.0, a * r.w - b)
        assert r.max_violation == pytest.approx(viol.max(), abs=1e-12)
        if feasible:
            assert r.w == pytest.approx(w_bf, abs=1e-9 * (1 + abs(w_bf)))
            assert r.violated == 0
        else:
            n_infeasible += 1
            f, f_bf = _violation(a, b, r.w), _violation(a, b, w_bf)
            assert f <= f_bf * (1 + 1e-9) + 1e-12, (w_star, a, b, w_max)
            lower = max((bk / ak for ak, bk in zip(a, b) if ak < 0), default=-INF)
            upper = min((bk / ak for ak, bk in zip(a, b) if ak > 0), default=INF)
            assert r.lower == pytest.approx(lower) and r.upper == pytest.approx(upper)
    assert n_infeasible > 500


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::PendingDeprecationWarning")
def test_filter_against_osqp() -> None:
    osqp = pytest.importorskip("osqp")
    sparse = pytest.importorskip("scipy.sparse")
    major = int(str(getattr(osqp, "__version__", "1")).split(".")[0])
    polish = {"polishing": True} if major >= 1 else {"polish": True}
    rng = np.random.default_rng(5)
    solved = 0
    for _ in range(2000):
        w_star, a, b, w_max = _random_instance(rng, feasible=True)
        r = st.filter_angular_speed(w_star, a, b, w_max)
        assert r.feasible
        A = np.concatenate([a, [1.0]])[:, None]
        lo = np.concatenate([np.full(a.size, -np.inf), [-w_max]])
        hi = np.concatenate([b, [w_max]])
        prob = osqp.OSQP()
        prob.setup(
            P=sparse.csc_matrix([[1.0]]), q=np.array([-w_star]), A=sparse.csc_matrix(A),
            l=lo, u=hi, verbose=False, eps_abs=1e-9, eps_rel=1e-9, max_iter=200000, **polish,
        )  # fmt: skip
        res = prob.solve()
        if res.info.status != "solved":  # ADMM occasionally stalls; checked by brute force
            assert r.w == pytest.approx(_brute_force(w_star, a, b, w_max)[1], abs=1e-9)
            continue
        assert r.w == pytest.approx(res.x[0], abs=1e-5)
        solved += 1
    assert solved >= 1980


def test_filter_input_errors() -> None:
    with pytest.raises(ValueError, match="equal length"):
        st.filter_angular_speed(0.0, [1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="w_max"):
        st.filter_angular_speed(0.0, [1.0], [1.0], w_max=0.0)
    r = st.filter_angular_speed(0.7, [], [])
    assert r.w == 0.7 and r.feasible and not r.modified


# --------------------------------------------------------------------------------------------
# Controller
# --------------------------------------------------------------------------------------------


def _reset_paper_controller(params: st.ControllerParams | None = None) -> tuple:
    c = st.Controller(params or st.ControllerParams())
    p_d, v_d = st.Sinusoid().sample(0.0)
    pose = np.array([-10.0, -8.0, math.pi / 2])
    obs = [  # the paper's obstacles (as in conftest.paper_obstacles)
        st.Obstacle([40.0, 5.0], radius=1.5, margin=2.5),
        st.Obstacle([70.0, -10.0], radius=1.5, margin=2.5),
        st.Obstacle([170.0, 0.0], velocity=[-0.2, 0.0], radius=1.5, margin=2.5),
    ]
    report = c.reset(0.0, pose, p_d, v_d, obs)
    return c, pose, p_d, v_d, obs, report


def test_controller_reset_and_step() -> None:
    c = st.Controller(st.ControllerParams())
    assert not c.is_reset
    cmd = c.step(0.0, [0.0, 0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [], 1e-3)
    assert (cmd.u, cmd.w) == (0.0, 0.0) and cmd.status == st.status.not_reset
    c, pose, p_d, v_d, obs, report = _reset_paper_controller()
    assert c.is_reset and c.t0 == 0.0
    assert report.in_safe_sets and report.first_unsafe == -1
    assert report.e1 == pytest.approx(np.hypot(10.0, 8.0))
    assert report.min_h == pytest.approx(min(st.cbf_row(pose, 0.0, o, 0.5).h for o in obs))
    np.testing.assert_array_equal(c.eta, np.zeros(4))
    cmd = c.evaluate(0.0, pose, p_d, v_d, obs)
    np.testing.assert_array_equal(c.eta, np.zeros(4))  # evaluate leaves the state alone
    cmd2 = c.step(0.0, pose, p_d, v_d, obs, 1e-3)
    assert cmd == cmd2 and math.isfinite(cmd.u) and math.isfinite(cmd.w)
    u, w, status = cmd2
    assert (u, w, status) == (cmd2.u, cmd2.w, cmd2.status)
    assert c.params == st.ControllerParams()
    # obstacles as list, tuple, or None/[] for none
    same = c.evaluate(1e-3, pose, p_d, v_d, tuple(obs))
    assert same == c.evaluate(1e-3, pose, p_d, v_d, obs)
    assert c.evaluate(1e-3, pose, p_d, v_d, None) == c.evaluate(1e-3, pose, p_d, v_d, [])
    assert c.diagnostics.n_obstacles == 0


def test_controller_reset_errors() -> None:
    c = st.Controller(st.ControllerParams())
    with pytest.raises(ValueError, match="funnel"):
        c.reset(0.0, [0.0, 0.0, 0.0], [30.0, 0.0], [0.0, 0.0])  # e1 = 30 > 20.8
    with pytest.raises(ValueError, match="e1_min"):
        c.reset(0.0, [1.0, 1.0, 0.0], [1.0, 1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        c.reset(0.0, [math.nan, 1.0, 0.0], [5.0, 1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match=r"radius.*obstacle 1"):
        c.reset(0.0, [0.0, 0.0, -0.8], [10.0, 0.0], [0.0, 0.0],
                [st.Obstacle([9.0, 9.0]), st.Obstacle([9.0, 9.0], radius=0.0)])  # fmt: skip
    with pytest.raises(ValueError, match=r"initial e2 = 0 is outside its funnel \(0.3, 1.5\)"):
        c.reset(0.0, [0.0, 0.0, 0.0], [10.0, 0.0], [0.0, 0.0])  # s = +1: e2 must be > 0.3
    report = c.reset(0.0, [0.0, 0.0, -0.8], [10.0, 0.0], [0.0, 0.0], [st.Obstacle([0.5, 0.0])])
    assert not report.in_safe_sets and report.first_unsafe == 0 and report.min_h < 0


def test_non_finite_input_gives_zero_command() -> None:
    c, pose, p_d, v_d, obs, _ = _reset_paper_controller()
    for bad_pose in ([math.nan, -8.0, 1.0], [-10.0, math.inf, 1.0], [-10.0, -8.0, -math.inf]):
        cmd = c.step(0.0, bad_pose, p_d, v_d, obs, 1e-3)
        assert (cmd.u, cmd.w) == (0.0, 0.0)
        assert cmd.status & st.status.invalid_input
        assert st.Status.invalid_input in st.Status(cmd.status)
        assert "invalid_input" in repr(cmd)
    np.testing.assert_array_equal(c.eta, np.zeros(4))  # no advance after a zero command
    assert c.step(0.0, pose, [math.nan, 0.0], v_d, obs, 1e-3).status & st.status.invalid_input
    assert c.step(0.0, pose, p_d, v_d, obs, 0.0).status & st.status.invalid_input
    assert c.step(0.0, pose, p_d, v_d, obs, math.nan).status & st.status.invalid_input
    bad_obs = [st.Obstacle([math.nan, 0.0])]
    assert c.step(0.0, pose, p_d, v_d, bad_obs, 1e-3).status & st.status.invalid_input
    ok = c.step(0.0, pose, p_d, v_d, obs, 1e-3)
    assert ok.status & st.status.zero_command == 0 and ok.u != 0.0


def test_too_many_obstacles() -> None:
    c, pose, p_d, v_d, obs, _ = _reset_paper_controller(st.ControllerParams(max_obstacles=2))
    cmd = c.step(0.0, pose, p_d, v_d, obs, 1e-3)
    assert cmd.status == st.status.too_many_obstacles and (cmd.u, cmd.w) == (0.0, 0.0)


def test_set_eta_and_diagnostics_shapes() -> None:
    c, pose, p_d, v_d, obs, _ = _reset_paper_controller()
    c.set_eta([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(c.eta, [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(ValueError, match=r"eta\[2\]"):
        c.set_eta([0.0, 0.0, -1.0, 0.0])
    c.evaluate(0.0, pose, p_d, v_d, obs)
    d = c.diagnostics
    np.testing.assert_array_equal(d.eta, [0.1, 0.2, 0.3, 0.4])
    for name in ("e", "e_dot", "ebar_r", "ebar_l", "e_r", "e_l", "e_r_dot", "e_l_dot", "zeta",
                 "q", "lam", "lam_r", "lam_l", "saturated", "rho", "sign"):  # fmt: skip
        assert getattr(d, name).shape == (2,), name
    for name in ("eta", "eta_dot", "tau_bounds", "gains"):
        assert getattr(d, name).shape == (4,), name
    for name in ("h", "cbf_a", "cbf_b", "distance", "tau_o", "violation", "active", "infeasible"):
        assert getattr(d, name).shape == (3,), name
    assert d.saturated.dtype == bool and d.active.dtype == bool
    np.testing.assert_allclose(d.ebar_r, d.e_r + d.eta[[0, 2]])
    np.testing.assert_allclose(d.ebar_l, d.e_l + d.eta[[1, 3]])
    assert d.n_obstacles == 3 and isinstance(d.status, int)
    for k, o in enumerate(obs):
        row = st.cbf_row(pose, d.u, o, 0.5)
        assert d.h[k] == pytest.approx(row.h) and d.cbf_a[k] == pytest.approx(row.a)
        assert d.cbf_b[k] == pytest.approx(row.b)
    te = st.tracking_errors(pose, p_d)
    np.testing.assert_allclose(d.e, [te.e1, te.e2])
    assert d.phi_d == pytest.approx(te.phi_d)
    assert d.u == d.u_star == pytest.approx(d.a_surge / math.cos(te.e2))
    assert set(d.as_dict()) >= {"t", "eta", "h", "filter_feasible", "w_opt"}
    assert isinstance(d.filter, st.FilterResult) and d.filter.w == d.w_opt
    # the snapshot is a copy: later steps do not change it
    w_before = d.w
    c.set_eta([0.0, 0.0, 0.0, 0.0])
    c.evaluate(5.0, [0.0, -3.0, 0.0], p_d, v_d, [])
    assert d.w == w_before and d.n_obstacles == 3


def _closed_loop(scenario: Scenario, t_end: float) -> tuple:
    """Python loop over Controller.step, integrating eq. (1) with RK4 exactly as simulate()."""
    c = st.Controller(scenario.params)
    pose = np.asarray(scenario.initial_pose, dtype=float)
    p_d, v_d = scenario.reference.sample(0.0)
    c.reset(0.0, pose, p_d, v_d, [o.at(0.0) for o in scenario.obstacles])
    dt = scenario.dt
    snapshots = []
    us, ws = [], []
    for k in range(int(round(t_end / dt))):
        t = k * dt
        p_d, v_d = scenario.reference.sample(t)
        cmd = c.step(t, pose, p_d, v_d, [o.at(t) for o in scenario.obstacles], dt)
        us.append(cmd.u)
        ws.append(cmd.w)
        if k % 20 == 0 or cmd.status & st.status.filter_active:
            snapshots.append((c.diagnostics, scenario.params))
        pose = st.integrate_rk4(pose, cmd.u, cmd.w, dt)
    return snapshots, pose, np.array(us), np.array(ws)


@pytest.fixture(scope="module")
def closed_loop(completing_scenario: Scenario) -> tuple:
    return _closed_loop(completing_scenario, 80.0)


def test_closed_loop_identities(closed_loop: tuple) -> None:
    """Eq. (12): zeta_1' = -L1 zeta_1 and zeta_2' = -L2 zeta_2 + Lam_2 (w* - w_opt), with
    zeta_i' = Lam_i e_i' + Lam_ir (e_ir' + eta_ir') + Lam_il (e_il' + eta_il') from diagnostics."""
    snapshots, _, _, _ = closed_loop
    n_active = n_modified = 0
    for d, p in snapshots:
        if d.status & (st.status.guarantee_lost | st.status.u_saturated | st.status.w_saturated):
            continue
        zeta_dot = (
            d.lam * d.e_dot
            + d.lam_r * (d.e_r_dot + d.eta_dot[[0, 2]])
            + d.lam_l * (d.e_l_dot + d.eta_dot[[1, 3]])
        )
        terms = np.abs(d.lam * d.e_dot) + np.abs(d.lam_r * (d.e_r_dot + d.eta_dot[[0, 2]]))
        scale = 1.0 + terms + np.abs(d.lam_l * (d.e_l_dot + d.eta_dot[[1, 3]]))
        assert zeta_dot[0] == pytest.approx(-p.l_1 * d.zeta[0], abs=1e-9 * scale[0])
        rhs2 = -p.l_2 * d.zeta[1] + d.lam[1] * (d.w_star - d.w_opt)
        assert zeta_dot[1] == pytest.approx(rhs2, abs=1e-9 * scale[1])
        if d.status & st.status.filter_active:
            n_active += 1
            # the filter really changed w: the identity is not the unfiltered one
            n_modified += abs(d.w_star - d.w_opt) > 1e-6
            assert d.filter.feasible and np.any(d.active)
            assert d.w_opt == pytest.approx(d.filter_lower) or d.w_opt == pytest.approx(
                d.filter_upper
            )
        assert np.all(d.eta >= 0)
    assert n_active > 1000 and n_modified > 1000
    assert len(snapshots) > 4000


def test_python_loop_matches_simulate(closed_loop: tuple, completing_scenario: Scenario) -> None:
    _, pose, us, ws = closed_loop
    r = completing_scenario.simulate(t_final=80.0)
    assert r.steps == us.size
    np.testing.assert_allclose(r.u, us, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.w, ws, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.final_pose, pose, rtol=1e-12, atol=1e-12)


def test_zeta_dynamics_finite_difference(completing_result: st.SimulationResult) -> None:
    """The recorded zeta_1 decays as zeta_1' = -L1 zeta_1 (central differences, ZOH at 1 ms)."""
    r = completing_result
    l1 = 0.2
    z = r.zeta_1
    dz = (z[2:] - z[:-2]) / (r.t[2:] - r.t[:-2])
    ok = (r.status[1:-1] & (st.status.guarantee_lost | st.status.u_saturated)) == 0
    np.testing.assert_allclose(dz[ok], -l1 * z[1:-1][ok], atol=1e-3)  # max error ~3e-4


# --------------------------------------------------------------------------------------------
# simulate()
# --------------------------------------------------------------------------------------------

SCALARS = [
    "t", "x", "y", "phi", "e1", "e2", "phi_d", "e1_upper", "e1_lower", "e2_upper", "e2_lower",
    "e1_upper_inflexible", "e1_lower_inflexible", "e2_upper_inflexible", "e2_lower_inflexible",
    "eta_1r", "eta_1l", "eta_2r", "eta_2l", "zeta_1", "zeta_2", "tau", "u_star", "w_star",
    "w_opt", "u", "w", "x_measured", "y_measured", "phi_measured", "e1_measured", "e2_measured",
]  # fmt: skip
PER_OBSTACLE = ["h", "distance", "cbf_a", "cbf_b"]


def test_paper_scenario(paper_result: st.SimulationResult) -> None:
    r = paper_result
    rows = r.rows
    assert rows == len(r) == r.steps  # record_every = 1
    for name in SCALARS:
        a = getattr(r, name)
        assert a.shape == (rows,) and a.dtype == np.float64, name
        assert not a.flags.writeable
    for name in PER_OBSTACLE:
        a = getattr(r, name)
        assert a.shape == (rows, 3) and a.dtype == np.float64, name
    assert r.active.shape == (rows, 3) and r.active.dtype == np.bool_
    assert r.status.shape == (rows,) and r.status.dtype == np.uint32
    assert r.n_obstacles == 3 and r.final_pose.shape == (3,)
    assert r.reset_report.in_safe_sets
    # Known behaviour with the paper's parameters: e1 -> 0 makes phi_d, e2 erratic and e2 leaves
    # its (0.06 rad wide) funnel at about 53 s.
    assert not r.completed
    assert r.failure_status & st.status.bound_violation
    assert 45.0 < r.failure_time < 60.0
    assert r.t[-1] == pytest.approx(r.failure_time)
    assert r.status[-1] == r.failure_status
    np.testing.assert_allclose(np.diff(r.t), 1e-3, rtol=1e-9)
    for name in ("eta_1r", "eta_1l", "eta_2r", "eta_2l"):
        assert np.all(getattr(r, name) >= 0.0), name
    assert np.all(r.h >= 0.0)
    # before the failure every error is inside its flexible band
    inside = slice(0, rows - 1)
    assert np.all((r.e1_lower[inside] < r.e1[inside]) & (r.e1[inside] < r.e1_upper[inside]))
    assert np.all((r.e2_lower[inside] < r.e2[inside]) & (r.e2[inside] < r.e2_upper[inside]))
    d = r.as_dict()
    assert set(d) == set(SCALARS + PER_OBSTACLE + ["status", "active"])
    assert np.shares_memory(d["t"], r.t)  # views, no copies


def test_completing_scenario(completing_result: st.SimulationResult) -> None:
    r = completing_result
    assert r.completed and r.failure_status == 0
    assert r.steps == 120000 and r.t[-1] == pytest.approx(120.0 - 1e-3)
    assert np.all(r.h >= 0.0)
    assert np.all((r.e1_lower < r.e1) & (r.e1 < r.e1_upper))
    assert np.all((r.e2_lower < r.e2) & (r.e2 < r.e2_upper))
    etas = np.stack([r.eta_1r, r.eta_1l, r.eta_2r, r.eta_2l])
    assert np.all(etas >= 0.0) and etas.max() > 1.0  # the bounds really flexed
    assert np.any(r.tau > 0)
    assert np.count_nonzero(r.status & st.status.filter_active) > 1000
    assert np.any(r.active)
    assert np.all(r.status & st.status.guarantee_lost == 0)
    # flexible bounds contain the inflexible ones (eta >= 0)
    assert np.all(r.e1_upper >= r.e1_upper_inflexible) and np.all(
        r.e1_lower <= r.e1_lower_inflexible
    )


def test_simulate_options(completing_scenario: Scenario) -> None:
    r = completing_scenario.simulate(t_final=10.0, record_every=100, integrator="exact")
    assert r.steps == 10000 and r.rows == 100
    np.testing.assert_allclose(r.t, np.arange(100) * 0.1, atol=1e-9)
    r2 = completing_scenario.simulate(t_final=10.0, integrator=st.Integrator.rk4, substeps=4)
    np.testing.assert_allclose(r2.final_pose, r.final_pose, atol=1e-6)
    # a Trajectory type is accepted directly (implicit conversion), obstacles may be a tuple
    r3 = st.simulate(completing_scenario.params, st.Line([0.0, 0.0], [0.5, 0.0]),
                     tuple(completing_scenario.obstacles), completing_scenario.initial_pose,
                     t_final=10.0, integrator="exact", record_every=100)  # fmt: skip
    np.testing.assert_array_equal(r3.u, r.u)
    empty = st.simulate(st.ControllerParams(), st.Sinusoid(), [], [-10.0, -8.0, 1.5],
                        t_final=1.0)  # fmt: skip
    assert empty.h.shape == (1000, 0) and empty.active.shape == (1000, 0)
    with pytest.raises(ValueError, match="dt"):
        completing_scenario.simulate(dt=0.0)
    with pytest.raises(ValueError, match="t_final"):
        completing_scenario.simulate(t_final=-1.0)
    with pytest.raises(ValueError, match="substeps"):
        completing_scenario.simulate(substeps=0)
    with pytest.raises(ValueError, match="integrator"):
        completing_scenario.simulate(integrator="euler")
    with pytest.raises(ValueError, match="kappa_1"):
        st.simulate(st.ControllerParams(kappa_1=0.0), st.Sinusoid(), [], [-10.0, -8.0, 1.5])
    with pytest.raises(ValueError, match="funnel"):
        st.simulate(st.ControllerParams(), st.Sinusoid(), [], [-30.0, -8.0, 1.5])


def test_simulate_stop_on(paper_scenario: Scenario) -> None:
    r = paper_scenario.simulate(t_final=100.0, stop_on=0)
    assert r.completed and r.steps == 100000
    assert np.any(r.status & st.status.bound_violation)  # recorded, but did not stop
    r2 = paper_scenario.simulate(t_final=100.0, stop_on=st.status.zero_command)
    assert r2.completed
    np.testing.assert_array_equal(r2.u, r.u)


def test_simulation_arrays_outlive_result(completing_scenario: Scenario) -> None:
    r = completing_scenario.simulate(t_final=2.0)
    t = r.t
    expected = t.copy()
    del r
    np.testing.assert_array_equal(t, expected)  # the view keeps the C++ buffers alive
    with pytest.raises(ValueError):
        t[0] = 1.0


def test_simulate_releases_gil(paper_scenario: Scenario) -> None:
    gaps = []
    worker_time = []

    def work() -> None:
        t0 = time.perf_counter()
        paper_scenario.simulate(stop_on=0, dt=2.5e-4, record_every=1000)  # ~1.2e6 steps
        worker_time.append(time.perf_counter() - t0)

    th = threading.Thread(target=work)
    last = time.perf_counter()
    th.start()
    while th.is_alive():
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
        time.sleep(0.0005)
    th.join()
    # with the GIL held during the C++ run the main thread would stall for the whole run
    assert max(gaps) < 0.5 * worker_time[0]


# --------------------------------------------------------------------------------------------
# Wheels
# --------------------------------------------------------------------------------------------


def test_mecanum_wheels() -> None:
    wh = st.MecanumWheels(0.2, 0.15, 0.05, 10.0)
    wh.validate()
    s = wh.inverse(0.4, -0.1, 0.3)
    k = 0.35
    vx, vy, w = 0.4, -0.1, 0.3
    expected = np.array([vx - vy - k * w, vx + vy + k * w, vx + vy - k * w, vx - vy + k * w])
    np.testing.assert_allclose(s, expected / 0.05)
    np.testing.assert_allclose(wh.forward(s), [0.4, -0.1, 0.3])
    assert st.MecanumWheels.count == 4
    c = wh.command(2.0, 1.0)
    assert c.saturated and c.scale < 1.0
    assert np.max(np.abs(c.speeds)) == pytest.approx(10.0)
    assert c.u / c.w == pytest.approx(2.0)
    np.testing.assert_allclose(c.speeds, wh.inverse(c.u, 0.0, c.w))
    free = wh.command(0.1, 0.0)
    assert not free.saturated and free.scale == 1.0
    with pytest.raises(ValueError, match="MecanumWheels.radius"):
        st.MecanumWheels(0.2, 0.15, 0.0).validate()


def test_differential_wheels() -> None:
    wh = st.DifferentialWheels(0.4, 0.1, 5.0)
    s = wh.inverse(0.3, 0.0, 0.5)
    np.testing.assert_allclose(s, [(0.3 - 0.1) / 0.1, (0.3 + 0.1) / 0.1])
    np.testing.assert_allclose(wh.forward(s), [0.3, 0.0, 0.5])
    c = wh.command(1.0, 2.0)
    assert c.speeds.shape == (2,) and c.saturated
    assert c.w / c.u == pytest.approx(2.0)
    assert st.DifferentialWheels.count == 2
    with pytest.raises(ValueError, match="track_width"):
        st.DifferentialWheels(-1.0).validate()
    with pytest.raises(ValueError, match="max_wheel_speed"):
        st.DifferentialWheels(max_wheel_speed=0.0).validate()
