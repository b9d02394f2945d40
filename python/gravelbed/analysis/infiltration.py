"""Fine-sediment infiltration into a gravel bed: which regime a gravel/fines pair is in, and what a
simulated (or synthetic) infiltrated bed shows.

Regime criteria (published thresholds; diameters by mass, D for the gravel, d for the fines):

* Gibson, S., Abraham, D., Heath, R. and Schoellhamer, D. (2010). Bridging process threshold for sediment
  infiltrating into a coarse substrate. *J. Geotech. Geoenviron. Eng.* 136(2), 402–406. From flume runs with
  still-to-slow water: the fines **bridge** (form a clogging layer near the surface) for D15/d85 < 10.6,
  **percolate** unimpeded to the bottom and fill the bed from the floor up for D15/d85 > 15.4, and are
  **transitional** between. The thresholds are as quoted in the project's formula notes and in the brief;
  the primary text could not be opened from this project's reference corpora (stated in
  docs/infiltration.md).
* Bui, V.H., Bui, M.D. and Rutschmann, P. (2019), Water 11(7), 1461 (the paper this project implements),
  section 3.3: D_m/d_m = 30–70 is "the range of percolation" (their ref. [46]); their percolation case has
  D_m/d_m = 52.69 (printed "52,69"). Reported as a secondary indicator; it ignores sorting.

For a log-normal GSD the characteristic diameters are computed exactly (inverse normal CDF of the truncated
mass distribution), for the other kinds from the grain list that :mod:`gravelbed.grains.distributions`
samples, through :func:`gravelbed.grains.distributions.characteristic_diameter`; both in
:func:`gravelbed.grains.distributions.gsd_mass_percentile`.

Profile analysis: :func:`analyse_snapshot` splits grains into gravel and fines at ``fines_mm`` (2 mm, the
sand/gravel boundary the paper's Data-classification-2 uses), finds the gravel surface z_s from the gravel
skeleton alone (:func:`gravelbed.analysis.sections.bed_surface`, so a fines cake does not move it),
computes the fine-fraction profile in exact slabs (:func:`gravelbed.analysis.slabs.slab_profile`) and
classifies the bed with the **clogging index**

    I = (m_top − m_bottom) / (m_top + m_bottom),

m_top the fines mass in the top gravel layer (z > z_s − D50, fines resting on the surface included),
m_bottom the fines mass in the bottom layer (z < z_floor + D50), D50 the mass median of the gravel, i.e. one
grain layer. Bridging stops the fines in the first pore throats they meet, so they sit in the top layer and
the bottom layer stays clean (I → +1); unimpeded percolation carries them to the floor, where they fill the
pores from below (I → −1). The verdict is "surface clogging" for I ≥ 1/3 (top layer holds at least twice the
bottom's fines), "bottom-up filling" for I ≤ −1/3, else "mixed". Both layers are also given relative to the
mean fines mass per layer (m / (M_fines · D50 / H), H the bed height), which is 1 for a uniformly filled bed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from ..grains import distributions as _gsd
from . import sections as _sections
from .slabs import slab_profile, sphere_slab_volume

__all__ = [
    "GIBSON_BRIDGING_MAX",
    "GIBSON_PERCOLATION_MIN",
    "PAPER_PERCOLATION_DM_RATIO",
    "CLOGGING_INDEX_THRESHOLD",
    "RegimeAssessment",
    "InfiltrationProfile",
    "gibson_regime",
    "assess_regime",
    "scenario_pair",
    "assess_scenario",
    "analyse_snapshot",
    "clogging_verdict",
    "ferguson_church_velocity",
    "schiller_naumann_velocity",
]

#: Gibson et al. (2010), J. Geotech. Geoenviron. Eng. 136(2):402-406: bridging below this D15/d85
GIBSON_BRIDGING_MAX = 10.6
#: Gibson et al. (2010): unimpeded percolation above this D15/d85
GIBSON_PERCOLATION_MIN = 15.4
#: Bui et al. (2019), section 3.3: D_m/d_m range of percolation quoted from their ref. [46]
PAPER_PERCOLATION_DM_RATIO = (30.0, 70.0)
#: |clogging index| at which one end layer holds twice the other's fines
CLOGGING_INDEX_THRESHOLD = 1.0 / 3.0


# ---------------------------------------------------------------------------------------------------------
# settling velocity


def ferguson_church_velocity(
    d: float,
    rho_s: float = 2350.0,
    rho_f: float = 1000.0,
    mu: float = 1.0e-3,
    g: float = 9.81,
    c1: float = 18.0,
    c2: float = 0.4,
) -> float:
    """Terminal settling velocity (m/s) of a grain of diameter ``d`` (m) in still fluid,

        w = R g d² / (C1 ν + sqrt(0.75 C2 R g d³)),  R = (ρ_s − ρ_f)/ρ_f,  ν = μ/ρ_f,

    Ferguson, R.I. and Church, M. (2004). A simple universal equation for grain settling velocity.
    *J. Sediment. Res.* 74(6), 933–937, doi:10.1306/051204740933. C1 = 18, C2 = 0.4 for smooth spheres (the
    defaults; natural sieved grains: 18 and 1.0). Stokes' law for small d, a constant drag coefficient C2 for
    large d.
    """
    if not (d > 0 and rho_s > rho_f > 0 and mu > 0 and g > 0):
        raise ValueError("need d > 0, rho_s > rho_f > 0, mu > 0 and g > 0")
    r = (rho_s - rho_f) / rho_f
    nu = mu / rho_f
    return r * g * d * d / (c1 * nu + math.sqrt(0.75 * c2 * r * g * d**3))


def _engine_drag(d: float, v: float, rho_f: float, mu: float) -> float:
    """Drag (N) of the native engine's law (crates/dem/src/fluid.rs): Schiller–Naumann
    3πμdv(1 + 0.15 Re^0.687) for Re < 1000, ½ρ_f 0.44 (πd²/4) v² above."""
    re = rho_f * v * d / mu
    if re < 1000.0:
        return 3.0 * math.pi * mu * d * v * (1.0 + 0.15 * re**0.687)
    return 0.5 * rho_f * 0.44 * 0.25 * math.pi * d * d * v * v


def schiller_naumann_velocity(
    d: float, rho_s: float = 2350.0, rho_f: float = 1000.0, mu: float = 1.0e-3, g: float = 9.81
) -> float:
    """Terminal velocity (m/s) at which the engine's drag law balances the submerged weight
    (ρ_s − ρ_f) g πd³/6, solved with Brent's method. Drag: Schiller, L. and Naumann, A. (1933).
    *Z. Ver. Dtsch. Ing.* 77, 318–320: C_D = 24/Re (1 + 0.15 Re^0.687), with Newton's C_D = 0.44 above
    Re = 1000 (where the two meet within 0.5 %)."""
    from scipy.optimize import brentq

    if not (d > 0 and rho_s > rho_f > 0 and mu > 0 and g > 0):
        raise ValueError("need d > 0, rho_s > rho_f > 0, mu > 0 and g > 0")
    weight = (rho_s - rho_f) * g * math.pi / 6.0 * d**3
    hi = 2.0 * math.sqrt(4.0 * (rho_s - rho_f) / rho_f * g * d / (3.0 * 0.3)) + 1.0
    return float(brentq(lambda v: _engine_drag(d, v, rho_f, mu) - weight, 0.0, hi, xtol=1e-14, rtol=1e-12))


# ---------------------------------------------------------------------------------------------------------
# regime criteria


def percentile_diameter(gsd, percent: float) -> float:
    """Deprecated for one release: :func:`gravelbed.grains.distributions.gsd_mass_percentile` (D_p by
    mass of a GSD, m), its one home; the name ``percentile_diameter`` also meant the D_p of class fractions
    (:func:`gravelbed.grains.predictors.class_fraction_percentile`)."""
    import warnings

    warnings.warn(
        "gravelbed.analysis.infiltration.percentile_diameter is deprecated and will be removed: "
        "use gravelbed.grains.distributions.gsd_mass_percentile",
        DeprecationWarning,
        stacklevel=2,
    )
    return _gsd.gsd_mass_percentile(gsd, percent)


def _median_by_mass(gsd) -> float:
    return _gsd.gsd_mass_percentile(gsd, 50.0)


def gibson_regime(ratio: float) -> str:
    """ "bridging" (D15/d85 < 10.6), "percolation" (> 15.4) or "transitional" (Gibson et al. 2010)."""
    if not (math.isfinite(ratio) and ratio > 0):
        raise ValueError(f"D15/d85 = {ratio}: must be a finite number > 0")
    if ratio < GIBSON_BRIDGING_MAX:
        return "bridging"
    if ratio > GIBSON_PERCOLATION_MIN:
        return "percolation"
    return "transitional"


@dataclass(frozen=True)
class RegimeAssessment:
    """Characteristic diameters (m) of a gravel/fines pair and the regime they fall in."""

    D15: float
    d85: float
    D15_over_d85: float
    D50: float
    d50: float
    D50_over_d50: float
    regime: str
    """Gibson et al. (2010): bridging | transitional | percolation"""
    in_paper_percolation_range: bool
    """D50/d50 within Bui et al.'s (2019) 30–70"""

    def as_dict(self) -> dict:
        return asdict(self)


