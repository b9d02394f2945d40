"""Train the shipped sample-level surrogate from a campaign table, with its model card (issue 12, section 2).

``train_from_campaign`` chooses the model by grouped cross-validation (:func:`~gravelbed.learn.selection.
select_model`), measures its held-out skill (:func:`~gravelbed.learn.skill.skill_tables`: by GSD, by family,
extrapolation), then fits the chosen model on every packing and writes the card into the model document:
training domain, campaign file hash, design hash, held-out skill, noise floor, version. ``gravelbed train
--campaign`` calls it; with the shipped campaign table it reproduces the shipped model without any DEM.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .campaign_data import CampaignData, load_campaign
from .portable import SHIPPED_MODEL, shipped_model_path  # re-exported: their home is learn.portable
from .sample_model import SamplePorosityRegressor

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DEFAULT_PARAMS",
    "SHIPPED_MODEL",
    "model_card_markdown",
    "shipped_model_path",
    "train_from_campaign",
]

#: the candidate grouped CV chose on design-v1 (docs/surrogate.md), used by ``select=False``
DEFAULT_PARAMS = {"feature_set": "fractions", "hidden": 8, "alpha": 0.1}


def _records(df) -> list[dict[str, Any]]:
    out = []
    for r in df.to_dict(orient="records"):
        out.append({k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()})
    return out


def _domain_card(data: CampaignData, features: list[str], X: np.ndarray) -> dict[str, Any]:
    t = data.table
    rng = {f: [float(X[:, i].min()), float(X[:, i].max())] for i, f in enumerate(features)}
    desc = {}
    for c in ("sigma_g", "fw_sorting_phi", "cu", "dmax_dmin", "fines_lt_d50_10", "friction"):
        if c in t:
            v = t[c].to_numpy(dtype=float)
            desc[c] = [float(np.nanmin(v)), float(np.nanmax(v))]
    return {
        **data.summary(),
        "families": sorted({str(f) for f in data.family}),
        "protocols": sorted({str(p) for p in t["protocol"]}),
        "input_ranges": rng,
        "descriptor_ranges": desc,
        "note": "predictions outside these ranges, or farther from every training GSD than the domain "
        "threshold, are flagged and their interval widened; the grain budget of the campaign excluded the "
        "widest and most fines-rich corners (docs/campaign.md)",
    }


def train_from_campaign(
    campaign: str | Path | CampaignData | None = None,
    formulas: pd.DataFrame | None = None,
    select: bool = True,
    params: dict[str, Any] | None = None,
    n_ensemble: int = 5,
    level: float = 0.9,
    n_splits: int = 5,
    seed: int = 0,
    skill: bool = True,
    progress: Callable[[str], None] | None = None,
) -> tuple[SamplePorosityRegressor, dict[str, Any]]:
    """Fit the sample-level surrogate on a campaign table (default: the shipped one).

    ``campaign``: a campaign table file, or one already read (:func:`load_campaign`); None: the shipped one.
    ``formulas``: the formulas' porosity of every packing, for the skill tables (:func:`gravelbed.learn.
    skill.skill_tables`; :func:`gravelbed.workflows.campaign.formulas.campaign_formulas` makes it from the
    design that drew the campaign, the shipped design for the shipped campaign); None leaves them out.
    ``select``: choose the candidate by grouped CV (else ``params``, default :data:`DEFAULT_PARAMS`).
    ``skill``: measure held-out skill for the card. Returns the fitted estimator and a report with
    ``selection``, ``skill`` tables and ``doc`` (the model document to save)."""
    from .selection import select_model
    from .skill import skill_tables

    data = campaign if isinstance(campaign, CampaignData) else load_campaign(campaign)
    report: dict[str, Any] = {"campaign": data.summary()}
    if select:
        chosen, table = select_model(data, n_splits=n_splits, seed=seed, progress=progress)
        report["selection"] = table
    else:
        chosen = dict(params or DEFAULT_PARAMS)
    full = {**chosen, "n_ensemble": n_ensemble, "level": level, "cv": n_splits, "random_state": seed}
    metrics: dict[str, Any] = {"label": "held out by grain size distribution (never seen in training)"}
    if "selection" in report:
        cols = ["candidate", "portable", "rmse", "rmse_se", "weights", "rmse_over_best_portable", "chosen"]
        metrics["selection"] = _records(report["selection"][cols])
    if skill:
        sk = skill_tables(data, full, formulas, n_splits=n_splits, seed=seed, progress=progress)
        report["skill"] = sk
        metrics["noise_floor"] = sk["noise_floor"]
        metrics.update({k: _records(v) for k, v in sk["tables"].items()})
    if progress:
        progress("final fit on every packing")
    est = SamplePorosityRegressor(**full)
    X = data.X(est.features)
    est.fit(X, data.y, data.groups)
    card = {
        "name": "gravelbed sample-level porosity surrogate",
        "intended_use": "bulk porosity of a sand–gravel bed (packed without cohesion, no flow) from its "
        "grain size distribution (any absolute size), with grain friction and protocol (poured / vibrated)",
        "not_for": "single planes or positions in a bed (use the per-plane, in-packing models of `gravelbed "
        "reproduce`), cohesive or non-spherical sediments, GSDs outside the training domain (flagged)",
        "training_domain": _domain_card(data, est.features, X),
        "campaign": {
            "file": Path(data.source).name,
            "sha256": data.sha256,
            "design_sha256": data.meta.get("design_sha256"),
        },  # fmt: skip
        "chosen": chosen,
        "held_out_skill": {k: v for k, v in metrics.items() if k in ("gsd", "noise_floor")},
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    doc = est.to_doc(card=card, metrics=metrics)
    doc["dataset"] = {"file": Path(data.source).name, "sha256": data.sha256, "kind": "campaign"}
    report["doc"] = doc
    return est, report


