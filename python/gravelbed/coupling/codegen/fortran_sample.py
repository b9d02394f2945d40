"""Fortran 2008 and C99 source for a *sample-level* surrogate (issue 12, "v2"; ``kind: "sample"``).

A per-plane model reads class fractions in its own classes (:mod:`gravelbed.coupling.codegen`); a sample-level
model reads scale-free descriptors of the whole grain size distribution (:mod:`gravelbed.learn.features`). So
the generated module takes the sediment classes of the host model as they are — ``nclass`` classes, their
``nclass + 1`` edges in mm and their mass fractions — and computes the descriptors itself, exactly as
:class:`gravelbed.grains.sample.GrainSizeSample` does for ``GrainSizeSample.from_class_fractions(edges,
fractions)`` (percentiles log-linear between class edges, ``np.interp`` of the % finer curve in log D for
the fraction finer than a size and the ½-φ class fractions), then evaluates the ensemble and the
applicability domain as :meth:`PortableModel.predict_details <gravelbed.learn.portable.PortableModel.
predict_details>` does: the interval half-width q·(σ + τ) — σ the model's error scale exp(clip(a + w·x,
min, max)) where its interval has one, else the ensemble spread — is widened by max(1, distance /
threshold), the distance being the standardised Euclidean distance to the nearest training point.

Every input of the model must be one of :data:`SAMPLE_DESCRIPTORS` (the union of both feature sets of
:data:`gravelbed.learn.features.FEATURE_SETS`); the generated code computes all of them and gathers the
model's inputs in the model's order, so either feature set (or any subset, in any order) exports. What is
printed into the code from the model file is numbers only (17 significant digits: every double round-trips)
and, in comments, :func:`gravelbed.coupling.codegen.comment_text` of free text; input names are matched
against :data:`SAMPLE_DESCRIPTORS` and the known name is printed.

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

from pathlib import Path

from ...grains.descriptors import PSI_EDGES
from ...grains.sample import FRACTION_SUM_TOL as GSD_SUM_TOL
from ...learn.features import DEFAULT_FRICTION
from ...learn.portable import _PORE_EPS, PortableModel
from .emit import (
    FORTRAN_MODULE_END,
    _f,
    _f_array,
    fortran_ensemble_mean_var,
    fortran_module_head,
    fortran_nan_return,
)
from .spec import (
    _NEG_TOL,
    _PCT,
    FRICTION_MAX,
    PERCENTILE_TOL,
    SAMPLE_CODES,
    SAMPLE_DESCRIPTORS,
    sample_export_spec,
    sample_header_comment,
)

__all__ = ["sample_fortran_source"]


def sample_fortran_source(model: PortableModel, src_path: Path | None = None) -> str:
    """Fortran 2008 module ``gravelbed_porosity_mod`` for a sample-level model."""
    s = sample_export_spec(model, src_path)
    p, H, K, npts = len(s.features), s.n_hidden_total, s.n_members, s.n_points
    nd = len(SAMPLE_DESCRIPTORS)
    lv, q, tau = s.interval
    public = [
        "  public :: gravelbed_porosity_gsd, gravelbed_porosity_descriptors, gravelbed_descriptors",
        "  public :: gravelbed_porosity_gsd_c, gravelbed_porosity_descriptors_c, gravelbed_descriptors_c",
    ]
    L = fortran_module_head(sample_header_comment(s, "!"), public)
    L += [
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
    if s.interval_scale is not None:
        a, w, lo, hi = s.interval_scale
        L.append("  ! error scale of the interval: exp(min(max(S0 + sum(S_W * x), S_MIN), S_MAX))")
        L.append(f"  real(dp), parameter :: S0 = {_f(a)}, S_MIN = {_f(lo)}, S_MAX = {_f(hi)}")
        L += _f_array("S_W", w)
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
        *fortran_ensemble_mean_var(),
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
        *(
            ["    half = Q_INTERVAL * (sqrt(var / NMEM) + TAU) * widen"]
            if s.interval_scale is None
            else [
                "    s = S0 + sum(S_W * x)",
                "    if (ierr /= GRAVELBED_OK) s = S_MAX  ! outside the domain: the largest training scale",
                "    half = Q_INTERVAL * (exp(min(max(s, S_MIN), S_MAX)) + TAU) * widen",
            ]
        ),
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
        *fortran_nan_return("ierr < 0", ["x"]),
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
        *fortran_nan_return("ierr < 0", ["poros", "lower", "upper"]),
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
        *fortran_nan_return("nclass < 1", ["poros", "lower", "upper"], "GRAVELBED_ERR_NFRAC"),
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
        *fortran_nan_return("nfeat /= NIN", ["poros", "lower", "upper"], "GRAVELBED_ERR_NFRAC"),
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
        *fortran_nan_return("nclass < 1", ["x"], "GRAVELBED_ERR_NFRAC"),
        "    call gravelbed_descriptors(int(nclass), edges_mm(1:nclass + 1), mfrac(1:nclass), x, e, &",
        "                               friction, int(vibrated))",
        "    ierr = int(e, c_int)",
        "  end function gravelbed_descriptors_c",
    ]
    L += FORTRAN_MODULE_END
    return "\n".join(L)