def assess_regime(gravel, fines) -> RegimeAssessment:
    """Regime of fines (GSD) infiltrating into gravel (GSD) by Gibson et al.'s D15/d85 thresholds."""
    D15, d85 = _gsd.gsd_mass_percentile(gravel, 15.0), _gsd.gsd_mass_percentile(fines, 85.0)
    D50, d50 = _median_by_mass(gravel), _median_by_mass(fines)
    if not D50 > d50:
        raise ValueError(
            f"gravel: its median {D50 * 1e3:.4g} mm must be coarser than the fines' {d50 * 1e3:.4g} mm"
        )
    r = D15 / d85
    lo, hi = PAPER_PERCOLATION_DM_RATIO
    return RegimeAssessment(
        D15=D15,
        d85=d85,
        D15_over_d85=r,
        D50=D50,
        d50=d50,
        D50_over_d50=D50 / d50,
        regime=gibson_regime(r),
        in_paper_percolation_range=bool(lo <= D50 / d50 <= hi),
    )


def scenario_pair(scenario) -> tuple[object, object]:
    """(gravel GSD, fines GSD) of a scenario: the insert stages with the coarsest and the finest median."""
    from ..scenario import InsertStage

    gsds = [st.gsd for st in scenario.stages if isinstance(st, InsertStage)]
    if len(gsds) < 2:
        raise ValueError(
            f"stages: the scenario has {len(gsds)} insert stage(s); a regime needs two (gravel and fines)"
        )
    med = [_median_by_mass(g) for g in gsds]
    return gsds[int(np.argmax(med))], gsds[int(np.argmin(med))]


