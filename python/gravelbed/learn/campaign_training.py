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
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .campaign_data import SHIPPED_DESIGN, CampaignData, load_campaign, shipped_path
from .sample_model import SamplePorosityRegressor

__all__ = ["SHIPPED_MODEL", "shipped_model_path", "train_from_campaign"]

#: file name of the shipped sample-level model in the package data (``gravelbed/data/models/``)
SHIPPED_MODEL = "porosity-sample-v2.json"


def shipped_model_path() -> Path:
    """The shipped default model of ``gravelbed porosity``, ``predict``, ``model-input`` and ``export``."""
    return Path(str(resources.files("gravelbed") / "data" / "models" / SHIPPED_MODEL))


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
    campaign: str | Path | None = None,
    design: str | Path | None = None,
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

    ``select``: choose the candidate by grouped CV (else ``params``, default the paper's 8-unit network on
    the ``percentiles`` inputs). ``skill``: measure held-out skill for the card (needs the design file,
    default the shipped design, for the formulas fed each packing's GSD). Returns the fitted estimator and
    a report with ``selection``, ``skill`` tables and ``doc`` (the model document to save)."""
    from ..workflows.campaign.design import load_design
    from .selection import select_model
    from .skill import skill_tables

    data = load_campaign(campaign)
    report: dict[str, Any] = {"campaign": data.summary()}
    if select:
        chosen, table = select_model(data, n_splits=n_splits, seed=seed, progress=progress)
        report["selection"] = table
    else:
        chosen = dict(params or {"feature_set": "percentiles", "hidden": 8, "alpha": 1e-3})
    full = {**chosen, "n_ensemble": n_ensemble, "level": level, "cv": n_splits, "random_state": seed}
    metrics: dict[str, Any] = {"label": "held out by grain size distribution (never seen in training)"}
    if skill:
        dpath = Path(design) if design is not None else shipped_path(SHIPPED_DESIGN)
        loaded = load_design(dpath)
        sk = skill_tables(data, full, loaded, n_splits=n_splits, seed=seed, progress=progress)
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
