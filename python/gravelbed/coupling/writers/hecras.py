"""HEC-RAS: a grain-class table (CSV) with the bed gradation and porosity per class, from the HEC-RAS
1D/2D sediment user's manuals (hec.usace.army.mil/confluence/rasdocs, pages cited in
``docs/model-inputs.md``)."""

from __future__ import annotations

import math

import numpy as np

from ...grains.sample import GrainSizeSample
from ..layers import LayeredBed, LayerPorosity
from ._common import ModelFiles, Writer, fmt, header_lines, layer_text

# HEC-RAS's 20 default grain classes (AGU scale, D = 2^psi, 0.002-2048 mm; the 1D manual's "Define grain
# classes" and the 2D manual's "User Defined Grain Classes"). Names: the 2D technical reference's Table 2-1
# ("Sediment grain size aggregate names utilized in HEC-RAS") gives them up to Medium Gravel (8-16 mm); the
# coarser seven are the AGU (Lane 1947) names that scale continues with, not read on a HEC page.
HECRAS_EDGES_MM = (0.002, 0.004, 0.008, 0.016, 0.032, 0.0625, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
HECRAS_EDGES_MM += (32.0, 64.0, 128.0, 256.0, 512.0, 1024.0, 2048.0)
HECRAS_CLASS_NAMES = (
    "Clay",
    "Very Fine Silt",
    "Fine Silt",
    "Medium Silt",
    "Coarse Silt",
    "Very Fine Sand",
    "Fine Sand",
    "Medium Sand",
    "Coarse Sand",
    "Very Coarse Sand",
    "Very Fine Gravel",
    "Fine Gravel",
    "Medium Gravel",
    "Coarse Gravel",
    "Very Coarse Gravel",
    "Small Cobbles",
    "Large Cobbles",
    "Small Boulders",
    "Medium Boulders",
    "Large Boulders",
)
HECRAS_SNAP = 0.015  # a class edge within 1.5 % of a HEC-RAS edge is that edge (a 0.063 mm sieve is 0.0625)


def _hecras_fractions(sample: GrainSizeSample) -> tuple[np.ndarray, bool]:
    """The sample's mass fractions in HEC-RAS's 20 classes, and whether that needed interpolation (an
    edge of the sample that is not a HEC-RAS edge: its class is split log-linearly, as everywhere in
    gravelbed.grains.sample)."""
    he = np.asarray(HECRAS_EDGES_MM)
    e = np.asarray(sample.edges_mm, dtype=float)
    if e[0] < he[0] * (1 - HECRAS_SNAP) or e[-1] > he[-1] * (1 + HECRAS_SNAP):
        raise ValueError(
            f"model hecras: classes {e[0]:g}-{e[-1]:g} mm reach outside HEC-RAS's 0.002-2048 mm grain classes"
        )
    snapped = e.copy()
    exact = True
    for i, x in enumerate(e):
        j = int(np.argmin(np.abs(np.log(he / x))))
        if abs(he[j] / x - 1) <= HECRAS_SNAP:
            snapped[i] = he[j]
        else:
            exact = False
    s2 = GrainSizeSample.from_class_fractions(snapped, sample.fractions, sample.name)
    F = np.atleast_1d(s2.fraction_finer(he))
    F[0], F[-1] = 0.0, 1.0
    return np.diff(F).clip(0.0, None), not exact


def files(bed: LayeredBed, por: LayerPorosity, names: dict[str, str]) -> ModelFiles:
    """The one file of hecras (``main``); ``names`` is empty (no file beside it)."""
    he = np.asarray(HECRAS_EDGES_MM)
    fr = [_hecras_fractions(lay.sample) for lay in bed.layers]
    interpolated = any(f[1] for f in fr)
    head = header_lines(
        bed, por, "HEC-RAS 1D/2D sediment (User Defined Grain Classes, Bed Gradation; rasdocs)"
    )
    head += [
        "HEC-RAS's 20 default grain classes (AGU scale, 0.002-2048 mm) with their names; per layer",
        "the bed gradation (Grain Class %, % finer at the class top) and the porosity per class.",
        "Enter the gradation in the Bed Gradation editor (Grain Class % mode) and the porosity",
        "and dry bulk density (BD) in User Defined Grain Classes. HEC-RAS mixes class porosities",
        "by Colby (1963), f/(1-n_mix) = sum f_k/(1-n_k) (2D technical reference, 'Porosity'), so",
        "giving every class the layer's porosity n returns n for the mixture. The grain-class",
        "table is model-wide: use the porosity column of the layer you model.",
        (
            "Some class edges of the input are not HEC-RAS edges: those classes were split log-linearly in D."
            if interpolated
            else "Every class edge of the input is a HEC-RAS edge (within 1.5 %): no interpolation."
        ),
    ]
    head += [
        f"  {layer_text(lay.name)}: dry bulk density (BD) = {bed.density * (1 - n):.2f} kg/m3 "
        f"(SG = {bed.density / 1000:.4g})"
        for lay, n in zip(bed.layers, por.values, strict=True)
    ]
    lines = [f"# {h}" for h in head]
    cols = ["class", "name", "d_lower_mm", "d_upper_mm", "d_mean_mm"]
    for lay in bed.layers:
        name = layer_text(lay.name)
        cols += [f"{name}_percent", f"{name}_percent_finer", f"{name}_porosity"]
    lines.append(",".join(cols))
    cum = [np.cumsum(f) for f, _ in fr]
    for i, name in enumerate(HECRAS_CLASS_NAMES):
        row = [f"{i + 1}", name, fmt(he[i]), fmt(he[i + 1]), fmt(math.sqrt(he[i] * he[i + 1]))]
        for (f, _), c, n in zip(fr, cum, por.values, strict=True):
            row += [f"{100 * f[i]:.6f}", f"{100 * min(c[i], 1.0):.6f}", f"{n:.6f}"]
        lines.append(",".join(row))
    return {"main": "\n".join(lines) + "\n"}


WRITER = Writer("hecras", files)
