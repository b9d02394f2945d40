"""Bed-layer input for morphodynamic models, with the porosity of each layer from gravelbed.

From a layered bed (top layer first; per layer a thickness and the mass fractions of the same grain
classes) and a porosity method (by default ``surrogate``: the shipped sample-level surrogate of
:mod:`gravelbed.surrogate`, fed each layer's grain size distribution; or an empirical predictor or packing
model of :mod:`gravelbed.predictors`, or a surrogate model file of either kind), write what each model
reads:

* ``gaia``    TELEMAC-GAIA steering-file lines (+ a ``USER_BED_INIT`` body when the layers differ in
  composition), checked against openTELEMAC v8p4 ``sources/gaia/gaia.dico`` and ``lecdon_gaia.f``,
  ``bed1_init_sediment_gaia.f``, ``user_bed_init.f`` (repository tomsail/telemac-conda, commit 5267f24);
* ``delft3d`` a Delft3D-4 ``.mor`` ``[Underlayer]`` block and its ``IniComp`` bed-composition file,
  checked against ``rdmorlyr.f90`` (``rdmorlyr``, ``rdinimorlyr``) and ``bedcomposition_module.f90``
  (``allocmorlyr``, ``getporosity``) of Deltares/Delft3D ``src/utils_gpl/morphology`` (2011–2026 header);
* ``schism``  ``sediment.nml`` values, checked against schism-dev/schism ``sample_inputs/sediment.nml``,
  ``src/Sediment/sed_init.F90`` and ``src/Sediment/sed_poro.F90``;
* ``mustang`` CROCO/MUSTANG namelist values (``paraMUSTANG*.txt``, ``parasubstance_MUSTANG*.txt``), checked
  against ``MUSTANG/comMUSTANG.F90``, ``initMUSTANG.F90``, ``substance.F90``, ``sed_MUSTANG.F90``
  (``MUSTANGV2_comp_poro_mixsed``) and ``NAM_CASES/*`` of CROCO (copy yoyor00/MyCROCO);
* ``hecras``  a HEC-RAS grain-class table (CSV) with the bed gradation and porosity per class, from the
  HEC-RAS 1D/2D sediment user's manuals (hec.usace.army.mil/confluence/rasdocs, pages cited in
  ``docs/model-inputs.md``).

The empirical porosity methods are those of :data:`gravelbed.predictors.PREDICTOR_INPUTS`, fed the
statistics each declares (``sample_statistics``); the packing models take the class fractions. A
sample-level surrogate (``surrogate``, or a model file with ``kind: "sample"``) reads each layer's
scale-free descriptors with the packing factors ``friction`` and ``protocol``; every generated file says in
its header, per layer, the interval and whether the layer lies inside the model's training domain (with the
distance to the nearest training GSD), and a layer outside it is flagged.

What could be verified and what could not is listed per keyword in ``docs/model-inputs.md``; every
generated file repeats it in its header. Models that hold one composition for the whole bed (SCHISM,
MUSTANG's uniform initialisation) refuse layered beds of different composition with a ValueError instead
of averaging them silently.

Input layout (``read_layers``), diameters in **mm**, thicknesses in **m**:

CSV — one row per layer, top first; class columns named ``lo-hi`` (class edges, mm, contiguous) or
``d`` (representative diameter, mm)::

    layer,thickness_m,2-4,4-8,8-16,16-32
    armour,0.10,0.05,0.15,0.40,0.40
    substrate,0.40,0.20,0.30,0.30,0.20

TOML::

    class_edges_mm = [2, 4, 8, 16, 32]      # or representative_diameters_mm = [3, 6, 12, 24]
    [[layers]]
    name = "armour"
    thickness_m = 0.10
    fractions = [0.05, 0.15, 0.40, 0.40]
"""

from __future__ import annotations

import csv
import math
import os
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .. import __version__
from .. import predictors as P
from ..grainsize import FRACTION_SUM_TOL, GrainSizeSample
from ..io.atomic import atomic_write_text

__all__ = [
    "MODELS",
    "PREDICTOR_METHODS",
    "SURROGATE_METHOD",
    "DEFAULT_POROSITY_METHOD",
    "BedLayer",
    "LayeredBed",
    "LayerPorosity",
    "read_layers",
    "layered_bed",
    "layer_porosity",
    "schism_wooster_porosity",
    "write_model_input",
    "model_input_files",
]

MODELS = ("gaia", "delft3d", "schism", "mustang", "hecras")
DEFAULT_DENSITY = 2650.0  # kg/m³, quartz; the default of GAIA (CLASSES SEDIMENT DENSITY) and SCHISM (Srho)
PACKING_N0 = 0.36  # monosized porosity of the packing models, as gravelbed.baselines
MUSTANG_PORO_MIN = 0.2  # MUSTANG's default poro_min (comMUSTANG.F90)


