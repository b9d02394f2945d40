"""What a caller gives a portable model, turned into its checked input matrix.

:func:`_as_matrix` takes an array, one row, a mapping or a DataFrame (pandas is not imported) to the
model's (n, p) float64 matrix in its feature order; :func:`_check_values` refuses non-finite values,
negative class fractions and fractions that do not sum to 1 (one pass in ``gravelbed._dem.check_inputs``,
crates/surrogate, with the Rust evaluator, else numpy reductions; both give the same first problem with
the same message) and returns the column extremes the training-range check reuses. For a sample-level
model, :func:`sample_model_inputs` computes the scale-free descriptors of grain-size samples and fills
the packing factors (:func:`check_factors`). Every refusal is an :class:`InputError` that says which
row, column or option is wrong.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .evaluator import _resolve_evaluator
from .features import FRICTION_RANGE

__all__ = ["InputError", "FRICTION_RANGE", "check_factors", "sample_model_inputs"]


class InputError(ValueError):
    """Input to a surrogate has the wrong shape, names or values (the message says which)."""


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


def _rust_check_inputs(evaluator: str | None):
    """``gravelbed._dem.check_inputs`` when ``evaluator`` picks Rust (see :func:`_resolve_evaluator`) and
    the extension has it, else None (the numpy checks)."""
    if _resolve_evaluator(evaluator) is None:
        return None
    from .. import _dem

    return getattr(_dem, "check_inputs", None)


def _check_values(
    M: np.ndarray,
    features: list[str],
    fraction_idx: list[int],
    tol: float,
    evaluator: str | None = None,
    threads: int | None = None,
):
    """Raise InputError for non-finite values, negative fractions or fraction sums ≠ 1 ± tol.
    Returns the column minima and maxima (reused by the training-range check).

    With the Rust evaluator (``evaluator``, ``threads``: see :func:`folded_forward`) all of it is one
    pass over the rows in ``gravelbed._dem.check_inputs`` (crates/surrogate); otherwise numpy, a few
    whole-array reductions (the offending row is located only on failure). Both report the same first
    problem with the same message (tested)."""
    if M.shape[0] == 0:
        raise InputError("input has no rows")
    fn = _rust_check_inputs(evaluator)
    if fn is None:
        return _check_values_numpy(M, features, fraction_idx, tol)
    kind, r, c, value, count, cmin, cmax = fn(M, list(fraction_idx), tol, threads=threads)
    _raise_problem((kind, r, c, value, count), features, fraction_idx, tol)
    return cmin, cmax


def _raise_problem(problem: tuple, features: list[str], fraction_idx: list[int], tol: float) -> None:
    """Raise the InputError of the first problem ``(kind, row, col, value, count)`` that the Rust checks
    found (``gravelbed._dem.check_inputs`` and ``checked_forward``); nothing when ``kind`` is None. The
    messages are those of the numpy reference :func:`_check_values_numpy`."""
    kind, r, c, value, count = problem
    if kind == "nonfinite":
        raise InputError(f"non-finite input (NaN or inf) at row {r}, column {features[c]!r}")
    if kind == "negative":
        raise InputError(
            f"negative fraction {value:g} at row {r}, column {features[fraction_idx[c]]!r}: "
            "fractions must be ≥ 0"
        )
    if kind == "sum":
        names = [features[i] for i in fraction_idx]
        raise InputError(
            f"fractions {names} sum to {value:.6g} at row {r} (and {count - 1} more "
            f"rows off): they must sum to 1 within ±{tol:g}"
        )


def _check_values_numpy(M: np.ndarray, features: list[str], fraction_idx: list[int], tol: float):
    """The numpy reference of :func:`_check_values` (rows already known to be ≥ 1)."""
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


def check_factors(friction: float | None = None, protocol: str | None = None) -> tuple[float, str]:
    """The packing factors of a sample-level model, checked: ``friction`` (default
    :data:`gravelbed.learn.features.DEFAULT_FRICTION`) a finite number in :data:`FRICTION_RANGE`,
    ``protocol`` (default ``"poured"``) one of :data:`gravelbed.learn.features.PROTOCOLS`. A bad value is
    a ValueError naming the option (``--friction``, ``--protocol``) and the allowed values."""
    from .features import DEFAULT_FRICTION, DEFAULT_PROTOCOL, PROTOCOLS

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
    from ..grains.sample import GrainSizeSample

    return isinstance(x, GrainSizeSample)


def sample_model_inputs(
    model, X, friction: float | None = None, protocol: str | None = None
) -> dict[str, np.ndarray] | Any:
    """The inputs of a sample-level model (``kind: "sample"``) as columns {feature: (n,) array}.

    ``X``: a :class:`~gravelbed.grains.sample.GrainSizeSample` or a sequence of them (any absolute size: the
    scale-free descriptors of :func:`gravelbed.learn.features.features_from_sample` are computed), or a
    mapping / DataFrame of features; a mapping without ``friction`` or ``vibrated`` gets them from
    ``friction`` / ``protocol`` (:func:`check_factors`: defaults 0.35 and poured). An array is returned
    as it is (it must hold every input in ``model.features`` order; ``friction``/``protocol`` are then
    refused, as they could not be applied)."""
    from .features import features_from_sample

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
        from .features import PROTOCOLS

        cols["vibrated"] = np.full(n, float(PROTOCOLS.index(pr)))
    return cols
