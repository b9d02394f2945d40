"""The surrogate against the baselines, all on the same test rows of a dataset.

For every dataset: the FNN (a saved model or one trained here on the training rows), a constant
(the training mean), the empirical predictors declared in ``predictors.PREDICTOR_INPUTS`` (both
public versions of Wooster et al. 2008) and the two packing models (each with a
default monosized porosity and with one fitted on the training rows), scored with R, RMSE and MAE
(eqs. 24–26) on the test rows of the chosen split. Writes ``baselines.csv``, ``baselines.md`` and
one parity plot per dataset (``parity_<name>.png``).

Conversion of a plane's class fractions to the predictors' inputs (docs/predictors.md): the
fractions are area fractions of the plane, taken as volume fractions (Delesse); classes span the
dataset's ``class_edges_mm``, the open ends bounded at 0.0625 mm and 64 mm; class diameter = the
geometric mean of its bounds; D50 log-linear inside its class; σφ by moments over class mid-points.
Note the sections classify a cut grain by the diameter of its circle on the plane (paper eq. 8),
which is smaller than the grain: plane fractions lean finer than the grains' sieve fractions.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import scores
from ..grains import predictors
from .datasets import dataset_features, read_dataset
from .estimator import PorosityFNN
from .model_selection import split_indices
from .portable import PAPER_CLASS_EDGES_MM, OutOfTrainingRangeWarning, load_model

__all__ = [
    "N0_FIT_BOUNDS",
    "class_edges",
    "predict_baselines",
    "compare",
]


def class_edges(meta: dict, fraction_columns: list[str]) -> list[float]:
    """Class edges (mm) of a dataset: its metadata, else the paper's classifications."""
    edges = meta.get("class_edges_mm")
    if edges:
        edges = [float(e) for e in edges]
        if len(edges) + 1 == len(fraction_columns):
            return edges
    if fraction_columns == ["fine", "coarse"]:
        return [2.0]
    if len(fraction_columns) == 9:
        return list(PAPER_CLASS_EDGES_MM)
    raise ValueError(f"cannot tell the class edges of the fraction columns {fraction_columns}")


N0_FIT_BOUNDS = (0.15, 0.65)  # search range of the fitted monosized porosity n0 (notes flag a fit at a bound)


def _at_bound(v: float, lo: float, hi: float, tol: float = 1e-3) -> bool:
    return bool(v - lo < tol or hi - v < tol)


def _fit_scalar(fun, y: np.ndarray, lo: float, hi: float) -> float:
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda v: float(np.mean((fun(v) - y) ** 2)), bounds=(lo, hi), method="bounded")
    return float(res.x)


