"""The published data the validation cases compare with (Bui et al. 2019, sections 3.2-3.3, Tables 2 and
4): the packaged reference files with their provenance (``gravelbed/data/reference/``, one JSON sidecar and
one CSV per case, see docs/validation.md), the paper's own scores of its DEM against them, and the score
table of a comparison (R, RMSE, MAE, eqs. 24-26 of :mod:`gravelbed.analysis.metrics`, simulated = x,
measured = y).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ...analysis.metrics import scores

__all__ = [
    "CASES",
    "PAPER_SCORES",
    "REFERENCE_FILES",
    "ReferenceMissing",
    "Reference",
    "reference_dir",
    "load_reference",
    "provenance_md",
    "score_table",
]

CASES = ("mcgeary", "navaratnam", "gibson")

#: file stem (JSON sidecar, CSV data) of each case's reference data in gravelbed/data/reference
REFERENCE_FILES = {
    "mcgeary": "mcgeary1961_binary",
    "navaratnam": "navaratnam2018_flume",
    "gibson": "gibson2009_fines",
}

#: the paper's own scores of its DEM against the experiments (Bui et al. 2019, Tables 2 and 4)
PAPER_SCORES: dict[str, dict[str, float]] = {
    "Case-1 McGeary": {"R": 0.9857, "RMSE": 0.0165, "MAE": 0.0125},
    "Case-2 Navaratnam Run 1": {"R": 0.957526, "RMSE": 0.048585, "MAE": 0.036198},
    "Case-2 Navaratnam Run 2": {"R": 0.908266, "RMSE": 0.059763, "MAE": 0.05138},
    "Case-3 Gibson bridging": {"R": 0.969191, "RMSE": 0.128067, "MAE": 0.066765},
    "Case-4 Gibson percolation": {"R": 0.940474, "RMSE": 0.261443, "MAE": 0.121255},
}

#: metadata every reference sidecar must carry
_REQUIRED_META = ("case", "citation", "how_obtained", "units", "missing", "data_file")


class ReferenceMissing(ValueError):
    """Reference data that is not shipped (or not found); the message says what is missing and why."""


@dataclass
class Reference:
    """A reference dataset: its provenance (the JSON sidecar) and its table (None when no values exist)."""

    meta: dict
    table: pd.DataFrame | None

    def require_table(self) -> pd.DataFrame:
        if self.table is None:
            raise ReferenceMissing(
                f"{self.meta['case']}: no measured values are shipped: {self.meta['missing']}"
            )
        return self.table


def reference_dir() -> Path:
    """The folder of the packaged reference data."""
    return Path(str(resources.files("gravelbed") / "data" / "reference"))


def load_reference(case: str, directory: str | Path | None = None) -> Reference:
    """Load the reference data of ``case`` (one of :data:`CASES`) from ``directory`` (default: the
    packaged data). Raises :class:`ReferenceMissing` when the sidecar or its data file is absent, and
    ValueError when the sidecar lacks provenance fields."""
    if case not in REFERENCE_FILES:
        raise ValueError(f"case: {case!r} is not allowed (allowed: {', '.join(CASES)})")
    d = Path(directory) if directory is not None else reference_dir()
    side = d / f"{REFERENCE_FILES[case]}.json"
    if not side.is_file():
        raise ReferenceMissing(
            f"{case}: reference provenance {side} not found; the reference data of this case is missing "
            "(reinstall gravelbed or give the folder that holds it)"
        )
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ValueError(f"{side}: not valid JSON ({e})") from None
    lacking = [k for k in _REQUIRED_META if k not in meta]
    if lacking:
        raise ValueError(f"{side}: provenance lacks {', '.join(lacking)}")
    if meta["data_file"] is None:
        return Reference(meta, None)
    data = d / meta["data_file"]
    if not data.is_file():
        raise ReferenceMissing(f"{case}: reference data file {data} (named in {side.name}) not found")
    table = pd.read_csv(data)
    missing_cols = [c for c in meta.get("columns", {}) if c not in table.columns]
    if missing_cols:
        raise ValueError(f"{data}: columns {', '.join(missing_cols)} listed in {side.name} are missing")
    return Reference(meta, table)


def provenance_md(ref: Reference) -> str:
    """The provenance of a reference as markdown bullets: source, how it was obtained, uncertainty, and
    what is missing."""
    m = ref.meta
    lines = [
        f"- Source: {m['citation']}" + (f" doi:{m['doi']}" if m.get("doi") else " (DOI not verified)"),
        f"- How the reference values were obtained: {m['how_obtained']}",
        f"- Uncertainty: {m.get('uncertainty', 'not stated')}",
        f"- **Missing**: {m['missing']}",
    ]
    return "\n".join(lines)


def score_table(rows: Sequence[dict]) -> pd.DataFrame:
    """Rows {case, label, sim, ref} (arrays) -> one row per comparison with n, R, RMSE, MAE and the
    paper's values (R left NaN with fewer than 3 points, where it is ±1 or undefined by construction)."""
    out = []
    for r in rows:
        x = np.asarray(r["sim"], dtype=float)
        y = np.asarray(r["ref"], dtype=float)
        s = scores(x, y)
        if s["n"] < 3:
            s["R"] = float("nan")
        paper = PAPER_SCORES.get(r.get("paper", ""), {})
        out.append(
            {
                "case": r["case"],
                "comparison": r["label"],
                "n": s["n"],
                "R": s["R"],
                "RMSE": s["RMSE"],
                "MAE": s["MAE"],
                "paper_case": r.get("paper", ""),
                "paper_R": paper.get("R", float("nan")),
                "paper_RMSE": paper.get("RMSE", float("nan")),
                "paper_MAE": paper.get("MAE", float("nan")),
                "paper_n": r.get("paper_n", ""),
            }
        )
    return pd.DataFrame(out)
