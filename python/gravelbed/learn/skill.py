"""Skill of the sample-level surrogate on beds it never saw (issue 12, section 3), measured on the campaign.

Every score here is on packings whose grain size distribution was held out of the fit:

* ``gsd`` — grouped K-fold (all seeds of a GSD in one fold);
* ``family`` — leave one family out (train without, e.g., the bimodal mixtures, test on them);
* ``extrapolation`` — the bimodal mixtures with the largest fines fraction held out (the top
  ``1 − quantile`` of the design's fines fraction), trained on everything else.

Next to the surrogate, on the same held-out packings: the seed-to-seed noise floor (the pooled standard
deviation between replicate seeds of one GSD — the RMSE of a perfect GSD → porosity map), the training mean,
and every empirical predictor and the LPM/CPM packing models of ``gravelbed porosity``, fed the exact
classes of the packing's grain size distribution at its nominal D50 (not class mid-points of a sieve
table) and scored against the packing's bulk porosity. That table of formulas is made from the campaign's
design by :mod:`gravelbed.workflows.campaign.formulas` and passed in: nothing here imports the workflows.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .campaign_data import CampaignData
from .sample_model import SamplePorosityRegressor, grouped_folds

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["SCHEMES", "cross_validated", "noise_floor", "scores", "skill_tables"]

SCHEMES = ("gsd", "family", "extrapolation")
#: the extrapolation fold holds out bimodal mixtures above this quantile of the design fines fraction
EXTRAPOLATION_QUANTILE = 0.8


def scores(y: np.ndarray, p: np.ndarray, lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> dict:
    """R (Pearson), RMSE, MAE, bias and, with an interval, its coverage and mean width."""
    y = np.asarray(y, dtype=float)
    p = np.asarray(p, dtype=float)
    r = float(np.corrcoef(y, p)[0, 1]) if len(y) > 2 and np.std(p) > 0 and np.std(y) > 0 else math.nan
    out = {
        "n": int(len(y)),
        "R": r,
        "RMSE": float(np.sqrt(np.mean((p - y) ** 2))),
        "MAE": float(np.mean(np.abs(p - y))),
        "bias": float(np.mean(p - y)),
    }
    if lo is not None and hi is not None:
        out["coverage"] = float(np.mean((y >= lo) & (y <= hi)))
        out["width"] = float(np.mean(hi - lo))
    return out


def noise_floor(data: CampaignData) -> dict[str, float]:
    """Pooled within-GSD standard deviation of porosity over replicate seeds, and how many GSDs have ≥ 2."""
    ss = 0.0
    dof = 0
    n_g = 0
    for g in np.unique(data.groups):
        v = data.y[data.groups == g]
        if len(v) > 1:
            ss += float(((v - v.mean()) ** 2).sum())
            dof += len(v) - 1
            n_g += 1
    return {"sigma_seed": math.sqrt(ss / dof) if dof else math.nan, "gsds_with_replicates": n_g}


def folds(
    data: CampaignData, scheme: str, n_splits: int = 5, seed: int = 0
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, train rows, test rows) of a scheme; no GSD is ever on both sides."""
    if scheme == "gsd":
        return [
            (f"fold {k + 1}", tr, te) for k, (tr, te) in enumerate(grouped_folds(data.groups, n_splits, seed))
        ]
    if scheme == "family":
        out = []
        for fam in np.unique(data.family):
            te = np.flatnonzero(data.family == fam)
            tr = np.flatnonzero(data.family != fam)
            if len(tr) >= 10 and len(te):
                out.append((f"without {fam}", tr, te))
        return out
    if scheme == "extrapolation":
        t = data.table
        if "param_fines_fraction" not in t:
            return []
        ff = t["param_fines_fraction"].to_numpy(dtype=float)
        bim = np.isfinite(ff)
        if bim.sum() < 5:
            return []
        cut = float(np.quantile(ff[bim], EXTRAPOLATION_QUANTILE))
        te = np.flatnonzero(bim & (ff > cut))
        tr = np.flatnonzero(~(bim & (ff > cut)))
        return [(f"bimodal fines fraction > {cut:.3f}", tr, te)]
    raise ValueError(f"scheme = {scheme!r}: must be one of {list(SCHEMES)}")


