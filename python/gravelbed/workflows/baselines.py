"""``gravelbed baselines``: every predictor and the surrogate scored on the same test rows of each dataset
(:func:`gravelbed.learn.baselines.compare`), written as ``baselines.csv``, ``baselines.md`` and one parity
plot per dataset (``parity_<name>.png``)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ..io.atomic import atomic_write_text
from ..learn.baselines import compare

__all__ = ["run_baselines"]


def _markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| dataset | split | method | R | RMSE | MAE | n |", "|---|---|---|---:|---:|---:|---:|"]
    for r in rows:
        R = "—" if r["R"] is None or (isinstance(r["R"], float) and math.isnan(r["R"])) else f"{r['R']:.4f}"
        cells = [r["dataset"], r["split"], r["method"], R, f"{r['RMSE']:.4f}", f"{r['MAE']:.4f}", str(r["n"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_baselines(
    datasets: list[str | os.PathLike],
    outdir: str | os.PathLike,
    models: list[str | os.PathLike] | None = None,
    split: str = "paper",
    seed: int = 0,
    **kw,
):
    """Compare on every dataset; write baselines.csv, baselines.md and parity_<dataset>.png.
    Returns the table as a DataFrame."""
    import pandas as pd

    from ..plots.parity import parity_plot

    outdir = Path(outdir)
    if models and len(models) != len(datasets):
        raise ValueError(f"give one model per dataset ({len(datasets)}), got {len(models)}")
    # every dataset is read and scored before the folder is made or a file in it is replaced (a bad
    # dataset or --split left an empty folder, or the parity plot of the datasets before it)
    scored = [
        compare(ds, models[i] if models else None, split=split, seed=seed, **kw)
        for i, ds in enumerate(datasets)
    ]
    all_rows = [row for rows, _, _ in scored for row in rows]
    outdir.mkdir(parents=True, exist_ok=True)
    for ds, (_, preds, y) in zip(datasets, scored, strict=True):
        parity_plot(
            preds, y, outdir / f"parity_{Path(ds).stem}.png", title=f"{Path(ds).stem} — {split} split"
        )
    table = pd.DataFrame(all_rows)

    atomic_write_text(outdir / "baselines.csv", table.to_csv(index=False))
    atomic_write_text(outdir / "baselines.md", _markdown(all_rows))
    return table
