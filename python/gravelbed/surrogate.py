"""Porosity surrogate: the paper's feed-forward network (FNN), portable models, fast prediction.

Paper (Bui et al., sections 2.3–2.4 and 3.5): one hidden layer of 8 sigmoid units, a linear output
(porosity), inputs = the location of the plane and its grain-size class fractions, Adam
(lr 0.001, β1 0.9, β2 0.999, ε 1e-8), squared loss, a validation split for early stopping.

What this module adds (see docs/surrogate.md):

* :class:`PorosityFNN` — a scikit-learn-convention estimator (``fit`` returns ``self``, learned
  attributes end in ``_``, ``__init__`` only stores its arguments, ``get_params``/``set_params``)
  wrapping ``MLPRegressor``; inputs standardised, target standardised, seeded and reproducible.
  An ensemble of K networks (different seeds, optional bootstrap) gives a prediction interval whose
  width is calibrated on held-out calibration rows (split-conformal on the ensemble spread).
* A physical guard: porosity is clipped to (0, 1) (:class:`PhysicalBoundsWarning`) and inputs
  outside the training range raise :class:`OutOfTrainingRangeWarning`.
* :class:`PortableModel` — the saved JSON model evaluated without scikit-learn: the folded network
  (:func:`fold_network`) runs in the Rust evaluator of ``gravelbed._dem`` when the compiled
  extension has it, else in numpy (:func:`folded_forward`; the numpy path stays the reference).
  scikit-learn (and pandas) are imported only inside the functions that train; loading and
  predicting never import them. :func:`mlp_forward` is the whole evaluator (a few lines, easy to
  port to C/Fortran).
* :func:`predict_porosity` — the Python API (``gravelbed train``, ``evaluate`` and ``predict`` are in
  :mod:`gravelbed.cli.learn`).
* Two kinds of model file: per-plane (``kind`` absent or ``"plane"``: class fractions and a plane location,
  the paper's network, in-packing skill) and sample-level (``kind: "sample"``, the shipped default v2 of
  :mod:`gravelbed.learn.sample_model`: scale-free descriptors of a sample's grain size distribution plus
  friction and protocol, an interval calibrated on held-out GSDs, an applicability domain).
  :func:`load_shipped_model` reads the shipped one; :func:`sample_model_inputs` turns grain-size samples
  into its inputs.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import time
import warnings
from typing import Any

import numpy as np

from .grains.classes import PAPER_CLASS_EDGES_MM  # re-exported: its home is gravelbed.grains.classes
from .io.atomic import atomic_write_text
from .io.hashing import file_sha256  # re-exported: its home is gravelbed.io.hashing
from .learn.features import FRICTION_RANGE
from .learn.schema import ModelFileError, validate_model_doc

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "PAPER_CLASS_EDGES_MM",
    "InputError",
    "ModelFileError",
    "OutOfTrainingRangeWarning",
    "OutsideDomainWarning",
    "PhysicalBoundsWarning",
    "PorosityFNN",
    "PortableModel",
    "mlp_forward",
    "fold_network",
    "folded_forward",
    "rust_evaluator",
    "EVALUATORS",
    "DEFAULT_EVALUATOR",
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
    "HELD_OUT_GSDS",
    "skill_scope",
    "model_scope",
    "predict_porosity",
    "file_sha256",
    "read_dataset",
    "dataset_features",
    "split_indices",
    "cv_hidden_sizes",
    "train_dataset",
    "evaluate_model",
    "toy_dataset",
    "export_onnx",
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


class InputError(ValueError):
    """Input to a surrogate has the wrong shape, names or values (the message says which)."""


class OutOfTrainingRangeWarning(UserWarning):
    """Some inputs lie outside the range the surrogate was trained on (it only holds there)."""


class OutsideDomainWarning(UserWarning):
    """Inputs unlike the training GSDs (range or distance test of the model's applicability domain)."""


class PhysicalBoundsWarning(UserWarning):
    """The network produced a porosity outside (0, 1); it was clipped."""


def _gravelbed_version() -> str:
    try:
        from ._version import __version__

        return str(__version__)
    except Exception:  # pragma: no cover
        return "unknown"


# --------------------------------------------------------------------------------------------
# numpy-only evaluator
# --------------------------------------------------------------------------------------------


def _sigmoid_inplace(h: np.ndarray) -> np.ndarray:
    # logistic(z) = 0.5 * (1 + tanh(z / 2)): one transcendental, no overflow for large |z|
    h *= 0.5
    np.tanh(h, out=h)
    h *= 0.5
    h += 0.5
    return h


def mlp_forward(
    X: np.ndarray,
    x_mean: np.ndarray,
    x_scale: np.ndarray,
    W1: np.ndarray,
    b1: np.ndarray,
    W2: np.ndarray,
    b2: np.ndarray,
    y_mean: float,
    y_scale: float,
    chunk: int = 16384,
) -> np.ndarray:
    """Evaluate K one-hidden-layer logistic networks on raw inputs; returns (K, n) float64.

    z = (x − x_mean) / x_scale;  h = logistic(z·W1[k] + b1[k]);  y = (h·W2[k] + b2[k])·y_scale + y_mean.
    Shapes: X (n, p), W1 (K, p, h), b1 (K, h), W2 (K, h), b2 (K,). Rows are processed in chunks
    so the hidden activations stay in cache (≈2× faster than one big array).
    """
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[0]
    K = W1.shape[0]
    out = np.empty((K, n), dtype=np.float64)
    for s in range(0, n, chunk):
        z = X[s : s + chunk] - x_mean
        z /= x_scale
        for k in range(K):
            h = z @ W1[k]
            h += b1[k]
            _sigmoid_inplace(h)
            o = h @ W2[k]
            o += b2[k]
            o *= y_scale
            o += y_mean
            out[k, s : s + chunk] = o
    return out


def fold_network(x_mean, x_scale, W1, b1, W2, b2, y_mean, y_scale):
    """Fold the scalers and the logistic's affine part into the weights (exact algebra).

    logistic(u) = ½ + ½·tanh(u/2), so with u = ((x − μ)/s)·W1 + b1 every member becomes
    y = tanh(x·A + c)·B + d. Returns A (p, K·h), c (K·h,), B (K·h, K) block-diagonal, d (K,).
    Rounding differs from :func:`mlp_forward` by a few ulp only (tested to 1e-12 vs scikit-learn)."""
    K, p, h = W1.shape
    A = np.empty((p, K * h))
    c = np.empty(K * h)
    B = np.zeros((K * h, K))
    d = np.empty(K)
    for k in range(K):
        sl = slice(k * h, (k + 1) * h)
        A[:, sl] = 0.5 * W1[k] / x_scale[:, None]
        c[sl] = 0.5 * (b1[k] - (x_mean / x_scale) @ W1[k])
        B[sl, k] = 0.5 * y_scale * W2[k]
        d[k] = y_scale * (b2[k] + 0.5 * W2[k].sum()) + y_mean
    return A, c, B, d


#: Evaluators of :func:`folded_forward`: ``"rust"`` is ``gravelbed._dem.folded_forward``
#: (crates/surrogate: vectorised tanh, max error 2.2e-16 against libm, bit-identical for any thread
#: count); ``"numpy"`` is the numpy reference below; ``"auto"`` takes the Rust one when the compiled
#: extension has it, else numpy.
EVALUATORS = ("auto", "rust", "numpy")
#: The evaluator used when ``folded_forward(..., evaluator=None)`` (and so by
#: :class:`PortableModel` unless its ``evaluator`` attribute is set); tests set it to ``"numpy"``
#: to force the reference.
DEFAULT_EVALUATOR = "auto"
_RUST_UNSET = object()
_rust_forward: Any = _RUST_UNSET


def rust_evaluator():
    """``gravelbed._dem.folded_forward``, or None when the compiled extension is missing or predates
    it (looked up once). Importing it loads numpy only, so prediction stays free of scikit-learn,
    pandas and scipy."""
    global _rust_forward
    if _rust_forward is _RUST_UNSET:
        try:
            from . import _dem
        except ImportError:
            _rust_forward = None
        else:
            _rust_forward = getattr(_dem, "folded_forward", None)
    return _rust_forward


def _resolve_evaluator(evaluator: str | None):
    """The Rust function for ``evaluator`` (None → :data:`DEFAULT_EVALUATOR`), or None for numpy."""
    name = DEFAULT_EVALUATOR if evaluator is None else evaluator
    if name not in EVALUATORS:
        raise ValueError(f"evaluator must be one of {EVALUATORS}, got {name!r}")
    if name == "numpy":
        return None
    fn = rust_evaluator()
    if fn is None and name == "rust":
        raise RuntimeError(
            "evaluator='rust' needs gravelbed._dem with folded_forward (build the extension: maturin)"
        )
    return fn


def folded_forward(
    X, A, c, B, d, chunk: int = 8192, threads: int | None = None, evaluator: str | None = None
) -> np.ndarray:
    """y = tanh(X·A + c)·B + d, shape (n, m): B (K·h, m) gives m = K members, or m = 1 with B
    averaged over members for the ensemble mean.

    ``evaluator`` (None → :data:`DEFAULT_EVALUATOR`, see :data:`EVALUATORS`) picks the Rust
    evaluator (≈5–10× faster than numpy here, independent of how numpy vectorises ``tanh``) or the
    numpy reference; both agree to ~1e-15. ``threads``: worker threads, None = all cores for Rust
    (its result is bit-identical for any count), one for numpy, whose row ``chunk``s (rows per
    step, for cache) otherwise run in a thread pool (numpy releases the GIL in matmul and tanh)."""
    X = np.asarray(X, dtype=np.float64)
    fn = _resolve_evaluator(evaluator)
    if fn is not None:
        return fn(X, A, c, B, d, threads=threads)
    return _folded_forward_numpy(X, A, c, B, d, chunk, 1 if threads is None else threads)


def _folded_forward_numpy(X: np.ndarray, A, c, B, d, chunk: int, threads: int) -> np.ndarray:
    """The numpy reference of :func:`folded_forward`: matmul, ``np.tanh``, matmul, in row chunks."""
    n = X.shape[0]
    out = np.empty((n, B.shape[1]), dtype=np.float64)

    def run(s: int) -> None:
        t = X[s : s + chunk] @ A
        t += c
        np.tanh(t, out=t)
        o = out[s : s + chunk]
        np.matmul(t, B, out=o)
        o += d

    starts = range(0, n, chunk)
    if threads > 1 and n > 2 * chunk:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, starts))
    else:
        for s0 in starts:
            run(s0)
    return out


