"""Grain-size scales and sorting conversions, the way sedimentologists and river models write them.

Scales (all base 2):

* φ (Krumbein 1934): φ = −log2(D / 1 mm). Coarse grains have negative φ. Krumbein, W.C. (1934) Size
  frequency distributions of sediments. J. Sediment. Petrol. 4(2), 65–77.
* ψ = log2(D / 1 mm) = −φ (Parker's ψ scale; SCHISM's ``sed_comp_poro_noncoh`` computes
  ``psi = log(Sd50*1000)/log(2)`` with Sd50 in m, i.e. ψ of D in mm, ``src/Sediment/sed_misc_subs.F90``
  of schism-dev/schism). MUSTANG's use of ψ is as stated in issue 7 (not checked in its source).
* Delft3D: φ of D in **metres**, φ_D3D = −log2(D / 1 m) = φ + log2(1000) ≈ φ + 9.966
  (``setbedfracprop`` in Deltares/Delft3D ``src/utils_gpl/morphology/packages/morphology_kernel/src/
  bedcomposition_module.f90``: ``phi = -log(sedd50)/log(2)`` with sedd50 in m; its default for an
  unset D50, 13.9, is −log2(65 µm)). Differences of φ, hence every sorting, are the same on both scales.

Sorting: σφ (standard deviation in φ units) ⇔ σg = 2^σφ (geometric standard deviation) ⇔ ln σg = σφ·ln 2
(Delft3D's ``logsedsig`` is ln σg; ``setbedfracprop`` turns it into σφ = logsedsig / ln 2).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "LOG2_MM_PER_M",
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
]

LOG2_MM_PER_M = math.log2(1000.0)  # φ_Delft3D − φ_Krumbein


def phi_from_mm(d_mm):
    """Krumbein φ = −log2(D/mm)."""
    return -np.log2(np.asarray(d_mm, dtype=np.float64))


def mm_from_phi(phi):
    """D (mm) = 2^−φ."""
    return np.exp2(-np.asarray(phi, dtype=np.float64))


def psi_from_mm(d_mm):
    """ψ = log2(D/mm) = −φ (Parker; SCHISM)."""
    return np.log2(np.asarray(d_mm, dtype=np.float64))


def mm_from_psi(psi):
    """D (mm) = 2^ψ."""
    return np.exp2(np.asarray(psi, dtype=np.float64))


def delft3d_phi_from_m(d_m):
    """Delft3D's φ = −log2(D/m) (D in metres) = φ + log2(1000)."""
    return -np.log2(np.asarray(d_m, dtype=np.float64))


def m_from_delft3d_phi(phi_d3d):
    """D (m) = 2^−φ_Delft3D."""
    return np.exp2(-np.asarray(phi_d3d, dtype=np.float64))


def sigma_g_from_sigma_phi(sigma_phi):
    """σg = 2^σφ."""
    return np.exp2(np.asarray(sigma_phi, dtype=np.float64))


def sigma_phi_from_sigma_g(sigma_g):
    """σφ = log2 σg (σg ≥ 1)."""
    s = np.asarray(sigma_g, dtype=np.float64)
    if np.any(s < 1.0):
        raise ValueError(f"sigma_g = {s.tolist()}: a geometric standard deviation is ≥ 1")
    return np.log2(s)


def ln_sigma_g_from_sigma_phi(sigma_phi):
    """ln σg = σφ·ln 2 (Delft3D's ``logsedsig``)."""
    return np.asarray(sigma_phi, dtype=np.float64) * math.log(2.0)


def sigma_phi_from_ln_sigma_g(ln_sigma_g):
    """σφ = ln σg / ln 2 (Delft3D ``setbedfracprop``: sigphi = logsedsig/log(2))."""
    return np.asarray(ln_sigma_g, dtype=np.float64) / math.log(2.0)


def delft3d_mixture_sorting(fractions, d50_m, ln_sigma_g=None) -> float:
    """Sorting σφ of a mixture of fractions as Delft3D's ``getporosity`` computes it:

        φ̄ = Σ f_l φ_l,  σ_mix² = Σ f_l [(φ_l − φ̄)² + σφ_l²],  φ_l = −log2(D50_l / m),  σφ_l = logsedsig_l/ln 2

    (Deltares/Delft3D ``bedcomposition_module.f90``; ``ln_sigma_g`` None = 0 for every fraction; Delft3D
    itself replaces an unset logsedsig ≤ 0 by ln 1.34, which is not done here)."""
    f = np.asarray(fractions, dtype=np.float64)
    phi = delft3d_phi_from_m(d50_m)
    if f.shape != phi.shape:
        raise ValueError(f"fractions ({f.shape}) and d50_m ({phi.shape}) must have the same length")
    sig = np.zeros_like(phi) if ln_sigma_g is None else sigma_phi_from_ln_sigma_g(ln_sigma_g)
    m = float(f @ phi)
    return float(math.sqrt(float(f @ ((phi - m) ** 2 + sig**2))))
