"""The committed type stub python/safetrack/_core.pyi is what scripts/gen_stubs.py generates from
the installed extension module: a binding changed without regenerating the stub fails here."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "gen_stubs.py"


def _gen_stubs() -> ModuleType:
    spec = importlib.util.spec_from_file_location("gen_stubs", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_core_stub_is_up_to_date() -> None:
    proc = subprocess.run([sys.executable, str(SCRIPT), "--check"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_check_detects_a_stale_stub(tmp_path: Path) -> None:
    gen = _gen_stubs()
    text = gen.generate()
    assert "class status:" in text and "    def step(" in text
    assert text.split("class Controller:", 1)[1].lstrip().startswith('"""')  # docstrings kept
    stale = tmp_path / "_core.pyi"
    stale.write_text(text.replace("    def step(", "    def stepp(", 1), encoding="utf-8")
    gen.STUB = stale
    assert gen.main(["--check"]) == 1
    stale.write_text(text, encoding="utf-8")
    assert gen.main(["--check"]) == 0
