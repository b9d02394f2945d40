"""SCHISM: ``sediment.nml`` values, checked against schism-dev/schism ``sample_inputs/sediment.nml``,
``src/Sediment/sed_init.F90`` and ``src/Sediment/sed_poro.F90``. One composition for the whole bed."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..layers import LayeredBed, LayerPorosity
from ._common import ModelFiles, Writer, fmt, header_lines, need_uniform


def schism_wooster_porosity(diameters_mm: Sequence[float], fractions: Sequence[float]) -> float:
    """What SCHISM's ``sed_comp_poro_noncoh`` (poro_option = 2, defaults Awooster = 0.42, Bwooster = −0.458)
    gives for one composition: σg = 2^std(ψ) of the class diameters (ψ = log2 D/mm), clipped to [1, 4],
    n = 0.42·σg^−0.458 (schism-dev/schism ``src/Sediment/sed_poro.F90``)."""
    psi = np.log2(np.asarray(diameters_mm, dtype=np.float64))
    f = np.asarray(fractions, dtype=np.float64)
    m = float(f @ psi)
    sg = min(max(2.0 ** math.sqrt(float(f @ (psi - m) ** 2)), 1.0), 4.0)
    return 0.42 * sg**-0.458


def files(bed: LayeredBed, por: LayerPorosity, names: dict[str, str]) -> ModelFiles:
    """The one file of schism (``main``); ``names`` is empty (no file beside it)."""
    need_uniform(bed, "schism", "SCHISM applies bed_frac_<i>.ic to all Nbed layers (sed_init.F90)")
    t = bed.thicknesses
    n_lay = len(t)
    if n_lay == 1 or np.allclose(t, t[0], rtol=1e-9):
        opt = 0
    elif np.allclose(t[1:], t[1], rtol=1e-9):
        opt = 1
    else:
        raise ValueError(
            "model schism: layers[2:].thickness_m must be equal (sedlay_ini_opt = 1: top layer "
            "toplay_inithick, "
            f"the others (bedthick_overall - toplay_inithick)/(Nbed-1), sed_init.F90), got {t.tolist()}"
        )
    d = bed.diameters_mm
    f = bed.layers[0].sample.fractions
    head = header_lines(
        bed, por, "SCHISM sediment.nml (schism-dev/schism sample_inputs/sediment.nml, May 2020)"
    )
    head += [
        "Merge these values into your sediment.nml (Sd50 in mm, as read by SCHISM).",
        "SCHISM has one porosity for the bed: poro_option = 1, porosity = gravelbed's value.",
        f"For comparison SCHISM's poro_option = 2 (Wooster, sed_poro.F90) would give "
        f"{schism_wooster_porosity(d, f):.4f}.",
        f"bedthick.ic (gr3, per node): {fmt(float(t.sum()))} m everywhere;",
        *[f"bed_frac_{i}.ic: {fi:.8f} everywhere" for i, fi in enumerate(f, start=1)],
        "Note: sediment.nml states SAND-like classes (iSedtype = 1) are limited to",
        "0.05 <= D50 < 2 mm and GRAVEL-like (2) is not available; iSedtype is left to you.",
    ]
    lines = [f"! {h}" for h in head]
    lines += ["&SED_CORE", "Sd50 = " + ", ".join(f"{x:.6g}d0" for x in d), "/", "&SED_OPT"]
    lines.append("Srho = " + ", ".join(f"{bed.density:.6g}d0" for _ in d))
    lines += [f"Nbed = {n_lay}", f"sedlay_ini_opt = {opt}"]
    if opt == 1:
        lines.append(f"toplay_inithick = {t[0]:.6g}d0")
    lines += ["poro_option = 1", f"porosity = {por.values[0]:.6f}", "/"]
    return {"main": "\n".join(lines) + "\n"}


WRITER = Writer("schism", files)
