"""Schema of the portable surrogate model file (``model.json``), checked on every load.

A model file may come from someone else, and its strings reach generated source code (``gravelbed export
--format c|fortran``), so a load checks every field the evaluator and the code generator use: types
(strict: no ``"1.5"`` for a number, no ``true`` for a count), shapes (one weight row per input, the same
hidden size in every member, one range bound per input), finite numbers (a NaN weight would make every
prediction NaN) of bounded size, and identifier-only feature names. The bounds keep every prediction finite
for inputs up to 1e12 in size: weights, biases, the target's mean and scale within ±1e6, the input scaler's
mean within ±1e12 and its scale within [1e-12, 1e12], so that a standardised input is below ~2e24, a
hidden unit's sum below 1000 × 2e24 × 1e6 and the output below 1e6 × 1001 × 1e6 + 1e6 (a weight of 1e308
passed the finite check and made `predict` print NaN). Trained weights are of order 1–100. Fields that
are only metadata (training settings, metrics, versions) are not interpreted and may hold anything JSON
allows.

:func:`validate_model_doc` raises :class:`ModelFileError` naming the file and the field, e.g.::

    model.json: members[1].W1[0][3] = nan: input should be a finite number
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

__all__ = ["IDENTIFIER", "ModelFileError", "validate_model_doc"]

#: what a feature name may be: it is printed into generated C and Fortran (comments and docs)
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,62}")


class ModelFileError(ValueError):
    """A model file that is not a valid gravelbed surrogate; the message names the file and the field."""


Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
#: a network weight or bias, and the target's mean (see the module documentation)
Weight = Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]
#: an input's mean and range bounds, and the inputs' scale
InputValue = Annotated[float, Field(ge=-1e12, le=1e12, allow_inf_nan=False)]
InputScale = Annotated[float, Field(ge=1e-12, le=1e12, allow_inf_nan=False)]
Name = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,62}$")]


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="allow")


class _InputSchema(_Strict):
    features: Annotated[list[Name], Field(min_length=1, max_length=1000)]
    fraction_features: list[Name] = []
    fraction_sum_tolerance: Annotated[float, Field(gt=0, le=0.5)] = 1e-3
    class_edges_mm: list[Positive] | None = None


class _Scaler(_Strict):
    mean: list[InputValue]
    scale: list[InputScale]


class _Target(_Strict):
    mean: Weight
    scale: Annotated[float, Field(gt=0, le=1e6, allow_inf_nan=False)]


class _Member(_Strict):
    W1: Annotated[list[list[Weight]], Field(min_length=1)]
    b1: Annotated[list[Weight], Field(min_length=1)]
    W2: Annotated[list[Weight], Field(min_length=1)]
    b2: Weight


class _Range(_Strict):
    min: list[Finite]
    max: list[Finite]


class _Scale(_Strict):
    intercept: Finite
    weights: list[Finite]
    # bounds of the log-scale: exp(709) is the largest finite double
    min: Annotated[float, Field(ge=-700, le=700)]
    max: Annotated[float, Field(ge=-700, le=700)]


class _Interval(_Strict):
    level: Annotated[float, Field(gt=0, lt=1)]
    multiplier: Annotated[float, Field(ge=0)]
    tau: Annotated[float, Field(ge=0)]
    scale: _Scale | None = None


class _Domain(_Strict):
    threshold: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    quantile: Annotated[float, Field(gt=0, le=1)]
    mean: list[Finite]
    scale: list[Positive]
    min: list[Finite]
    max: list[Finite]
    points: Annotated[list[list[Finite]], Field(min_length=1, max_length=100_000)]


class _ModelDoc(_Strict):
    format: str
    format_version: int
    # per-plane (the paper's FNN; the default of files that name none) or sample-level (surrogate v2): an
    # unknown kind was read as per-plane
    kind: Literal["plane", "sample"] = "plane"
    input_schema: _InputSchema
    scaler: _Scaler
    target: _Target
    members: Annotated[list[_Member], Field(min_length=1, max_length=1000)]
    training_range: _Range
    # a calibrated interval, or none: left out, null or an empty mapping
    interval: _Interval | Annotated[dict[str, Any], Field(max_length=0)] | None = None
    domain: _Domain | None = None


def _path(loc: tuple) -> str:
    out = ""
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
        elif str(item) in ("_Interval", "dict[str,any]", "function-after", "constrained-str"):
            continue
        else:
            out += ("." if out else "") + str(item)
    return out or "(top level)"


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


def validate_model_doc(doc: Any, source: str = "model") -> None:
    """Check a parsed model document; raises :class:`ModelFileError` ("SOURCE: FIELD = VALUE: rule")."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"{source}: not a gravelbed surrogate model (a JSON object is expected)")
    try:
        m = _ModelDoc.model_validate(doc)
    except ValidationError as e:
        errs = e.errors(include_url=False)
        # an interval that is neither a valid interval nor an empty mapping: report the interval branch only
        first = next((x for x in errs if "_Interval" in map(str, x["loc"])), errs[0])
        field = _path(first["loc"])
        what = first["msg"][0].lower() + first["msg"][1:]
        if first["type"] == "string_pattern_mismatch":
            what = "must be an identifier (letters, digits, _; not starting with a digit; at most 63)"
        val = "" if first["type"] == "missing" else f" = {_short(first.get('input'))}"
        more = f" (and {len(errs) - 1} more problem(s))" if len(errs) > 1 else ""
        raise ModelFileError(f"{source}: {field}{val}: {what}{more}") from None
    _check_shapes(m, source)


