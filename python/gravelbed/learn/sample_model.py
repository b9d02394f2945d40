"""The sample-level surrogate (issue 12, "v2"): bulk porosity of a packing from its grain size distribution,
trained on the DEM campaign, with a split-conformal interval calibrated on held-out GSDs and an
applicability domain.

One packing is one row: the scale-free inputs of :mod:`gravelbed.learn.features` and the bulk interior
porosity of the packing. Replicate seeds of one GSD share a *group*; every split here keeps a group whole
(scikit-learn's ``GroupKFold``), so no score is ever measured on a GSD the model saw.

* **Members**: K one-hidden-layer logistic networks (scikit-learn ``MLPRegressor``, L-BFGS, L2 penalty
  ``alpha``, standardised inputs and target), differing by seed. The paper's network is ``hidden = 8``;
  a wider one is ``hidden = 32``. Both fit the portable model file of :mod:`gravelbed.learn.portable`
  (``format: gravelbed-fnn``), so the numpy/Rust evaluator and the Fortran/C export read them unchanged.
* **Interval**: the ensemble is refitted on each of ``cv`` grouped folds and predicts the held-out GSDs.
  A scale model σ(x) = exp(clip(a + w·x, s_min, s_max)) is fitted to those out-of-fold errors (ridge
  regression of log(|y − ŷ| + τ) on the standardised inputs, τ = 0.01 × the out-of-fold RMSE, the
  penalty chosen by the same grouped folds; the clip to the range of a + w·x over the training rows
  keeps an extrapolated input from shrinking its interval), and the half-width is q·σ(x), q the
  ⌈(n + 1)·level⌉-th smallest score |y − ŷ|/σ(x), both out of fold (σ from the scale model fitted
  without the row's fold): normalised split-conformal (Papadopoulos et al. 2008; Lei et al. 2018, "locally
  weighted"), cross-conformal form (Barber et al. 2021). The scale model replaces the member spread of
  earlier models, q·(spread + τ): on the design-v3 campaign the spread (median 0.12 × the RMSE) carried
  little of the error, so one multiplier over-covered the unimodal families and under-covered the
  bimodal mixtures. Its coverage on new GSDs is measured, not assumed (:mod:`gravelbed.learn.skill`).
* **Domain**: :class:`gravelbed.learn.domain.ApplicabilityDomain` fitted on the training rows.

scikit-learn is imported by fitting only; prediction is :class:`gravelbed.learn.portable.PortableModel`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .domain import ApplicabilityDomain
from .features import FEATURE_SETS, MASS_FRACTION_FEATURES
from .portable import error_scale

__all__ = ["SamplePorosityRegressor", "conformal_multiplier", "fit_error_scale", "grouped_folds"]

#: at least this many GSDs per fold of a grouped split
_MIN_GROUPS = 2
#: mass fraction by which a mass-fraction input (:data:`~gravelbed.learn.features.MASS_FRACTION_FEATURES`)
#: may pass its training range before the range test flags it
FRACTION_SLACK = 0.01
#: (also the smallest standardisation unit of a mass-fraction input in the domain's distance test)


def grouped_folds(groups: np.ndarray, n_splits: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """(train, test) index pairs of a grouped K-fold: groups shuffled by ``seed`` and dealt round-robin
    into ``n_splits`` folds, so no group is on both sides and fold sizes differ by at most one group."""
    groups = np.asarray(groups)
    uniq = np.unique(groups)
    if len(uniq) < n_splits * _MIN_GROUPS:
        raise ValueError(
            f"{len(uniq)} distinct grain size distributions: a {n_splits}-fold grouped split needs at least "
            f"{n_splits * _MIN_GROUPS}"
        )
    order = np.random.default_rng(seed).permutation(len(uniq))
    fold_of = {g: i % n_splits for i, g in zip(range(len(uniq)), uniq[order], strict=True)}
    f = np.array([fold_of[g] for g in groups])
    return [(np.flatnonzero(f != k), np.flatnonzero(f == k)) for k in range(n_splits)]


def conformal_multiplier(scores: np.ndarray, level: float) -> float:
    """Split-conformal quantile: the ⌈(n + 1)·level⌉-th smallest score (the largest when that exceeds n)."""
    s = np.sort(np.asarray(scores, dtype=np.float64))
    k = min(len(s), math.ceil((len(s) + 1) * level))
    return float(s[k - 1])


#: floor of the error-scale fit, log(|error| + τ), as a fraction of the out-of-fold RMSE: small enough not to
#: flatten the scale of the quietest rows (on design-v3, 0.01 gave the most even coverage across the GSD
#: families, 0.89-0.94 against 0.87-0.98 at 0.1; held out by GSD, cross-fitted)
SCALE_TAU_FRACTION = 0.01
#: ridge penalties the error-scale model chooses from (standardised inputs), by grouped cross-validation
SCALE_RIDGE_ALPHAS = (0.1, 1.0, 10.0, 100.0, 1000.0)


def fit_error_scale(
    X: np.ndarray, abs_err: np.ndarray, tau: float, folds: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[dict[str, Any], np.ndarray]:
    """The error-scale model of the interval: log(|error| + ``tau``) ≈ a + w·x by ridge regression on the
    standardised rows X (n, p), its penalty chosen from :data:`SCALE_RIDGE_ALPHAS` by the grouped ``folds``
    (squared error of the log target). Returns the model fitted on every row in raw-input form
    (``intercept`` a, ``weights`` w, ``min`` and ``max`` of a + w·x over X: the clip of
    :func:`~gravelbed.learn.portable.error_scale`, ``ridge_alpha``) and the out-of-fold σ of every row
    (each from the model fitted without its fold, clipped to that model's range), from which the
    conformal scores are taken, so that q is calibrated on scales that did not see the row's error."""
    from sklearn.linear_model import Ridge

    t = np.log(abs_err + tau)

    def fit(rows: np.ndarray, alpha: float) -> dict[str, Any]:
        Xr = X[rows]
        mu, sd = Xr.mean(axis=0), Xr.std(axis=0)
        sd = np.where(sd > 0, sd, 1.0)
        r = Ridge(alpha=alpha).fit((Xr - mu) / sd, t[rows])
        w = r.coef_ / sd
        a = float(r.intercept_ - np.dot(w, mu))
        fitted = a + Xr @ w
        return {"intercept": a, "weights": w.tolist(), "min": float(fitted.min()), "max": float(fitted.max())}

    def oof_log_scale(alpha: float) -> np.ndarray:
        out = np.empty(len(t))
        for tr, te in folds:
            out[te] = np.log(error_scale(fit(tr, alpha), X[te]))
        return out

    oof = {a: oof_log_scale(a) for a in SCALE_RIDGE_ALPHAS}
    best = min(SCALE_RIDGE_ALPHAS, key=lambda a: float(np.mean((oof[a] - t) ** 2)))
    return {**fit(np.arange(len(t)), best), "ridge_alpha": best}, np.exp(oof[best])


@dataclass
class _Fitted:
    W1: np.ndarray  # (K, p, h)
    b1: np.ndarray  # (K, h)
    W2: np.ndarray  # (K, h)
    b2: np.ndarray  # (K,)
    seeds: list[int] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)


