"""Grain size distributions (GSD): models, sampling and characteristic diameters.

All diameters are in metres (SI everywhere). Three kinds of distribution are offered:

* ``uniform``   — every grain has diameter ``d``;
* ``sizes``     — a few exact diameters with mass fractions (e.g. the paper's binary Case-1 mixture);
* ``discrete``  — sieve classes given by their edges with a mass fraction per class; within a class the
  diameter is drawn log-uniformly (uniform in ln d, the usual assumption between sieves of a √2 or 2 series);
* ``lognormal`` — geometric mean ``d_m`` and geometric standard deviation ``sigma_g`` (≥ 1), truncated at
  ``truncate_sigma`` geometric standard deviations or at explicit ``d_min``/``d_max``.

Sieve analyses are by mass, so the *stated* distribution is by mass by default (``basis = "mass"``):
``d_m``/``sigma_g`` then describe the mass distribution, and the number distribution that is sampled is
log-normal with the same σ and a median shifted by the Hatch–Choate relation ln d_n = ln d_m − 3 ln²σg.
With ``basis = "count"`` the parameters describe the number distribution directly.

Samples are drawn by count, by total solid mass or by target bed height (solid volume
``height · area · (1 − porosity)`` for an assumed porosity) from a :class:`numpy.random.Generator` seeded
from ``(scenario seed, stage index)`` (:func:`stage_rng`), so a resumed run recomputes the same list.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.special import ndtr, ndtri

__all__ = [
    "GSD",
    "UniformGSD",
    "SizesGSD",
    "DiscreteGSD",
    "LogNormalGSD",
    "stage_rng",
    "sample_count",
    "sample_volume",
    "sample_mass",
    "sample_bed_height",
    "d_min",
    "d_max",
    "mean_grain_volume",
    "class_mass_fractions",
    "characteristic_diameter",
    "characteristic_diameters",
    "gsd_mass_percentile",
    "geometric_stats",
]

_SUM_TOL = 1e-6
#: grains sampled by :func:`gsd_mass_percentile` to estimate the percentiles of GSDs with no closed form
_PERCENTILE_SAMPLE_N = 200_000


class _Base(BaseModel):
    # strict and finite, as the scenario models: no "0.008" for a diameter, no NaN
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class UniformGSD(_Base):
    """All grains of diameter ``d`` (m)."""

    kind: Literal["uniform"] = "uniform"
    d: Annotated[float, Field(gt=0, le=10.0, description="grain diameter, m")]


class SizesGSD(_Base):
    """Exact diameters (m) with mass fractions summing to 1 (binary and ternary mixtures)."""

    kind: Literal["sizes"] = "sizes"
    diameters: Annotated[list[Annotated[float, Field(gt=0, le=10.0)]], Field(min_length=1)]
    fractions: Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=1)]

    @model_validator(mode="after")
    def _check(self) -> SizesGSD:
        if len(self.fractions) != len(self.diameters):
            raise ValueError(
                f"fractions has {len(self.fractions)} entries but diameters has {len(self.diameters)}: "
                "give one mass fraction per diameter"
            )
        _check_sum(self.fractions)
        return self


class DiscreteGSD(_Base):
    """Sieve classes: ``edges`` (m, strictly increasing, n+1 values) and n mass ``fractions``."""

    kind: Literal["discrete"] = "discrete"
    edges: Annotated[list[Annotated[float, Field(gt=0, le=10.0)]], Field(min_length=2)]
    fractions: Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=1)]

    @model_validator(mode="after")
    def _check(self) -> DiscreteGSD:
        e = self.edges
        for i in range(1, len(e)):
            if not e[i] > e[i - 1]:
                raise ValueError(f"edges must be strictly increasing, but edges[{i}] = {e[i]} ≤ {e[i - 1]}")
        if len(self.fractions) != len(e) - 1:
            raise ValueError(
                f"fractions has {len(self.fractions)} entries but {len(e)} edges make {len(e) - 1} classes"
            )
        _check_sum(self.fractions)
        return self


class LogNormalGSD(_Base):
    """Log-normal: geometric mean ``d_m`` (m), geometric standard deviation ``sigma_g`` ≥ 1, truncated."""

    kind: Literal["lognormal"] = "lognormal"
    d_m: Annotated[float, Field(gt=0, le=10.0, description="geometric mean diameter, m")]
    sigma_g: Annotated[float, Field(ge=1.0, le=20.0, description="geometric standard deviation")]
    truncate_sigma: Annotated[float, Field(gt=0, le=6.0)] = 3.0
    d_min: Annotated[float | None, Field(gt=0)] = None
    d_max: Annotated[float | None, Field(gt=0)] = None
    basis: Literal["mass", "count"] = "mass"

    @model_validator(mode="after")
    def _check(self) -> LogNormalGSD:
        lo, hi = self.limits()
        if not hi > lo and self.sigma_g > 1.0:
            raise ValueError(f"d_min = {lo} must be smaller than d_max = {hi}")
        if not (lo <= self.d_m <= hi):
            raise ValueError(f"d_m = {self.d_m} lies outside the truncation limits [{lo}, {hi}]")
        return self

    def limits(self) -> tuple[float, float]:
        s = self.sigma_g**self.truncate_sigma
        lo = self.d_min if self.d_min is not None else self.d_m / s
        hi = self.d_max if self.d_max is not None else self.d_m * s
        return lo, hi

    def number_log_params(self) -> tuple[float, float]:
        """(mean, std) of ln d of the *number* distribution that is sampled."""
        s = math.log(self.sigma_g)
        mu = math.log(self.d_m)
        if self.basis == "mass":
            mu -= 3.0 * s * s
        return mu, s


GSD = Annotated[UniformGSD | SizesGSD | DiscreteGSD | LogNormalGSD, Field(discriminator="kind")]


def _check_sum(fr: list[float]) -> None:
    s = math.fsum(fr)
    if abs(s - 1.0) > _SUM_TOL:
        raise ValueError(f"fractions sum to {s:.6g}: must sum to 1 (within {_SUM_TOL:g})")


# ---------------------------------------------------------------------------------------------------------
# random numbers


def stage_rng(seed: int, stage_index: int) -> np.random.Generator:
    """The generator for one stage: a function of (scenario seed, stage index) only."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(stage_index), 0x67B5]))


