"""Toy data for tests, benchmarks and docs: a known smooth function of the fine fraction and the plane
location, not physics (docs/surrogate.md), laid out as the dataset contract (docs/datasets.md).

The metadata keeps the generator's old name ``gravelbed.surrogate.toy_dataset``: it is written into the
files, which stay byte-identical across the move to :mod:`gravelbed.learn`.
"""

from __future__ import annotations

import json

import numpy as np

from .portable import PAPER_CLASS_EDGES_MM

__all__ = ["toy_porosity", "toy_dataset", "write_toy_dataset"]


def toy_porosity(fine: np.ndarray, location: np.ndarray) -> np.ndarray:
    """Known smooth target used by tests: a Furnas-like dip in the fine fraction and a looser
    layer near the wall at location 0 (m). Not a physical law; documented in docs/surrogate.md."""
    return 0.40 - 0.55 * fine * (1.0 - fine) ** 1.5 + 0.04 * np.exp(-location / 0.006)


def toy_dataset(
    classification: int = 2,
    n_runs: int = 10,
    planes: int = 60,
    noise: float = 0.002,
    seed: int = 0,
    depth: float = 0.05,
):
    """A DataFrame with the dataset contract's columns and a meta dict, porosity = toy_porosity
    (+ Gaussian noise). Classification 1 spreads the fine and coarse fractions over f1..f9."""
    import pandas as pd

    rs = np.random.RandomState(seed)
    rows = []
    loc = np.linspace(0.0, depth, planes)
    for r in range(n_runs):
        base = rs.uniform(0.05, 0.45)
        fine = np.clip(
            base + 0.15 * np.sin(2 * np.pi * (loc / depth + rs.uniform())) + 0.02 * rs.randn(planes), 0, 1
        )
        por = toy_porosity(fine, loc) + noise * rs.randn(planes)
        for k in range(planes):
            row = {"run_id": f"toy-{r:03d}", "plane": k, "location": float(loc[k])}
            if classification == 2:
                row.update(fine=float(fine[k]), coarse=float(1.0 - fine[k]))
            else:
                wf = rs.dirichlet([2, 3, 3, 2, 1])  # f1..f5 (< 2 mm)
                wc = rs.dirichlet([1, 4, 3, 0.5])  # f6..f9 (≥ 2 mm)
                fr = np.concatenate([fine[k] * wf, (1 - fine[k]) * wc])
                row.update({f"f{i + 1}": float(v) for i, v in enumerate(fr)})
            row["porosity"] = float(por[k])
            rows.append(row)
    df = pd.DataFrame(rows)
    df["split"] = np.where(np.random.RandomState(seed + 1).rand(len(df)) < 0.8, "train", "test")
    feats = ["fine", "coarse"] if classification == 2 else [f"f{i}" for i in range(1, 10)]
    meta = {
        "dataset": 0,
        "classification": classification,
        "axis": "z",
        "regime": "toy",
        "feature_columns": ["location", *feats],
        "target": "porosity",
        "class_edges_mm": [2.0] if classification == 2 else list(PAPER_CLASS_EDGES_MM),
        "seed": seed,
        "provenance": {"generator": "gravelbed.surrogate.toy_dataset"},
    }
    return df, meta


def write_toy_dataset(path, **kw) -> None:
    """Write :func:`toy_dataset` as Parquet with the contract's ``gravelbed`` metadata key."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    df, meta = toy_dataset(**kw)
    table = pa.Table.from_pandas(df, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[b"gravelbed"] = json.dumps(meta).encode()
    pq.write_table(table.replace_schema_metadata(md), path)
