"""CROCO/MUSTANG: namelist values (``paraMUSTANG*.txt``, ``parasubstance_MUSTANG*.txt``), checked against
``MUSTANG/comMUSTANG.F90``, ``initMUSTANG.F90``, ``substance.F90``, ``sed_MUSTANG.F90``
(``MUSTANGV2_comp_poro_mixsed``) and ``NAM_CASES/*`` of CROCO (copy yoyor00/MyCROCO). Uniform
initialisation: one composition for the whole bed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..layers import LayeredBed, LayerPorosity
from ._common import ModelFiles, Writer, fmt, header_lines, need_uniform

MUSTANG_PORO_MIN = 0.2  # MUSTANG's default poro_min (comMUSTANG.F90)


def _dyadic_sum_to_one(f: Sequence[float], bits: int = 24) -> list[float]:
    """Fractions rounded to multiples of 2^-bits (exact in single precision for bits <= 24), the largest
    corrected so that they sum to exactly 1 in single and double precision whatever the order of
    summation (MUSTANG stops unless the sum of cini_sed is exactly 1, ``tot_csed_init .NE. 1.0_rsh`` in
    MUSTANG_sedinit)."""
    scale = 2**bits
    k = [round(float(x) * scale) for x in f]
    k[int(np.argmax(k))] += scale - sum(k)
    return [ki / scale for ki in k]


def files(bed: LayeredBed, por: LayerPorosity, names: dict[str, str]) -> ModelFiles:
    """The one file of mustang (``main``); ``names`` is empty (no file beside it)."""
    need_uniform(
        bed,
        "mustang",
        "MUSTANG's uniform initialisation (l_unised) holds one composition; layered beds need "
        "its netCDF file",
    )
    t = bed.thicknesses
    if not np.allclose(t, t[0], rtol=1e-9):
        raise ValueError(
            "model mustang: layers[].thickness_m must be equal (l_unised: dzs = hseduni/(ksmauni-ksmiuni+1), "
            f"MUSTANG_sedinit), got {t.tolist()}"
        )
    n = por.values[0]
    d = bed.diameters_mm
    f = _dyadic_sum_to_one(bed.layers[0].sample.fractions)
    order = np.argsort(d)[::-1]  # MUSTANG: coarsest first
    grav = [i for i in order if d[i] >= 2.0]
    sand = [i for i in order if d[i] < 2.0]
    head = header_lines(bed, por, "CROCO/MUSTANG (comMUSTANG.F90, sed_MUSTANG.F90, substance.F90 of CROCO)")
    head += [
        "Fragments to merge into paraMUSTANG*.txt and parasubstance_MUSTANG.txt; the other",
        "fields of each group (tocd_n, l_bedload_n, names ...) are yours.",
        "cseduni = RhoS*(1-n): MUSTANG's bed concentration c_sedtot is (1-poro)*ros",
        "(MUSTANGV2_fusion_with_poro: dzs = mass/((1-poro)*ros), sed_MUSTANG.F90).",
        "With key_MUSTANG_V2 the porosity is recomputed (MUSTANGV2_comp_poro_mixsed): the",
        "gravel/sand part is Awooster*sigma_g^Bwooster and, without mud, the bed porosity;",
        "Awooster = n, Bwooster = 0 holds it at gravelbed's n (poro_option 2 then applies",
        "max(poro, poro_min)). Classes >= 2 mm go to nmlgravels, finer to nmlsands, each",
        "coarsest first (order required in sed_MUSTANG.F90).",
    ]
    lines = [f": {h}" for h in head]
    lines += [
        "&namsedim_init",
        "   l_unised = .true.",
        f"   hseduni = {fmt(float(t.sum()))}",
        f"   cseduni = {bed.density * (1.0 - n):.4f}",
        "   ksmiuni = 1",
        f"   ksmauni = {len(t)}",
        "/",
        "&namsedim_poro",
        "   poro_option = 2",
        f"   Awooster = {n:.6f}",
        "   Bwooster = 0.0",
        *([f"   poro_min = {n:.6f}"] if n < MUSTANG_PORO_MIN else []),
        "/",
        f": parasubstance_MUSTANG.txt, &nmlnbvar: nv_grav = {len(grav)}, nv_sand = {len(sand)}",
    ]
    for group, idx, tag in (("nmlgravels", grav, "G"), ("nmlsands", sand, "S")):
        if not idx:
            continue
        lines.append(f"&{group}")
        for k, i in enumerate(idx, start=1):
            lines += [
                f"    name_var_n({k})='{tag}{d[i]:.4g}mm'",
                f"      diam_n({k})={d[i] / 1000.0:.8g}",
                f"      ros_n({k})={bed.density:.6g}",
                f"      cini_sed_n({k})={f[i]!r}",
            ]
        lines.append("/")
    return {"main": "\n".join(lines) + "\n"}


WRITER = Writer("mustang", files)
