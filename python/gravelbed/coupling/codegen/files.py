"""Writing generated source to disk, atomically: the Fortran module, or the C header and source together
(both or neither)."""

from __future__ import annotations

from pathlib import Path

from ...io.atomic import atomic_write_many, atomic_write_text
from .c import c_sources
from .fortran import fortran_source

__all__ = ["write_fortran", "write_c"]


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