def assess_scenario(path) -> RegimeAssessment:
    """Regime of the gravel/fines pair of a scenario TOML file."""
    from ..scenario import load_scenario

    return assess_regime(*scenario_pair(load_scenario(path)))


# ---------------------------------------------------------------------------------------------------------
# infiltrated beds


@dataclass
class InfiltrationProfile:
    """Fine-fraction profile of an infiltrated bed and its surface-clogging / bottom-up verdict."""

    profile: pd.DataFrame
    """slab rows: z_lo, z_hi, location (m), porosity, fine (fines share of the solid volume), depth (m below
    the gravel surface)"""
    z_floor: float
    z_surface: float
    layer: float
    """gravel D50 (m): thickness of the top and bottom layers"""
    n_gravel: int
    n_fines: int
    fines_mass_above_surface: float
    """share of the fines mass above the gravel surface z_s"""
    top_layer_ratio: float
    """fines mass in the top layer / mean fines mass per layer"""
    bottom_layer_ratio: float
    clogging_index: float
    verdict: str
    fines_moving: float
    """share of the fines mass moving faster than 1 mm/s (the settle stage's default rest speed): a verdict
    on a bed whose fines are still falling describes a transient, not the deposit"""

    def summary(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k != "profile"}
        d["bed_height"] = self.z_surface - self.z_floor
        return d


def clogging_verdict(index: float, threshold: float = CLOGGING_INDEX_THRESHOLD) -> str:
    """ "surface clogging" (I ≥ threshold), "bottom-up filling" (I ≤ −threshold) or "mixed"."""
    if not math.isfinite(index):
        return "no fines"
    if index >= threshold:
        return "surface clogging"
    if index <= -threshold:
        return "bottom-up filling"
    return "mixed"


def _fines_mass_between(pos, rad, density, a, b) -> float:
    return float(np.sum(density * sphere_slab_volume(pos[:, 2], rad, a, b)))