# ---------------------------------------------------------------------------------------------------------
# layered bed


@dataclass(frozen=True)
class BedLayer:
    """One bed layer: a name, its thickness (m) and its grain-size sample (mass fractions)."""

    name: str
    thickness_m: float
    sample: GrainSizeSample


@dataclass(frozen=True)
class LayeredBed:
    """Bed layers (top first) sharing one set of grain classes; ``density`` of the grains (kg/m³)."""

    layers: tuple[BedLayer, ...]
    edges_mm: tuple[float, ...]
    source: str = "layers"
    density: float = DEFAULT_DENSITY

    @property
    def diameters_mm(self) -> np.ndarray:
        """Representative (log mid-point) diameter of every class, mm."""
        e = np.asarray(self.edges_mm)
        return np.sqrt(e[:-1] * e[1:])

    @property
    def fractions(self) -> np.ndarray:
        """(layers, classes) mass fractions."""
        return np.array([lay.sample.fractions for lay in self.layers])

    @property
    def thicknesses(self) -> np.ndarray:
        return np.array([lay.thickness_m for lay in self.layers])

    def uniform_composition(self) -> bool:
        F = self.fractions
        return bool(np.all(np.abs(F - F[0]) <= 1e-9))


class _Layer(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: Annotated[str, Field(min_length=1)]
    thickness_m: float
    fractions: list[float]


class _LayersFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    class_edges_mm: list[float] | None = None
    representative_diameters_mm: list[float] | None = None
    density_kg_m3: float | None = None
    layers: list[_Layer]

    @model_validator(mode="after")
    def _one_kind(self) -> _LayersFile:
        if (self.class_edges_mm is None) == (self.representative_diameters_mm is None):
            raise ValueError("give exactly one of class_edges_mm or representative_diameters_mm")
        return self


def layered_bed(
    names: Sequence[str],
    thicknesses_m: Sequence[float],
    fractions: Sequence[Sequence[float]],
    *,
    edges_mm: Sequence[float] | None = None,
    diameters_mm: Sequence[float] | None = None,
    density: float = DEFAULT_DENSITY,
    source: str = "layers",
) -> LayeredBed:
    """Check and build a :class:`LayeredBed`; exactly one of ``edges_mm`` (n+1 class edges, mm) or
    ``diameters_mm`` (n representative diameters, mm, taken as log mid-points of their classes, see
    :meth:`GrainSizeSample.from_representative_diameters`). Bad input → ValueError naming the field."""
    if (edges_mm is None) == (diameters_mm is None):
        raise ValueError("classes: give exactly one of class edges or representative diameters")
    if not names:
        raise ValueError("layers: none given (need at least one layer)")
    if not (len(names) == len(thicknesses_m) == len(fractions)):
        raise ValueError(
            f"layers: {len(names)} names, {len(thicknesses_m)} thicknesses and {len(fractions)} "
            "fraction rows: give one of each per layer"
        )
    if not (math.isfinite(density) and 500.0 <= density <= 20000.0):
        raise ValueError(f"density = {density}: must be a grain density in [500, 20000] kg/m³")
    if len(set(names)) != len(names):
        raise ValueError(f"layer names must be unique, got {list(names)}")
    n_cls = (len(edges_mm) - 1) if edges_mm is not None else len(diameters_mm or ())
    layers = []
    edges: tuple[float, ...] | None = None
    for name, t, f in zip(names, thicknesses_m, fractions, strict=True):
        where = f"layers[{name}]"
        t = float(t)
        if not (math.isfinite(t) and t > 0):
            raise ValueError(f"{where}.thickness_m = {t:g}: must be > 0 m")
        fa = np.asarray(f, dtype=np.float64)
        if fa.size != n_cls:
            raise ValueError(f"{where}.fractions: {fa.size} values for {n_cls} classes (one per class)")
        if not np.all(np.isfinite(fa)) or np.any(fa < 0) or np.any(fa > 1):
            raise ValueError(f"{where}.fractions: each must be a mass fraction in [0, 1], got {fa.tolist()}")
        s = math.fsum(fa.tolist())
        if abs(s - 1.0) > FRACTION_SUM_TOL:
            raise ValueError(f"{where}.fractions sum to {s:.6g}: must sum to 1 (± {FRACTION_SUM_TOL:g})")
        try:
            if edges_mm is not None:
                smp = GrainSizeSample.from_class_fractions(edges_mm, fa, name=name)
            else:
                smp = GrainSizeSample.from_representative_diameters(diameters_mm, fa, name=name)
        except ValueError as e:
            raise ValueError(f"classes: {e}") from None
        edges = smp.edges_mm
        layers.append(BedLayer(str(name), t, smp))
    assert edges is not None
    return LayeredBed(tuple(layers), edges, source, float(density))


def _class_header(h: str) -> tuple[str, tuple[float, ...]]:
    txt = h.strip().lower().removesuffix("mm").strip()
    parts = txt.split("-")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(
            f"column {h!r}: a class column is 'lo-hi' (class edges, mm) or 'd' (representative diameter, mm)"
        ) from None
    if len(vals) == 1:
        return "d", vals
    if len(vals) == 2:
        return "edges", vals
    raise ValueError(f"column {h!r}: a class column is 'lo-hi' or 'd' (mm)")


def _read_csv(path: Path, density: float | None) -> LayeredBed:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header row and at least one layer row")
    head = [h.strip() for h in rows[0]]
    low = [h.lower() for h in head]
    if "layer" not in low or "thickness_m" not in low:
        raise ValueError(f"{path}: header must have the columns 'layer' and 'thickness_m', got {head}")
    i_name, i_t = low.index("layer"), low.index("thickness_m")
    cls_cols = [i for i in range(len(head)) if i not in (i_name, i_t)]
    if not cls_cols:
        raise ValueError(f"{path}: no class columns")
    kinds = [_class_header(head[i]) for i in cls_cols]
    if len({k for k, _ in kinds}) != 1:
        raise ValueError(f"{path}: class columns mix 'lo-hi' edges and single diameters: {head}")
    edges = diam = None
    if kinds[0][0] == "edges":
        edges = [kinds[0][1][0]]
        for c, (_, (lo, hi)) in zip(cls_cols, kinds, strict=True):
            if not math.isclose(lo, edges[-1], rel_tol=1e-9):
                raise ValueError(f"{path}: class column {head[c]!r} does not start where the previous ends")
            edges.append(hi)
    else:
        diam = [v[0] for _, v in kinds]
    names, ts, fr = [], [], []
    for k, r in enumerate(rows[1:], start=1):
        if len(r) != len(head):
            raise ValueError(f"{path}: layer row {k} has {len(r)} fields, the header {len(head)}")
        names.append(r[i_name].strip())
        try:
            ts.append(float(r[i_t]))
            fr.append([float(r[i]) for i in cls_cols])
        except ValueError:
            raise ValueError(
                f"{path}: layer row {k} ({r[i_name].strip()}): non-numeric thickness or fraction"
            ) from None
    return layered_bed(
        names, ts, fr, edges_mm=edges, diameters_mm=diam, density=density or DEFAULT_DENSITY, source=str(path)
    )


def _read_toml(path: Path, density: float | None) -> LayeredBed:
    with open(path, "rb") as fh:
        try:
            raw = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: not valid TOML ({e})") from None
    try:
        spec = _LayersFile.model_validate(raw)
    except ValidationError as e:
        msgs = "; ".join(
            f"{'.'.join(str(x) for x in err['loc']) or 'file'}: {err['msg']}" for err in e.errors()
        )
        raise ValueError(f"{path}: {msgs}") from None
    dens = density or spec.density_kg_m3 or DEFAULT_DENSITY
    return layered_bed(
        [la.name for la in spec.layers],
        [la.thickness_m for la in spec.layers],
        [la.fractions for la in spec.layers],
        edges_mm=spec.class_edges_mm,
        diameters_mm=spec.representative_diameters_mm,
        density=dens,
        source=str(path),
    )


def read_layers(path: str | os.PathLike, density: float | None = None) -> LayeredBed:
    """Read a layers file (``.csv`` or ``.toml``, layout in the module docstring). ``density`` (kg/m³)
    overrides the file's ``density_kg_m3``; default 2650."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such layers file")
    if p.suffix.lower() == ".csv":
        return _read_csv(p, density)
    if p.suffix.lower() == ".toml":
        return _read_toml(p, density)
    raise ValueError(f"{p}: layers file must end in .csv or .toml")


# ---------------------------------------------------------------------------------------------------------
# porosity per layer


def _empirical(key: str) -> Callable[[GrainSizeSample], tuple[float, bool]]:
    """(porosity, inside the working validity range) of a sample by the predictor ``key`` of
    :data:`gravelbed.predictors.PREDICTOR_INPUTS`, fed exactly the statistics that entry declares."""
    params = P.PREDICTOR_INPUTS[key]["parameters"]  # e.g. Frings' reference size p_size_mm

    def fun(s: GrainSizeSample) -> tuple[float, bool]:
        st = P.sample_statistics(s, **params)
        return float(P.predict_empirical(key, st)), bool(P.inside_validity(key, st))

    return fun


def _packing(model: str) -> Callable[[GrainSizeSample], tuple[float, bool]]:
    if model == "lpm":
        return lambda s: (float(P.lpm_porosity(s.f, s.diameters_mm, PACKING_N0)[0]), True)
    return lambda s: (float(P.cpm_porosity(s.f, s.diameters_mm, K=P.CPM_K_POURED, n0=PACKING_N0)[0]), True)


# CLI name -> (label, how the layer is turned into the input, function of a sample -> (n, inside range))
PREDICTOR_METHODS: dict[str, tuple[str, str, Callable[[GrainSizeSample], tuple[float, bool]]]] = {
    key.replace("_", "-"): (
        entry["label"],
        "statistics " + ", ".join(entry["arguments"].values()) + " (gravelbed.predictors.INPUT_STATISTICS)",
        _empirical(key),
    )
    for key, entry in P.PREDICTOR_INPUTS.items()
}
PREDICTOR_METHODS["lpm"] = (
    f"linear packing model (Yu & Standish 1991), n0 = {PACKING_N0:g}",
    "class fractions and log mid-point diameters",
    _packing("lpm"),
)
PREDICTOR_METHODS["cpm"] = (
    f"compressible packing model (de Larrard 1999), K = {P.CPM_K_POURED:g}, n0 = {PACKING_N0:g}",
    "class fractions and log mid-point diameters",
    _packing("cpm"),
)


#: the ``porosity_from`` name of the shipped sample-level surrogate (gravelbed.surrogate.load_shipped_model)
SURROGATE_METHOD = "surrogate"
#: the default porosity method of ``gravelbed model-input``: the shipped surrogate, as ``gravelbed porosity``
#: and ``predict`` use by default
DEFAULT_POROSITY_METHOD = SURROGATE_METHOD


@dataclass(frozen=True)
class LayerPorosity:
    """Porosity of every layer (same order as the bed), how it was obtained, and per layer a flag ("" or
    why the value is an extrapolation: outside the predictor's validity range or the surrogate's
    training range or domain). A sample-level surrogate also gives per layer its interval
    (``intervals``: (lower, upper) at ``level``) and its training-domain test (``domain``: a sentence,
    written into the file headers); empty for the other methods."""

    values: tuple[float, ...]
    method: str
    detail: str
    flags: tuple[str, ...]
    intervals: tuple[tuple[float, float] | None, ...] = ()
    level: float | None = None
    domain: tuple[str, ...] = ()


def _sample_model_porosity(
    bed: LayeredBed, model, label: str, source: str, friction: float | None, protocol: str | None
) -> LayerPorosity:
    """Porosity per layer by a sample-level model: each layer's grain size distribution → its scale-free
    descriptors (+ friction, protocol), the interval at the model's level and the training-domain test
    (gravelbed.porosity.surrogate_rows, the rows ``gravelbed porosity`` writes)."""
    from ..porosity import surrogate_rows
    from ..surrogate import check_factors

    fr, pr = check_factors(friction, protocol)
    _, rows = surrogate_rows([lay.sample for lay in bed.layers], model, friction=fr, protocol=pr)
    thr = model.domain.threshold if model.domain is not None else None
    flags, doms, ivs = [], [], []
    for r in rows:
        d = r["domain_distance"]
        at = f" (distance {d:.3g} to the nearest training GSD, threshold {thr:.3g})" if d is not None else ""
        inside = r["domain"] == "inside"
        doms.append(("inside" if inside else "OUTSIDE") + f" the surrogate's training domain{at}")
        flags.append("" if inside else "outside the surrogate's training domain")
        if "clipped" in r["flag_codes"] or "physical" in r["flag_codes"]:
            extra = "clipped to (0, 1)" if "clipped" in r["flag_codes"] else "implausible porosity"
            flags[-1] = "; ".join(f for f in (flags[-1], extra) if f)
        ivs.append((r["lower"], r["upper"]) if r["lower"] is not None else None)
    level = rows[0]["level"]
    detail = (
        f"{source}, kind sample: each layer's scale-free GSD descriptors (gravelbed.learn.features), "
        f"friction = {fr:g}, protocol = {pr}"
    )
    return LayerPorosity(tuple(r["porosity"] for r in rows), label, detail, tuple(flags), tuple(ivs), level,
                         tuple(doms))  # fmt: skip


def layer_porosity(
    bed: LayeredBed,
    method: str = DEFAULT_POROSITY_METHOD,
    location: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
) -> LayerPorosity:
    """Porosity per layer from ``method``: ``"surrogate"`` (default, :data:`SURROGATE_METHOD`: the
    shipped sample-level model), a key of :data:`PREDICTOR_METHODS` or the path of a surrogate model JSON
    (``gravelbed train``, either kind).

    A sample-level model reads each layer's grain size distribution (scale-free descriptors) with the
    packing factors ``friction`` (default 0.35) and ``protocol`` (poured | vibrated); the result carries
    per layer the interval and the training-domain test (flagged outside). For a per-plane model the layer
    fractions are re-binned onto the model's classes (``input_schema.class_edges_mm``, open-ended end
    classes) by log-linear interpolation of the cumulative curve, mass fractions taken as the area
    fractions the model was trained on (Delesse); ``location`` (m): the paper's plane coordinate, for a
    model that takes it; default the middle of the model's training range (an interior plane), as
    ``gravelbed porosity``, ``predict`` and the export use."""
    sample_only = [o for o, v in (("friction", friction), ("protocol", protocol)) if v is not None]
    if method in PREDICTOR_METHODS:
        if sample_only or location is not None:
            given = sample_only + (["location"] if location is not None else [])
            raise ValueError(
                f"{', '.join(given)}: input(s) of a surrogate, not of the method {method!r} (--porosity-from)"
            )
        label, inputs, fun = PREDICTOR_METHODS[method]
        res = [fun(lay.sample) for lay in bed.layers]
        flags = tuple("" if ok else "outside the predictor's validity range" for _, ok in res)
        return LayerPorosity(tuple(n for n, _ in res), label, f"gravelbed.predictors, {inputs}", flags)
    if method == SURROGATE_METHOD:
        from ..surrogate import load_shipped_model, shipped_model_path

        if location is not None:
            raise ValueError(
                "location: the shipped surrogate is a sample-level model and takes no plane location"
            )
        model = load_shipped_model()
        name = shipped_model_path().name
        return _sample_model_porosity(bed, model, f"surrogate {name} (shipped)",
                                      f"gravelbed.surrogate.load_shipped_model() ({name})", friction,
                                      protocol)  # fmt: skip
    p = Path(method)
    if p.suffix.lower() != ".json":
        raise ValueError(
            f"porosity_from = {method!r}: must be {SURROGATE_METHOD}, one of {', '.join(PREDICTOR_METHODS)} "
            "or a surrogate model .json"
        )
    if not p.is_file():
        raise ValueError(f"porosity_from = {method!r}: no such model file")
    from ..surrogate import load_model

    model = load_model(p)
    if model.kind == "sample":
        if location is not None:
            raise ValueError(f"location: {p} is a sample-level model and takes no plane location")
        return _sample_model_porosity(bed, model, f"surrogate {p.name}",
                                      f"gravelbed.surrogate.load_model({p})", friction, protocol)  # fmt: skip
    if sample_only:
        raise ValueError(
            f"{', '.join(sample_only)}: input(s) of a sample-level model; {p} is a per-plane model"
        )
    schema = model.doc["input_schema"]
    inner = schema.get("class_edges_mm")
    if not inner:
        raise ValueError(f"{p}: the model has no input_schema.class_edges_mm; cannot map the layer classes")
    fr_names = list(model.fraction_features)
    if len(fr_names) != len(inner) + 1:
        raise ValueError(f"{p}: {len(fr_names)} fraction features but {len(inner)} class edges")
    rows = []
    for lay in bed.layers:
        row = dict(zip(fr_names, lay.sample.class_fractions(inner).tolist(), strict=True))
        if "location" in model.features:
            if location is None:  # the same default as gravelbed porosity, predict and the Fortran/C export
                from ..surrogate import default_location

                location = default_location(model)
            row["location"] = float(location)
        rows.append(row)
    X = np.array([[r[f] for f in model.features] for r in rows])
    vals = tuple(float(v) for v in model.predict(X, warn=False))
    oor = model.out_of_range(model.prepare(X))
    flags = tuple("outside the surrogate's training range" if o else "" for o in oor)
    loc = f", location = {location:g} m" if "location" in model.features else ""
    return LayerPorosity(vals, f"surrogate {p.name}", f"gravelbed.surrogate.load_model({p}){loc}", flags)


# ---------------------------------------------------------------------------------------------------------
# writers: each returns {role: text}; role "main" is the file asked for, the others go beside it

ModelFiles = dict[str, str]


def _header_lines(bed: LayeredBed, por: LayerPorosity, model_text: str) -> list[str]:
    out = [
        f"written by gravelbed {__version__} (gravelbed model-input)",
        f"input: {bed.source}",
        f"porosity: {por.method} — {por.detail}",
        f"model: {model_text}",
        "layers (top first): name, thickness m, porosity",
    ]
    out += [
        f"  {lay.name}: {lay.thickness_m:.6g} m, n = {n:.4f}" + (f" ({flag})" if flag else "")
        for lay, n, flag in zip(bed.layers, por.values, por.flags, strict=True)
    ]
    if por.domain:
        lv = f"{100 * por.level:.0f}% " if por.level is not None else ""
        out.append(f"surrogate per layer: {lv}interval; training domain (standardised distance)")
        ivs_all = por.intervals or (None,) * len(por.domain)
        for lay, iv, dom in zip(bed.layers, ivs_all, por.domain, strict=True):
            ivs = f"{iv[0]:.4f}-{iv[1]:.4f}" if iv is not None else "no interval"
            out.append(f"  {lay.name}: {ivs}; {dom}")
    return out


_ASCII = {
    "σφ": "sigma_phi",
    "σg": "sigma_g",
    "φ": "phi",
    "ψ": "psi",
    "—": "-",
    "–": "-",
    "±": "+/-",
    "³": "3",
    "≥": ">=",
    "≤": "<=",
    "²": "2",
    "·": "*",
}


def _ascii(text: str) -> str:
    """Model input files are read by Fortran: keep them ASCII."""
    for k, v in _ASCII.items():
        text = text.replace(k, v)
    return text.encode("ascii", "replace").decode("ascii")


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _real(x: float) -> str:
    """A REAL value with a decimal point or exponent (``2650.``, ``0.1``, ``1e-05``)."""
    t = _fmt(x)
    return t if any(c in t for c in ".e") else t + "."


def _wrap_list(key: str, values: Sequence[str], sep: str = ";", width: int = 71) -> list[str]:
    """``KEY = v1;v2;…`` broken after a separator so that no line exceeds ``width`` columns."""
    lines: list[str] = []
    cur = f"{key} = "
    for i, v in enumerate(values):
        piece = v + (sep if i < len(values) - 1 else "")
        if len(cur) + len(piece) > width and cur.strip():
            lines.append(cur.rstrip())
            cur = ""
        cur += piece
    lines.append(cur)
    return lines


def _gaia(
    bed: LayeredBed, por: LayerPorosity, fortran_name: str = "", active_layer_m: float | None = None
) -> ModelFiles:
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
    head = _header_lines(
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
    d_m = [_real(d / 1000.0) for d in bed.diameters_mm]
    lines += _wrap_list("CLASSES TYPE OF SEDIMENT", ["NCO"] * n_cls)
    lines += _wrap_list("CLASSES SEDIMENT DIAMETERS", d_m)
    lines += _wrap_list("CLASSES SEDIMENT DENSITY", [_real(bed.density)] * n_cls)
    lines.append(f"NUMBER OF LAYERS FOR INITIAL STRATIFICATION = {n_lay}")
    lines += _wrap_list("LAYERS INITIAL THICKNESS", [_real(t) for t in bed.thicknesses])
    poros = list(por.values)
    if n_cls > 1:
        poros = [poros[0], *poros]
    lines += _wrap_list("LAYERS NON COHESIVE BED POROSITY", [f"{n:.6f}" for n in poros])
    top = bed.layers[0].sample.fractions
    lines += _wrap_list("CLASSES INITIAL FRACTION", [f"{f:.8f}" for f in _sum_to_one(top)])
    lines.append("BED LOAD FOR ALL SANDS = YES")
    if n_cls > 1:
        lines.append(f"ACTIVE LAYER THICKNESS = {_real(elay)}")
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


def _dyadic_sum_to_one(f: Sequence[float], bits: int = 24) -> list[float]:
    """Fractions rounded to multiples of 2^-bits (exact in single precision for bits <= 24), the largest
    corrected so that they sum to exactly 1 in single and double precision whatever the order of
    summation (MUSTANG stops unless the sum of cini_sed is exactly 1, ``tot_csed_init .NE. 1.0_rsh`` in
    MUSTANG_sedinit)."""
    scale = 2**bits
    k = [round(float(x) * scale) for x in f]
    k[int(np.argmax(k))] += scale - sum(k)
    return [ki / scale for ki in k]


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
        lines.append(f"!       stratum {k}: {lay.name}")
        lines.append(f"        ESTRATUM({k},IPOIN) = {_fortran_double(lay.thickness_m)}")
        for i, f in enumerate(_sum_to_one(lay.sample.fractions), start=1):
            lines.append(f"        RATIO_INIT({i},{k},IPOIN) = {_fortran_double(f)}")
    lines += ["      ENDDO", "      RETURN", "      END", ""]
    return "\n".join(lines)


def _delft3d_names(bed: LayeredBed) -> list[str]:
    """[Sediment] names, one per class, labelled with the class diameter: S1_1.41mm, S2_2.83mm …"""
    return [f"S{i}_{d:.3g}mm" for i, d in enumerate(bed.diameters_mm, start=1)]


def _delft3d_sedtyp(d_mm: float) -> str:
    # 'bedload' (gravel, no suspension) and 'sand' are read by Delft3D-4's rdsed and, deprecated but mapped,
    # by the newer shared rdsed (bedload -> sand + TRA_BEDLOAD)
    return "bedload" if d_mm >= 2.0 else "sand"


def _delft3d(bed: LayeredBed, por: LayerPorosity, inicomp_name: str, sed_name: str) -> ModelFiles:
    n_lay = len(bed.layers)
    t = bed.thicknesses
    names = _delft3d_names(bed)
    n_top = float(por.values[0])
    cdryb = bed.density * (1.0 - n_top)
    head = _header_lines(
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
        f"  {lay.name}: CDryB = {bed.density * (1 - n):.2f} kg/m3"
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
        f"   ThTrLyr          = {_fmt(t[0])}",
    ]
    n_under = max(n_lay - 2, 0)
    mor.append(f"   MxNULyr          = {n_under}")
    if n_under > 0:
        mor.append(f"   ThUnLyr          = {_fmt(float(t[1:-1].max()))}")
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
            f"# class {i + 1}: {_fmt(e[i])}-{_fmt(e[i + 1])} mm, D = sqrt(lo*hi) = {d:.4g} mm",
            f"   Name             = #{name}#",
            f"   SedTyp           = {_delft3d_sedtyp(d)}",
            f"   RhoSol           = {_fmt(bed.density)}",
            f"   SedDia           = {_real(d / 1000.0)}",
            f"   CDryB            = {cdryb:.4f}",
            "# IniSedThick: overruled by IniComp of the .mor; total bed thickness here",
            f"   IniSedThick      = {_fmt(float(t.sum()))}",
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
            f"# {lay.name}",
            "   Type             = mass fraction",
            f"   Thick            = {_fmt(lay.thickness_m)}",
        ]
        for i, f in enumerate(lay.sample.fractions, start=1):
            d = bed.diameters_mm[i - 1]
            ini.append(f"# Fraction{i} = {names[i - 1]}: {_fmt(e[i - 1])}-{_fmt(e[i])} mm, D = {d:.4g} mm")
            ini.append(f"   Fraction{i:<9d}= {f:.8f}")
    return {"main": "\n".join(mor) + "\n", "inicomp": "\n".join(ini) + "\n", "sed": "\n".join(sed) + "\n"}


def schism_wooster_porosity(diameters_mm: Sequence[float], fractions: Sequence[float]) -> float:
    """What SCHISM's ``sed_comp_poro_noncoh`` (poro_option = 2, defaults Awooster = 0.42, Bwooster = −0.458)
    gives for one composition: σg = 2^std(ψ) of the class diameters (ψ = log2 D/mm), clipped to [1, 4],
    n = 0.42·σg^−0.458 (schism-dev/schism ``src/Sediment/sed_poro.F90``)."""
    psi = np.log2(np.asarray(diameters_mm, dtype=np.float64))
    f = np.asarray(fractions, dtype=np.float64)
    m = float(f @ psi)
    sg = min(max(2.0 ** math.sqrt(float(f @ (psi - m) ** 2)), 1.0), 4.0)
    return 0.42 * sg**-0.458


def _need_uniform(bed: LayeredBed, model: str, why: str) -> None:
    if not bed.uniform_composition():
        raise ValueError(f"model {model}: every layer must have the same fractions — {why}")


def _schism(bed: LayeredBed, por: LayerPorosity) -> ModelFiles:
    _need_uniform(bed, "schism", "SCHISM applies bed_frac_<i>.ic to all Nbed layers (sed_init.F90)")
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
    head = _header_lines(
        bed, por, "SCHISM sediment.nml (schism-dev/schism sample_inputs/sediment.nml, May 2020)"
    )
    head += [
        "Merge these values into your sediment.nml (Sd50 in mm, as read by SCHISM).",
        "SCHISM has one porosity for the bed: poro_option = 1, porosity = gravelbed's value.",
        f"For comparison SCHISM's poro_option = 2 (Wooster, sed_poro.F90) would give "
        f"{schism_wooster_porosity(d, f):.4f}.",
        f"bedthick.ic (gr3, per node): {_fmt(float(t.sum()))} m everywhere;",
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


def _mustang(bed: LayeredBed, por: LayerPorosity) -> ModelFiles:
    _need_uniform(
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
    head = _header_lines(bed, por, "CROCO/MUSTANG (comMUSTANG.F90, sed_MUSTANG.F90, substance.F90 of CROCO)")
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
        f"   hseduni = {_fmt(float(t.sum()))}",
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
    gravelbed.grainsize)."""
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


