"""Grain-size conventions and statistics of one sample, the way sedimentologists write them.

Diameters at this interface are in **mm** (as sieve tables are); the conversions to metres are explicit.

The grain-size scales (φ, ψ, Delft3D's φ of D in m) and the sorting conversions are
:mod:`gravelbed.grains.scales`, re-exported here.

A sample is held as mass fractions in classes [edges[i], edges[i+1]) (mm). Within a class the cumulative
curve is taken linear in log D (= linear in φ): percentiles, the fraction finer than a size and re-binning
onto other classes all interpolate the % finer curve log-linearly between class edges. That is what G2Sd
(Fournier et al. 2014, R package, ``.percentile`` in ``R/G2Sd-internal.R``: linear in φ between the
cumulative points) and Parker's GSD calculator (Parker 2004 e-book, Python port ``mperignon/STR_python``
``STR_code/GSD_calculator.py``: linear in ψ) do, and it reproduces the percentiles of a GRADISTAT v9.1
run transcribed in the tests of ``d-handy/SedStat`` (``tests/test_statistics.py``) to 1e-6 — as do the
moments and Folk & Ward measures below (tests/test_grainsize.py).

Statistics:

* Folk & Ward (1957) graphical measures from φ5 … φ95 (φx is the φ value at x % cumulative *coarser*,
  i.e. φ of D(100−x)), with the verbal classes of Blott & Pye (2001) as G2Sd codes them (``.fowa.stat``).
  Folk, R.L. & Ward, W.C. (1957) Brazos River bar: a study in the significance of grain size parameters.
  J. Sediment. Petrol. 27(1), 3–26. Blott, S.J. & Pye, K. (2001) GRADISTAT: a grain size distribution and
  statistics package for the analysis of unconsolidated sediments. Earth Surf. Process. Landf. 26,
  1237–1248, doi:10.1002/esp.261.
* Method of moments, arithmetic (mm, arithmetic class mid-points), geometric (mm, log mid-points
  √(lo·hi)) and logarithmic (φ, φ mid-points), the three kinds GRADISTAT reports (Blott & Pye 2001;
  the paper's table of formulas was not reachable, the definitions are the standard moment sums).
  With log mid-points the geometric and logarithmic moments are the same numbers on two scales:
  σg = 2^σφ, Sk_g = −Sk_φ, K_g = K_φ. Kurtosis is not the excess (3 for a normal distribution).
* D10 … D90, Cu = D60/D10 and Cc = D30²/(D10·D60) (the uniformity and curvature coefficients of the
  Unified Soil Classification, ASTM D2487).

Size (~780 lines, over the package's ~600, a quarter of them the numpydoc sections of the constructors):
one job, one type. ``GrainSizeSample`` is built from four kinds of description (class fractions, % finer,
sieve masses, percentiles) and answers every statistic of the sample; the constructors share its
normalisation and checks, and the statistics read its one internal curve, so they are read and changed
together. The scales it speaks in have another user (:mod:`gravelbed.grains.statistics`) and their own
module, :mod:`gravelbed.grains.scales`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .scales import (
    LOG2_MM_PER_M,
    delft3d_mixture_sorting,
    delft3d_phi_from_m,
    ln_sigma_g_from_sigma_phi,
    m_from_delft3d_phi,
    mm_from_phi,
    mm_from_psi,
    phi_from_mm,
    psi_from_mm,
    sigma_g_from_sigma_phi,
    sigma_phi_from_ln_sigma_g,
    sigma_phi_from_sigma_g,
)

__all__ = [
    "FRACTION_SUM_TOL",
    "LOG2_MM_PER_M",
    "GrainSizeSample",
    "GrainSizeWarning",
    "phi_from_mm",
    "mm_from_phi",
    "psi_from_mm",
    "mm_from_psi",
    "delft3d_phi_from_m",
    "m_from_delft3d_phi",
    "sigma_g_from_sigma_phi",
    "sigma_phi_from_sigma_g",
    "ln_sigma_g_from_sigma_phi",
    "sigma_phi_from_ln_sigma_g",
    "delft3d_mixture_sorting",
    "folk_ward_classes",
]

FRACTION_SUM_TOL = 1e-3  # class fractions must sum to 1 within this


class GrainSizeWarning(UserWarning):
    """Input was repaired (masses normalised, a curve extended to 0 % or 100 %)."""


# --------------------------------------------------------------------------------------------
# Folk & Ward verbal classes (Blott & Pye 2001; limits as coded in G2Sd's .fowa.stat)
# --------------------------------------------------------------------------------------------

_MEAN_CLASSES = (  # upper φ limit (inclusive) -> name
    (-5.0, "very coarse gravel"),
    (-4.0, "coarse gravel"),
    (-3.0, "medium gravel"),
    (-2.0, "fine gravel"),
    (-1.0, "very fine gravel"),
    (0.0, "very coarse sand"),
    (1.0, "coarse sand"),
    (2.0, "medium sand"),
    (3.0, "fine sand"),
    (4.0, "very fine sand"),
    (5.0, "very coarse silt"),
    (6.0, "coarse silt"),
    (7.0, "medium silt"),
    (8.0, "fine silt"),
    (9.0, "very fine silt"),
)
_SORTING_CLASSES = (  # upper σφ limit (exclusive)
    (0.35, "very well sorted"),
    (0.50, "well sorted"),
    (0.70, "moderately well sorted"),
    (1.00, "moderately sorted"),
    (2.00, "poorly sorted"),
    (4.00, "very poorly sorted"),
)
_KURTOSIS_CLASSES = (  # upper limit
    (0.67, "very platykurtic", False),
    (0.90, "platykurtic", False),
    (1.11, "mesokurtic", True),
    (1.50, "leptokurtic", True),
    (3.00, "very leptokurtic", True),
)


def folk_ward_classes(mean_phi: float, sorting_phi: float, skewness: float, kurtosis: float) -> dict:
    """Verbal classes of Folk & Ward measures (φ scale; positive skewness = fine-skewed)."""
    mean = next((n for hi, n in _MEAN_CLASSES if mean_phi <= hi), "clay")
    sort = next((n for hi, n in _SORTING_CLASSES if sorting_phi < hi), "extremely poorly sorted")
    if skewness >= 0.3:
        skew = "very fine skewed"
    elif skewness >= 0.1:
        skew = "fine skewed"
    elif skewness > -0.1:
        skew = "symmetrical"
    elif skewness > -0.3:
        skew = "coarse skewed"
    else:
        skew = "very coarse skewed"
    kurt = "extremely leptokurtic"
    for hi, name, inclusive in _KURTOSIS_CLASSES:
        if kurtosis < hi or (inclusive and kurtosis == hi):
            kurt = name
            break
    return {"mean": mean, "sorting": sort, "skewness": skew, "kurtosis": kurt}


# --------------------------------------------------------------------------------------------
# the sample
# --------------------------------------------------------------------------------------------


def _as_1d(values, name: str) -> np.ndarray:
    try:
        a = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be numbers, got {values!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: must be finite numbers, got {a.tolist()}")
    return a


def _check_increasing(a: np.ndarray, name: str) -> None:
    if np.any(a <= 0):
        raise ValueError(f"{name}: sizes must be > 0 mm, got {a.tolist()}")
    bad = np.nonzero(np.diff(a) <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        raise ValueError(
            f"{name}: must be strictly increasing, but {name}[{i}] = {a[i]:g} "
            f"≤ {name}[{i - 1}] = {a[i - 1]:g}"
        )


@dataclass(frozen=True)
class GrainSizeSample:
    """Mass fractions of one sample in classes [edges_mm[i], edges_mm[i+1]).

    ``edges_mm``: n+1 strictly increasing class edges (mm); ``fractions``: n mass fractions ≥ 0 summing
    to 1 within ±1e-3 (stored normalised). Build one with a ``from_*`` constructor.
    """

    edges_mm: tuple[float, ...]
    fractions: tuple[float, ...]
    name: str = "sample"
    source: str = "classes"
    notes: tuple[str, ...] = field(default=(), compare=False)
    file: str = field(default="", compare=False)  # the file it was read from, if any

    def __post_init__(self) -> None:
        e = _as_1d(self.edges_mm, "edges_mm")
        f = _as_1d(self.fractions, "fractions")
        if e.size < 2:
            raise ValueError(f"edges_mm: need at least 2 class edges, got {e.size}")
        _check_increasing(e, "edges_mm")
        if f.size != e.size - 1:
            raise ValueError(
                f"fractions: {f.size} values, but {e.size} edges_mm make {e.size - 1} classes "
                "(give one fraction per class)"
            )
        if np.any(f < 0):
            raise ValueError(f"fractions: must be ≥ 0, got {f.tolist()}")
        s = math.fsum(f.tolist())
        if abs(s - 1.0) > FRACTION_SUM_TOL:
            raise ValueError(
                f"fractions: sum to {s:.6g}, must sum to 1 (± {FRACTION_SUM_TOL:g}); "
                "for masses use GrainSizeSample.from_class_masses or from_sieve"
            )
        object.__setattr__(self, "edges_mm", tuple(e.tolist()))
        object.__setattr__(self, "fractions", tuple((f / s).tolist()))

    # ---- constructors ------------------------------------------------------------------------
    @classmethod
    def from_class_fractions(cls, edges_mm, fractions, name: str = "sample") -> GrainSizeSample:
        """Class edges (mm, n+1) and mass fractions (n) summing to 1 ± 1e-3.

        Parameters
        ----------
        edges_mm : array_like
            n+1 strictly increasing class edges, mm.
        fractions : array_like
            n mass fractions ≥ 0 (−), summing to 1 ± 1e-3 (stored normalised).
        name : str
            The sample's name in tables and messages.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            If the edges do not increase, the counts do not match, a fraction is negative or the sum is
            off; the message names the argument.
        """
        return cls(tuple(_as_1d(edges_mm, "edges_mm")), tuple(_as_1d(fractions, "fractions")), name)

    @classmethod
    def from_class_masses(cls, edges_mm, masses, name: str = "sample") -> GrainSizeSample:
        """Class edges (mm) and masses per class (any unit, ≥ 0), normalised to fractions.

        Parameters
        ----------
        edges_mm : array_like
            n+1 strictly increasing class edges, mm.
        masses : array_like
            n masses ≥ 0, any one unit (g, kg, ...), not all 0.
        name : str
            The sample's name.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            For a negative or all-zero mass, or edges as :meth:`from_class_fractions`.
        """
        m = _as_1d(masses, "masses")
        if np.any(m < 0):
            raise ValueError(f"masses: must be ≥ 0, got {m.tolist()}")
        if m.sum() <= 0:
            raise ValueError("masses: total is 0")
        return cls(tuple(_as_1d(edges_mm, "edges_mm")), tuple(m / m.sum()), name, "class masses")

    @classmethod
    def from_representative_diameters(cls, diameters_mm, fractions, name: str = "sample") -> GrainSizeSample:
        """Representative diameters (mm, increasing) with mass fractions.

        Each diameter is taken as the log mid-point of its class: inner edges are the geometric means of
        neighbouring diameters, the outer edges mirror them (d0²/e1, dn²/en), so the geometric moments
        of the sample use exactly these diameters. A single diameter gets the class [d·2^−¼, d·2^¼].

        Parameters
        ----------
        diameters_mm : array_like
            Strictly increasing representative diameters, mm.
        fractions : array_like
            One mass fraction (−) per diameter, summing to 1 ± 1e-3.
        name : str
            The sample's name.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            If there is no diameter, they do not increase, or the fractions are as
            :meth:`from_class_fractions` refuses.
        """
        d = _as_1d(diameters_mm, "diameters_mm")
        if d.size == 0:
            raise ValueError("diameters_mm: empty")
        _check_increasing(d, "diameters_mm")
        if d.size == 1:
            e = np.array([d[0] * 2**-0.25, d[0] * 2**0.25])
        else:
            inner = np.sqrt(d[:-1] * d[1:])
            e = np.concatenate([[d[0] ** 2 / inner[0]], inner, [d[-1] ** 2 / inner[-1]]])
        return cls(tuple(e), tuple(_as_1d(fractions, "fractions")), name, "representative diameters")

    @classmethod
    def from_percent_finer(
        cls,
        sizes_mm,
        percent_finer,
        name: str = "sample",
        lower_mm: float | None = None,
        upper_mm: float | None = None,
    ) -> GrainSizeSample:
        """A cumulative curve: sizes (mm) and % finer (0–100, non-decreasing with size).

        If the curve does not start at 0 %, a point at 0 % is added at ``lower_mm`` or, by default,
        where the straight line through the two finest points (in log D) reaches 0 % — the rule of
        Parker's GSD calculator (Parker 2004, 1D Sediment Transport Morphodynamics, e-book ch. 2; Python
        port ``mperignon/STR_python`` ``STR_code/GSD_calculator.py``) — but not more than 4 φ (a factor
        16) below the finest size, where a nearly flat end of the curve would put it (a flat curve gets one
        step below, the step being the ratio of the two finest sizes). If it does not end at 100 %, a point
        at 100 % is added at ``upper_mm`` or, by default, one step above the coarsest point, the step
        being the ratio of the two coarsest sizes (Parker's calculator uses the next whole-ψ size instead,
        which makes a 63–64 mm class above a 63 mm sieve). Each extension gives a
        :class:`GrainSizeWarning` and a note.

        Parameters
        ----------
        sizes_mm : array_like
            At least two distinct sizes, mm (any order; sorted here).
        percent_finer : array_like
            % of the mass finer than each size, 0–100, non-decreasing with size.
        name : str
            The sample's name.
        lower_mm, upper_mm : float, optional
            Where the curve reaches 0 % and 100 % when it does not (mm); default by the rules above.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            For fewer than two or repeated sizes, a % finer outside 0–100, decreasing or 0 everywhere, or
            ``lower_mm``/``upper_mm`` on the wrong side of the curve.
        """
        s = _as_1d(sizes_mm, "sizes_mm")
        p = _as_1d(percent_finer, "percent_finer")
        if s.size != p.size:
            raise ValueError(f"percent_finer: {p.size} values for {s.size} sizes_mm")
        if s.size < 2:
            raise ValueError("sizes_mm: a cumulative curve needs at least 2 points")
        order = np.argsort(s)
        s, p = s[order], p[order]
        _check_increasing(s, "sizes_mm")
        if np.any(p < 0) or np.any(p > 100.0 + 1e-9):
            raise ValueError(f"percent_finer: must lie in [0, 100], got {p.tolist()}")
        if np.any(np.diff(p) < 0):
            i = int(np.nonzero(np.diff(p) < 0)[0][0]) + 1
            raise ValueError(
                f"percent_finer: must not decrease with size, but {p[i]:g} % at {s[i]:g} mm < "
                f"{p[i - 1]:g} % at {s[i - 1]:g} mm"
            )
        F = np.clip(p / 100.0, 0.0, 1.0)
        if F[-1] <= 0:
            raise ValueError("percent_finer: the curve is 0 % everywhere")
        notes: list[str] = []
        if F[0] > 0:
            how = ""
            if lower_mm is None:
                k = int(np.argmax(F > F[0]))  # first point above the finest value
                if k == 0:  # a flat curve: one step below, as at the top
                    lo, how = s[0] * s[0] / s[1], " (flat curve: one step below)"
                else:
                    psi = math.log2(s[k]) + (math.log2(s[0]) - math.log2(s[k])) / (F[0] - F[k]) * (0.0 - F[k])
                    lo = 2.0**psi
                    if lo < s[0] / 16.0:
                        lo, how = s[0] / 16.0, " (extrapolation limited to 4 φ below the finest size)"
            else:
                lo = float(lower_mm)
            if not (0 < lo < s[0]):
                raise ValueError(f"lower_mm = {lo:g}: must lie in (0, {s[0]:g}) mm")
            notes.append(
                f"{100 * F[0]:.4g} % finer than {s[0]:g} mm put in the class {lo:.4g}–{s[0]:g} mm{how}"
            )
            s, F = np.concatenate([[lo], s]), np.concatenate([[0.0], F])
        else:
            first = int(np.nonzero(F > 0)[0][0]) if np.any(F > 0) else F.size - 1
            s, F = s[max(first - 1, 0) :], F[max(first - 1, 0) :]
        if F[-1] < 1.0:
            hi = float(upper_mm) if upper_mm is not None else s[-1] * s[-1] / s[-2]
            if not hi > s[-1]:
                raise ValueError(f"upper_mm = {hi:g}: must be larger than {s[-1]:g} mm")
            notes.append(
                f"{100 * (1 - F[-1]):.4g} % coarser than {s[-1]:g} mm put in the class {s[-1]:g}–{hi:.4g} mm"
            )
            s, F = np.concatenate([s, [hi]]), np.concatenate([F, [1.0]])
        else:
            last = int(np.nonzero(F >= 1.0)[0][0])
            s, F = s[: last + 1], F[: last + 1]
        for n in notes:
            warnings.warn(f"{name}: {n}", GrainSizeWarning, stacklevel=2)
        return cls(tuple(s), tuple(np.diff(F)), name, "percent finer", tuple(notes))

    @classmethod
    def from_sieve(
        cls,
        apertures_mm,
        retained,
        pan: float = 0.0,
        name: str = "sample",
        lower_mm: float | None = None,
        upper_mm: float | None = None,
    ) -> GrainSizeSample:
        """A sieve table: apertures (mm, any order) with the mass retained on each sieve, and the mass in
        the pan. Mass retained on a sieve lies between its aperture and the next larger one; the pan
        (finer than the smallest aperture) and the mass on the top sieve become end classes by the rules
        of :meth:`from_percent_finer` (or ``lower_mm``/``upper_mm``). Masses ≥ 0, any unit.

        Parameters
        ----------
        apertures_mm : array_like
            Sieve apertures, mm, any order, no two equal.
        retained : array_like
            Mass retained on each sieve (same order), ≥ 0, any one unit.
        pan : float
            Mass in the pan (finer than the smallest aperture), same unit.
        name : str
            The sample's name.
        lower_mm, upper_mm : float, optional
            Lower bound of the pan class and upper bound of the top class, mm (default as
            :meth:`from_percent_finer`).

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            If the counts differ, a mass is negative, the total is 0 or two apertures are equal.
        """
        a = _as_1d(apertures_mm, "apertures_mm")
        m = _as_1d(retained, "retained")
        if a.size != m.size:
            raise ValueError(f"retained: {m.size} masses for {a.size} apertures_mm")
        if np.any(m < 0) or pan < 0:
            raise ValueError(f"retained: masses must be ≥ 0, got {m.tolist()} (pan {pan:g})")
        total = float(m.sum()) + float(pan)
        if total <= 0:
            raise ValueError("retained: total mass is 0")
        order = np.argsort(a)
        a, m = a[order], m[order]
        _check_increasing(a, "apertures_mm")
        finer = (float(pan) + np.concatenate([[0.0], np.cumsum(m)[:-1]])) / total
        finer[np.cumsum(m[::-1])[::-1] == 0] = 1.0  # nothing on this sieve or above: exactly 100 % finer
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", GrainSizeWarning)
            if a.size == 1:  # one sieve: pan and top class only
                lo = lower_mm if lower_mm is not None else a[0] / 2.0
                hi = upper_mm if upper_mm is not None else 2.0 * a[0]
                smp = cls.from_percent_finer([lo, a[0], hi], [0.0, 100 * finer[0], 100.0], name)
            else:
                smp = cls.from_percent_finer(a, 100 * finer, name, lower_mm, upper_mm)
        for w in caught:
            warnings.warn(w.message, w.category, stacklevel=2)
        return cls(smp.edges_mm, smp.fractions, name, "sieve", smp.notes)

    @classmethod
    def from_percentiles(
        cls,
        percentiles: Mapping[float, float],
        name: str = "sample",
        method: str = "lognormal",
        lower_mm: float | None = None,
        upper_mm: float | None = None,
    ) -> GrainSizeSample:
        """Percentiles {p: D_p in mm} (p % finer, e.g. {16: 2.1, 50: 6.3, 84: 19.0}).

        ``method="lognormal"`` (default): ln D_p = μ + σ·z_p, z_p = Φ⁻¹(p/100). A given D50 is kept
        exactly (μ = ln D50, σ fitted by least squares through it, exact for one more percentile); without
        a D50 both are fitted by least squares (exact for two percentiles). The fit is discretised in ¼-φ
        classes over μ ± 4σ (99.994 % of the mass; the truncated tails are renormalised). With more
        percentiles than the fit has free parameters, the largest misfit |D_fit/D_given − 1| goes into a
        note and a :class:`GrainSizeWarning`. ``method="interpolate"``: the percentiles are taken as
        points of the % finer curve, extended to 0 % and 100 % as in :meth:`from_percent_finer`.

        Parameters
        ----------
        percentiles : mapping of float to float
            {p: D_p}: at least two, p in (0, 100) (% finer), D_p in mm, increasing with p.
        name : str
            The sample's name.
        method : {"lognormal", "interpolate"}
            A log-normal fit, or the points of the curve (see above).
        lower_mm, upper_mm : float, optional
            For ``"interpolate"``: where the curve reaches 0 % and 100 %, mm.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            For fewer than two percentiles, p outside (0, 100), D_p not increasing with p, an unknown
            ``method``, or a fit without spread.
        """
        if len(percentiles) < 2:  # numbers as D50=16, never their reprs ({np.float64(50.0): ...})
            given = ", ".join(f"D{float(pk):g}={float(dk):g}" for pk, dk in percentiles.items()) or "none"
            raise ValueError(f"percentiles: need at least 2 (e.g. D16 and D84), got {given}")
        p = _as_1d(list(percentiles.keys()), "percentiles (p)")
        d = _as_1d(list(percentiles.values()), "percentiles (D_p)")
        if np.any((p <= 0) | (p >= 100)):
            raise ValueError(f"percentiles: p must lie in (0, 100), got {p.tolist()}")
        order = np.argsort(p)
        p, d = p[order], d[order]
        if np.any(d <= 0) or np.any(np.diff(d) <= 0):
            raise ValueError(
                "percentiles: D_p must be > 0 and increase with p, got "
                + ", ".join(f"D{pk:g}={dk:g}" for pk, dk in zip(p.tolist(), d.tolist(), strict=True))
            )
        if method == "interpolate":
            s = cls.from_percent_finer(d, p, name, lower_mm, upper_mm)
            return cls(s.edges_mm, s.fractions, name, "percentiles (interpolated)", s.notes)
        if method != "lognormal":
            raise ValueError(f"method = {method!r}: must be 'lognormal' or 'interpolate'")
        from scipy.special import ndtri

        z = ndtri(p / 100.0)
        y = np.log(d)
        at50 = np.isclose(p, 50.0, rtol=0, atol=1e-12)
        if at50.any():
            mu = float(y[at50][0])
            zo, yo = z[~at50], y[~at50] - mu
            sigma = float(zo @ yo / (zo @ zo))
            free = 1
            how = f"log-normal through the given D50 = {d[at50][0]:.4g} mm"
        else:
            A = np.column_stack([np.ones_like(z), z])
            (mu, sigma), *_ = np.linalg.lstsq(A, y, rcond=None)
            mu, sigma = float(mu), float(sigma)
            free = 2
            how = "log-normal fitted by least squares (no D50 given)"
        if not sigma > 0:
            raise ValueError("percentiles: the fitted log-normal has no spread")
        fit = np.exp(mu + sigma * z)
        rel = np.where(at50, 0.0, fit / d - 1.0)  # D50 is exact by construction when given
        notes: tuple[str, ...] = ()
        if p.size > free:
            k = int(np.argmax(np.where(at50, -1.0, np.abs(rel))))
            msg = (
                f"{how}, σg = {math.exp(sigma):.4g}: largest misfit D{p[k]:g} = {fit[k]:.4g} mm for the "
                f"given {d[k]:.4g} mm ({100 * rel[k]:+.2f} %)"
            )
            notes = (msg,)
            if abs(rel[k]) > 1e-6:  # a log-normal sample gives back its own percentiles: no warning
                warnings.warn(f"{name}: {msg}", GrainSizeWarning, stacklevel=2)
        s = cls.lognormal(math.exp(mu), math.exp(sigma), name=name, source="percentiles (log-normal fit)")
        return cls(s.edges_mm, s.fractions, name, s.source, notes)

    @classmethod
    def lognormal(
        cls,
        d_g_mm: float,
        sigma_g: float,
        name: str = "sample",
        span: float = 4.0,
        source: str = "log-normal",
        step_phi: float = 0.25,
    ) -> GrainSizeSample:
        """A log-normal (by mass) with median ``d_g_mm`` and geometric standard deviation ``sigma_g``,
        in classes ``step_phi`` φ wide (¼ φ by default) centred on the median over ± ``span`` standard
        deviations; the tails beyond are cut off and the fractions renormalised.

        Parameters
        ----------
        d_g_mm : float
            Median (geometric mean) diameter by mass, mm, > 0.
        sigma_g : float
            Geometric standard deviation (−), > 1.
        name : str
            The sample's name.
        span : float
            Half-width of the classes' range in standard deviations (> 0).
        source : str
            How the sample was made (recorded in ``source``).
        step_phi : float
            Class width in φ units, in (0, 1].

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            If ``d_g_mm`` ≤ 0, ``sigma_g`` ≤ 1, ``span`` ≤ 0 or ``step_phi`` outside (0, 1].
        """
        if not (d_g_mm > 0 and sigma_g > 1):
            raise ValueError(f"log-normal: need d_g_mm > 0 and sigma_g > 1, got {d_g_mm}, {sigma_g}")
        if not (0 < step_phi <= 1 and span > 0):
            raise ValueError(f"log-normal: need 0 < step_phi ≤ 1 and span > 0, got {step_phi}, {span}")
        s_phi = math.log2(sigma_g)
        k = max(2, math.ceil(span * s_phi / step_phi))
        phi_edges = -math.log2(d_g_mm) + step_phi * np.arange(-k, k + 1)
        edges = np.sort(mm_from_phi(phi_edges))
        from scipy.special import ndtr

        cdf = ndtr(np.log(edges / d_g_mm) / math.log(sigma_g))
        f = np.diff(cdf)
        return cls(tuple(edges), tuple(f / f.sum()), name, source)

    @classmethod
    def from_gsd(cls, gsd, name: str = "sample") -> GrainSizeSample:
        """From a scenario's :class:`gravelbed.grains.distributions.DiscreteGSD` (edges in m).

        Parameters
        ----------
        gsd : DiscreteGSD
            Sieve classes with edges in m (converted to mm here).
        name : str
            The sample's name.

        Returns
        -------
        GrainSizeSample

        Raises
        ------
        ValueError
            If ``gsd`` is another kind of distribution.
        """
        from .distributions import DiscreteGSD

        if not isinstance(gsd, DiscreteGSD):
            raise ValueError(f"gsd: only a DiscreteGSD (sieve classes) converts, got {type(gsd).__name__}")
        return cls(tuple(1000.0 * np.asarray(gsd.edges)), tuple(gsd.fractions), name, "scenario gsd")

    def to_gsd(self):
        """This sample as a scenario :class:`gravelbed.grains.distributions.DiscreteGSD` (edges in m),
        ready to pack."""
        from .distributions import DiscreteGSD

        return DiscreteGSD(edges=(self.edges / 1000.0).tolist(), fractions=list(self.fractions))

    # ---- curve ---------------------------------------------------------------------------------
    @property
    def n_classes(self) -> int:
        return len(self.fractions)

    @property
    def edges(self) -> np.ndarray:
        return np.asarray(self.edges_mm)

    @property
    def f(self) -> np.ndarray:
        return np.asarray(self.fractions)

    @property
    def diameters_mm(self) -> np.ndarray:
        """Representative (log mid-point) diameter √(lo·hi) of every class, mm."""
        e = self.edges
        return np.sqrt(e[:-1] * e[1:])

    @property
    def cumulative(self) -> np.ndarray:
        """Fraction finer at every class edge (0 … 1)."""
        return np.concatenate([[0.0], np.cumsum(self.f)]).clip(0.0, 1.0)

    def fraction_finer(self, size_mm) -> np.ndarray | float:
        """Fraction of the mass finer than ``size_mm`` (log-linear between edges; 0 / 1 outside)."""
        x = np.log(np.asarray(size_mm, dtype=np.float64))
        out = np.interp(x, np.log(self.edges), self.cumulative, left=0.0, right=1.0)
        return float(out) if out.ndim == 0 else out

    def percentile(self, p: float) -> float:
        """D_p (mm): the size than which p % of the mass is finer, p in [0, 100]."""
        if not (0 <= p <= 100):
            raise ValueError(f"percentile p = {p}: must lie in [0, 100]")
        q = p / 100.0
        F = self.cumulative
        e = self.edges
        j = int(np.argmax(F >= q - 1e-12))
        if j == 0:
            return float(e[0])
        t = (q - F[j - 1]) / (F[j] - F[j - 1])
        return float(math.exp(math.log(e[j - 1]) + min(max(t, 0.0), 1.0) * math.log(e[j] / e[j - 1])))

    def percentiles(self, ps: Sequence[float] = (10, 16, 30, 50, 60, 84, 90)) -> dict[str, float]:
        return {f"D{p:g}": self.percentile(p) for p in ps}

    def class_fractions(self, inner_edges_mm) -> np.ndarray:
        """Mass fractions in the len(inner_edges)+1 classes d < e1, e1 ≤ d < e2, …, d ≥ ek (open ends),
        the way the surrogate's datasets classify (``gravelbed.learn.datasets``)."""
        e = _as_1d(inner_edges_mm, "inner_edges_mm")
        _check_increasing(e, "inner_edges_mm")
        F = np.atleast_1d(self.fraction_finer(e))
        return np.diff(np.concatenate([[0.0], F, [1.0]])).clip(0.0, None)

    # ---- statistics ----------------------------------------------------------------------------
    def folk_ward(self) -> dict[str, Any]:
        """Folk & Ward (1957) graphical mean M_G, inclusive sorting σ_I, skewness Sk_I and kurtosis K_G
        in φ units, with their verbal classes, and the geometric mean/sorting 2^−M_G mm, 2^σ_I."""
        ph = {x: -math.log2(self.percentile(100 - x)) for x in (5, 16, 25, 50, 75, 84, 95)}
        mean = (ph[16] + ph[50] + ph[84]) / 3.0
        sort = (ph[84] - ph[16]) / 4.0 + (ph[95] - ph[5]) / 6.6
        d1, d2 = ph[84] - ph[16], ph[95] - ph[5]
        skew = (
            (ph[16] + ph[84] - 2 * ph[50]) / (2 * d1) + (ph[5] + ph[95] - 2 * ph[50]) / (2 * d2)
            if d1 > 0 and d2 > 0
            else 0.0
        )
        iq = ph[75] - ph[25]
        kurt = d2 / (2.44 * iq) if iq > 0 else float("nan")
        out = {
            "mean_phi": mean,
            "sorting_phi": sort,
            "skewness": skew,
            "kurtosis": kurt,
            "mean_mm": 2.0**-mean,
            "sigma_g": 2.0**sort,
        }
        out["classes"] = folk_ward_classes(mean, sort, skew, kurt)
        return out

    def moments(self) -> dict[str, dict[str, float]]:
        """Method of moments (the three kinds of GRADISTAT): ``arithmetic`` (mm, arithmetic class mid-points),
        ``geometric`` (mm, log mid-points) and ``logarithmic`` (φ mid-points): mean, sorting,
        skewness, kurtosis each."""
        e, f = self.edges, self.f
        m_a = 0.5 * (e[:-1] + e[1:])
        m_phi = phi_from_mm(self.diameters_mm)

        def mom(x):
            mu = float(f @ x)
            var = float(f @ (x - mu) ** 2)
            sd = math.sqrt(max(var, 0.0))
            if sd > 0:
                sk = float(f @ (x - mu) ** 3) / sd**3
                ku = float(f @ (x - mu) ** 4) / sd**4
            else:
                sk, ku = 0.0, float("nan")
            return mu, sd, sk, ku

        a = mom(m_a)
        lg = mom(m_phi)
        return {
            "arithmetic": {"mean_mm": a[0], "sorting_mm": a[1], "skewness": a[2], "kurtosis": a[3]},
            "geometric": {
                "mean_mm": 2.0 ** -lg[0],
                "sigma_g": 2.0 ** lg[1],
                "skewness": -lg[2],
                "kurtosis": lg[3],
            },
            "logarithmic": {"mean_phi": lg[0], "sorting_phi": lg[1], "skewness": lg[2], "kurtosis": lg[3]},
        }

    def uniformity(self) -> dict[str, float]:
        """Cu = D60/D10 and Cc = D30²/(D10·D60)."""
        d10, d30, d60 = (self.percentile(p) for p in (10, 30, 60))
        return {"Cu": d60 / d10, "Cc": d30 * d30 / (d10 * d60)}

    def summary(self) -> dict[str, Any]:
        """Everything above as one flat dict (mm, φ) — the columns ``gravelbed porosity`` writes."""
        fw = self.folk_ward()
        mo = self.moments()
        out: dict[str, Any] = {"sample": self.name, "source": self.source, "n_classes": self.n_classes}
        out["d_min_mm"], out["d_max_mm"] = self.edges_mm[0], self.edges_mm[-1]
        out.update({f"{k}_mm": v for k, v in self.percentiles((10, 16, 25, 30, 50, 60, 75, 84, 90)).items()})
        out.update(self.uniformity())
        out.update({f"fw_{k}": v for k, v in fw.items() if k != "classes"})
        out.update({f"fw_class_{k}": v for k, v in fw["classes"].items()})
        for kind, vals in mo.items():
            out.update({f"moments_{kind}_{k}": v for k, v in vals.items()})
        return out
