"""Hydraulic conductivity K (m/s) of a sample from its grain-size distribution and porosity.

Three estimates, each with its working validity range and source; a sample outside a range gets a flag
(decided on the unrounded statistic, outside by more than :data:`VALIDITY_REL_TOL`), never a silent value.
Water at ``temperature_c`` (default 20 °C): ν = μ/ρ from the common Vogel-type fit of the dynamic
viscosity μ(T) = 2.414e-5 · 10^(247.8 K / (T − 140 K)) Pa·s (T in K) and Kell's (1975) polynomial for
the density of air-free water; at 10–30 °C this is within 0.6 % of tabulated ν (tested);
g = 9.80665 m/s².

* **Kozeny–Carman** (Kozeny 1927; Carman 1937, 1956) in the form of Carrier (2003), which replaces the single
  "effective diameter" by the specific surface of the whole distribution:

      K = (g / ν) · 1 / (C_KC · S0²) · n³ / (1 − n)²,    S0 = SF / D_eff,    1 / D_eff = Σ f_i / D_i,

  f_i the mass fraction of class i, D_i = √(lo_i · hi_i) its log mid-point (Carrier takes the geometric mean
  of the sieve sizes), C_KC = 5 (Carman's constant), SF = 6 for spheres (Carrier: 6.6 for rounded,
  7.5 for angular natural grains). For uniform spheres this is exactly K = (g/ν) n³ d² / (180 (1 − n)²).
  Valid for laminar (Darcy) flow through non-plastic sand and gravel; flagged when D10 > 3 mm (Vukovic &
  Soro 1992 as restated by Odong 2007: "not appropriate for soil with effective size above 3 mm or for
  clayey soils") and when the mud fraction (< 0.063 mm) exceeds 10 %.
  Carrier, W.D. (2003) Goodbye, Hazen; hello, Kozeny-Carman. J. Geotech. Geoenviron. Eng. 129(11), 1054–1056.
  Carman, P.C. (1937) Fluid flow through granular beds. Trans. Inst. Chem. Eng. 15, 150–166.
* **Hazen** (1892) in the general form of Vukovic & Soro (1992):
  K = (g/ν) · 6·10⁻⁴ · [1 + 10 (n − 0.26)] · D10²; valid for 0.1 mm ≤ D10 ≤ 3 mm and Cu = D60/D10 < 5.
  (With n = 0.36 and water at 20 °C this is K[m/s] ≈ 0.0117 · D10[mm]², Hazen's C ≈ 117 in cm/s per cm².)
* **Beyer** (1964) in the same form: K = (g/ν) · 6·10⁻⁴ · log10(500 / Cu) · D10²; no porosity term;
  valid for 0.06 mm ≤ D10 ≤ 0.6 mm and 1 ≤ Cu ≤ 20.

Hazen, A. (1892) Some physical properties of sands and gravels, with special reference to their use in
filtration. 24th Annual Report, Massachusetts State Board of Health, 539–556. Beyer, W. (1964) Zur
Bestimmung der Wasserdurchlässigkeit von Kiesen und Sanden aus der Kornverteilungskurve. WWT 14(6),
165–168. Vukovic, M. & Soro, A. (1992) Determination of hydraulic conductivity of porous media from grain-size
composition. Water Resources Publications, Littleton, Colorado. Odong, J. (2007) Evaluation of empirical
formulae for determination of hydraulic conductivity based on grain-size analysis. J. Am. Sci. 3(3),
54–60. The primary papers of Hazen and Beyer were not reached: their coefficients and ranges are as
Vukovic & Soro restate them (through Odong 2007 and Kasenow 2002, which agree).
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "G",
    "VALIDITY_REL_TOL",
    "CONDUCTIVITY_METHODS",
    "water_kinematic_viscosity",
    "effective_diameter_mm",
    "kozeny_carman",
    "hazen",
    "beyer",
    "conductivity",
]

G = 9.80665  # m/s²
VALIDITY_REL_TOL = 5e-3  # a statistic within 0.5 % of a range bound counts as inside (it rounds to it)

CONDUCTIVITY_METHODS: dict[str, dict[str, Any]] = {
    "kozeny_carman": {
        "label": "Kozeny–Carman (Carrier 2003)",
        "validity": {"D10_mm": (None, 3.0), "mud_percent": (None, 10.0)},
        "source": "Carman (1937); Carrier (2003) J. Geotech. Geoenviron. Eng. 129(11) 1054; "
        "range: Vukovic & Soro (1992) via Odong (2007)",
    },
    "hazen": {
        "label": "Hazen (1892)",
        "validity": {"D10_mm": (0.1, 3.0), "Cu": (None, 5.0)},
        "source": "Hazen (1892) as restated by Vukovic & Soro (1992) and Odong (2007)",
    },
    "beyer": {
        "label": "Beyer (1964)",
        "validity": {"D10_mm": (0.06, 0.6), "Cu": (1.0, 20.0)},
        "source": "Beyer (1964) as restated by Vukovic & Soro (1992) and Odong (2007)",
    },
}


def water_kinematic_viscosity(temperature_c: float = 20.0) -> float:
    """ν (m²/s) of water: μ(T) = 2.414e-5 · 10^(247.8/(T + 133.15)) Pa·s over ρ(T) (Kell 1975), 0–100 °C."""
    t = float(temperature_c)
    if not 0.0 <= t <= 100.0:
        raise ValueError(f"temperature = {t:g} °C: must lie in [0, 100] °C (liquid water)")
    mu = 2.414e-5 * 10.0 ** (247.8 / (t + 273.15 - 140.0))
    rho = (
        999.83952
        + 16.945176 * t
        - 7.9870401e-3 * t**2
        - 46.170461e-6 * t**3
        + 105.56302e-9 * t**4
        - 280.54253e-12 * t**5
    ) / (1.0 + 16.879850e-3 * t)
    return mu / rho


def effective_diameter_mm(sample) -> float:
    """Carrier's D_eff (mm): 1 / Σ f_i / D_i over the classes (D_i the log mid-point)."""
    d = sample.diameters_mm
    f = sample.f
    return 1.0 / float((f / d).sum())


