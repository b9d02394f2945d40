"""Fortran 2008 and C99 source for a *sample-level* surrogate (issue 12, "v2"; ``kind: "sample"``).

A per-plane model reads class fractions in its own classes (:mod:`gravelbed.codegen`); a sample-level model
reads scale-free descriptors of the whole grain size distribution (:mod:`gravelbed.learn.features`). So the
generated module takes the sediment classes of the host model as they are — ``nclass`` classes, their
``nclass + 1`` edges in mm and their mass fractions — and computes the descriptors itself, exactly as
:class:`gravelbed.grainsize.GrainSizeSample` does for ``GrainSizeSample.from_class_fractions(edges,
fractions)`` (percentiles log-linear between class edges, ``np.interp`` of the % finer curve in log D for
the fraction finer than a size and the ½-φ class fractions), then evaluates the ensemble and the
applicability domain as :meth:`PortableModel.predict_details <gravelbed.surrogate.PortableModel.
predict_details>` does: the interval half-width q·(σ + τ) is widened by max(1, distance / threshold), the
distance being the standardised Euclidean distance to the nearest training point.

Every input of the model must be one of :data:`SAMPLE_DESCRIPTORS` (the union of both feature sets of
:data:`gravelbed.learn.features.FEATURE_SETS`); the generated code computes all of them and gathers the
model's inputs in the model's order, so either feature set (or any subset, in any order) exports. What is
printed into the code from the model file is numbers only (17 significant digits: every double round-trips)
and, in comments, :func:`gravelbed.codegen.comment_text` of free text; input names are matched against
:data:`SAMPLE_DESCRIPTORS` and the known name is printed.

API (Fortran ``module gravelbed_porosity_mod``; C ``gravelbed_porosity.h``, which also declares the
``bind(c)`` entries of the Fortran module):

* ``gravelbed_porosity_gsd(nclass, edges_mm, mfrac, poros, lower, upper, ierr [, friction, vibrated])``;
  C ``ierr = gravelbed_porosity_gsd_c(nclass, edges_mm, mfrac, friction, vibrated, &poros, &lower,
  &upper)``.
* ``gravelbed_porosity_descriptors(nfeat, x, poros, lower, upper, ierr)`` — the model inputs given
  directly (``x`` in the model's order, as listed in the generated header); C
  ``gravelbed_porosity_descriptors_c(nfeat, x, &poros, &lower, &upper)``.
* ``gravelbed_descriptors(nclass, edges_mm, mfrac, x, ierr [, friction, vibrated])`` — the model inputs of
  a GSD (for checks and logging); C ``gravelbed_descriptors_c(nclass, edges_mm, mfrac, friction,
  vibrated, x)``.
* ``ierr`` (:data:`SAMPLE_CODES`): 0 ok; > 0 warning bits, the value is returned (1 an input outside the
  domain's range, 2 porosity clipped, 4 farther than the domain threshold from every training GSD:
  ``ierr`` with bit 1 or 4 set means "outside the applicability domain"); < 0 invalid input, porosity and
  interval are quiet NaNs.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...grains.descriptors import PSI_EDGES
from ...grainsize import FRACTION_SUM_TOL as GSD_SUM_TOL
from ...learn.features import DEFAULT_FRICTION, FACTORS, FEATURE_SETS, PSI_FRACTION_FEATURES
from ...surrogate import _PORE_EPS, PortableModel, fold_network

__all__ = [
    "FRICTION_MAX",
    "PERCENTILE_TOL",
    "SAMPLE_CODES",
    "SAMPLE_DESCRIPTORS",
    "SampleExportSpec",
    "is_sample_model",
    "sample_export_spec",
    "sample_fortran_source",
    "sample_c_sources",
]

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
    from ...io.hashing import file_sha256
    from .fortran import comment_text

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
    )


# ------------------------------------------------------------------------------------------ header


def _header_lines(s: SampleExportSpec, c: str) -> list[str]:
    from .fortran import comment_text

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
        f"{c} Interval: [max(0, p - w), min(1, p + w)], w = q*(ensemble std + tau)*max(1,",
        f"{c} distance/threshold), q = {q:.9g}, tau = {tau:.9g}, calibrated to the {lv:g} level on GSDs",
        f"{c} held out of training ({s.interval_method});",
        f"{c} outside the domain the widening is a heuristic, not a coverage guarantee.",
        f"{c} Status codes (ierr; warning bits add up, e.g. 5 = out of range and far):",
        *[f"{c}   {v:>3d} {name}: {msg}" for name, v, msg in SAMPLE_CODES],
        f"{c} Errors check in this order: count, non-finite, edges, negative, sum, friction/vibrated.",
        f"{c} Do not compile with -ffast-math (the NaN checks would be optimised away).",
    ]
    return lines


# ------------------------------------------------------------------------------------------ Fortran


def sample_fortran_source(model: PortableModel, src_path: Path | None = None) -> str:
    """Fortran 2008 module ``gravelbed_porosity_mod`` for a sample-level model."""
    from .fortran import _f, _f_array

    s = sample_export_spec(model, src_path)
    p, H, K, npts = len(s.features), s.n_hidden_total, s.n_members, s.n_points
    nd = len(SAMPLE_DESCRIPTORS)
    lv, q, tau = s.interval
    L: list[str] = [
        "! gravelbed_porosity.f90 - Fortran 2008, no dependencies (ISO_C_BINDING, IEEE_ARITHMETIC).",
        *_header_lines(s, "!"),
        "module gravelbed_porosity_mod",
        "  use, intrinsic :: iso_c_binding, only: c_double, c_int",
        "  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite, ieee_value, ieee_quiet_nan",
        "  implicit none",
        "  private",
        "  public :: gravelbed_porosity_gsd, gravelbed_porosity_descriptors, gravelbed_descriptors",
        "  public :: gravelbed_porosity_gsd_c, gravelbed_porosity_descriptors_c, gravelbed_descriptors_c",
        "",
        "  integer, parameter, public :: dp = c_double",
        f"  integer, parameter, public :: GRAVELBED_NFEAT = {p}",
        "  logical, parameter, public :: GRAVELBED_SAMPLE_MODEL = .true.",
        f"  real(dp), parameter, public :: GRAVELBED_DEFAULT_FRICTION = {_f(DEFAULT_FRICTION)}",
        "  integer, parameter, public :: GRAVELBED_DEFAULT_VIBRATED = 0",
        f"  real(dp), parameter, public :: GRAVELBED_INTERVAL_LEVEL = {_f(lv)}",
        f"  real(dp), parameter, public :: GRAVELBED_GSD_SUM_TOL = {_f(GSD_SUM_TOL)}",
        f"  real(dp), parameter, public :: GRAVELBED_FRACTION_SUM_TOL = {_f(s.sum_tol)}",
        f"  real(dp), parameter, public :: GRAVELBED_DOMAIN_THRESHOLD = {_f(s.threshold)}",
    ]
    L += [f"  integer, parameter, public :: {name} = {v}" for name, v, _ in SAMPLE_CODES]
    L += [
        "",
        f"  integer, parameter :: NIN = {p}, NHID = {H}, NMEM = {K}, NH = {s.hidden}, NPTS = {npts}",
        f"  integer, parameter :: NDESC = {nd}, NPCT = {len(_PCT)}, NPSI = {len(PSI_EDGES)}",
        "  ! FEAT_SRC(i): descriptor (1..NDESC, order of gravelbed.codegen_sample.SAMPLE_DESCRIPTORS)",
        "  ! of input i",
        "  integer, parameter :: FEAT_SRC(NIN) = [" + ", ".join(str(i + 1) for i in s.source) + "]",
    ]
    if s.frac_pos:
        L.append(
            f"  integer, parameter :: NFRACIN = {len(s.frac_pos)}, FRAC_POS(NFRACIN) = ["
            + ", ".join(str(i + 1) for i in s.frac_pos)
            + "]"
        )
    L += [
        f"  real(dp), parameter :: NEG_TOL = {_f(_NEG_TOL)}, PCT_TOL = {_f(PERCENTILE_TOL)}",
        f"  real(dp), parameter :: PORE_EPS = {_f(_PORE_EPS)}, FRICTION_MAX = {_f(FRICTION_MAX)}",
        "  real(dp), parameter :: LN2 = log(2.0_dp)",
        "  ! q = p / 100 of the percentiles D5, D10, D16, D25, D50, D75, D84, D90, D95",
        *_f_array("PCT_Q", [pc / 100 for pc in _PCT]),
        "  ! the 1/2-phi grid of log2(D/D50) (gravelbed.grains.descriptors.PSI_EDGES)",
        *_f_array("PSI_EDGES", PSI_EDGES),
    ]
    L += _f_array("A_FLAT", s.A)
    L.append("  real(dp), parameter :: A(NIN, NHID) = reshape(A_FLAT, [NIN, NHID])")
    L += _f_array("C_HID", s.c)
    L += _f_array("B_MEMBER", s.b_member)
    L += _f_array("D_MEMBER", s.d_member)
    L.append(f"  real(dp), parameter :: Q_INTERVAL = {_f(q)}, TAU = {_f(tau)}")
    L += _f_array("X_LO", s.lo)
    L += _f_array("X_HI", s.hi)
    L += _f_array("X_MEAN", s.mean)
    L += _f_array("X_SCALE", s.scale)
    L += _f_array("PTS_FLAT", s.points.T)  # column k = training point k
    L.append("  real(dp), parameter :: PTS(NIN, NPTS) = reshape(PTS_FLAT, [NIN, NPTS])")
    L += [
        "",
        "contains",
        "",
        "  ! Sum of positive values, compensated (Neumaier): within an ulp of Python's math.fsum.",
        "  pure function csum(n, v) result(s)",
        "    integer, intent(in) :: n",
        "    real(dp), intent(in) :: v(n)",
        "    real(dp) :: s, c, t",
        "    integer :: j",
        "    s = 0.0_dp",
        "    c = 0.0_dp",
        "    do j = 1, n",
        "      t = s + v(j)",
        "      if (abs(s) >= abs(v(j))) then",
        "        c = c + ((s - t) + v(j))",
        "      else",
        "        c = c + ((v(j) - t) + s)",
        "      end if",
        "      s = t",
        "    end do",
        "    s = s + c",
        "  end function csum",
        "",
        "  ! GrainSizeSample.percentile: D (mm) than which a fraction q of the mass is finer. F(j), the",
        "  ! fraction finer than e(j), is the running sum of f = fractions / total, clipped to [0, 1].",
        "  pure function pct(n, e, f, q) result(d)",
        "    integer, intent(in) :: n",
        "    real(dp), intent(in) :: e(0:n), f(n), q",
        "    real(dp) :: d, r, fp, fj, t",
        "    integer :: j",
        "    d = e(0)",
        "    if (0.0_dp >= q - PCT_TOL) return",
        "    r = 0.0_dp",
        "    fp = 0.0_dp",
        "    do j = 1, n",
        "      r = r + f(j)",
        "      fj = min(max(r, 0.0_dp), 1.0_dp)",
        "      if (fj >= q - PCT_TOL) then",
        "        t = min(max((q - fp) / (fj - fp), 0.0_dp), 1.0_dp)",
        "        d = exp(log(e(j - 1)) + t * log(e(j) / e(j - 1)))",
        "        return",
        "      end if",
        "      fp = fj",
        "    end do",
        "  end function pct",
        "",
        "  ! GrainSizeSample.fraction_finer at sizes with ascending logs xq(nq): numpy.interp(xq, log(e), F,",
        "  ! left=0, right=1), one sweep over the classes.",
        "  pure subroutine finer(n, e, f, nq, xq, out)",
        "    integer, intent(in) :: n, nq",
        "    real(dp), intent(in) :: e(0:n), f(n), xq(nq)",
        "    real(dp), intent(out) :: out(nq)",
        "    real(dp) :: r, lx0, lx1, f0, f1",
        "    integer :: j, k",
        "    k = 1",
        "    lx0 = log(e(0))",
        "    f0 = 0.0_dp",
        "    do while (k <= nq)",
        "      if (xq(k) >= lx0) exit",
        "      out(k) = 0.0_dp",
        "      k = k + 1",
        "    end do",
        "    r = 0.0_dp",
        "    do j = 1, n",
        "      if (k > nq) return",
        "      r = r + f(j)",
        "      f1 = min(max(r, 0.0_dp), 1.0_dp)",
        "      lx1 = log(e(j))",
        "      do while (k <= nq)",
        "        if (xq(k) >= lx1) exit",
        "        if (xq(k) <= lx0) then  ! xq(k) >= lx0 here: at the edge itself (numpy.interp: F there)",
        "          out(k) = f0",
        "        else",
        "          out(k) = (f1 - f0) / (lx1 - lx0) * (xq(k) - lx0) + f0",
        "        end if",
        "        k = k + 1",
        "      end do",
        "      lx0 = lx1",
        "      f0 = f1",
        "    end do",
        "    do while (k <= nq)",
        "      if (xq(k) > lx0) then",
        "        out(k) = 1.0_dp",
        "      else",
        "        out(k) = f0",
        "      end if",
        "      k = k + 1",
        "    end do",
        "  end subroutine finer",
        "",
        "  ! Every descriptor (order of SAMPLE_DESCRIPTORS) of a GSD; ierr < 0 for invalid input.",
        "  pure subroutine describe(n, e, m, friction, vibrated, d, ierr)",
        "    integer, intent(in) :: n, vibrated",
        "    real(dp), intent(in) :: e(:), m(:), friction",
        "    real(dp), intent(out) :: d(NDESC)",
        "    integer, intent(out) :: ierr",
        "    real(dp) :: f(max(n, 1)), pq(NPCT), ph(NPCT), xq(NPSI), fq(NPSI), fines(1), total, d50",
        "    real(dp) :: d1, d2",
        "    integer :: j",
        "    d = 0.0_dp",
        "    if (n < 1 .or. size(e) < n + 1 .or. size(m) < n) then",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    if (.not. (all(ieee_is_finite(e(1:n + 1))) .and. all(ieee_is_finite(m(1:n))) .and. &",
        "               ieee_is_finite(friction))) then",
        "      ierr = GRAVELBED_ERR_NONFINITE",
        "      return",
        "    end if",
        "    if (e(1) <= 0.0_dp .or. any(e(2:n + 1) <= e(1:n))) then",
        "      ierr = GRAVELBED_ERR_EDGES",
        "      return",
        "    end if",
        "    if (any(m(1:n) < -NEG_TOL)) then",
        "      ierr = GRAVELBED_ERR_NEGATIVE",
        "      return",
        "    end if",
        "    f = 0.0_dp",
        "    f(1:n) = max(m(1:n), 0.0_dp)",
        "    total = csum(n, f(1:n))",
        "    if (abs(total - 1.0_dp) > GRAVELBED_GSD_SUM_TOL) then",
        "      ierr = GRAVELBED_ERR_SUM",
        "      return",
        "    end if",
        "    if (friction < 0.0_dp .or. friction > FRICTION_MAX .or. &",
        "        (vibrated /= 0 .and. vibrated /= 1)) then",
        "      ierr = GRAVELBED_ERR_FACTOR",
        "      return",
        "    end if",
        "    ierr = GRAVELBED_OK",
        "    f(1:n) = f(1:n) / total",
        "    do j = 1, NPCT",
        "      pq(j) = pct(n, e(1:n + 1), f(1:n), PCT_Q(j))",
        "      ph(j) = -(log(pq(j)) / LN2)",
        "    end do",
        "    ! pq: D5 D10 D16 D25 D50 D75 D84 D90 D95; Folk & Ward phi_x = ph of D(100 - x)",
        "    d50 = pq(5)",
        "    d(1) = log(pq(2) / d50) / LN2",
        "    d(2) = log(pq(3) / d50) / LN2",
        "    d(3) = log(pq(7) / d50) / LN2",
        "    d(4) = log(pq(8) / d50) / LN2",
        "    d1 = ph(3) - ph(7)",
        "    d2 = ph(1) - ph(9)",
        "    d(5) = d1 / 4.0_dp + d2 / 6.6_dp",
        "    if (d1 > 0.0_dp .and. d2 > 0.0_dp) then",
        "      d(6) = (ph(7) + ph(3) - 2.0_dp * ph(5)) / (2.0_dp * d1) + &",
        "             (ph(9) + ph(1) - 2.0_dp * ph(5)) / (2.0_dp * d2)",
        "    end if",
        "    xq(1) = log(d50 / 10.0_dp)",
        "    call finer(n, e(1:n + 1), f(1:n), 1, xq(1:1), fines)",
        "    d(7) = fines(1)",
        "    do j = 1, NPSI",
        "      xq(j) = log(2.0_dp**(log(d50) / LN2 + PSI_EDGES(j)))",
        "    end do",
        "    call finer(n, e(1:n + 1), f(1:n), NPSI, xq, fq)",
        "    d(8) = max(fq(1), 0.0_dp)",
        "    do j = 2, NPSI",
        "      d(7 + j) = max(fq(j) - fq(j - 1), 0.0_dp)",
        "    end do",
        "    d(8 + NPSI) = max(1.0_dp - fq(NPSI), 0.0_dp)",
        "    d(NDESC - 1) = friction",
        "    d(NDESC) = real(vibrated, dp)",
        "  end subroutine describe",
        "",
        "  ! Ensemble mean, interval and domain test of valid model inputs x; ierr: the warning bits.",
        "  pure subroutine evaluate(x, poros, lower, upper, ierr)",
        "    real(dp), intent(in) :: x(NIN)",
        "    real(dp), intent(out) :: poros, lower, upper",
        "    integer, intent(out) :: ierr",
        "    real(dp) :: th(NHID), pm(NMEM), z(NIN), s, var, best, d2, dist, widen, half",
        "    integer :: i, j, k",
        "    ierr = GRAVELBED_OK",
        "    if (any(x < X_LO) .or. any(x > X_HI)) ierr = GRAVELBED_WARN_OUT_OF_RANGE",
        "    do j = 1, NHID",
        "      s = 0.0_dp",
        "      do i = 1, NIN",
        "        s = s + x(i) * A(i, j)",
        "      end do",
        "      th(j) = tanh(s + C_HID(j))",
        "    end do",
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
        "    z = (x - X_MEAN) / X_SCALE",
        "    best = -1.0_dp",
        "    do k = 1, NPTS",
        "      d2 = 0.0_dp",
        "      do i = 1, NIN",
        "        d2 = d2 + (z(i) - PTS(i, k))**2",
        "      end do",
        "      if (best < 0.0_dp .or. d2 < best) best = d2",
        "    end do",
        "    dist = sqrt(best)",
        "    widen = 1.0_dp",
        "    if (.not. (dist <= GRAVELBED_DOMAIN_THRESHOLD)) ierr = ierr + GRAVELBED_WARN_FAR",
        "    if (GRAVELBED_DOMAIN_THRESHOLD > 0.0_dp) widen = max(1.0_dp, dist / GRAVELBED_DOMAIN_THRESHOLD)",
        "    half = Q_INTERVAL * (sqrt(var / NMEM) + TAU) * widen",
        "    lower = min(max(poros - half, 0.0_dp), 1.0_dp)",
        "    upper = min(max(poros + half, 0.0_dp), 1.0_dp)",
        "    if (poros < PORE_EPS .or. poros > 1.0_dp - PORE_EPS) then",
        "      poros = min(max(poros, PORE_EPS), 1.0_dp - PORE_EPS)",
        "      ierr = ierr + GRAVELBED_WARN_CLIPPED",
        "    end if",
        "  end subroutine evaluate",
        "",
        "  !> Model inputs x(GRAVELBED_NFEAT) of a GSD: nclass classes [edges_mm(j), edges_mm(j+1)) (mm)",
        "  !> with mass fractions mfrac(nclass); friction (default GRAVELBED_DEFAULT_FRICTION), vibrated",
        "  !> (0 poured, the default; 1 vibrated).",
        "  subroutine gravelbed_descriptors(nclass, edges_mm, mfrac, x, ierr, friction, vibrated)",
        "    integer, intent(in) :: nclass",
        "    real(dp), intent(in) :: edges_mm(:), mfrac(:)",
        "    real(dp), intent(out) :: x(GRAVELBED_NFEAT)",
        "    integer, intent(out) :: ierr",
        "    real(dp), intent(in), optional :: friction",
        "    integer, intent(in), optional :: vibrated",
        "    real(dp) :: d(NDESC), fr",
        "    integer :: vb",
        "    fr = GRAVELBED_DEFAULT_FRICTION",
        "    vb = GRAVELBED_DEFAULT_VIBRATED",
        "    if (present(friction)) fr = friction",
        "    if (present(vibrated)) vb = vibrated",
        "    call describe(nclass, edges_mm, mfrac, fr, vb, d, ierr)",
        "    if (ierr < 0) then",
        "      x = ieee_value(x, ieee_quiet_nan)",
        "      return",
        "    end if",
        "    x = d(FEAT_SRC)",
        "  end subroutine gravelbed_descriptors",
        "",
        "  !> Porosity (ensemble mean) and its interval [lower, upper] of a GSD given as the host model's",
        "  !> classes; ierr: see the header. On error (ierr < 0) poros, lower and upper are quiet NaNs.",
        "  subroutine gravelbed_porosity_gsd(nclass, edges_mm, mfrac, poros, lower, upper, ierr, friction, &",
        "                                    vibrated)",
        "    integer, intent(in) :: nclass",
        "    real(dp), intent(in) :: edges_mm(:), mfrac(:)",
        "    real(dp), intent(out) :: poros, lower, upper",
        "    integer, intent(out) :: ierr",
        "    real(dp), intent(in), optional :: friction",
        "    integer, intent(in), optional :: vibrated",
        "    real(dp) :: x(NIN)",
        "    call gravelbed_descriptors(nclass, edges_mm, mfrac, x, ierr, friction, vibrated)",
        "    if (ierr < 0) then",
        "      poros = ieee_value(poros, ieee_quiet_nan)",
        "      lower = poros",
        "      upper = poros",
        "      return",
        "    end if",
        "    call evaluate(x, poros, lower, upper, ierr)",
        "  end subroutine gravelbed_porosity_gsd",
        "",
        "  !> Porosity and interval of model inputs given directly, x(nfeat) in the order of the header.",
        "  subroutine gravelbed_porosity_descriptors(nfeat, x, poros, lower, upper, ierr)",
        "    integer, intent(in) :: nfeat",
        "    real(dp), intent(in) :: x(:)",
        "    real(dp), intent(out) :: poros, lower, upper",
        "    integer, intent(out) :: ierr",
        "    real(dp) :: xx(NIN)",
    ]
    if s.frac_pos:
        L += ["    real(dp) :: total", "    integer :: j"]
    L += [
        "    poros = ieee_value(poros, ieee_quiet_nan)",
        "    lower = poros",
        "    upper = poros",
        "    if (nfeat /= NIN .or. size(x) < NIN) then",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    if (.not. all(ieee_is_finite(x(1:NIN)))) then",
        "      ierr = GRAVELBED_ERR_NONFINITE",
        "      return",
        "    end if",
        "    xx = x(1:NIN)",
    ]
    if s.frac_pos:
        L += [
            "    if (any(xx(FRAC_POS) < -NEG_TOL)) then",
            "      ierr = GRAVELBED_ERR_NEGATIVE",
            "      return",
            "    end if",
            "    total = 0.0_dp",
            "    do j = 1, NFRACIN",
            "      total = total + xx(FRAC_POS(j))",
            "    end do",
            "    if (total > 1.0_dp + GRAVELBED_FRACTION_SUM_TOL .or. &",
            "        total < 1.0_dp - GRAVELBED_FRACTION_SUM_TOL) then",
            "      ierr = GRAVELBED_ERR_SUM",
            "      return",
            "    end if",
            "    do j = 1, NFRACIN",
            "      xx(FRAC_POS(j)) = max(xx(FRAC_POS(j)), 0.0_dp)",
            "    end do",
        ]
    L += [
        "    call evaluate(xx, poros, lower, upper, ierr)",
        "  end subroutine gravelbed_porosity_descriptors",
        "",
        "  !> C entry: ierr = gravelbed_porosity_gsd_c(nclass, edges_mm, mfrac, friction, vibrated,",
        "  !>                                          &poros, &lower, &upper)",
        "  integer(c_int) function gravelbed_porosity_gsd_c(nclass, edges_mm, mfrac, friction, vibrated, &",
        "                                                  poros, lower, upper) &",
        '      bind(c, name="gravelbed_porosity_gsd_c") result(ierr)',
        "    integer(c_int), value, intent(in) :: nclass, vibrated",
        "    real(c_double), intent(in) :: edges_mm(*), mfrac(*)",
        "    real(c_double), value, intent(in) :: friction",
        "    real(c_double), intent(out) :: poros, lower, upper",
        "    integer :: e",
        "    if (nclass < 1) then",
        "      poros = ieee_value(poros, ieee_quiet_nan)",
        "      lower = poros",
        "      upper = poros",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    call gravelbed_porosity_gsd(int(nclass), edges_mm(1:nclass + 1), mfrac(1:nclass), poros, &",
        "                                lower, upper, e, friction, int(vibrated))",
        "    ierr = int(e, c_int)",
        "  end function gravelbed_porosity_gsd_c",
        "",
        "  !> C entry: ierr = gravelbed_porosity_descriptors_c(nfeat, x, &poros, &lower, &upper)",
        "  integer(c_int) function gravelbed_porosity_descriptors_c(nfeat, x, poros, lower, upper) &",
        '      bind(c, name="gravelbed_porosity_descriptors_c") result(ierr)',
        "    integer(c_int), value, intent(in) :: nfeat",
        "    real(c_double), intent(in) :: x(*)",
        "    real(c_double), intent(out) :: poros, lower, upper",
        "    integer :: e",
        "    if (nfeat /= NIN) then",
        "      poros = ieee_value(poros, ieee_quiet_nan)",
        "      lower = poros",
        "      upper = poros",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    call gravelbed_porosity_descriptors(NIN, x(1:NIN), poros, lower, upper, e)",
        "    ierr = int(e, c_int)",
        "  end function gravelbed_porosity_descriptors_c",
        "",
        "  !> C entry: ierr = gravelbed_descriptors_c(nclass, edges_mm, mfrac, friction, vibrated, x)",
        "  integer(c_int) function gravelbed_descriptors_c(nclass, edges_mm, mfrac, friction, vibrated, x) &",
        '      bind(c, name="gravelbed_descriptors_c") result(ierr)',
        "    integer(c_int), value, intent(in) :: nclass, vibrated",
        "    real(c_double), intent(in) :: edges_mm(*), mfrac(*)",
        "    real(c_double), value, intent(in) :: friction",
        "    real(c_double), intent(out) :: x(GRAVELBED_NFEAT)",
        "    integer :: e",
        "    if (nclass < 1) then",
        "      x = ieee_value(x, ieee_quiet_nan)",
        "      ierr = GRAVELBED_ERR_NFRAC",
        "      return",
        "    end if",
        "    call gravelbed_descriptors(int(nclass), edges_mm(1:nclass + 1), mfrac(1:nclass), x, e, &",
        "                               friction, int(vibrated))",
        "    ierr = int(e, c_int)",
        "  end function gravelbed_descriptors_c",
        "",
        "end module gravelbed_porosity_mod",
        "",
    ]
    return "\n".join(L)


# ------------------------------------------------------------------------------------------------ C


def _c_prototypes() -> list[str]:
    return [
        "/* Porosity and interval of a GSD in the host model's classes: nclass classes",
        "   [edges_mm[j], edges_mm[j+1]) (mm, nclass + 1 edges), mass fractions mfrac[nclass]. */",
        "int gravelbed_porosity_gsd_c(int nclass, const double *edges_mm, const double *mfrac,",
        "                             double friction, int vibrated, double *poros, double *lower,",
        "                             double *upper);",
        "/* Porosity and interval of model inputs x[GRAVELBED_NFEAT] given directly (order above). */",
        "int gravelbed_porosity_descriptors_c(int nfeat, const double *x, double *poros, double *lower,",
        "                                     double *upper);",
        "/* The model inputs x[GRAVELBED_NFEAT] of a GSD (NaN on error). */",
        "int gravelbed_descriptors_c(int nclass, const double *edges_mm, const double *mfrac,",
        "                            double friction, int vibrated, double *x);",
    ]


def sample_c_sources(model: PortableModel, header_name: str, src_path: Path | None = None) -> tuple[str, str]:
    """(header, source) of the C99 implementation for a sample-level model (``header_name`` checked by
    the caller, :func:`gravelbed.codegen.c_sources`)."""
    from .fortran import _c, _c_array

    s = sample_export_spec(model, src_path)
    p, H, K, npts = len(s.features), s.n_hidden_total, s.n_members, s.n_points
    nd = len(SAMPLE_DESCRIPTORS)
    lv, q, tau = s.interval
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
        f"#define GRAVELBED_NFEAT {p}",
        "#define GRAVELBED_SAMPLE_MODEL 1",
        f"#define GRAVELBED_DEFAULT_FRICTION {_c(DEFAULT_FRICTION)}",
        "#define GRAVELBED_DEFAULT_VIBRATED 0",
        f"#define GRAVELBED_INTERVAL_LEVEL {_c(lv)}",
        f"#define GRAVELBED_GSD_SUM_TOL {_c(GSD_SUM_TOL)}",
        f"#define GRAVELBED_FRACTION_SUM_TOL {_c(s.sum_tol)}",
        f"#define GRAVELBED_DOMAIN_THRESHOLD {_c(s.threshold)}",
        *[f"#define {name} ({v})" for name, v, _ in SAMPLE_CODES],
        "",
        "/* Each returns ierr (see above); the outputs are quiet NaNs when ierr < 0. */",
        *_c_prototypes(),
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
        f"enum {{ NFEAT = {p}, NHID = {H}, NMEM = {K}, NH = {s.hidden}, NPTS = {npts} }};",
        f"enum {{ NDESC = {nd}, NPCT = {len(_PCT)}, NPSI = {len(PSI_EDGES)} }};",
        "/* FEAT_SRC[i]: descriptor (order of gravelbed.codegen_sample.SAMPLE_DESCRIPTORS) of input i */",
        "static const int FEAT_SRC[NFEAT] = {" + ", ".join(str(i) for i in s.source) + "};",
    ]
    if s.frac_pos:
        src += [
            f"enum {{ NFRACIN = {len(s.frac_pos)} }};",
            "static const int FRAC_POS[NFRACIN] = {" + ", ".join(str(i) for i in s.frac_pos) + "};",
        ]
    src += [
        f"static const double NEG_TOL = {_c(_NEG_TOL)};",
        f"static const double PCT_TOL = {_c(PERCENTILE_TOL)};",
        f"static const double PORE_EPS = {_c(_PORE_EPS)};",
        f"static const double FRICTION_MAX = {_c(FRICTION_MAX)};",
        "/* q = p / 100 of the percentiles D5, D10, D16, D25, D50, D75, D84, D90, D95 */",
        *_c_array("static const double PCT_Q[NPCT]", [pc / 100 for pc in _PCT]),
        "/* the 1/2-phi grid of log2(D/D50) (gravelbed.grains.descriptors.PSI_EDGES) */",
        *_c_array("static const double PSI_EDGES[NPSI]", PSI_EDGES),
        "/* A_T[j * NFEAT + i] = A(i, j): folded input weights, one row per hidden unit */",
        *_c_array("static const double A_T[NHID * NFEAT]", s.A.T),
        *_c_array("static const double C_HID[NHID]", s.c),
        *_c_array("static const double B_MEMBER[NHID]", s.b_member),
        *_c_array("static const double D_MEMBER[NMEM]", s.d_member),
        f"static const double Q_INTERVAL = {_c(q)};",
        f"static const double TAU = {_c(tau)};",
        *_c_array("static const double X_LO[NFEAT]", s.lo),
        *_c_array("static const double X_HI[NFEAT]", s.hi),
        *_c_array("static const double X_MEAN[NFEAT]", s.mean),
        *_c_array("static const double X_SCALE[NFEAT]", s.scale),
        "/* PTS[k * NFEAT + i]: standardised input i of training point k */",
        *_c_array("static const double PTS[NPTS * NFEAT]", s.points),
        "",
        "static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }",
        "static double pos(double v) { return v > 0.0 ? v : 0.0; }",
        "",
        "/* Sum of positive values, compensated (Neumaier): within an ulp of Python's math.fsum. */",
        "static double csum(int n, const double *m)",
        "{",
        "    double s = 0.0, c = 0.0, t, v;",
        "    int j;",
        "    for (j = 0; j < n; ++j) {",
        "        v = pos(m[j]);",
        "        t = s + v;",
        "        if (fabs(s) >= fabs(v)) c += (s - t) + v;",
        "        else c += (v - t) + s;",
        "        s = t;",
        "    }",
        "    return s + c;",
        "}",
        "",
        "/* GrainSizeSample.percentile: D (mm) than which a fraction q of the mass is finer. F_j, the",
        "   fraction finer than e[j], is the running sum of max(m, 0) / total, clipped to [0, 1]. */",
        "static double pct(int n, const double *e, const double *m, double total, double q)",
        "{",
        "    double r = 0.0, fp = 0.0, fj, t;",
        "    int j;",
        "    if (0.0 >= q - PCT_TOL) return e[0];",
        "    for (j = 1; j <= n; ++j) {",
        "        r += pos(m[j - 1]) / total;",
        "        fj = clamp(r, 0.0, 1.0);",
        "        if (fj >= q - PCT_TOL) {",
        "            t = clamp((q - fp) / (fj - fp), 0.0, 1.0);",
        "            return exp(log(e[j - 1]) + t * log(e[j] / e[j - 1]));",
        "        }",
        "        fp = fj;",
        "    }",
        "    return e[0];",
        "}",
        "",
        "/* GrainSizeSample.fraction_finer at sizes with ascending logs xq[nq]: numpy.interp(xq, log(e), F,",
        "   left=0, right=1), one sweep over the classes. */",
        "static void finer(int n, const double *e, const double *m, double total, int nq, const double *xq,",
        "                  double *out)",
        "{",
        "    double r = 0.0, lx0 = log(e[0]), lx1, f0 = 0.0, f1;",
        "    int j, k = 0;",
        "    while (k < nq && xq[k] < lx0) out[k++] = 0.0;",
        "    for (j = 0; j < n && k < nq; ++j) {",
        "        r += pos(m[j]) / total;",
        "        f1 = clamp(r, 0.0, 1.0);",
        "        lx1 = log(e[j + 1]);",
        "        for (; k < nq && xq[k] < lx1; ++k) /* xq[k] >= lx0 here; <= lx0: at the edge itself */",
        "            out[k] = xq[k] <= lx0 ? f0 : (f1 - f0) / (lx1 - lx0) * (xq[k] - lx0) + f0;",
        "        lx0 = lx1;",
        "        f0 = f1;",
        "    }",
        "    for (; k < nq; ++k) out[k] = xq[k] > lx0 ? 1.0 : f0;",
        "}",
        "",
        "/* Every descriptor (order of SAMPLE_DESCRIPTORS) of a GSD; returns ierr (< 0 invalid input). */",
        "static int describe(int n, const double *e, const double *m, double friction, int vibrated,",
        "                    double d[NDESC])",
        "{",
        "    double pq[NPCT], ph[NPCT], xq[NPSI], fq[NPSI], total, d50, d1, d2;",
        "    int j;",
        "    for (j = 0; j < NDESC; ++j) d[j] = 0.0;",
        "    if (n < 1 || e == 0 || m == 0) return GRAVELBED_ERR_NFRAC;",
        "    for (j = 0; j <= n; ++j)",
        "        if (!isfinite(e[j])) return GRAVELBED_ERR_NONFINITE;",
        "    for (j = 0; j < n; ++j)",
        "        if (!isfinite(m[j])) return GRAVELBED_ERR_NONFINITE;",
        "    if (!isfinite(friction)) return GRAVELBED_ERR_NONFINITE;",
        "    if (!(e[0] > 0.0)) return GRAVELBED_ERR_EDGES;",
        "    for (j = 0; j < n; ++j)",
        "        if (!(e[j + 1] > e[j])) return GRAVELBED_ERR_EDGES;",
        "    for (j = 0; j < n; ++j)",
        "        if (m[j] < -NEG_TOL) return GRAVELBED_ERR_NEGATIVE;",
        "    total = csum(n, m);",
        "    if (fabs(total - 1.0) > GRAVELBED_GSD_SUM_TOL) return GRAVELBED_ERR_SUM;",
        "    if (friction < 0.0 || friction > FRICTION_MAX || (vibrated != 0 && vibrated != 1))",
        "        return GRAVELBED_ERR_FACTOR;",
        "    for (j = 0; j < NPCT; ++j) {",
        "        pq[j] = pct(n, e, m, total, PCT_Q[j]);",
        "        ph[j] = -log2(pq[j]);",
        "    }",
        "    /* pq: D5 D10 D16 D25 D50 D75 D84 D90 D95; Folk & Ward phi_x = ph of D(100 - x) */",
        "    d50 = pq[4];",
        "    d[0] = log2(pq[1] / d50);",
        "    d[1] = log2(pq[2] / d50);",
        "    d[2] = log2(pq[6] / d50);",
        "    d[3] = log2(pq[7] / d50);",
        "    d1 = ph[2] - ph[6];",
        "    d2 = ph[0] - ph[8];",
        "    d[4] = d1 / 4.0 + d2 / 6.6;",
        "    if (d1 > 0.0 && d2 > 0.0)",
        "        d[5] = (ph[6] + ph[2] - 2.0 * ph[4]) / (2.0 * d1)",
        "               + (ph[8] + ph[0] - 2.0 * ph[4]) / (2.0 * d2);",
        "    xq[0] = log(d50 / 10.0);",
        "    finer(n, e, m, total, 1, xq, &d[6]);",
        "    for (j = 0; j < NPSI; ++j) xq[j] = log(pow(2.0, log2(d50) + PSI_EDGES[j]));",
        "    finer(n, e, m, total, NPSI, xq, fq);",
        "    d[7] = pos(fq[0]);",
        "    for (j = 1; j < NPSI; ++j) d[7 + j] = pos(fq[j] - fq[j - 1]);",
        "    d[7 + NPSI] = pos(1.0 - fq[NPSI - 1]);",
        "    d[NDESC - 2] = friction;",
        "    d[NDESC - 1] = (double)vibrated;",
        "    return GRAVELBED_OK;",
        "}",
        "",
        "/* Ensemble mean, interval and domain test of valid model inputs x; returns the warning bits. */",
        "static int evaluate(const double x[NFEAT], double *poros, double *lower, double *upper)",
        "{",
        "    double th[NHID], pm[NMEM], z[NFEAT], s, var = 0.0, best = -1.0, d2, dist, widen = 1.0, half;",
        "    int i, j, k, ierr = GRAVELBED_OK;",
        "    for (i = 0; i < NFEAT; ++i)",
        "        if (x[i] < X_LO[i] || x[i] > X_HI[i]) ierr = GRAVELBED_WARN_OUT_OF_RANGE;",
        "    for (j = 0; j < NHID; ++j) {",
        "        s = 0.0;",
        "        for (i = 0; i < NFEAT; ++i) s += x[i] * A_T[j * NFEAT + i];",
        "        th[j] = tanh(s + C_HID[j]);",
        "    }",
        "    for (k = 0; k < NMEM; ++k) {",
        "        s = 0.0;",
        "        for (j = k * NH; j < (k + 1) * NH; ++j) s += th[j] * B_MEMBER[j];",
        "        pm[k] = s + D_MEMBER[k];",
        "    }",
        "    s = 0.0;",
        "    for (k = 0; k < NMEM; ++k) s += pm[k];",
        "    *poros = s / NMEM;",
        "    for (k = 0; k < NMEM; ++k) var += (pm[k] - *poros) * (pm[k] - *poros);",
        "    for (i = 0; i < NFEAT; ++i) z[i] = (x[i] - X_MEAN[i]) / X_SCALE[i];",
        "    for (k = 0; k < NPTS; ++k) {",
        "        d2 = 0.0;",
        "        for (i = 0; i < NFEAT; ++i) {",
        "            double t = z[i] - PTS[k * NFEAT + i];",
        "            d2 += t * t;",
        "        }",
        "        if (best < 0.0 || d2 < best) best = d2;",
        "    }",
        "    dist = sqrt(best);",
        "    if (!(dist <= GRAVELBED_DOMAIN_THRESHOLD)) ierr += GRAVELBED_WARN_FAR;",
        "    if (GRAVELBED_DOMAIN_THRESHOLD > 0.0) widen = fmax(1.0, dist / GRAVELBED_DOMAIN_THRESHOLD);",
        "    half = Q_INTERVAL * (sqrt(var / NMEM) + TAU) * widen;",
        "    *lower = clamp(*poros - half, 0.0, 1.0);",
        "    *upper = clamp(*poros + half, 0.0, 1.0);",
        "    if (*poros < PORE_EPS || *poros > 1.0 - PORE_EPS) {",
        "        *poros = clamp(*poros, PORE_EPS, 1.0 - PORE_EPS);",
        "        ierr += GRAVELBED_WARN_CLIPPED;",
        "    }",
        "    return ierr;",
        "}",
        "",
        "static int fail(int ierr, double *poros, double *lower, double *upper)",
        "{",
        "    if (poros) *poros = NAN;",
        "    if (lower) *lower = NAN;",
        "    if (upper) *upper = NAN;",
        "    return ierr;",
        "}",
        "",
        "int gravelbed_descriptors_c(int nclass, const double *edges_mm, const double *mfrac,",
        "                            double friction, int vibrated, double *x)",
        "{",
        "    double d[NDESC];",
        "    int i, ierr;",
        "    if (x == 0) return GRAVELBED_ERR_NFRAC;",
        "    ierr = describe(nclass, edges_mm, mfrac, friction, vibrated, d);",
        "    for (i = 0; i < NFEAT; ++i) x[i] = ierr < 0 ? NAN : d[FEAT_SRC[i]];",
        "    return ierr;",
        "}",
        "",
        "int gravelbed_porosity_gsd_c(int nclass, const double *edges_mm, const double *mfrac,",
        "                             double friction, int vibrated, double *poros, double *lower,",
        "                             double *upper)",
        "{",
        "    double x[NFEAT];",
        "    int ierr;",
        "    if (poros == 0 || lower == 0 || upper == 0)",
        "        return fail(GRAVELBED_ERR_NFRAC, poros, lower, upper);",
        "    ierr = gravelbed_descriptors_c(nclass, edges_mm, mfrac, friction, vibrated, x);",
        "    if (ierr < 0) return fail(ierr, poros, lower, upper);",
        "    return evaluate(x, poros, lower, upper);",
        "}",
        "",
        "int gravelbed_porosity_descriptors_c(int nfeat, const double *x, double *poros, double *lower,",
        "                                     double *upper)",
        "{",
        "    double xx[NFEAT];",
        "    int i;",
    ]
    if s.frac_pos:
        src.append("    double total = 0.0;")
    src += [
        "    if (nfeat != NFEAT || x == 0 || poros == 0 || lower == 0 || upper == 0)",
        "        return fail(GRAVELBED_ERR_NFRAC, poros, lower, upper);",
        "    for (i = 0; i < NFEAT; ++i) {",
        "        if (!isfinite(x[i])) return fail(GRAVELBED_ERR_NONFINITE, poros, lower, upper);",
        "        xx[i] = x[i];",
        "    }",
    ]
    if s.frac_pos:
        src += [
            "    for (i = 0; i < NFRACIN; ++i)",
            "        if (xx[FRAC_POS[i]] < -NEG_TOL)",
            "            return fail(GRAVELBED_ERR_NEGATIVE, poros, lower, upper);",
            "    for (i = 0; i < NFRACIN; ++i) total += xx[FRAC_POS[i]];",
            "    if (total > 1.0 + GRAVELBED_FRACTION_SUM_TOL || total < 1.0 - GRAVELBED_FRACTION_SUM_TOL)",
            "        return fail(GRAVELBED_ERR_SUM, poros, lower, upper);",
            "    for (i = 0; i < NFRACIN; ++i) xx[FRAC_POS[i]] = pos(xx[FRAC_POS[i]]);",
        ]
    src += [
        "    return evaluate(xx, poros, lower, upper);",
        "}",
        "",
    ]
    key = hashlib.sha256(("\n".join(hdr) + "\n".join(src)).encode()).hexdigest()[:15]
    at = hdr.index(f"#define GRAVELBED_NFEAT {p}")
    hdr.insert(at, f"#define GRAVELBED_MODEL_KEY 0x{key}  /* ties this header to its .c */")
    at = src.index(f'#include "{header_name}"') + 1
    src[at:at] = [
        f"#if !defined(GRAVELBED_MODEL_KEY) || GRAVELBED_MODEL_KEY != 0x{key}",
        f'#error "{header_name} was generated from another model than this file: regenerate both"',
        "#endif",
    ]
    return "\n".join(hdr), "\n".join(src)
