"""Writing generated source to disk, atomically: the Fortran module, or the C header and source together
(both or neither)."""

from __future__ import annotations

from pathlib import Path

from ...io.atomic import atomic_write_many, atomic_write_text
from .c import c_sources
from .fortran import fortran_source

__all__ = ["FORTRAN_SUFFIXES", "write_fortran", "write_c"]

#: suffixes of free-form Fortran source (the generated module is free-form Fortran 2008)
FORTRAN_SUFFIXES = (".f90", ".f95", ".f03", ".f08")


def write_fortran(model, output, default_location: float | None = None) -> Path:
    """Write the Fortran module to ``output`` (atomically; a free-form Fortran suffix: .f90, .f95, .f03,
    .f08, in either case); returns the path."""
    out = Path(output)
    if out.suffix.lower() not in FORTRAN_SUFFIXES:  # x.c got a Fortran module, which a C build then broke on
        raise ValueError(
            f"output: {str(out)!r} must end in one of {', '.join(FORTRAN_SUFFIXES)} (free-form Fortran)"
        )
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
