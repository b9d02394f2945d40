"""Model choice for the sample-level surrogate by grouped cross-validation (issue 12, section 2).

Candidates compete on the same grouped K-fold (all seeds of a GSD in one fold): the paper's small network
(8 logistic units), a wider one (32 units) at three L2 penalties, on every feature set; and two
non-portable baselines for scale — scikit-learn's gradient boosting and a ridge regression on the same
inputs. The portable candidate with the lowest out-of-fold RMSE is kept; the table says by how much it
beats the others.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .campaign_data import CampaignData
from .features import FEATURE_SETS
from .sample_model import SamplePorosityRegressor, grouped_folds

__all__ = ["CANDIDATES", "select_model"]

#: the portable candidates: (label, SamplePorosityRegressor parameters)
CANDIDATES: list[tuple[str, dict[str, Any]]] = [
    (f"{name} · {fs}", {"feature_set": fs, "hidden": h, "alpha": a})
    for fs in FEATURE_SETS
    for name, h, a in [
        ("paper FNN (8 logistic, α 1e-3)", 8, 1e-3),
        ("paper FNN (8 logistic, α 1e-1)", 8, 1e-1),
        ("wide MLP (32 logistic, α 3e-2)", 32, 3e-2),
        ("wide MLP (32 logistic, α 1e-1)", 32, 1e-1),
        ("wide MLP (32 logistic, α 3e-1)", 32, 3e-1),
    ]
]


def _baselines():
    from sklearn.ensemble import GradientBoostingRegressor
    from sklearn.linear_model import RidgeCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return [
        ("gradient boosting (scikit-learn, not portable)",
         lambda: GradientBoostingRegressor(n_estimators=400, learning_rate=0.03, max_depth=3, subsample=0.8,
                                           random_state=0)),
        ("ridge regression (linear)",
         lambda: make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(-4, 2, 13)))),
    ]  # fmt: skip


def select_model(
    data: CampaignData,
    n_splits: int = 5,
    n_ensemble: int = 3,
    seed: int = 0,
    candidates: list[tuple[str, dict[str, Any]]] | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], Any]:
    """Grouped-CV RMSE of every candidate; returns (the winning portable candidate's parameters, a
    DataFrame of all candidates sorted by RMSE with ``portable`` and ``rmse_over_best``)."""
    import pandas as pd

    cands = CANDIDATES if candidates is None else candidates
    fl = grouped_folds(data.groups, n_splits, seed)
    rows = []
    Xs = {fs: data.X(FEATURE_SETS[fs]) for fs in FEATURE_SETS}
    for label, params in cands:
        if progress:
            progress(f"candidate {label}")
        X = Xs[params["feature_set"]]
        p = np.empty(len(data.y))
        for k, (tr, te) in enumerate(fl):
            est = SamplePorosityRegressor(**params, n_ensemble=n_ensemble, cv=0, random_state=seed + k)
            p[te] = est.fit(X[tr], data.y[tr], data.groups[tr]).predict(X[te])
        rows.append({"candidate": label, "portable": True, **params,
                     "rmse": float(np.sqrt(np.mean((p - data.y) ** 2)))})  # fmt: skip
    for label, make in _baselines():
        for fs, X in Xs.items():
            p = np.empty(len(data.y))
            for tr, te in fl:
                p[te] = make().fit(X[tr], data.y[tr]).predict(X[te])
            rows.append({"candidate": f"{label} · {fs}", "portable": False, "feature_set": fs,
                         "rmse": float(np.sqrt(np.mean((p - data.y) ** 2)))})  # fmt: skip
    table = pd.DataFrame(rows).sort_values("rmse", kind="stable").reset_index(drop=True)
    best_portable = table[table["portable"]].iloc[0]
    table["rmse_over_best_portable"] = table["rmse"] / best_portable["rmse"]
    params = {k: best_portable[k] for k in ("feature_set", "hidden", "alpha")}
    params["hidden"] = int(params["hidden"])
    params["alpha"] = float(params["alpha"])
    return params, table
