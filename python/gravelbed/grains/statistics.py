"""GRADISTAT-level statistics of one sample (Blott & Pye 2001), on top of :mod:`gravelbed.grains.sample`.

:func:`gradistat` returns, for a :class:`gravelbed.grains.sample.GrainSizeSample`:

* φ percentiles φ5 … φ95 (φx: the φ value with x % of the mass coarser, i.e. φ of D(100 − x)) and the
  D5 … D95 in mm;
* D90/D10, D90 − D10, D75/D25 and D75 − D25 in mm, and in φ: φ10/φ90, φ90 − φ10, φ75/φ25, φ75 − φ25
  (GRADISTAT's φ columns are formed from the φ values of D10 … D90 in this way; a ratio of φ values has no
  physical meaning when φ changes sign and is reported only for comparison with GRADISTAT);
* Trask (1932) sorting So = √(D75 / D25) and Krumbein (1936) phi quartile deviation
  QDφ = (φ75 − φ25) / 2 (φ of D25 minus φ of D75, halved);
* the modes: local maxima of the mass per unit φ over the sample's classes, largest first, each at its
  class log mid-point (mm, φ), and the sample type unimodal / bimodal / trimodal / polymodal (GRADISTAT
  reports up to three; a class counts as a mode when its density is larger than both neighbours');
* % gravel (≥ 2 mm), sand (0.063–2 mm), mud (< 0.063 mm), and the Udden–Wentworth class percentages
  (Wentworth 1922, with GRADISTAT's class names and its 63 µm sand/silt limit), plus cobbles and boulders;
* the Folk (1954) textural group from % gravel and the sand : mud ratio (gravel lines at 80, 30 and 5 %
  and a trace; ratio lines 1:9, 1:1 and 9:1), with its GRADISTAT abbreviation, and a sediment name in
  GRADISTAT's style: the group's words with the Udden–Wentworth size term of the dominant gravel and
  sand class ("Very Coarse Sandy Fine Gravel"). A gravel fraction below :data:`TRACE_PERCENT` counts as
  none (the "trace" of Folk's diagram; the threshold is our choice). Mud is not split into silt and clay
  here: sieve data rarely resolve it.

Blott, S.J. & Pye, K. (2001) GRADISTAT. Earth Surf. Process. Landf. 26, 1237–1248. Folk, R.L. (1954) The
distinction between grain size and mineral composition in sedimentary-rock nomenclature. J. Geol. 62(4),
344–359. Trask, P.D. (1932) Origin and environment of source sediments of petroleum. Krumbein, W.C. (1936)
Application of logarithmic moments to size frequency distributions of sediments. J. Sediment. Petrol. 6,
35–47. Wentworth, C.K. (1922) A scale of grade and class terms for clastic sediments. J. Geol. 30, 377–392.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .scales import phi_from_mm

__all__ = ["TRACE_PERCENT", "WENTWORTH_CLASSES", "gradistat", "folk_1954_group", "modes"]

TRACE_PERCENT = 0.01

# (name, lower mm, upper mm), coarse to fine
WENTWORTH_CLASSES: tuple[tuple[str, float, float], ...] = (
    ("boulders", 256.0, math.inf),
    ("cobbles", 64.0, 256.0),
    ("very coarse gravel", 32.0, 64.0),
    ("coarse gravel", 16.0, 32.0),
    ("medium gravel", 8.0, 16.0),
    ("fine gravel", 4.0, 8.0),
    ("very fine gravel", 2.0, 4.0),
    ("very coarse sand", 1.0, 2.0),
    ("coarse sand", 0.5, 1.0),
    ("medium sand", 0.25, 0.5),
    ("fine sand", 0.125, 0.25),
    ("very fine sand", 0.063, 0.125),
    ("very coarse silt", 0.031, 0.063),
    ("coarse silt", 0.016, 0.031),
    ("medium silt", 0.008, 0.016),
    ("fine silt", 0.004, 0.008),
    ("very fine silt", 0.002, 0.004),
    ("clay", 0.0, 0.002),
)

_GROUPS = {
    "G": "Gravel",
    "mG": "Muddy Gravel",
    "msG": "Muddy Sandy Gravel",
    "sG": "Sandy Gravel",
    "gM": "Gravelly Mud",
    "gmS": "Gravelly Muddy Sand",
    "gS": "Gravelly Sand",
    "(g)M": "Slightly Gravelly Mud",
    "(g)sM": "Slightly Gravelly Sandy Mud",
    "(g)mS": "Slightly Gravelly Muddy Sand",
    "(g)S": "Slightly Gravelly Sand",
    "M": "Mud",
    "sM": "Sandy Mud",
    "mS": "Muddy Sand",
    "S": "Sand",
}


def folk_1954_group(gravel_pct: float, sand_pct: float, mud_pct: float) -> tuple[str, str]:
    """(abbreviation, name) of the Folk (1954) textural group. Ratios on a boundary go to the sandier
    group (sand : mud = 9 exactly is 'sandy')."""
    g = float(gravel_pct)
    r = math.inf if mud_pct <= 0 else sand_pct / mud_pct  # sand : mud
    if g >= 80.0:
        code = "G"
    elif g >= 30.0:
        code = "mG" if r < 1 else ("msG" if r < 9 else "sG")
    elif g >= 5.0:
        code = "gM" if r < 1 else ("gmS" if r < 9 else "gS")
    elif g >= TRACE_PERCENT:
        code = "(g)M" if r < 1 / 9 else ("(g)sM" if r < 1 else ("(g)mS" if r < 9 else "(g)S"))
    else:
        code = "M" if r < 1 / 9 else ("sM" if r < 1 else ("mS" if r < 9 else "S"))
    return code, _GROUPS[code]


def _class_percent(sample, lo: float, hi: float) -> float:
    a = 0.0 if lo <= 0 else float(sample.fraction_finer(lo))
    b = 1.0 if math.isinf(hi) else float(sample.fraction_finer(hi))
    return 100.0 * max(b - a, 0.0)


def modes(sample, max_modes: int = 3) -> list[dict[str, float]]:
    """Local maxima of the mass per unit φ, largest first: {"mm", "phi", "percent_per_phi"}."""
    e = sample.edges
    width = np.log2(e[1:] / e[:-1])
    dens = sample.f / width
    d = sample.diameters_mm
    pk = []
    for i in range(dens.size):
        left = dens[i - 1] if i > 0 else -1.0
        right = dens[i + 1] if i + 1 < dens.size else -1.0
        if (
            dens[i] > 0
            and dens[i] > left
            and dens[i] >= right
            and not (dens[i] == right and i + 1 < dens.size)
        ):
            pk.append(i)
    pk.sort(key=lambda i: -dens[i])
    return [
        {"mm": float(d[i]), "phi": float(phi_from_mm(d[i])), "percent_per_phi": float(100 * dens[i])}
        for i in pk[:max_modes]
    ]


def _size_term(name: str) -> str:
    return name.rsplit(" ", 1)[0].title()


def gradistat(sample) -> dict[str, Any]:
    """The statistics listed in the module docstring as one flat dict (keys with units)."""
    out: dict[str, Any] = {}
    ps = (5, 10, 16, 25, 50, 75, 84, 90, 95)
    dmm = {p: sample.percentile(p) for p in ps}
    for p in ps:
        out[f"D{p}_mm"] = dmm[p]
        out[f"phi{p}"] = float(-math.log2(dmm[100 - p]))  # φx: x % coarser
    ph = {p: float(-math.log2(dmm[p])) for p in ps}  # φ of D_p
    out["D90/D10"] = dmm[90] / dmm[10]
    out["D90-D10_mm"] = dmm[90] - dmm[10]
    out["D75/D25"] = dmm[75] / dmm[25]
    out["D75-D25_mm"] = dmm[75] - dmm[25]
    out["phi(D10)/phi(D90)"] = ph[10] / ph[90] if ph[90] != 0 else float("nan")
    out["phi(D10)-phi(D90)"] = ph[10] - ph[90]
    out["phi(D25)/phi(D75)"] = ph[25] / ph[75] if ph[75] != 0 else float("nan")
    out["phi(D25)-phi(D75)"] = ph[25] - ph[75]
    out["trask_sorting_So"] = math.sqrt(dmm[75] / dmm[25])
    out["krumbein_QD_phi"] = 0.5 * (ph[25] - ph[75])
    md = modes(sample, max_modes=10)
    n_modes = len(md)
    out["sample_type"] = {1: "unimodal", 2: "bimodal", 3: "trimodal"}.get(n_modes, "polymodal")
    for k, m in enumerate(md[:3], start=1):
        out[f"mode{k}_mm"] = m["mm"]
        out[f"mode{k}_phi"] = m["phi"]
    gravel = _class_percent(sample, 2.0, math.inf)
    sand = _class_percent(sample, 0.063, 2.0)
    mud = _class_percent(sample, 0.0, 0.063)
    out["gravel_percent"], out["sand_percent"], out["mud_percent"] = gravel, sand, mud
    classes = {}
    for name, lo, hi in WENTWORTH_CLASSES:
        classes[name] = _class_percent(sample, lo, hi)
        out[f"{name}_percent"] = classes[name]
    code, group = folk_1954_group(gravel, sand, mud)
    out["folk_1954_group_code"] = code
    out["folk_1954_group"] = group
    out["sediment_name"] = _sediment_name(code, group, classes)
    return out


def _dominant(classes: dict[str, float], kind: str) -> str | None:
    cand = {k: v for k, v in classes.items() if k.endswith(kind) and k not in ("boulders", "cobbles")}
    if not cand or max(cand.values()) <= 0:
        return None
    return max(cand, key=cand.get)


def _sediment_name(code: str, group: str, classes: dict[str, float]) -> str:
    """GRADISTAT-style name: the size terms of the dominant gravel and sand classes put before the
    words 'Gravel'/'Gravelly' and 'Sand'/'Sandy' of the group."""
    g = _dominant(classes, "gravel")
    s = _dominant(classes, "sand")
    words = group.split()
    out = []
    for w in words:
        if w in ("Gravel", "Gravelly") and g and "(g)" not in code:
            out.append(f"{_size_term(g)} {w}")
        elif w in ("Sand", "Sandy") and s:
            out.append(f"{_size_term(s)} {w}")
        else:
            out.append(w)
    return " ".join(out)
