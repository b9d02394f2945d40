"""The portable porosity model: a saved JSON model loaded and evaluated with numpy alone.

Paper (Bui et al., sections 2.3–2.4 and 3.5): one hidden layer of 8 sigmoid units, a linear output
(porosity), inputs = the location of the plane and its grain-size class fractions. A model file holds
an ensemble of such networks (:class:`gravelbed.learn.estimator.PorosityFNN` writes it), the input and
target scalers, the training range and a calibrated prediction interval (see docs/surrogate.md).

* :class:`PortableModel` — the saved JSON model (``format`` :data:`FORMAT`, ``format_version``
  :data:`FORMAT_VERSION`) evaluated without scikit-learn: the folded network
  (:func:`~gravelbed.learn.evaluator.fold_network`) runs in the Rust evaluator of ``gravelbed._dem`` when
  the compiled extension has it, else in numpy (:mod:`gravelbed.learn.evaluator`; the numpy path stays the
  reference). :func:`~gravelbed.learn.evaluator.mlp_forward` is the whole evaluator (a few lines, easy to
  port to C/Fortran).
* A physical guard: porosity is clipped to (0, 1) (:class:`PhysicalBoundsWarning`) and inputs
  outside the training range raise :class:`OutOfTrainingRangeWarning`; the inputs are checked by
  :mod:`gravelbed.learn.inputs` (:class:`InputError`).
* :func:`predict_porosity` — the Python API (``gravelbed.predict_porosity``; ``gravelbed train``,
  ``evaluate`` and ``predict`` are in :mod:`gravelbed.cli.learn`).
* Two kinds of model file: per-plane (``kind`` absent or ``"plane"``: class fractions and a plane location,
  the paper's network, in-packing skill) and sample-level (``kind: "sample"``, the shipped default v2 of
  :mod:`gravelbed.learn.sample_model`: scale-free descriptors of a sample's grain size distribution plus
  friction and protocol, an interval calibrated on held-out GSDs, an applicability domain).
  :func:`load_shipped_model` reads the shipped one; :func:`sample_model_inputs` turns grain-size samples
  into its inputs.

Loading and predicting import numpy (and pydantic for the file's schema) only, never scikit-learn or
pandas (tests/test_layering.py keeps that). A fitted estimator is accepted wherever a model is through its
``portable()`` method (duck typing), so this module does not import the estimator.

Size (~760 lines, over the package's ~600, more than half of them :class:`PortableModel`, whose prediction
runs the input checks, the range test, the domain flag and the interval in one pass): one job, the model file
and its use. The loading, the shipped model and :func:`predict_porosity` are the model's own front (they
return or take a :class:`PortableModel`); moved to a module of their own they would import this one while
this path (``gravelbed.learn.portable.predict_porosity``, the documented one) re-exported them: a cycle.
The parts that are a job of their own already live beside it: :mod:`.evaluator` (the forward pass),
:mod:`.inputs` (the input matrix and its checks), :mod:`.schema` (the file's schema).
"""

from __future__ import annotations

import json
import os
import warnings
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..grains.classes import PAPER_CLASS_EDGES_MM  # re-exported: its home is gravelbed.grains.classes
from ..io.atomic import atomic_write_text
from .evaluator import (
    EVALUATORS,
    _normal_quantile,
    _resolve_precision,
    _rust_checked_forward,
    fold_network,
    folded_forward,
    mlp_forward,
    rust_evaluator,
)
from .features import FRICTION_RANGE
from .inputs import (
    InputError,
    _as_matrix,
    _check_values,
    _col_reduce,
    _is_sample,
    _raise_problem,
    check_factors,
    sample_model_inputs,
)
from .schema import ModelFileError, validate_model_doc

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "PAPER_CLASS_EDGES_MM",
    "InputError",
    "ModelFileError",
    "OutOfTrainingRangeWarning",
    "OutsideDomainWarning",
    "PhysicalBoundsWarning",
    "PortableModel",
    "error_scale",
    "mlp_forward",
    "fold_network",
    "folded_forward",
    "rust_evaluator",
    "EVALUATORS",
    "load_model",
    "shipped_model_path",
    "load_shipped_model",
    "FRICTION_RANGE",
    "check_factors",
    "sample_model_inputs",
    "default_location",
    "IN_PACKING",
    "HELD_OUT_GSDS",
    "HELD_OUT_PACKINGS",
    "skill_scope",
    "model_scope",
    "predict_porosity",
]