# ---------------------------------------------------------------------------------------------------------
# per-kind number distributions


def _loguniform_mean_volume(a: float, b: float) -> float:
    """Mean of π/6 d³ for d log-uniform in [a, b]."""
    if b <= a * (1 + 1e-12):
        return math.pi / 6.0 * a**3
    return math.pi / 6.0 * (b**3 - a**3) / (3.0 * math.log(b / a))


def _number_weights(gsd) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """For sizes/discrete: number probabilities per component and its (lo, hi) diameter range."""
    if isinstance(gsd, SizesGSD):
        rng = [(d, d) for d in gsd.diameters]
    else:
        rng = [(gsd.edges[i], gsd.edges[i + 1]) for i in range(len(gsd.fractions))]
    mv = np.array([_loguniform_mean_volume(a, b) for a, b in rng])
    w = np.asarray(gsd.fractions, dtype=float) / mv
    return w / w.sum(), rng


def _truncated_lognormal(gsd: LogNormalGSD, n: int, rng: np.random.Generator) -> np.ndarray:
    mu, s = gsd.number_log_params()
    lo, hi = gsd.limits()
    if s == 0.0:
        return np.full(n, gsd.d_m)
    a, b = ndtr((math.log(lo) - mu) / s), ndtr((math.log(hi) - mu) / s)
    if b - a < 1e-12:
        raise ValueError(
            f"log-normal truncation [{lo:g}, {hi:g}] m holds a negligible share of the number distribution"
        )
    u = rng.random(n)
    z = ndtri(a + u * (b - a))
    return np.clip(np.exp(mu + s * z), lo, hi)


def _class_counts(weights: np.ndarray, n: int) -> np.ndarray:
    """Integer counts summing to ``n`` closest to ``n · weights`` (largest remainder): each class gets
    its expected count to within one grain."""
    x = np.asarray(weights, float) * n
    k = np.floor(x).astype(np.int64)
    rest = int(n - k.sum())
    if rest > 0:
        k[np.argsort(-(x - k), kind="stable")[:rest]] += 1
    return k


