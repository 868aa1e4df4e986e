"""The ``safetrack`` command line.

:mod:`.main` builds the parser and runs ``simulate`` and ``reproduce``; :mod:`.lab` adds the LCM
commands ``arena``, ``hil`` and ``plot-log`` (``python -m safetrack.cli.lab COMMAND`` runs them
without the rest). The console script ``safetrack`` is :func:`main`.

``main`` and ``build_parser`` are imported on first use, so that ``python -m safetrack.cli.lab``
does not import :mod:`.lab` twice (once through :mod:`.main`, once as ``__main__``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .main import build_parser, main

__all__ = ["build_parser", "main"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        import importlib

        module = importlib.import_module(".main", __name__)
        # importing the submodule bound the attribute ``main`` to the module: rebind both names
        globals().update(build_parser=module.build_parser, main=module.main)
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
