"""A layered river bed and the porosity of each of its layers: what :mod:`gravelbed.coupling.writers` turn
into the input files of the river models.

A layered bed is top layer first; per layer a name, a thickness and the mass fractions of the same grain
classes (:func:`read_layers` reads it from a file, :func:`layered_bed` from values). Its porosity per layer
(:func:`layer_porosity`) comes from a porosity method: by default ``surrogate``, the shipped sample-level
surrogate of :mod:`gravelbed.learn.portable`, fed each layer's grain size distribution; or an empirical
predictor or packing model of :mod:`gravelbed.grains.predictors` (:data:`PREDICTOR_METHODS`), or a surrogate
model file of either kind.

The empirical porosity methods are those of :data:`gravelbed.grains.predictors.PREDICTOR_INPUTS`, fed the
statistics each declares (``sample_statistics``); the packing models take the class fractions. A
sample-level surrogate (``surrogate``, or a model file with ``kind: "sample"``) reads each layer's
scale-free descriptors with the packing factors ``friction`` and ``protocol``; the result carries, per
layer, the interval and whether the layer lies inside the model's training domain (with the distance to
the nearest training GSD), and a layer outside it is flagged.

Input layout (``read_layers``), diameters in **mm**, thicknesses in **m**:

A layer name is 1–32 characters: ASCII letters, digits, ``_``, ``-``, ``.`` and spaces between them
(:data:`gravelbed.coupling.safe_text.LAYER_NAME`); it is printed into the generated files, so anything
else is refused.

CSV (UTF-8, with or without a BOM) — one row per layer, top first; class columns named ``lo-hi`` (class
edges, mm, contiguous) or ``d`` (representative diameter, mm)::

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

from ..grains import predictors
from ..grains.sample import FRACTION_SUM_TOL, GrainSizeSample
from .safe_text import LAYER_NAME, LAYER_NAME_RULE, quoted

__all__ = [
    "PREDICTOR_METHODS",
    "SURROGATE_METHOD",
    "DEFAULT_POROSITY_METHOD",
    "DEFAULT_DENSITY",
    "BedLayer",
    "LayeredBed",
    "LayerPorosity",
    "read_layers",
    "check_layer_name",
    "layered_bed",
    "layer_porosity",
]

DEFAULT_DENSITY = 2650.0  # kg/m³, quartz; the default of GAIA (CLASSES SEDIMENT DENSITY) and SCHISM (Srho)
PACKING_N0 = 0.36  # monosized porosity of the packing models, as gravelbed.learn.baselines


# ---------------------------------------------------------------------------------------------------------
# layered bed


def check_layer_name(name: object, where: str = "layer name") -> str:
    """``name`` if it is a layer name (:data:`~gravelbed.coupling.safe_text.LAYER_NAME`), else a ValueError
    naming ``where``, showing the name on one line and giving the allowed form."""
    if not (isinstance(name, str) and LAYER_NAME.fullmatch(name)):
        raise ValueError(f"{where} = {quoted(name)}: a layer name must be {LAYER_NAME_RULE}")
    return name


def _check_names(names: Sequence[object]) -> list[str]:
    """Every name a layer name (``layers[i].name``) and no two alike."""
    out = [check_layer_name(n, f"layers[{i}].name") for i, n in enumerate(names)]
    if len(set(out)) != len(out):
        raise ValueError(f"layer names must be unique, got {out}")
    return out


@dataclass(frozen=True)
class BedLayer:
    """One bed layer: a name (:func:`check_layer_name`), its thickness (m) and its grain-size sample (mass
    fractions)."""

    name: str
    thickness_m: float
    sample: GrainSizeSample

    def __post_init__(self) -> None:
        check_layer_name(self.name)


@dataclass(frozen=True)
class LayeredBed:
    """Bed layers (top first) sharing one set of grain classes; ``density`` of the grains (kg/m³)."""

    layers: tuple[BedLayer, ...]
    edges_mm: tuple[float, ...]
    source: str = "layers"
    density: float = DEFAULT_DENSITY

    def __post_init__(self) -> None:
        _check_names([lay.name for lay in self.layers])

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
    :meth:`GrainSizeSample.from_representative_diameters`); ``names``: layer names
    (:func:`check_layer_name`), unique. Bad input → ValueError naming the field."""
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
    names = _check_names([str(n) for n in names])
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
        layers.append(BedLayer(name, t, smp))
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
    # utf-8-sig: a UTF-8 BOM (a spreadsheet's CSV export) is not part of the first header cell
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not UTF-8 text (byte {e.start}: {e.reason})") from None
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
        names.append(check_layer_name(r[i_name].strip(), f"{path}: layer row {k}, column {head[i_name]!r}"))
        try:
            ts.append(float(r[i_t]))
            fr.append([float(r[i]) for i in cls_cols])
        except ValueError:
            raise ValueError(
                f"{path}: layer row {k} ({names[-1]}): non-numeric thickness or fraction"
            ) from None
    return _bed_of_file(
        path, names, ts, fr, edges_mm=edges, diameters_mm=diam, density=density or DEFAULT_DENSITY
    )


