"""The seeded sensor model of simulate() through Python: clean runs unchanged bit for bit,
true vs measured columns, determinism per seed, noise statistics, delay and drops."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import safetrack as st
from safetrack import _core


def _paper(t_final: float = 60.0, dt: float = 0.01, sensing: object = None) -> object:
    sc = st.scenarios.get_scenario("paper", preset="robust")
    kw = {} if sensing is None else {"sensing": sensing}
    return _core.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                          t_final=t_final, dt=dt, **kw)


def test_zero_sensor_is_bit_identical_to_a_clean_run() -> None:
    clean = _paper()
    zero = _paper(sensing=_core.SensorParams())
    a, b = clean.as_dict(), zero.as_dict()
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for c in ("x", "y", "phi", "e1", "e2"):
        np.testing.assert_array_equal(getattr(clean, c), getattr(clean, c + "_measured"))


def test_sensed_run_records_true_and_measured_errors() -> None:
    sp = _core.SensorParams(position_std=0.01, heading_std=0.0175, delay_steps=2, seed=3)
    r1, r2 = _paper(sensing=sp), _paper(sensing=sp)
    np.testing.assert_array_equal(r1.x, r2.x)  # deterministic per seed
    np.testing.assert_array_equal(r1.e2_measured, r2.e2_measured)
    r3 = _paper(sensing=_core.SensorParams(position_std=0.01, heading_std=0.0175,
                                           delay_steps=2, seed=4))
    n = min(r1.rows, r3.rows)
    assert not np.array_equal(r1.x_measured[:n], r3.x_measured[:n])
    ref = _core.Sinusoid()
    pd = np.array([ref.sample(t)[0] for t in r1.t])
    np.testing.assert_allclose(r1.e1, np.hypot(pd[:, 0] - r1.x, pd[:, 1] - r1.y), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(
        r1.e1_measured, np.hypot(pd[:, 0] - r1.x_measured, pd[:, 1] - r1.y_measured),
        rtol=0, atol=1e-12)
    assert np.max(np.abs(r1.e1 - r1.e1_measured)) > 1e-3
    # delayed by 2 steps, noise 1 cm per axis
    dev = np.hypot(r1.x_measured[2:] - r1.x[:-2], r1.y_measured[2:] - r1.y[:-2])
    assert 0.005 < np.median(dev) < 0.02
    assert pickle.loads(pickle.dumps(r1)).e1_measured.tolist() == r1.e1_measured.tolist()


def test_sensor_model_statistics_delay_and_drops() -> None:
    sp = _core.SensorParams(position_std=0.002, heading_std=0.0035, seed=11)
    m = _core.SensorModel(sp)
    n = 20000
    z = np.array([m.measure([1.0, 2.0, 0.5]) for _ in range(n)]) - [1.0, 2.0, 0.5]
    for col, s in ((0, 0.002), (1, 0.002), (2, 0.0035)):
        assert abs(z[:, col].mean()) < 5 * s / np.sqrt(n)
        assert abs(z[:, col].std() / s - 1) < 5 * np.sqrt(0.5 / n)
    m.restart()
    z2 = np.array([m.measure([1.0, 2.0, 0.5]) for _ in range(n)]) - [1.0, 2.0, 0.5]
    np.testing.assert_array_equal(z, z2)

    d = _core.SensorModel(_core.SensorParams(delay_steps=3, drop_probability=0.25, seed=2))
    out = np.array([d.measure([float(k), 0.0, 0.0])[0] for k in range(4000)])
    assert out[0] == 0.0
    fresh = out == np.maximum(np.arange(4000) - 3, 0)
    held = ~fresh
    assert np.all(out[1:][held[1:]] == out[:-1][held[1:]])  # a lost frame holds the last pose
    assert abs(held[4:].mean() - 0.25) < 0.03


@pytest.mark.parametrize("kw, msg", [
    ({"position_std": -1.0}, "position_std = -1 is out of range; allowed: [0, inf)"),
    ({"heading_std": float("inf")}, "heading_std"),
    ({"delay_steps": -1}, "delay_steps = -1 is out of range"),
    ({"drop_probability": 1.0}, "drop_probability = 1 is out of range; allowed: [0, 1)"),
])
def test_sensor_params_validation(kw: dict, msg: str) -> None:
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace(")", r"\)")):
        _core.SensorParams(**kw)
