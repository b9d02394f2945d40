"""The one emitter both kinds of generated module are written with: number literals and arrays in each
language, the frame of the Fortran module and of the C header/source pair (with the key that ties a header
to its .c), the Fortran block that returns quiet NaNs with an error code, and the ensemble's output layer
(members, mean, spread) that both model kinds evaluate, in each language. The routines themselves are in
:mod:`.fortran`, :mod:`.fortran_sample`, :mod:`.c` and :mod:`.c_sample`."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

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


def _c(v: float) -> str:
    return f"{float(v):.16e}"


def _c_array(decl: str, values, per_line: int = 3) -> list[str]:
    vals = [_c(v) for v in np.asarray(values, dtype=np.float64).ravel()]
    rows = [", ".join(vals[i : i + per_line]) for i in range(0, len(vals), per_line)]
    return [f"{decl} = {{", *[f"    {r}," for r in rows], "};"]


# ----------------------------------------------------------------------------------- Fortran frame


def fortran_module_head(header: list[str], public: list[str]) -> list[str]:
    """The top of ``gravelbed_porosity.f90`` down to the ``dp`` kind: title line, the ``!`` header comment,
    the module statement with its ``use``/``implicit none``/``private`` lines and the ``public ::`` lines
    of the routines (``public``, each a full line)."""
    return [
        "! gravelbed_porosity.f90 - Fortran 2008, no dependencies (ISO_C_BINDING, IEEE_ARITHMETIC).",
        *header,
        "module gravelbed_porosity_mod",
        "  use, intrinsic :: iso_c_binding, only: c_double, c_int",
        "  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite, ieee_value, ieee_quiet_nan",
        "  implicit none",
        "  private",
        *public,
        "",
        "  integer, parameter, public :: dp = c_double",
    ]


#: the last lines of the Fortran module
FORTRAN_MODULE_END = ["", "end module gravelbed_porosity_mod", ""]


def fortran_nan_return(condition: str, outputs: list[str], ierr: str | None = None) -> list[str]:
    """``if (condition) then``: the first of ``outputs`` becomes a quiet NaN and the others copy it, ``ierr``
    is set to the code ``ierr`` (None: left as it is) and the routine returns; at routine-body indent."""
    first, *rest = outputs
    return [
        f"    if ({condition}) then",
        f"      {first} = ieee_value({first}, ieee_quiet_nan)",
        *[f"      {o} = {first}" for o in rest],
        *([f"      ierr = {ierr}"] if ierr is not None else []),
        "      return",
        "    end if",
    ]


def fortran_ensemble_mean_var() -> list[str]:
    """The output layer of the ensemble: member ``k``'s porosity ``pm(k)`` from its ``NH`` hidden units
    ``th``, their mean ``poros`` and the sum of squared deviations ``var`` (the interval's spread), at
    routine-body indent; the routine declares ``th``, ``pm``, ``s``, ``var``, ``j`` and ``k``."""
    return [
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
    ]


# ------------------------------------------------------------------------------------------ C frame


def c_header(header_name: str, comment: list[str], defines: list[str], prototypes: list[str]) -> list[str]:
    """The lines of the C header: title, ``comment`` (a ``//`` header comment, turned into ``/* */`` lines),
    include guard, ``extern "C"`` for C++, the ``#define`` lines ``defines``, then ``prototypes`` (with the
    comment line before them)."""
    guard = "GRAVELBED_POROSITY_H"
    return [
        f"/* {header_name} - C99 interface of a gravelbed porosity surrogate (also declares the bind(c)",
        "   entries of the Fortran module generated from the same model). */",
        *[("/*" + line[2:] + " */") if line.startswith("//") else line for line in comment],
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        *defines,
        "",
        *prototypes,
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        f"#endif /* {guard} */",
        "",
    ]


def c_source_head(header_name: str) -> list[str]:
    """The first lines of the .c file: title, the ``#include`` of its header and of ``<math.h>``."""
    return [
        f"/* {Path(header_name).with_suffix('.c').name} - C99, no dependencies but libm."
        " Generated by `gravelbed export`. */",
        f'#include "{header_name}"',
        "",
        "#include <math.h>",
        "",
    ]


def c_ensemble_mean_var() -> list[str]:
    """The output layer of the ensemble in C: ``pm[k]`` per member from the hidden units ``th``, the mean
    ``*poros`` and the sum of squared deviations ``var`` (declared 0.0 by the routine, with ``s``, ``j`` and
    ``k``), at function-body indent."""
    return [
        "    for (k = 0; k < NMEM; ++k) {",
        "        s = 0.0;",
        "        for (j = k * NH; j < (k + 1) * NH; ++j) s += th[j] * B_MEMBER[j];",
        "        pm[k] = s + D_MEMBER[k];",
        "    }",
        "    s = 0.0;",
        "    for (k = 0; k < NMEM; ++k) s += pm[k];",
        "    *poros = s / NMEM;",
        "    for (k = 0; k < NMEM; ++k) var += (pm[k] - *poros) * (pm[k] - *poros);",
    ]


def tie_pair(hdr: list[str], src: list[str], header_name: str, before: str) -> tuple[str, str]:
    """(header, source) text with ``GRAVELBED_MODEL_KEY`` (15 hex digits of the SHA-256 of both) defined in
    the header before the line ``before`` and checked after the source's ``#include``: the pair is one
    unit, and a header beside the source of another model is a compile error, not a wrong answer."""
    key = hashlib.sha256(("\n".join(hdr) + "\n".join(src)).encode()).hexdigest()[:15]
    hdr = list(hdr)
    src = list(src)
    hdr.insert(hdr.index(before), f"#define GRAVELBED_MODEL_KEY 0x{key}  /* ties this header to its .c */")
    at = src.index(f'#include "{header_name}"') + 1
    src[at:at] = [
        f"#if !defined(GRAVELBED_MODEL_KEY) || GRAVELBED_MODEL_KEY != 0x{key}",
        f'#error "{header_name} was generated from another model than this file: regenerate both"',
        "#endif",
    ]
    return "\n".join(hdr), "\n".join(src)
