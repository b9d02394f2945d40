"""Model choice for the sample-level surrogate by grouped cross-validation (issue 12, section 2).

Candidates compete on the same grouped K-fold (all seeds of a GSD in one fold): the paper's small network
(8 logistic units), a wider one (32 units) at three L2 penalties, on every feature set; and two
non-portable baselines for scale — scikit-learn's gradient boosting and a ridge regression on the same
inputs. The table says by how much each candidate trails the best.

Which portable candidate is kept: the one-standard-error rule (Hastie, Tibshirani & Friedman, *The Elements
of Statistical Learning*, 2nd ed., 2009, section 7.10; Breiman et al. 1984): the candidate with the fewest
network weights whose out-of-fold RMSE is within one standard error of the best portable RMSE (the
standard error of the best candidate's RMSE over the K folds, std / sqrt(K)); ties in size go to the
larger L2 penalty, then to the lower RMSE. Candidates that close cannot be told apart on this many GSDs,
and the smaller network is the one a morphodynamic model evaluates in every cell at every time step
(the cost of a prediction is proportional to the weights).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .campaign_data import CampaignData
from .features import FEATURE_SETS
from .sample_model import SamplePorosityRegressor, grouped_folds

__all__ = ["CANDIDATES", "one_standard_error_choice", "select_model"]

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


def one_standard_error_choice(table) -> int:
    """Row label of the portable candidate the one-standard-error rule keeps (module doc).

    ``table``: a DataFrame with ``portable``, ``rmse``, ``rmse_se`` (standard error of the RMSE over the
    folds), ``weights`` (network weights per ensemble member) and ``alpha``."""
    portable = table[table["portable"]]
    if portable.empty:
        raise ValueError("one_standard_error_choice: no portable candidate")
    best = portable.loc[portable["rmse"].idxmin()]
    close = portable[portable["rmse"] <= best["rmse"] + best["rmse_se"]]
    order = close.assign(_neg_alpha=-close["alpha"]).sort_values(
        ["weights", "_neg_alpha", "rmse"], kind="stable"
    )
    return order.index[0]


def select_model(
    data: CampaignData,
    n_splits: int = 5,
    n_ensemble: int = 3,
    seed: int = 0,
    candidates: list[tuple[str, dict[str, Any]]] | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], Any]:
    """Grouped-CV RMSE of every candidate; returns (the kept portable candidate's parameters, a DataFrame of
    all candidates sorted by RMSE with ``portable``, ``rmse_se`` (standard error over the folds),
    ``weights`` (per ensemble member), ``rmse_over_best_portable`` and ``chosen``).

    The kept candidate is the one-standard-error rule's (:func:`one_standard_error_choice`), not
    necessarily the lowest RMSE."""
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
        rows.append({"candidate": label, "portable": True, **params, **_scores(p, data.y, fl),
                     "weights": params["hidden"] * (X.shape[1] + 2) + 1})  # fmt: skip
    for label, make in _baselines():
        for fs, X in Xs.items():
            p = np.empty(len(data.y))
            for tr, te in fl:
                p[te] = make().fit(X[tr], data.y[tr]).predict(X[te])
            rows.append({"candidate": f"{label} · {fs}", "portable": False, "feature_set": fs,
                         **_scores(p, data.y, fl)})  # fmt: skip
    table = pd.DataFrame(rows).sort_values("rmse", kind="stable").reset_index(drop=True)
    best_portable = table[table["portable"]].iloc[0]
    table["rmse_over_best_portable"] = table["rmse"] / best_portable["rmse"]
    kept = one_standard_error_choice(table)
    table["chosen"] = table.index == kept
    params = {k: table.loc[kept, k] for k in ("feature_set", "hidden", "alpha")}
    params["hidden"] = int(params["hidden"])
    params["alpha"] = float(params["alpha"])
    return params, table


def _scores(p: np.ndarray, y: np.ndarray, folds: list[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """Out-of-fold RMSE over all rows and its standard error over the K folds (std of the folds' RMSEs,
    ddof 1, over sqrt(K))."""
    per_fold = np.array([np.sqrt(np.mean((p[te] - y[te]) ** 2)) for _, te in folds])
    return {
        "rmse": float(np.sqrt(np.mean((p - y) ** 2))),
        "rmse_se": float(per_fold.std(ddof=1) / np.sqrt(len(per_fold))),
    }