def cross_validated(
    data: CampaignData,
    params: dict[str, Any],
    scheme: str = "gsd",
    n_splits: int = 5,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Fit a fresh :class:`SamplePorosityRegressor` (``params``) on each training side of a scheme and
    predict the held-out side through its portable form (domain check and interval included).
    Returns per-row arrays (``pred``, ``lower``, ``upper``, ``inside``, ``fold``) for the rows held out,
    and their indices ``rows``."""
    import warnings

    from .portable import PortableModel

    feats = SamplePorosityRegressor(**params).features
    X = data.X(feats)
    rows, pred, lo, hi, inside, fold = [], [], [], [], [], []
    for name, tr, te in folds(data, scheme, n_splits, seed):
        if progress:
            progress(f"{scheme}: {name} ({len(tr)} train / {len(te)} test packings)")
        est = SamplePorosityRegressor(**params).fit(X[tr], data.y[tr], data.groups[tr])
        m = PortableModel(est.to_doc(), source="cross-validation model")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = m.predict_details(X[te])
        rows.append(te)
        pred.append(d["porosity"])
        lo.append(d["lower"])
        hi.append(d["upper"])
        inside.append(d["inside_domain"])
        fold += [name] * len(te)
    if not rows:
        return {"rows": np.array([], dtype=int)}
    return {
        "rows": np.concatenate(rows),
        "pred": np.concatenate(pred),
        "lower": np.concatenate(lo),
        "upper": np.concatenate(hi),
        "inside": np.concatenate(inside),
        "fold": np.array(fold),
    }


def skill_tables(
    data: CampaignData,
    params: dict[str, Any],
    formulas: pd.DataFrame | None = None,
    schemes: tuple[str, ...] = SCHEMES,
    n_splits: int = 5,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Held-out skill per scheme: a DataFrame per scheme with one row per method (the surrogate, the
    training mean, every formula of ``formulas``) scored on the same held-out packings, plus the noise
    floor. Also per-family rows of the surrogate under ``gsd``.

    ``formulas``: porosity of every packing of ``data`` (rows in the order of ``data.table``) by every
    formula, one column per method, as :func:`gravelbed.workflows.campaign.formulas.campaign_formulas`
    makes it from the design that drew the campaign; None leaves the formulas out."""
    import pandas as pd

    floor = noise_floor(data)
    tables = {}
    predictions = {}
    for scheme in schemes:
        cv = cross_validated(data, params, scheme, n_splits, seed, progress)
        predictions[scheme] = cv
        rows_idx = cv["rows"]
        if len(rows_idx) == 0:
            continue
        y = data.y[rows_idx]
        recs = [{"method": "surrogate (sample-level)", **scores(y, cv["pred"], cv["lower"], cv["upper"]),
                 "inside_domain": float(np.mean(cv["inside"]))}]  # fmt: skip
        mean_pred = np.empty(len(rows_idx))
        for _name, tr, te in folds(data, scheme, n_splits, seed):
            pos = np.isin(rows_idx, te)
            mean_pred[pos] = data.y[tr].mean()
        recs.append({"method": "training mean", **scores(y, mean_pred)})
        if formulas is not None:
            for c in formulas.columns:
                v = formulas[c].to_numpy(dtype=float)[rows_idx]
                ok = np.isfinite(v)
                if ok.sum() >= 3:
                    recs.append({"method": c, **scores(y[ok], v[ok])})
        recs.append({"method": "seed-to-seed noise floor", "RMSE": floor["sigma_seed"]})
        tables[scheme] = pd.DataFrame(recs)
        if scheme in ("gsd", "family"):
            fam_rows = []
            for fam in np.unique(data.family[rows_idx]):
                sel = data.family[rows_idx] == fam
                fam_rows.append({"family": fam, **scores(y[sel], cv["pred"][sel], cv["lower"][sel],
                                                         cv["upper"][sel])})  # fmt: skip
            tables[f"{scheme}_by_family"] = pd.DataFrame(fam_rows)
    return {"tables": tables, "noise_floor": floor, "predictions": predictions}
