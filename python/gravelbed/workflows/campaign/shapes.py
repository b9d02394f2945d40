"""GSD shapes of the campaign families, in units of D50 (mass median = 1), and their absolute versions.

Each family's parameters give a :mod:`gravelbed.grains.distributions` distribution whose mass median is 1;
:func:`point_gsd` scales it to an absolute D50 in metres. The shapes are what the engine samples; the
descriptors in the campaign table are measured on the packed grains, not on these shapes.
"""

from __future__ import annotations

import math

import numpy as np

from ...grains.distributions import DiscreteGSD, LogNormalGSD
from ...grains.sample import GrainSizeSample

__all__ = ["relative_gsd", "point_gsd", "natural_shape", "design_sample"]

_CLASS_PHI = 0.25  # class width (φ) of the discretised Fuller curves


def _rescaled(gsd: DiscreteGSD) -> DiscreteGSD:
    """The discrete GSD scaled so that its mass median is 1."""
    d50 = GrainSizeSample.from_gsd(gsd).percentile(50) / 1000.0
    return DiscreteGSD(edges=(np.asarray(gsd.edges) / d50).tolist(), fractions=list(gsd.fractions))


def _drop_empty_ends(edges: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nz = np.nonzero(f > 0)[0]
    a, b = int(nz[0]), int(nz[-1])
    return edges[a : b + 2], f[a : b + 1]


def bimodal_shape(size_ratio: float, fines_fraction: float, mode_width: float) -> DiscreteGSD:
    h = 2.0 ** (mode_width / 2)
    e = np.array([size_ratio / h, size_ratio * h, 1.0 / h, h])
    f = np.array([fines_fraction, 0.0, 1.0 - fines_fraction])
    e, f = _drop_empty_ends(e, f)
    return _rescaled(DiscreteGSD(edges=e.tolist(), fractions=(f / f.sum()).tolist()))


def fuller_shape(exponent: float, size_range: float) -> DiscreteGSD:
    """P(d) = ((d/D_max)^n − (D_min/D_max)^n) / (1 − (D_min/D_max)^n): the Fuller/Talbot curve between
    D_min = D_max / size_range and D_max (the mass finer than D_min is left out)."""
    k = max(2, math.ceil(math.log2(size_range) / _CLASS_PHI))
    e = np.geomspace(1.0 / size_range, 1.0, k + 1)
    p0 = (1.0 / size_range) ** exponent
    P = (e**exponent - p0) / (1.0 - p0)
    return _rescaled(DiscreteGSD(edges=e.tolist(), fractions=np.diff(P).tolist()))


def natural_shape(sample: GrainSizeSample, params: dict) -> tuple[DiscreteGSD, float]:
    """A sieve curve stretched in log size about its D50 (x → x^stretch, x = D/D50) and cut to
    [d_min_ratio, d_max_ratio] (in D50 of the stretched curve), renormalised and rescaled to median 1.
    Returns (shape, nominal D50 in mm: the original curve's D50 moved by the cut)."""
    s = float(params["stretch"])
    lo, hi = float(params["d_min_ratio"]), float(params["d_max_ratio"])
    d50 = sample.percentile(50)
    x = (sample.edges / d50) ** s
    inner = x[(x > lo) & (x < hi)]
    e = np.concatenate([[max(lo, x[0])], inner, [min(hi, x[-1])]])
    F = np.atleast_1d(sample.fraction_finer(d50 * e ** (1.0 / s)))
    f = np.diff(F).clip(0.0, None)
    e, f = _drop_empty_ends(e, f)
    raw = DiscreteGSD(edges=e.tolist(), fractions=(f / f.sum()).tolist())
    m = GrainSizeSample.from_gsd(raw).percentile(50) / 1000.0
    return _rescaled(raw), float(d50 * m)


def relative_gsd(kind: str, params: dict, curves: list | None = None):
    """The family shape with mass median 1 (dimensionless 'metres')."""
    if kind == "lognormal":
        return LogNormalGSD(
            d_m=1.0, sigma_g=float(params["sigma_g"]), truncate_sigma=params["truncate_sigma"]
        )
    if kind == "bimodal":
        return bimodal_shape(params["size_ratio"], params["fines_fraction"], params["mode_width"])
    if kind == "fuller":
        return fuller_shape(params["exponent"], params["size_range"])
    if kind == "natural":
        assert curves is not None
        return natural_shape(curves[int(params["curve_index"])], params)[0]
    raise ValueError(f"family kind {kind!r}: unknown")


def point_gsd(kind: str, params: dict, d50: float, curves: list | None = None):
    """The shape at an absolute D50 (m)."""
    g = relative_gsd(kind, params, curves)
    if isinstance(g, LogNormalGSD):
        return g.model_copy(update={"d_m": d50})
    return DiscreteGSD(edges=(np.asarray(g.edges) * d50).tolist(), fractions=list(g.fractions))


def design_sample(gsd) -> GrainSizeSample:
    """The nominal distribution of a GSD as a sample (mm), for descriptors of points that were not run."""
    if isinstance(gsd, DiscreteGSD):
        return GrainSizeSample.from_gsd(gsd)
    lo, hi = gsd.limits()
    if gsd.sigma_g <= 1.0 or hi <= lo * (1 + 1e-9):
        d = 1000.0 * gsd.d_m
        return GrainSizeSample.from_class_fractions([d * 2**-0.03125, d * 2**0.03125], [1.0])
    from scipy.special import ndtr

    e = np.geomspace(lo, hi, 65)
    cdf = ndtr(np.log(e / gsd.d_m) / math.log(gsd.sigma_g))
    f = np.diff(cdf)
    return GrainSizeSample.from_class_fractions(1000.0 * e, f / f.sum())
