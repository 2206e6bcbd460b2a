"""Figure plumbing shared by the reports: a titled matplotlib Figure and its PNG bytes.

Figures are drawn with matplotlib's object-oriented API on the Agg canvas (no pyplot
state, no display) and saved without a software tag, so the same data gives byte-identical
files. matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import io
from typing import Any

__all__ = ["figure", "png"]


def figure(panels: int, title: str, columns: int = 1) -> tuple[Any, list[Any]]:
    """A titled Figure on the Agg canvas with ``panels`` axes in ``columns`` columns.

    One column: stacked axes sharing x (time plots); more: a grid, each axis its own x.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = -(-panels // columns)
    fig = Figure(figsize=(8.0, 2.2 + 2.0 * rows * (1.0 if columns == 1 else 1.3)), dpi=100,
                 layout="constrained")
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    axes = fig.subplots(rows, columns, sharex=columns == 1, squeeze=False).ravel()
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, list(axes[:panels])


def png(fig: Any) -> bytes:
    """The figure as PNG bytes (no software tag)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", metadata={"Software": None})
    return buffer.getvalue()