def predict_baselines(
    F_train: np.ndarray,
    y_train: np.ndarray,
    F_test: np.ndarray,
    edges_mm,
    *,
    lower_mm: float = 0.0625,
    upper_mm: float = 64.0,
    n0: float = 0.36,
    cpm_K: float = predictors.CPM_K_POURED,
    frings_p_mm: float = 5.0,
) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
    """Predictions of every non-FNN method on the test rows, and per-method notes (fitted
    parameters, share of test rows inside the predictor's validity range)."""
    d = predictors.representative_diameters(edges_mm, lower_mm, upper_mm)
    stats = predictors.empirical_statistics(F_test, edges_mm, lower_mm, upper_mm, p_size_mm=frings_p_mm)
    out: dict[str, np.ndarray] = {}
    notes: dict[str, dict[str, Any]] = {}

    out["training mean"] = np.full(F_test.shape[0], float(np.mean(y_train)))
    notes["training mean"] = {}
    for key, entry in predictors.PREDICTOR_INPUTS.items():
        label = entry["label"]
        out[label] = predictors.predict_empirical(key, stats)
        notes[label] = {"inside_validity": float(np.mean(predictors.inside_validity(key, stats)))}
        if "fraction_finer" in entry["arguments"].values():
            notes[label]["p_finer_than_mm"] = frings_p_mm

    out[f"LPM (n0 = {n0:g})"] = predictors.lpm_porosity(F_test, d, n0)
    notes[f"LPM (n0 = {n0:g})"] = {"n0": n0}
    lo, hi = N0_FIT_BOUNDS
    n0_lpm = _fit_scalar(lambda v: predictors.lpm_porosity(F_train, d, v), y_train, lo, hi)
    out["LPM (n0 fitted)"] = predictors.lpm_porosity(F_test, d, n0_lpm)
    notes["LPM (n0 fitted)"] = {"n0": n0_lpm, "n0_at_bound": _at_bound(n0_lpm, lo, hi)}
    out[f"CPM K={cpm_K:g} (n0 = {n0:g})"] = predictors.cpm_porosity(F_test, d, K=cpm_K, n0=n0)
    notes[f"CPM K={cpm_K:g} (n0 = {n0:g})"] = {"n0": n0, "K": cpm_K}

    def cpm_at(v):
        return predictors.cpm_porosity(F_train, d, K=cpm_K, n0=v, iterations=50)

    n0_cpm = _fit_scalar(cpm_at, y_train, lo, hi)
    out["CPM (n0 fitted)"] = predictors.cpm_porosity(F_test, d, K=cpm_K, n0=n0_cpm)
    notes["CPM (n0 fitted)"] = {"n0": n0_cpm, "K": cpm_K, "n0_at_bound": _at_bound(n0_cpm, lo, hi)}
    return out, notes


def compare(
    dataset: str | os.PathLike,
    model: str | os.PathLike | None = None,
    split: str = "paper",
    seed: int = 0,
    n_ensemble: int = 5,
    fnn_params: dict[str, Any] | None = None,
    **kw,
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray], np.ndarray]:
    """Score the FNN and every baseline on one dataset's test rows.
    Returns (rows of the table, predictions per method, measured porosity)."""
    df, meta = read_dataset(dataset)
    features, fractions = dataset_features(df, meta)
    edges = class_edges(meta, fractions)
    tr, te = split_indices(df, split, seed=seed)
    y = df["porosity"].to_numpy(dtype=np.float64)
    F = df[fractions].to_numpy(dtype=np.float64)
    preds, notes = predict_baselines(F[tr], y[tr], F[te], edges, **kw)
    name = Path(dataset).stem
    if model is not None:
        m = load_model(model)
        fnn_label = "FNN (saved model)"
        sha = (m.doc.get("dataset") or {}).get("sha256")
        from ..io.hashing import file_sha256

        same = sha == file_sha256(dataset)
        notes[fnn_label] = {"model": str(model), "trained_on_this_dataset": same}
        if same and m.doc.get("split") not in (None, split):
            warnings.warn(
                f"the model was trained on the {m.doc.get('split')!r} split, scored here on {split!r}: "
                "its training rows may be among these test rows",
                UserWarning,
                stacklevel=2,
            )
    else:
        groups = df["run_id"].astype(str).to_numpy()[tr] if "run_id" in df.columns else None
        m = PorosityFNN(n_ensemble=n_ensemble, random_state=seed, **(fnn_params or {})).fit(
            df[features].iloc[tr], y[tr], fraction_features=fractions, groups=groups
        )
        fnn_label = f"FNN (this work, K={n_ensemble})"
        notes[fnn_label] = {"n_iter": m.n_iter_}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfTrainingRangeWarning)
        preds = {fnn_label: m.predict(df[features].iloc[te]), **preds}
    rows = []
    for method, p in preds.items():
        s = scores(p, y[te])
        rows.append({"dataset": name, "split": split, "method": method, **s, **_flat(notes.get(method, {}))})
    return rows, preds, y[te]


def _flat(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (v if not isinstance(v, (list, tuple, np.ndarray)) else str(list(v))) for k, v in d.items()}
