"""The report tables of a reproduction run (``gravelbed reproduce``): Tables 5 and 6 analogues (FNN scores on
the test planes next to the paper's) and the baselines table (the FNN against the training mean, the
nearest training plane and the empirical predictors on the same test planes). Markdown text; the numbers
come from the run's stage files. Kept apart from the stage wiring of :mod:`gravelbed.workflows.reproduce`,
which writes them into ``tables.md``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .reproduce_settings import ReproduceSettings
    from .stages import StageResult

__all__ = ["PAPER", "PAPER_TABLES", "NEAREST_PLANE", "tables_text", "baseline_rows", "baselines_md"]

PAPER = (
    "V. H. Bui, M. D. Bui, P. Rutschmann (2019), Combination of Discrete Element Method and Artificial "
    "Neural Network for Predicting Porosity of Gravel-Bed River, Water 11(7), 1461, doi:10.3390/w11071461"
)
#: the paper's Table 5 (Datasets 1-4, z) and Table 6 (Datasets 5-8, x): FNN scores on the test planes,
#: copied from the paper's text (/work/shared/reference/seed-paper-dem-ann-porosity.txt, section 3.5)
PAPER_TABLES: dict[int, dict[str, float]] = {
    1: {"R": 0.965968, "RMSE": 0.015736, "MAE": 0.009580},
    2: {"R": 0.989206, "RMSE": 0.008786, "MAE": 0.006548},
    3: {"R": 0.990841, "RMSE": 0.007807, "MAE": 0.004898},
    4: {"R": 0.994024, "RMSE": 0.005753, "MAE": 0.003155},
    5: {"R": 0.9298, "RMSE": 0.0113, "MAE": 0.0080},
    6: {"R": 0.9786, "RMSE": 0.0063, "MAE": 0.0050},
    7: {"R": 0.9236, "RMSE": 0.0097, "MAE": 0.0056},
    8: {"R": 0.9748, "RMSE": 0.0060, "MAE": 0.0041},
}
NEAREST_PLANE = "nearest training plane"


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}"


def _table_md(title: str, numbers: list[int], scores: dict[int, dict], meta: dict[int, dict], nd: int) -> str:
    lines = [
        f"### {title}",
        "",
        "| Dataset | regime | classification | planes (train/test) | plane spacing (mm) "
        "| R run | R paper | RMSE run | RMSE paper | MAE run | MAE paper |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n in numbers:
        s, p, m = scores[n], PAPER_TABLES[n], meta[n]
        cells = [_fmt(v, nd) for k in ("R", "RMSE", "MAE") for v in (s[k], p[k])]
        lines.append(
            f"| {n} | {m['regime']} | {m['classification']} | {m['n_train']}/{m['n_test']} "
            f"| {m['spacing_mm']:.3f} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def baseline_rows(datasets_dir: Path, fnn: dict[int, StageResult]) -> list[dict[str, Any]]:
    """The empirical predictors and packing models of ``gravelbed.learn.baselines`` on each dataset's test
    planes, beside the saved FNN."""
    from ..learn.baselines import compare

    rows = []
    for n, res in fnn.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # out-of-range inputs of the formulas: scored as they come
            got, _, _ = compare(datasets_dir / f"dataset-{n}.parquet", model=res.folder / "model.json")
        rows += [{**r, "number": n} for r in got]
        rows.append({**_nearest_plane(datasets_dir / f"dataset-{n}.parquet"), "number": n})
    return rows


def _nearest_plane(path: Path) -> dict[str, Any]:
    """Scores of copying the porosity of the nearest training plane to each test plane (no grain sizes):
    what a random split of planes gives away to a model that only memorises."""
    from ..analysis.metrics import scores
    from ..learn.datasets import load_dataset

    df, _ = load_dataset(path)
    tr, te = df[df["split"] == "train"], df[df["split"] == "test"]
    loc = tr["location"].to_numpy()
    order = np.argsort(loc)
    k = np.clip(np.searchsorted(loc[order], te["location"].to_numpy()), 1, len(loc) - 1)
    lo, hi = order[k - 1], order[k]
    x = te["location"].to_numpy()
    pick = np.where(np.abs(x - loc[lo]) <= np.abs(x - loc[hi]), lo, hi)
    s = scores(tr["porosity"].to_numpy()[pick], te["porosity"].to_numpy())
    return {"dataset": path.stem, "split": "paper", "method": NEAREST_PLANE, **s}


def baselines_md(rows: list[dict[str, Any]]) -> str:
    """The baselines table (markdown, RMSE): per dataset the FNN, the training mean, the nearest training
    plane and the best predictor or packing model among ``rows`` (from :func:`baseline_rows`)."""
    lines = [
        "### Baselines on the same test planes (RMSE)",
        "",
        "The FNN against the training-set mean, the porosity of the nearest training plane (no grain sizes: "
        "what the random split of planes gives away) and the best of the empirical porosity predictors and "
        "packing models of `gravelbed baselines` (default and fitted monosized porosity, "
        "docs/predictors.md).",
        "",
        "| Dataset | FNN | training mean | nearest training plane | best predictor or packing model "
        "| its RMSE |",
        "|---|---:|---:|---:|---|---:|",
    ]
    for n in sorted({r["number"] for r in rows}):
        mine = [r for r in rows if r["number"] == n]
        fnn = next(r for r in mine if r["method"].startswith("FNN"))
        mean = next(r for r in mine if r["method"] == "training mean")
        near = next(r for r in mine if r["method"] == NEAREST_PLANE)
        best = min((r for r in mine if all(r is not o for o in (fnn, mean, near))), key=lambda r: r["RMSE"])
        lines.append(
            f"| {n} | {_fmt(fnn['RMSE'])} | {_fmt(mean['RMSE'])} | {_fmt(near['RMSE'])} | {best['method']} "
            f"| {_fmt(best['RMSE'])} |"
        )
    return "\n".join(lines) + "\n"


def tables_text(scores: dict[int, dict], meta: dict[int, dict], st: ReproduceSettings) -> str:
    """The Tables 5 and 6 analogues (markdown): per dataset number, this run's test scores ``scores[n]``
    (R, RMSE, MAE) beside :data:`PAPER_TABLES`, with ``meta[n]`` (regime, classification, train/test
    planes, plane spacing in mm); ``st`` names the FNN settings in the preamble."""
    return (
        "# Tables 5 and 6 analogues: FNN porosity on the test planes\n\n"
        f"Paper columns: Tables 5 and 6 of {PAPER}, at their printed precision.\n"
        f"This run: {st.n_ensemble} network(s) of {st.hidden} sigmoid hidden units per dataset "
        "(prediction = their mean), trained on the paper's seeded random 80/20 split of planes; "
        f"grain-size class of a cut grain by {st.classify_by!r}. Adjacent planes are near duplicates, "
        "so a random split of planes scores interpolation between neighbours (as in the paper).\n\n"
        + _table_md("Table 5 analogue: along the depth (z-planes)", [1, 2, 3, 4], scores, meta, 6)
        + "\n"
        + _table_md("Table 6 analogue: along the flume (x-planes)", [5, 6, 7, 8], scores, meta, 4)
    )