FORMAT = "gravelbed-fnn"
FORMAT_VERSION = 1
FRACTION_SUM_TOL = 1e-3
_PORE_EPS = 1e-6  # porosity is clipped into [eps, 1 - eps]

IN_PACKING = "in-packing"
"""Scope of the scores and the interval of a per-plane model whose test rows are planes of the packings it
was trained on (the paper's random split of planes): neighbouring planes are near-copies, so these figures
(the interval's coverage included) say how well the model interpolates inside a packing, not how it
predicts a new bed."""
HELD_OUT_PACKINGS = "held-out packings"
"""Scope of scores measured on whole packings the model never saw (``split="packing"``)."""
HELD_OUT_GSDS = "held-out GSDs"
"""Scope of a sample-level model's interval and scores: calibrated and measured on packings of grain size
distributions held out of training whole (grouped folds, :mod:`gravelbed.learn.sample_model`)."""


class OutOfTrainingRangeWarning(UserWarning):
    """Some inputs lie outside the range the surrogate was trained on (it only holds there)."""


class OutsideDomainWarning(UserWarning):
    """Inputs unlike the training GSDs (range or distance test of the model's applicability domain)."""


class PhysicalBoundsWarning(UserWarning):
    """The network produced a porosity outside (0, 1); it was clipped."""


def _gravelbed_version() -> str:
    try:
        from .._version import __version__

        return str(__version__)
    except Exception:  # pragma: no cover
        return "unknown"


