"""Figures (matplotlib ``Figure`` objects without pyplot: the backend is never changed).

:mod:`.simulation` draws simulation results: one run (``safetrack simulate --plots``) and the
paper's Figs. 1-5 for the compared methods (``safetrack reproduce``); :mod:`.log` draws an LCM log
of a bridge run (``safetrack plot-log``, ``safetrack hil``). The one-run functions are here too:
each takes ``ax=`` (or ``axes=``) to draw into your axes and/or ``path=`` to write a PNG, and
returns the ``Figure``; none needs a ``Scenario`` except for the obstacles and the whole
reference. Importing this package imports no matplotlib; the first use of a function does.
"""

from __future__ import annotations

from typing import Any

#: The one-run plot functions, lazily loaded from :mod:`.simulation`.
_ONE_RUN = ("plot_trajectory", "plot_errors", "plot_eta", "plot_distances", "plot_cbf",
            "plot_all", "reference_from_result")

__all__ = list(_ONE_RUN)


def __getattr__(name: str) -> Any:
    if name in _ONE_RUN:
        from . import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module 'safetrack.plotting' has no attribute {name!r}")
