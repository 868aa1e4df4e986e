"""safetrack campaign: families (validation, layout rules), metrics, Wilson intervals, the two
engines giving identical runs.parquet content, resume, Ctrl-C, reruns bit for bit, the CLI."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import safetrack as st
from safetrack import _core
from safetrack.campaign import (
    CampaignConfig,
    CampaignError,
    FamilyError,
    list_families,
    load_families,
    run_campaign,
    sample_run,
    wilson,
)
from safetrack.campaign import runner as runner_mod
from safetrack.campaign.families import parse_family
from safetrack.campaign.metrics import run_metrics
from safetrack.cli import main

QUICK = """
[family]
name = "ci"
scale = "paper"
dt = 0.01
duration = [25.0, 30.0]

[reference]
type = "sinusoid"
[reference.sinusoid]
vx = [0.4, 0.6]
amplitude = [5.0, 12.0]
omega = [0.03, 0.07]

[obstacles]
count = [1, 3]
radius = [1.0, 2.0]
margin = [2.0, 3.0]
beta = 1.0
approach = [0.3, 0.95]
window = [6.0, 4.0]

[start]
distance = [11.0, 18.0]
heading_error = [0.4, 1.3]

[[variants]]
name = "static"

[[variants]]
name = "moving"
obstacles = { speed = [0.0, 0.3] }

