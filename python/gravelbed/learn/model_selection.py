"""Choosing a model: the train/test split of a dataset's rows and the cross-validated hidden size.

:func:`split_indices` gives the paper's split (the dataset's own ``split`` column: random planes, which
leak between neighbouring planes), a split by packing (whole ``run_id``\\ s held out: the honest figure) or
a fresh random split of planes. :func:`cv_hidden_sizes` is the paper's search for the hidden size: K-fold
test RMSE per size, the folds whole packings when the groups allow.
"""

from __future__ import annotations

import numpy as np

from .estimator import PorosityFNN

__all__ = ["split_indices", "cv_hidden_sizes"]


def split_indices(df, split: str = "paper", seed: int = 0, test_fraction: float = 0.2):
    """(train_idx, test_idx). ``paper``: the dataset's own ``split`` column (random planes, as the
    paper; leaks between adjacent planes). ``packing``: whole packings (``run_id``) held out —
    the honest figure. ``random``: a fresh seeded random 80/20 split of planes."""
    n = len(df)
    if split == "paper":
        if "split" not in df.columns:
            raise ValueError("dataset has no 'split' column; use split='random' or 'packing'")
        s = df["split"].astype(str).to_numpy()
        return np.flatnonzero(s == "train"), np.flatnonzero(s == "test")
    rs = np.random.RandomState(seed)
    if split == "packing":
        if "run_id" not in df.columns:
            raise ValueError("run_id: the dataset has no run_id column, which a split by packing needs")
        runs = df["run_id"].astype(str).to_numpy()
        uniq = np.unique(runs)
        if uniq.size < 2:
            raise ValueError(
                f"run_id: a split by packing needs ≥ 2 packings, the dataset has {uniq.size} "
                "(build it from several: gravelbed dataset --bridging A --bridging B ...)"
            )
        from .datasets import split_by_run  # the same by-packing split as learn.datasets.combine

        s = split_by_run(df, test_fraction, seed).astype(str).to_numpy()
        return np.flatnonzero(s == "train"), np.flatnonzero(s == "test")
    if split == "random":
        perm = rs.permutation(n)
        k = int(round(test_fraction * n))
        return np.sort(perm[k:]), np.sort(perm[:k])
    raise ValueError(f"unknown split {split!r} (paper | packing | random)")


def cv_hidden_sizes(
    X, y, sizes=(2, 4, 6, 8, 12, 16), n_splits: int = 5, groups=None, seed: int = 0, **params
):
    """K-fold cross-validated test RMSE per hidden size (single networks, no calibration).
    Folds are whole groups (packings) when ``groups`` has ≥ n_splits distinct values.
    Returns a list of {"hidden", "rmse_mean", "rmse_std", "rmse_folds"}."""
    from ..analysis.metrics import rmse

    Xa = X.to_numpy(dtype=np.float64) if hasattr(X, "columns") else np.asarray(X, dtype=np.float64)
    names = [str(c) for c in X.columns] if hasattr(X, "columns") else None
    ya = np.asarray(y, dtype=np.float64).ravel()
    n = Xa.shape[0]
    rs = np.random.RandomState(seed)
    if groups is not None and np.unique(groups).size >= n_splits:
        g = np.asarray(groups)
        uniq = rs.permutation(np.unique(g))
        fold_of_group = {u: i % n_splits for i, u in enumerate(uniq)}
        fold = np.array([fold_of_group[v] for v in g])
    else:
        fold = rs.permutation(n) % n_splits
    curve = []
    for h in sizes:
        errs = []
        for f in range(n_splits):
            tr, te = fold != f, fold == f
            est = PorosityFNN(
                hidden=int(h), n_ensemble=1, calibration_fraction=0.0, random_state=seed, **params
            )
            est.fit(Xa[tr], ya[tr], feature_names=names)
            errs.append(rmse(est.portable().predict(Xa[te], validate=False, warn=False), ya[te]))
        curve.append(
            {
                "hidden": int(h),
                "rmse_mean": float(np.mean(errs)),
                "rmse_std": float(np.std(errs)),
                "rmse_folds": [float(e) for e in errs],
            }
        )
    return curve
