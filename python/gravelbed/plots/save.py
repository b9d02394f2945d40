"""The one figure saver: every figure the package writes goes through :func:`save_figure` (atomic, the
figure closed afterwards, also when the write fails)."""

from __future__ import annotations

import os
from pathlib import Path

from ..io.atomic import atomic_write

__all__ = ["FIGURE_SUFFIXES", "save_figure"]

#: the formats a figure can be written in, by file suffix
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def save_figure(
    fig, path: str | os.PathLike, pdf: bool = False, dpi: int = 150, bbox_inches: str | None = "tight"
) -> list[Path]:
    """Save ``fig`` to ``path`` (format from the suffix: .png, .pdf or .svg) and close it; with ``pdf``
    also ``path.with_suffix('.pdf')``. Each file is written atomically (temporary file + rename), so a full
    disk leaves no half-written figure. ``dpi``: raster resolution (dots per inch); ``bbox_inches``:
    matplotlib's (``"tight"`` crops to the drawn area, None keeps the figure size). Returns the paths."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        if path.suffix.lower() not in FIGURE_SUFFIXES:
            raise ValueError(f"output: {path.name!r} must end in .png, .pdf or .svg")
        path.parent.mkdir(parents=True, exist_ok=True)
        out = [path]
        if pdf and path.suffix.lower() != ".pdf":
            out.append(path.with_suffix(".pdf"))
        for p in out:
            fmt = p.suffix[1:].lower()
            atomic_write(
                p, lambda tmp, fmt=fmt: fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches=bbox_inches)
            )
    finally:
        plt.close(fig)
    return out
