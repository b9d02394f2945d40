"""Goodness-of-fit measures of the paper (Bui et al., section 2.4, eqs. 24–26).

Convention of the paper: ``x`` is the calculated (predicted) value, ``y`` the measured one
(here: the DEM porosity of a plane). All three take 1-D array-likes of equal length.

* R    (eq. 24): Pearson's correlation coefficient written in raw sums,
  R = [n Σxy − Σx Σy] / sqrt([n Σx² − (Σx)²][n Σy² − (Σy)²]).
  It is evaluated here in the algebraically identical centred form
  R = Σ(x−x̄)(y−ȳ) / sqrt(Σ(x−x̄)² Σ(y−ȳ)²), which avoids the cancellation of the raw sums
  (porosities ≈ 0.3 with spreads ≈ 0.01 lose ~4 digits in eq. 24 as printed); the tests check
  both forms agree and match ``numpy.corrcoef``.
* RMSE (eq. 25): sqrt(mean((x − y)²)).
* MAE  (eq. 26): mean(|x − y|).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["correlation", "correlation_raw_sums", "rmse", "mae", "scores", "coverage"]


def _pair(x, y) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"predicted and measured differ in length: {x.size} vs {y.size}")
    if x.size == 0:
        raise ValueError("metrics need at least one value")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("metrics got a non-finite value (NaN or inf)")
    return x, y


def correlation(x, y) -> float:
    """R of eq. 24 (x = predicted, y = measured); NaN if either vector is constant."""
    x, y = _pair(x, y)
    if np.all(x == x[0]) or np.all(y == y[0]):
        return float("nan")
    dx = x - x.mean()
    dy = y - y.mean()
    den = math.sqrt(float(dx @ dx) * float(dy @ dy))
    if den == 0.0:
        return float("nan")
    return float(dx @ dy) / den


def correlation_raw_sums(x, y) -> float:
    """R exactly as eq. 24 is printed (raw sums); kept as the literal reference."""
    x, y = _pair(x, y)
    n = x.size
    num = n * float(x @ y) - float(x.sum()) * float(y.sum())
    den = (n * float(x @ x) - float(x.sum()) ** 2) * (n * float(y @ y) - float(y.sum()) ** 2)
    if den <= 0.0:
        return float("nan")
    return num / math.sqrt(den)


def rmse(x, y) -> float:
    """Root mean square error, eq. 25."""
    x, y = _pair(x, y)
    d = x - y
    return math.sqrt(float(d @ d) / d.size)


def mae(x, y) -> float:
    """Mean absolute error, eq. 26."""
    x, y = _pair(x, y)
    return float(np.mean(np.abs(x - y)))


def scores(predicted, measured) -> dict[str, float]:
    """{"R", "RMSE", "MAE", "n"} of predicted vs measured (the paper's Tables 5 and 6)."""
    x, y = _pair(predicted, measured)
    return {"R": correlation(x, y), "RMSE": rmse(x, y), "MAE": mae(x, y), "n": int(x.size)}


def coverage(measured, lower, upper) -> float:
    """Fraction of measured values inside [lower, upper] (empirical interval coverage)."""
    y = np.asarray(measured, dtype=np.float64).ravel()
    lo = np.asarray(lower, dtype=np.float64).ravel()
    hi = np.asarray(upper, dtype=np.float64).ravel()
    if not (y.shape == lo.shape == hi.shape):
        raise ValueError("coverage: measured, lower and upper differ in length")
    if y.size == 0:
        raise ValueError("coverage needs at least one value")
    return float(np.mean((y >= lo) & (y <= hi)))
