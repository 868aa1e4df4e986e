"""Figures without pyplot: no backend is selected or changed, nothing is kept open.

``matplotlib.figure.Figure`` renders to PNG by itself (Agg canvas) and displays in a notebook as
any figure does; importing safetrack's plotting never touches the user's backend.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Union

from matplotlib.figure import Figure

PathLike = Union[str, "os.PathLike[str]"]


def new_figure(*args: Any, figsize: tuple[float, float] = (9.0, 4.0), **kwargs: Any) -> Any:
    """``(fig, axes)`` like ``pyplot.subplots`` but without pyplot."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def figure_of(ax: Any) -> Figure:
    """The figure an ``Axes`` belongs to."""
    fig = ax.get_figure()
    if fig is None:
        raise ValueError("ax is not attached to a figure")
    return fig


def save_figure(fig: Figure, path: PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (parents created) and return the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out