def _hecras(bed: LayeredBed, por: LayerPorosity) -> ModelFiles:
    he = np.asarray(HECRAS_EDGES_MM)
    fr = [_hecras_fractions(lay.sample) for lay in bed.layers]
    interpolated = any(f[1] for f in fr)
    head = _header_lines(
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
        f"  {lay.name}: dry bulk density (BD) = {bed.density * (1 - n):.2f} kg/m3 "
        f"(SG = {bed.density / 1000:.4g})"
        for lay, n in zip(bed.layers, por.values, strict=True)
    ]
    lines = [f"# {h}" for h in head]
    cols = ["class", "name", "d_lower_mm", "d_upper_mm", "d_mean_mm"]
    for lay in bed.layers:
        cols += [f"{lay.name}_percent", f"{lay.name}_percent_finer", f"{lay.name}_porosity"]
    lines.append(",".join(cols))
    cum = [np.cumsum(f) for f, _ in fr]
    for i, name in enumerate(HECRAS_CLASS_NAMES):
        row = [f"{i + 1}", name, _fmt(he[i]), _fmt(he[i + 1]), _fmt(math.sqrt(he[i] * he[i + 1]))]
        for (f, _), c, n in zip(fr, cum, por.values, strict=True):
            row += [f"{100 * f[i]:.6f}", f"{100 * min(c[i], 1.0):.6f}", f"{n:.6f}"]
        lines.append(",".join(row))
    return {"main": "\n".join(lines) + "\n"}


