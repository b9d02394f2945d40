"""Porosity predictors the surrogate is compared against: empirical formulas and packing models.

Everything is vectorised over rows (one row = one grain-size composition). Porosity n is the void
fraction (0–1); diameters are in mm where a formula was fitted in mm. Which published version of
each formula is implemented, how it was checked and where two public versions disagree is
written in ``docs/predictors.md``; the docstrings say it in short.

What each empirical predictor takes is declared in ``PREDICTOR_INPUTS`` (argument -> statistic id
of ``INPUT_STATISTICS``, with the units: D50 in **mm** for Komura, Carling & Reader, Wu & Wang);
``predict_empirical`` evaluates one from such statistics, ``empirical_statistics`` computes them
from class fractions and ``sample_statistics`` from a ``gravelbed.grains.sample.GrainSizeSample``.

Grain-size statistics from class fractions (used by ``gravelbed.learn.baselines``):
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
from typing import Any

import numpy as np

__all__ = [
    "PredictorValidityWarning",
    "class_bounds",
    "representative_diameters",
    "class_fraction_percentile",
    "fraction_finer",
    "sorting_phi",
    "grading_statistics",
    "komura",
    "carling_reader",
    "wu_wang",
    "wooster",
    "frings",
    "FRINGS_P_READINGS_MM",
    "EMPIRICAL_PREDICTORS",
    "INPUT_STATISTICS",
    "PREDICTOR_INPUTS",
    "empirical_statistics",
    "sample_statistics",
    "predict_empirical",
    "inside_validity",
    "yzs_filling",
    "yzs_occupation",
    "furnas_minimum_porosity",
    "lpm_binary",
    "lpm_porosity",
    "cpm_loosening",
    "cpm_wall",
    "cpm_virtual_packing_density",
    "cpm_porosity",
    "CPM_K_POURED",
    "CPM_K_VIBRATED",
]

# Compaction index K of de Larrard's CPM (Concrete Mixture Proportioning, 1999). Not checked against
# the book: 4.1 for simple pouring is unverified (one public code gives 4.5, which other restatements
# attribute to rodding); 4.75 for vibration is within the "4.5–4.75" a thesis quotes de Larrard as
# recommending for standard compaction; 9 for vibration + compression. See docs/predictors.md.
CPM_K_POURED = 4.1
CPM_K_VIBRATED = 4.75


class PredictorValidityWarning(UserWarning):
    """An empirical predictor is applied outside the range of the data it was fitted to."""


# --------------------------------------------------------------------------------------------
# grain-size statistics from class fractions
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# empirical predictors
# --------------------------------------------------------------------------------------------


def _warn_outside(name: str, x: np.ndarray, lo: float, hi: float, what: str, warn: bool) -> None:
    if warn:
        bad = (x < lo) | (x > hi)
        if np.any(bad):
            warnings.warn(
                f"{name}: {int(bad.sum())} of {x.size} values of {what} outside [{lo:g}, {hi:g}], "
                "the range this predictor is used for (see docs/predictors.md)",
                PredictorValidityWarning,
                stacklevel=3,
            )


def komura(d50_mm, warn: bool = False) -> np.ndarray:
    """Komura (1963): n = 0.245 + 0.0864 / (0.1·D50)^0.21, **D50 in mm**.

    Komura, S. (1963) Bulk properties of river bed sediments and its application to sediment
    hydraulics. Proc. 13th Japan National Congress for Applied Mechanics (pages not checked).
    The primary text was not reachable. Implemented as restated in public code: Marina (P. Milbradt,
    smile consult), ``SedimentModel2DData.getPorosityKomuraSimmons`` (D50 given in m and converted
    to mm before the same expression) — see docs/predictors.md. Flagged outside D50 ∈ [0.0625, 100] mm
    (a working range, not a published one).
    """
    d = np.asarray(d50_mm, dtype=np.float64)
    _warn_outside("Komura (1963)", d, 0.0625, 100.0, "D50 (mm)", warn)
    return 0.245 + 0.0864 / (0.1 * d) ** 0.21


def carling_reader(d50_mm, constant: float = -0.0333, warn: bool = False) -> np.ndarray:
    """Carling & Reader (1982): n = c + 0.4665 / D50^0.21, **D50 in mm**, c = −0.0333 (default).

    Carling, P.A. & Reader, N.A. (1982) Structure, composition and bulk properties of upland stream
    gravels. Earth Surf. Process. Landf. 7(4), 349–365, doi:10.1002/esp.3290070407.
    The primary text was not reachable. Two independent public codes use −0.0333 with D50 in mm:
    beatriznegreiros/sediment-analyst (``statistical_analyzer.py``, ``__porosity_carling``) and
    K. Schaefer's active-layer code (jphendricks/DOTLRT ``unused_code/def_2_alt.f90``,
    ``river_alt_from_deform``: ``-0.0333+0.4665/(1000*d50)**0.21``, d50 in m); no public source for
    the +0.0333 of the project notes was found. ``constant`` selects it. Fitted to upland (coarse)
    gravels: flagged outside D50 ∈ [2, 128] mm (a working range, not a published one).
    """
    d = np.asarray(d50_mm, dtype=np.float64)
    _warn_outside("Carling & Reader (1982)", d, 2.0, 128.0, "D50 (mm)", warn)
    return constant + 0.4665 / d**0.21


def wu_wang(d50_mm, warn: bool = False) -> np.ndarray:
    """Wu & Wang (2006): n = 0.13 + 0.21 / (D50 + 0.002)^0.21, **D50 in mm**.

    Wu, W. & Wang, S.S.Y. (2006) Formulas for sediment porosity and settling velocity.
    J. Hydraul. Eng. 132(8), 858–862, doi:10.1061/(ASCE)0733-9429(2006)132:8(858).
    A modification of Komura's (1963) form for the initial porosity of natural sediment from silt to
    gravel. Checked against the USACE Coastal Modeling System (erdc/cms2d,
    ``source/sediment/sed_lib.f90``, ``sed_poro_wu_wang``: "diam50 - Median grain size, mm") and two
    further public codes with identical constants (docs/predictors.md). Flagged outside
    D50 ∈ [0.001, 100] mm (a working range, not a published one).
    """
    d = np.asarray(d50_mm, dtype=np.float64)
    _warn_outside("Wu & Wang (2006)", d, 0.001, 100.0, "D50 (mm)", warn)
    return 0.13 + 0.21 / (d + 0.002) ** 0.21


def wooster(sigma, version: str = "geometric", warn: bool = False) -> np.ndarray:
    """Wooster et al. (2008): porosity of a gravel bed from its sorting.

    ``version="geometric"`` (default): n = 0.42·σg^(−0.458), σg = 2^σφ the geometric standard
    deviation (moments of φ over the size classes), σg ≥ 1;
    ``version="phi"``: n = 0.621·exp(−0.457·σ), σ = φ-unit moment standard deviation.
    Wooster, J.K., Dusterhoff, S.R., Cui, Y., Sklar, L.S., Dietrich, W.E. & Malko, M. (2008)
    Sediment supply and relative size distribution effects on fine sediment infiltration into
    immobile gravels. Water Resour. Res. 44, W03424, doi:10.1029/2006WR005815.
    The primary text was not reachable and the two public versions are different laws
    (2^(−0.458σφ) = exp(−0.317σφ)). The default is the one implemented in two morphodynamic codes (one
    implementer) with the sorting defined explicitly: SCHISM ``src/Sediment/sed_poro.F90``
    (``sed_comp_poro_noncoh``: ψ = log2(D50 of each class in mm), moment standard deviation,
    σg = 2^σ limited to [1, 4] "to remain in the range of values described by Wooster et al.
    (2008)", n = Awooster·σg^Bwooster) with Awooster = 0.42, Bwooster = −0.458 as the reference
    values in the MUSTANG sediment module's ``namsedim_poro`` defaults; it also gives n = 0.42 for
    a uniform bed, where the exponential form gives 0.621. The exponential form is the one in
    beatriznegreiros/sediment-analyst. Flagged outside σg ∈ [1, 4] (resp. σφ ∈ [0, 2]).
    """
    s = np.asarray(sigma, dtype=np.float64)
    if version == "geometric":
        _warn_outside("Wooster et al. (2008)", s, 1.0, 4.0, "σg", warn)
        return 0.42 * s ** (-0.458)
    if version == "phi":
        _warn_outside("Wooster et al. (2008)", s, 0.0, 2.0, "σφ", warn)
        return 0.621 * np.exp(-0.457 * s)
    raise ValueError(f"unknown Wooster version {version!r} (geometric | phi)")


FRINGS_P_READINGS_MM = (5.0, 0.5)
"""The two readings (mm) of the size that Frings et al. (2011)'s p is the fraction finer than: the primary
paper was not reached and the only public implementation supports both (docs/predictors.md). 5 mm: its
variable name ``cumulative_5mm`` (sediment-analyst ``__porosity_frings``). 0.5 mm: the row that code reads,
``cumulative_df.at[9, ...]``, which in the authors' own sieve template (``assets/template-sample-file.xlsx``
read by ``extract_df`` from sheet row 9 on: 250, 125, 63, 31.5, 16, 8, 4, 2, 1, 0.5, ... mm) is the
0.5 mm sieve — the template has no 5 mm sieve, so the name reads as "0.5 mm" without its "0.".
``gravelbed porosity`` shows both, flagged as ambiguous; ``gravelbed.learn.baselines`` and ``model-input`` use
the first (``PREDICTOR_INPUTS["frings"]["parameters"]``)."""


def frings(sigma_phi, p, warn: bool = False) -> np.ndarray:
    """Frings, Schüttrumpf & Vollmer (2011): n = 0.353 − 0.068·σφ + 0.146·p.

    σφ = moment standard deviation of φ over the size classes, p = a mass fraction (0–1) finer
    than a reference size. **The reference size of p is ambiguous**: the only public implementation
    (beatriznegreiros/sediment-analyst, ``__porosity_frings``) names it ``cumulative_5mm`` but reads the
    row of the 0.5 mm sieve of its own template (:data:`FRINGS_P_READINGS_MM`); ``gravelbed porosity``
    shows both readings, ``gravelbed.learn.baselines`` uses 5 mm (``frings_p_mm``).
    Frings, R.M., Schüttrumpf, H. & Vollmer, S. (2011) Verification of porosity predictors for
    fluvial sand-gravel deposits. Water Resour. Res. 47, W07525, doi:10.1029/2010WR009690.
    Derived for Rhine sand–gravel deposits; flagged outside σφ ∈ [0.5, 3.5] (a working range).
    """
    s = np.asarray(sigma_phi, dtype=np.float64)
    q = np.asarray(p, dtype=np.float64)
    _warn_outside("Frings et al. (2011)", s, 0.5, 3.5, "σφ", warn)
    return 0.353 - 0.068 * s + 0.146 * q


EMPIRICAL_PREDICTORS = {
    "Komura (1963)": komura,
    "Carling & Reader (1982)": carling_reader,
    "Wu & Wang (2006)": wu_wang,
    "Wooster et al. (2008)": wooster,
    "Frings et al. (2011)": frings,
}


# --------------------------------------------------------------------------------------------
# what each empirical predictor takes (machine-readable; gravelbed.learn.baselines and
# `gravelbed porosity` convert a sample to exactly these statistics)
# --------------------------------------------------------------------------------------------

INPUT_STATISTICS: dict[str, str] = {
    "d50_mm": "median diameter D50 in mm (50 % finer by mass = by solid volume), log-linear "
    "interpolation of the cumulative curve inside its class",
    "sigma_phi_moments": "moment standard deviation of φ = −log2(D / 1 mm) over the class φ "
    "mid-points (log2 of the geometric-mean class diameter √(lo·hi)), weighted by mass fractions; "
    "φ units. Not the Folk & Ward graphic σ_I, which no predictor here uses",
    "sigma_g_moments": "geometric standard deviation σg = 2**sigma_phi_moments (dimensionless, ≥ 1)",
    "fraction_finer": "mass fraction (0–1) finer than the size given by the entry's parameter "
    "p_size_mm, log-linear inside its class",
}

# key -> label (the row name in the baselines table), function name in this module, the keyword
# argument of that function -> statistic id (INPUT_STATISTICS), fixed keyword options, parameters of
# the conversion, the working validity range per statistic, and the verification status
# (docs/predictors.md has the sources and their exact locations).
PREDICTOR_INPUTS: dict[str, dict[str, Any]] = {
    "komura": {
        "label": "Komura (1963)",
        "function": "komura",
        "arguments": {"d50_mm": "d50_mm"},
        "options": {},
        "parameters": {},
        "validity": {"d50_mm": (0.0625, 100.0)},
        "status": "one public code restatement (Marina); primary not reached",
    },
    "carling_reader": {
        "label": "Carling & Reader (1982)",
        "function": "carling_reader",
        "arguments": {"d50_mm": "d50_mm"},
        "options": {"constant": -0.0333},
        "parameters": {},
        "validity": {"d50_mm": (2.0, 128.0)},
        "status": "two public codes agree on −0.0333 (sediment-analyst, def_2_alt.f90); primary not reached",
    },
    "wu_wang": {
        "label": "Wu & Wang (2006)",
        "function": "wu_wang",
        "arguments": {"d50_mm": "d50_mm"},
        "options": {},
        "parameters": {},
        "validity": {"d50_mm": (0.001, 100.0)},
        "status": "authoritative restatement (USACE CMS sed_lib.f90) + two public codes; primary not reached",
    },
    "wooster": {
        "label": "Wooster et al. (2008), σg",
        "function": "wooster",
        "arguments": {"sigma": "sigma_g_moments"},
        "options": {"version": "geometric"},
        "parameters": {},
        "validity": {"sigma_g_moments": (1.0, 4.0)},
        "status": "model-code restatement (SCHISM, MUSTANG); a second public version disagrees",
    },
    "wooster_phi": {
        "label": "Wooster et al. (2008), σφ",
        "function": "wooster",
        "arguments": {"sigma": "sigma_phi_moments"},
        "options": {"version": "phi"},
        "parameters": {},
        "validity": {"sigma_phi_moments": (0.0, 2.0)},
        "status": "the other public version (sediment-analyst); kept for comparison",
    },
    "frings": {
        "label": "Frings et al. (2011)",
        "function": "frings",
        "arguments": {"sigma_phi": "sigma_phi_moments", "p": "fraction_finer"},
        "options": {},
        "parameters": {"p_size_mm": 5.0},
        "validity": {"sigma_phi_moments": (0.5, 3.5)},
        "status": "ambiguous: the reference size of p (one public code: named 5 mm, reads 0.5 mm)",
    },
}


def empirical_statistics(
    F, edges_mm, lower_mm: float = 0.0625, upper_mm: float = 64.0, p_size_mm: float = 5.0
) -> dict[str, np.ndarray]:
    """Every statistic of INPUT_STATISTICS per row of class (mass or volume) fractions F."""
    st = grading_statistics(F, edges_mm, lower_mm, upper_mm)
    return {
        "d50_mm": st["D50"],
        "sigma_phi_moments": st["sigma_phi"],
        "sigma_g_moments": st["sigma_g"],
        "fraction_finer": fraction_finer(F, edges_mm, p_size_mm, lower_mm, upper_mm),
    }


def sample_statistics(sample, p_size_mm: float = 5.0) -> dict[str, float]:
    """The INPUT_STATISTICS of one ``gravelbed.grains.sample.GrainSizeSample`` (duck-typed: it needs
    ``percentile(p)``, ``moments()`` and ``fraction_finer(size_mm)``), same definitions as
    :func:`empirical_statistics`."""
    sphi = float(sample.moments()["logarithmic"]["sorting_phi"])
    return {
        "d50_mm": float(sample.percentile(50)),
        "sigma_phi_moments": sphi,
        "sigma_g_moments": 2.0**sphi,
        "fraction_finer": float(sample.fraction_finer(p_size_mm)),
    }


def predict_empirical(key: str, stats, warn: bool = False) -> np.ndarray:
    """Evaluate the predictor ``key`` of PREDICTOR_INPUTS on a mapping of statistics (the ids of
    INPUT_STATISTICS -> values), passing exactly the statistics its entry declares."""
    if key not in PREDICTOR_INPUTS:
        raise ValueError(f"unknown predictor {key!r}; one of {sorted(PREDICTOR_INPUTS)}")
    entry = PREDICTOR_INPUTS[key]
    missing = [s for s in entry["arguments"].values() if s not in stats]
    if missing:
        raise ValueError(f"predictor {key!r} needs the statistics {missing} (see INPUT_STATISTICS)")
    fun = globals()[entry["function"]]
    kwargs = {arg: stats[s] for arg, s in entry["arguments"].items()}
    return fun(**kwargs, **entry["options"], warn=warn)


def inside_validity(key: str, stats) -> np.ndarray:
    """True per row where every statistic the predictor ``key`` takes is inside its working range."""
    entry = PREDICTOR_INPUTS[key]
    ok = None
    for s, (lo, hi) in entry["validity"].items():
        x = np.asarray(stats[s], dtype=np.float64)
        inside = (x >= lo) & (x <= hi)
        ok = inside if ok is None else ok & inside
    return ok


# --------------------------------------------------------------------------------------------
# linear packing model (Yu & Standish 1991; interaction functions of Yu, Zou & Standish 1996)
# --------------------------------------------------------------------------------------------


def yzs_filling(r) -> np.ndarray:
    """Filling interaction a(r) = (1−r)^3.3 + 2.8·r·(1−r)^2.7 (Yu, Zou & Standish 1996), r = d/D ≤ 1.

    a(0) = 1 (fines fill the voids without moving the coarse grains), a(1) = 0."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0)
    return (1 - r) ** 3.3 + 2.8 * r * (1 - r) ** 2.7


