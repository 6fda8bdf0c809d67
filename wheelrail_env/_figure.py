"""Figures drawn without pyplot: a :class:`matplotlib.figure.Figure` on its own Agg canvas.

Nothing here selects a matplotlib backend or registers a figure with pyplot, so importing or using wheelrail
leaves a notebook user's plotting as it was, and no figure needs closing. matplotlib is imported on the first
figure, not with the package.
"""

from __future__ import annotations

from typing import Any

from .errors import MissingDependencyError


def subplots(*grid: int, figsize: tuple[float, float], dpi: float | None = None, constrained_layout: bool = False,
             **subplot_options: Any) -> tuple[Any, Any]:
    """(figure, axes) as ``pyplot.subplots(*grid, figsize=..., **subplot_options)`` returns them, on an Agg
    canvas of its own: ``figure.savefig(path)`` writes it and ``figure.canvas.buffer_rgba()`` reads it."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ModuleNotFoundError:  # an optional dependency: the plot extra
        raise MissingDependencyError('the figures need matplotlib: pip install "wheelrail[plot]", or pass --no-plot') \
            from None

    figure = Figure(figsize=figsize, dpi=dpi, layout="constrained" if constrained_layout else None)
    FigureCanvasAgg(figure)
    return figure, figure.subplots(*grid, **subplot_options)