def model_input_files(
    bed: LayeredBed,
    por: LayerPorosity,
    model: str,
    main_name: str = "model-input",
    active_layer_m: float | None = None,
) -> ModelFiles:
    """The text of every file of ``model`` ({role: text}; role ``main`` plus, for ``gaia`` with layers
    of different composition ``user_bed_init``, for ``delft3d`` ``inicomp`` and ``sed``).
    ``active_layer_m``: GAIA's ACTIVE LAYER THICKNESS (default: the top layer's thickness)."""
    if active_layer_m is not None and model != "gaia":
        raise ValueError(f"active_layer_m is a GAIA keyword (ACTIVE LAYER THICKNESS), not one of {model}")
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: must be one of {', '.join(MODELS)}")
    if len(por.values) != len(bed.layers):
        raise ValueError(f"porosity: {len(por.values)} values for {len(bed.layers)} layers")
    for lay, n in zip(bed.layers, por.values, strict=True):
        if not (0.0 < n < 1.0):
            raise ValueError(f"layers[{lay.name}] porosity = {n:g}: must lie in (0, 1)")
    if model == "gaia":
        files = _gaia(bed, por, _sibling_name(main_name, "gaia", "user_bed_init"), active_layer_m)
    elif model == "delft3d":
        files = _delft3d(
            bed,
            por,
            _sibling_name(main_name, "delft3d", "inicomp"),
            _sibling_name(main_name, "delft3d", "sed"),
        )
    elif model == "schism":
        files = _schism(bed, por)
    elif model == "mustang":
        files = _mustang(bed, por)
    else:
        files = _hecras(bed, por)
    return {role: _ascii(text) for role, text in files.items()}


