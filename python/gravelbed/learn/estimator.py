"""The estimator that trains the portable model: :class:`PorosityFNN`, scikit-learn shaped.

An ensemble of the paper's FNN (Bui et al., sections 2.3–2.4: one hidden layer of logistic units, identity
output, Adam with lr 0.001, β1 0.9, β2 0.999, ε 1e-8, squared loss, a validation split for early
stopping), following scikit-learn's conventions (``fit`` returns ``self``, learned attributes end in
``_``, ``__init__`` only stores its arguments, ``get_params``/``set_params``) without inheriting from
it, so that predicting needs no scikit-learn: :meth:`PorosityFNN.portable` is the
:class:`~gravelbed.learn.portable.PortableModel` of its own :meth:`~PorosityFNN.to_dict`, and
:meth:`~PorosityFNN.save` writes the model JSON that :func:`gravelbed.learn.portable.load_model` reads.
Inputs and target are standardised; everything is seeded and reproducible. An ensemble of K networks
(different seeds, optional bootstrap) gives a prediction interval whose width is calibrated on held-out
calibration rows (split-conformal on the ensemble spread; :func:`_holdout` picks them, whole packings when
grouped).

scikit-learn is imported inside :meth:`PorosityFNN.fit` only.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import time
import warnings
from typing import Any

import numpy as np

from .evaluator import _normal_quantile
from .inputs import InputError, _as_matrix
from .portable import (
    _PORE_EPS,
    FORMAT,
    FORMAT_VERSION,
    FRACTION_SUM_TOL,
    PortableModel,
    _gravelbed_version,
    _write_json_atomic,
)

__all__ = ["PorosityFNN"]


class PorosityFNN:
    """Ensemble of the paper's FNN (1 hidden layer, logistic units, identity output, Adam).

    Parameters (stored unchanged by ``__init__``; scikit-learn conventions):
      hidden: hidden units (paper: 8).  n_ensemble: networks K (paper: 1).  bootstrap: resample
      the training rows per member.  learning_rate, beta_1, beta_2, epsilon: Adam (paper values).
      alpha: L2 penalty (the paper names none; 0).  batch_size: minibatch rows (paper: unstated; 32).
      max_iter: epochs.  validation_fraction, n_iter_no_change, tol: early stopping.
      interval_level: coverage the interval is calibrated to.  calibration_fraction: share of the
      training rows (grouped by packing when ``groups`` is given) held out to calibrate it;
      0 disables calibration (raw ±z·spread).  random_state: the seed of everything.
      target_scaling: standardise the porosity before training (predictions are transformed back).
    """

    def __init__(
        self,
        hidden: int = 8,
        n_ensemble: int = 1,
        bootstrap: bool = False,
        learning_rate: float = 0.001,
        beta_1: float = 0.9,
        beta_2: float = 0.999,
        epsilon: float = 1e-8,
        alpha: float = 0.0,
        batch_size: int | str = 32,
        max_iter: int = 2000,
        validation_fraction: float = 0.1,
        n_iter_no_change: int = 50,
        tol: float = 1e-6,
        interval_level: float = 0.9,
        calibration_fraction: float = 0.2,
        target_scaling: bool = True,
        random_state: int = 0,
    ):
        self.hidden = hidden
        self.n_ensemble = n_ensemble
        self.bootstrap = bootstrap
        self.learning_rate = learning_rate
        self.beta_1 = beta_1
        self.beta_2 = beta_2
        self.epsilon = epsilon
        self.alpha = alpha
        self.batch_size = batch_size
        self.max_iter = max_iter
        self.validation_fraction = validation_fraction
        self.n_iter_no_change = n_iter_no_change
        self.tol = tol
        self.interval_level = interval_level
        self.calibration_fraction = calibration_fraction
        self.target_scaling = target_scaling
        self.random_state = random_state

    # -- scikit-learn parameter protocol (no inheritance, so predicting needs no sklearn) -----
    _PARAMS = (
        "hidden",
        "n_ensemble",
        "bootstrap",
        "learning_rate",
        "beta_1",
        "beta_2",
        "epsilon",
        "alpha",
        "batch_size",
        "max_iter",
        "validation_fraction",
        "n_iter_no_change",
        "tol",
        "interval_level",
        "calibration_fraction",
        "target_scaling",
        "random_state",
    )

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self._PARAMS}

    def set_params(self, **params) -> PorosityFNN:
        for k, v in params.items():
            if k not in self._PARAMS:
                raise ValueError(f"invalid parameter {k!r} for PorosityFNN; valid: {list(self._PARAMS)}")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        defaults = PorosityFNN()
        changed = [
            f"{k}={getattr(self, k)!r}" for k in self._PARAMS if getattr(self, k) != getattr(defaults, k)
        ]
        return f"PorosityFNN({', '.join(changed)})"

    def _more_tags(self):  # old sklearn tag protocol
        return {"requires_y": True}

    # -- fitting -----------------------------------------------------------------------------
    def fit(self, X, y, *, feature_names=None, fraction_features=None, groups=None) -> PorosityFNN:
        """Fit on X (n, p) / DataFrame and porosity y (n,). ``fraction_features`` (default: every
        feature except ``location``) are checked to be ≥ 0 and sum to 1 at prediction time.
        ``groups`` (e.g. the packing id per row) makes the calibration hold-out whole packings."""
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor
        from sklearn.preprocessing import StandardScaler

        t0 = time.perf_counter()
        if hasattr(X, "columns"):
            names = [str(c) for c in X.columns]
            Xa = X.to_numpy(dtype=np.float64)
        else:
            Xa = np.asarray(X, dtype=np.float64)
            if Xa.ndim != 2:
                raise InputError(f"X must be 2-D (n, p), got shape {Xa.shape}")
            names = (
                list(feature_names) if feature_names is not None else [f"x{i}" for i in range(Xa.shape[1])]
            )
        ya = np.asarray(y, dtype=np.float64).ravel()
        if Xa.shape[0] != ya.shape[0]:
            raise InputError(f"X has {Xa.shape[0]} rows but y has {ya.shape[0]}")
        if len(names) != Xa.shape[1]:
            raise InputError(f"{len(names)} feature names for {Xa.shape[1]} columns")
        if not (np.all(np.isfinite(Xa)) and np.all(np.isfinite(ya))):
            raise InputError("training data contain NaN or inf")
        if int(self.n_ensemble) < 1 or int(self.hidden) < 1:
            raise ValueError("hidden and n_ensemble must be ≥ 1")
        if fraction_features is None:
            fraction_features = [f for f in names if f != "location"]
        unknown = [f for f in fraction_features if f not in names]
        if unknown:
            raise InputError(f"fraction_features {unknown} are not among the features {names}")

        rs = np.random.RandomState(self.random_state)
        n = Xa.shape[0]
        cal_idx = np.array([], dtype=int)
        if self.calibration_fraction and self.calibration_fraction > 0:
            cal_idx = _holdout(n, self.calibration_fraction, groups, rs)
            if cal_idx.size < 10:  # too few rows to calibrate: fall back to the normal quantile
                cal_idx = np.array([], dtype=int)
        fit_mask = np.ones(n, dtype=bool)
        fit_mask[cal_idx] = False
        Xf, yf = Xa[fit_mask], ya[fit_mask]

        self.scaler_ = StandardScaler().fit(Xf)
        if self.target_scaling:
            self.y_mean_ = float(yf.mean())
            self.y_scale_ = float(yf.std()) or 1.0
        else:
            self.y_mean_, self.y_scale_ = 0.0, 1.0
        Zf = self.scaler_.transform(Xf)
        tf = (yf - self.y_mean_) / self.y_scale_

        self.members_ = []
        self.member_seeds_ = []
        self.n_iter_ = []
        self.converged_ = []
        for _ in range(int(self.n_ensemble)):
            seed = int(rs.randint(0, 2**31 - 1))
            idx = np.arange(Zf.shape[0])
            if self.bootstrap:
                idx = np.random.RandomState(seed).randint(0, Zf.shape[0], Zf.shape[0])
            net = MLPRegressor(
                hidden_layer_sizes=(int(self.hidden),),
                activation="logistic",
                solver="adam",
                learning_rate_init=self.learning_rate,
                beta_1=self.beta_1,
                beta_2=self.beta_2,
                epsilon=self.epsilon,
                alpha=self.alpha,
                batch_size=self.batch_size,
                max_iter=int(self.max_iter),
                early_stopping=True,
                validation_fraction=self.validation_fraction,
                n_iter_no_change=int(self.n_iter_no_change),
                tol=self.tol,
                shuffle=True,
                random_state=seed,
            )
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ConvergenceWarning)
                net.fit(Zf[idx], tf[idx])
            self.converged_.append(not any(issubclass(w.category, ConvergenceWarning) for w in caught))
            self.members_.append(net)
            self.member_seeds_.append(seed)
            self.n_iter_.append(int(net.n_iter_))

        self.feature_names_in_ = np.asarray(names, dtype=object)
        self.n_features_in_ = len(names)
        self.fraction_features_ = list(fraction_features)
        self.train_min_ = Xf.min(axis=0)
        self.train_max_ = Xf.max(axis=0)
        self.n_train_ = int(Xf.shape[0])
        self.n_calibration_ = int(cal_idx.size)

        # interval: half-width = q · (spread + τ); q from the calibration rows (split-conformal)
        self._portable = None
        K = int(self.n_ensemble)
        if cal_idx.size:
            P = self._members_raw(Xa[cal_idx])
            resid = np.abs(ya[cal_idx] - P.mean(axis=0))
            spread = P.std(axis=0) if K > 1 else np.zeros(cal_idx.size)
            rms = math.sqrt(float(np.mean(resid**2))) or 1e-12
            # τ keeps the width positive where members agree; K = 1 gives a constant band
            tau = 0.1 * rms if K > 1 else rms
            s = resid / (spread + tau)
            m = s.size
            rank = min(m, int(math.ceil((m + 1) * self.interval_level)))
            self.interval_ = {
                "level": float(self.interval_level),
                "multiplier": float(np.sort(s)[rank - 1]),
                "tau": float(tau),
                "method": "split-conformal on ensemble spread",
                "n_calibration": int(m),
            }
            z = _normal_quantile(0.5 + self.interval_level / 2)
            self.interval_["raw_coverage_calibration"] = float(np.mean(resid <= z * spread)) if K > 1 else 0.0
            self.interval_["calibrated_coverage_calibration"] = float(
                np.mean(resid <= self.interval_["multiplier"] * (spread + tau))
            )
        else:
            z = _normal_quantile(0.5 + self.interval_level / 2)
            self.interval_ = {
                "level": float(self.interval_level),
                "multiplier": float(z),
                "tau": 0.0,
                "method": "uncalibrated ±z·spread",
                "n_calibration": 0,
            }
        self.fit_time_s_ = time.perf_counter() - t0
        return self

    def _check_fitted(self):
        if not hasattr(self, "members_"):
            raise RuntimeError("this PorosityFNN is not fitted yet; call fit first")

    def _members_raw(self, Xa: np.ndarray) -> np.ndarray:
        Z = self.scaler_.transform(np.asarray(Xa, dtype=np.float64))
        return np.stack([m.predict(Z) * self.y_scale_ + self.y_mean_ for m in self.members_])

    def predict_sklearn(self, X) -> np.ndarray:
        """Ensemble mean via scikit-learn's own ``predict`` (reference for the numpy evaluator)."""
        self._check_fitted()
        M = _as_matrix(X, list(self.feature_names_in_))
        return self._members_raw(M).mean(axis=0)

    # -- prediction through the portable evaluator ------------------------------------------
    def portable(self) -> PortableModel:
        self._check_fitted()
        if getattr(self, "_portable", None) is None:
            self._portable = PortableModel(self.to_dict())
        return self._portable

    def predict(self, X) -> np.ndarray:
        return self.portable().predict(X)

    def predict_interval(self, X, level: float | None = None):
        d = self.portable().predict_details(X, level=level)
        return d["porosity"], d["lower"], d["upper"]

    def score(self, X, y) -> float:
        """Coefficient of determination R² (scikit-learn's regressor convention)."""
        y = np.asarray(y, dtype=np.float64).ravel()
        p = self.predict(X)
        ss = float(((y - y.mean()) ** 2).sum())
        return 1.0 - float(((y - p) ** 2).sum()) / ss if ss > 0 else float("nan")

    # -- export ------------------------------------------------------------------------------
    def to_dict(self, metadata: dict[str, Any] | None = None) -> dict[str, Any]:
        self._check_fitted()
        meta = dict(getattr(self, "metadata_", {}) or {})
        if metadata:
            meta.update(metadata)
        feats = [str(f) for f in self.feature_names_in_]
        units = {f: ("m" if f == "location" else "1 (area fraction)") for f in feats}
        units.update(meta.pop("units", {}) or {})
        doc = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "gravelbed_version": _gravelbed_version(),
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "input_schema": {
                "features": feats,
                "fraction_features": list(self.fraction_features_),
                "fraction_sum_tolerance": FRACTION_SUM_TOL,
                "units": units,
                "class_edges_mm": meta.pop("class_edges_mm", None),
                "classification": meta.pop("classification", None),
            },
            "output": {"name": "porosity", "units": "1 (void fraction)", "clip": [_PORE_EPS, 1 - _PORE_EPS]},
            "architecture": {
                "layers": [len(feats), int(self.hidden), 1],
                "hidden_activation": "logistic",
                "output_activation": "identity",
                # the old path of learn.evaluator.mlp_forward: written into model files, kept byte-identical
                "evaluator": "see gravelbed.surrogate.mlp_forward",
            },
            "scaler": {"mean": self.scaler_.mean_.tolist(), "scale": self.scaler_.scale_.tolist()},
            "target": {"mean": self.y_mean_, "scale": self.y_scale_},
            "members": [
                {
                    "W1": m.coefs_[0].tolist(),
                    "b1": m.intercepts_[0].tolist(),
                    "W2": m.coefs_[1][:, 0].tolist(),
                    "b2": float(m.intercepts_[1][0]),
                    "seed": s,
                    "n_iter": int(m.n_iter_),
                    "best_validation_score": float(getattr(m, "best_validation_score_", float("nan")) or 0.0),
                }
                for m, s in zip(self.members_, self.member_seeds_, strict=True)
            ],
            "interval": self.interval_,
            "training_range": {"min": self.train_min_.tolist(), "max": self.train_max_.tolist()},
            "training": {
                "params": {k: v for k, v in self.get_params().items()},
                "n_train": self.n_train_,
                "n_calibration": self.n_calibration_,
                "fit_time_s": self.fit_time_s_,
                "converged": list(self.converged_),
                "sklearn_version": _sklearn_version(),
            },
        }
        doc.update(meta)
        return _jsonable(doc)

    def save(self, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> None:
        _write_json_atomic(path, self.to_dict(metadata))


def _sklearn_version() -> str:
    try:
        import sklearn

        return sklearn.__version__
    except Exception:  # pragma: no cover
        return "unknown"


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _holdout(n: int, frac: float, groups, rs: np.random.RandomState) -> np.ndarray:
    """Indices of a random hold-out of about ``frac`` of the rows (whole groups if given)."""
    if groups is not None:
        g = np.asarray(groups)
        uniq = np.unique(g)
        if uniq.size >= 3:
            k = max(1, int(round(frac * uniq.size)))
            chosen = rs.choice(uniq, size=k, replace=False)
            return np.flatnonzero(np.isin(g, chosen))
    k = int(round(frac * n))
    return np.sort(rs.choice(n, size=k, replace=False)) if k > 0 else np.array([], dtype=int)
