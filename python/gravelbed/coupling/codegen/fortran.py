"""Dependency-free Fortran 2008 and C99 source generated from a trained surrogate model.

``gravelbed export --format fortran MODEL.json -o gravelbed_porosity.f90`` (or ``--format c`` for
``gravelbed_porosity.h`` + ``.c``) writes a module that reproduces :meth:`PortableModel.predict
<gravelbed.surrogate.PortableModel.predict>` — input standardisation, the ensemble mean, the physical
guard — and, when the model carries one, the calibrated interval half-width of
:meth:`PortableModel.predict_details <gravelbed.surrogate.PortableModel.predict_details>`, so that a
morphodynamic model can call the surrogate from its porosity hook (Delft3D ``getporosity``, SCHISM
``sed_comp_poro_noncoh``, CROCO/MUSTANG ``MUSTANGV2_comp_poro_mixsed``; see docs/coupling.md).

The weights are the folded network of :func:`gravelbed.surrogate.fold_network` (y = tanh(x·A + c)·B + d,
the form ``PortableModel`` evaluates), printed with 17 significant digits, which round-trips every IEEE
double exactly, so the generated code and Python differ by summation order and ``tanh`` rounding only.

API of the generated code (identical in both languages; the C header also declares the ``bind(c)``
entries of the Fortran module):

* ``gravelbed_porosity(nfrac, mfrac, poros, ierr [, location])`` (Fortran) — the argument order and
  intents of Delft3D's ``getporosity(this, mfrac, poros)`` plus the count and an error code.
  ``mfrac`` holds the model's class fractions in its ``fraction_features`` order (listed, with the
  class edges, in the generated file's header). ``location`` (m) exists only when the model takes the
  paper's plane location; when omitted it is ``GRAVELBED_DEFAULT_LOCATION``:
  :func:`gravelbed.surrogate.default_location` (the middle of the training range, the default of every
  command) unless ``export --default-location`` set another value inside it.
* ``ierr = gravelbed_porosity_c(nfrac, mfrac, &poros)`` (C / ``bind(c)``), ``gravelbed_porosity_at_c``
  with the location, and ``gravelbed_porosity_interval[_at]_c`` with the half-width.
* ``ierr``: 0 ok; ≥ 1 a warning bit set, the value is still returned (1: an input outside the training
  range, 2: the porosity was clipped to [1e-6, 1 − 1e-6]); < 0 an error and ``poros`` is a quiet NaN
  (−1 nfrac mismatch, −2 NaN/inf input, −3 a fraction below −1e-12, −4 fractions not summing to 1 within
  the model's tolerance, the same ±1e-3 check as Python's).

A sample-level model (``kind: "sample"``, issue 12's v2; the default of ``gravelbed export``) has inputs
computed from a whole grain size distribution, not class fractions: :mod:`gravelbed.codegen_sample`
writes its module (entries taking the host model's class edges and fractions, the applicability domain
embedded, a warning bit 4 outside it); :func:`fortran_source`, :func:`c_sources` and the writers below
dispatch to it on the model's ``kind``.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ... import surrogate as _surrogate  # default_location: looked up at call time, its one home
from ...io.atomic import atomic_write_many, atomic_write_text
from ...io.hashing import file_sha256
from ...learn.schema import IDENTIFIER
from ...surrogate import _PORE_EPS, IN_PACKING, PortableModel, fold_network, load_model, model_scope

__all__ = [
    "NEGATIVE_TOLERANCE",
    "ERROR_CODES",
    "ExportSpec",
    "export_spec",
    "fortran_source",
    "c_sources",
    "write_fortran",
    "write_c",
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


# what a string from the model file (or a file name) may keep when it is printed into a comment of the
# generated source: letters and digits of any script and a few ASCII signs; no '*' (C's "*/" ends a
# comment), no backslash (line splicing), no quote, no '?' (trigraphs), no line break or other control
# character (a newline ends a Fortran comment)
_COMMENT_UNSAFE = re.compile(r"[^\w .,:;+=()\[\]<>@#%~^&|{}$-]")
_MAX_COMMENT = 120


def comment_text(value: object) -> str:
    """``value`` as text that cannot leave a C or Fortran comment: every character outside the safe set
    becomes '_', and the text is cut at 120 characters."""
    text = _COMMENT_UNSAFE.sub("_", str(value))
    return text if len(text) <= _MAX_COMMENT else text[: _MAX_COMMENT - 3] + "..."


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
    scope: str = IN_PACKING  # what the interval was measured on (gravelbed.surrogate.model_scope)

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
    passes none (default: :func:`gravelbed.surrogate.default_location`, the middle of the training range,
    i.e. the interior of the training packings)."""
    src_path = None
    if not isinstance(model, PortableModel):
        src_path = Path(model)
        model = load_model(src_path)
    if model.kind == "sample":
        raise ValueError(
            "model: a sample-level model; its numbers are gravelbed.codegen_sample.sample_export_spec"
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
        if default_location is None:  # the one default of every command (gravelbed.surrogate)
            default_location = _surrogate.default_location(model)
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


# ------------------------------------------------------------------------------------------ Fortran


#: longest line of free-form Fortran (F2008 3.3.2.1)
_F_LINE = 132


def _f(v: float) -> str:
    """A double as a Fortran literal with 17 significant digits (exact round trip)."""
    return f"{float(v):.16e}_dp"


def _f_array(name: str, values, per_line: int = 3, chunk: int = 240) -> list[str]:
    """``real(dp), parameter :: name(n) = [...]`` within F2008's 255 continuation lines per statement
    (long arrays are split into ``name_pK`` parts and concatenated)."""
    vals = [_f(v) for v in np.asarray(values, dtype=np.float64).ravel(order="F")]
    n = len(vals)

    def stmt(nm: str, vs: list[str]) -> list[str]:
        rows = [", ".join(vs[i : i + per_line]) for i in range(0, len(vs), per_line)]
        body = [f"    {r}, &" for r in rows[:-1]] + [f"    {rows[-1]}]"]
        return [f"  real(dp), parameter :: {nm}({len(vs)}) = [ &", *body]

    if n <= chunk:
        return stmt(name, vals)
    parts = [vals[i : i + chunk] for i in range(0, n, chunk)]
    out: list[str] = []
    names = []
    for k, p in enumerate(parts, start=1):
        names.append(f"{name}_p{k}")
        out += stmt(names[-1], p)
    line = f"  real(dp), parameter :: {name}({n}) = [{', '.join(names)}]"
    if len(line) <= _F_LINE:
        out.append(line)
        return out
    rows = [", ".join(names[i : i + per_line * 2]) for i in range(0, len(names), per_line * 2)]
    out.append(f"  real(dp), parameter :: {name}({n}) = [ &")
    out += [f"    {r}, &" for r in rows[:-1]] + [f"    {rows[-1]}]"]
    return out


def _header_lines(spec: ExportSpec, comment: str) -> list[str]:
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
    from .fortran_sample import is_sample_model

    m, path = _load(model)
    if not is_sample_model(m):
        return None
    if default_location is not None:
        raise ValueError("default_location: a sample-level model takes no location input; leave it out")
    return m, path


def fortran_source(model, default_location: float | None = None) -> str:
    """Fortran 2008 module ``gravelbed_porosity_mod`` for ``model`` (a path or a PortableModel); a
    sample-level model gets the API of :mod:`gravelbed.codegen_sample`."""
    sample = _sample(model, default_location)
    if sample is not None:
        from .fortran_sample import sample_fortran_source

        return sample_fortran_source(*sample)
    s = spec = export_spec(model, default_location)
    has_loc = s.loc_pos is not None
    p, H, K = len(s.features), s.n_hidden_total, s.n_members
    nf = len(s.fractions)
    L: list[str] = [
        "! gravelbed_porosity.f90 - Fortran 2008, no dependencies (ISO_C_BINDING, IEEE_ARITHMETIC).",
        *_header_lines(spec, "!"),
    ]
    L += [
        "module gravelbed_porosity_mod",
        "  use, intrinsic :: iso_c_binding, only: c_double, c_int",
        "  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite, ieee_value, ieee_quiet_nan",
        "  implicit none",
        "  private",
        "  public :: gravelbed_porosity, gravelbed_porosity_c",
    ]
    if has_loc:
        L.append("  public :: gravelbed_porosity_at_c")
    if s.interval:
        L.append("  public :: gravelbed_porosity_interval, gravelbed_porosity_interval_c")
        if has_loc:
            L.append("  public :: gravelbed_porosity_interval_at_c")
    L += [
        "",
        "  integer, parameter, public :: dp = c_double",
        f"  integer, parameter, public :: GRAVELBED_NFRAC = {nf}",
        f"  logical, parameter, public :: GRAVELBED_HAS_LOCATION = .{'true' if has_loc else 'false'}.",
        f"  logical, parameter, public :: GRAVELBED_HAS_INTERVAL = .{'true' if s.interval else 'false'}.",
    ]
    if has_loc:
        L.append(f"  real(dp), parameter, public :: GRAVELBED_DEFAULT_LOCATION = {_f(s.default_location)}")
    if s.interval:
        L.append(f"  real(dp), parameter, public :: GRAVELBED_INTERVAL_LEVEL = {_f(s.interval[0])}")
    L.append(f"  real(dp), parameter, public :: GRAVELBED_FRACTION_SUM_TOL = {_f(s.sum_tol)}")
    L += [f"  integer, parameter, public :: {name} = {v}" for name, v, _ in ERROR_CODES]
    L += [
        "",
        f"  integer, parameter :: NFEAT = {p}, NHID = {H}, NMEM = {K}, NH = {s.hidden}",
        "  integer, parameter :: FRAC_POS(GRAVELBED_NFRAC) = ["
        + ", ".join(str(i + 1) for i in s.frac_pos)
        + "]",
    ]
    if has_loc:
        L.append(f"  integer, parameter :: LOC_POS = {s.loc_pos + 1}")
    L += [
        f"  real(dp), parameter :: NEG_TOL = {_f(NEGATIVE_TOLERANCE)}",
        f"  real(dp), parameter :: PORE_EPS = {_f(_PORE_EPS)}",
    ]
    L += _f_array("A_FLAT", s.A)
    L.append("  real(dp), parameter :: A(NFEAT, NHID) = reshape(A_FLAT, [NFEAT, NHID])")
    L += _f_array("C_HID", s.c)
    L += _f_array("B_MEAN", s.b_mean)
    L.append(f"  real(dp), parameter :: D_MEAN = {_f(s.d_mean)}")
    L += _f_array("X_LO", s.lo)
    L += _f_array("X_HI", s.hi)
    if s.interval:
        L += _f_array("B_MEMBER", s.b_member)
        L += _f_array("D_MEMBER", s.d_member)
        L.append(f"  real(dp), parameter :: Q_INTERVAL = {_f(s.interval[1])}, TAU = {_f(s.interval[2])}")
    loc_arg = ", location" if has_loc else ""
    L += [
        "",
        "contains",
        "",
        "  ! Check the inputs, assemble the input vector x, set ierr (< 0: error, 1: out of range).",
        f"  pure subroutine assemble(nfrac, mfrac{', loc' if has_loc else ''}, x, ierr)",
        "    integer, intent(in) :: nfrac",
        "    real(dp), intent(in) :: mfrac(:)",
    ]
    if has_loc:
        L.append("    real(dp), intent(in) :: loc")
    L += [
        "    real(dp), intent(out) :: x(NFEAT)",
        "    integer, intent(out) :: ierr",
        "    integer :: j",
        "    real(dp) :: total",
        "    x = 0.0_dp",
        "    if (nfrac /= GRAVELBED_NFRAC .or. size(mfrac) < GRAVELBED_NFRAC) then",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    if (.not. all(ieee_is_finite(mfrac(1:GRAVELBED_NFRAC)))) then",
        "      ierr = GRAVELBED_ERR_NONFINITE",
        "      return",
        "    end if",
    ]
    if has_loc:
        L += [
            "    if (.not. ieee_is_finite(loc)) then",
            "      ierr = GRAVELBED_ERR_NONFINITE",
            "      return",
            "    end if",
        ]
    L += [
        "    if (any(mfrac(1:GRAVELBED_NFRAC) < -NEG_TOL)) then",
        "      ierr = GRAVELBED_ERR_NEGATIVE",
        "      return",
        "    end if",
        "    total = 0.0_dp",
        "    do j = 1, GRAVELBED_NFRAC",
        "      total = total + mfrac(j)",
        "    end do",
        "    if (total > 1.0_dp + GRAVELBED_FRACTION_SUM_TOL .or. &",
        "        total < 1.0_dp - GRAVELBED_FRACTION_SUM_TOL) then",
        "      ierr = GRAVELBED_ERR_SUM",
        "      return",
        "    end if",
        "    do j = 1, GRAVELBED_NFRAC",
        "      x(FRAC_POS(j)) = max(mfrac(j), 0.0_dp)",
        "    end do",
    ]
    if has_loc:
        L.append("    x(LOC_POS) = loc")
    L += [
        "    ierr = GRAVELBED_OK",
        "    if (any(x < X_LO) .or. any(x > X_HI)) ierr = GRAVELBED_WARN_OUT_OF_RANGE",
        "  end subroutine assemble",
        "",
        "  ! Hidden layer of all members at once: th(j) = tanh(sum_i x(i) A(i,j) + c(j)) (folded logistic).",
        "  pure subroutine hidden(x, th)",
        "    real(dp), intent(in) :: x(NFEAT)",
        "    real(dp), intent(out) :: th(NHID)",
        "    integer :: i, j",
        "    real(dp) :: t",
        "    do j = 1, NHID",
        "      t = 0.0_dp",
        "      do i = 1, NFEAT",
        "        t = t + x(i) * A(i, j)",
        "      end do",
        "      th(j) = tanh(t + C_HID(j))",
        "    end do",
        "  end subroutine hidden",
        "",
        "  ! Physical guard: clip into [PORE_EPS, 1 - PORE_EPS] and add the warning bit.",
        "  pure subroutine clip(poros, ierr)",
        "    real(dp), intent(inout) :: poros",
        "    integer, intent(inout) :: ierr",
        "    if (poros < PORE_EPS .or. poros > 1.0_dp - PORE_EPS) then",
        "      poros = min(max(poros, PORE_EPS), 1.0_dp - PORE_EPS)",
        "      ierr = ierr + GRAVELBED_WARN_CLIPPED",
        "    end if",
        "  end subroutine clip",
        "",
        "  !> Porosity (ensemble mean) of a layer with class fractions mfrac(nfrac); the shape of Delft3D's",
        "  !> getporosity(this, mfrac, poros) with the count first and an error code last.",
    ]
    if has_loc:
        L.append(
            "  !> location (m, optional): the model's plane location; default GRAVELBED_DEFAULT_LOCATION."
        )
    L += [
        f"  subroutine gravelbed_porosity(nfrac, mfrac, poros, ierr{loc_arg})",
        "    integer, intent(in) :: nfrac",
        "    real(dp), intent(in) :: mfrac(nfrac)",
        "    real(dp), intent(out) :: poros",
        "    integer, intent(out) :: ierr",
    ]
    if has_loc:
        L += [
            "    real(dp), intent(in), optional :: location",
            "    real(dp) :: loc",
        ]
    L += [
        "    real(dp) :: x(NFEAT), th(NHID), s",
        "    integer :: j",
    ]
    if has_loc:
        L += ["    loc = GRAVELBED_DEFAULT_LOCATION", "    if (present(location)) loc = location"]
    L += [
        f"    call assemble(nfrac, mfrac{', loc' if has_loc else ''}, x, ierr)",
        "    if (ierr < 0) then",
        "      poros = ieee_value(poros, ieee_quiet_nan)",
        "      return",
        "    end if",
        "    call hidden(x, th)",
        "    s = 0.0_dp",
        "    do j = 1, NHID",
        "      s = s + th(j) * B_MEAN(j)",
        "    end do",
        "    poros = s + D_MEAN",
        "    call clip(poros, ierr)",
        "  end subroutine gravelbed_porosity",
    ]
    if s.interval:
        L += [
            "",
            "  !> Ensemble mean porosity and the calibrated interval half-width q*(std + tau) at level",
            "  !> GRAVELBED_INTERVAL_LEVEL; interval [max(0, poros - halfwidth), min(1, poros + halfwidth)].",
            f"  subroutine gravelbed_porosity_interval(nfrac, mfrac, poros, halfwidth, ierr{loc_arg})",
            "    integer, intent(in) :: nfrac",
            "    real(dp), intent(in) :: mfrac(nfrac)",
            "    real(dp), intent(out) :: poros, halfwidth",
            "    integer, intent(out) :: ierr",
        ]
        if has_loc:
            L += ["    real(dp), intent(in), optional :: location", "    real(dp) :: loc"]
        L += [
            "    real(dp) :: x(NFEAT), th(NHID), pm(NMEM), s, var",
            "    integer :: j, k",
        ]
        if has_loc:
            L += ["    loc = GRAVELBED_DEFAULT_LOCATION", "    if (present(location)) loc = location"]
        L += [
            f"    call assemble(nfrac, mfrac{', loc' if has_loc else ''}, x, ierr)",
            "    if (ierr < 0) then",
            "      poros = ieee_value(poros, ieee_quiet_nan)",
            "      halfwidth = poros",
            "      return",
            "    end if",
            "    call hidden(x, th)",
            "    do k = 1, NMEM",
            "      s = 0.0_dp",
            "      do j = (k - 1) * NH + 1, k * NH",
            "        s = s + th(j) * B_MEMBER(j)",
            "      end do",
            "      pm(k) = s + D_MEMBER(k)",
            "    end do",
            "    s = 0.0_dp",
            "    do k = 1, NMEM",
            "      s = s + pm(k)",
            "    end do",
            "    poros = s / NMEM",
            "    var = 0.0_dp",
            "    do k = 1, NMEM",
            "      var = var + (pm(k) - poros)**2",
            "    end do",
            "    halfwidth = Q_INTERVAL * (sqrt(var / NMEM) + TAU)",
            "    call clip(poros, ierr)",
            "  end subroutine gravelbed_porosity_interval",
        ]
    # C entries
    L += [
        "",
        "  !> C entry: ierr = gravelbed_porosity_c(nfrac, mfrac, &poros)"
        + (" (default location)" if has_loc else ""),
        "  integer(c_int) function gravelbed_porosity_c(nfrac, mfrac, poros) &",
        '      bind(c, name="gravelbed_porosity_c") result(ierr)',
        "    integer(c_int), value, intent(in) :: nfrac",
        "    real(c_double), intent(in) :: mfrac(*)",
        "    real(c_double), intent(out) :: poros",
        "    integer :: e",
        "    if (nfrac /= GRAVELBED_NFRAC) then",
        "      poros = ieee_value(poros, ieee_quiet_nan)",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    call gravelbed_porosity(GRAVELBED_NFRAC, mfrac(1:GRAVELBED_NFRAC), poros, e)",
        "    ierr = int(e, c_int)",
        "  end function gravelbed_porosity_c",
    ]
    if has_loc:
        L += [
            "",
            "  !> C entry with the location (m):",
            "  !> ierr = gravelbed_porosity_at_c(nfrac, mfrac, location, &poros)",
            "  integer(c_int) function gravelbed_porosity_at_c(nfrac, mfrac, location, poros) &",
            '      bind(c, name="gravelbed_porosity_at_c") result(ierr)',
            "    integer(c_int), value, intent(in) :: nfrac",
            "    real(c_double), intent(in) :: mfrac(*)",
            "    real(c_double), value, intent(in) :: location",
            "    real(c_double), intent(out) :: poros",
            "    integer :: e",
            "    if (nfrac /= GRAVELBED_NFRAC) then",
            "      poros = ieee_value(poros, ieee_quiet_nan)",
            "      ierr = GRAVELBED_ERR_NFRAC",
            "      return",
            "    end if",
            "    call gravelbed_porosity(GRAVELBED_NFRAC, mfrac(1:GRAVELBED_NFRAC), poros, e, location)",
            "    ierr = int(e, c_int)",
            "  end function gravelbed_porosity_at_c",
        ]
    if s.interval:
        for at in [False, True] if has_loc else [False]:
            nm = "gravelbed_porosity_interval_at_c" if at else "gravelbed_porosity_interval_c"
            args = "nfrac, mfrac, location, poros, halfwidth" if at else "nfrac, mfrac, poros, halfwidth"
            c_args = args.replace("poros", "&poros").replace("halfwidth", "&halfwidth")
            L += [
                "",
                f"  !> C entry: ierr = {nm}({c_args})",
                f"  integer(c_int) function {nm}({args}) &",
                f'      bind(c, name="{nm}") result(ierr)',
                "    integer(c_int), value, intent(in) :: nfrac",
                "    real(c_double), intent(in) :: mfrac(*)",
            ]
            if at:
                L.append("    real(c_double), value, intent(in) :: location")
            L += [
                "    real(c_double), intent(out) :: poros, halfwidth",
                "    integer :: e",
                "    if (nfrac /= GRAVELBED_NFRAC) then",
                "      poros = ieee_value(poros, ieee_quiet_nan)",
                "      halfwidth = poros",
                "      ierr = GRAVELBED_ERR_NFRAC",
                "      return",
                "    end if",
                "    call gravelbed_porosity_interval(GRAVELBED_NFRAC, mfrac(1:GRAVELBED_NFRAC), poros, "
                f"halfwidth, e{', location' if at else ''})",
                "    ierr = int(e, c_int)",
                f"  end function {nm}",
            ]
    L += ["", "end module gravelbed_porosity_mod", ""]
    return "\n".join(L)


# ------------------------------------------------------------------------------------------------ C


def _c(v: float) -> str:
    return f"{float(v):.16e}"


def _c_array(decl: str, values, per_line: int = 3) -> list[str]:
    vals = [_c(v) for v in np.asarray(values, dtype=np.float64).ravel()]
    rows = [", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line)]
    return [f"{decl} = {{", *[f"    {r}," for r in rows], "};"]


def _c_prototypes(s: ExportSpec) -> list[str]:
    has_loc = s.loc_pos is not None
    out = ["int gravelbed_porosity_c(int nfrac, const double *mfrac, double *poros);"]
    if has_loc:
        out.append(
            "int gravelbed_porosity_at_c(int nfrac, const double *mfrac, double location, double *poros);"
        )
    if s.interval:
        out.append(
            "int gravelbed_porosity_interval_c(int nfrac, const double *mfrac, double *poros,\n"
            "                                  double *halfwidth);"
        )
        if has_loc:
            out.append(
                "int gravelbed_porosity_interval_at_c(int nfrac, const double *mfrac, double location,\n"
                "                                     double *poros, double *halfwidth);"
            )
    return out


def c_sources(model, header_name: str = "gravelbed_porosity.h", default_location: float | None = None):
    """(header, source) text of the C99 implementation for ``model`` (a path or a PortableModel); a
    sample-level model gets the API of :mod:`gravelbed.codegen_sample`."""
    if not header_name.isprintable() or any(ch in header_name for ch in '"\\*?/'):
        raise ValueError(
            f"output: header name {comment_text(header_name)!r} is printed into an #include and a comment; "
            "it may not hold a quote, backslash, '*', '?', '/' or a control character"
        )
    sample = _sample(model, default_location)
    if sample is not None:
        from .fortran_sample import sample_c_sources

        return sample_c_sources(sample[0], header_name, sample[1])
    s = export_spec(model, default_location)
    has_loc = s.loc_pos is not None
    p, H, K = len(s.features), s.n_hidden_total, s.n_members
    nf = len(s.fractions)
    guard = "GRAVELBED_POROSITY_H"
    hdr = [
        f"/* {header_name} - C99 interface of a gravelbed porosity surrogate (also declares the bind(c)",
        "   entries of the Fortran module generated from the same model). */",
        *[("/*" + line[2:] + " */") if line.startswith("//") else line for line in _header_lines(s, "//")],
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"#define GRAVELBED_NFRAC {nf}",
        f"#define GRAVELBED_HAS_LOCATION {1 if has_loc else 0}",
        f"#define GRAVELBED_HAS_INTERVAL {1 if s.interval else 0}",
    ]
    if has_loc:
        hdr.append(f"#define GRAVELBED_DEFAULT_LOCATION {_c(s.default_location)}")
    if s.interval:
        hdr.append(f"#define GRAVELBED_INTERVAL_LEVEL {_c(s.interval[0])}")
    hdr.append(f"#define GRAVELBED_FRACTION_SUM_TOL {_c(s.sum_tol)}")
    hdr += [f"#define {name} ({v})" for name, v, _ in ERROR_CODES]
    hdr += [
        "",
        "/* Each returns ierr (see above); poros (and halfwidth) is a quiet NaN when ierr < 0. */",
        *_c_prototypes(s),
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        f"#endif /* {guard} */",
        "",
    ]
    src = [
        f"/* {Path(header_name).with_suffix('.c').name} - C99, no dependencies but libm."
        " Generated by `gravelbed export`. */",
        f'#include "{header_name}"',
        "",
        "#include <math.h>",
        "",
        f"enum {{ NFEAT = {p}, NHID = {H}, NMEM = {K}, NH = {s.hidden} }};",
        "static const int FRAC_POS[GRAVELBED_NFRAC] = {" + ", ".join(str(i) for i in s.frac_pos) + "};",
    ]
    if has_loc:
        src.append(f"static const int LOC_POS = {s.loc_pos};")
    src += [
        f"static const double NEG_TOL = {_c(NEGATIVE_TOLERANCE)};",
        f"static const double PORE_EPS = {_c(_PORE_EPS)};",
        "/* A_T[j * NFEAT + i] = A(i, j): folded input weights, one row per hidden unit */",
        *_c_array("static const double A_T[NHID * NFEAT]", s.A.T),
        *_c_array("static const double C_HID[NHID]", s.c),
        *_c_array("static const double B_MEAN[NHID]", s.b_mean),
        f"static const double D_MEAN = {_c(s.d_mean)};",
        *_c_array("static const double X_LO[NFEAT]", s.lo),
        *_c_array("static const double X_HI[NFEAT]", s.hi),
    ]
    if s.interval:
        src += [
            *_c_array("static const double B_MEMBER[NHID]", s.b_member),
            *_c_array("static const double D_MEMBER[NMEM]", s.d_member),
            f"static const double Q_INTERVAL = {_c(s.interval[1])};",
            f"static const double TAU = {_c(s.interval[2])};",
        ]
    src += [
        "",
        "/* Check the inputs and assemble x; returns ierr (< 0 error, 1 out of training range). */",
        "static int assemble(int nfrac, const double *mfrac, double loc, double x[NFEAT])",
        "{",
        "    int i, j;",
        "    double total = 0.0;",
        "    int ierr = GRAVELBED_OK;",
        "    (void)loc;",
        "    for (i = 0; i < NFEAT; ++i) x[i] = 0.0;",
        "    if (nfrac != GRAVELBED_NFRAC || mfrac == 0) return GRAVELBED_ERR_NFRAC;",
        "    for (j = 0; j < GRAVELBED_NFRAC; ++j)",
        "        if (!isfinite(mfrac[j])) return GRAVELBED_ERR_NONFINITE;",
    ]
    if has_loc:
        src.append("    if (!isfinite(loc)) return GRAVELBED_ERR_NONFINITE;")
    src += [
        "    for (j = 0; j < GRAVELBED_NFRAC; ++j)",
        "        if (mfrac[j] < -NEG_TOL) return GRAVELBED_ERR_NEGATIVE;",
        "    for (j = 0; j < GRAVELBED_NFRAC; ++j) total += mfrac[j];",
        "    if (total > 1.0 + GRAVELBED_FRACTION_SUM_TOL || total < 1.0 - GRAVELBED_FRACTION_SUM_TOL)",
        "        return GRAVELBED_ERR_SUM;",
        "    for (j = 0; j < GRAVELBED_NFRAC; ++j) x[FRAC_POS[j]] = mfrac[j] > 0.0 ? mfrac[j] : 0.0;",
    ]
    if has_loc:
        src.append("    x[LOC_POS] = loc;")
    src += [
        "    for (i = 0; i < NFEAT; ++i)",
        "        if (x[i] < X_LO[i] || x[i] > X_HI[i]) ierr = GRAVELBED_WARN_OUT_OF_RANGE;",
        "    return ierr;",
        "}",
        "",
        "static void hidden(const double x[NFEAT], double th[NHID])",
        "{",
        "    int i, j;",
        "    for (j = 0; j < NHID; ++j) {",
        "        double t = 0.0;",
        "        for (i = 0; i < NFEAT; ++i) t += x[i] * A_T[j * NFEAT + i];",
        "        th[j] = tanh(t + C_HID[j]);",
        "    }",
        "}",
        "",
        "static int clip(double *poros, int ierr)",
        "{",
        "    if (*poros < PORE_EPS || *poros > 1.0 - PORE_EPS) {",
        "        *poros = *poros < PORE_EPS ? PORE_EPS : 1.0 - PORE_EPS;",
        "        ierr += GRAVELBED_WARN_CLIPPED;",
        "    }",
        "    return ierr;",
        "}",
        "",
        "static int porosity(int nfrac, const double *mfrac, double loc, double *poros)",
        "{",
        "    double x[NFEAT], th[NHID], s = 0.0;",
        "    int j, ierr = assemble(nfrac, mfrac, loc, x);",
        "    if (ierr < 0) { *poros = NAN; return ierr; }",
        "    hidden(x, th);",
        "    for (j = 0; j < NHID; ++j) s += th[j] * B_MEAN[j];",
        "    *poros = s + D_MEAN;",
        "    return clip(poros, ierr);",
        "}",
        "",
    ]
    default = "GRAVELBED_DEFAULT_LOCATION" if has_loc else "0.0"
    src += [
        "int gravelbed_porosity_c(int nfrac, const double *mfrac, double *poros)",
        "{",
        f"    return porosity(nfrac, mfrac, {default}, poros);",
        "}",
        "",
    ]
    if has_loc:
        src += [
            "int gravelbed_porosity_at_c(int nfrac, const double *mfrac, double location, double *poros)",
            "{",
            "    return porosity(nfrac, mfrac, location, poros);",
            "}",
            "",
        ]
    if s.interval:
        src += [
            "static int interval(int nfrac, const double *mfrac, double loc, double *poros,",
            "                    double *halfwidth)",
            "{",
            "    double x[NFEAT], th[NHID], pm[NMEM], s, var = 0.0;",
            "    int j, k, ierr = assemble(nfrac, mfrac, loc, x);",
            "    if (ierr < 0) { *poros = NAN; *halfwidth = NAN; return ierr; }",
            "    hidden(x, th);",
            "    for (k = 0; k < NMEM; ++k) {",
            "        s = 0.0;",
            "        for (j = k * NH; j < (k + 1) * NH; ++j) s += th[j] * B_MEMBER[j];",
            "        pm[k] = s + D_MEMBER[k];",
            "    }",
            "    s = 0.0;",
            "    for (k = 0; k < NMEM; ++k) s += pm[k];",
            "    *poros = s / NMEM;",
            "    for (k = 0; k < NMEM; ++k) var += (pm[k] - *poros) * (pm[k] - *poros);",
            "    *halfwidth = Q_INTERVAL * (sqrt(var / NMEM) + TAU);",
            "    return clip(poros, ierr);",
            "}",
            "",
            "int gravelbed_porosity_interval_c(int nfrac, const double *mfrac, double *poros,",
            "                                  double *halfwidth)",
            "{",
            f"    return interval(nfrac, mfrac, {default}, poros, halfwidth);",
            "}",
            "",
        ]
        if has_loc:
            src += [
                "int gravelbed_porosity_interval_at_c(int nfrac, const double *mfrac, double location,",
                "                                     double *poros, double *halfwidth)",
                "{",
                "    return interval(nfrac, mfrac, location, poros, halfwidth);",
                "}",
                "",
            ]
    # the pair is one unit: a header beside the source of another model is a compile error, not a wrong answer
    key = hashlib.sha256(("\n".join(hdr) + "\n".join(src)).encode()).hexdigest()[:15]
    at = hdr.index(f"#define GRAVELBED_NFRAC {nf}")
    hdr.insert(at, f"#define GRAVELBED_MODEL_KEY 0x{key}  /* ties this header to its .c */")
    at = src.index(f'#include "{header_name}"') + 1
    src[at:at] = [
        f"#if !defined(GRAVELBED_MODEL_KEY) || GRAVELBED_MODEL_KEY != 0x{key}",
        f'#error "{header_name} was generated from another model than this file: regenerate both"',
        "#endif",
    ]
    return "\n".join(hdr), "\n".join(src)


# --------------------------------------------------------------------------------------------- files


def write_fortran(model, output, default_location: float | None = None) -> Path:
    """Write the Fortran module to ``output`` (atomically); returns the path."""
    text = fortran_source(model, default_location)
    atomic_write_text(output, text)
    return Path(output)


def write_c(model, output, default_location: float | None = None) -> tuple[Path, Path]:
    """Write ``output`` (.c) and the header beside it (same stem, .h); returns (header, source)."""
    out = Path(output)
    if out.suffix != ".c":
        raise ValueError(f"output: {str(out)!r} must end in .c (the header is written beside it as .h)")
    hpath = out.with_suffix(".h")
    header, source = c_sources(model, header_name=hpath.name, default_location=default_location)

    def text(t: str):
        return lambda tmp: Path(tmp).write_text(t, encoding="utf-8")

    atomic_write_many([(hpath, text(header)), (out, text(source))])  # both or neither
    return hpath, out