_SIBLINGS = {"inicomp": "_inicomp.ini", "user_bed_init": "_user_bed_init.f", "sed": ".sed"}


def _sibling_name(main_name: str, model: str, role: str) -> str:
    return Path(main_name).stem + _SIBLINGS[role]


def write_model_input(
    layers_path: str | os.PathLike,
    model: str,
    output: str | os.PathLike,
    porosity_from: str = DEFAULT_POROSITY_METHOD,
    *,
    location: float | None = None,
    density: float | None = None,
    active_layer_m: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
) -> tuple[LayeredBed, LayerPorosity, list[Path]]:
    """Read ``layers_path``, compute the porosity per layer and write the files of ``model``: ``output``
    and, where the model needs more files, those beside it (``<stem>_inicomp.ini`` and ``<stem>.sed``
    for Delft3D, ``<stem>_user_bed_init.f`` for GAIA with layers of different composition). The porosity
    method ``porosity_from`` is :func:`layer_porosity`'s (default the shipped surrogate, with ``friction``
    and ``protocol``). Returns the bed, the porosities and the paths written."""
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: must be one of {', '.join(MODELS)}")
    if active_layer_m is not None and model != "gaia":
        raise ValueError(f"--active-layer-m is a GAIA keyword (ACTIVE LAYER THICKNESS), not one of {model}")
    bed = read_layers(layers_path, density)
    por = layer_porosity(bed, porosity_from, location, friction, protocol)
    out = Path(output)
    files = model_input_files(bed, por, model, out.name, active_layer_m)
    written = []
    for role, text in files.items():
        path = out if role == "main" else out.with_name(_sibling_name(out.name, model, role))
        atomic_write_text(path, text)
        written.append(path)
    return bed, por, written
