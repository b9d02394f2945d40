"""What the validation cases and the report share: a case's result, markdown tables, and the CSV and PNG
writers (atomic; figures through :func:`gravelbed.plots.save.save_figure`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ...io.atomic import atomic_write

__all__ = ["CaseResult", "fmt", "md_table", "write_csv", "write_png", "figure"]


def fmt(v, nd: int = 4) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.{nd}f}"


def md_table(df: pd.DataFrame, nd: int = 4) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(fmt(v, nd) for v in row) + " |")
    return "\n".join(lines)


def write_csv(df: pd.DataFrame, path: Path) -> None:
    atomic_write(path, lambda tmp: df.to_csv(tmp, index=False, float_format="%.8g"))


def write_png(fig, path: Path) -> None:
    from ...plots.save import save_figure

    save_figure(fig, path, dpi=130)


def figure(ncols: int):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(5.0 * ncols, 4.2))
    return fig, np.atleast_1d(axes)


@dataclass
class CaseResult:
    """What one case produced: its score rows, the markdown section and the files written."""

    case: str
    scores: pd.DataFrame
    markdown: str
    files: list[Path]
