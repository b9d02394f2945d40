"""The evaluator of the portable model: the forward pass of the folded network, in Rust or numpy.

A saved model (:mod:`gravelbed.learn.portable`) is K one-hidden-layer logistic networks.
:func:`mlp_forward` is the whole evaluator written out (a few lines, easy to port to C/Fortran);
:func:`fold_network` folds the scalers and the logistic's affine part into the weights, and
:func:`folded_forward` runs the folded network in the Rust evaluator of ``gravelbed._dem``
(``folded_forward``, crates/surrogate) when the compiled extension has it, else in numpy (the reference).
:data:`DEFAULT_EVALUATOR` picks between them for every model and for the applicability-domain search.

Only numpy is imported (and ``gravelbed._dem`` on first use): prediction stays free of scikit-learn, pandas
and scipy, which is why :func:`_normal_quantile` (the interval's z) is written out here too.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "mlp_forward",
    "fold_network",
    "folded_forward",
    "rust_evaluator",
    "EVALUATORS",
    "DEFAULT_EVALUATOR",
    "PRECISIONS",
    "DEFAULT_PRECISION",
]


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
#: (crates/surrogate: f32 or f64 kernels, see :data:`PRECISIONS`; bit-identical for any thread
#: count); ``"numpy"`` is the numpy reference below; ``"auto"`` takes the Rust one when the compiled
#: extension has it, else numpy.
EVALUATORS = ("auto", "rust", "numpy")
#: The evaluator used when ``folded_forward(..., evaluator=None)`` (and so by
#: :class:`PortableModel` unless its ``evaluator`` attribute is set); tests set it to ``"numpy"``
#: to force the reference.
DEFAULT_EVALUATOR = "auto"
#: Arithmetic of the Rust evaluator: ``"f32"`` evaluates the first layer and the activation in single
#: precision (crates/surrogate ``kernel32``: twice the vector lanes; on AVX-512 the hidden units in the
#: lanes, ≈ 1.5–1.8× the f64 kernels' rows per CPU-second on the shipped model; inputs, output bias and
#: outputs stay float64). Its error against the float64 reference is at most 1.7e-8 in porosity on the
#: shipped model's training rows and mixtures of them on AVX-512 (3.3e-8 for single members), tested to 1e-6
#: (tests/test_fast_evaluator.py) — immaterial beside the held-out RMSE of 3.7e-3 and the seed noise
#: of 2.2e-3. ``"f64"`` runs the double-precision kernels (a few 1e-16 from the definition). The numpy
#: evaluator is float64 whatever this says: it is the reference both are tested against.
PRECISIONS = ("f32", "f64")
#: The precision used when ``folded_forward(..., precision=None)`` (and so by :class:`PortableModel`
#: unless its ``precision`` attribute is set).
DEFAULT_PRECISION = "f32"
_RUST_UNSET = object()
_rust_forward: Any = _RUST_UNSET
_rust_checked: Any = _RUST_UNSET


def rust_evaluator():
    """``gravelbed._dem.folded_forward``, or None when the compiled extension is missing or predates
    it (looked up once). Importing it loads numpy only, so prediction stays free of scikit-learn,
    pandas and scipy."""
    global _rust_forward
    if _rust_forward is _RUST_UNSET:
        try:
            from .. import _dem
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


def _resolve_precision(precision: str | None) -> str:
    """``precision`` (None → :data:`DEFAULT_PRECISION`) after checking it is one of :data:`PRECISIONS`."""
    prec = DEFAULT_PRECISION if precision is None else precision
    if prec not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {prec!r}")
    return prec


def _rust_checked_forward(evaluator: str | None):
    """``gravelbed._dem.checked_forward`` (the input checks, range test, domain flag and network in one
    pass over row chunks, crates/surrogate ``predict``) when ``evaluator`` picks Rust and the extension
    has it, else None (the separate calls; looked up once)."""
    global _rust_checked
    if _resolve_evaluator(evaluator) is None:
        return None
    if _rust_checked is _RUST_UNSET:
        from .. import _dem

        _rust_checked = getattr(_dem, "checked_forward", None)
    return _rust_checked


def folded_forward(
    X,
    A,
    c,
    B,
    d,
    chunk: int = 8192,
    threads: int | None = None,
    evaluator: str | None = None,
    precision: str | None = None,
) -> np.ndarray:
    """y = tanh(X·A + c)·B + d, shape (n, m): B (K·h, m) gives m = K members, or m = 1 with B
    averaged over members for the ensemble mean.

    ``evaluator`` (None → :data:`DEFAULT_EVALUATOR`, see :data:`EVALUATORS`) picks the Rust
    evaluator (≈5–10× faster than numpy here, independent of how numpy vectorises ``tanh``) or the
    numpy reference; both agree to ~1e-15. ``threads``: worker threads, None = all cores for Rust
    (its result is bit-identical for any count), one for numpy, whose row ``chunk``s (rows per
    step, for cache) otherwise run in a thread pool (numpy releases the GIL in matmul and tanh).
    ``precision`` (None → :data:`DEFAULT_PRECISION`, see :data:`PRECISIONS`): the Rust evaluator's
    arithmetic; numpy is always float64."""
    X = np.asarray(X, dtype=np.float64)
    prec = _resolve_precision(precision)
    fn = _resolve_evaluator(evaluator)
    if fn is not None:
        return fn(X, A, c, B, d, threads=threads, precision=prec)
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