def analyse_snapshot(snapshot, slabs: int = 20, fines_mm: float = 2.0) -> InfiltrationProfile:
    """Fine-fraction profile (``slabs`` equal slabs from the floor to the gravel surface) and verdict.

    Grains finer than ``fines_mm`` are fines. The gravel surface is found from the gravel alone, the layer
    thickness is the gravel's mass-median diameter. Masses come from the snapshot's grain masses (so grains of
    different densities count by mass); slab volumes are exact sphere–slab intersections.
    """
    if isinstance(slabs, bool) or not isinstance(slabs, int | np.integer) or slabs < 2:
        raise ValueError(f"slabs = {slabs!r}: must be an integer ≥ 2")
    if not (math.isfinite(fines_mm) and fines_mm > 0):
        raise ValueError(f"fines_mm = {fines_mm}: must be > 0 mm")
    pos = np.asarray(snapshot.positions, dtype=float).reshape(-1, 3)
    rad = np.asarray(snapshot.radii, dtype=float).reshape(-1)
    if len(rad) == 0:
        raise ValueError("snapshot: it holds no grains")
    fine = 2e3 * rad < fines_mm
    if fine.all() or not fine.any():
        what = "no gravel" if fine.all() else "no fines"
        raise ValueError(
            f"snapshot: {what} at fines_mm = {fines_mm:g} mm (grains {2e3 * rad.min():.3g}–"
            f"{2e3 * rad.max():.3g} mm); a profile needs both"
        )
    geom = _sections.bed_geometry(snapshot, surface=float((pos[:, 2] + rad).max()))
    area = geom.footprint_area()
    gp, gr = pos[~fine], rad[~fine]
    z_s, _ = _sections.bed_surface(gp, gr, geom.z_floor, area)
    layer = float(_gsd.characteristic_diameter(2 * gr, 50.0, basis="mass"))
    height = z_s - geom.z_floor
    if height < 2 * layer:
        raise ValueError(
            f"snapshot: the gravel bed is {height * 1e3:.3g} mm high, less than two gravel layers "
            f"(2 × D50 = {2e3 * layer:.3g} mm); top and bottom layers would overlap"
        )
    prof = slab_profile(snapshot, slabs=slabs, fines_mm=fines_mm, surface=z_s)
    prof["depth"] = z_s - prof["location"]
    fp, fr = pos[fine], rad[fine]
    rho = np.asarray(snapshot.masses, dtype=float)[fine] / (4.0 / 3.0 * math.pi * fr**3)
    inf = math.inf
    total = float(np.sum(np.asarray(snapshot.masses, dtype=float)[fine]))
    top = _fines_mass_between(fp, fr, rho, z_s - layer, inf)
    bottom = _fines_mass_between(fp, fr, rho, -inf, geom.z_floor + layer)
    above = _fines_mass_between(fp, fr, rho, z_s, inf)
    mean_per_layer = total * layer / height
    speed = np.linalg.norm(np.asarray(snapshot.velocities, dtype=float)[fine], axis=1)
    fmass = np.asarray(snapshot.masses, dtype=float)[fine]
    moving = float(fmass[speed > 1e-3].sum() / total)
    idx = (top - bottom) / (top + bottom) if top + bottom > 0 else math.nan
    return InfiltrationProfile(
        profile=prof,
        z_floor=float(geom.z_floor),
        z_surface=float(z_s),
        layer=layer,
        n_gravel=int((~fine).sum()),
        n_fines=int(fine.sum()),
        fines_mass_above_surface=above / total,
        top_layer_ratio=top / mean_per_layer,
        bottom_layer_ratio=bottom / mean_per_layer,
        clogging_index=float(idx),
        verdict=clogging_verdict(idx),
        fines_moving=moving,
    )


# ---------------------------------------------------------------------------------------------------------
# command line


def _lognormal_mm(values: tuple[float, float], truncate: float, basis: str, name: str):
    d_mm, sigma = values
    if not (d_mm > 0):
        raise ValueError(f"--{name}: geometric mean {d_mm} mm must be > 0")
    if not (sigma >= 1):
        raise ValueError(f"--{name}: geometric standard deviation {sigma} must be ≥ 1")
    return _gsd.LogNormalGSD(d_m=d_mm * 1e-3, sigma_g=sigma, truncate_sigma=truncate, basis=basis)
