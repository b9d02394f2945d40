"""Inputs of the sample-level surrogate (issue 12, "v2"): scale-free numbers a user's sieve table gives, plus
the two packing factors of the campaign (grain friction and protocol), with the paper's defaults.

No absolute size and no position in metres: porosity of a sphere packing is scale-free when the contact
law's dimensionless groups are held (docs/campaign.md), so the model reads
:func:`gravelbed.grains.descriptors.scale_free_descriptors` only. Percentile ratios enter in ψ units
(log2 D_p/D50), where a log-normal sample is linear in σ.

Two feature sets compete in model selection (:mod:`gravelbed.learn.sample_model`):

* ``percentiles`` — ψ of D10, D16, D84, D90, Folk & Ward sorting and skewness, fraction finer than D50/10;
* ``fractions`` — the sixteen ½-φ class fractions of log2(D/D50) (they sum to 1; the model checks it),
  under identifier names (:data:`PSI_FRACTION_FEATURES`: ``frac_psi_-4_-3.5`` → ``frac_psi_m4_m3p5``),
  because a model file's input names must be identifiers (:mod:`gravelbed.learn.schema`: they are
  printed into the generated C and Fortran);
* ``fractions+percentiles`` — both: the fractions locate the modes on a ½-φ grid, the percentiles
  place them continuously inside a class (held out by GSD on the design-v2 campaign, 32 units, α 0.1:
  RMSE 0.00472 against 0.00489 for the fractions alone, Fuller 0.0020 against 0.0027).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..grains.descriptors import psi_fraction_names, scale_free_descriptors

__all__ = [
    "DEFAULT_FRICTION",
    "DEFAULT_PROTOCOL",
    "FACTORS",
    "FEATURE_SETS",
    "FRICTION_RANGE",
    "MASS_FRACTION_FEATURES",
    "PROTOCOLS",
    "PSI_FRACTION_FEATURES",
    "feature_row",
    "features_from_sample",
    "feature_matrix",
]

#: grain–grain friction of the paper's Table 1 (Bui et al.), the default when a user gives none
DEFAULT_FRICTION = 0.35
#: grain friction (Coulomb coefficient, –) a sample-level model accepts as input; outside the model's
#: training range the prediction is flagged by its applicability domain, not refused
FRICTION_RANGE = (0.0, 10.0)
#: packing protocols of the campaign; "vibrated" is poured then shaken (docs/campaign.md)
PROTOCOLS = ("poured", "vibrated")
DEFAULT_PROTOCOL = "poured"
#: the factors appended to every feature set: friction (–) and vibrated (0 poured, 1 vibrated)
FACTORS = ["friction", "vibrated"]

_PERCENTILES = [
    "psi_d10",
    "psi_d16",
    "psi_d84",
    "psi_d90",
    "fw_sorting_phi",
    "fw_skewness",
    "fines_lt_d50_10",
]


def _identifier(column: str) -> str:
    return column.replace("-", "m").replace(".", "p")


#: model-input names of the ½-φ fractions (the descriptor columns of
#: :func:`~gravelbed.grains.descriptors.psi_fraction_names` with '-' → 'm' and '.' → 'p': identifiers)
PSI_FRACTION_FEATURES = [_identifier(c) for c in psi_fraction_names()]

#: the inputs that are mass fractions (–): their range test passes a small slack and their unit in the
#: applicability domain's distance is floored (:mod:`gravelbed.learn.sample_model`), because the campaign
#: leaves some of them nearly constant (fines finer than D50/10 spread by 6e-5 in design-v2)
MASS_FRACTION_FEATURES = PSI_FRACTION_FEATURES + ["fines_lt_d50_10"]

#: named input sets of the sample-level surrogate (order = column order of the model)
FEATURE_SETS: dict[str, list[str]] = {
    "percentiles": _PERCENTILES + FACTORS,
    "fractions": PSI_FRACTION_FEATURES + FACTORS,
    "fractions+percentiles": PSI_FRACTION_FEATURES + _PERCENTILES + FACTORS,
}


def _protocol_code(protocol: str) -> float:
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol {protocol!r}: must be one of {list(PROTOCOLS)}")
    return float(PROTOCOLS.index(protocol))


def feature_row(
    descriptors: Mapping[str, Any], friction: float = DEFAULT_FRICTION, protocol: str = DEFAULT_PROTOCOL
) -> dict[str, float]:
    """Every model input (of all feature sets) from a descriptor mapping
    (:func:`~gravelbed.grains.descriptors.scale_free_descriptors` keys) and the two factors."""
    lo, hi = FRICTION_RANGE
    if not (isinstance(friction, (int, float)) and math.isfinite(friction) and lo <= friction <= hi):
        raise ValueError(f"friction = {friction!r}: must be a finite number in [{lo:g}, {hi:g}]")
    out = {f"psi_{k}": math.log2(float(descriptors[f"{k}_rel"])) for k in ("d10", "d16", "d84", "d90")}
    for k in ("fw_sorting_phi", "fw_skewness", "fines_lt_d50_10"):
        out[k] = float(descriptors[k])
    for col, name in zip(psi_fraction_names(), PSI_FRACTION_FEATURES, strict=True):
        out[name] = float(descriptors[col])
    out["friction"] = float(friction)
    out["vibrated"] = _protocol_code(protocol)
    return out


def features_from_sample(
    sample: Any, friction: float = DEFAULT_FRICTION, protocol: str = DEFAULT_PROTOCOL
) -> dict[str, float]:
    """Model inputs of a :class:`~gravelbed.grains.sample.GrainSizeSample` (any absolute size)."""
    return feature_row(scale_free_descriptors(sample), friction, protocol)


def feature_matrix(table: Any, features: list[str]) -> np.ndarray:
    """(n, p) inputs of a campaign table (a DataFrame with descriptor, ``friction`` and ``protocol``
    columns; one row per packing) in the order of ``features``."""
    rows = [feature_row(r, float(r["friction"]), str(r["protocol"])) for r in table.to_dict(orient="records")]
    return np.array([[r[f] for f in features] for r in rows], dtype=np.float64).reshape(
        len(rows), len(features)
    )
