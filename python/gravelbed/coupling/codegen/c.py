"""C99 source (``gravelbed_porosity.h`` + ``.c``) of a per-plane surrogate model, the same API as the Fortran
module of :mod:`.fortran` (whose ``bind(c)`` entries the header also declares); a sample-level model gets
the API of :mod:`.c_sample`."""

from __future__ import annotations

from ...learn.portable import _PORE_EPS
from .c_sample import sample_c_sources
from .emit import _c, _c_array, c_ensemble_mean_var, c_header, c_source_head, tie_pair
from .spec import (
    ERROR_CODES,
    NEGATIVE_TOLERANCE,
    ExportSpec,
    _sample,
    comment_text,
    export_spec,
    header_comment,
)

__all__ = ["c_sources"]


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
    sample-level model gets the API of :mod:`.c_sample`."""
    if not header_name.isprintable() or any(ch in header_name for ch in '"\\*?/'):
        raise ValueError(
            f"output: header name {comment_text(header_name)!r} is printed into an #include and a comment; "
            "it may not hold a quote, backslash, '*', '?', '/' or a control character"
        )
    sample = _sample(model, default_location)
    if sample is not None:
        return sample_c_sources(sample[0], header_name, sample[1])
    s = export_spec(model, default_location)
    has_loc = s.loc_pos is not None
    p, H, K = len(s.features), s.n_hidden_total, s.n_members
    nf = len(s.fractions)
    defines = [
        f"#define GRAVELBED_NFRAC {nf}",
        f"#define GRAVELBED_HAS_LOCATION {1 if has_loc else 0}",
        f"#define GRAVELBED_HAS_INTERVAL {1 if s.interval else 0}",
    ]
    if has_loc:
        defines.append(f"#define GRAVELBED_DEFAULT_LOCATION {_c(s.default_location)}")
    if s.interval:
        defines.append(f"#define GRAVELBED_INTERVAL_LEVEL {_c(s.interval[0])}")
    defines.append(f"#define GRAVELBED_FRACTION_SUM_TOL {_c(s.sum_tol)}")
    defines += [f"#define {name} ({v})" for name, v, _ in ERROR_CODES]
    prototypes = [
        "/* Each returns ierr (see above); poros (and halfwidth) is a quiet NaN when ierr < 0. */",
        *_c_prototypes(s),
    ]
    hdr = c_header(header_name, header_comment(s, "//"), defines, prototypes)
    src = [
        *c_source_head(header_name),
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
            *c_ensemble_mean_var(),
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
    return tie_pair(hdr, src, header_name, f"#define GRAVELBED_NFRAC {nf}")
