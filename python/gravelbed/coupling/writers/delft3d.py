"""Delft3D-4: a ``.mor`` ``[Underlayer]`` block, its ``IniComp`` bed-composition file and the ``.sed`` file,
checked against ``rdmorlyr.f90`` (``rdmorlyr``, ``rdinimorlyr``) and ``bedcomposition_module.f90``
(``allocmorlyr``, ``getporosity``) of Deltares/Delft3D ``src/utils_gpl/morphology`` (2011–2026 header)."""

from __future__ import annotations

from ..._version import __version__
from ..layers import LayeredBed, LayerPorosity
from ._common import ModelFiles, Writer, fmt, header_lines, layer_text, real


def _delft3d_names(bed: LayeredBed) -> list[str]:
    """[Sediment] names, one per class, labelled with the class diameter: S1_1.41mm, S2_2.83mm …"""
    return [f"S{i}_{d:.3g}mm" for i, d in enumerate(bed.diameters_mm, start=1)]


def _delft3d_sedtyp(d_mm: float) -> str:
    # 'bedload' (gravel, no suspension) and 'sand' are read by Delft3D-4's rdsed and, deprecated but mapped,
    # by the newer shared rdsed (bedload -> sand + TRA_BEDLOAD)
    return "bedload" if d_mm >= 2.0 else "sand"


def files(bed: LayeredBed, por: LayerPorosity, names: dict[str, str]) -> ModelFiles:
    """The ``.mor`` block (``main``), the ``IniComp`` file (``inicomp``) and the ``.sed`` file (``sed``),
    the main file naming the other two by ``names``."""
    inicomp_name, sed_name = names["inicomp"], names["sed"]
    n_lay = len(bed.layers)
    t = bed.thicknesses
    names = _delft3d_names(bed)
    n_top = float(por.values[0])
    cdryb = bed.density * (1.0 - n_top)
    head = header_lines(
        bed,
        por,
        "Delft3D-4 FLOW morphology (rdmor, rdmorlyr.f90, rdsed, bedcomposition_module.f90 of Deltares)",
    )
    head += [
        f"Files: this .mor (Filmor in the .mdf), {sed_name} (Filsed) and {inicomp_name} (IniComp).",
        "Fractions 'sand' (< 2 mm) must also be constituents of the .mdf (Namc<i> = their Name);",
        "'bedload' fractions (>= 2 mm, no suspension) are only in the .sed file.",
        "IUnderLyr = 2 (graded bed): layer 1 = transport layer (ThTrLyr), the last = base layer,",
        "MxNULyr = N-2 underlayers in between (nlyr = 2 + NLaLyr + NEuLyr, allocmorlyr).",
        "IPorosity = 0: porosity enters only through CDryB per fraction in the .sed file",
        "(IPorosity 1/2 are Delft3D's own Frings / Weltje formulas, getporosity); Delft3D-4",
        "has no per-layer porosity keyword. A layer's volume is sum(mass_i / CDryB_i): a",
        "per-fraction CDryB carries a porosity that depends on composition only through the",
        "fractions' own values, never one set per layer. Here every fraction gets the top",
        f"(transport) layer's CDryB = RhoSol*(1-n) = {cdryb:.2f} kg/m3, so every layer is given",
        "the top layer's porosity. The CDryB each layer would need:",
    ]
    head += [
        f"  {layer_text(lay.name)}: CDryB = {bed.density * (1 - n):.2f} kg/m3"
        for lay, n in zip(bed.layers, por.values, strict=True)
    ]
    head += [
        "To compute porosity per layer, replace getporosity by gravelbed's exported module",
        "(gravelbed export --format fortran).",
    ]
    if any(d < 0.0625 for d in bed.diameters_mm):
        head += [
            "Classes finer than 0.0625 mm are written as 'sand' (non-cohesive): mud needs",
            "cohesive parameters (WS0, EroPar, TcrSed, TcrEro) that a grain-size curve does not give.",
        ]
    mor = [f"# {h}" for h in head]
    mor += [
        "[MorphologyFileInformation]",
        f"   FileCreatedBy    = gravelbed {__version__}",
        "   FileVersion      = 02.00",
        "[Morphology]",
        "# other keywords keep Delft3D's defaults (BedUpd and CmpUpd true, rdmor)",
        "   MorFac           = 1.0",
        "[Underlayer]",
        "   IUnderLyr        = 2",
        "   TTLForm          = 1",
        f"   ThTrLyr          = {fmt(t[0])}",
    ]
    n_under = max(n_lay - 2, 0)
    mor.append(f"   MxNULyr          = {n_under}")
    if n_under > 0:
        mor.append(f"   ThUnLyr          = {fmt(float(t[1:-1].max()))}")
    mor += ["   IPorosity        = 0", f"   IniComp          = {inicomp_name}"]
    sed = [f"# {h}" for h in head]
    sed += [
        "[SedimentFileInformation]",
        f"   FileCreatedBy    = gravelbed {__version__}",
        "   FileVersion      = 02.00",
        "[SedimentOverall]",
        "   IopSus           = 0",
    ]
    e = bed.edges_mm
    for i, (name, d) in enumerate(zip(names, bed.diameters_mm, strict=True)):
        sed += [
            "[Sediment]",
            f"# class {i + 1}: {fmt(e[i])}-{fmt(e[i + 1])} mm, D = sqrt(lo*hi) = {d:.4g} mm",
            f"   Name             = #{name}#",
            f"   SedTyp           = {_delft3d_sedtyp(d)}",
            f"   RhoSol           = {fmt(bed.density)}",
            f"   SedDia           = {real(d / 1000.0)}",
            f"   CDryB            = {cdryb:.4f}",
            "# IniSedThick: overruled by IniComp of the .mor; total bed thickness here",
            f"   IniSedThick      = {fmt(float(t.sum()))}",
        ]
    ini = [f"# {h}" for h in head]
    ini += [
        "[BedCompositionFileInformation]",
        "   FileCreatedBy    = gravelbed " + __version__,
        "   FileVersion      = 01.00",
    ]
    for lay in bed.layers:
        ini += [
            "[Layer]",
            f"# {layer_text(lay.name)}",
            "   Type             = mass fraction",
            f"   Thick            = {fmt(lay.thickness_m)}",
        ]
        for i, f in enumerate(lay.sample.fractions, start=1):
            d = bed.diameters_mm[i - 1]
            ini.append(f"# Fraction{i} = {names[i - 1]}: {fmt(e[i - 1])}-{fmt(e[i])} mm, D = {d:.4g} mm")
            ini.append(f"   Fraction{i:<9d}= {f:.8f}")
    return {"main": "\n".join(mor) + "\n", "inicomp": "\n".join(ini) + "\n", "sed": "\n".join(sed) + "\n"}


WRITER = Writer("delft3d", files, siblings={"inicomp": "_inicomp.ini", "sed": ".sed"})
