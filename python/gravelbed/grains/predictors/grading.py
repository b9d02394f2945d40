"""Grain-size statistics from class fractions (what the empirical formulas of
:mod:`.empirical` take; used by ``gravelbed.learn.baselines``):
a class j spans [lo_j, hi_j) between consecutive class edges; the open-ended first and last classes
are bounded at ``lower_mm`` (default 0.0625 mm, the silt/sand limit) and ``upper_mm`` (default
64 mm, the gravel/cobble limit). The representative diameter of a class is the geometric mean
sqrt(lo·hi) (= the mid-point of the class in φ units). Percentiles (D50, …) interpolate the
cumulative curve linearly in log(d) inside the class that contains them. The sorting σφ is the
moment standard deviation of φ = −log2(d/mm) over the class mid-points; σg = 2^σφ.
"""

from __future__ import annotations

import math
import warnings

import numpy as np


def class_bounds(edges_mm, lower_mm: float = 0.0625, upper_mm: float = 64.0) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the len(edges)+1 classes defined by increasing edges (mm)."""
    e = np.asarray(edges_mm, dtype=np.float64).ravel()
    if e.size == 0 or np.any(np.diff(e) <= 0):
        raise ValueError(f"class edges must be increasing and non-empty, got {e.tolist()}")
    if not (0 < lower_mm < e[0] and upper_mm > e[-1]):
        raise ValueError(
            f"bounds must satisfy 0 < lower ({lower_mm}) < {e[0]} and upper ({upper_mm}) > {e[-1]}"
        )
    lo = np.concatenate([[lower_mm], e])
    hi = np.concatenate([e, [upper_mm]])
    return lo, hi


def representative_diameters(edges_mm, lower_mm: float = 0.0625, upper_mm: float = 64.0) -> np.ndarray:
    """Geometric-mean diameter (mm) of every class."""
    lo, hi = class_bounds(edges_mm, lower_mm, upper_mm)
    return np.sqrt(lo * hi)


def _fractions(F, m: int) -> np.ndarray:
    F = np.atleast_2d(np.asarray(F, dtype=np.float64))
    if F.shape[1] != m:
        raise ValueError(f"expected {m} class fractions per row, got {F.shape[1]}")
    if np.any(F < -1e-12):
        raise ValueError("class fractions must be ≥ 0")
    s = F.sum(axis=1, keepdims=True)
    if np.any(s <= 0):
        raise ValueError("a row of class fractions sums to 0")
    return np.clip(F, 0.0, None) / s


def class_fraction_percentile(
    F, edges_mm, p: float, lower_mm: float = 0.0625, upper_mm: float = 64.0
) -> np.ndarray:
    """D_p (mm) per row of class fractions, p in (0, 100): log-linear interpolation of the cumulative curve.

    The same rule as :meth:`gravelbed.grains.sample.GrainSizeSample.percentile`, vectorised over rows of
    the open-ended classes of ``edges_mm`` (bounded at ``lower_mm`` and ``upper_mm``)."""
    lo, hi = class_bounds(edges_mm, lower_mm, upper_mm)
    F = _fractions(F, lo.size)
    q = p / 100.0
    cum_hi = np.cumsum(F, axis=1)
    cum_lo = cum_hi - F
    j = np.argmax(cum_hi >= q - 1e-12, axis=1)  # first class whose upper cumulative reaches q
    rows = np.arange(F.shape[0])
    fj = F[rows, j]
    t = np.where(fj > 0, (q - cum_lo[rows, j]) / np.where(fj > 0, fj, 1.0), 0.5)
    t = np.clip(t, 0.0, 1.0)
    return np.exp(np.log(lo[j]) + t * (np.log(hi[j]) - np.log(lo[j])))


def percentile_diameter(
    F, edges_mm, p: float, lower_mm: float = 0.0625, upper_mm: float = 64.0
) -> np.ndarray:
    """Deprecated for one release: :func:`class_fraction_percentile` (D_p of class fractions, mm); the name
    ``percentile_diameter`` also meant the D_p by mass of a GSD
    (:func:`gravelbed.grains.distributions.gsd_mass_percentile`)."""
    warnings.warn(
        "gravelbed.grains.predictors.percentile_diameter is deprecated and will be removed: "
        "use gravelbed.grains.predictors.class_fraction_percentile",
        DeprecationWarning,
        stacklevel=2,
    )
    return class_fraction_percentile(F, edges_mm, p, lower_mm, upper_mm)


def fraction_finer(
    F, edges_mm, size_mm: float, lower_mm: float = 0.0625, upper_mm: float = 64.0
) -> np.ndarray:
    """Fraction finer than ``size_mm`` per row (log-linear inside the class containing it)."""
    lo, hi = class_bounds(edges_mm, lower_mm, upper_mm)
    F = _fractions(F, lo.size)
    s = float(size_mm)
    w = np.clip((math.log(s) - np.log(lo)) / (np.log(hi) - np.log(lo)), 0.0, 1.0)
    return F @ w


def sorting_phi(F, edges_mm, lower_mm: float = 0.0625, upper_mm: float = 64.0) -> np.ndarray:
    """σφ: moment standard deviation in φ units over class mid-points, per row."""
    d = representative_diameters(edges_mm, lower_mm, upper_mm)
    F = _fractions(F, d.size)
    phi = -np.log2(d)
    mean = F @ phi
    var = F @ (phi**2) - mean**2
    return np.sqrt(np.clip(var, 0.0, None))


def grading_statistics(
    F, edges_mm, lower_mm: float = 0.0625, upper_mm: float = 64.0
) -> dict[str, np.ndarray]:
    """D10, D16, D50, D84, D90 (mm), Dg (geometric mean, mm), σφ, σg per row."""
    d = representative_diameters(edges_mm, lower_mm, upper_mm)
    Fn = _fractions(F, d.size)
    out = {
        f"D{p}": class_fraction_percentile(Fn, edges_mm, p, lower_mm, upper_mm) for p in (10, 16, 50, 84, 90)
    }
    out["Dg"] = np.exp2(-(Fn @ -np.log2(d)))
    out["sigma_phi"] = sorting_phi(Fn, edges_mm, lower_mm, upper_mm)
    out["sigma_g"] = np.exp2(out["sigma_phi"])
    return out