def _md_table(rows: list[dict[str, Any]], cols: list[str]) -> list[str]:
    cols = [c for c in cols if any(c in r for r in rows)]
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c)
            if v is None or (isinstance(v, float) and not math.isfinite(v)):
                cells.append("—")
            elif isinstance(v, float) and c == "n":
                cells.append(f"{v:.0f}")  # a count (a float only where the column also holds a gap)
            elif isinstance(v, float):
                cells.append(f"{v:.4f}")
            else:
                cells.append(str(v))
        out.append("| " + " | ".join(cells) + " |")
    return out


def model_card_markdown(doc: dict[str, Any]) -> str:
    """The model card of a sample-level model document as Markdown: what it is for, its training domain,
    the campaign it was trained on (hash), the model chosen and its held-out skill tables."""
    card = doc.get("model_card") or {}
    met = doc.get("metrics") or {}
    dom = card.get("training_domain") or {}
    iv = doc.get("interval") or {}
    lines = [f"# Model card: {card.get('name', 'sample-level surrogate')}", ""]
    lines += [
        f"- **Intended use**: {card.get('intended_use', '—')}",
        f"- **Not for**: {card.get('not_for', '—')}",
    ]
    camp = card.get("campaign") or {}
    lines += [
        f"- **Campaign**: `{camp.get('file')}` sha256 `{camp.get('sha256')}` (design sha256 "
        f"`{camp.get('design_sha256')}`): {dom.get('packings')} packings of {dom.get('gsds')} GSDs, "
        f"by family {dom.get('by_family')}, protocols {dom.get('protocols')}",
        f"- **Model**: {card.get('chosen')}, K = {len(doc.get('members', []))} members; interval "
        f"{iv.get('method', '—')} at level {iv.get('level')}",
        f"- **Version**: gravelbed {doc.get('gravelbed_version')}, created {card.get('created')}",
        "",
        "## Training domain (model inputs)",
        "",
    ]
    rng = dom.get("input_ranges") or {}
    lines += _md_table(
        [{"input": k, "min": v[0], "max": v[1]} for k, v in rng.items()], ["input", "min", "max"]
    )
    desc = dom.get("descriptor_ranges") or {}
    if desc:
        lines += ["", "Descriptors of the training GSDs:", ""]
        lines += _md_table([{"descriptor": k, "min": v[0], "max": v[1]} for k, v in desc.items()],
                           ["descriptor", "min", "max"])  # fmt: skip
    if "selection" in met:
        lines += ["", "## Model choice (grouped 5-fold CV RMSE of every candidate, K = 3)", ""]
        cols = ["candidate", "portable", "rmse", "rmse_se", "weights", "rmse_over_best_portable", "chosen"]
        lines += _md_table(met["selection"], cols)
    names = {"gsd": "Held out by grain size distribution (grouped 5-fold)",
             "gsd_by_family": "Held out by GSD, per family", "family": "Leave one family out",
             "family_by_family": "Leave one family out, per family held out",
             "extrapolation": "Extrapolation: fines-rich bimodal mixtures held out"}  # fmt: skip
    cols = ["method", "n", "R", "RMSE", "MAE", "bias", "coverage", "width", "inside_domain"]
    for k, title in names.items():
        if k in met:
            lines += ["", f"## {title}", ""]
            lines += _md_table(met[k], ["family", *cols[1:]] if k.endswith("_by_family") else cols)
    nf = met.get("noise_floor")
    if nf:
        lines += ["", f"Seed-to-seed noise floor (pooled sd of replicate seeds of one GSD): "
                  f"{nf['sigma_seed']:.4f} over {nf['gsds_with_replicates']} GSDs."]  # fmt: skip
    return "\n".join(lines) + "\n"
