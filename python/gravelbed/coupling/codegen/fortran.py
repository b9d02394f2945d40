"""Dependency-free Fortran 2008 and C99 source generated from a trained surrogate model.

``gravelbed export --format fortran MODEL.json -o gravelbed_porosity.f90`` (or ``--format c`` for
``gravelbed_porosity.h`` + ``.c``) writes a module that reproduces :meth:`PortableModel.predict
<gravelbed.learn.portable.PortableModel.predict>` — input standardisation, the ensemble mean, the physical
guard — and, when the model carries one, the calibrated interval half-width of
:meth:`PortableModel.predict_details <gravelbed.learn.portable.PortableModel.predict_details>`, so that a
morphodynamic model can call the surrogate from its porosity hook (Delft3D ``getporosity``, SCHISM
``sed_comp_poro_noncoh``, CROCO/MUSTANG ``MUSTANGV2_comp_poro_mixsed``; see docs/coupling.md).

The weights are the folded network of :func:`gravelbed.learn.evaluator.fold_network` (y = tanh(x·A + c)·B + d,
the form ``PortableModel`` evaluates), printed with 17 significant digits, which round-trips every IEEE
double exactly, so the generated code and Python differ by summation order and ``tanh`` rounding only.

API of the generated code (identical in both languages; the C header also declares the ``bind(c)``
entries of the Fortran module):

* ``gravelbed_porosity(nfrac, mfrac, poros, ierr [, location])`` (Fortran) — the argument order and
  intents of Delft3D's ``getporosity(this, mfrac, poros)`` plus the count and an error code.
  ``mfrac`` holds the model's class fractions in its ``fraction_features`` order (listed, with the
  class edges, in the generated file's header). ``location`` (m) exists only when the model takes the
  paper's plane location; when omitted it is ``GRAVELBED_DEFAULT_LOCATION``:
  :func:`gravelbed.learn.portable.default_location` (the middle of the training range, the default of every
  command) unless ``export --default-location`` set another value inside it.
* ``ierr = gravelbed_porosity_c(nfrac, mfrac, &poros)`` (C / ``bind(c)``), ``gravelbed_porosity_at_c``
  with the location, and ``gravelbed_porosity_interval[_at]_c`` with the half-width.
* ``ierr``: 0 ok; ≥ 1 a warning bit set, the value is still returned (1: an input outside the training
  range, 2: the porosity was clipped to [1e-6, 1 − 1e-6]); < 0 an error and ``poros`` is a quiet NaN
  (−1 nfrac mismatch, −2 NaN/inf input, −3 a fraction below −1e-12, −4 fractions not summing to 1 within
  the model's tolerance, the same ±1e-3 check as Python's).

A sample-level model (``kind: "sample"``, issue 12's v2; the default of ``gravelbed export``) has inputs
computed from a whole grain size distribution, not class fractions: :mod:`.fortran_sample`
writes its module (entries taking the host model's class edges and fractions, the applicability domain
embedded, a warning bit 4 outside it); :func:`fortran_source`, :func:`c_sources` and the writers below
dispatch to it on the model's ``kind``.
"""

from __future__ import annotations

from ...learn.portable import _PORE_EPS
from .emit import (
    FORTRAN_MODULE_END,
    _f,
    _f_array,
    fortran_ensemble_mean_var,
    fortran_module_head,
    fortran_nan_return,
)
from .fortran_sample import sample_fortran_source
from .spec import ERROR_CODES, NEGATIVE_TOLERANCE, _sample, export_spec, header_comment

__all__ = ["fortran_source"]


def fortran_source(model, default_location: float | None = None) -> str:
    """Fortran 2008 module ``gravelbed_porosity_mod`` for ``model`` (a path or a PortableModel); a
    sample-level model gets the API of :mod:`.fortran_sample`."""
    sample = _sample(model, default_location)
    if sample is not None:
        return sample_fortran_source(*sample)
    s = spec = export_spec(model, default_location)
    has_loc = s.loc_pos is not None
    p, H, K = len(s.features), s.n_hidden_total, s.n_members
    nf = len(s.fractions)
    public = ["  public :: gravelbed_porosity, gravelbed_porosity_c"]
    if has_loc:
        public.append("  public :: gravelbed_porosity_at_c")
    if s.interval:
        public.append("  public :: gravelbed_porosity_interval, gravelbed_porosity_interval_c")
        if has_loc:
            public.append("  public :: gravelbed_porosity_interval_at_c")
    L = fortran_module_head(header_comment(spec, "!"), public)
    L += [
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
        *fortran_nan_return("ierr < 0", ["poros"]),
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
            *fortran_nan_return("ierr < 0", ["poros", "halfwidth"]),
            "    call hidden(x, th)",
            *fortran_ensemble_mean_var(),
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
        *fortran_nan_return("nfrac /= GRAVELBED_NFRAC", ["poros"], "GRAVELBED_ERR_NFRAC"),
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
            *fortran_nan_return("nfrac /= GRAVELBED_NFRAC", ["poros"], "GRAVELBED_ERR_NFRAC"),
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
                *fortran_nan_return(
                    "nfrac /= GRAVELBED_NFRAC", ["poros", "halfwidth"], "GRAVELBED_ERR_NFRAC"
                ),
                "    call gravelbed_porosity_interval(GRAVELBED_NFRAC, mfrac(1:GRAVELBED_NFRAC), poros, "
                f"halfwidth, e{', location' if at else ''})",
                "    ierr = int(e, c_int)",
                f"  end function {nm}",
            ]
    L += FORTRAN_MODULE_END
    return "\n".join(L)
