"""Porosity of a user's grain-size samples: ``gravelbed porosity SAMPLES.csv|xlsx -o out.csv``.

For every sample (read by :mod:`gravelbed.io.samples`): each empirical predictor of
:mod:`gravelbed.grains.predictors`, fed exactly the statistics its entry in ``predictors.PREDICTOR_INPUTS``
declares (computed by ``predictors.sample_statistics``: D50 in mm, σφ by moments over the class φ
mid-points, σg = 2^σφ, the fraction finer than each size of ``frings_p_mm``), the linear (LPM) and
compressible (CPM) packing models on the sample's own classes (log mid-point diameters, monosized porosity
n0), and the surrogate with its calibrated prediction interval: by default the shipped sample-level model
(:data:`SHIPPED`, ``gravelbed/data/models/porosity-sample-v2.json``), or a user's model (``--model``, either
kind), or none (``model=None``, ``--no-model``). A sample outside a formula's working validity range or the
surrogate's training domain is *flagged* (the warnings are collected, not printed); so is every formula
result outside :data:`PHYSICAL_RANGE`, each reading of Frings' ambiguous p (one row per reading,
``predictors.FRINGS_P_READINGS_MM``), and the interval of a per-plane surrogate that was not measured on
held-out packings ("in-packing").
Writes a long CSV (one row per sample and method) and a JSON file that also holds the grain-size
statistics of every sample (``out.json`` beside ``out.csv`` unless ``--json`` says otherwise).

**Sample-level model** (``kind: "sample"``, the shipped v2): its inputs are the scale-free descriptors of
the sample's own curve (:func:`gravelbed.learn.features.features_from_sample`: ψ of D10, D16, D84, D90
relative to D50, Folk & Ward sorting and skewness, the fraction finer than D50/10; no absolute size) and
the packing factors ``friction`` (default :data:`gravelbed.learn.features.DEFAULT_FRICTION`) and
``protocol`` (poured | vibrated). Every row says whether the sample lies inside the model's applicability
domain (``domain`` = inside | outside, ``domain_distance`` = standardised distance to the nearest training
GSD; :class:`gravelbed.learn.domain.ApplicabilityDomain`); outside it the row carries the flag ``domain``
(mark ``D``) and its interval is widened by distance / threshold.

**Recommended value** (:func:`summarise`): the sample-level surrogate's porosity when the sample lies inside
its training domain and its value is not flagged (clipped or implausible); otherwise the median of the
formulas valid for the sample (of all formulas when none is valid). ``basis`` says which, and why the
surrogate was not used. A per-plane model (in-packing skill) is shown but never recommended.

A per-plane surrogate takes the fractions in the model's own classes (``input_schema.class_edges_mm``,
open-ended first and last class, as the datasets classify; checked against the file's classification first,
see ``_model_class_edges``) and the plane ``location`` when the model has it. A bulk sample has no location:
by default :func:`gravelbed.surrogate.default_location` is used (the middle of the model's training range of
``location``: an interior plane, away from floor, walls and surface, where the packing is bulk-like);
``--location`` overrides it. The surrogate was trained on plane *area* fractions; for a random plane through
an isotropic bed they equal the volume (= mass, one grain density) fractions (Delesse's principle), which is
what a sieve gives.
"""

from __future__ import annotations

import io
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..grains import predictors as P
from ..grains.sample import GrainSizeSample
from ..io.atomic import atomic_write, atomic_write_text

__all__ = [
    "SHIPPED",
    "resolve_model",
    "parse_percentiles",
    "surrogate_rows",
    "predict_samples",
    "sample_results",
    "porosity_table",
    "porosity_from_sieve",
    "porosity_from_percentiles",
    "porosity_from_files",
    "read_and_predict",
    "summarise",
    "outside_validity",
    "default_location",
    "surrogate_inputs",
    "result_tables",
    "write_results",
]


SHIPPED = "shipped"
"""The default of every ``model`` argument here: the shipped sample-level surrogate
(:func:`gravelbed.surrogate.load_shipped_model`). ``model=None`` gives the formulas alone; a path or a
:class:`gravelbed.surrogate.PortableModel` gives that model."""

VALIDITY_REL_TOL = 5e-3
"""A statistic within 0.5 % of a validity bound counts as inside it: the flag is decided on the unrounded
value, and a value that rounds to the bound at the 2–3 digits shown (σφ 2.004 or 1.9995 against 2) is
not flagged while one visibly beyond it is (σφ 2.02)."""

PHYSICAL_RANGE = (0.15, 0.55)
"""Porosities outside this range are flagged as implausible for a natural sand–gravel bed. A plausibility
window of our choosing (well-packed poorly sorted gravels reach ~0.2, loose uniform sands ~0.45), not a
published bound; the same tolerance as above applies."""


def outside_validity(key: str, stats: dict[str, float], rel_tol: float = VALIDITY_REL_TOL) -> list[str]:
    """Messages for every statistic of predictor ``key`` outside its working range by more than
    ``rel_tol`` of the bound (empty: inside)."""
    entry = P.PREDICTOR_INPUTS[key]
    out = []
    for sid, (lo, hi) in entry["validity"].items():
        x = float(stats[sid])
        tol_lo = rel_tol * max(abs(lo), 1e-12)
        tol_hi = rel_tol * max(abs(hi), 1e-12)
        if x < lo - tol_lo or x > hi + tol_hi:
            out.append(
                f"{entry['label']}: {sid} = {x:.4g} outside [{lo:g}, {hi:g}], the range this predictor is "
                "used for (see docs/predictors.md)"
            )
    return out


