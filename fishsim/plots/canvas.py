"""A figure on the Agg canvas and writing it as a PNG atomically (a failed or interrupted save
leaves an existing file as it was)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fishsim.atomic import atomic_path

__all__ = ["new_figure", "save_png"]


def new_figure(size: tuple[float, float] = (6.4, 4.8), dpi: float = 100) -> Figure:
    """A matplotlib ``Figure`` (size in inches) with its own Agg canvas (no pyplot state)."""
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: str | Path, dpi: float | None = None) -> Path:
    """Write ``fig`` to ``path`` as PNG through a temporary file renamed into place; returns the path."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return Path(path)
