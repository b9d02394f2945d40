"""The empirical porosity formulas (Komura, Carling & Reader, Wu & Wang, Wooster, Frings) and what each
takes: ``INPUT_STATISTICS`` (statistic id -> definition, with units), ``PREDICTOR_INPUTS`` (predictor ->
function, arguments, options, working validity range, verification status), and their evaluation from
such statistics (``predict_empirical``, ``inside_validity``); the statistics themselves come from class
fractions (``empirical_statistics``, through :mod:`.grading`) or from a sample (``sample_statistics``).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .grading import fraction_finer, grading_statistics


class PredictorValidityWarning(UserWarning):
    """An empirical predictor is applied outside the range of the data it was fitted to."""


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