def _in_class(lo: float, hi: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` diameters log-uniform in [lo, hi] (exactly lo for a single size)."""
    if hi <= lo * (1 + 1e-12):
        return np.full(n, lo)
    return lo * np.exp(rng.random(n) * math.log(hi / lo))


def _stratified(parts: list[np.ndarray], rng: np.random.Generator) -> np.ndarray:
    """The classes' grains in one random order (the insertion order is the drawn order)."""
    d = np.concatenate(parts) if parts else np.zeros(0)
    return d[rng.permutation(len(d))]


def sample_count(gsd, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` diameters (m) from the number distribution of ``gsd``. Sizes and sieve classes are
    stratified: each class gets its expected count to within one grain (so a requested mass fraction is
    met to within one grain of that class, not only on average), in a random order; log-normal draws are
    independent."""
    n = int(n)
    if n < 0:
        raise ValueError(f"count = {n}: must be ≥ 0")
    if isinstance(gsd, UniformGSD):
        return np.full(n, gsd.d)
    if isinstance(gsd, LogNormalGSD):
        return _truncated_lognormal(gsd, n, rng)
    w, ranges = _number_weights(gsd)
    counts = _class_counts(w, n)
    return _stratified([_in_class(a, b, int(k), rng) for (a, b), k in zip(ranges, counts, strict=True)], rng)


def mean_grain_volume(gsd) -> float:
    """Expected solid volume of one grain (m³) under the number distribution."""
    if isinstance(gsd, UniformGSD):
        return math.pi / 6.0 * gsd.d**3
    if isinstance(gsd, LogNormalGSD):
        mu, s = gsd.number_log_params()
        lo, hi = gsd.limits()
        if s == 0.0:
            return math.pi / 6.0 * gsd.d_m**3
        # E[d^3] for a truncated normal in ln d: exp(3mu + 4.5 s^2) * (Φ(β-3s) - Φ(α-3s)) / (Φ(β) - Φ(α))
        al, be = (math.log(lo) - mu) / s, (math.log(hi) - mu) / s
        num = ndtr(be - 3 * s) - ndtr(al - 3 * s)
        den = ndtr(be) - ndtr(al)
        return math.pi / 6.0 * math.exp(3 * mu + 4.5 * s * s) * num / den
    w, ranges = _number_weights(gsd)
    return float(sum(wi * _loguniform_mean_volume(a, b) for wi, (a, b) in zip(w, ranges, strict=True)))


def _fill_volume(draw, volume: float, mean_volume: float) -> np.ndarray:
    """Diameters from ``draw(k)`` (k diameters per call) whose total solid volume first reaches
    ``volume`` (m³); the last grain is kept only if that brings the total closer to the target."""
    out: list[np.ndarray] = []
    total = 0.0
    while True:
        need = volume - total
        batch = max(16, int(1.1 * need / mean_volume) + 16)
        d = draw(batch)
        v = math.pi / 6.0 * d**3
        c = total + np.cumsum(v)
        idx = int(np.searchsorted(c, volume))
        if idx < batch:
            # c[idx] >= volume; keep grain idx if it brings the total closer
            prev = c[idx - 1] if idx > 0 else total
            k = idx + 1 if (c[idx] - volume) <= (volume - prev) else idx
            out.append(d[:k])
            break
        out.append(d)
        total = float(c[-1])
    return np.concatenate(out) if out else np.zeros(0)


def sample_volume(gsd, volume: float, rng: np.random.Generator) -> np.ndarray:
    """Diameters whose total solid volume first reaches ``volume`` (m³). Sizes and sieve classes are
    filled class by class to their share of the volume (each within one grain of it), then put in a
    random order; other distributions are drawn until the total is reached, the last grain kept only if
    that brings the total closer to the target."""
    if volume < 0:
        raise ValueError(f"volume = {volume}: must be ≥ 0")
    if volume == 0:
        return np.zeros(0)
    if isinstance(gsd, SizesGSD | DiscreteGSD):
        _, ranges = _number_weights(gsd)
        parts = []
        for (a, b), f in zip(ranges, gsd.fractions, strict=True):
            if f > 0:
                parts.append(
                    _fill_volume(
                        lambda k, a=a, b=b: _in_class(a, b, k, rng), f * volume, _loguniform_mean_volume(a, b)
                    )
                )
        return _stratified(parts, rng)
    return _fill_volume(lambda k: sample_count(gsd, k, rng), volume, mean_grain_volume(gsd))


def sample_mass(gsd, mass: float, density: float, rng: np.random.Generator) -> np.ndarray:
    """Diameters whose total mass (kg, grains of ``density`` kg/m³) first reaches ``mass``."""
    return sample_volume(gsd, mass / density, rng)


def sample_bed_height(
    gsd, height: float, area: float, rng: np.random.Generator, porosity: float = 0.4
) -> np.ndarray:
    """Diameters for a bed of ``height`` (m) over horizontal ``area`` (m²) at an *assumed* ``porosity``:
    solid volume = height · area · (1 − porosity). The real bed height differs by as much as the real
    porosity differs from the assumed one."""
    if not (0 <= porosity < 1):
        raise ValueError(f"porosity = {porosity}: must be in [0, 1)")
    return sample_volume(gsd, height * area * (1.0 - porosity), rng)


# ---------------------------------------------------------------------------------------------------------
# helpers


def d_min(gsd) -> float:
    """Smallest diameter the distribution can produce (m)."""
    if isinstance(gsd, UniformGSD):
        return gsd.d
    if isinstance(gsd, SizesGSD):
        return min(d for d, f in zip(gsd.diameters, gsd.fractions, strict=True) if f > 0)
    if isinstance(gsd, DiscreteGSD):
        return min(gsd.edges[i] for i, f in enumerate(gsd.fractions) if f > 0)
    return gsd.limits()[0] if gsd.sigma_g > 1 else gsd.d_m


def d_max(gsd) -> float:
    """Largest diameter the distribution can produce (m)."""
    if isinstance(gsd, UniformGSD):
        return gsd.d
    if isinstance(gsd, SizesGSD):
        return max(d for d, f in zip(gsd.diameters, gsd.fractions, strict=True) if f > 0)
    if isinstance(gsd, DiscreteGSD):
        return max(gsd.edges[i + 1] for i, f in enumerate(gsd.fractions) if f > 0)
    return gsd.limits()[1] if gsd.sigma_g > 1 else gsd.d_m


def class_mass_fractions(diameters, edges) -> np.ndarray:
    """Mass (= volume, one density) fraction of a sample in each class [edges[i], edges[i+1]).
    Grains outside the edges are ignored; the last class includes its upper edge."""
    d = np.asarray(diameters, dtype=float)
    e = np.asarray(edges, dtype=float)
    v = d**3
    k = np.searchsorted(e, d, side="right") - 1
    k[d == e[-1]] = len(e) - 2
    ok = (k >= 0) & (k < len(e) - 1)
    m = np.bincount(k[ok], weights=v[ok], minlength=len(e) - 1)
    tot = m.sum()
    return m / tot if tot > 0 else m


def characteristic_diameter(diameters, percent: float, basis: str = "mass") -> float:
    """D_p: the diameter than which ``percent`` % of the sample (by mass, or by count) is finer,
    interpolated linearly in ln d between grains."""
    if not (0 <= percent <= 100):
        raise ValueError(f"percent = {percent}: must be in [0, 100]")
    d = np.sort(np.asarray(diameters, dtype=float))
    if d.size == 0:
        raise ValueError("empty sample")
    w = d**3 if basis == "mass" else np.ones_like(d)
    c = np.cumsum(w)
    c = (c - 0.5 * w) / c[-1]  # mid-point plotting positions
    return float(np.exp(np.interp(percent / 100.0, c, np.log(d))))


def characteristic_diameters(diameters, percents=(10, 16, 50, 84, 90), basis: str = "mass") -> dict:
    """{"D10": ..., "D50": ...} for the given percentages."""
    return {f"D{p:g}": characteristic_diameter(diameters, p, basis) for p in percents}


def gsd_mass_percentile(gsd, percent: float) -> float:
    """D_p by mass (m) of a distribution: the diameter than which ``percent`` % of the mass is finer.

    Log-normal: the mass distribution of a log-normal number distribution is log-normal with the same σ_g
    and median d_m (basis "mass") or d_n·exp(3 ln²σ_g) (basis "count", Hatch–Choate), and truncating one
    truncates the other at the same diameters, so D_p = exp(μ + s Φ⁻¹(Φ(a) + p (Φ(b) − Φ(a)))) with
    a, b the truncation limits in standard units — exact. Uniform: d. Others: from 200 000 grains sampled
    with a fixed seed (:func:`characteristic_diameter`, mass basis), so the value is the same every call.

    Parameters
    ----------
    gsd : UniformGSD, SizesGSD, DiscreteGSD or LogNormalGSD
        The distribution (diameters in m).
    percent : float
        p, in (0, 100) (% of the mass finer).

    Returns
    -------
    float
        D_p in m.

    Raises
    ------
    ValueError
        If ``percent`` is not in (0, 100).
    """
    if not (0.0 < percent < 100.0):
        raise ValueError(f"percent = {percent}: must be in (0, 100)")
    if isinstance(gsd, UniformGSD):
        return gsd.d
    if isinstance(gsd, LogNormalGSD):
        if gsd.sigma_g == 1.0:
            return gsd.d_m
        s = math.log(gsd.sigma_g)
        mu = math.log(gsd.d_m) + (3.0 * s * s if gsd.basis == "count" else 0.0)
        lo, hi = gsd.limits()
        a, b = ndtr((math.log(lo) - mu) / s), ndtr((math.log(hi) - mu) / s)
        return float(math.exp(mu + s * ndtri(a + percent / 100.0 * (b - a))))
    d = sample_count(gsd, _PERCENTILE_SAMPLE_N, np.random.default_rng(20100402))
    return characteristic_diameter(d, percent, basis="mass")


def geometric_stats(diameters, basis: str = "mass") -> tuple[float, float]:
    """(geometric mean, geometric standard deviation) of a sample, weighted by mass or by count."""
    d = np.asarray(diameters, dtype=float)
    w = d**3 if basis == "mass" else np.ones_like(d)
    ln = np.log(d)
    mu = np.average(ln, weights=w)
    var = np.average((ln - mu) ** 2, weights=w)
    return float(math.exp(mu)), float(math.exp(math.sqrt(var)))