[[variants]]
name = "noise"
sensing = { position_std = 0.002, heading_std = 0.0035, delay = 0.02 }
"""

STARTS = """
[family]
name = "cistarts"
scale = "paper"
dt = 0.02
duration = 20.0
[reference]
type = ["line", "circle"]
[reference.line]
speed = 0.5
heading = [-1.0, 1.0]
[reference.circle]
radius = 40.0
speed = 0.5
[obstacles]
count = [0, 1]
radius = 1.5
margin = 2.5
beta = 1.0
window = [5.0, 5.0]
[start]
distance = [2.0, 20.0]
heading = "any"
"""


@pytest.fixture(scope="module")
def family_files(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    d = tmp_path_factory.mktemp("families")
    (d / "ci.toml").write_text(QUICK, encoding="utf-8")
    (d / "cistarts.toml").write_text(STARTS, encoding="utf-8")
    return [str(d / "ci.toml"), str(d / "cistarts.toml")]


def _cfg(files: list[str], out: Path, **kw: object) -> CampaignConfig:
    # robust: its refusals exercise the "refused" rows (safe accepts every start)
    base = {"runs": 5, "seed": 7, "out": out, "progress": False, "figures": False,
            "preset": "robust"}
    base.update(kw)
    return CampaignConfig(families=files, **base)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ families ---


def test_shipped_families_load_and_sample_valid_layouts() -> None:
    names = list_families()
    for want in ("static", "moving", "shapes", "starts", "sampling", "sensing", "experiment",
                 "latency", "mixed"):
        assert want in names
    labels = [f.label for n in names for f in load_families(n)]
    for want in ("shapes/line", "shapes/circle", "shapes/lemniscate", "sampling/20ms",
                 "sensing/noise-10mm", "sensing/delay-30ms", "latency/20ms-delay-30ms",
                 "latency/moving-delay-30ms", "mixed/circle-moving-noise-delay",
                 "mixed/line-moving-10mm"):
        assert want in labels
    for name in names:
        for fam in load_families(name):
            for i in range(3):
                spec = sample_run(fam, 3, i)
                _check_layout(spec)
    noisy = sample_run(load_families("sensing")[1], 1, 0)
    assert noisy.sensing["position_std"] == 0.01
    assert noisy.sensing["heading_std"] == pytest.approx(math.radians(1.0))
    delayed = sample_run(load_families("sensing")[3], 1, 0)
    assert delayed.sensing["delay_steps"] == 3 and delayed.dt == 0.01
    # latency: 30 ms at dt 20 ms rounds to 2 steps (40 ms)
    slow = sample_run(load_families("latency")[0], 1, 0)
    assert slow.sensing["delay_steps"] == 2 and slow.dt == 0.02
    # variants of one file share the layout
    a, b = (sample_run(f, 1, 4) for f in load_families("sampling")[:2])
    assert [o.position for o in a.obstacles] == [o.position for o in b.obstacles]
    assert (a.dt, b.dt) == (0.001, 0.01)


def _check_layout(spec: object) -> None:
    ref = spec.reference()  # type: ignore[attr-defined]
    t = np.linspace(0.0, spec.duration, 4001)  # type: ignore[attr-defined]
    path = np.array([ref.sample(float(s))[0] for s in t])
    obs = spec.obstacles  # type: ignore[attr-defined]
    start = np.array(spec.initial_pose[:2])  # type: ignore[attr-defined]
    centres = []
    for o in obs:
        c = np.array(o.position) + np.outer(t, o.velocity)
        centres.append(c)
        frac = np.hypot(*(path - c).T).min() / o.safe_radius
        assert 0.3 - 1e-3 <= frac <= 0.95 + 1e-3
        assert np.hypot(*(start - c[0])) > o.safe_radius
    for i in range(len(obs)):
        for j in range(i):
            gap = np.hypot(*(centres[i] - centres[j]).T).min()
            assert gap > obs[i].safe_radius + obs[j].safe_radius


def test_sampling_is_deterministic_per_seed_family_index(family_files: list[str]) -> None:
    fam = load_families(family_files[0])[0]
    a, b = sample_run(fam, 7, 3), sample_run(fam, 7, 3)
    assert a.params() == b.params()
    assert sample_run(fam, 8, 3).params() != a.params()
    assert sample_run(fam, 7, 4).params() != a.params()


@pytest.mark.parametrize("edit, msg", [
    (("[family]", "[family]\nbogus = 1"), "family.bogus: unknown key"),
    (('type = "sinusoid"', 'type = "spiral"'), "reference.type: 'spiral' is unknown"),
    (("count = [1, 3]", "count = [3, 1]"), "obstacles.count: [lo, hi] = [3, 1] has lo > hi"),
    (("count = [1, 3]", "count = [1.5, 3]"), "obstacles.count[0]: expected an integer"),
    (("approach = [0.3, 0.95]", "approach = [0.3, 1.2]"), "hi must be < 1"),
    (("radius = [1.0, 2.0]", "radius = -1.0"), "obstacles.radius: -1.0 is out of range"),
    (('scale = "paper"', 'scale = "huge"'), "family.scale: 'huge' is unknown"),
    (("heading_error = [0.4, 1.3]", ""), "give exactly one of heading_error"),
    (('name = "moving"', 'name = "a/b"'), "variants[1].name"),
    (("obstacles = { speed", "obstacle = { speed"), "variants[1].obstacle: unknown table"),
    (("vx = [0.4, 0.6]", "vx = { choice = [] }"), "reference.sinusoid.vx: expected"),
])
def test_family_validation_errors(tmp_path: Path, edit: tuple[str, str], msg: str) -> None:
    text = QUICK.replace(*edit, 1)
    assert text != QUICK
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(FamilyError) as err:
        load_families(str(p))
    assert str(p) in str(err.value)
    assert msg in str(err.value)


def test_family_name_and_file_errors(tmp_path: Path) -> None:
    with pytest.raises(FamilyError, match="'statik' is unknown; shipped: static"):
        load_families("statik")
    with pytest.raises(FamilyError, match="cannot read family file"):
        load_families(str(tmp_path / "missing.toml"))
    (tmp_path / "x.toml").write_text("[family\n", encoding="utf-8")
    with pytest.raises(FamilyError, match="invalid TOML"):
        load_families(str(tmp_path / "x.toml"))
    with pytest.raises(FamilyError, match="missing required table"):
        parse_family({"family": {"name": "a", "scale": "paper", "dt": 0.01, "duration": 1.0}})


# ------------------------------------------------------------------------------- metrics ---


def test_wilson_interval_values() -> None:
    w = wilson(5, 10)
    assert w["rate"] == 0.5
    assert w["lo"] == pytest.approx(0.236593, abs=1e-6)
    assert w["hi"] == pytest.approx(0.763407, abs=1e-6)
    w = wilson(0, 10)
    assert (w["rate"], w["lo"]) == (0.0, 0.0)
    assert w["hi"] == pytest.approx(0.277533, abs=1e-6)
    w = wilson(200, 200)
    assert w["hi"] == 1.0 and w["lo"] == pytest.approx(0.981155, abs=1e-6)
    assert math.isnan(wilson(0, 0)["rate"])


def test_metrics_on_the_paper_scenario_without_the_filter() -> None:
    """Without the CBF the robust preset crosses every safe line (README table): the metrics
    find it on the true pose, with the same clearances as safetrack.metrics."""
    from safetrack.campaign.families import ObstacleSpec
    from safetrack.metrics import run_metrics as scenario_metrics

    sc = st.scenarios.get_scenario("paper", method="no_filter", preset="robust")
    res = _core.simulate(sc.params, sc.reference, sc.obstacles, sc.initial_pose,
                         t_final=sc.t_final, dt=0.01)
    obs = [ObstacleSpec(tuple(o.position), tuple(o.velocity), o.radius, o.margin, o.beta)
           for o in sc.obstacles]
    m = run_metrics(res, obs, t_final=sc.t_final, u_max=sc.params.u_max,
                    w_max=sc.params.w_max)
    ref = scenario_metrics(res, sc)
    np.testing.assert_allclose(m["clearance"], ref["min_clearance"], rtol=0, atol=1e-12)
    assert m["unsafe"] and not m["collision"] and m["failure_kind"] == "unsafe"
    assert m["completed"] and m["reached_end"] and m["infeasible_steps"] == 0
    assert m["u_abs_max"] <= 3.0 and not m["limits"]
    assert 0.0 < m["mean_e1"] < m["peak_e1"]


# ------------------------------------------------------------------------------ campaigns ---


def _content(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "runs.parquet")


def test_engines_and_worker_counts_give_identical_runs(family_files: list[str],
                                                       tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    r1 = run_campaign(_cfg(family_files, tmp_path / "local1", workers=1, figures=True))
    r2 = run_campaign(_cfg(family_files, tmp_path / "local2", workers=2))
    r3 = run_campaign(_cfg(family_files, tmp_path / "dask2", workers=2, engine="dask"))
    a = _content(tmp_path / "local1")
    assert len(a) == 20 and a["id"].is_unique
    pd.testing.assert_frame_equal(a, _content(tmp_path / "local2"), check_exact=True)
    pd.testing.assert_frame_equal(a, _content(tmp_path / "dask2"), check_exact=True)
    assert r1.summary == r2.summary == r3.summary
    # what the campaign found: cistarts refuses most starts, each as a row of kind "refused"
    kinds = a.groupby("family")["failure_kind"].apply(list).to_dict()
    assert "refused" in kinds["cistarts"]
    assert set(a.loc[a["failure_kind"] == "refused", "completed"]) == {False}
    assert not a.loc[a["family"] != "cistarts", "failure_kind"].eq("refused").any()
    # a run with an infeasible step never counts as completed
    assert not (a["completed"] & (a["infeasible_steps"] > 0)).any()
    # outputs
    summary = json.loads((tmp_path / "local1" / "summary.json").read_text())
    assert summary["preset"] == "robust"
    assert list(summary["families"]) == ["ci/static", "ci/moving", "ci/noise", "cistarts"]
    e = summary["families"]["cistarts"]
    assert set(e) == {"n", "completed", "unsafe", "collision", "funnel_exit", "limits",
                      "clearance_median", "clearance_worst", "mean_e1_median",
                      "lag_per_obstacle_median", "lag_over_target", "lag_nominal_over_target"}
    over = int((a.loc[a["family"] == "cistarts", "lag_per_obstacle"].fillna(0.0) > 3.0).sum())
    assert e["lag_over_target"] == wilson(over, 5)
    k = int(a.loc[a["family"] == "cistarts", "completed"].sum())
    assert e["n"] == 5 and e["completed"] == wilson(k, 5)
    md = (tmp_path / "local1" / "SUMMARY.md").read_text()
    assert "| ci/noise | 5 |" in md and "--rerun" in md
    for f in ("clearance.png", "failures.png", "tracking.png", "worst_runs.png"):
        assert (tmp_path / "local1" / f).stat().st_size > 1000
    noisy = a[a["family"] == "ci/noise"]
    assert (noisy["position_std"] == 0.002).all() and (noisy["delay_steps"] == 2).all()


def test_resume_skips_finished_runs(family_files: list[str], tmp_path: Path) -> None:
    out = tmp_path / "resume"
    first = run_campaign(_cfg(family_files[:1], out, runs=2))
    assert (first.ran, first.skipped) == (6, 0)
    again = run_campaign(_cfg(family_files[:1], out, runs=4))
    assert (again.ran, again.skipped) == (6, 6)
    fresh = run_campaign(_cfg(family_files[:1], tmp_path / "fresh", runs=4))
    pd.testing.assert_frame_equal(_content(out), _content(tmp_path / "fresh"), check_exact=True)
    assert again.summary == fresh.summary


def test_resume_refuses_runs_made_with_another_definition(family_files: list[str],
                                                         tmp_path: Path) -> None:
    """A changed family file (or preset) must not be resumed into the old results."""
    src = Path(family_files[0])
    fam = tmp_path / src.name
    fam.write_text(src.read_text(encoding="utf-8"), encoding="utf-8")
    out = tmp_path / "stale"
    run_campaign(_cfg([str(fam)], out, runs=1))
    assert run_campaign(_cfg([str(fam)], out, runs=1)).skipped == 3  # unchanged: resumed
    text = src.read_text(encoding="utf-8")
    assert "duration = [25.0, 30.0]" in text
    fam.write_text(text.replace("duration = [25.0, 30.0]", "duration = [26.0, 30.0]"),
                   encoding="utf-8")
    with pytest.raises(CampaignError, match="another family definition"):
        run_campaign(_cfg([str(fam)], out, runs=1))
    # The same definition again: resumes as before.
    fam.write_text(text, encoding="utf-8")
    assert run_campaign(_cfg([str(fam)], out, runs=1)).skipped == 3


def test_ctrl_c_keeps_finished_runs(family_files: list[str], tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    real = runner_mod.execute
    calls = []

    def flaky(task: object) -> dict:
        calls.append(task)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(task)  # type: ignore[arg-type]

    monkeypatch.setattr(runner_mod, "execute", flaky)
    out = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        run_campaign(_cfg(family_files[:1], out, runs=3, workers=1))
    assert len(_content(out)) == 3
    monkeypatch.setattr(runner_mod, "execute", real)
    res = run_campaign(_cfg(family_files[:1], out, runs=3, workers=1))
    assert (res.ran, res.skipped) == (6, 3)


def test_sweep_runs_the_same_layouts_per_value(family_files: list[str], tmp_path: Path) -> None:
    res = run_campaign(_cfg(family_files[1:], tmp_path / "sweep", runs=3,
                            sweep=("iota", [6.0, 14.0])))
    df = res.rows
    assert list(res.summary["families"]) == ["cistarts[iota=6]", "cistarts[iota=14]"]
    a = df[df["sweep_value"] == 6.0].sort_values("index")
    b = df[df["sweep_value"] == 14.0].sort_values("index")
    assert a["x0"].tolist() == b["x0"].tolist()
    md = (tmp_path / "sweep" / "SUMMARY.md").read_text()
    assert "## Sweep of `iota`" in md and "| cistarts | 14 |" in md


# ------------------------------------------------------------------------------------ CLI ---


def test_cli_campaign_and_rerun_bit_for_bit(family_files: list[str], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli"
    rc = main(["campaign", family_files[0], "--runs", "2", "--seed", "3", "--workers", "2",
               "--out", str(out), "--no-figures"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "\r" not in err and "campaign: 6/6 runs" in err  # plain progress lines, no TTY
    df = _content(out)
    rid = df.loc[df["family"] == "ci/noise", "id"].iloc[0]
    rc = main(["campaign", family_files[0], "--seed", "3", "--out", str(out), "--rerun", rid,
               "--no-figures"])
    assert rc == 0
    assert "identical to its row in runs.parquet" in capsys.readouterr().out
    row = json.loads((out / "rerun" / rid.replace("/", "_") / "row.json").read_text())
    assert row["id"] == rid
    # the SUMMARY's rerun commands name the family file, seed and preset (the default: safe)
    md = (out / "SUMMARY.md").read_text()
    assert st.scenarios.DEFAULT_PRESET == "safe" == _core.DEFAULT_PRESET
    assert f"{family_files[0]} --seed 3 --preset safe --out {out} --rerun" in md


@pytest.mark.parametrize("argv, msg", [
    (["campaign", "nosuch"], "error: family = 'nosuch' is unknown"),
    (["campaign", "static", "--preset", "nosuch"], "error: preset 'nosuch' is unknown"),
    (["campaign", "static", "--runs", "0"], "error: --runs = 0 is out of range"),
    (["campaign", "static", "--sweep", "iota"], "error: --sweep 'iota': expected KEY=V1"),
    (["campaign", "static", "--sweep", "iota=0.5"], "iota = 0.5 is out of range"),
    (["campaign", "static", "--scheduler", "tcp://x:1"], "--scheduler needs --engine dask"),
    (["campaign", "static", "--rerun", "static/x"], "run id 'static/x' is malformed"),
    (["campaign"], "error: no FAMILY given"),
])
def test_cli_bad_input_exits_2_with_one_line(argv: list[str], msg: str, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    rc = main([*argv, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2
    assert msg in err and err.count("\n") == 1
    assert not (tmp_path / "x" / "runs.parquet").exists()


def test_cli_missing_dask_says_how_to_install(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    assert not runner_mod.dask_available()
    rc = main(["campaign", "static", "--engine", "dask", "--out", str(tmp_path / "d")])
    assert rc == 2
    assert "pip install safetrack[cluster]" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_campaign_error_is_a_value_error() -> None:
    assert issubclass(CampaignError, ValueError) and issubclass(FamilyError, ValueError)


def test_dask_chunks_hold_several_runs_and_balance_the_workers() -> None:
    from safetrack.campaign.runner import MAX_CHUNK, chunk_size

    assert chunk_size(20, 2) == 2  # the CI campaign: 10 tasks for 2 workers
    assert chunk_size(2800, 100) == 7  # 400 tasks: 4 per worker
    assert chunk_size(100_000, 10) == MAX_CHUNK
    assert chunk_size(3, 8) == 1
    assert chunk_size(0, 2) == 1
    for n, w in ((1, 1), (7, 2), (1000, 3), (5, 100)):
        size = chunk_size(n, w)
        assert 1 <= size <= MAX_CHUNK
        assert -(-n // size) >= min(n, 4 * w) or size == MAX_CHUNK or size == 1


def test_report_sets_the_presets_side_by_side(family_files: list[str], tmp_path: Path) -> None:
    """REPORT.md: every preset run into the same --out, on the same layouts, with its rates
    recomputed from runs.parquet."""
    from safetrack.campaign.metrics import wilson

    out = tmp_path / "both"
    run_campaign(_cfg(family_files, out, preset="robust"))
    res = run_campaign(_cfg(family_files, out, preset="safe"))
    assert out / "REPORT.md" in res.files
    text = (out / "REPORT.md").read_text(encoding="utf-8")
    rows = [ln.split(" | ") for ln in text.splitlines()
            if ln.startswith("| ci") and "---" not in ln]
    df = _content(out)
    labels = list(dict.fromkeys(df.sort_values("id")["family"]))
    assert len(labels) >= 2
    assert len(rows) == 2 * len(labels)  # every family label x both presets, in that order
    assert [r[1] for r in rows] == ["robust", "safe"] * len(labels)
    for r in rows:
        label, preset, n = r[0].lstrip("| "), r[1], int(r[2])
        g = df[(df["family"] == label) & (df["preset"] == preset)]
        assert n == len(g) > 0
        k = int(g["completed"].sum())
        w = wilson(k, n)
        assert r[3] == f"{100 * w['rate']:.1f} % [{100 * w['lo']:.1f}-{100 * w['hi']:.1f}]"
        refused = int((g["failure_kind"] == "refused").sum())
        assert r[7].startswith(f"{100 * refused / n:.1f} %")
        parked = int((g["reached_end"] & (g["final_e1"] > 2.0)).sum())  # paper scale
        assert r[9].startswith(f"{100 * parked / n:.1f} %")
    # the refusals of cistarts are robust's, not safe's (safe accepts every start)
    starts = {r[1]: r for r in rows if r[0].lstrip("| ").startswith("cistarts")}
    assert starts["safe"][7].startswith("0.0 %")
    assert not starts["robust"][7].startswith("0.0 %")


#: Held-out stress families shipped as examples (docs/safe_law.md, section 4; docs/campaigns.md).
EXAMPLE_FAMILIES = sorted(
    (Path(__file__).resolve().parents[2] / "examples" / "families").glob("*.toml"))


def test_example_families_load_and_their_runs_are_safe() -> None:
    """examples/families/*.toml load as family files, and the first runs of every variant on
    seed 5 under the default preset complete, hit nothing, stay out of every safe disc on the
    true pose and within the limits."""
    assert {p.stem for p in EXAMPLE_FAMILIES} >= {"stress", "labmix"}
    for path in EXAMPLE_FAMILIES:
        families = load_families(str(path))
        assert len(families) >= 2, path
        for fam in families:
            for i in range(3):
                row = runner_mod.execute(runner_mod.RunTask(fam, 5, i, "safe"))
                assert row["completed"], (row["id"], row["failure_kind"], row["failure_detail"])
                assert not row["collision"], row["id"]
                assert not (row["clearance_min"] < -1e-3), row["id"]
                assert row["infeasible_steps"] == 0, row["id"]
                assert not row["limits"], row["id"]