def _normal_quantile(p: float) -> float:
    """Φ⁻¹(p) without scipy (Acklam's rational approximation, |error| < 1.2e-9)."""
    a = (
        -39.69683028665376,
        220.9460984245205,
        -275.9285104469687,
        138.3577518672690,
        -30.66479806614716,
        2.506628277459239,
    )
    b = (-54.47609879822406, 161.5858368580409, -155.6989798598866, 66.80131188771972, -13.28068155288572)
    c = (
        -0.007784894002430293,
        -0.3223964580411365,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    )
    d = (0.007784695709041462, 0.3224671290700398, 2.445134137142996, 3.754408661907416)
    if not 0.0 < p < 1.0:
        raise ValueError("quantile level must be in (0, 1)")
    lo = 0.02425
    if p < lo:
        q = math.sqrt(-2 * math.log(p))
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / (
            (((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1
        )
    if p > 1 - lo:
        return -_normal_quantile(1 - p)
    q = p - 0.5
    r = q * q
    return ((((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q) / (
        ((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1
    )


def _as_matrix(X, features: list[str]) -> np.ndarray:
    """(n, p) float64 matrix in the model's feature order from an array or a DataFrame."""
    p = len(features)
    if hasattr(X, "columns"):  # pandas DataFrame (not imported here)
        missing = [f for f in features if f not in X.columns]
        if missing:
            raise InputError(
                f"DataFrame lacks the model's input column(s) {missing}; it needs {features} "
                f"(has {list(X.columns)})"
            )
        try:
            M = X[features].to_numpy(dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"non-numeric value in the input columns {features}: {exc}") from None
    elif isinstance(X, dict):
        missing = [f for f in features if f not in X]
        if missing:
            raise InputError(f"input mapping lacks {missing}; it needs {features}")
        M = np.column_stack([np.asarray(X[f], dtype=np.float64).ravel() for f in features])
    else:
        try:
            M = np.asarray(X, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"input is not a numeric array: {exc}") from None
        if M.ndim == 1:
            if M.shape[0] != p:
                raise InputError(f"a single input row must have {p} values {features}, got {M.shape[0]}")
            M = M.reshape(1, p)
        elif M.ndim != 2:
            raise InputError(f"input must be (n, {p}) or ({p},), got an array of shape {M.shape}")
        if M.shape[1] != p:
            raise InputError(
                f"input has {M.shape[1]} columns but the model takes {p}: {features} "
                f"(an array must be (n, {p}) in that order; or pass a DataFrame with these names)"
            )
    return M


def _col_reduce(M: np.ndarray, ufunc) -> np.ndarray:
    """Column-wise min/max of a C-ordered (n, p) array, fast for small p (numpy's axis-0
    reduction of a narrow array is ~10× slower than reducing a wide reshaped view)."""
    n, p = M.shape
    w = 512
    if n < 4 * w or not M.flags.c_contiguous:
        return ufunc.reduce(M, axis=0)
    k = (n // w) * w
    head = ufunc.reduce(M[:k].reshape(-1, w * p), axis=0).reshape(w, p)
    r = ufunc.reduce(head, axis=0)
    if k < n:
        r = ufunc(r, ufunc.reduce(M[k:], axis=0))
    return r


def _check_values(M: np.ndarray, features: list[str], fraction_idx: list[int], tol: float):
    """Raise InputError for non-finite values, negative fractions or fraction sums ≠ 1 ± tol.
    Fast path: a few whole-array reductions; the offending row is located only on failure.
    Returns the column minima and maxima (reused by the training-range check)."""
    if M.shape[0] == 0:
        raise InputError("input has no rows")
    cmin, cmax = _col_reduce(M, np.minimum), _col_reduce(M, np.maximum)
    if not (np.all(np.isfinite(cmin)) and np.all(np.isfinite(cmax))):  # NaN propagates, inf shows
        bad = ~np.isfinite(M)
        r, c = np.argwhere(bad)[0]
        raise InputError(f"non-finite input (NaN or inf) at row {r}, column {features[c]!r}")
    if not fraction_idx:
        return cmin, cmax
    if cmin[fraction_idx].min() < 0.0:
        F = M[:, fraction_idx]
        r, c = np.argwhere(F < 0.0)[0]
        raise InputError(
            f"negative fraction {F[r, c]:g} at row {r}, column {features[fraction_idx[c]]!r}: "
            "fractions must be ≥ 0"
        )
    w = np.zeros(M.shape[1])
    w[fraction_idx] = 1.0
    s = M @ w
    if s.max() > 1.0 + tol or s.min() < 1.0 - tol:
        off = np.abs(s - 1.0) > tol
        r = int(np.flatnonzero(off)[0])
        names = [features[i] for i in fraction_idx]
        raise InputError(
            f"fractions {names} sum to {s[r]:.6g} at row {r} (and {int(off.sum()) - 1} more "
            f"rows off): they must sum to 1 within ±{tol:g}"
        )
    return cmin, cmax


class PortableModel:
    """A trained surrogate evaluated without scikit-learn (what ``load_model`` returns): the folded
    network in the Rust evaluator when ``gravelbed._dem`` has it, else numpy (``evaluator``,
    ``threads``: see :func:`folded_forward`).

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
        self.interval: dict[str, float] = dict(doc.get("interval") or {})
        self.kind: str = str(doc.get("kind", "plane"))  # "plane": per-plane (in-packing); "sample": v2
        self.domain = None
        if doc.get("domain") is not None:
            from .learn.domain import ApplicabilityDomain

            self.domain = ApplicabilityDomain.from_doc(doc["domain"])
        self.doc = doc
        # evaluator threads (None: all cores with Rust, one with numpy) and evaluator (None: the
        # module's DEFAULT_EVALUATOR; "numpy" forces the reference), see folded_forward
        self.threads: int | None = None
        self.evaluator: str | None = None
        A, c, B, d = fold_network(self.x_mean, self.x_scale, self.W1, self.b1, self.W2, self.b2,
                                  self.y_mean, self.y_scale)  # fmt: skip
        self._A, self._c, self._B, self._d = A, c, B, d
        K = self.W1.shape[0]
        self._Bmean = B.sum(axis=1, keepdims=True) / K  # ensemble mean as one network
        self._dmean = np.array([d.mean()])

    # -- I/O ---------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | os.PathLike) -> PortableModel:
        """Read and check a model file; every problem is a :class:`ModelFileError` naming the file."""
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
            stats = _check_values(M, self.features, self._fraction_idx, self.fraction_sum_tolerance)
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
        if oor.any():
            tol = self._range_tol()
            lo = stats[0] < self.train_min - tol
            hi = stats[1] > self.train_max + tol
            names = [f for f, a, b in zip(self.features, lo, hi, strict=True) if a or b]
            warnings.warn(
                f"{int(oor.sum())} of {M.shape[0]} input rows lie outside the training range "
                f"(in {names}); the surrogate only holds inside it "
                f"(min {self.train_min.tolist()}, max {self.train_max.tolist()})",
                OutOfTrainingRangeWarning,
                stacklevel=3,
            )
        return oor

    def _forward(self, M: np.ndarray, B: np.ndarray, d: np.ndarray) -> np.ndarray:
        return folded_forward(M, self._A, self._c, B, d, threads=self.threads, evaluator=self.evaluator)

    def predict_members(self, X, validate: bool = True) -> np.ndarray:
        """Raw (unclipped) predictions of every ensemble member, shape (K, n)."""
        M = self.prepare(X, validate)
        return self._forward(M, self._B, self._d).T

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
        """Porosity (ensemble mean), clipped to (0, 1); warns outside the training range."""
        M, stats = self._prepare(X, validate)
        if warn:
            self._warn_range(M, stats)
            self.check_domain(M, warn=True)
        p = self._forward(M, self._Bmean, self._dmean)[:, 0]
        return self._clip(p, warn)[0]

    def predict_details(self, X, level: float | None = None, validate: bool = True, warn: bool = True):
        """dict: porosity, lower, upper (interval at ``level``), std (ensemble spread),
        clipped and out_of_range (boolean masks per row)."""
        M, stats = self._prepare(X, validate)
        oor = self._warn_range(M, stats) if warn else self.out_of_range(M, stats)
        P = self._forward(M, self._B, self._d).T
        mean = P.mean(axis=0)
        std = P.std(axis=0) if P.shape[0] > 1 else np.zeros_like(mean)
        half = self.interval_halfwidth(std, level)
        dom = self.check_domain(M, warn=warn)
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
        prepared inputs M (None for a model without a domain); warns :class:`OutsideDomainWarning`."""
        if self.domain is None:
            return None
        dom = self.domain.check(M)
        out = ~dom["inside"]
        if warn and out.any():
            far = ~dom["in_range"]
            warnings.warn(
                f"{int(out.sum())} of {M.shape[0]} input rows lie outside the model's training domain "
                f"({int(far.sum())} outside the input range, the others farther than "
                f"{self.domain.threshold:.3g} (standardised) from every training GSD); their porosity "
                f"is an extrapolation and their interval is widened by distance / threshold",
                OutsideDomainWarning,
                stacklevel=3,
            )
        return dom

    def interval_halfwidth(self, std: np.ndarray, level: float | None = None) -> np.ndarray:
        """Half-width q·(std + τ) of the calibrated interval; ``level`` other than the calibrated
        one rescales q by the ratio of normal quantiles (an approximation, documented)."""
        if not self.interval:
            raise ValueError("this model carries no prediction interval")
        q = float(self.interval["multiplier"])
        tau = float(self.interval["tau"])
        lv = float(self.interval["level"])
        if level is not None and abs(level - lv) > 1e-12:
            q *= _normal_quantile(0.5 + level / 2) / _normal_quantile(0.5 + lv / 2)
        return q * (std + tau)


def _write_json_atomic(path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def load_model(path: str | os.PathLike) -> PortableModel:
    """Load a model JSON written by :meth:`PorosityFNN.save` (numpy only, no scikit-learn)."""
    return PortableModel.load(path)


def shipped_model_path():
    """Path of the shipped sample-level model (package data ``gravelbed/data/models/``), the default of
    ``gravelbed porosity``, ``predict``, ``model-input``, ``report`` and the Python API."""
    from .learn.campaign_training import shipped_model_path as _path

    return _path()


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


def check_factors(friction: float | None = None, protocol: str | None = None) -> tuple[float, str]:
    """The packing factors of a sample-level model, checked: ``friction`` (default
    :data:`gravelbed.learn.features.DEFAULT_FRICTION`) a finite number in :data:`FRICTION_RANGE`,
    ``protocol`` (default ``"poured"``) one of :data:`gravelbed.learn.features.PROTOCOLS`. A bad value is
    a ValueError naming the option (``--friction``, ``--protocol``) and the allowed values."""
    from .learn.features import DEFAULT_FRICTION, DEFAULT_PROTOCOL, PROTOCOLS

    f = DEFAULT_FRICTION if friction is None else friction
    lo, hi = FRICTION_RANGE
    ok = isinstance(f, (int, float, np.floating, np.integer)) and not isinstance(f, bool)
    if not (ok and math.isfinite(float(f)) and lo <= float(f) <= hi):
        raise ValueError(
            f"friction (--friction) = {f!r}: must be a grain friction coefficient in [{lo:g}, {hi:g}] "
            f"(default {DEFAULT_FRICTION:g})"
        )
    pr = DEFAULT_PROTOCOL if protocol is None else protocol
    if pr not in PROTOCOLS:
        raise ValueError(f"protocol (--protocol) = {pr!r}: must be one of {', '.join(PROTOCOLS)}")
    return float(f), str(pr)


def _is_sample(x) -> bool:
    from .grains.sample import GrainSizeSample

    return isinstance(x, GrainSizeSample)


def sample_model_inputs(
    model, X, friction: float | None = None, protocol: str | None = None
) -> dict[str, np.ndarray] | Any:
    """The inputs of a sample-level model (``kind: "sample"``) as columns {feature: (n,) array}.

    ``X``: a :class:`~gravelbed.grainsize.GrainSizeSample` or a sequence of them (any absolute size: the
    scale-free descriptors of :func:`gravelbed.learn.features.features_from_sample` are computed), or a
    mapping / DataFrame of features; a mapping without ``friction`` or ``vibrated`` gets them from
    ``friction`` / ``protocol`` (:func:`check_factors`: defaults 0.35 and poured). An array is returned
    as it is (it must hold every input in ``model.features`` order; ``friction``/``protocol`` are then
    refused, as they could not be applied)."""
    from .learn.features import features_from_sample

    samples = [X] if _is_sample(X) else None
    if samples is None and isinstance(X, (list, tuple)) and X and all(_is_sample(s) for s in X):
        samples = list(X)
    if samples is not None:
        fr, pr = check_factors(friction, protocol)
        rows = [features_from_sample(s, fr, pr) for s in samples]
        return {f: np.array([r[f] for r in rows], dtype=np.float64) for f in model.features}
    keys = list(X.keys()) if hasattr(X, "keys") else None
    if keys is None:
        if friction is not None or protocol is not None:
            raise InputError(
                "friction and protocol apply to samples or a mapping of features without those columns, "
                f"not to an array (give every input in the order {model.features})"
            )
        return X
    given = {"friction": friction is not None, "vibrated": protocol is not None}
    for col, opt in (("friction", "friction"), ("vibrated", "protocol")):
        if col in keys and given[col]:
            raise InputError(f"{opt} was given and the input also has a {col!r} column: give one")
    fr, pr = check_factors(friction, protocol)
    n = len(np.atleast_1d(np.asarray(X[keys[0]]))) if keys else 1
    cols = {k: X[k] for k in keys}
    if "friction" in model.features and "friction" not in keys:
        cols["friction"] = np.full(n, fr)
    if "vibrated" in model.features and "vibrated" not in keys:
        from .learn.features import PROTOCOLS

        cols["vibrated"] = np.full(n, float(PROTOCOLS.index(pr)))
    return cols


def default_location(model) -> float:
    """The plane location l (m) fed to a model that takes one when the caller gives none: the middle of the
    model's training range of ``location``, an interior plane (away from the floor, the walls and the
    surface, where the packing is bulk-like), since a bulk sample has no plane.

    The one home of this default: :func:`predict_porosity`, ``gravelbed porosity``, ``predict``,
    ``model-input`` and the generated Fortran/C (``GRAVELBED_DEFAULT_LOCATION``, unless ``export
    --default-location`` sets another value) all call it. ``model``: a :class:`PortableModel` or a fitted
    :class:`PorosityFNN`; a model without a ``location`` input has no default (``ValueError``)."""
    if isinstance(model, PorosityFNN):
        model = model.portable()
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
    (``kind: "sample"``) is :data:`HELD_OUT_GSDS`."""
    doc = model.doc if hasattr(model, "doc") else dict(getattr(model, "metadata_", {}) or {})
    scope = doc.get("scope")
    if isinstance(scope, str) and scope:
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
    :class:`~gravelbed.grainsize.GrainSizeSample` (or a list of them; any absolute size), or a mapping /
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

    Raises :class:`InputError` for a mis-shaped input, missing columns, non-finite values,
    negative fractions or fractions that do not sum to 1 (± the model's tolerance).
    Returns an (n,) array, or with ``interval=True`` a tuple (porosity, lower, upper).
    """
    if model is None:
        model = load_shipped_model()
    elif isinstance(model, (str, os.PathLike)):
        model = load_model(model)
    elif isinstance(model, PorosityFNN):
        model = model.portable()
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


# --------------------------------------------------------------------------------------------
# the estimator (scikit-learn is imported inside fit only)
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# datasets, splits, cross-validation, training a dataset
# --------------------------------------------------------------------------------------------


def read_dataset(path: str | os.PathLike):
    """(DataFrame, meta) of a dataset Parquet file (via ``gravelbed.datasets.load_dataset``)."""
    try:
        from .learn.datasets import load_dataset
    except ImportError:  # datasets.py not there yet: read the contract's layout directly
        import pandas as pd
        import pyarrow.parquet as pq

        df = pd.read_parquet(path)
        raw = (pq.read_schema(path).metadata or {}).get(b"gravelbed")
        meta = json.loads(raw) if raw else {}
        return df, meta
    return load_dataset(path)


def dataset_features(df, meta: dict) -> tuple[list[str], list[str]]:
    """(features, fraction_features) of a dataset: ``location`` first, then the class fractions."""
    cols = list(meta.get("feature_columns") or [])
    if not cols:
        cols = [c for c in df.columns if c in ("fine", "coarse") or (c[:1] == "f" and c[1:].isdigit())]
    fractions = [c for c in cols if c != "location"]
    features = (["location"] if "location" in df.columns else []) + fractions
    missing = [c for c in features if c not in df.columns]
    if missing:
        raise ValueError(f"dataset lacks feature column(s) {missing}")
    return features, fractions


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
        try:  # the same by-packing split as gravelbed.datasets.combine
            from .learn.datasets import split_by_run
        except ImportError:
            split_by_run = None
        if split_by_run is not None:
            s = split_by_run(df, test_fraction, seed).astype(str).to_numpy()
            return np.flatnonzero(s == "train"), np.flatnonzero(s == "test")
        k = max(1, int(round(test_fraction * uniq.size)))
        test_runs = rs.choice(uniq, size=k, replace=False)
        test = np.isin(runs, test_runs)
        return np.flatnonzero(~test), np.flatnonzero(test)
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
    from .analysis.metrics import rmse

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


def evaluate_model(model, df, meta: dict | None = None, rows=None) -> dict[str, Any]:
    """Scores (R, RMSE, MAE, n) and interval coverage of a model on dataset rows."""
    from .analysis.metrics import coverage, scores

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


# --------------------------------------------------------------------------------------------
# toy data (tests, benchmarks, docs) — a known smooth function, not physics
# --------------------------------------------------------------------------------------------


def toy_porosity(fine: np.ndarray, location: np.ndarray) -> np.ndarray:
    """Known smooth target used by tests: a Furnas-like dip in the fine fraction and a looser
    layer near the wall at location 0 (m). Not a physical law; documented in docs/surrogate.md."""
    return 0.40 - 0.55 * fine * (1.0 - fine) ** 1.5 + 0.04 * np.exp(-location / 0.006)


def toy_dataset(
    classification: int = 2,
    n_runs: int = 10,
    planes: int = 60,
    noise: float = 0.002,
    seed: int = 0,
    depth: float = 0.05,
):
    """A DataFrame with the dataset contract's columns and a meta dict, porosity = toy_porosity
    (+ Gaussian noise). Classification 1 spreads the fine and coarse fractions over f1..f9."""
    import pandas as pd

    rs = np.random.RandomState(seed)
    rows = []
    loc = np.linspace(0.0, depth, planes)
    for r in range(n_runs):
        base = rs.uniform(0.05, 0.45)
        fine = np.clip(
            base + 0.15 * np.sin(2 * np.pi * (loc / depth + rs.uniform())) + 0.02 * rs.randn(planes), 0, 1
        )
        por = toy_porosity(fine, loc) + noise * rs.randn(planes)
        for k in range(planes):
            row = {"run_id": f"toy-{r:03d}", "plane": k, "location": float(loc[k])}
            if classification == 2:
                row.update(fine=float(fine[k]), coarse=float(1.0 - fine[k]))
            else:
                wf = rs.dirichlet([2, 3, 3, 2, 1])  # f1..f5 (< 2 mm)
                wc = rs.dirichlet([1, 4, 3, 0.5])  # f6..f9 (≥ 2 mm)
                fr = np.concatenate([fine[k] * wf, (1 - fine[k]) * wc])
                row.update({f"f{i + 1}": float(v) for i, v in enumerate(fr)})
            row["porosity"] = float(por[k])
            rows.append(row)
    df = pd.DataFrame(rows)
    df["split"] = np.where(np.random.RandomState(seed + 1).rand(len(df)) < 0.8, "train", "test")
    feats = ["fine", "coarse"] if classification == 2 else [f"f{i}" for i in range(1, 10)]
    meta = {
        "dataset": 0,
        "classification": classification,
        "axis": "z",
        "regime": "toy",
        "feature_columns": ["location", *feats],
        "target": "porosity",
        "class_edges_mm": [2.0] if classification == 2 else list(PAPER_CLASS_EDGES_MM),
        "seed": seed,
        "provenance": {"generator": "gravelbed.surrogate.toy_dataset"},
    }
    return df, meta


def write_toy_dataset(path, **kw) -> None:
    """Write :func:`toy_dataset` as Parquet with the contract's ``gravelbed`` metadata key."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    df, meta = toy_dataset(**kw)
    table = pa.Table.from_pandas(df, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[b"gravelbed"] = json.dumps(meta).encode()
    pq.write_table(table.replace_schema_metadata(md), path)


# --------------------------------------------------------------------------------------------
# ONNX (optional)
# --------------------------------------------------------------------------------------------


def export_onnx(est: PorosityFNN, path: str | os.PathLike, member: int | None = None) -> None:
    """Write an ONNX graph of one member (default: all members averaged, as a VotingRegressor)
    with the scaler and target scaling folded into the weights. Needs ``skl2onnx``."""
    try:
        from skl2onnx import convert_sklearn
        from skl2onnx.common.data_types import DoubleTensorType
    except ImportError as exc:
        raise RuntimeError("ONNX export needs the optional package skl2onnx (pip install skl2onnx)") from exc
    import copy

    from sklearn.ensemble import VotingRegressor

    est._check_fitted()
    mu, sd = est.scaler_.mean_, est.scaler_.scale_
    folded = []
    for m in est.members_:
        f = copy.deepcopy(m)
        W1 = m.coefs_[0] / sd[:, None]
        b1 = m.intercepts_[0] - (mu / sd) @ m.coefs_[0]
        f.coefs_ = [W1, m.coefs_[1] * est.y_scale_]
        f.intercepts_ = [b1, m.intercepts_[1] * est.y_scale_ + est.y_mean_]
        folded.append(f)
    if member is not None or len(folded) == 1:
        model = folded[member or 0]
    else:
        model = VotingRegressor([(f"m{k}", f) for k, f in enumerate(folded)])
        model.estimators_ = folded
    onx = convert_sklearn(model, initial_types=[("X", DoubleTensorType([None, est.n_features_in_]))])
    with open(path, "wb") as fh:
        fh.write(onx.SerializeToString())