def _physical_flag(value: float, label: str) -> list[str]:
    lo, hi = PHYSICAL_RANGE
    if value < lo * (1 - VALIDITY_REL_TOL) or value > hi * (1 + VALIDITY_REL_TOL):
        return [
            f"{label}: porosity {value:.4g} outside the plausible range [{lo:g}, {hi:g}] for a natural bed"
        ]
    return []


def _frings_sizes(frings_p_mm) -> tuple[float, ...]:
    """The reference sizes (mm) of Frings' p to show: one number or a sequence, each finite and > 0."""
    sizes = (frings_p_mm,) if isinstance(frings_p_mm, (int, float)) else tuple(frings_p_mm)
    if not sizes:
        raise ValueError("frings_p_mm: give at least one reference size (mm)")
    out = []
    for v in sizes:
        v = float(v)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"frings_p_mm: {v!r} must be a size > 0 mm")
        out.append(v)
    return tuple(out)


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


def _empirical(s: GrainSizeSample, n0: float, cpm_K: float, frings_p_mm) -> list[dict[str, Any]]:
    """Every entry of ``predictors.PREDICTOR_INPUTS`` fed the statistics it declares (computed by
    ``predictors.sample_statistics``), then the LPM and CPM on the sample's own classes. Flags: outside
    the predictor's validity range (code ``validity``), porosity outside :data:`PHYSICAL_RANGE`
    (``physical``). A predictor that takes a fraction finer than a reference size (Frings et al. 2011,
    whose p is ambiguous in every source reached) gives one row per size in ``frings_p_mm`` (default
    ``predictors.FRINGS_P_READINGS_MM``, both readings), labelled "…, p < X mm" and flagged
    ``ambiguous``."""
    sizes = _frings_sizes(frings_p_mm)
    readings = " or ".join(f"{v:g} mm" for v in P.FRINGS_P_READINGS_MM)
    stats_at = {v: P.sample_statistics(s, p_size_mm=v) for v in sizes}
    rows = []
    for key, entry in P.PREDICTOR_INPUTS.items():
        takes_p = "fraction_finer" in entry["arguments"].values()
        for size in sizes if takes_p else sizes[:1]:
            stats = stats_at[size]
            label = f"{entry['label']}, p < {size:g} mm" if takes_p else entry["label"]
            value = float(np.asarray(P.predict_empirical(key, stats, warn=False)).ravel()[0])
            flags = outside_validity(key, stats)
            codes = ["validity"] * len(flags)
            if takes_p:
                flags.append(
                    f"{label}: the reference size of p is ambiguous ({readings} in the sources reached, "
                    "see docs/predictors.md); every reading is shown, none counts in the recommended value"
                )
                codes.append("ambiguous")
            phys = _physical_flag(value, label)
            flags, codes = flags + phys, codes + ["physical"] * len(phys)
            inputs = {sid: stats[sid] for sid in entry["arguments"].values()}
            if takes_p:
                inputs["p_size_mm"] = size
            inputs.update(entry["options"])
            rows.append(_row(label, "empirical", value, flags, inputs, codes))
    F, d = s.f[None, :], s.diameters_mm
    lpm = float(P.lpm_porosity(F, d, n0)[0])
    label = f"LPM (n0 = {n0:g})"
    phys = _physical_flag(lpm, label)
    rows.append(
        _row(label, "packing", lpm, phys, {"n0": n0, "classes": s.n_classes}, ["physical"] * len(phys))
    )
    cpm = float(P.cpm_porosity(F, d, K=cpm_K, n0=n0)[0])
    inputs = {"n0": n0, "K": cpm_K, "classes": s.n_classes}
    label = f"CPM K={cpm_K:g} (n0 = {n0:g})"
    phys = _physical_flag(cpm, label)
    rows.append(_row(label, "packing", cpm, phys, inputs, ["physical"] * len(phys)))
    return rows


