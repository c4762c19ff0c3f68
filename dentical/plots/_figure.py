"""The one way dentical makes and saves a matplotlib figure: Agg backend, atomic PNG."""

from __future__ import annotations

import io
import os
from typing import Any

from dentical.io.atomic import write_bytes_atomic

__all__ = ["pyplot", "save_png"]

DPI = 110


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: str | os.PathLike, dpi: int = DPI) -> None:
    """Render ``fig`` to PNG and write it atomically to ``path``, then close the figure."""
    plt = pyplot()
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())
