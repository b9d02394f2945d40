"""What every result row of :mod:`gravelbed.workflows.sample_porosity` shares: the row itself, the
plausibility window and its flag, the relative tolerance of validity bounds, and the ``model`` argument
(:data:`SHIPPED`, None, a path or a loaded model). A leaf module, so the formula, surrogate and table
modules of the sample workflow can all use it without importing each other.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

__all__ = ["SHIPPED", "VALIDITY_REL_TOL", "PHYSICAL_RANGE", "resolve_model"]

SHIPPED = "shipped"
"""The default of every ``model`` argument here: the shipped sample-level surrogate
(:func:`gravelbed.learn.portable.load_shipped_model`). ``model=None`` gives the formulas alone; a path or a
:class:`gravelbed.learn.portable.PortableModel` gives that model."""

VALIDITY_REL_TOL = 5e-3
"""A statistic within 0.5 % of a validity bound counts as inside it: the flag is decided on the unrounded
value, and a value that rounds to the bound at the 2–3 digits shown (σφ 2.004 or 1.9995 against 2) is
not flagged while one visibly beyond it is (σφ 2.02)."""

PHYSICAL_RANGE = (0.15, 0.55)
"""Porosities outside this range are flagged as implausible for a natural sand–gravel bed. A plausibility
window of our choosing (well-packed poorly sorted gravels reach ~0.2, loose uniform sands ~0.45), not a
published bound; the same tolerance as above applies."""


def _row(method: str, kind: str, value: float, flags: list[str], inputs: dict, codes=()) -> dict[str, Any]:
    """One result row. ``lower``/``upper``/``level`` (the interval), ``domain`` (inside | outside the
    surrogate's training domain) and ``domain_distance`` are the surrogate's; None for a formula."""
    return {
        "method": method,
        "kind": kind,
        "porosity": value,
        "lower": None,
        "upper": None,
        "level": None,
        "domain": None,
        "domain_distance": None,
        "inputs": inputs,
        "flags": flags,
        "flag_codes": list(codes),
    }


def _physical_flag(value: float, label: str) -> list[str]:
    lo, hi = PHYSICAL_RANGE
    if value < lo * (1 - VALIDITY_REL_TOL) or value > hi * (1 + VALIDITY_REL_TOL):
        return [
            f"{label}: porosity {value:.4g} outside the plausible range [{lo:g}, {hi:g}] for a natural bed"
        ]
    return []


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def resolve_model(model) -> tuple[Any, str]:
    """(the loaded model or None, its label in the results) for a ``model`` argument: :data:`SHIPPED`
    (the shipped sample-level model), None (no surrogate), a path to a model JSON or a loaded
    :class:`gravelbed.learn.portable.PortableModel`."""
    from ..learn.portable import load_model, load_shipped_model

    if model is None:
        return None, ""
    if isinstance(model, str) and model == SHIPPED:
        return load_shipped_model(), "shipped"
    if isinstance(model, (str, os.PathLike)):
        return load_model(model), Path(model).name
    return model, "model"
