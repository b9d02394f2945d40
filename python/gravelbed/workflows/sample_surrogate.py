"""The surrogate's rows of :mod:`gravelbed.workflows.sample_porosity`: a per-plane model fed the sample's
fractions in the model's own classes (and a plane ``location``), a sample-level model fed the sample's
scale-free descriptors and packing factors, each with its interval, training-domain test and flags.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..grains.sample import GrainSizeSample
from .sample_rows import SHIPPED, _num, _physical_flag, _row, resolve_model

__all__ = ["default_location", "surrogate_inputs", "surrogate_rows"]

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
    Anything else is a :class:`gravelbed.learn.portable.ModelFileError` naming the file and the
    field, since the
    fractions would be fed to the wrong classes. ``required=False`` returns None for a file that records
    no classes at all (its inputs are then labelled by name only), but still refuses a contradiction."""
    from ..learn.portable import PAPER_CLASS_EDGES_MM, ModelFileError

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
    """The default plane location (m) of a model that takes one:
    :func:`gravelbed.learn.portable.default_location`
    (the middle of its training range), the one default of every command, the Python API and the export."""
    from ..learn.portable import default_location as _default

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
    from ..learn.portable import IN_PACKING, model_scope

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
    packing factors (:func:`gravelbed.learn.inputs.sample_model_inputs`), the porosity with its interval at
    the model's level (or ``level``), and the applicability-domain test: ``domain`` inside | outside and
    ``domain_distance``; outside, the flag ``domain`` names the inputs outside the training range and the
    distance against the threshold, and says by how much the interval was widened."""
    from ..learn.inputs import check_factors, sample_model_inputs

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
