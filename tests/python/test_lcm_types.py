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
    assert "experiment.toml" in first and 'preset "robust"' in first, first
    bad = subprocess.run([bridge, "--config", "experimnt", "--print-config"],
                         capture_output=True, text=True, check=False, timeout=60)
    assert bad.returncode == 2 and "experimnt" in bad.stderr
