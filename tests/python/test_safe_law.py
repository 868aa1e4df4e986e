"""The `safe` preset (docs/safe_law.md, section 3): shipped in every scenario file, accepted by
the campaign tool, and safe on simulated runs (true pose, funnels, limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import safetrack as st
from safetrack.campaign.families import load_families, sample_run
from safetrack.campaign.runner import RunTask, declare_sensing, execute, preset_params
from safetrack.scenarios import load_scenario

SCENARIOS = ("paper", "experiment")


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_scenario_file_ships_the_safe_preset(name: str) -> None:
    sc = load_scenario(name)
    assert "safe" in sc.preset_names()
    p = sc.preset("safe")
    assert p.method == st.Method.safe
    assert list(p.tau_scale) == [0.0, 0.0, 0.0, 0.0]
    assert p.cos_e2_min == 0.5
    assert p.beta_ratio == 0.25
    # Only the limit widths and the decay bounds come from the preset (the rest at reset).
    assert p.perf_1.rho_inf > 0 and p.perf_2.rho_inf > 0
    assert math.isfinite(p.u_max) and math.isfinite(p.w_max)
    # The other presets do not change.
    assert sc.preset("robust").method == st.Method.proposed
    assert sc.preset("paper").method == st.Method.proposed


@pytest.mark.parametrize("scale", SCENARIOS)
def test_campaign_accepts_the_safe_preset(scale: str) -> None:
    assert preset_params(scale, "safe").method == st.Method.safe


def test_campaign_declares_the_run_sensor_to_the_controller() -> None:
    fam = {f.label: f for f in load_families("sensing")}
    spec = sample_run(fam["sensing/noise-10mm"], 7, 0)
    p = declare_sensing(preset_params("paper", "safe"), spec)
    assert p.position_noise == 0.01
    assert p.heading_noise == pytest.approx(math.radians(1.0))
    spec = sample_run(fam["sensing/delay-30ms"], 7, 0)
    p = declare_sensing(preset_params("paper", "safe"), spec)
    assert p.sensing_delay == pytest.approx(0.03)
    assert p.position_noise == 0.0


def test_safe_preset_accepts_starts_the_robust_preset_refuses() -> None:
    """Any heading, near and far: every start with e1(0) >= e1_min is accepted by reset."""
    sc = load_scenario("paper")
    pd, vd = sc.reference.sample(0.0)
    robust = st.Controller(sc.preset("robust"))
    safe = st.Controller(sc.preset("safe"))
    refused_by_robust = 0
    rng = np.random.default_rng(3)
    for _ in range(200):
        d, a, phi = rng.uniform(1e-3, 25.0), rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi)
        pose = [pd[0] - d * np.cos(a), pd[1] - d * np.sin(a), phi]
        try:
            robust.reset(0.0, pose, pd, vd)
        except ValueError:
            refused_by_robust += 1
        safe.reset(0.0, pose, pd, vd)  # never raises
    assert refused_by_robust > 50


@pytest.mark.parametrize("family,index", [("moving", 0), ("starts", 1), ("sensing", 2)])
def test_safe_campaign_runs_are_safe_and_complete(family: str, index: int) -> None:
    fam = load_families(family)[-1 if family == "sensing" else 0]
    row = execute(RunTask(fam, 7, index, "safe"))
    assert row["failure_kind"] in ("", "funnel_exit") or row["completed"], row["failure_detail"]
    assert row["completed"], (row["failure_kind"], row["failure_detail"])
    assert not row["collision"]
    assert not (row["clearance_min"] < -1e-3)
    assert row["infeasible_steps"] == 0
    assert not row["limits"]


#: The campaign runs (seed 7) that left the safe set before the heading weight was scaled at a
#: start outside the safe set (docs/safe_law.md#start-outside): each starts 7-16 cm outside a
#: safe disc facing the obstacle, h < 0 with the full heading weight.
START_OUTSIDE = [(f"sensing/{v}", 186) for v in ("noise-2mm", "noise-10mm", "delay-10ms",
                                               "delay-30ms")] + [("shapes/lemniscate", 118)]


@pytest.mark.parametrize("label,index", START_OUTSIDE)
def test_safe_starts_outside_the_safe_set_stay_out_of_the_disc(label: str, index: int) -> None:
    base = label.split("/")[0]
    fam = next(f for f in load_families(base) if f.label == label)
    spec = sample_run(fam, 7, index)
    # the start is outside the disc but outside the safe set (h < 0 at full weight)
    x, y, phi = spec.initial_pose
    p = preset_params(spec.scale, "safe")
    h0 = []
    for o in spec.obstacles:
        c = o.to_core()
        r = c.safe_radius()
        dx, dy = c.position[0] - x, c.position[1] - y
        g = (1 + math.cos(phi - math.atan2(dy, dx))) ** 2 / 4
        assert math.hypot(dx, dy) > r
        h0.append(dx * dx + dy * dy - max(c.beta, p.beta_ratio * r * r) * g - r * r)
    assert min(h0) < 0
    row = execute(RunTask(fam, 7, index, "safe"))
    assert row["clearance_min"] >= -1e-3, row["clearance"]  # true pose
    assert row["infeasible_steps"] == 0
    assert not row["collision"]
    assert not row["limits"]


#: Runs of the held-out family `mixed` (seed 7) that stopped at a measured e2 bound before the
#: closing-rate cap (docs/safe_law.md#design-close-rate, 3.19): after a filter hold the shrinking
#: e1 band dragged e1 from 0.39 m to 0.06 m in 0.6 s, where phi_d' outran w_max.
CLOSE_RATE = [("mixed/circle-moving-noise-delay", 11), ("mixed/circle-moving-noise-delay", 142)]


@pytest.mark.parametrize("label,index", CLOSE_RATE)
def test_safe_runs_dragged_onto_the_reference_complete(label: str, index: int) -> None:
    fam = next(f for f in load_families(label.split("/")[0]) if f.label == label)
    spec = sample_run(fam, 7, index)
    assert any(math.hypot(*o.velocity) > 0.0 for o in spec.obstacles)  # moving obstacles
    assert spec.sensing["position_std"] > 0.0 and spec.sensing["delay_steps"] > 0  # noise, delay
    row = execute(RunTask(fam, 7, index, "safe"))
    assert row["completed"], (row["failure_kind"], row["failure_time"], row["failure_detail"])
    assert not row["funnel_exit"] and not row["funnel_exit_measured"]
    assert row["e2_margin_measured_min"] > 0.0
    assert row["clearance_min"] >= -1e-3, row["clearance"]  # true pose
    assert not row["collision"] and not row["limits"]
    assert row["infeasible_steps"] == 0


#: Campaign runs (seed 7) that parked on a safe circle before the deadlock escape
#: (docs/safe_law.md#design-escape): final e1 95 m, 14.6 m, 0.2 m after a 51 m episode, 50 m, 49 m.
PARKED = [("moving", 22), ("moving", 2), ("moving", 1), ("static", 1), ("static", 54)]


@pytest.mark.parametrize("label,index", PARKED)
def test_safe_runs_that_parked_track_again(label: str, index: int) -> None:
    fam = next(f for f in load_families(label.split("/")[0]) if f.label == label)
    row = execute(RunTask(fam, 7, index, "safe"))
    assert row["completed"]
    assert row["clearance_min"] >= -1e-3, row["clearance"]  # true pose
    assert not row["collision"] and not row["funnel_exit"]
    assert row["infeasible_steps"] == 0
    assert row["final_e1"] < 1.0
    assert row["peak_e1"] < 5.0


#: Campaign runs (seed 7) held in the heading latch before the closing rate of the surge law was
#: capped at u_max (docs/safe_law.md#design-capped-rate, 3.20): e2 side-on in a heading band
#: wider than 2 pi, final e1 88.5 m, 105.6 m and 60.6 m, 12-31 s of nominal-command lag per
#: obstacle.
LATCHED = [("sensing/delay-10ms", 40), ("sampling/20ms", 86), ("latency/moving-delay-30ms", 50)]


@pytest.mark.parametrize("label,index", LATCHED)
def test_safe_runs_held_in_the_heading_latch_track_again(label: str, index: int) -> None:
    fam = next(f for f in load_families(label.split("/")[0]) if f.label == label)
    row = execute(RunTask(fam, 7, index, "safe"))
    assert row["completed"], (row["failure_kind"], row["failure_time"], row["failure_detail"])
    assert row["clearance_min"] >= -1e-3, row["clearance"]  # true pose
    assert not row["collision"] and not row["funnel_exit"] and not row["limits"]
    assert row["infeasible_steps"] == 0
    assert row["final_e1"] < 1.0
    assert row["lag_nominal_per_obstacle"] < 3.0


def test_safe_preset_on_the_paper_scenario() -> None:
    """The paper's scenario at 10 ms: safe on the true pose, errors inside their funnels, limits
    respected, no lost guarantee."""
    sc = load_scenario("paper")
    p = sc.preset("safe")
    res = st.simulate(p, sc.reference, sc.obstacles, sc.initial_pose, t_final=sc.t_final, dt=0.01)
    assert res.completed
    status = np.asarray(res.status)
    assert not np.any(status & int(st.status.guarantee_lost))
    t, x, y = np.asarray(res.t), np.asarray(res.x), np.asarray(res.y)
    for o in sc.obstacles:
        c = np.asarray(o.position)[None, :] + t[:, None] * np.asarray(o.velocity)[None, :]
        d = np.hypot(x - c[:, 0], y - c[:, 1])
        assert d.min() >= o.radius + o.margin
    for e, lo, up in ((res.e1, res.e1_lower, res.e1_upper), (res.e2, res.e2_lower, res.e2_upper)):
        e, lo, up = np.asarray(e), np.asarray(lo), np.asarray(up)
        assert np.all((e > lo) & (e < up))
    assert np.abs(res.u).max() <= p.u_max and np.abs(res.w).max() <= p.w_max
    eta = np.stack([res.eta_1r, res.eta_1l, res.eta_2r, res.eta_2l])
    assert np.all(eta >= 0) and np.all(np.isfinite(eta))
    after = t >= 20.0
    assert np.mean(np.abs(np.asarray(res.e1)[after])) <= 0.5


@pytest.mark.parametrize(("time_model", "dt"), [("zoh", 1e-3), ("zoh", 1e-2), ("continuous", None)])
def test_safe_preset_meets_the_five_objectives(time_model: str, dt: float | None) -> None:
    """Issue 7: on the paper scenario the safe preset meets REPORT.md's five objectives at 1 and
    10 ms and in continuous time (the paper's measurements, safetrack.paper.runs)."""
    from safetrack.paper.runs import execute, objectives

    sc = load_scenario("paper")
    run = execute(sc, "safe", "proposed", time_model, dt, params=sc.preset("safe"))
    obj = objectives(run.metrics)
    assert obj["all"], obj
    assert min(run.metrics["min_clearance"]) > 0.1
