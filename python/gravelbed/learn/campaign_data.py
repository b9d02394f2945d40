"""The training data of the sample-level surrogate: the DEM campaign table (one row per packing), as written
by ``gravelbed campaign`` (`workflows.campaign.runner.collect_tables`) and shipped in the package data.

A row is used when its packing ran to the end (``status = ok``) with a finite porosity in (0, 1); its group
is the design point (``point_id``: all replicate seeds of one GSD), its family the design family.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .features import PROTOCOLS, feature_matrix

__all__ = [
    "SHIPPED_CAMPAIGN",
    "SHIPPED_DESIGN",
    "CampaignData",
    "CampaignDataError",
    "load_campaign",
    "row_families",
]

#: the campaign table and its design shipped with the package (issue 12): what ``train --campaign`` reads
SHIPPED_CAMPAIGN = "campaign-v3.parquet"
SHIPPED_DESIGN = "design-v3.toml"

_REQUIRED = ["packing_id", "point_id", "family", "status", "porosity", "friction", "protocol", "d10_rel",
             "d16_rel", "d84_rel", "d90_rel", "fw_sorting_phi", "fw_skewness", "fines_lt_d50_10"]  # fmt: skip


class CampaignDataError(ValueError):
    """A campaign table that cannot train a model; the message names the file and the column."""


def shipped_path(name: str) -> Path:
    """Path of a file of the shipped campaign (package data ``gravelbed/data/campaign/``)."""
    return Path(str(resources.files("gravelbed") / "data" / "campaign" / name))


@dataclass(frozen=True)
class CampaignData:
    """The usable packings of a campaign table: ``table`` (ok rows), porosity ``y``, GSD ``groups``,
    ``family`` per row (the kind of its design family), the file's ``source`` path, ``sha256`` and Parquet
    metadata ``meta``."""

    table: Any
    y: np.ndarray
    groups: np.ndarray
    family: np.ndarray
    source: str
    sha256: str
    meta: dict

    def X(self, features: list[str]) -> np.ndarray:
        return feature_matrix(self.table, features)

    def subset(self, rows: np.ndarray) -> CampaignData:
        t = self.table.iloc[rows].reset_index(drop=True)
        return CampaignData(t, self.y[rows], self.groups[rows], self.family[rows], self.source, self.sha256,
                            self.meta)  # fmt: skip

    def summary(self) -> dict[str, Any]:
        fams = {str(f): int((self.family == f).sum()) for f in np.unique(self.family)}
        return {"packings": len(self.y), "gsds": int(len(np.unique(self.groups))), "by_family": fams}


def load_campaign(path: str | Path | None = None) -> CampaignData:
    """Read a campaign table (default: the shipped one); raises :class:`CampaignDataError`."""
    from ..io.tables import read_parquet

    p = Path(path) if path is not None else shipped_path(SHIPPED_CAMPAIGN)
    try:
        df, meta = read_parquet(p)
    except (FileNotFoundError, ValueError) as e:
        raise CampaignDataError(str(e)) from None
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise CampaignDataError(f"{p}: not a campaign table: column(s) {missing} missing")
    ok = df[df["status"] == "ok"].reset_index(drop=True)
    y = ok["porosity"].to_numpy(dtype=np.float64)
    bad = ~(np.isfinite(y) & (y > 0) & (y < 1))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise CampaignDataError(
            f"{p}: porosity = {y[i]!r} at packing {ok['packing_id'][i]}: must lie in (0, 1)"
        )
    prot = ~ok["protocol"].isin(PROTOCOLS)
    if prot.any():
        i = int(np.flatnonzero(prot.to_numpy())[0])
        raise CampaignDataError(f"{p}: protocol = {ok['protocol'][i]!r}: must be one of {list(PROTOCOLS)}")
    if len(ok) < 10:
        raise CampaignDataError(f"{p}: {len(ok)} finished packings (status = ok): at least 10 are needed")
    from ..io.hashing import file_sha256

    h = file_sha256(p)
    return CampaignData(ok, y, ok["point_id"].astype(str).to_numpy(), row_families(ok), str(p), h, meta)


def row_families(table: Any) -> np.ndarray:
    """The GSD family of every row of a campaign table (str array): its design family's ``kind``, so that a
    named family that densifies a corner of another (design-v3's ``bimodal_corner``, kind ``bimodal``) is
    counted and scored with it; a table written before the ``kind`` column existed gives ``family``, which
    was the kind then. The one home of that rule (:attr:`CampaignData.family`, the campaign-skill figure)."""
    fam = table["kind"] if "kind" in table else table["family"]
    return fam.astype(str).to_numpy()
