"""The documents in the tree are the ones cited: every ``docs/derivations.md#<anchor>`` that a
source, test, TOML file or document cites exists, and nothing cites material a clone does not
have (the paper's reading notes outside the repository)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DERIVATIONS = ROOT / "docs" / "derivations.md"
#: Built from pieces so that this file does not match itself.
OUTSIDE = ("shared" + "/paper", "ERR" + "ATA")
CITE = re.compile(r"docs/derivations\.md#([a-z0-9-]+)")
TEXT_SUFFIXES = {".hpp", ".cpp", ".h", ".py", ".pyi", ".toml", ".md", ".txt", ".cmake", ".sh",
                 ".lcm", ".in", ".cfg", ".cff", ""}


def _tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = [ROOT / f for f in out.splitlines()]
    return [f for f in files if f.is_file() and f.suffix in TEXT_SUFFIXES]


def _anchors() -> set[str]:
    text = DERIVATIONS.read_text(encoding="utf-8")
    return set(re.findall(r'<a id="([a-z0-9-]+)"></a>', text))


def test_derivations_has_the_anchors_its_table_lists() -> None:
    text = DERIVATIONS.read_text(encoding="utf-8")
    listed = set(re.findall(r"\]\(#([a-z0-9-]+)\)", text))
    assert listed <= _anchors(), sorted(listed - _anchors())


def test_every_cited_section_exists() -> None:
    anchors = _anchors()
    missing = []
    for f in _tracked_files():
        for m in CITE.finditer(f.read_text(encoding="utf-8", errors="replace")):
            if m.group(1) not in anchors:
                missing.append(f"{f.relative_to(ROOT)}: #{m.group(1)}")
    assert missing == []


def test_nothing_cites_documents_outside_the_repository() -> None:
    hits = []
    for f in _tracked_files():
        text = f.read_text(encoding="utf-8", errors="replace")
        for i, line in enumerate(text.splitlines(), 1):
            if any(s in line for s in OUTSIDE):
                hits.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    assert hits == [], "cite docs/derivations.md instead:\n" + "\n".join(hits)
