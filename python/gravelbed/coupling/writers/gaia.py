"""TELEMAC-GAIA: steering-file lines (+ a ``USER_BED_INIT`` body when the layers differ in composition),
checked against openTELEMAC v8p4 ``sources/gaia/gaia.dico`` and ``lecdon_gaia.f``,
``bed1_init_sediment_gaia.f``, ``user_bed_init.f`` (repository tomsail/telemac-conda, commit 5267f24)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..layers import LayeredBed, LayerPorosity
from ._common import ModelFiles, Writer, header_lines, layer_text, real, wrap_list


def files(
    bed: LayeredBed, por: LayerPorosity, names: dict[str, str], active_layer_m: float | None = None
) -> ModelFiles:
    """The steering-file lines (``main``) and, when the layers differ in composition, the ``USER_BED_INIT``
    Fortran (``user_bed_init``, named ``names["user_bed_init"]`` in FORTRAN FILE). ``active_layer_m``:
    ACTIVE LAYER THICKNESS (default: the top layer's thickness)."""
    fortran_name = names.get("user_bed_init", "")
    n_cls = len(bed.diameters_mm)
    n_lay = len(bed.layers)
    top_t = bed.layers[0].thickness_m
    elay = top_t if active_layer_m is None else float(active_layer_m)
    if not (math.isfinite(elay) and elay > 0):
        raise ValueError(f"active_layer_m = {elay:g}: the active layer thickness must be > 0 m")
    if n_cls == 1 and n_lay > 1:
        raise ValueError(
            "model gaia: GAIA refuses several layers with a single non-cohesive class "
            "(bed1_init_sediment_gaia.f: 'ONLY 1 NON-COHESIVE CLASS AND SEVERAL LAYERS'); give one layer"
        )
    head = header_lines(
        bed, por, "TELEMAC-GAIA, openTELEMAC v8p4 (gaia.dico of tomsail/telemac-conda@5267f24)"
    )
    head += [
        "keywords verified in gaia.dico: all below; values per lecdon_gaia.f /",
        "bed1_init_sediment_gaia.f. Long lists continue on the next line within",
        "71 columns, as TELEMAC's own writer (format72, execution/tools.py).",
        "Several classes: GAIA adds an active layer on top (NOMBLAY = NUMSTRAT+1);",
        "LAYERS NON COHESIVE BED POROSITY then takes NUMSTRAT+1 values, the",
        "first for the active layer (given the top stratum's porosity here).",
        "Merge: put these lines into the GAIA steering file that TELEMAC-2D's",
        "GAIA STEERING FILE names, replacing any lines with the same keywords.",
        "ACTIVE LAYER THICKNESS: GAIA's default 10000 m would mix every stratum",
        "into the active layer (bed1_init_sediment_gaia.f: ELAY = ELAY0, filled",
        "from the strata below); here it is "
        + ("the top layer's thickness," if active_layer_m is None else "the value given,"),
        "the same choice as the Delft3D writer's ThTrLyr (--active-layer-m sets it).",
        "BED LOAD FOR ALL SANDS = YES: its default NO moves no non-cohesive",
        "class. The transport formula is left at GAIA's default (BED-LOAD",
        "TRANSPORT FORMULA FOR ALL SANDS = 1, Meyer-Peter & Mueller); 10",
        "(Wilcock & Crowe) is GAIA's graded-sediment formula.",
    ]
    lines = [f"/ {h}" for h in head]
    d_m = [real(d / 1000.0) for d in bed.diameters_mm]
    lines += wrap_list("CLASSES TYPE OF SEDIMENT", ["NCO"] * n_cls)
    lines += wrap_list("CLASSES SEDIMENT DIAMETERS", d_m)
    lines += wrap_list("CLASSES SEDIMENT DENSITY", [real(bed.density)] * n_cls)
    lines.append(f"NUMBER OF LAYERS FOR INITIAL STRATIFICATION = {n_lay}")
    lines += wrap_list("LAYERS INITIAL THICKNESS", [real(t) for t in bed.thicknesses])
    poros = list(por.values)
    if n_cls > 1:
        poros = [poros[0], *poros]
    lines += wrap_list("LAYERS NON COHESIVE BED POROSITY", [f"{n:.6f}" for n in poros])
    top = bed.layers[0].sample.fractions
    lines += wrap_list("CLASSES INITIAL FRACTION", [f"{f:.8f}" for f in _sum_to_one(top)])
    lines.append("BED LOAD FOR ALL SANDS = YES")
    if n_cls > 1:
        lines.append(f"ACTIVE LAYER THICKNESS = {real(elay)}")
    files = {"main": "\n".join(lines) + "\n"}
    if not bed.uniform_composition():
        lines[len(head) : len(head)] = [
            "/ The layers differ in composition: CLASSES INITIAL FRACTION holds the",
            "/ top layer only; the user Fortran sets every stratum (USER_BED_INIT) and",
            "/ must be listed in FORTRAN FILE (below). If the case already has a",
            "/ FORTRAN FILE, copy USER_BED_INIT into it, or give a folder holding both.",
        ]
        lines.append(f"FORTRAN FILE = '{fortran_name or 'user_bed_init.f'}'")
        files["main"] = "\n".join(lines) + "\n"
        files["user_bed_init"] = _gaia_user_bed_init(bed, head)
    return files


def _sum_to_one(f: Sequence[float]) -> list[float]:
    """Fractions rounded to 8 decimals with the largest corrected so that they sum to 1 (GAIA checks
    |Σ − 1| < 1e-8 for CLASSES INITIAL FRACTION, lecdon_gaia.f, and 1e-7 per layer)."""
    r = [round(float(x), 8) for x in f]
    k = int(np.argmax(r))
    r[k] = round(r[k] + (1.0 - math.fsum(r)), 8)
    return r


def _fortran_double(x: float) -> str:
    """A double-precision Fortran literal, e.g. 1.50000000D-01."""
    return f"{x:.8E}".replace("E", "D")


def _gaia_user_bed_init(bed: LayeredBed, head: list[str]) -> str:
    lines = [f"! {h}" for h in head]
    lines += [
        "!                   ************************",
        "                    SUBROUTINE USER_BED_INIT",
        "!                   ************************",
        "     &(NUMSTRAT,NPOIN,NSICLA,ESTRATUM,RATIO_INIT)",
        "!     interface as in openTELEMAC v8p4 sources/gaia/user_bed_init.f",
        "      USE BIEF",
        "      USE DECLARATIONS_SPECIAL",
        "      IMPLICIT NONE",
        "      INTEGER,         INTENT(IN)   :: NUMSTRAT,NPOIN,NSICLA",
        "      DOUBLE PRECISION,INTENT(INOUT):: ESTRATUM(NUMSTRAT,NPOIN)",
        "      DOUBLE PRECISION,INTENT(INOUT):: RATIO_INIT(NSICLA,NUMSTRAT,NPOIN)",
        "      INTEGER            :: IPOIN",
        f"      IF(NUMSTRAT.NE.{len(bed.layers)}.OR.NSICLA.NE.{len(bed.diameters_mm)}) THEN",
        "        WRITE(LU,*) 'USER_BED_INIT: NUMSTRAT OR NSICLA DIFFER'",
        "        CALL PLANTE(1)",
        "        STOP",
        "      ENDIF",
        "      DO IPOIN=1,NPOIN",
    ]
    for k, lay in enumerate(bed.layers, start=1):
        lines.append(f"!       stratum {k}: {layer_text(lay.name)}")
        lines.append(f"        ESTRATUM({k},IPOIN) = {_fortran_double(lay.thickness_m)}")
        for i, f in enumerate(_sum_to_one(lay.sample.fractions), start=1):
            lines.append(f"        RATIO_INIT({i},{k},IPOIN) = {_fortran_double(f)}")
    lines += ["      ENDDO", "      RETURN", "      END", ""]
    return "\n".join(lines)


WRITER = Writer("gaia", files, siblings={"user_bed_init": "_user_bed_init.f"}, options=("active_layer_m",))