def _check_shapes(m: _ModelDoc, source: str) -> None:
    def bad(field: str, msg: str) -> ModelFileError:
        return ModelFileError(f"{source}: {field}: {msg}")

    feats = m.input_schema.features
    p = len(feats)
    dup = sorted({f for f in feats if feats.count(f) > 1})
    if dup:
        raise bad("input_schema.features", f"duplicate name(s) {dup}")
    fr = m.input_schema.fraction_features
    unknown = [f for f in fr if f not in feats]
    if unknown:
        raise bad("input_schema.fraction_features", f"{unknown} are not among the features {feats}")
    if len(set(fr)) != len(fr):
        raise bad("input_schema.fraction_features", "duplicate names")
    for name, arr in (
        ("scaler.mean", m.scaler.mean),
        ("scaler.scale", m.scaler.scale),
        ("training_range.min", m.training_range.min),
        ("training_range.max", m.training_range.max),
    ):
        if len(arr) != p:
            raise bad(name, f"has {len(arr)} values, the model has {p} inputs {feats}")
    for i, (lo, hi) in enumerate(zip(m.training_range.min, m.training_range.max, strict=True)):
        if lo > hi:
            raise bad(f"training_range.min[{i}]", f"{lo!r} is above training_range.max[{i}] = {hi!r}")
    h = len(m.members[0].b1)
    for k, mem in enumerate(m.members):
        if len(mem.W1) != p:
            raise bad(f"members[{k}].W1", f"has {len(mem.W1)} rows, the model has {p} inputs")
        for i, row in enumerate(mem.W1):
            if len(row) != h:
                raise bad(f"members[{k}].W1[{i}]", f"has {len(row)} values, expected {h} hidden units")
        if len(mem.b1) != h:
            raise bad(f"members[{k}].b1", f"has {len(mem.b1)} values, expected {h} (as members[0])")
        if len(mem.W2) != h:
            raise bad(f"members[{k}].W2", f"has {len(mem.W2)} values, expected {h} hidden units")
    if m.domain is not None:
        for name in ("mean", "scale", "min", "max"):
            if len(getattr(m.domain, name)) != p:
                raise bad(
                    f"domain.{name}", f"has {len(getattr(m.domain, name))} values, the model has {p} inputs"
                )
        for i, row in enumerate(m.domain.points):
            if len(row) != p:
                raise bad(f"domain.points[{i}]", f"has {len(row)} values, the model has {p} inputs")
    sc = m.interval.scale if isinstance(m.interval, _Interval) else None
    if sc is not None:
        if len(sc.weights) != p:
            raise bad("interval.scale.weights", f"has {len(sc.weights)} values, the model has {p} inputs")
        if sc.min > sc.max:
            raise bad("interval.scale.min", f"{sc.min!r} is above interval.scale.max = {sc.max!r}")
    edges = m.input_schema.class_edges_mm
    if edges is not None and any(b <= a for a, b in zip(edges, edges[1:], strict=False)):
        raise bad("input_schema.class_edges_mm", f"{edges} must increase")