class PortableModel:
    """A trained surrogate evaluated without scikit-learn (what ``load_model`` returns): the folded
    network in the Rust evaluator when ``gravelbed._dem`` has it, else numpy (``evaluator``,
    ``threads``, ``precision``: see :func:`folded_forward`).

    Attributes are plain numpy arrays and lists; ``meta`` keeps the rest of the JSON document
    (training metadata, metrics, dataset hash, versions).
    """

    def __init__(self, doc: dict[str, Any], source: str = "model"):
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            fmt = doc.get("format") if isinstance(doc, dict) else None
            raise ModelFileError(f"{source}: not a gravelbed surrogate model (format {fmt!r})")
        fv = doc.get("format_version")
        if isinstance(fv, int) and not isinstance(fv, bool) and fv > FORMAT_VERSION:
            raise ModelFileError(
                f"{source}: model format version {fv} is newer than this gravelbed "
                f"understands ({FORMAT_VERSION}); upgrade gravelbed"
            )
        validate_model_doc(doc, source)
        self.source = str(source)  # the file it was read from (named in error messages)
        schema = doc["input_schema"]
        self.features: list[str] = list(schema["features"])
        self.fraction_features: list[str] = list(schema.get("fraction_features", []))
        self.fraction_sum_tolerance: float = float(schema.get("fraction_sum_tolerance", FRACTION_SUM_TOL))
        self._fraction_idx = [self.features.index(f) for f in self.fraction_features]
        sc = doc["scaler"]
        self.x_mean = np.asarray(sc["mean"], dtype=np.float64)
        self.x_scale = np.asarray(sc["scale"], dtype=np.float64)
        tg = doc["target"]
        self.y_mean = float(tg["mean"])
        self.y_scale = float(tg["scale"])
        mem = doc["members"]
        self.W1 = np.asarray([m["W1"] for m in mem], dtype=np.float64)
        self.b1 = np.asarray([m["b1"] for m in mem], dtype=np.float64)
        self.W2 = np.asarray([m["W2"] for m in mem], dtype=np.float64)
        self.b2 = np.asarray([m["b2"] for m in mem], dtype=np.float64)
        rng = doc["training_range"]
        self.train_min = np.asarray(rng["min"], dtype=np.float64)
        self.train_max = np.asarray(rng["max"], dtype=np.float64)
        self.interval: dict[str, Any] = dict(doc.get("interval") or {})
        self.kind: str = str(doc.get("kind", "plane"))  # "plane": per-plane (in-packing); "sample": v2
        self.domain = None
        if doc.get("domain") is not None:
            from .domain import ApplicabilityDomain

            self.domain = ApplicabilityDomain.from_doc(doc["domain"])
        self.doc = doc
        # evaluator threads (None: all cores with Rust, one with numpy) and evaluator (None: the
        # module's DEFAULT_EVALUATOR; "numpy" forces the reference), see folded_forward
        self.threads: int | None = None
        self.evaluator: str | None = None
        # the Rust evaluator's arithmetic (None: the module's DEFAULT_PRECISION, "f32"; "f64" for
        # the double-precision kernels), see folded_forward
        self.precision: str | None = None
        A, c, B, d = fold_network(self.x_mean, self.x_scale, self.W1, self.b1, self.W2, self.b2,
                                  self.y_mean, self.y_scale)  # fmt: skip
        self._A, self._c, self._B, self._d = A, c, B, d
        K = self.W1.shape[0]
        self._Bmean = B.sum(axis=1, keepdims=True) / K  # ensemble mean as one network
        self._dmean = np.array([d.mean()])

    # -- I/O ---------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | os.PathLike) -> PortableModel:
        """Read and check a model file; every problem is a :class:`ModelFileError` naming the file.

        Parameters
        ----------
        path : str or os.PathLike
            A model JSON (``format`` :data:`FORMAT`).

        Returns
        -------
        PortableModel

        Raises
        ------
        ModelFileError
            If the file is missing or unreadable, not JSON, not a gravelbed model, of a newer format
            version, or fails the schema check.
        """
        try:
            with open(path, encoding="utf-8-sig") as fh:
                doc = json.load(fh)
        except FileNotFoundError:
            raise ModelFileError(f"{path}: no such model file") from None
        except OSError as exc:
            raise ModelFileError(f"{path}: cannot read the model file ({exc.strerror or exc})") from None
        except UnicodeDecodeError:
            raise ModelFileError(f"{path}: not a JSON model file (not UTF-8 text)") from None
        except json.JSONDecodeError as exc:
            raise ModelFileError(f"{path}: not a JSON model file ({exc})") from None
        except RecursionError:
            raise ModelFileError(f"{path}: not a model file (JSON nested too deeply)") from None
        return cls(doc, source=str(path))

    def save(self, path: str | os.PathLike) -> None:
        _write_json_atomic(path, self.doc)

    @property
    def meta(self) -> dict[str, Any]:
        return self.doc

    @property
    def n_members(self) -> int:
        return int(self.W1.shape[0])

    @property
    def hidden(self) -> int:
        return int(self.W1.shape[2])

    # -- prediction --------------------------------------------------------------------------
    def prepare(self, X, validate: bool = True) -> np.ndarray:
        """(n, p) float64 matrix of X in the model's feature order, checked if ``validate``."""
        return self._prepare(X, validate)[0]

    def _prepare(self, X, validate: bool):
        M = _as_matrix(X, self.features)
        stats = None
        if validate:
            tol = self.fraction_sum_tolerance
            stats = _check_values(M, self.features, self._fraction_idx, tol, self.evaluator, self.threads)
        return M, stats

    def _range_tol(self) -> np.ndarray:
        return 1e-9 + 1e-9 * np.abs(self.train_max - self.train_min)

    def out_of_range(self, M: np.ndarray, stats=None) -> np.ndarray:
        """Boolean mask of rows with any input outside the training range."""
        tol = self._range_tol()
        lo, hi = self.train_min - tol, self.train_max + tol
        cmin, cmax = stats if stats is not None else (_col_reduce(M, np.minimum), _col_reduce(M, np.maximum))
        if np.all(cmin >= lo) and np.all(cmax <= hi):  # fast path
            return np.zeros(M.shape[0], dtype=bool)
        return np.any((M < lo) | (M > hi), axis=1)

    def _warn_range(self, M: np.ndarray, stats=None) -> np.ndarray:
        if stats is None:
            stats = (_col_reduce(M, np.minimum), _col_reduce(M, np.maximum))
        oor = self.out_of_range(M, stats)
        self._range_warning(M.shape[0], int(oor.sum()), stats, stacklevel=4)
        return oor

    def _range_warning(self, n: int, n_out: int, stats, stacklevel: int) -> None:
        """:class:`OutOfTrainingRangeWarning` when ``n_out`` of the ``n`` rows lie outside the training
        range, naming the inputs whose column extremes ``stats`` pass it."""
        if n_out:
            tol = self._range_tol()
            lo = stats[0] < self.train_min - tol
            hi = stats[1] > self.train_max + tol
            out = [
                f"{f} {s_lo:.4g}..{s_hi:.4g} (trained on {t_lo:.4g}..{t_hi:.4g})"
                for f, a, b, s_lo, s_hi, t_lo, t_hi in zip(
                    self.features, lo, hi, stats[0], stats[1], self.train_min, self.train_max, strict=True
                )
                if a or b
            ]
            warnings.warn(
                f"{n_out} of {n} input rows lie outside the training range, in {'; '.join(out)}; "
                "the surrogate only holds inside it",
                OutOfTrainingRangeWarning,
                stacklevel=stacklevel,
            )

    def _checked_forward(self, X, B: np.ndarray, d: np.ndarray, warn: bool):
        """The network's outputs on checked inputs X in one pass of the Rust core
        (``gravelbed._dem.checked_forward``: per chunk of rows, while it is in cache, the input checks,
        with ``warn`` the training-range test and the domain flag, then the network), raising and warning
        exactly as :meth:`_prepare`, :meth:`_warn_range` and :meth:`_warn_domain` do one after the other
        (the same messages and counts, tested); None when the Rust evaluator is not picked, the extension
        lacks the call, or the domain test cannot run in Rust (the caller then takes the separate path).
        Returns the prepared inputs M, their column extremes ``(min, max)`` and the outputs (n, m). Warns
        only for :meth:`predict` (two levels of ``stacklevel``)."""
        fn = _rust_checked_forward(self.evaluator)
        if fn is None:
            return None
        index = None
        if warn and self.domain is not None:
            from .domain import _use_rust

            if self.domain.points.shape[1] != len(self.features) or not _use_rust(self.evaluator):
                return None
            index = self.domain._index
        M = _as_matrix(X, self.features)
        if M.shape[0] == 0:
            raise InputError("input has no rows")
        lo = hi = None
        if warn:
            rtol = self._range_tol()
            lo, hi = self.train_min - rtol, self.train_max + rtol
        tol = self.fraction_sum_tolerance
        problem, cmin, cmax, (n_oor, n_out, n_far), y = fn(
            M,
            self._A,
            self._c,
            B,
            d,
            self._fraction_idx,
            tol,
            lo,
            hi,
            index,
            threads=self.threads,
            precision=_resolve_precision(self.precision),
        )
        _raise_problem(problem, self.features, self._fraction_idx, tol)
        if warn:
            self._range_warning(M.shape[0], n_oor, (cmin, cmax), stacklevel=4)
            if self.domain is not None:
                self._outside_warning(M.shape[0], n_out, n_far, stacklevel=4)
        return M, (cmin, cmax), y

    def _forward(self, M: np.ndarray, B: np.ndarray, d: np.ndarray) -> np.ndarray:
        return folded_forward(
            M,
            self._A,
            self._c,
            B,
            d,
            threads=self.threads,
            evaluator=self.evaluator,
            precision=self.precision,
        )

    def predict_members(self, X, validate: bool = True) -> np.ndarray:
        """Raw (unclipped) predictions of every ensemble member, shape (K, n)."""
        fused = self._checked_forward(X, self._B, self._d, warn=False) if validate else None
        if fused is None:
            return self._forward(self.prepare(X, validate), self._B, self._d).T
        return fused[2].T

    def _clip(self, p: np.ndarray, warn: bool) -> tuple[np.ndarray, np.ndarray]:
        if p.size and _PORE_EPS <= p.min() and p.max() <= 1.0 - _PORE_EPS:  # fast path
            return p, np.zeros(p.shape, dtype=bool)
        clipped = (p < _PORE_EPS) | (p > 1.0 - _PORE_EPS)
        if clipped.any():
            if warn:
                warnings.warn(
                    f"{int(clipped.sum())} predictions fell outside (0, 1) and were clipped to "
                    f"[{_PORE_EPS:g}, {1 - _PORE_EPS:g}]",
                    PhysicalBoundsWarning,
                    stacklevel=3,
                )
            np.clip(p, _PORE_EPS, 1.0 - _PORE_EPS, out=p)
        return p, clipped

    def predict(self, X, validate: bool = True, warn: bool = True) -> np.ndarray:
        """Porosity (ensemble mean), clipped to (0, 1); warns outside the training range.

        Parameters
        ----------
        X : array_like, mapping or DataFrame
            Inputs in the model's feature order (``features``), (n, p) or one row (p,), or with the
            feature names as columns; fractions (−), ``location`` in m, D-ratios (−) as the model's
            features are defined.
        validate : bool
            Check shapes, finite values and fractions (:mod:`gravelbed.learn.inputs`).
        warn : bool
            Warn for rows outside the training range or domain and for clipped predictions.

        Returns
        -------
        numpy.ndarray
            (n,) porosity (void fraction, −).

        Raises
        ------
        InputError
            For a mis-shaped input, missing columns, non-finite values, negative fractions or fractions
            that do not sum to 1 (± the model's tolerance), when ``validate``.
        """
        fused = self._checked_forward(X, self._Bmean, self._dmean, warn) if validate else None
        if fused is None:  # the separate stages (numpy, or no fused call in the extension)
            M, stats = self._prepare(X, validate)
            if warn:
                self._warn_range(M, stats)
                self._warn_domain(M)
            y = self._forward(M, self._Bmean, self._dmean)
        else:
            y = fused[2]
        return self._clip(y[:, 0], warn)[0]

    def predict_details(self, X, level: float | None = None, validate: bool = True, warn: bool = True):
        """dict: porosity, lower, upper (interval at ``level``), std (ensemble spread),
        clipped and out_of_range (boolean masks per row).

        Parameters
        ----------
        X : array_like, mapping or DataFrame
            As :meth:`predict`.
        level : float, optional
            Interval level in (0, 1); default the calibrated one (see :meth:`interval_halfwidth`).
        validate, warn : bool
            As :meth:`predict`.

        Returns
        -------
        dict of str to numpy.ndarray
            Per row: ``porosity``, ``lower``, ``upper``, ``std`` (−); ``clipped``, ``out_of_range``,
            ``inside_domain`` (bool); ``domain_distance`` (standardised, NaN without a domain).

        Raises
        ------
        InputError
            As :meth:`predict`.
        ValueError
            If the model carries no prediction interval.
        """
        # the checks and the members' network in one Rust call where it applies (range and domain below)
        fused = self._checked_forward(X, self._B, self._d, warn=False) if validate else None
        if fused is None:
            M, stats = self._prepare(X, validate)
            P = None
        else:
            M, stats, y = fused
            P = y.T
        oor = self._warn_range(M, stats) if warn else self.out_of_range(M, stats)
        if P is None:
            P = self._forward(M, self._B, self._d).T
        mean = P.mean(axis=0)
        std = P.std(axis=0) if P.shape[0] > 1 else np.zeros_like(mean)
        dom = self.check_domain(M, warn=warn)
        half = self.interval_halfwidth(std, level, M, None if dom is None else dom["inside"])
        if dom is not None:
            half = half * dom["widen"]
        lower = np.clip(mean - half, 0.0, 1.0)
        upper = np.clip(mean + half, 0.0, 1.0)
        mean, clipped = self._clip(mean, warn)
        return {
            "porosity": mean,
            "lower": lower,
            "upper": upper,
            "std": std,
            "clipped": clipped,
            "out_of_range": oor,
            "inside_domain": ~oor if dom is None else dom["inside"],
            "domain_distance": np.full(len(mean), np.nan) if dom is None else dom["distance"],
        }

    def check_domain(self, M: np.ndarray, warn: bool = False) -> dict[str, np.ndarray] | None:
        """The applicability-domain test of :class:`gravelbed.learn.domain.ApplicabilityDomain` on
        prepared inputs M (None for a model without a domain); warns :class:`OutsideDomainWarning`.

        Parameters
        ----------
        M : numpy.ndarray
            (n, p) inputs in the model's feature order (:meth:`prepare`).
        warn : bool
            Warn :class:`OutsideDomainWarning` for rows outside the domain.

        Returns
        -------
        dict of str to numpy.ndarray or None
            Per row ``inside`` and ``in_range`` (bool), ``distance`` to the nearest training GSD
            (standardised) and ``widen`` (the interval's factor, ≥ 1); None for a model without a domain.
        """
        if self.domain is None:
            return None
        dom = self.domain.check(M, evaluator=self.evaluator, threads=self.threads)
        if warn:
            self._warn_outside(M, dom)
        return dom

    def _warn_domain(self, M: np.ndarray) -> None:
        """:class:`OutsideDomainWarning` for rows of prepared inputs M outside the domain, from the
        flag-only test (:meth:`ApplicabilityDomain.flags`: the same flags, no distances; what
        :meth:`predict` needs)."""
        if self.domain is not None:
            self._warn_outside(M, self.domain.flags(M, evaluator=self.evaluator, threads=self.threads))

    def _warn_outside(self, M: np.ndarray, dom: dict[str, np.ndarray]) -> None:
        n_out = int((~dom["inside"]).sum())
        self._outside_warning(M.shape[0], n_out, int((~dom["in_range"]).sum()) if n_out else 0, stacklevel=5)

    def _outside_warning(self, n: int, n_out: int, n_far: int, stacklevel: int) -> None:
        """:class:`OutsideDomainWarning` when ``n_out`` of the ``n`` rows lie outside the domain, ``n_far``
        of them outside its input range."""
        if n_out:
            warnings.warn(
                f"{n_out} of {n} input rows lie outside the model's training domain "
                f"({n_far} outside the input range, the others farther than "
                f"{self.domain.threshold:.3g} (standardised) from every training GSD); their porosity "
                f"is an extrapolation and their interval is widened by distance / threshold",
                OutsideDomainWarning,
                stacklevel=stacklevel,
            )

    def interval_halfwidth(
        self,
        std: np.ndarray,
        level: float | None = None,
        X: np.ndarray | None = None,
        inside: np.ndarray | None = None,
    ) -> np.ndarray:
        """Half-width of the calibrated interval: q·σ(x) with the model's error-scale model
        (:func:`error_scale` of the prepared inputs ``X``, needed then; for rows where ``inside`` is
        False, outside the applicability domain, the largest scale of the training rows: a linear
        scale model extrapolated could shrink an interval exactly where the network is least sure),
        else q·(std + τ) with the ensemble spread ``std``; ``level`` other than the calibrated one
        rescales q by the ratio of normal quantiles (an approximation, documented)."""
        if not self.interval:
            raise ValueError("this model carries no prediction interval")
        check_interval_level(level)
        q = float(self.interval["multiplier"])
        tau = float(self.interval["tau"])
        lv = float(self.interval["level"])
        if level is not None and abs(level - lv) > 1e-12:
            q *= _normal_quantile(0.5 + level / 2) / _normal_quantile(0.5 + lv / 2)
        scale = self.interval.get("scale")
        if scale is None:
            return q * (std + tau)
        if X is None:
            raise ValueError("this model's interval depends on the inputs: pass the prepared rows X")
        sigma = error_scale(scale, X)
        if inside is not None:
            sigma = np.where(inside, sigma, np.exp(float(scale["max"])))
        return q * (sigma + tau)


