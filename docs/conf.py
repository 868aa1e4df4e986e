"""Sphinx configuration of the safetrack documentation site.

Build: ``python -m sphinx -b html -W --keep-going docs build/docs`` (``bash .ci/dev.sh docs``).
The CLI and LCM pages are generated here, at build time, from the installed package's argument
parsers and from ``lcm_types/*.lcm``, so they cannot drift from the code.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
GENERATED = DOCS / "_generated"

project = "safetrack"
author = "The safetrack developers"
copyright = "2026, the safetrack developers"  # noqa: A001 - Sphinx's name

try:
    from importlib.metadata import version as _version

    release = _version("safetrack")
except Exception:  # noqa: BLE001 - a source tree without the installed package
    release = "unknown"
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "_generated/*.txt"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
html_theme = "alabaster"
html_static_path: list[str] = []
# The pages link to files of the repository (sources, TOML files) that are not documents.
suppress_warnings = ["myst.xref_missing"]


def _run_help(args: list[str]) -> str:
    out = subprocess.run(
        [sys.executable, "-m", "safetrack", *args, "--help"],
        capture_output=True, text=True, check=True,
        env={"COLUMNS": "100", "PATH": "/usr/bin:/bin"},
    )
    return out.stdout


def _subcommands() -> list[str]:
    from safetrack import cli

    parser = cli.build_parser()
    for action in parser._actions:  # noqa: SLF001 - argparse has no public accessor
        choices = getattr(action, "choices", None)
        if isinstance(choices, dict):
            return sorted(choices)
    return []


def _write_cli_page() -> None:
    lines = [
        "# Command-line reference",
        "",
        "Generated at build time from `safetrack --help` and each command's `--help`.",
        "Every command exits 0 on success and non-zero when its run fails, with the reason on",
        "the last line.",
        "",
        "```text",
        _run_help([]).rstrip(),
        "```",
        "",
    ]
    for name in _subcommands():
        lines += [f"## `safetrack {name}`", "", "```text", _run_help([name]).rstrip(), "```", ""]
    (GENERATED / "cli.md").write_text("\n".join(lines), encoding="utf-8")


def _write_lcm_page() -> None:
    lines = [
        "# LCM messages",
        "",
        "The bridge's message types, as shipped in `lcm_types/` (generated at build time from",
        "those files). See the README's LCM bridge section for channels and timing.",
        "",
    ]
    for path in sorted((ROOT / "lcm_types").glob("*.lcm")):
        lines += [f"## `{path.stem}`", "", "```c", path.read_text(encoding="utf-8").rstrip(),
                  "```", ""]
    (GENERATED / "lcm.md").write_text("\n".join(lines), encoding="utf-8")


GENERATED.mkdir(exist_ok=True)
_write_cli_page()
_write_lcm_page()


def _literal_core_docstring(app: object, what: str, name: str, obj: object, options: object,
                            lines: list[str]) -> None:
    """Show the compiled core's docstrings verbatim: they are plain text, not reStructuredText
    (|u| <= u_max would otherwise read as a substitution)."""
    module = getattr(obj, "__module__", "") or ""
    qual = getattr(obj, "__qualname__", "") or ""
    is_core = module.startswith("safetrack._core") or "pybind11" in qual or (
        what in ("attribute", "property", "method") and name.startswith("safetrack.")
        and type(obj).__module__ in ("builtins", "pybind11_builtins")
    )
    if not is_core or not lines:
        return
    text = [line for line in lines]
    lines[:] = ["::", ""] + ["   " + line for line in text] + [""]


def setup(app: object) -> dict[str, bool]:
    app.connect("autodoc-process-docstring", _literal_core_docstring)  # type: ignore[attr-defined]
    return {"parallel_read_safe": True}
