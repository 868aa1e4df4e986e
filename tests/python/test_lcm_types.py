"""The LCM message types as another team uses them: package safetrack_msgs, the .lcm files, the
generated C++ headers and (with a JDK) the lcm-spy jar shipped in the package, the bridge's
status bits as constants of the type; the bridge takes a shipped scenario name."""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import pytest

lcmtypes = pytest.importorskip("safetrack.lcmtypes")


def test_package_is_safetrack_msgs_and_files_are_shipped() -> None:
    lcm_files = sorted(lcmtypes.LCM_DIR.glob("*.lcm"))
    assert {f.stem for f in lcm_files} >= {"wheel_command_t", "mocap_frame_t",
                                           "controller_status_t"}
    for f in lcm_files:
        assert "package safetrack_msgs;" in f.read_text()
        assert (lcmtypes.INCLUDE_DIR / "safetrack_msgs" / f"{f.stem}.hpp").is_file(), f.stem
    assert lcmtypes.wheel_command_t.__module__.startswith("safetrack._lcm.safetrack_msgs")


def test_bridge_bits_are_constants_of_the_type() -> None:
    from safetrack.lab import lcmlog

    bits = lcmtypes.BRIDGE_BITS
    assert list(bits)[:3] == ["waiting", "watchdog", "reset_failed"]
    assert bits["waiting"] == 1 << 16 == lcmtypes.wheel_command_t.BRIDGE_WAITING
    assert all(v == 1 << (16 + i) for i, v in enumerate(bits.values()))
    assert lcmlog.BRIDGE_BITS == {k: v >> 16 for k, v in bits.items()}


#: Fields of controller_status_t that are not step-record columns: the bridge's own.
BRIDGE_FIELDS = {
    "utime", "seq", "nobstacles", "p_d", "v_d", "status", "compute_us", "latency_us",
    "pose_age_us", "poses_received", "poses_rejected", "out_of_order", "decode_errors",
    "watchdog_trips", "inputs_rejected", "reset_failures", "allocations", "missed_frames",
    "time_rejected", "implausible", "resyncs", "source_conflicts", "pose_source",
    "pose_publishers",
}


def test_status_fields_are_the_step_record_columns() -> None:
    """One spelling per signal: every telemetry field that is not the bridge's own is a
    step-record column (SimulationResult.schema()) of the same name, in the column order, a
    double (per obstacle: double[nobstacles]); and every float column is there."""
    from safetrack.lab import lcmlog

    t = lcmtypes.controller_status_t
    fields = list(t.__slots__)
    kinds = dict(zip(fields, zip(t.__typenames__, t.__dimensions__)))
    scalar, per_obstacle = lcmlog.telemetry_columns()
    assert {"e1", "e1_upper", "eta_1r", "x", "phi", "w_opt"} <= set(scalar)
    assert {"h", "distance"} <= set(per_obstacle)
    signals = [f for f in fields if f not in BRIDGE_FIELDS]
    assert signals == scalar + per_obstacle
    assert set(BRIDGE_FIELDS) <= set(fields)  # the list above is not stale
    for name in scalar:
        assert kinds[name] == ("double", None), name
    for name in per_obstacle:
        assert kinds[name] == ("double", ["nobstacles"]), name
    assert set(lcmlog._COUNTERS) <= BRIDGE_FIELDS


def test_status_log_reads_every_column_by_its_name() -> None:
    from safetrack.lab import lcmlog

    m = lcmtypes.controller_status_t()
    scalar, per_obstacle = lcmlog.telemetry_columns()
    for i, name in enumerate(scalar):
        setattr(m, name, float(i) + 0.5)
    m.nobstacles = 2
    for i, name in enumerate(per_obstacle):
        setattr(m, name, [10.0 * i, 10.0 * i + 1.0])
    m.p_d, m.v_d = [1.0, 2.0], [3.0, 4.0]
    log = lcmlog._status_log([(0, lcmtypes.controller_status_t.decode(m.encode()))])
    for i, name in enumerate(scalar):
        assert getattr(log, name).tolist() == [float(i) + 0.5], name
    for i, name in enumerate(per_obstacle):
        assert getattr(log, name).tolist() == [[10.0 * i, 10.0 * i + 1.0]], name
    assert log.pose.tolist() == [[m.x, m.y, m.phi]]
    assert log.p_d.tolist() == [[1.0, 2.0]] and log.v_d.tolist() == [[3.0, 4.0]]
    with pytest.raises(AttributeError, match="e3"):
        _ = log.e3


def test_zero_command_bits_are_a_constant_of_the_type() -> None:
    from safetrack.lab import lcmlog

    bits = lcmtypes.BRIDGE_BITS
    zero = {"waiting", "watchdog", "reset_failed", "reference_stale", "finished", "shutdown",
            "multiple_sources"}
    assert lcmtypes.wheel_command_t.ZERO_COMMAND_BITS == sum(bits[k] for k in zero)
    assert lcmlog.BRIDGE_ZERO_COMMAND == lcmtypes.wheel_command_t.ZERO_COMMAND_BITS >> 16


@pytest.mark.skipif(shutil.which("javac") is None, reason="no JDK: the jar is not built")
def test_jar_for_lcm_spy() -> None:
    assert lcmtypes.JAR is not None
    names = zipfile.ZipFile(lcmtypes.JAR).namelist()
    assert "safetrack_msgs/wheel_command_t.class" in names


def test_bridge_takes_a_shipped_scenario_name_and_the_default_preset() -> None:
    from test_bridge_smoke import bridge_executable

    bridge = bridge_executable()
    out = subprocess.run([bridge, "--config", "experiment", "--print-config"],
                         capture_output=True, text=True, check=True, timeout=60).stdout
    first = out.splitlines()[0]
    assert "experiment.toml" in first and 'preset "safe"' in first, first
    bad = subprocess.run([bridge, "--config", "experimnt", "--print-config"],
                         capture_output=True, text=True, check=False, timeout=60)
    assert bad.returncode == 2 and "experimnt" in bad.stderr
