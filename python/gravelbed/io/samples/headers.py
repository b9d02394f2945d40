"""The one header normaliser of users' sample files: a column name -> its role, unit and words
(English or German; the unit separated from the words and converted to mm)."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

# ------------------------------------------------------------------------------------------------
# header normaliser

_UNITS = {
    "mm": "mm",
    "millimetre": "mm",
    "millimeter": "mm",
    "cm": "cm",
    "um": "um",
    "micron": "um",
    "microns": "um",
    "micrometre": "um",
    "micrometer": "um",
    "micrometres": "um",
    "micrometers": "um",
    "phi": "phi",
    "g": "g",
    "gram": "g",
    "grams": "g",
    "kg": "kg",
    "mg": "mg",
    "%": "%",
    "percent": "%",
    "pct": "%",
    "prozent": "%",
    "fraction": "fraction",
}
_SIZE_WORDS = {
    "size",
    "grainsize",
    "sievesize",
    "grain",
    "particle",
    "aperture",
    "sieve",
    "sieves",
    "opening",
    "mesh",
    "meshsize",
    "diameter",
    "d",
    "phi",
    "nominal",
    "nominale",
    "siebweite",
    "maschenweite",
    "sieb",
    "korngroesse",
    "korndurchmesser",
    "korn",
    "groesse",
    "durchmesser",
}
_NUMBER_WORDS = {"no", "nr", "number", "num", "#"}  # "Sieve No." holds ASTM sieve numbers, not sizes
_FINER_WORDS = {"finer", "passing", "pass", "passed", "durchgang", "siebdurchgang", "unterkorn"}
_RETAINED_WORDS = {"retained", "rueckstand", "siebrueckstand", "residue", "on"}
_MASS_WORDS = {"mass", "weight", "wt", "masse", "gewicht"}
_CUM_WORDS = {"cumulative", "cum", "kumulativ", "kumuliert", "summe", "sum"}
_SAMPLE_WORDS = ({"sample"}, {"samples"}, {"name"}, {"id"}, {"sample", "id"}, {"sample", "name"})
_SAMPLE_WORDS += ({"station"}, {"probe"}, {"probenname"}, {"probe", "nr"})
_LOWER_WORDS = {"lower", "lo", "from", "dmin", "min", "von"}
_UPPER_WORDS = {"upper", "hi", "to", "dmax", "max", "bis"}
_EDGE_WORDS = {"edge", "bound", "limit", "class", "size", "d", "grenze"}
_VALUE_WORDS = ({"value"}, {"fraction"}, {"percent"}, {"frac"}, {"share"})
_PCTCOL_WORDS = ({"percentile"}, {"p"}, {"pct"})

ROLES = ("size", "lower", "upper", "sample", "percentile", "pcol", "finer", "retained", "pct_retained")
ROLES += ("cum_retained", "value", "sieve_number", "other")


@dataclass(frozen=True)
class Header:
    """What a column header says: ``role`` (one of :data:`ROLES`), ``unit`` (``mm``, ``um``, ``cm``,
    ``phi``, ``g``, ``kg``, ``mg``, ``%``, ``fraction`` or ``None``) and, for a ``D<p>`` column, ``p``."""

    name: str
    role: str
    unit: str | None = None
    p: float | None = None


def _fold(s: str) -> str:
    s = str(s).strip().lower()
    for a, b in (("µ", "u"), ("μ", "u"), ("φ", " phi "), ("ö", "oe"), ("ü", "ue"), ("ä", "ae"), ("ß", "ss")):
        s = s.replace(a, b)
    return s


def _tokens(name) -> tuple[list[str], str | None]:
    """(words, unit) of a column header."""
    s = _fold(name)
    unit = None
    # a unit in brackets anywhere: (mm), [g], {µm}; "in mm"
    for m in re.finditer(r"[\(\[\{]\s*([^\)\]\}]*?)\s*[\)\]\}]", s):
        u = m.group(1).replace(" ", "")
        if u in _UNITS:
            unit = unit or _UNITS[u]
    s = re.sub(r"[\(\[\{]\s*([^\)\]\}]*?)\s*[\)\]\}]", r" \1 ", s)
    s = s.replace("%", " % ").replace("#", " # ")
    toks = [t for t in re.split(r"[\s_\-\.,:;/\\=]+", s) if t]
    words: list[str] = []
    for i, t in enumerate(toks):
        if t == "in" and i + 1 < len(toks) and toks[i + 1] in _UNITS:
            continue
        if t in _UNITS and (t != "g" or words or i > 0) and (t != "phi" or words):
            unit = unit or _UNITS[t]
            if t in ("%", "percent", "fraction"):
                words.append(t if t != "%" else "percent")
            continue
        # "size_mm", "d50mm", "aperture_um" written as one token
        m = re.match(r"^([a-z]+?)(mm|um|phi)$", t)
        if m and m.group(1) in _SIZE_WORDS | {"aperture", "diameter", "size"}:
            unit = unit or _UNITS[m.group(2)]
            t = m.group(1)
        words.append(t)
    return words, unit


def classify_header(name) -> Header:
    """The role and unit of a column header (see the module docstring)."""
    words, unit = _tokens(name)
    ws = set(words)
    n = str(name)
    if not words:
        return Header(n, "other", unit)
    if any(ws == w for w in _SAMPLE_WORDS):
        return Header(n, "sample", unit)
    joined = "".join(w for w in words if w not in ("percent",))
    m = re.match(r"^d(\d+(?:\.\d+)?)(mm|um|phi)?$", joined)
    if m:
        return Header(n, "percentile", unit or (m.group(2) and _UNITS[m.group(2)]), float(m.group(1)))
    if any(ws == w for w in _PCTCOL_WORDS):
        return Header(n, "pcol", unit)
    if words[0] in _LOWER_WORDS and ws - {words[0]} <= _EDGE_WORDS:
        return Header(n, "lower", unit)
    if words[0] in _UPPER_WORDS and ws - {words[0]} <= _EDGE_WORDS:
        return Header(n, "upper", unit)
    if ws & _FINER_WORDS:
        return Header(n, "finer", unit)
    if ws & _RETAINED_WORDS and ws & _CUM_WORDS:
        return Header(n, "cum_retained", unit)
    if ws & (_RETAINED_WORDS | _MASS_WORDS):
        pct = unit in ("%", "fraction") or "percent" in ws
        return Header(n, "pct_retained" if pct else "retained", unit)
    if ws == {"cumulative"} or ws == {"cumulative", "percent"}:
        return Header(n, "finer", unit)
    if ws & _NUMBER_WORDS and ws & {"sieve", "mesh", "sieb"}:
        return Header(n, "sieve_number", unit)
    if ws <= _SIZE_WORDS and "percent" not in ws:
        if "phi" in ws:
            unit = "phi"
        return Header(n, "size", unit)
    if any(ws == w for w in _VALUE_WORDS):
        return Header(n, "value", unit)
    return Header(n, "other", unit)


def _size_conv(h: Header, where: str):
    """A function turning the column's numbers into mm."""
    u = h.unit
    if u in (None, "mm"):
        return lambda v: np.asarray(v, dtype=np.float64)
    if u == "um":
        return lambda v: np.asarray(v, dtype=np.float64) * 1e-3
    if u == "cm":
        return lambda v: np.asarray(v, dtype=np.float64) * 10.0
    if u == "phi":
        return lambda v: np.exp2(-np.asarray(v, dtype=np.float64))
    raise ValueError(f"{where}: column {h.name!r} holds sizes but its unit is {u!r} (use mm, µm, cm or phi)")