class SamplePorosityRegressor:
    """Porosity from scale-free GSD inputs (scikit-learn conventions; ``fit`` returns ``self``).

    Parameters: ``feature_set`` (a key of :data:`~gravelbed.learn.features.FEATURE_SETS`, recorded; ``fit``
    takes the matching columns), ``hidden`` units, ``alpha`` (L2), ``n_ensemble`` members, ``level`` of the
    interval, ``cv`` grouped folds for its calibration (0: no interval), ``max_iter`` (L-BFGS),
    ``random_state``.
    """

    def __init__(
        self,
        feature_set: str = "percentiles",
        hidden: int = 8,
        alpha: float = 1e-1,
        n_ensemble: int = 5,
        level: float = 0.9,
        cv: int = 5,
        max_iter: int = 1000,
        random_state: int = 0,
    ):
        self.feature_set = feature_set
        self.hidden = hidden
        self.alpha = alpha
        self.n_ensemble = n_ensemble
        self.level = level
        self.cv = cv
        self.max_iter = max_iter
        self.random_state = random_state

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("feature_set", "hidden", "alpha", "n_ensemble", "level", "cv",
                                              "max_iter", "random_state")}  # fmt: skip

    def set_params(self, **params: Any) -> SamplePorosityRegressor:
        for k, v in params.items():
            if k not in self.get_params():
                raise ValueError(f"unknown parameter {k!r}")
            setattr(self, k, v)
        return self

    @property
    def features(self) -> list[str]:
        return list(FEATURE_SETS[self.feature_set])

    # -- fitting -----------------------------------------------------------------------------------
    def _fit_members(self, Z: np.ndarray, t: np.ndarray, seed0: int) -> _Fitted:
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor

        W1, b1, W2, b2, seeds, its = [], [], [], [], [], []
        for k in range(self.n_ensemble):
            seed = seed0 + 1000 * k
            net = MLPRegressor(
                hidden_layer_sizes=(self.hidden,),
                activation="logistic",
                solver="lbfgs",
                alpha=self.alpha,
                max_iter=self.max_iter,
                tol=1e-8,
                random_state=seed,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                net.fit(Z, t)
            W1.append(net.coefs_[0])
            b1.append(net.intercepts_[0])
            W2.append(net.coefs_[1][:, 0])
            b2.append(float(net.intercepts_[1][0]))
            seeds.append(seed)
            its.append(int(net.n_iter_))
        return _Fitted(np.array(W1), np.array(b1), np.array(W2), np.array(b2), seeds, its)

    def _forward(self, fit: _Fitted, X: np.ndarray, x_mean, x_scale, y_mean, y_scale) -> np.ndarray:
        from .evaluator import mlp_forward

        return mlp_forward(X, x_mean, x_scale, fit.W1, fit.b1, fit.W2, fit.b2, y_mean, y_scale)

    def _fit_core(self, X: np.ndarray, y: np.ndarray, seed0: int):
        x_mean = X.mean(axis=0)
        x_scale = X.std(axis=0)
        x_scale = np.where(x_scale > 0, x_scale, 1.0)
        y_mean = float(y.mean())
        y_scale = float(y.std()) or 1.0
        fit = self._fit_members((X - x_mean) / x_scale, (y - y_mean) / y_scale, seed0)
        return fit, x_mean, x_scale, y_mean, y_scale

    def fit(self, X, y, groups) -> SamplePorosityRegressor:
        """Fit on rows X (n, p) in :attr:`features` order, porosity y (n,), GSD ``groups`` (n,)."""
        t0 = time.perf_counter()
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        groups = np.asarray(groups)
        if X.ndim != 2 or X.shape[1] != len(self.features) or len(y) != len(X) or len(groups) != len(X):
            raise ValueError(
                f"X {X.shape}, y {y.shape}, groups {groups.shape}: need (n, {len(self.features)}), (n,), (n,)"
            )
        if not (np.isfinite(X).all() and np.isfinite(y).all()):
            raise ValueError("X and y must be finite")
        fit, xm, xs, ym, ys = self._fit_core(X, y, self.random_state)
        self.fitted_ = fit
        self.x_mean_, self.x_scale_, self.y_mean_, self.y_scale_ = xm, xs, ym, ys
        slack = np.array([FRACTION_SLACK if f in MASS_FRACTION_FEATURES else 0.0 for f in self.features])
        self.domain_ = ApplicabilityDomain.fit(X, groups, slack=slack, min_scale=slack)
        self.train_min_, self.train_max_ = X.min(axis=0), X.max(axis=0)
        self.n_rows_, self.n_groups_ = len(X), int(len(np.unique(groups)))
        self.interval_ = None
        self.oof_ = None
        if self.cv:
            oof_mean = np.empty(len(y))
            oof_std = np.empty(len(y))
            folds = grouped_folds(groups, self.cv, self.random_state)
            for k, (tr, te) in enumerate(folds):
                f, a, b, c, d = self._fit_core(X[tr], y[tr], self.random_state + 7919 * (k + 1))
                P = self._forward(f, X[te], a, b, c, d)
                oof_mean[te] = P.mean(axis=0)
                oof_std[te] = P.std(axis=0) if len(P) > 1 else 0.0
            rmse = float(np.sqrt(np.mean((oof_mean - y) ** 2)))
            scale, oof_sigma = fit_error_scale(X, np.abs(y - oof_mean), SCALE_TAU_FRACTION * rmse, folds)
            scores = np.abs(y - oof_mean) / oof_sigma
            q = conformal_multiplier(scores, self.level)
            self.interval_ = {
                "level": float(self.level),
                "multiplier": q,
                "tau": 0.0,
                "scale": scale,
                "method": f"normalised split-conformal on {self.cv}-fold grouped out-of-fold predictions "
                "(whole GSDs held out); half-width multiplier x exp(clip(intercept + weights . x, min, "
                "max)), the log-scale fitted by ridge regression on the out-of-fold errors, the scores from "
                "out-of-fold scales",
            }
            self.oof_ = {"mean": oof_mean, "std": oof_std, "rmse": rmse}
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    # -- prediction and export -----------------------------------------------------------------------
    def predict_members(self, X) -> np.ndarray:
        return self._forward(self.fitted_, np.asarray(X, dtype=np.float64), self.x_mean_, self.x_scale_,
                             self.y_mean_, self.y_scale_)  # fmt: skip

    def predict(self, X) -> np.ndarray:
        return self.predict_members(X).mean(axis=0)

    def to_doc(
        self, card: dict[str, Any] | None = None, metrics: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        """The portable model document (``gravelbed-fnn`` format, sample-level inputs, domain, card)."""
        from .portable import FORMAT, FORMAT_VERSION, HELD_OUT_GSDS, _gravelbed_version

        f = self.fitted_
        feats = self.features
        fractions = [c for c in feats if c.startswith("frac_psi")]
        doc: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "kind": "sample",
            "scope": HELD_OUT_GSDS,
            "input_schema": {
                "features": feats,
                "fraction_features": fractions,
                "fraction_sum_tolerance": 1e-3,
                "feature_set": self.feature_set,
                "units": {c: ("-" if c != "friction" else "Coulomb coefficient") for c in feats},
                "description": "scale-free descriptors of the sample's grain size distribution "
                "(gravelbed.learn.features; psi_dX = log2(DX/D50)) and the packing factors "
                "friction, vibrated (0/1)",
            },
            "scaler": {"mean": self.x_mean_.tolist(), "scale": self.x_scale_.tolist()},
            "target": {"mean": self.y_mean_, "scale": self.y_scale_, "name": "bulk interior porosity"},
            "members": [
                {
                    "W1": f.W1[k].tolist(),
                    "b1": f.b1[k].tolist(),
                    "W2": f.W2[k].tolist(),
                    "b2": float(f.b2[k]),
                    "seed": f.seeds[k],
                    "iterations": f.iterations[k],
                }
                for k in range(len(f.seeds))
            ],  # fmt: skip
            # the range the domain accepts (mass fractions with their slack); the observed one is in the card
            "training_range": {"min": self.domain_.lo.tolist(), "max": self.domain_.hi.tolist()},
            "domain": self.domain_.to_doc(),
            "training": {
                **self.get_params(),
                "activation": "logistic",
                "solver": "lbfgs",
                "rows": self.n_rows_,
                "gsds": self.n_groups_,
                "fit_time_s": self.fit_time_s_,
            },
            "gravelbed_version": _gravelbed_version(),
        }
        if self.interval_ is not None:
            doc["interval"] = dict(self.interval_)
        if metrics is not None:
            doc["metrics"] = metrics
        if card is not None:
            doc["model_card"] = card
        return doc
