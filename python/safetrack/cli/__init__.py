"""The ``safetrack`` command line.

:mod:`.main` builds the parser and runs ``simulate`` and ``reproduce``; :mod:`.lab` adds the LCM
commands ``arena``, ``hil`` and ``plot-log`` (``python -m safetrack.cli.lab COMMAND`` runs them
without the rest). The console script ``safetrack`` is :func:`main`.
"""

from __future__ import annotations

from .main import build_parser, main

__all__ = ["build_parser", "main"]
