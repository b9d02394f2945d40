"""Dependency-free Fortran 2008 and C99 source generated from a trained surrogate model
(``gravelbed export --format fortran|c``), for the porosity hook of a morphodynamic model (docs/coupling.md).

* :mod:`.spec`: the numbers and header comments a generated module holds, per model kind;
* :mod:`.emit`: the one emitter of literals, arrays and the module/header frames both kinds share;
* :mod:`.fortran`, :mod:`.c`: the per-plane model (class fractions in); :mod:`.fortran_sample`,
  :mod:`.c_sample`: the sample-level model (a GSD in the host model's classes); :func:`fortran_source` and
  :func:`c_sources` dispatch on the model's ``kind``;
* :mod:`.files`: :func:`write_fortran`, :func:`write_c` (atomic).
"""

from .c import c_sources
from .c_sample import sample_c_sources
from .files import write_c, write_fortran
from .fortran import fortran_source
from .fortran_sample import sample_fortran_source
from .spec import (
    ERROR_CODES,
    FRICTION_MAX,
    NEGATIVE_TOLERANCE,
    PERCENTILE_TOL,
    SAMPLE_CODES,
    SAMPLE_DESCRIPTORS,
    ExportSpec,
    SampleExportSpec,
    comment_text,
    export_spec,
    is_sample_model,
    sample_export_spec,
)

__all__ = [
    "NEGATIVE_TOLERANCE",
    "ERROR_CODES",
    "ExportSpec",
    "export_spec",
    "comment_text",
    "fortran_source",
    "c_sources",
    "write_fortran",
    "write_c",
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
