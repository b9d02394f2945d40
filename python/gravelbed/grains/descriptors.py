"""Scale-free descriptors of a grain size distribution: the one home of what the DEM campaign records about
each packing and what the sample-level surrogate reads from a user's sieve table.

Porosity of a sphere packing does not depend on the absolute grain size when the dimensionless groups of
the contact law are held (docs/campaign.md), so everything here is relative to the median D50:
percentile ratios D_p / D50, Folk & Ward (1957) sorting and skewness (φ units), the geometric standard
deviation of the moments (√(D84/D16) for a log-normal), Cu = D60/D10 and Cc = D30²/(D10·D60), the mass
fraction finer than D50/10, and the mass fractions on a fixed ½-φ grid of log2(D/D50) (``PSI_EDGES``; open
classes below the first and above the last edge).

The same function reads the packed grains (1/16-φ classes, `workflows.campaign.packing`) and a user's
sieve analysis (its own classes, percentiles interpolated log-linearly by
:class:`gravelbed.grains.sample.GrainSizeSample`), so a model trained on one is fed the other consistently.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["PSI_EDGES", "psi_fraction_names", "scale_free_descriptors"]

#: ½-φ grid of log2(D/D50) for the class fractions; open classes below the first and above the last edge
PSI_EDGES = np.arange(-4.0, 3.0 + 1e-9, 0.5)


def psi_fraction_names() -> list[str]:
    """Column names of the ½-φ fractions, finest first (``frac_psi_lt_-4`` … ``frac_psi_ge_3``)."""
    names = [f"frac_psi_lt_{PSI_EDGES[0]:g}"]
    names += [f"frac_psi_{a:g}_{b:g}" for a, b in zip(PSI_EDGES[:-1], PSI_EDGES[1:], strict=True)]
    return names + [f"frac_psi_ge_{PSI_EDGES[-1]:g}"]


def scale_free_descriptors(sample: Any) -> dict[str, float]:
    """Descriptors of a :class:`~gravelbed.grains.sample.GrainSizeSample` that do not depend on its absolute
    size: ``d10_rel``, ``d16_rel``, ``d84_rel``, ``d90_rel`` (D_p / D50), ``sigma_g`` (geometric moments),
    ``fw_sorting_phi``, ``fw_skewness``, ``fw_sigma_g`` (Folk & Ward), ``cu``, ``cc``, ``fines_lt_d50_10``
    (mass fraction finer than D50/10) and the ½-φ fractions of :func:`psi_fraction_names`."""
    fw = sample.folk_ward()
    pc = sample.percentiles((10, 16, 50, 84, 90))
    d50 = pc["D50"]
    out: dict[str, float] = {}
    for k in ("D10", "D16", "D84", "D90"):
        out[f"{k.lower()}_rel"] = float(pc[k] / d50)
    out["sigma_g"] = float(sample.moments()["geometric"]["sigma_g"])
    out["fw_sorting_phi"] = float(fw["sorting_phi"])
    out["fw_skewness"] = float(fw["skewness"])
    out["fw_sigma_g"] = float(fw["sigma_g"])
    uc = sample.uniformity()
    out["cu"], out["cc"] = float(uc["Cu"]), float(uc["Cc"])
    out["fines_lt_d50_10"] = float(sample.fraction_finer(d50 / 10.0))
    fr = sample.class_fractions(2.0 ** (np.log2(d50) + PSI_EDGES))
    out.update({name: float(x) for name, x in zip(psi_fraction_names(), fr, strict=True)})
    return out