def yzs_occupation(r) -> np.ndarray:
    """Occupation interaction b(r) = (1−r)^2 + 0.4·r·(1−r)^3.7 (Yu, Zou & Standish 1996), r = d/D ≤ 1.

    b(0) = 1 (a coarse grain replaces only its own volume of fine packing), b(1) = 0."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0)
    return (1 - r) ** 2 + 0.4 * r * (1 - r) ** 3.7


def furnas_minimum_porosity(n_coarse: float, n_fine: float) -> tuple[float, float]:
    """Furnas (1931) limit of a binary mixture at infinite size ratio: minimum porosity n1·n2,
    reached at the coarse volume fraction X1 = V2 / (V1 + V2 − 1) (= 1/(1 + n) when n1 = n2 = n).
    Returns (n_min, X1_at_min)."""
    V1, V2 = 1.0 / (1.0 - n_coarse), 1.0 / (1.0 - n_fine)
    return n_coarse * n_fine, V2 / (V1 + V2 - 1.0)


def lpm_binary(x_coarse, size_ratio, n_coarse: float, n_fine: float) -> np.ndarray:
    """Binary linear packing model: porosity of a mixture of coarse (volume fraction x_coarse) and
    fine grains with d/D = ``size_ratio`` and monosized porosities n_coarse, n_fine.

    V = max( V1·[X1 + (1 − a(r))·X2],  V2·X2 + [V2 − (V2 − 1)·b(r)]·X1 ),  V = 1/(1 − n).
    Yu, A.B. & Standish, N. (1991) Ind. Eng. Chem. Res. 30, 1372–1385; a, b of Yu, Zou & Standish
    (1996) Ind. Eng. Chem. Res. 35, 3730–3741."""
    X1 = np.asarray(x_coarse, dtype=np.float64)
    X2 = 1.0 - X1
    r = np.asarray(size_ratio, dtype=np.float64)
    V1, V2 = 1.0 / (1.0 - n_coarse), 1.0 / (1.0 - n_fine)
    a, b = yzs_filling(r), yzs_occupation(r)
    V = np.maximum(V1 * (X1 + (1 - a) * X2), V2 * X2 + (V2 - (V2 - 1) * b) * X1)
    return 1.0 - 1.0 / V


def _per_class(v, m: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape != (m,):
        raise ValueError(f"{name} must be a scalar or one value per class ({m}), got shape {a.shape}")
    return a


def lpm_porosity(F, diameters, n0=0.36) -> np.ndarray:
    """Multicomponent linear packing model (Yu & Standish 1991) with the Yu–Zou–Standish (1996)
    interaction functions; porosity per row of volume fractions F (n, m) of classes with
    diameters (m,) and monosized porosities n0 (scalar or (m,)).

    For each class i taken as dominant, with r = d_small/d_large and V_i = 1/(1 − n0_i):
        V^(i) = Σ_{j coarser} [V_i − (V_i − 1)·b(r_ij)]·X_j + V_i·X_i + Σ_{j finer} V_i·[1 − a(r_ij)]·X_j
    and V = max_i V^(i), n = 1 − 1/V. A monosized input returns n0; a binary input at r → 0
    reaches the Furnas minimum. (The "mixing" refinement of Yu & Standish (1991) for classes of
    similar size and the entrance-ratio grouping of Frings et al. (2008) are not included.)"""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    m = d.size
    F = _fractions(F, m)
    V = 1.0 / (1.0 - _per_class(n0, m, "n0"))
    C = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            if j == i:
                C[i, j] = V[i]
            elif d[j] > d[i]:  # j coarser than the dominant class: occupation
                C[i, j] = V[i] - (V[i] - 1.0) * yzs_occupation(d[i] / d[j])
            else:  # j finer (or equal): filling
                C[i, j] = V[i] * (1.0 - yzs_filling(d[j] / d[i]))
    Vt = (F @ C.T).max(axis=1)
    return 1.0 - 1.0 / Vt


# --------------------------------------------------------------------------------------------
# compressible packing model (de Larrard 1999)
# --------------------------------------------------------------------------------------------


def cpm_loosening(d_fine, d_coarse) -> np.ndarray:
    """Loosening coefficient a_ij = sqrt(1 − (1 − d_j/d_i)^1.02) exerted by fine j on coarse i."""
    r = np.clip(np.asarray(d_fine, dtype=np.float64) / np.asarray(d_coarse, dtype=np.float64), 0.0, 1.0)
    return np.sqrt(1.0 - (1.0 - r) ** 1.02)


def cpm_wall(d_fine, d_coarse) -> np.ndarray:
    """Wall-effect coefficient b_ij = 1 − (1 − d_i/d_j)^1.50 exerted by coarse j on fine i."""
    r = np.clip(np.asarray(d_fine, dtype=np.float64) / np.asarray(d_coarse, dtype=np.float64), 0.0, 1.0)
    return 1.0 - (1.0 - r) ** 1.5


def _cpm_gamma_i(F: np.ndarray, d: np.ndarray, beta: np.ndarray) -> np.ndarray:
    m = d.size
    T = np.zeros((m, m))  # T[i, j]: coefficient of y_j in the denominator of γ_i
    for i in range(m):
        for j in range(m):
            if j == i:
                continue
            if d[j] > d[i]:  # coarser j: wall effect on the dominant fine class i
                T[i, j] = 1.0 - beta[i] + cpm_wall(d[i], d[j]) * beta[i] * (1.0 - 1.0 / beta[j])
            else:  # finer (or equal) j: loosening of the dominant coarse class i
                T[i, j] = 1.0 - cpm_loosening(d[j], d[i]) * beta[i] / beta[j]
    den = 1.0 - F @ T.T
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(den > 0, beta[None, :] / den, np.inf)
    return g


def cpm_virtual_packing_density(F, diameters, beta) -> np.ndarray:
    """Virtual packing density γ = min_i γ_i of de Larrard's model (the packing at K → ∞):

        γ_i = β_i / (1 − Σ_{j coarser} [1 − β_i + b_ij·β_i·(1 − 1/β_j)]·y_j
                       − Σ_{j finer} [1 − a_ij·β_i/β_j]·y_j)

    over the classes present (y_i > 0). de Larrard, F. (1999) Concrete Mixture Proportioning:
    a Scientific Approach. E & FN Spon, London."""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    F = _fractions(F, d.size)
    beta = _per_class(beta, d.size, "beta")
    g = _cpm_gamma_i(F, d, beta)
    g = np.where(F > 0, g, np.inf)
    return g.min(axis=1)


def cpm_porosity(
    F, diameters, K: float = CPM_K_POURED, beta=None, n0=0.36, iterations: int = 80
) -> np.ndarray:
    """Compressible packing model (de Larrard 1999): porosity 1 − Φ with Φ solving

        K = Σ_i (y_i / β_i) / (1/Φ − 1/γ_i)

    (the compaction index K: 4.1 poured (unverified), 4.75 vibrated, 9 vibrated + compressed; K → ∞
    gives Φ → γ, the virtual packing density). The residual packing densities β_i are given directly or,
    by default, from the monosized porosity n0 at this K: β = (1 − n0)·(1 + 1/K), so that a
    monosized input returns n0. Solved by bisection (monotone in Φ) for all rows at once."""
    d = np.asarray(diameters, dtype=np.float64).ravel()
    m = d.size
    F = _fractions(F, m)
    if beta is None:
        beta = (1.0 - _per_class(n0, m, "n0")) * (1.0 + 1.0 / K)
    beta = _per_class(beta, m, "beta")
    if np.any((beta <= 0) | (beta >= 1)):
        raise ValueError(f"residual packing densities must be in (0, 1), got {beta.tolist()}")
    g = np.where(F > 0, _cpm_gamma_i(F, d, beta), np.inf)
    gmin = g.min(axis=1)
    if not math.isfinite(K):
        return 1.0 - gmin
    w = F / beta[None, :]
    lo = np.zeros(F.shape[0])
    hi = gmin.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = np.where(F > 0, w / (1.0 / mid[:, None] - 1.0 / g), 0.0)
        k = terms.sum(axis=1)
        big = k > K
        hi = np.where(big, mid, hi)
        lo = np.where(big, lo, mid)
    return 1.0 - 0.5 * (lo + hi)
