"""A small synthetic campaign table (the columns `gravelbed campaign` writes that the sample-level surrogate
reads) with a known porosity law, for the tests of gravelbed.learn. Not DEM: porosity is a smooth function
of the GSD and the factors plus seed noise, so a fit can be checked against the law."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from gravelbed.grains.descriptors import scale_free_descriptors
from gravelbed.grains.sample import GrainSizeSample
from gravelbed.io.tables import write_parquet

NOISE = 0.002


def lognormal_sample(sigma_g: float, d50_mm: float = 8.0, n: int = 48) -> GrainSizeSample:
    """A truncated (±2σ) log-normal mass distribution in n classes."""
    from scipy.special import ndtr

    s = math.log(sigma_g)
    e = d50_mm * np.exp(np.linspace(-2 * s, 2 * s, n + 1))
    f = np.diff(ndtr(np.log(e / d50_mm) / s))
    return GrainSizeSample.from_class_fractions(e, f / f.sum())


def bimodal_sample(ratio: float, fines: float, d50_mm: float = 8.0) -> GrainSizeSample:
    """Coarse class around D, fine class around ratio·D (each ¼ log2 unit wide), fines mass fraction."""
    D = d50_mm
    d = ratio * D
    w = 2**0.125
    if d * w >= D / w:
        raise ValueError("modes overlap")
    e = [d / w, d * w, D / w, D * w]
    return GrainSizeSample.from_class_fractions([e[0], e[1], e[2], e[3]], [fines, 0.0, 1.0 - fines])


def law(sigma_g: float, fines: float, friction: float, vibrated: float) -> float:
    """Porosity falls with sorting and with fines (to a minimum near 30 %), rises with friction."""
    return (
        0.40
        - 0.09 * math.log(sigma_g)
        - 0.25 * fines * (1 - fines / 0.6)
        + 0.05 * (friction - 0.4)
        - 0.012 * vibrated
    )


def campaign_table(n_lognormal: int = 40, n_bimodal: int = 24, seeds: int = 2, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for fam, n in (("lognormal", n_lognormal), ("bimodal", n_bimodal)):
        for i in range(n):
            fr = float(rng.uniform(0.2, 0.6))
            prot = "vibrated" if rng.random() < 0.5 else "poured"
            if fam == "lognormal":
                sg = float(rng.uniform(1.05, 1.8))
                s, ff, extra = (
                    lognormal_sample(sg),
                    0.0,
                    {"param_sigma_g": sg, "param_fines_fraction": math.nan},
                )
                y0 = law(sg, 0.0, fr, prot == "vibrated")
            else:
                ratio, ff = float(rng.uniform(0.15, 0.45)), float(rng.uniform(0.0, 0.45))
                s, extra = bimodal_sample(ratio, ff), {"param_fines_fraction": ff, "param_sigma_g": math.nan}
                y0 = law(1.05, ff, fr, prot == "vibrated")
            desc = scale_free_descriptors(s)
            for r in range(seeds):
                y = y0 + NOISE * rng.standard_normal()
                rows.append({"packing_id": f"{fam}-{i:04d}-s{r}", "point_id": f"{fam}-{i:04d}", "family": fam,
                             "kind": fam, "replicate": r, "status": "ok", "porosity": y, "friction": fr,
                             "protocol": prot, **extra, **desc})  # fmt: skip
    return pd.DataFrame(rows)


def write_campaign(path, **kw) -> pd.DataFrame:
    df = campaign_table(**kw)
    write_parquet(df, path, meta={"kind": "campaign", "design_sha256": "synthetic"})
    return df
