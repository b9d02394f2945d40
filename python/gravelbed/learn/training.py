"""Training the per-plane surrogate on a dataset file, and scoring a model on dataset rows.

:func:`train_dataset` is what ``gravelbed train`` and the reproduce workflow run: read a dataset
(:func:`gravelbed.learn.datasets.read_dataset`), split it
(:func:`gravelbed.learn.model_selection.split_indices`), optionally choose the hidden size by
cross-validation, fit a
:class:`~gravelbed.learn.estimator.PorosityFNN`, and report its scores with their scope (in-packing unless
split by packing), plus an honest second model on a split by packing. :func:`evaluate_model` gives the
scores and interval coverage of a model (a path, a portable model or a fitted estimator) on dataset rows.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import numpy as np

from ..io.hashing import file_sha256
from .datasets import dataset_features, read_dataset
from .estimator import PorosityFNN
from .evaluator import _normal_quantile
from .model_selection import cv_hidden_sizes, split_indices
from .portable import HELD_OUT_PACKINGS, OutOfTrainingRangeWarning, load_model, skill_scope

__all__ = ["train_dataset", "evaluate_model"]


def evaluate_model(model, df, meta: dict | None = None, rows=None) -> dict[str, Any]:
    """Scores (R, RMSE, MAE, n) and interval coverage of a model on dataset rows."""
    from ..analysis.metrics import coverage, scores

    if isinstance(model, (str, os.PathLike)):
        model = load_model(model)
    elif isinstance(model, PorosityFNN):
        model = model.portable()
    sub = df if rows is None else df.iloc[rows]
    y = sub["porosity"].to_numpy(dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfTrainingRangeWarning)
        d = model.predict_details(sub)
    out = scores(d["porosity"], y)
    out["coverage"] = coverage(y, d["lower"], d["upper"])
    out["interval_level"] = float(model.interval.get("level", float("nan")))
    out["mean_interval_width"] = float(np.mean(d["upper"] - d["lower"]))
    if model.n_members > 1:
        z = _normal_quantile(0.5 + out["interval_level"] / 2)
        out["raw_coverage"] = coverage(y, d["porosity"] - z * d["std"], d["porosity"] + z * d["std"])
    out["out_of_range_rows"] = int(d["out_of_range"].sum())
    out["clipped_rows"] = int(d["clipped"].sum())
    return out


def train_dataset(
    path: str | os.PathLike,
    *,
    hidden: int = 8,
    n_ensemble: int = 5,
    seed: int = 0,
    split: str = "paper",
    cv_sizes=None,
    honest: bool = True,
    **params,
) -> tuple[PorosityFNN, dict[str, Any]]:
    """Train the surrogate on a dataset file; returns (fitted estimator, report).

    ``split`` selects the train/test rows (see :func:`split_indices`). With ``cv_sizes`` the hidden
    size is chosen by cross-validation on the training rows (the curve goes into the report and
    the model). With ``honest`` and ≥ 2 packings, a second model is fitted on a split by packing
    and its test scores are reported as well (the model saved is the one on ``split``). The report and
    the model say the ``scope`` of the scores and the interval (:func:`skill_scope`: ``"in-packing"``
    unless ``split="packing"``) and, with a ``run_id`` column, which packings are on each side
    (``run_ids``: {"train": [...], "test": [...]}). A split the dataset cannot give (by packing with
    fewer than 2 packings) is a ``ValueError`` naming the dataset and the ``run_id`` field."""
    t0 = time.perf_counter()
    df, meta = read_dataset(path)
    features, fractions = dataset_features(df, meta)
    try:
        tr, te = split_indices(df, split, seed=seed)
    except ValueError as e:  # name the dataset: the error is about this file's rows
        raise ValueError(f"{path}: {e}") from None
    X = df[features]
    y = df["porosity"].to_numpy(dtype=np.float64)
    groups = df["run_id"].astype(str).to_numpy() if "run_id" in df.columns else None
    report: dict[str, Any] = {
        "dataset": str(path),
        "split": split,
        "features": features,
        "n_train": int(tr.size),
        "n_test": int(te.size),
    }
    if cv_sizes:
        curve = cv_hidden_sizes(
            X.iloc[tr],
            y[tr],
            sizes=cv_sizes,
            groups=None if groups is None else groups[tr],
            seed=seed,
            **params,
        )
        best = min(curve, key=lambda c: c["rmse_mean"])
        hidden = best["hidden"]
        report["cv_curve"] = curve
    est = PorosityFNN(hidden=hidden, n_ensemble=n_ensemble, random_state=seed, **params)
    est.fit(X.iloc[tr], y[tr], fraction_features=fractions, groups=None if groups is None else groups[tr])
    report["hidden"] = int(hidden)
    report["n_ensemble"] = int(n_ensemble)
    report["scope"] = skill_scope(split)
    report["test"] = evaluate_model(est, df, meta, te)
    report["test"]["scope"] = report["scope"]
    report["train"] = evaluate_model(est, df, meta, tr)
    report["train"]["scope"] = "training rows"
    if groups is not None:  # which packings each side holds (disjoint for a split by packing)
        report["run_ids"] = {
            "train": sorted(set(groups[tr].tolist())),
            "test": sorted(set(groups[te].tolist())),
        }
    if honest and split != "packing" and groups is not None and np.unique(groups).size >= 2:
        tr2, te2 = split_indices(df, "packing", seed=seed)
        est2 = PorosityFNN(hidden=hidden, n_ensemble=n_ensemble, random_state=seed, **params)
        est2.fit(X.iloc[tr2], y[tr2], fraction_features=fractions, groups=groups[tr2])
        report["packing_split_test"] = evaluate_model(est2, df, meta, te2)
        report["packing_split_test"]["scope"] = HELD_OUT_PACKINGS
        report["packing_split_test"]["test_runs"] = sorted(set(groups[te2].tolist()))
    report["train_time_s"] = time.perf_counter() - t0
    sha = file_sha256(path)
    est.metadata_ = {
        "classification": meta.get("classification"),
        "class_edges_mm": meta.get("class_edges_mm"),
        "dataset": {"file": os.path.basename(str(path)), "sha256": sha, "meta": meta},
        "split": split,
        # what the interval and test scores measure: planes of the training packings unless split by packing
        "scope": report["scope"],
        "run_ids": report.get("run_ids"),
        "metrics": {k: report[k] for k in ("test", "train", "packing_split_test") if k in report},
        "cv_curve": report.get("cv_curve"),
    }
    report["sha256"] = sha
    return est, report
