"""What a generated module holds, as numbers and comment text, for both kinds of surrogate: the
per-plane model (:class:`ExportSpec`, class fractions in, :data:`ERROR_CODES`) and the sample-level model
(:class:`SampleExportSpec`, a whole grain size distribution in, :data:`SAMPLE_CODES`), and the comment
block at the top of every generated file (:func:`header_comment`, :func:`sample_header_comment`).
Everything here comes from the model file; nothing is invented. The languages are
:mod:`.fortran`/:mod:`.fortran_sample` and :mod:`.c`/:mod:`.c_sample`, built from :mod:`.emit`."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...grains.descriptors import PSI_EDGES
from ...grains.sample import FRACTION_SUM_TOL as GSD_SUM_TOL
from ...io.hashing import file_sha256
from ...learn import portable  # default_location: looked up at call time, its one home
from ...learn.evaluator import fold_network
from ...learn.features import DEFAULT_FRICTION, FACTORS, FEATURE_SETS, PSI_FRACTION_FEATURES
from ...learn.portable import IN_PACKING, PortableModel, load_model, model_scope
from ...learn.schema import IDENTIFIER
from ..safe_text import comment_text  # its one home, re-exported here

__all__ = [
    "NEGATIVE_TOLERANCE",
    "ERROR_CODES",
    "ExportSpec",
    "export_spec",
    "comment_text",
    "FRICTION_MAX",
    "PERCENTILE_TOL",
    "SAMPLE_CODES",
    "SAMPLE_DESCRIPTORS",
    "SampleExportSpec",
    "is_sample_model",
    "sample_export_spec",
]

#: fractions in [−NEGATIVE_TOLERANCE, 0) are round-off from the host model's mass bookkeeping: taken as 0
NEGATIVE_TOLERANCE = 1e-12

#: (name, value, meaning) of the codes the generated routines return in ``ierr``
ERROR_CODES: tuple[tuple[str, int, str], ...] = (
    ("GRAVELBED_OK", 0, "success"),
    ("GRAVELBED_WARN_OUT_OF_RANGE", 1, "an input lies outside the training range (value returned)"),
    ("GRAVELBED_WARN_CLIPPED", 2, "porosity clipped to [1e-6, 1 - 1e-6] (value returned; may add to 1)"),
    ("GRAVELBED_ERR_NFRAC", -1, "nfrac differs from the number of model classes"),
    ("GRAVELBED_ERR_NONFINITE", -2, "NaN or infinite fraction or location"),
    ("GRAVELBED_ERR_NEGATIVE", -3, "a fraction below -1e-12"),
    ("GRAVELBED_ERR_SUM", -4, "fractions do not sum to 1 within the tolerance"),
)


def _check_identifiers(names: list[str], field: str) -> None:
    for n in names:
        if not (isinstance(n, str) and IDENTIFIER.fullmatch(n)):
            raise ValueError(
                f"model: {field} {comment_text(n)!r} is not an identifier (letters, digits, _); a name "
                "printed into generated code must be one"
            )


@dataclass(frozen=True)
class ExportSpec:
    """Everything the templates print, as numbers (all derived from the model, nothing invented)."""

    features: list[str]
    fractions: list[str]  # mfrac order (the model's fraction_features)
    frac_pos: list[int]  # 0-based feature index of mfrac(j)
    loc_pos: int | None  # 0-based feature index of the location, None if the model takes none
    default_location: float | None
    class_notes: list[str]  # one line per mfrac entry
    A: np.ndarray  # (p, H) folded input weights
    c: np.ndarray  # (H,)
    b_mean: np.ndarray  # (H,) output weights of the ensemble mean (B summed over members / K)
    d_mean: float
    b_member: np.ndarray  # (H,) output weight of hidden unit j in its own member
    d_member: np.ndarray  # (K,)
    hidden: int  # units per member
    lo: np.ndarray  # training range minus Python's tolerance, per feature
    hi: np.ndarray
    sum_tol: float
    interval: tuple[float, float, float] | None  # (level, multiplier q, tau)
    provenance: list[str]
    scope: str = IN_PACKING  # what the interval was measured on (gravelbed.learn.portable.model_scope)

    @property
    def n_members(self) -> int:
        return int(self.d_member.size)

    @property
    def n_hidden_total(self) -> int:
        return int(self.c.size)


def _class_notes(model: PortableModel) -> list[str]:
    schema = model.doc.get("input_schema", {})
    edges = schema.get("class_edges_mm")
    names = model.fraction_features
    if not edges or len(edges) + 1 != len(names):
        return [f"{n}: class as named in the model file (class edges not recorded)" for n in names]
    notes = []
    for j, n in enumerate(names):
        if j == 0:
            rng = f"d < {edges[0]:g} mm"
        elif j == len(names) - 1:
            rng = f"d >= {edges[-1]:g} mm"
        else:
            rng = f"{edges[j - 1]:g} mm <= d < {edges[j]:g} mm"
        notes.append(f"{n}: {rng}")
    return notes


def export_spec(
    model: PortableModel | str | os.PathLike,
    default_location: float | None = None,
) -> ExportSpec:
    """The numbers a generated module holds. ``default_location`` (m) is the location used when the caller
    passes none (default: :func:`gravelbed.learn.portable.default_location`, the middle of the training range,
    i.e. the interior of the training packings)."""
    src_path = None
    if not isinstance(model, PortableModel):
        src_path = Path(model)
        model = load_model(src_path)
    if model.kind == "sample":
        raise ValueError(
            "model: a sample-level model; its numbers are gravelbed.coupling.codegen.sample_export_spec"
        )
    feats = list(model.features)
    fracs = list(model.fraction_features)
    _check_identifiers(feats, "input_schema.features")
    _check_identifiers(fracs, "input_schema.fraction_features")
    if not fracs:
        raise ValueError("model: it has no fraction inputs (input_schema.fraction_features is empty)")
    others = [f for f in feats if f not in fracs]
    if others not in ([], ["location"]):
        raise ValueError(
            f"model: inputs {others} are neither class fractions nor 'location'; the porosity hook of a "
            "morphodynamic model can only supply those"
        )
    loc_pos = feats.index("location") if others else None
    tol = model._range_tol()
    lo = model.train_min - tol
    hi = model.train_max + tol
    if loc_pos is None:
        if default_location is not None:
            raise ValueError("default_location: this model takes no location input; leave it out")
    else:
        lmin, lmax = float(model.train_min[loc_pos]), float(model.train_max[loc_pos])
        if default_location is None:  # the one default of every command (learn.portable)
            default_location = portable.default_location(model)
        elif not (math.isfinite(default_location) and lo[loc_pos] <= default_location <= hi[loc_pos]):
            raise ValueError(
                f"default_location: {default_location!r} m is outside the model's training range of the "
                f"location [{lmin:.6g}, {lmax:.6g}] m"
            )
        default_location = float(default_location)
    A, c, B, d = fold_network(model.x_mean, model.x_scale, model.W1, model.b1, model.W2, model.b2,
                              model.y_mean, model.y_scale)  # fmt: skip
    K, h = model.n_members, model.hidden
    member_of = np.repeat(np.arange(K), h)
    b_member = B[np.arange(K * h), member_of]
    b_mean = model._Bmean[:, 0]
    d_mean = float(model._dmean[0])
    interval = None
    if model.interval:
        iv = model.interval
        interval = (float(iv["level"]), float(iv["multiplier"]), float(iv["tau"]))
    doc = model.doc
    ds = doc.get("dataset") if isinstance(doc.get("dataset"), dict) else {}
    prov = [
        f"model: {comment_text(src_path.name) if src_path else '(in memory)'}"
        + (f", sha256 {file_sha256(src_path)}" if src_path else ""),
        f"trained: {comment_text(doc.get('created', 'unknown'))} with gravelbed "
        f"{comment_text(doc.get('gravelbed_version', 'unknown'))}; "
        f"dataset {comment_text(ds.get('file') or 'unknown')} "
        f"(sha256 {comment_text(ds.get('sha256') or 'unknown')[:16]}...)",
        f"network: {len(feats)} inputs -> {h} logistic -> 1 linear, {K} member(s), ensemble mean",
    ]
    return ExportSpec(
        features=feats,
        fractions=fracs,
        frac_pos=[feats.index(f) for f in fracs],
        loc_pos=loc_pos,
        default_location=default_location,
        class_notes=_class_notes(model),
        A=A,
        c=c,
        b_mean=b_mean,
        d_mean=d_mean,
        b_member=b_member,
        d_member=d,
        hidden=h,
        lo=lo,
        hi=hi,
        sum_tol=float(model.fraction_sum_tolerance),
        interval=interval,
        provenance=prov,
        scope=model_scope(model),
    )


def header_comment(spec: ExportSpec, comment: str) -> list[str]:
    c = comment
    nf = len(spec.fractions)
    lines = [
        f"{c} Generated by `gravelbed export` from a trained porosity surrogate. Do not edit: regenerate.",
        *[f"{c} {p}" for p in spec.provenance],
        f"{c}",
        f"{c} Inputs, in this order (mfrac(1..{nf}) in Fortran, mfrac[0..{nf - 1}] in C):",
        *[f"{c}   {j + 1}. {note}" for j, note in enumerate(spec.class_notes)],
        f"{c} Fractions are shares of the solid (area fractions of a section in training; for a",
        f"{c} well-mixed layer equal to solid volume fractions by Delesse's principle, i.e. mass",
        f"{c} fractions for one grain density).",
        f"{c} They must be >= 0 (values down to -{NEGATIVE_TOLERANCE:g} are taken as 0) and sum to 1 within"
        f" +-{spec.sum_tol:g}.",
    ]
    if spec.loc_pos is not None:
        lines += [
            f"{c} The model also takes the plane location l (m, the paper's l: coordinate of the section",
            f"{c} in the training packings). Default when not passed: {spec.default_location!r} m (set",
            f"{c} at export; gravelbed's default is the middle of the training range, the interior).",
        ]
    lo, hi = spec.lo, spec.hi
    lines.append(f"{c} Training range (inputs outside give the warning code 1, the value is still returned):")
    lines += [f"{c}   {f}: [{lo[i]:.9g}, {hi[i]:.9g}]" for i, f in enumerate(spec.features)]
    if spec.interval:
        lv, q, tau = spec.interval
        lines.append(
            f"{c} Interval: half-width q*(ensemble std + tau), q = {q:.9g}, tau = {tau:.9g},"
            f" calibrated to the {lv:g} level ({spec.scope})."
        )
        if spec.scope == IN_PACKING:
            lines.append(
                f"{c} In-packing: the interval and the model's scores were measured on planes of the packings"
                " it was trained on, not on new beds."
            )
    lines.append(f"{c} Error codes (ierr):")
    lines += [f"{c}   {v:>3d} {name}: {msg}" for name, v, msg in ERROR_CODES]
    lines.append(f"{c} Do not compile with -ffast-math (the NaN checks would be optimised away).")
    return lines


def _load(model: PortableModel | str | os.PathLike) -> tuple[PortableModel, Path | None]:
    if isinstance(model, PortableModel):
        return model, None
    return load_model(Path(model)), Path(model)


def _sample(model, default_location: float | None):
    """(model, source path) when ``model`` is a sample-level (v2) model, else None."""
    m, path = _load(model)
    if not is_sample_model(m):
        return None
    if default_location is not None:
        raise ValueError("default_location: a sample-level model takes no location input; leave it out")
    return m, path


# ------------------------------------------------------------------------------------ sample-level


#: the descriptor ("percentiles") inputs in the order the generated code computes them, then the ½-φ
#: fractions, then the two packing factors: every input a sample-level model may take
SAMPLE_DESCRIPTORS: list[str] = (
    [f for f in FEATURE_SETS["percentiles"] if f not in FACTORS] + PSI_FRACTION_FEATURES + FACTORS
)
#: what each one is (printed in the generated header)
_MEANING = {
    "psi_d10": "log2(D10 / D50)",
    "psi_d16": "log2(D16 / D50)",
    "psi_d84": "log2(D84 / D50)",
    "psi_d90": "log2(D90 / D50)",
    "fw_sorting_phi": "Folk & Ward inclusive sorting (phi units)",
    "fw_skewness": "Folk & Ward inclusive skewness (positive: fine-skewed)",
    "fines_lt_d50_10": "mass fraction finer than D50 / 10",
    "friction": "grain friction coefficient (argument friction)",
    "vibrated": "packing protocol: 0 poured, 1 poured then vibrated (argument vibrated)",
}
_PSI_CLASSES = (
    [f"log2(D/D50) < {PSI_EDGES[0]:g}"]
    + [f"{a:g} <= log2(D/D50) < {b:g}" for a, b in zip(PSI_EDGES[:-1], PSI_EDGES[1:], strict=True)]
    + [f"log2(D/D50) >= {PSI_EDGES[-1]:g}"]
)
_MEANING.update(
    {n: f"mass fraction with {c}" for n, c in zip(PSI_FRACTION_FEATURES, _PSI_CLASSES, strict=True)}
)

#: percentiles the code evaluates (p % finer), ascending; GrainSizeSample.percentile takes q = p / 100
_PCT = (5, 10, 16, 25, 50, 75, 84, 90, 95)
#: GrainSizeSample.percentile: the first class edge whose % finer reaches q − this
PERCENTILE_TOL = 1e-12
#: gravelbed.learn.features.feature_row: friction must lie in [0, FRICTION_MAX]
FRICTION_MAX = 10.0
#: fractions in [−NEG_TOL, 0) are the host model's round-off: taken as 0 (as in the per-plane export)
_NEG_TOL = 1e-12

#: (name, value, meaning) of the codes of a sample-level module
SAMPLE_CODES: tuple[tuple[str, int, str], ...] = (
    ("GRAVELBED_OK", 0, "success, inside the applicability domain"),
    ("GRAVELBED_WARN_OUT_OF_RANGE", 1, "an input outside the training range of the domain (value returned)"),
    ("GRAVELBED_WARN_CLIPPED", 2, "porosity clipped to [1e-6, 1 - 1e-6] (value returned; bits add up)"),
    (
        "GRAVELBED_WARN_FAR",
        4,
        "farther than the domain threshold from every training GSD (value "
        "returned, interval widened by distance / threshold)",
    ),
    ("GRAVELBED_ERR_NFRAC", -1, "nclass < 1, or nfeat is not GRAVELBED_NFEAT (C: also a NULL pointer)"),
    ("GRAVELBED_ERR_NONFINITE", -2, "a NaN or infinite edge, fraction, friction or input"),
    ("GRAVELBED_ERR_NEGATIVE", -3, "a fraction below -1e-12 (values down to -1e-12 are taken as 0)"),
    ("GRAVELBED_ERR_SUM", -4, "fractions do not sum to 1 within the tolerance"),
    ("GRAVELBED_ERR_EDGES", -5, "class edges not all > 0 and strictly increasing"),
    ("GRAVELBED_ERR_FACTOR", -6, "friction outside [0, 10] or vibrated not 0 or 1"),
)


def is_sample_model(model: PortableModel) -> bool:
    """True for a sample-level (v2) model file (``kind: "sample"``)."""
    return model.kind == "sample"


@dataclass(frozen=True)
class SampleExportSpec:
    """Everything the sample-level templates print, as numbers (all from the model)."""

    features: list[str]  # the model's inputs (each one of SAMPLE_DESCRIPTORS)
    source: list[int]  # 0-based index into SAMPLE_DESCRIPTORS of every model input
    frac_pos: list[int]  # 0-based input index of the model's fraction features (descriptor entry checks)
    sum_tol: float  # the model's fraction_sum_tolerance (descriptor entry)
    A: np.ndarray  # (p, K·h) folded input weights
    c: np.ndarray  # (K·h,)
    b_member: np.ndarray  # (K·h,) output weight of hidden unit j in its own member
    d_member: np.ndarray  # (K,)
    hidden: int
    lo: np.ndarray  # domain range minus Python's tolerance, per input (what the code compares with)
    hi: np.ndarray
    range_min: np.ndarray  # the domain range itself (printed)
    range_max: np.ndarray
    mean: np.ndarray  # domain standardisation
    scale: np.ndarray
    points: np.ndarray  # (npts, p) standardised training points
    threshold: float
    quantile: float
    interval: tuple[float, float, float]  # (level, q, tau)
    interval_method: str
    provenance: list[str]
    # the interval's error-scale model (intercept, weights on the raw inputs, min, max of the log-scale):
    # sigma = exp(clip(intercept + weights . x, min, max)) instead of the ensemble std; None: the std
    interval_scale: tuple[float, np.ndarray, float, float] | None = None

    @property
    def n_members(self) -> int:
        return int(self.d_member.size)

    @property
    def n_hidden_total(self) -> int:
        return int(self.c.size)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])


def sample_export_spec(model: PortableModel, src_path: Path | None = None) -> SampleExportSpec:
    """The numbers a generated sample-level module holds; raises ValueError for a model that cannot be
    exported (an input the code does not compute, no domain, no interval)."""
    feats = list(model.features)
    unknown = [f for f in feats if f not in SAMPLE_DESCRIPTORS]
    if unknown:
        raise ValueError(
            f"model: inputs {[comment_text(f) for f in unknown]} are not descriptors the generated code "
            f"computes from a grain size distribution ({SAMPLE_DESCRIPTORS})"
        )
    if model.domain is None:
        raise ValueError("model: a sample-level model needs its applicability domain (the 'domain' section)")
    if not model.interval:
        raise ValueError(
            "model: a sample-level export returns an interval, and this model carries none "
            "(train it with cv > 0)"
        )
    dom = model.domain
    tol = 1e-9 + 1e-9 * np.abs(dom.hi - dom.lo)  # ApplicabilityDomain.check
    A, c, B, d = fold_network(model.x_mean, model.x_scale, model.W1, model.b1, model.W2, model.b2,
                              model.y_mean, model.y_scale)  # fmt: skip
    K, h = model.n_members, model.hidden
    iv = model.interval
    doc = model.doc
    ds = doc.get("dataset") if isinstance(doc.get("dataset"), dict) else {}
    card = doc.get("model_card") if isinstance(doc.get("model_card"), dict) else {}
    prov = [
        f"model: {comment_text(src_path.name) if src_path else '(in memory)'}"
        + (f", sha256 {file_sha256(src_path)}" if src_path else ""),
        "sample-level (v2) surrogate: bulk porosity of a packing from its grain size distribution",
        f"trained: {comment_text(card.get('created') or doc.get('created') or 'unknown')} with gravelbed "
        f"{comment_text(doc.get('gravelbed_version', 'unknown'))}; "
        f"campaign {comment_text(ds.get('file') or 'unknown')} "
        f"(sha256 {comment_text(ds.get('sha256') or 'unknown')[:16]}...)",
        f"network: {len(feats)} inputs -> {h} logistic -> 1 linear, {K} member(s), ensemble mean",
    ]
    return SampleExportSpec(
        features=feats,
        source=[SAMPLE_DESCRIPTORS.index(f) for f in feats],
        frac_pos=[feats.index(f) for f in model.fraction_features],
        sum_tol=float(model.fraction_sum_tolerance),
        A=A,
        c=c,
        b_member=B[np.arange(K * h), np.repeat(np.arange(K), h)],
        d_member=d,
        hidden=h,
        lo=dom.lo - tol,
        hi=dom.hi + tol,
        range_min=dom.lo,
        range_max=dom.hi,
        mean=dom.mean,
        scale=dom.scale,
        points=np.asarray(dom.points, dtype=np.float64).reshape(-1, len(feats)),
        threshold=float(dom.threshold),
        quantile=float(dom.quantile),
        interval=(float(iv["level"]), float(iv["multiplier"]), float(iv["tau"])),
        interval_method=comment_text(iv.get("method", "split-conformal")),
        provenance=prov,
        interval_scale=None
        if iv.get("scale") is None
        else (
            float(iv["scale"]["intercept"]),
            np.asarray(iv["scale"]["weights"], dtype=np.float64),
            float(iv["scale"]["min"]),
            float(iv["scale"]["max"]),
        ),
    )


def sample_header_comment(s: SampleExportSpec, c: str) -> list[str]:
    lv, q, tau = s.interval
    lines = [
        f"{c} Generated by `gravelbed export` from a trained porosity surrogate. Do not edit: regenerate.",
        *[f"{c} {p}" for p in s.provenance],
        f"{c}",
        f"{c} Input: the host model's sediment classes - nclass classes, edges_mm(nclass + 1) in mm,",
        f"{c} strictly increasing, class j = [edges_mm(j), edges_mm(j + 1)), and mass fractions",
        f"{c} mfrac(nclass) (>= 0; values down to -{_NEG_TOL:g} are taken as 0; summing to 1 within"
        f" +-{GSD_SUM_TOL:g}, then normalised) -",
        f"{c} plus friction (default {DEFAULT_FRICTION:g}) and vibrated (0 poured, the default; 1 vibrated).",
        f"{c} The descriptors are computed as gravelbed.grainsize.GrainSizeSample.from_class_fractions does:",
        f"{c} percentiles log-linear between class edges, % finer interpolated linearly in log D.",
        f"{c} Model inputs (GRAVELBED_NFEAT = {len(s.features)}), in this order (x(1..) in Fortran, x[0..]"
        " in C):",
        *[f"{c}   {i + 1}. {comment_text(f)}: {_MEANING[f]}" for i, f in enumerate(s.features)],
    ]
    if s.frac_pos:
        lines.append(
            f"{c} Given directly, the fractions among them must be >= 0 and sum to 1 within +-{s.sum_tol:g}."
        )
    lines += [
        f"{c} Applicability domain: inputs standardised by the training mean and scale; inside when every",
        f"{c} input lies in the training range (else warning 1) and the Euclidean distance to the nearest of",
        f"{c} the {s.n_points} training points is <= {s.threshold:.9g} (the {s.quantile:g} quantile of the"
        " training points'",
        f"{c} distances to other GSDs; else warning 4). Training range (compared with a tolerance of",
        f"{c} 1e-9 + 1e-9 * (max - min), as in Python):",
        *[
            f"{c}   {comment_text(f)}: [{s.range_min[i]:.9g}, {s.range_max[i]:.9g}]"
            for i, f in enumerate(s.features)
        ],
        f"{c} Interval: [max(0, p - w), min(1, p + w)], w = q*(sigma + tau)*max(1,",
        f"{c} distance/threshold), q = {q:.9g}, tau = {tau:.9g}, calibrated to the {lv:g} level on GSDs",
        f"{c} held out of training ({s.interval_method});",
        f"{c} sigma = "
        + (
            "exp(min(max(S0 + sum_i S_W(i) x(i), S_MIN), S_MAX)), the fitted error scale"
            " (exp(S_MAX), the largest training scale, outside the domain);"
            if s.interval_scale is not None
            else "the ensemble std (members' spread);"
        ),
        f"{c} outside the domain the widening is a heuristic, not a coverage guarantee.",
        f"{c} Status codes (ierr; warning bits add up, e.g. 5 = out of range and far):",
        *[f"{c}   {v:>3d} {name}: {msg}" for name, v, msg in SAMPLE_CODES],
        f"{c} Errors check in this order: count, non-finite, edges, negative, sum, friction/vibrated.",
        f"{c} Do not compile with -ffast-math (the NaN checks would be optimised away).",
    ]
    return lines
