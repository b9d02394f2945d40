"""Read users' grain-size samples from CSV or XLSX files into
:class:`gravelbed.grains.sample.GrainSizeSample`.

Layouts (``layout=`` / ``gravelbed porosity --layout``; ``auto`` detects them from the column names):

* ``sieve``: a size column (sieve aperture) and the **mass retained** on each sieve (or the % retained),
  one column per sample (wide) or ``sample, size, mass`` rows (long). The pan is a row whose size cell
  is 0, a word such as ``pan``, ``receiver``, ``bottom pan``, ``Auffangschale``, or ``<0.063`` /
  ``Pan (<0.063 mm)``. A ``Total`` (``Sum``, ``Summe``, ``Gesamt``) row is checked against the sum of the
  masses: a mismatch larger than :data:`TOTAL_REL_TOL` is an error naming both numbers. A blank mass cell on
  a sieve or pan row is an error naming the row and the column (write 0, or a dash, for an empty sieve).
* ``finer``: a size column and the **% finer** (% passing; fractions 0–1 are accepted when no value
  exceeds 1), wide or long (``sample, size, finer``). A cumulative % *retained* column is taken as
  100 − % passing.
* ``classes``: ``lower`` and ``upper`` class edges and a fraction, percentage or mass per class, wide or
  long (``sample, lower, upper, value``). Values summing to 1 (± 1e-3) are fractions, to 100 (± 0.1)
  percentages; anything else is taken as masses and normalised, with a warning.
* ``diameters``: a representative diameter per class and its fraction (explicit ``layout`` only).
* ``percentiles``: one row per sample, a ``sample`` column and ``D16``, ``D50``, ``D84`` … columns
  (at least two), or long rows ``sample, percentile, size``. A log-normal is fitted
  (:meth:`GrainSizeSample.from_percentiles`: a given D50 is kept exactly, the misfit is reported).

Column headers go through one normaliser (:func:`classify_header`): case, blanks, brackets and the unit
— ``(mm)``, ``[mm]``, ``_mm``, ``in mm``, ``µm``/``um``/``micron``, ``cm``, ``phi``/``φ``, ``g``/``kg``,
``%`` — are separated from the words, and the words name the column's role in English or German:
``Sieve size (mm)``, ``Sieve size [mm]``, ``Grain size (mm)``, ``Sieve opening (mm)``, ``Siebweite (mm)``,
``Maschenweite [mm]`` are sizes; ``Mass retained (g)``, ``Rückstand [g]`` masses; ``% passing``,
``Percent finer``, ``Durchgang [%]`` % finer; ``% retained`` and ``Cumulative % retained`` as they say.
A lab sheet that holds one sample in several columns (mass, % retained, % passing) is one sample, read
from its masses, named after the file. Sizes are in mm unless the unit says otherwise (converted).

A table may sit below title rows (lab name, project, date): the header row is the first row, among the
first 60, that has a size column (or D-percentile or class-edge columns) and numbers below it;
``header_row`` (1-based, as a spreadsheet numbers rows) or ``skip_rows`` set it. The table ends at the
first empty row. ``sheet="*"`` reads every sheet that holds a table. Autodetection never guesses between
sieve masses and % finer when the numbers fit both: it raises a ``ValueError`` that says to pass the
layout. Every error names the file, the column or sample and what was expected.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

from ...grains.sample import GrainSizeSample, GrainSizeWarning
from .files import (
    ALL_SHEETS,
    HEADER_SEARCH_ROWS,
    _header_ok,
    _nonempty,
    _raw_xlsx,
    expand_paths,
    read_table,
    sheet_names,
)
from .headers import Header, classify_header
from .layouts import LAYOUTS, TOTAL_REL_TOL, samples_from_frame

__all__ = [
    "LAYOUTS",
    "TOTAL_REL_TOL",
    "Header",
    "classify_header",
    "expand_paths",
    "read_samples",
    "read_many",
    "read_table",
    "samples_from_frame",
    "sheet_names",
]


def read_samples(
    path: str | os.PathLike,
    layout: str = "auto",
    sheet: str | int | None = None,
    percentile_method: str = "lognormal",
    header_row: int | None = None,
    skip_rows: int | None = None,
) -> list[GrainSizeSample]:
    """All samples in a CSV/XLSX file (see the module docstring for the layouts). Each sample records the
    file in ``GrainSizeSample.file``; a sheet with one sample and no sample name is named after the file.

    ``sheet="*"`` reads every sheet of a workbook that holds a table (a lab workbook with one sheet per
    sample): a sheet's only unnamed sample is named after the sheet, and sheets without a size,
    percentile or class-edge header (a cover sheet, a chart) are skipped with a :class:`GrainSizeWarning`.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.csv`` or ``.xlsx``/``.xlsm`` file. Sizes in the file are in mm unless its header names
        another unit (µm, cm, φ; converted, see the module docstring).
    layout : str
        One of :data:`LAYOUTS`: ``"sieve"``, ``"finer"``, ``"classes"``, ``"diameters"``,
        ``"percentiles"``, or ``"auto"`` (from the column names).
    sheet : str or int, optional
        Workbook sheet by name or 0-based index (default the first), or ``"*"`` for every sheet.
    percentile_method : {"lognormal", "interpolate"}
        How a percentile table becomes a curve (:meth:`GrainSizeSample.from_percentiles`).
    header_row : int, optional
        1-based row of the column names (default: found in the first rows).
    skip_rows : int, optional
        Rows before the column names (``header_row - 1``); give one of the two at most.

    Returns
    -------
    list of GrainSizeSample
        The samples (diameters in mm), in file order, each with ``file`` set.

    Raises
    ------
    OSError
        If the file does not exist.
    ValueError
        For an unreadable or empty file, an unknown type or sheet, a table that fits no layout (or two),
        or a bad value; the message names the file, the column or sample and what was expected.
    RuntimeError
        If an XLSX file is given and openpyxl is not installed.
    """
    p = Path(path)
    if sheet == ALL_SHEETS:
        if p.suffix.lower() not in (".xlsx", ".xlsm"):
            raise ValueError(f"{p}: --sheet '*' (every sheet) is for XLSX workbooks, this is not one")
        out: list[GrainSizeSample] = []
        for name in sheet_names(p):
            rows = _raw_xlsx(p, name)
            if header_row is None and skip_rows is None:
                if not any(len(_nonempty(r)) >= 2 and _header_ok(r) for r in rows[:HEADER_SEARCH_ROWS]):
                    warnings.warn(
                        f"{p}, sheet {name!r}: no sample table, skipped", GrainSizeWarning, stacklevel=2
                    )
                    continue
            df = read_table(p, name, header_row, skip_rows)
            ss = samples_from_frame(
                df,
                layout,
                source=f"{p}, sheet {name!r}",
                percentile_method=percentile_method,
                default_name=name,
            )
            out.extend(dataclasses.replace(s, file=str(p)) for s in ss)
        if not out:
            raise ValueError(f"{p}: no sheet holds a sample table")
        names = [s.name for s in out]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"{p}: sample names must be unique across the sheets, repeated: {dup}")
        return out
    df = read_table(p, sheet, header_row, skip_rows)
    out = samples_from_frame(
        df, layout, source=str(p), percentile_method=percentile_method, default_name=p.stem
    )
    return [dataclasses.replace(s, file=str(p)) for s in out]


def read_many(
    paths,
    layout: str = "auto",
    sheet: str | int | None = None,
    percentile_method: str = "lognormal",
    header_row: int | None = None,
    skip_rows: int | None = None,
) -> list[GrainSizeSample]:
    """The samples of several files (globs expanded, :func:`expand_paths`). With more than one file each
    sample name is prefixed by its file's stem (``bar.xlsx`` sample ``S1`` → ``bar/S1``; a file's only
    unnamed sample is just ``bar``); names must end up unique. Every file is read before any is used.

    Parameters
    ----------
    paths : str, os.PathLike or iterable of them
        Files or glob patterns (``"lab/*.xlsx"``).
    layout, sheet, percentile_method, header_row, skip_rows
        As :func:`read_samples`, for every file.

    Returns
    -------
    list of GrainSizeSample
        The samples of all files (diameters in mm), in the order of the expanded paths.

    Raises
    ------
    OSError
        If a file does not exist or a pattern matches none.
    ValueError
        If no file is given, sample names repeat across the files, or as :func:`read_samples`.
    """
    files = expand_paths(paths)
    if not files:
        raise ValueError("no sample files given")
    out: list[GrainSizeSample] = []
    for f in files:
        ss = read_samples(f, layout, sheet, percentile_method, header_row, skip_rows)
        if len(files) > 1:
            ss = [s if s.name == f.stem else dataclasses.replace(s, name=f"{f.stem}/{s.name}") for s in ss]
        out.extend(ss)
    names = [s.name for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"sample names must be unique across the files, repeated: {dup}")
    return out
