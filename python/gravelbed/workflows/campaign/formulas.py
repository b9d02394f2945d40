"""The formulas of ``gravelbed porosity`` on every packing of a campaign: what the surrogate's held-out skill
is compared with (:func:`gravelbed.learn.skill.skill_tables` takes this table as ``formulas``).

A packing's grain size distribution is not in the campaign table; it is rebuilt from the design that drew the
campaign (its points and the natural curves it reads), so the table is made only with that very design
(same SHA-256 as the campaign's ``design_sha256``). Each formula (empirical predictors, LPM, CPM) is fed the
exact classes of the packing's distribution at its nominal D50 (mm), not class mid-points of a sieve table.
It lives here, not in ``learn/``, because the design, the distributions of its points and the formulas are
workflows the learning code does not import (tests/test_layering.py).
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

from ...learn.campaign_data import SHIPPED_DESIGN, CampaignData, shipped_path
from ..sample_porosity import sample_results
from .design import LoadedDesign, draw_points, load_design
from .shapes import design_sample, point_gsd

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["campaign_formulas", "formula_table", "shipped_design"]


def formula_table(data: CampaignData, design: LoadedDesign) -> pd.DataFrame:
    """Porosity of every packing by every formula of ``gravelbed porosity`` (empirical predictors, LPM,
    CPM), fed the packing's own GSD classes at its nominal D50 (mm); a DataFrame (packings × methods)."""
    import pandas as pd

    points = {p.point_id: p for p in draw_points(design)}
    out = []
    for pid in data.table["point_id"]:
        p = points[str(pid)]
        gsd = point_gsd(p.kind, p.params, p.nominal_d50_mm / 1000.0, design.curves.get(p.family))
        s = design_sample(gsd)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = sample_results([s])[0]
        out.append(
            {r["method"]: r["porosity"] for r in rec["predictions"] if r["kind"] in ("empirical", "packing")}
        )
    return pd.DataFrame(out)


def campaign_formulas(data: CampaignData, design: LoadedDesign | None) -> pd.DataFrame | None:
    """:func:`formula_table` when ``design`` is the design that drew ``data`` (same SHA-256), else None
    (no design, or another one: its points would not be the campaign's packings)."""
    if design is None or data.meta.get("design_sha256") != design.sha256:
        return None
    return formula_table(data, design)


def shipped_design() -> LoadedDesign:
    """The design of the shipped campaign (package data ``gravelbed/data/campaign/design-v2.toml``)."""
    return load_design(shipped_path(SHIPPED_DESIGN))