def check_interval_level(level: float | None, name: str = "level") -> float | None:
    """``level`` (None: the model's calibrated one), refused unless strictly between 0 and 1: 0 gave a
    zero-width interval and NaN the calibrated level, both silently. ``name`` is what the message calls it
    (the argument, or the CLI's ``--level``, which checks it before any file is read)."""
    if level is not None and not 0.0 < level < 1.0:
        raise ValueError(f"{name} = {level:g}: an interval level must be in (0, 1), e.g. 0.9")
    return level


def error_scale(scale: dict[str, Any], X: np.ndarray) -> np.ndarray:
    """σ(x) = exp(clip(a + w·x, min, max)) per row of X (n, p), the interval's scale (> 0)."""
    w = np.asarray(scale["weights"], dtype=np.float64)
    t = float(scale["intercept"]) + np.asarray(X, dtype=np.float64) @ w
    return np.exp(np.clip(t, float(scale["min"]), float(scale["max"])))


def _write_json_atomic(path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def load_model(path: str | os.PathLike) -> PortableModel:
    """Load a model JSON written by :meth:`gravelbed.learn.estimator.PorosityFNN.save` (numpy only, no
    scikit-learn).

    Parameters
    ----------
    path : str or os.PathLike
        The model JSON.

    Returns
    -------
    PortableModel

    Raises
    ------
    ModelFileError
        As :meth:`PortableModel.load`.
    """
    return PortableModel.load(path)


#: file name of the shipped sample-level model in the package data (``gravelbed/data/models/``)
SHIPPED_MODEL = "porosity-sample-v2.json"


def shipped_model_path() -> Path:
    """Path of the shipped sample-level model (package data ``gravelbed/data/models/``), the default of
    ``gravelbed porosity``, ``predict``, ``model-input``, ``export``, ``report`` and the Python API.

    Its one home: the training of the shipped model (:mod:`gravelbed.learn.campaign_training`) re-exports
    it, so that the numpy-only model does not import the training module."""
    return Path(str(resources.files("gravelbed") / "data" / "models" / SHIPPED_MODEL))


def load_shipped_model() -> PortableModel:
    """The shipped sample-level model (:func:`shipped_model_path`); a missing or damaged file is a
    :class:`ModelFileError` that says so."""
    p = shipped_model_path()
    if not os.path.isfile(p):
        raise ModelFileError(
            f"{p}: the shipped porosity model is missing from this installation; reinstall gravelbed, or "
            "give a model file (--model) or use the formulas alone (--no-model)"
        )
    return PortableModel.load(p)


def _portable_of(model):
    """``model.portable()`` for a fitted estimator (anything with a ``portable`` method, such as
    :class:`gravelbed.learn.estimator.PorosityFNN`), else ``model`` itself. Duck typing rather than an
    ``isinstance`` check keeps this numpy-only module free of the estimator (no import cycle)."""
    portable = getattr(model, "portable", None)
    return portable() if callable(portable) else model


def default_location(model) -> float:
    """The plane location l (m) fed to a model that takes one when the caller gives none: the middle of the
    model's training range of ``location``, an interior plane (away from the floor, the walls and the
    surface, where the packing is bulk-like), since a bulk sample has no plane.

    The one home of this default: :func:`predict_porosity`, ``gravelbed porosity``, ``predict``,
    ``model-input`` and the generated Fortran/C (``GRAVELBED_DEFAULT_LOCATION``, unless ``export
    --default-location`` sets another value) all call it. ``model``: a :class:`PortableModel` or a fitted
    :class:`PorosityFNN`; a model without a ``location`` input has no default (``ValueError``)."""
    model = _portable_of(model)
    if "location" not in model.features:
        raise ValueError(f"{getattr(model, 'source', 'model')}: the model takes no location input")
    i = model.features.index("location")
    return 0.5 * float(model.train_min[i] + model.train_max[i])


def skill_scope(split: str | None) -> str:
    """Scope of the test scores of a model trained with ``split``: :data:`HELD_OUT_PACKINGS` for a split by
    packing, else :data:`IN_PACKING` (the paper's split, a random split of planes, or none recorded)."""
    return HELD_OUT_PACKINGS if split == "packing" else IN_PACKING


def model_scope(model) -> str:
    """Scope of a model's interval and scores: the ``scope`` its file records, else derived from its
    ``split`` (:func:`skill_scope`); a model that records neither (hand-made, older files) counts as
    :data:`IN_PACKING`, since nothing says it was measured on new beds. A sample-level model
    (``kind: "sample"``) is :data:`HELD_OUT_GSDS`. A recorded scope is taken only if it is one of these
    three: the text is printed beside every interval, and a model file from elsewhere could put anything
    there (a newline, terminal escapes)."""
    doc = model.doc if hasattr(model, "doc") else dict(getattr(model, "metadata_", {}) or {})
    scope = doc.get("scope")
    if scope in (IN_PACKING, HELD_OUT_PACKINGS, HELD_OUT_GSDS):
        return scope
    if doc.get("kind") == "sample":  # interval calibrated on grouped (whole-GSD) out-of-fold predictions
        return HELD_OUT_GSDS
    return skill_scope(doc.get("split"))


def predict_porosity(
    model,
    X,
    *,
    interval: bool = False,
    level: float | None = None,
    validate: bool = True,
    location: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
):
    """Porosity from grain-size inputs with a trained surrogate.

    ``model``: a path to a model JSON, a :class:`PortableModel`, a fitted :class:`PorosityFNN`, or None
    for the shipped sample-level model (:func:`load_shipped_model`).

    ``X`` for a **sample-level** model (``model.kind == "sample"``, the shipped default): a
    :class:`~gravelbed.grains.sample.GrainSizeSample` (or a list of them; any absolute size), or a mapping /
    DataFrame of its features (:func:`gravelbed.learn.features.features_from_sample` gives them all);
    ``friction`` (default 0.35) and ``protocol`` ("poured" | "vibrated") fill the packing factors a
    mapping lacks (:func:`sample_model_inputs`). With ``interval=True`` the interval is widened outside the
    model's training domain (:meth:`PortableModel.predict_details` also says ``inside_domain`` and
    ``domain_distance``; an :class:`OutsideDomainWarning` is raised for such rows).

    ``X`` for a **per-plane** model: an (n, p) array in the model's feature order (``model.features``),
    one row (p,), or a DataFrame / mapping with the feature names as columns (extra columns are ignored).
    A mapping without a ``location`` column, for a model that takes one, gets ``location`` (m) or, by
    default, the middle of the model's training range — the default of ``gravelbed predict``,
    ``porosity``, ``model-input`` and the Fortran/C export.

    Parameters
    ----------
    model : str, os.PathLike, PortableModel, PorosityFNN or None
        The model (see above); None: the shipped sample-level model.
    X : GrainSizeSample, list of them, array_like, mapping or DataFrame
        The inputs (see above); sample diameters in mm, fractions (−), ``location`` in m.
    interval : bool
        Also return the prediction interval.
    level : float, optional
        Interval level in (0, 1); default the model's calibrated level.
    validate : bool
        Check the inputs (shape, finite values, fractions).
    location : float, optional
        Plane location (m) for a per-plane model given a mapping without ``location``.
    friction : float, optional
        Grain friction coefficient (−) of a sample-level model's packing (default 0.35).
    protocol : {"poured", "vibrated"}, optional
        Packing protocol of a sample-level model (default poured).

    Returns
    -------
    numpy.ndarray or tuple of numpy.ndarray
        (n,) porosity (void fraction, −), or with ``interval=True`` a tuple (porosity, lower, upper).

    Raises
    ------
    InputError
        For a mis-shaped input, missing columns, non-finite values, negative fractions or fractions
        that do not sum to 1 (± the model's tolerance), or an input of the other kind of model
        (``location`` for a sample-level one, ``friction``/``protocol`` or a sample for a per-plane one).
    ModelFileError
        If ``model`` is a path that is not a readable model file, or the shipped model is missing.
    TypeError
        If ``model`` is none of the kinds above.
    """
    if model is None:
        model = load_shipped_model()
    elif isinstance(model, (str, os.PathLike)):
        model = load_model(model)
    else:
        model = _portable_of(model)
    if not isinstance(model, PortableModel):
        raise TypeError(f"model must be a path, PortableModel or PorosityFNN, not {type(model).__name__}")
    if model.kind == "sample":
        if location is not None:
            raise InputError("location is an input of a per-plane model; a sample-level model takes none")
        X = sample_model_inputs(model, X, friction, protocol)
    else:
        if friction is not None or protocol is not None:
            raise InputError(
                f"friction and protocol are inputs of a sample-level model; {model.source} is per-plane"
            )
        if _is_sample(X) or (isinstance(X, (list, tuple)) and X and all(_is_sample(x) for x in X)):
            raise InputError(
                f"{model.source} is a per-plane model: it takes class fractions (and a location), not a "
                "grain-size sample (gravelbed.porosity_from_sieve maps a sample onto its classes)"
            )
        keys = list(X.keys()) if hasattr(X, "keys") else None
        if "location" in model.features and keys is not None and "location" not in keys and keys:
            n = len(np.atleast_1d(np.asarray(X[keys[0]])))
            loc = default_location(model) if location is None else float(location)
            X = {**{k: X[k] for k in keys}, "location": np.full(n, loc)}
        elif location is not None:
            raise InputError(
                "location is for a mapping input without a 'location' column, of a model that takes it"
            )
    if interval:
        d = model.predict_details(X, level=level, validate=validate)
        return d["porosity"], d["lower"], d["upper"]
    return model.predict(X, validate=validate)