def _check_porosity(n: float) -> float:
    n = float(n)
    if not 0.0 < n < 1.0:
        raise ValueError(f"porosity = {n:g}: must lie in (0, 1)")
    return n


def kozeny_carman(
    d_eff_mm: float, porosity: float, shape_factor: float = 6.0, nu: float | None = None
) -> float:
    """K (m/s) = (g/ν) · n³ / (C_KC (1 − n)² S0²), S0 = SF / D_eff, C_KC = 5."""
    n = _check_porosity(porosity)
    if not d_eff_mm > 0 or not shape_factor > 0:
        raise ValueError(f"d_eff = {d_eff_mm:g} mm, shape factor = {shape_factor:g}: both must be > 0")
    nu = water_kinematic_viscosity() if nu is None else nu
    s0 = shape_factor / (d_eff_mm * 1e-3)
    return G / nu * n**3 / ((1.0 - n) ** 2 * 5.0 * s0**2)


def hazen(d10_mm: float, porosity: float, nu: float | None = None) -> float:
    """K (m/s) = (g/ν) · 6e-4 · (1 + 10 (n − 0.26)) · D10²."""
    n = _check_porosity(porosity)
    nu = water_kinematic_viscosity() if nu is None else nu
    return G / nu * 6e-4 * (1.0 + 10.0 * (n - 0.26)) * (d10_mm * 1e-3) ** 2


def beyer(d10_mm: float, cu: float, nu: float | None = None) -> float:
    """K (m/s) = (g/ν) · 6e-4 · log10(500 / Cu) · D10²."""
    if not cu >= 1.0:
        raise ValueError(f"Cu = {cu:g}: must be ≥ 1")
    nu = water_kinematic_viscosity() if nu is None else nu
    return G / nu * 6e-4 * math.log10(500.0 / cu) * (d10_mm * 1e-3) ** 2


def _flags(method: str, stats: dict[str, float]) -> list[str]:
    out = []
    for key, (lo, hi) in CONDUCTIVITY_METHODS[method]["validity"].items():
        x = stats[key]
        if lo is not None and x < lo * (1.0 - VALIDITY_REL_TOL):
            out.append(f"{key} = {x:.4g} below {lo:g}, the lower end of this formula's range")
        if hi is not None and x > hi * (1.0 + VALIDITY_REL_TOL):
            out.append(f"{key} = {x:.4g} above {hi:g}, the upper end of this formula's range")
    return out


def conductivity(
    sample, porosity: float, temperature_c: float = 20.0, shape_factor: float = 6.0
) -> list[dict[str, Any]]:
    """Every estimate for one :class:`gravelbed.grains.sample.GrainSizeSample` at the given porosity: rows
    {"method", "K_m_per_s", "valid", "flags", "inputs", "source"}."""
    n = _check_porosity(porosity)
    nu = water_kinematic_viscosity(temperature_c)
    d10, d60 = sample.percentile(10), sample.percentile(60)
    stats = {
        "D10_mm": d10,
        "Cu": d60 / d10,
        "mud_percent": 100.0 * float(sample.fraction_finer(0.063)),
        "D_eff_mm": effective_diameter_mm(sample),
    }
    values = {
        "kozeny_carman": kozeny_carman(stats["D_eff_mm"], n, shape_factor, nu),
        "hazen": hazen(d10, n, nu),
        "beyer": beyer(d10, max(stats["Cu"], 1.0), nu),
    }
    inputs = {
        "kozeny_carman": {"D_eff_mm": stats["D_eff_mm"], "porosity": n, "shape_factor": shape_factor},
        "hazen": {"D10_mm": d10, "porosity": n},
        "beyer": {"D10_mm": d10, "Cu": stats["Cu"]},
    }
    rows = []
    for key, k in values.items():
        fl = _flags(key, stats)
        rows.append(
            {
                "method": CONDUCTIVITY_METHODS[key]["label"],
                "K_m_per_s": k,
                "valid": not fl,
                "flags": fl,
                "inputs": inputs[key] | {"temperature_c": temperature_c},
                "source": CONDUCTIVITY_METHODS[key]["source"],
            }
        )
    return rows