def summarise(predictions: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and range over the formulas (empirical predictors and packing models) with no flag, and
    the recommended value with its ``basis`` and ``recommended_method`` ("surrogate" | "formulas"):

    * the surrogate's porosity when it is a sample-level model (``model_kind`` "sample", interval measured
      on held-out GSDs), the sample lies inside its training domain and its value carries no flag
      (``clipped``, ``physical``): the model was trained on DEM packings of such GSDs, the formulas on other
      beds each;
    * otherwise the median of the formulas valid for the sample (robust to one odd formula), or, when none
      is valid, the median of all of them, said so in ``basis``. Every reading of a formula whose input is
      ambiguous (Frings' p) carries a flag, so none of them is counted as valid: one formula would
      otherwise weigh twice. A per-plane surrogate (in-packing) is never recommended.

    The surrogate is reported beside it (``surrogate``: porosity, interval and level, domain and distance,
    whether it lies inside the formulas' range and whether its interval is in-packing)."""
    formulas = [p for p in predictions if p["kind"] in ("empirical", "packing")]
    valid = [p for p in formulas if not p["flags"]]
    use = valid or formulas
    v = np.array([p["porosity"] for p in use])
    med = float(np.median(v))
    out: dict[str, Any] = {
        "median": med,
        "min": float(v.min()),
        "max": float(v.max()),
        "n_valid": len(valid),
        "n_formulas": len(formulas),
        "valid_methods": [p["method"] for p in valid],
        "recommended": med,
        "recommended_method": "formulas",
    }
    if valid:
        formula_basis = f"median of the {len(valid)} of {len(formulas)} formulas valid for this sample"
    else:
        formula_basis = (
            f"no formula is valid for this sample: median of all {len(formulas)}, use with caution"
        )
    out["basis"] = formula_basis
    sur = [p for p in predictions if p["kind"] == "surrogate"]
    out["surrogate"] = None
    if not sur:
        return out
    p = sur[0]
    in_domain = p.get("domain", "inside" if "training" not in p["flag_codes"] else "outside") == "inside"
    sample_level = p.get("model_kind") == "sample"
    dist = p.get("domain_distance")
    out["surrogate"] = {
        "method": p["method"],
        "model_kind": p.get("model_kind", "plane"),
        "porosity": p["porosity"],
        "lower": p["lower"],
        "upper": p["upper"],
        "level": p.get("level"),
        "in_domain": in_domain,
        "domain_distance": dist,
        "inside_formula_range": out["min"] <= p["porosity"] <= out["max"],
        "in_packing": "in-packing" in p["flag_codes"],
    }
    bad = sorted({"clipped", "physical"} & set(p["flag_codes"]))
    at = f" (distance {dist:.3g} to the nearest training GSD)" if dist is not None else ""
    if sample_level and in_domain and not bad:
        out["recommended"] = float(p["porosity"])
        out["recommended_method"] = "surrogate"
        out["basis"] = (
            f"the sample-level surrogate: the sample lies inside its training domain{at}; formulas: "
            f"{formula_basis} = {med:.3f}"
        )
    elif sample_level and not in_domain:
        out["basis"] = f"{formula_basis} (the surrogate is not used: outside its training domain{at})"
    elif sample_level:
        out["basis"] = f"{formula_basis} (the surrogate is not used: its value is flagged {', '.join(bad)})"
    else:
        out["basis"] = (
            f"{formula_basis} (a per-plane surrogate is shown, never recommended: in-packing skill)"
        )
    out["surrogate"]["recommended"] = out["recommended_method"] == "surrogate"
    return out


#: fraction names of the paper's two data classifications (the dataset contract, gravelbed.datasets)
_CLASSIFICATION_NAMES = {1: tuple(f"f{j}" for j in range(1, 10)), 2: ("fine", "coarse")}


def _same_edges(a, b) -> bool:
    if len(a) != len(b):
        return False
    return all(math.isclose(float(x), float(y), rel_tol=1e-9) for x, y in zip(a, b, strict=True))


def _model_class_edges(model, required: bool = True) -> list[float] | None:
    """The class edges (mm) of a per-plane model's fractions (open-ended first and last class), checked
    against every record of its classification in the file before sieve fractions are mapped onto them.

    ``input_schema.class_edges_mm`` must make as many classes as the model has fractions; it must agree
    with ``input_schema.classification`` (1: the paper's nine classes, 2: fine/coarse at 2 mm) and with
    ``dataset.meta.class_edges_mm`` (the dataset it was trained on) where those are recorded. A file without
    edges is taken at its fraction names only when they are a classification's (f1..f9, fine/coarse).
    Anything else is a :class:`gravelbed.surrogate.ModelFileError` naming the file and the field, since the
    fractions would be fed to the wrong classes. ``required=False`` returns None for a file that records
    no classes at all (its inputs are then labelled by name only), but still refuses a contradiction."""
    from ..surrogate import PAPER_CLASS_EDGES_MM, ModelFileError

    class_edges = {1: list(PAPER_CLASS_EDGES_MM), 2: [2.0]}  # the classifications' edges (mm)
    src = getattr(model, "source", "model")
    schema = model.doc.get("input_schema") or {}
    fr = list(model.fraction_features)
    cls = schema.get("classification")
    known = cls if isinstance(cls, int) and not isinstance(cls, bool) and cls in class_edges else None
    edges = schema.get("class_edges_mm")
    if edges is not None:
        edges = [float(e) for e in edges]
        if len(edges) + 1 != len(fr):
            raise ModelFileError(
                f"{src}: input_schema.class_edges_mm = {edges} makes {len(edges) + 1} classes, but the model "
                f"takes {len(fr)} fractions {fr}"
            )
    else:
        by_name = [c for c, names in _CLASSIFICATION_NAMES.items() if tuple(fr) == names]
        if not by_name:
            if not required:
                return None
            raise ModelFileError(
                f"{src}: input_schema.class_edges_mm: missing, and the fractions {fr} are not a "
                "classification gravelbed knows (f1..f9, fine/coarse): sieve fractions cannot be mapped onto "
                "them"
            )
        edges = class_edges[by_name[0]]
    if known is not None and not _same_edges(edges, class_edges[known]):
        raise ModelFileError(
            f"{src}: input_schema.classification = {known} (class edges {class_edges[known]} mm) disagrees "
            f"with input_schema.class_edges_mm = {edges}"
        )
    ds = model.doc.get("dataset")
    ds_meta = ds.get("meta") if isinstance(ds, dict) else None
    ds_edges = ds_meta.get("class_edges_mm") if isinstance(ds_meta, dict) else None
    if ds_edges is not None and not _same_edges(edges, ds_edges):
        raise ModelFileError(
            f"{src}: dataset.meta.class_edges_mm = {ds_edges} (the classification of the training data) "
            f"disagrees with input_schema.class_edges_mm = {edges}"
        )
    return edges


def default_location(model) -> float:
    """The default plane location (m) of a model that takes one: :func:`gravelbed.surrogate.default_location`
    (the middle of its training range), the one default of every command, the Python API and the export."""
    from ..surrogate import default_location as _default

    return _default(model)


def surrogate_inputs(
    model, samples: list[GrainSizeSample], location: float | None = None
) -> dict[str, np.ndarray]:
    """The surrogate's input columns for the samples: fractions in the model's classes (+ location)."""
    edges = _model_class_edges(model)
    cols: dict[str, np.ndarray] = {}
    F = np.array([s.class_fractions(edges) for s in samples])
    for j, name in enumerate(model.fraction_features):
        cols[name] = F[:, j]
    extra = [f for f in model.features if f not in model.fraction_features]
    for f in extra:
        if f != "location":
            raise ValueError(f"the model takes a feature {f!r} that a grain-size sample cannot give")
        loc = default_location(model) if location is None else float(location)
        cols["location"] = np.full(len(samples), loc)
    return cols


def _surrogate(model, samples, location, level, model_name: str) -> list[dict[str, Any]]:
    """Rows of a per-plane model: the sample's fractions in the model's classes (+ location), flags for
    every input outside the training range (``training``), clipping, implausible values and, unless the
    model was scored on held-out packings, ``in-packing``."""
    from ..surrogate import IN_PACKING, model_scope

    scope = model_scope(model)
    X = surrogate_inputs(model, samples, location)
    M = model.prepare(X)
    if not model.interval and level is not None:
        raise ValueError("--level was given but this model carries no prediction interval")
    raw = model.predict_members(X).mean(axis=0)  # unclipped ensemble mean, to flag clipping
    dist = np.full(len(samples), np.nan)
    if model.interval:
        det = model.predict_details(X, level=level, warn=False)
        por, lo, hi = det["porosity"], det["lower"], det["upper"]
        dist = det["domain_distance"]
    else:
        por = model.predict(X, warn=False)
        lo = hi = np.full(len(samples), np.nan)
    tmin, tmax = model.train_min, model.train_max
    tol = 1e-9 + 1e-9 * np.abs(tmax - tmin)
    out = []
    for r in range(len(samples)):
        flags, codes = [], []
        for j, f in enumerate(model.features):
            v = M[r, j]
            if v < tmin[j] - tol[j] or v > tmax[j] + tol[j]:
                flags.append(
                    f"surrogate: {f} = {v:.4g} outside its training range [{tmin[j]:.4g}, {tmax[j]:.4g}]; "
                    "the surrogate only holds inside it"
                )
                codes.append("training")
        if abs(raw[r] - por[r]) > 1e-9:
            flags.append(f"surrogate: prediction {raw[r]:.4g} outside (0, 1), clipped to {por[r]:.4g}")
            codes.append("clipped")
        phys = _physical_flag(float(por[r]), "surrogate")
        flags, codes = flags + phys, codes + ["physical"] * len(phys)
        if scope == IN_PACKING:
            flags.append(
                "surrogate: its interval and scores are in-packing (measured on planes of the packings it "
                "was trained on), not a skill measured on new beds"
            )
            codes.append("in-packing")
        inputs = {f: float(M[r, j]) for j, f in enumerate(model.features)}
        row = _row(f"surrogate ({model_name})", "surrogate", float(por[r]), flags, inputs, codes)
        row["lower"], row["upper"] = _num(lo[r]), _num(hi[r])
        row["level"] = _interval_level(model, level)
        row["domain"] = "outside" if "training" in codes else "inside"
        row["domain_distance"] = _num(dist[r])
        row["model_kind"] = "plane"
        out.append(row)
    return out


def _interval_level(model, level: float | None) -> float | None:
    if not model.interval:
        return None
    return float(level) if level is not None else float(model.interval["level"])


def _sample_surrogate(model, samples, friction, protocol, level, model_name: str) -> list[dict[str, Any]]:
    """Rows of a sample-level model (``kind: "sample"``): each sample's scale-free descriptors and the
    packing factors (:func:`gravelbed.surrogate.sample_model_inputs`), the porosity with its interval at
    the model's level (or ``level``), and the applicability-domain test: ``domain`` inside | outside and
    ``domain_distance``; outside, the flag ``domain`` names the inputs outside the training range and the
    distance against the threshold, and says by how much the interval was widened."""
    from ..surrogate import check_factors, sample_model_inputs

    fr, pr = check_factors(friction, protocol)
    X = sample_model_inputs(model, samples, fr, pr)
    M = model.prepare(X)
    if not model.interval and level is not None:
        raise ValueError("--level was given but this model carries no prediction interval")
    raw = model.predict_members(M).mean(axis=0)  # unclipped ensemble mean, to flag clipping
    if model.interval:
        det = model.predict_details(M, level=level, warn=False)
        por, lo, hi = det["porosity"], det["lower"], det["upper"]
    else:
        por = model.predict(M, warn=False)
        lo = hi = np.full(len(samples), np.nan)
    dom = model.check_domain(M)
    oor = model.out_of_range(M)
    inside = ~oor if dom is None else dom["inside"]
    dist = np.full(len(samples), np.nan) if dom is None else dom["distance"]
    widen = np.ones(len(samples)) if dom is None else dom["widen"]
    tmin, tmax = model.train_min, model.train_max
    tol = 1e-9 + 1e-9 * np.abs(tmax - tmin)
    out = []
    for r in range(len(samples)):
        flags, codes = [], []
        if not inside[r]:
            far = [
                f"{f} = {M[r, j]:.4g} outside [{tmin[j]:.4g}, {tmax[j]:.4g}]"
                for j, f in enumerate(model.features)
                if M[r, j] < tmin[j] - tol[j] or M[r, j] > tmax[j] + tol[j]
            ]
            msg = "surrogate: outside its training domain"
            if far:
                msg += " (" + "; ".join(far) + ")"
            if dom is not None:
                msg += (
                    f"; distance to the nearest training GSD {dist[r]:.3g} (threshold "
                    f"{model.domain.threshold:.3g}, standardised inputs)"
                )
            msg += ": an extrapolation"
            if model.interval:
                msg += (
                    f", its interval widened ×{widen[r]:.3g} (distance / threshold)"
                    if widen[r] > 1.0
                    else ", its interval not widened (near a training GSD)"
                )
            flags.append(msg)
            codes.append("domain")
        if abs(raw[r] - por[r]) > 1e-9:
            flags.append(f"surrogate: prediction {raw[r]:.4g} outside (0, 1), clipped to {por[r]:.4g}")
            codes.append("clipped")
        phys = _physical_flag(float(por[r]), "surrogate")
        flags, codes = flags + phys, codes + ["physical"] * len(phys)
        inputs: dict[str, Any] = {f: float(M[r, j]) for j, f in enumerate(model.features)}
        inputs["protocol"] = pr
        row = _row(f"surrogate ({model_name})", "surrogate", float(por[r]), flags, inputs, codes)
        row["lower"], row["upper"] = _num(lo[r]), _num(hi[r])
        row["level"] = _interval_level(model, level)
        row["domain"] = "inside" if inside[r] else "outside"
        row["domain_distance"] = _num(dist[r])
        row["model_kind"] = "sample"
        out.append(row)
    return out


def surrogate_rows(
    samples: list[GrainSizeSample],
    model=SHIPPED,
    *,
    friction: float | None = None,
    protocol: str | None = None,
    level: float | None = None,
) -> tuple[Any, list[dict[str, Any]]]:
    """(the loaded model, one surrogate row per sample) for a sample-level model (default the shipped
    one): the rows of :func:`sample_results` without the formulas — porosity, ``lower``/``upper`` at
    ``level`` (default the model's), ``domain``, ``domain_distance``, ``inputs``, ``flags``. A per-plane
    model is refused (ValueError): it takes class fractions, see ``gravelbed predict --fractions``."""
    m, name = resolve_model(model)
    if m is None:
        raise ValueError("no model: surrogate_rows needs a sample-level model")
    if m.kind != "sample":
        raise ValueError(
            f"--sample/--percentiles: {name} is a per-plane model: it takes the fractions of its classes "
            "(--fractions) and a location, not a grain-size sample"
        )
    if not samples:
        raise ValueError("no samples")
    return m, _sample_surrogate(m, samples, friction, protocol, level, name)


def resolve_model(model) -> tuple[Any, str]:
    """(the loaded model or None, its label in the results) for a ``model`` argument: :data:`SHIPPED`
    (the shipped sample-level model), None (no surrogate), a path to a model JSON or a loaded
    :class:`gravelbed.surrogate.PortableModel`."""
    from ..surrogate import load_model, load_shipped_model

    if model is None:
        return None, ""
    if isinstance(model, str) and model == SHIPPED:
        return load_shipped_model(), "shipped"
    if isinstance(model, (str, os.PathLike)):
        return load_model(model), Path(model).name
    return model, "model"


def parse_percentiles(text: str) -> dict[float, float]:
    """``"D10=1.2,D50=6,D90=20"`` → {10: 1.2, 50: 6.0, 90: 20.0} (p % finer: size in mm), the input of
    :meth:`GrainSizeSample.from_percentiles` (``gravelbed predict --percentiles``). A malformed item is a
    ValueError naming ``--percentiles`` and the expected form."""
    import re

    form = "give D<p>=<size in mm> pairs separated by commas, e.g. D10=1.2,D50=6,D90=20"
    out: dict[float, float] = {}
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ValueError(f"--percentiles {text!r}: {form}")
    for it in items:
        m = re.fullmatch(r"[Dd]\s*(\d+(?:\.\d+)?)\s*=\s*([^=]+)", it)
        if m is None:
            raise ValueError(f"--percentiles: {it!r} is not D<p>=<size>; {form}")
        p = float(m.group(1))
        try:
            d = float(m.group(2))
        except ValueError:
            raise ValueError(f"--percentiles: {it!r}: the size must be a number (mm); {form}") from None
        if not (0.0 < p < 100.0) or not (math.isfinite(d) and d > 0):
            raise ValueError(f"--percentiles: {it!r}: p must lie in (0, 100) and the size be > 0 mm")
        if p in out:
            raise ValueError(f"--percentiles: D{p:g} given twice")
        out[p] = d
    if len(out) < 2:
        raise ValueError(f"--percentiles {text!r}: at least two percentiles are needed; {form}")
    return out


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def sample_results(
    samples: list[GrainSizeSample],
    model: str | os.PathLike | Any | None = SHIPPED,
    *,
    location: float | None = None,
    level: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
    n0: float = 0.36,
    cpm_K: float = P.CPM_K_POURED,
    frings_p_mm: float | tuple[float, ...] = P.FRINGS_P_READINGS_MM,
    temperature_c: float = 20.0,
) -> list[dict[str, Any]]:
    """The full record of every sample, for the writers, the JSON document and the report (the table a
    user wants is :func:`predict_samples`; :func:`result_tables` turns these records into all the tables).

    Per sample: {"name", "file", "source", "notes", "statistics", "predictions": [...], "summary",
    "conductivity"}; each prediction {"method", "kind", "porosity", "lower", "upper", "inputs", "flags",
    "flag_codes"}; ``frings_p_mm``: the reference size(s) of Frings' p, one row each (default both readings,
    ``predictors.FRINGS_P_READINGS_MM``); ``summary`` as :func:`summarise`; ``conductivity`` the rows of
    :func:`gravelbed.grains.conductivity.conductivity` at the recommended porosity (water at
    ``temperature_c``); ``statistics`` the sample's summary with the GRADISTAT statistics
    (:func:`gravelbed.grains.statistics.gradistat`). ``model``: :data:`SHIPPED` (default: the shipped
    sample-level model), None (the formulas alone), a path to a model JSON or a loaded
    :class:`gravelbed.surrogate.PortableModel`. ``friction`` and ``protocol`` are inputs of a sample-level
    model (defaults 0.35, poured; :func:`gravelbed.surrogate.check_factors`), ``location`` of a per-plane
    model that takes one; ``level`` the interval's (default the model's)."""
    from ..grains.conductivity import conductivity
    from ..grains.statistics import gradistat

    if not samples:
        raise ValueError("no samples")
    if not (0.0 < n0 < 1.0):
        raise ValueError(f"n0 = {n0}: the monosized porosity must lie in (0, 1)")
    given = [o for o, v in (("--location", location), ("--level", level), ("--friction", friction),
                            ("--protocol", protocol)) if v is not None]  # fmt: skip
    if model is None and given:
        raise ValueError(
            f"{', '.join(given)}: option(s) of the surrogate, but no model is used (--no-model); leave "
            "them out, or drop --no-model"
        )
    if friction is not None or protocol is not None:
        from ..surrogate import check_factors

        check_factors(friction, protocol)  # a bad value is refused before any model is read
    sur: list[list[dict[str, Any]]] = [[] for _ in samples]
    m, name = resolve_model(model)
    if m is not None:
        if m.kind == "sample":
            if location is not None:
                raise ValueError(
                    f"--location: {name} is a sample-level model, it reads the whole grain size distribution "
                    "and takes no plane location (--location is for a per-plane model given with --model)"
                )
            rows = _sample_surrogate(m, samples, friction, protocol, level, name)
        else:
            if friction is not None or protocol is not None:
                raise ValueError(
                    f"--friction/--protocol: {name} is a per-plane model (class fractions and a plane "
                    "location); friction and protocol are inputs of a sample-level model (the shipped one)"
                )
            if "location" not in m.features and location is not None:
                raise ValueError("--location was given but this model does not take a location")
            rows = _surrogate(m, samples, location, level, name)
        for i, row in enumerate(rows):
            sur[i] = [row]
    results = []
    for s, srow in zip(samples, sur, strict=True):
        preds = _empirical(s, n0, cpm_K, frings_p_mm) + srow
        summ = summarise(preds)
        stats = s.summary()
        stats.update(gradistat(s))
        results.append(
            {
                "name": s.name,
                "file": s.file,
                "source": s.source,
                "notes": list(s.notes),
                "statistics": stats,
                "predictions": preds,
                "summary": summ,
                "conductivity": conductivity(s, summ["recommended"], temperature_c=temperature_c),
            }
        )
    return results


_CSV_COLUMNS = (
    "sample",
    "method",
    "kind",
    "porosity",
    "lower",
    "upper",
    "level",
    "domain",
    "domain_distance",
    "D50_mm",
    "sigma_phi_moments",
    "sigma_phi_folk_ward",
    "inputs",
    "flags",
    "file",
)

OUTPUT_SUFFIXES = (".csv", ".xlsx")


def check_output(path) -> str:
    """The output kind ('csv' or 'xlsx') of ``path``; any other suffix is refused before anything is
    read or written."""
    suf = Path(path).suffix.lower()
    if suf not in OUTPUT_SUFFIXES:
        raise ValueError(
            f"{path}: unknown output type {suf or '(none)'!r}: use .csv (the long table, with the JSON "
            "beside it) or .xlsx (a workbook with one sheet per table)"
        )
    return suf[1:]


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _fmt_inputs(d: dict) -> str:
    return "; ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items())


def result_tables(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The results as DataFrames: ``porosity`` (one row per sample × method, the CSV), ``summary`` (one
    row per sample), ``conductivity`` (sample × method), ``statistics`` (one row per sample) and
    ``notes`` (what the reader did to each sample)."""
    import pandas as pd

    rows, summ, cond, notes = [], [], [], []
    for r in results:
        st = r["statistics"]
        for p in r["predictions"]:
            rows.append(
                {
                    "sample": r["name"],
                    "method": p["method"],
                    "kind": p["kind"],
                    "porosity": p["porosity"],
                    "lower": p["lower"],
                    "upper": p["upper"],
                    "level": p.get("level"),
                    "domain": p.get("domain"),
                    "domain_distance": p.get("domain_distance"),
                    "D50_mm": st["D50_mm"],
                    "sigma_phi_moments": st["moments_logarithmic_sorting_phi"],
                    "sigma_phi_folk_ward": st["fw_sorting_phi"],
                    "inputs": _fmt_inputs(p["inputs"]),
                    "flags": " | ".join(p["flags"]),
                    "file": r.get("file", ""),
                }
            )
        sm = r["summary"]
        sur = sm["surrogate"] or {}
        summ.append(
            {
                "sample": r["name"],
                "file": r.get("file", ""),
                "D50_mm": st["D50_mm"],
                "sigma_phi_moments": st["moments_logarithmic_sorting_phi"],
                "folk_1954_group": st["folk_1954_group"],
                "recommended": sm["recommended"],
                "recommended_method": sm.get("recommended_method", "formulas"),
                "basis": sm["basis"],
                "median_valid": sm["median"] if sm["n_valid"] else None,
                "min_valid": sm["min"] if sm["n_valid"] else None,
                "max_valid": sm["max"] if sm["n_valid"] else None,
                "n_valid": sm["n_valid"],
                "n_formulas": sm["n_formulas"],
                "valid_methods": "; ".join(sm["valid_methods"]),
                "surrogate_method": sur.get("method"),
                "surrogate": sur.get("porosity"),
                "surrogate_lower": sur.get("lower"),
                "surrogate_upper": sur.get("upper"),
                "surrogate_level": sur.get("level"),
                "surrogate_in_domain": sur.get("in_domain"),
                "surrogate_domain_distance": sur.get("domain_distance"),
            }
        )
        for c in r["conductivity"]:
            cond.append(
                {
                    "sample": r["name"],
                    "method": c["method"],
                    "K_m_per_s": c["K_m_per_s"],
                    "valid": c["valid"],
                    "porosity": c["inputs"].get("porosity", sm["recommended"]),
                    "inputs": _fmt_inputs(c["inputs"]),
                    "flags": " | ".join(c["flags"]),
                    "source": c["source"],
                }
            )
        for n in r["notes"]:
            notes.append({"sample": r["name"], "file": r.get("file", ""), "note": n})
    return {
        "porosity": pd.DataFrame(rows, columns=list(_CSV_COLUMNS)),
        "summary": pd.DataFrame(summ),
        "conductivity": pd.DataFrame(cond),
        "statistics": pd.DataFrame([r["statistics"] for r in results]),
        "notes": pd.DataFrame(notes, columns=["sample", "file", "note"]),
    }


_UNIT_HEADERS = {
    "porosity": "porosity (-)",
    "lower": "lower (-)",
    "upper": "upper (-)",
    "level": "interval level (-)",
    "domain_distance": "domain distance (standardised)",
    "surrogate_level": "surrogate interval level (-)",
    "surrogate_domain_distance": "surrogate domain distance (standardised)",
    "recommended": "recommended porosity (-)",
    "median_valid": "median of valid (-)",
    "min_valid": "min of valid (-)",
    "max_valid": "max of valid (-)",
    "surrogate": "surrogate (-)",
    "surrogate_lower": "surrogate lower (-)",
    "surrogate_upper": "surrogate upper (-)",
    "sigma_phi_moments": "σφ moments (φ)",
    "sigma_phi_folk_ward": "σφ Folk & Ward (φ)",
    "K_m_per_s": "K (m/s)",
}


def _unit_header(c: str) -> str:
    """Column name with its unit in brackets, for the workbook ('D50_mm' -> 'D50 (mm)')."""
    if c in _UNIT_HEADERS:
        return _UNIT_HEADERS[c]
    for suf, unit in (("_mm", "mm"), ("_percent", "%"), ("_phi", "φ")):
        if c.endswith(suf):
            return f"{c[: -len(suf)].replace('_', ' ')} ({unit})"
    if c.startswith("phi") and c[3:].isdigit():
        return f"φ{c[3:]} (φ)"
    return c


def write_xlsx(path, tables: dict[str, Any], settings: dict | None = None) -> None:
    """A workbook with one sheet per table (units in the column headers) and a ``settings`` sheet."""
    import pandas as pd

    def write(tmp):
        buf = io.BytesIO()  # pandas checks the file name's extension; the temporary file has none
        with pd.ExcelWriter(buf, engine="openpyxl") as xw:
            for name, df in tables.items():
                out = df.rename(columns={c: _unit_header(c) for c in df.columns})
                out.to_excel(xw, sheet_name=name, index=False)
                ws = xw.sheets[name]
                for j, c in enumerate(out.columns, start=1):
                    width = min(60, max([len(str(c))] + [len(f"{v}") for v in out.iloc[:200, j - 1]]) + 2)
                    ws.column_dimensions[ws.cell(row=1, column=j).column_letter].width = width
                ws.freeze_panes = "B2"
            st = pd.DataFrame(
                [{"setting": k, "value": json.dumps(_json_safe(v))} for k, v in (settings or {}).items()]
            )
            st.to_excel(xw, sheet_name="settings", index=False)
        Path(tmp).write_bytes(buf.getvalue())

    atomic_write(path, write)


def write_results(
    results: list[dict[str, Any]],
    out_path,
    json_path=None,
    settings: dict | None = None,
    statistics_path=None,
) -> None:
    """The results, all written atomically: ``out_path`` .csv: the long table (one row per sample ×
    method); .xlsx: a workbook with the sheets of :func:`result_tables`. The JSON document at
    ``json_path`` if given, and with ``statistics_path`` a CSV of the grain-size statistics (one row per
    sample, GRADISTAT-level)."""
    kind = check_output(out_path)
    tables = result_tables(results)
    if kind == "xlsx":
        write_xlsx(out_path, tables, settings)
    else:
        df = tables["porosity"]
        atomic_write(out_path, lambda tmp: df.to_csv(tmp, index=False, float_format="%.6g"))
    if statistics_path is not None:
        st = tables["statistics"]
        atomic_write(statistics_path, lambda tmp: st.to_csv(tmp, index=False, float_format="%.6g"))
    if json_path is not None:
        doc = {
            "format": "gravelbed-porosity",
            "format_version": 3,
            "settings": settings or {},
            "samples": results,
        }
        atomic_write_text(
            json_path, json.dumps(_json_safe(doc), indent=1, ensure_ascii=False, allow_nan=False) + "\n"
        )


FLAG_MARKS = {
    "validity": "V",
    "physical": "P",
    "ambiguous": "A",
    "training": "T",
    "domain": "D",
    "clipped": "C",
    "in-packing": "I",
}
FLAG_LEGEND = (
    "V: outside the formula's validity range",
    f"P: porosity outside the plausible range [{PHYSICAL_RANGE[0]:g}, {PHYSICAL_RANGE[1]:g}]",
    "A: formula input ambiguous in its sources (Frings' p: both readings shown)",
    "T: surrogate input outside its training range (per-plane model)",
    "D: surrogate outside its training domain (input range or distance to the training GSDs): an "
    "extrapolation, interval widened",
    "C: surrogate output clipped to (0, 1)",
    "I: surrogate interval and scores in-packing (not measured on new beds)",
)


def flag_marks(p: dict[str, Any]) -> str:
    return "".join(sorted({FLAG_MARKS.get(c, "?") for c in p.get("flag_codes", [])}))


def read_and_predict(
    paths,
    *,
    layout: str = "auto",
    sheet: str | int | None = None,
    header_row: int | None = None,
    skip_rows: int | None = None,
    percentile_method: str = "lognormal",
    model=SHIPPED,
    location: float | None = None,
    level: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
    n0: float = 0.36,
    frings_p_mm: float | tuple[float, ...] = P.FRINGS_P_READINGS_MM,
    temperature_c: float = 20.0,
) -> tuple[list[GrainSizeSample], list[dict[str, Any]], list[str]]:
    """Read the sample files (globs expanded) and predict: (samples, records of :func:`sample_results`,
    the reader's notes as text). Everything is read and checked before anything is written."""
    from ..io.samples import read_many

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        smp = read_many(
            paths,
            layout,
            sheet=sheet,
            percentile_method=percentile_method,
            header_row=header_row,
            skip_rows=skip_rows,
        )
    notes = [str(w.message) for w in caught]
    res = sample_results(
        smp,
        model,
        location=location,
        level=level,
        friction=friction,
        protocol=protocol,
        n0=n0,
        frings_p_mm=frings_p_mm,
        temperature_c=temperature_c,
    )
    return smp, res, notes


def predict_samples(samples: list[GrainSizeSample], model=SHIPPED, **options) -> Any:
    """The porosity of ``samples`` by every method as a tidy DataFrame: one row per sample × method, with
    the columns of the CSV (``sample``, ``method``, ``kind``, ``porosity``, ``lower``/``upper``/``level``
    (the surrogate's interval), ``domain`` (inside | outside its training domain) and ``domain_distance``,
    ``D50_mm``, ``sigma_phi_moments``, ``sigma_phi_folk_ward``, ``inputs``, ``flags``, ``file``) plus
    ``valid`` (no flag), ``flag_codes`` and the sample's ``recommended`` value, its ``recommended_method``
    (surrogate | formulas) and ``basis``. ``model``: :data:`SHIPPED` (default, the shipped sample-level
    surrogate), None (formulas only), a path to a model JSON or a loaded
    :class:`gravelbed.surrogate.PortableModel`; ``options``: friction, protocol, location, level, n0, cpm_K,
    frings_p_mm, temperature_c (as :func:`sample_results`, which gives the per-sample statistics, summary
    and conductivity as well)."""
    res = sample_results(list(samples), model, **options)
    df = result_tables(res)["porosity"]
    codes, valid, rec, how, basis = [], [], [], [], []
    for r in res:
        for p in r["predictions"]:
            codes.append(",".join(p["flag_codes"]))
            valid.append(not p["flags"])
            rec.append(r["summary"]["recommended"])
            how.append(r["summary"]["recommended_method"])
            basis.append(r["summary"]["basis"])
    return df.assign(valid=valid, flag_codes=codes, recommended=rec, recommended_method=how, basis=basis)


porosity_table = predict_samples
"""The same as :func:`predict_samples` (the name of the top-level ``gravelbed.porosity_table``)."""


def porosity_from_sieve(
    sizes_mm, retained, pan: float = 0.0, name: str = "sample", model=SHIPPED, **options
) -> Any:
    """Porosity by every method for one sieve analysis: apertures (mm) with the mass retained on each
    sieve and the pan mass (any mass unit); a DataFrame as :func:`predict_samples` (default: the formulas
    and the shipped surrogate; ``friction=``, ``protocol=`` its packing factors, ``model=None`` none)."""
    s = GrainSizeSample.from_sieve(sizes_mm, retained, pan=pan, name=name)
    return predict_samples([s], model, **options)


def porosity_from_percentiles(
    percentiles, name: str = "sample", model=SHIPPED, method: str = "lognormal", **options
) -> Any:
    """Porosity by every method for a sample given as percentiles {p: D_p mm} (or the text
    ``"D10=1.2,D50=6,D90=20"``, :func:`parse_percentiles`): a log-normal through the given D50
    (``method="interpolate"``: the points of the curve; :meth:`GrainSizeSample.from_percentiles`); a
    DataFrame as :func:`predict_samples` (default: the formulas and the shipped surrogate)."""
    if isinstance(percentiles, str):
        percentiles = parse_percentiles(percentiles)
    s = GrainSizeSample.from_percentiles(percentiles, name=name, method=method)
    return predict_samples([s], model, **options)


def porosity_from_files(*paths, model=SHIPPED, layout: str = "auto", sheet=None, **options) -> Any:
    """Porosity by every method for every sample in CSV/XLSX files (globs allowed; see
    :mod:`gravelbed.io.samples`); a DataFrame as :func:`predict_samples` (default: the formulas and the
    shipped surrogate), with the ``file`` column."""
    from ..io.samples import read_many

    read_keys = ("header_row", "skip_rows", "percentile_method")
    read = {k: options.pop(k) for k in read_keys if k in options}
    smp = read_many(paths, layout, sheet=sheet, **read)
    return predict_samples(smp, model, **options)