def _bed_of_file(path: Path, *args, **kwargs) -> LayeredBed:
    """:func:`layered_bed` of what ``path`` holds; its errors name the file."""
    try:
        return layered_bed(*args, **kwargs, source=str(path))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def _read_toml(path: Path, density: float | None) -> LayeredBed:
    try:  # utf-8-sig: a UTF-8 BOM is not part of the TOML
        raw = tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not valid TOML ({e})") from None
    try:
        spec = _LayersFile.model_validate(raw)
    except ValidationError as e:
        msgs = "; ".join(
            f"{'.'.join(str(x) for x in err['loc']) or 'file'}: {err['msg']}" for err in e.errors()
        )
        raise ValueError(f"{path}: {msgs}") from None
    dens = density or spec.density_kg_m3 or DEFAULT_DENSITY
    return _bed_of_file(
        path,
        [la.name for la in spec.layers],
        [la.thickness_m for la in spec.layers],
        [la.fractions for la in spec.layers],
        edges_mm=spec.class_edges_mm,
        diameters_mm=spec.representative_diameters_mm,
        density=dens,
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
    :data:`gravelbed.grains.predictors.PREDICTOR_INPUTS`, fed exactly the statistics that entry declares."""
    params = predictors.PREDICTOR_INPUTS[key]["parameters"]  # e.g. Frings' reference size p_size_mm

    def fun(s: GrainSizeSample) -> tuple[float, bool]:
        st = predictors.sample_statistics(s, **params)
        return float(predictors.predict_empirical(key, st)), bool(predictors.inside_validity(key, st))

    return fun


def _packing(model: str) -> Callable[[GrainSizeSample], tuple[float, bool]]:
    if model == "lpm":
        return lambda s: (float(predictors.lpm_porosity(s.f, s.diameters_mm, PACKING_N0)[0]), True)
    k = predictors.CPM_K_POURED
    return lambda s: (float(predictors.cpm_porosity(s.f, s.diameters_mm, K=k, n0=PACKING_N0)[0]), True)


# CLI name -> (label, how the layer is turned into the input, function of a sample -> (n, inside range))
PREDICTOR_METHODS: dict[str, tuple[str, str, Callable[[GrainSizeSample], tuple[float, bool]]]] = {
    key.replace("_", "-"): (
        entry["label"],
        "statistics " + ", ".join(entry["arguments"].values()) + " (gravelbed.predictors.INPUT_STATISTICS)",
        _empirical(key),
    )
    for key, entry in predictors.PREDICTOR_INPUTS.items()
}
PREDICTOR_METHODS["lpm"] = (
    f"linear packing model (Yu & Standish 1991), n0 = {PACKING_N0:g}",
    "class fractions and log mid-point diameters",
    _packing("lpm"),
)
PREDICTOR_METHODS["cpm"] = (
    f"compressible packing model (de Larrard 1999), K = {predictors.CPM_K_POURED:g}, n0 = {PACKING_N0:g}",
    "class fractions and log mid-point diameters",
    _packing("cpm"),
)


#: the ``porosity_from`` name of the shipped sample-level surrogate
#: (gravelbed.learn.portable.load_shipped_model)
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
    (gravelbed.workflows.sample_surrogate.surrogate_rows, the rows ``gravelbed porosity`` writes)."""
    from ..learn.inputs import check_factors
    from ..workflows.sample_porosity import surrogate_rows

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
    # The "gravelbed.surrogate.load_model(...)" texts below are written into the files as the method's
    # provenance: they keep the old module name (a deprecated alias of gravelbed.learn.portable) so that
    # the files stay byte-identical (tests/test_model_inputs.py goldens).
    if method == SURROGATE_METHOD:
        from ..learn.portable import load_shipped_model, shipped_model_path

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
    from ..learn.portable import load_model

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
                from ..learn.portable import default_location

                location = default_location(model)
            row["location"] = float(location)
        rows.append(row)
    X = np.array([[r[f] for f in model.features] for r in rows])
    vals = tuple(float(v) for v in model.predict(X, warn=False))
    oor = model.out_of_range(model.prepare(X))
    flags = tuple("outside the surrogate's training range" if o else "" for o in oor)
    loc = f", location = {location:g} m" if "location" in model.features else ""
    return LayerPorosity(vals, f"surrogate {p.name}", f"gravelbed.surrogate.load_model({p}){loc}", flags)
