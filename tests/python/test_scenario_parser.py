"""The one scenario parser (C++, include/safetrack/io/scenario_file.hpp, toml++) seen from
Python: it reads the shipped files and the other branches of the schema to the same bits as the
former Python parser (fixture data/scenario_fingerprints.json, written by that parser before it
was removed), its writer round-trips bit for bit, and its errors are ScenarioErrors."""

from __future__ import annotations

import datetime
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import safetrack as st
from safetrack import _core
from safetrack.scenarios import (
    ScenarioError,
    controller_toml,
    controller_toml_values,
    load_scenario,
)

sys.path.insert(0, str(Path(__file__).parent))
from scenario_fingerprint import fingerprint, variants  # noqa: E402

FIXTURE = json.loads((Path(__file__).parent / "data" / "scenario_fingerprints.json").read_text())


def _experiment_text() -> str:
    return Path(str(load_scenario("experiment").source)).read_text(encoding="utf-8")


@pytest.mark.parametrize("name", ["experiment", "paper"])
def test_shipped_files_read_as_before(name: str) -> None:
    assert fingerprint(load_scenario(name)) == FIXTURE[name]


@pytest.mark.parametrize(
    "name", ["sampled", "sampled_velocities", "circle", "differential", "integers"]
)
def test_schema_branches_read_as_before(name: str, tmp_path: Path) -> None:
    path = tmp_path / f"{name}.toml"
    path.write_text(variants(_experiment_text())[name], encoding="utf-8")
    assert fingerprint(load_scenario(path)) == FIXTURE[name]


def test_fixture_covers_the_shipped_files() -> None:
    assert set(st.list_scenarios()) <= set(FIXTURE)


def test_controller_toml_round_trips_bit_for_bit(tmp_path: Path) -> None:
    sc = load_scenario("paper")
    p = sc.preset("robust")
    p.kappa_1 = 0.1 + 0.2
    p.kappa_2 = 1.0 / 3.0
    p.alpha = 1e-300
    p.tau_max = 1.7976931348623157e308
    p.e1_min = 5e-324  # subnormal
    p.tau_scale = [0.1, 2.0 / 3.0, 1e-17, 123456789.125]
    p.u_max = math.inf
    p.w_max = math.nextafter(2.0, 3.0)
    p.perf_1 = st.PerformanceParams(13.0, 0.5, math.nextafter(0.2, 1.0), 0.6, 0.2)
    p.validate()
    text = Path(str(sc.source)).read_text(encoding="utf-8")
    head = text.split("\n[controller]\n")[0] + "\n"
    path = tmp_path / "awkward.toml"
    path.write_text(head + controller_toml(p) + "\n" + controller_toml(p, "presets.same"),
                    encoding="utf-8")
    back = load_scenario(path)
    for got in (back.params, back.presets["same"]):
        assert got == p
        for f in st.ControllerParams.fields():
            a, b = getattr(got, f["name"]), getattr(p, f["name"])
            if f["kind"] in ("number", "number_or_inf"):
                assert float(a).hex() == float(b).hex(), f["name"]
    values = controller_toml_values(p)
    assert list(values) == [f["name"] for f in st.ControllerParams.fields()]
    assert values["u_max"] == '"inf"'
    assert values["method"] == '"proposed"'
    assert values["max_obstacles"] == "128"
    # Shortest round-trip text where the standard library has float to_chars (all CI targets).
    assert values["kappa_1"] in ("0.30000000000000004", "0.30000000000000004e0")
    assert values["l_1"] == "0.2"


def test_errors_are_scenario_errors_with_file_key_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(_experiment_text().replace("kappa_1 = 0.5\n", "kapa_1 = 0.5\n"),
                    encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert isinstance(info.value, ValueError)
    assert info.type is _core.ScenarioError
    message = str(info.value)
    assert message.startswith(f"{path}: controller.kapa_1: unknown key")
    assert "; allowed: perf_1, perf_2, kappa_1" in message and "(line " in message


def test_closest_match_is_the_one_suggestion() -> None:
    assert _core.closest_match("kapa_1", ["kappa_1", "kappa_2"]) == "kappa_1"
    assert _core.closest_match("robus", ["paper", "robust"]) == "robust"
    assert _core.closest_match("omni", ["mecanum", "differential"]) is None


def test_reserved_tables_keep_their_toml_types(tmp_path: Path) -> None:
    extra = ('\n[lcm]\nurl = "memq://"\nrate = 100\ngain = 0.5\non = true\nlist = [1, [2, 3]]\n'
             "when = 2026-12-18T23:00:00Z\nday = 2026-12-18\nat = 07:30:00\n"
             "[bridge]\nsub = { a = 1 }\n")
    path = tmp_path / "extra.toml"
    path.write_text(_experiment_text() + extra, encoding="utf-8")
    sc = load_scenario(path)
    assert sc.extra["lcm"] == {
        "url": "memq://", "rate": 100, "gain": 0.5, "on": True, "list": [1, [2, 3]],
        "when": datetime.datetime(2026, 12, 18, 23, 0, tzinfo=datetime.timezone.utc),
        "day": datetime.date(2026, 12, 18), "at": datetime.time(7, 30),
    }  # fmt: skip
    assert sc.extra["bridge"] == {"sub": {"a": 1}}
    np.testing.assert_array_equal(sc.initial_pose, load_scenario("experiment").initial_pose)
