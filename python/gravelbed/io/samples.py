"""Read users' grain-size samples from CSV or XLSX files into
:class:`gravelbed.grains.sample.GrainSizeSample`.

Layouts (``layout=`` / ``gravelbed porosity --layout``; ``auto`` detects them from the column names):

* ``sieve``: a size column (sieve aperture) and the **mass retained** on each sieve (or the % retained),
  one column per sample (wide) or ``sample, size, mass`` rows (long). The pan is a row whose size cell
  is 0, a word such as ``pan``, ``receiver``, ``bottom pan``, ``Auffangschale``, or ``<0.063`` /
  ``Pan (<0.063 mm)``. A ``Total`` (``Sum``, ``Summe``, ``Gesamt``) row is checked against the sum of the
  masses: a mismatch larger than :data:`TOTAL_REL_TOL` is an error naming both numbers.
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

import csv
import dataclasses
import glob
import io
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..grains.sample import FRACTION_SUM_TOL, GrainSizeSample, GrainSizeWarning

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

LAYOUTS = ("auto", "sieve", "finer", "classes", "diameters", "percentiles")

# A "Total" row may differ from the sum of the masses by this fraction of the total: lab sheets round each
# mass to 0.1 g (or 0.01 g), so ten to twenty rows carry at most ~1 g of rounding on a few kg; 0.1 % is
# well above that and well below a real bookkeeping error (a row missed or typed twice).
TOTAL_REL_TOL = 1e-3
HEADER_SEARCH_ROWS = 60

# ------------------------------------------------------------------------------------------------
# header normaliser

_UNITS = {
    "mm": "mm",
    "millimetre": "mm",
    "millimeter": "mm",
    "cm": "cm",
    "um": "um",
    "micron": "um",
    "microns": "um",
    "micrometre": "um",
    "micrometer": "um",
    "micrometres": "um",
    "micrometers": "um",
    "phi": "phi",
    "g": "g",
    "gram": "g",
    "grams": "g",
    "kg": "kg",
    "mg": "mg",
    "%": "%",
    "percent": "%",
    "pct": "%",
    "prozent": "%",
    "fraction": "fraction",
}
_SIZE_WORDS = {
    "size",
    "grainsize",
    "sievesize",
    "grain",
    "particle",
    "aperture",
    "sieve",
    "sieves",
    "opening",
    "mesh",
    "meshsize",
    "diameter",
    "d",
    "phi",
    "nominal",
    "nominale",
    "siebweite",
    "maschenweite",
    "sieb",
    "korngroesse",
    "korndurchmesser",
    "korn",
    "groesse",
    "durchmesser",
}
_NUMBER_WORDS = {"no", "nr", "number", "num", "#"}  # "Sieve No." holds ASTM sieve numbers, not sizes
_FINER_WORDS = {"finer", "passing", "pass", "passed", "durchgang", "siebdurchgang", "unterkorn"}
_RETAINED_WORDS = {"retained", "rueckstand", "siebrueckstand", "residue", "on"}
_MASS_WORDS = {"mass", "weight", "wt", "masse", "gewicht"}
_CUM_WORDS = {"cumulative", "cum", "kumulativ", "kumuliert", "summe", "sum"}
_SAMPLE_WORDS = ({"sample"}, {"samples"}, {"name"}, {"id"}, {"sample", "id"}, {"sample", "name"})
_SAMPLE_WORDS += ({"station"}, {"probe"}, {"probenname"}, {"probe", "nr"})
_LOWER_WORDS = {"lower", "lo", "from", "dmin", "min", "von"}
_UPPER_WORDS = {"upper", "hi", "to", "dmax", "max", "bis"}
_EDGE_WORDS = {"edge", "bound", "limit", "class", "size", "d", "grenze"}
_VALUE_WORDS = ({"value"}, {"fraction"}, {"percent"}, {"frac"}, {"share"})
_PCTCOL_WORDS = ({"percentile"}, {"p"}, {"pct"})

ROLES = ("size", "lower", "upper", "sample", "percentile", "pcol", "finer", "retained", "pct_retained")
ROLES += ("cum_retained", "value", "sieve_number", "other")


@dataclass(frozen=True)
class Header:
    """What a column header says: ``role`` (one of :data:`ROLES`), ``unit`` (``mm``, ``um``, ``cm``,
    ``phi``, ``g``, ``kg``, ``mg``, ``%``, ``fraction`` or ``None``) and, for a ``D<p>`` column, ``p``."""

    name: str
    role: str
    unit: str | None = None
    p: float | None = None


def _fold(s: str) -> str:
    s = str(s).strip().lower()
    for a, b in (("µ", "u"), ("μ", "u"), ("φ", " phi "), ("ö", "oe"), ("ü", "ue"), ("ä", "ae"), ("ß", "ss")):
        s = s.replace(a, b)
    return s


def _tokens(name) -> tuple[list[str], str | None]:
    """(words, unit) of a column header."""
    s = _fold(name)
    unit = None
    # a unit in brackets anywhere: (mm), [g], {µm}; "in mm"
    for m in re.finditer(r"[\(\[\{]\s*([^\)\]\}]*?)\s*[\)\]\}]", s):
        u = m.group(1).replace(" ", "")
        if u in _UNITS:
            unit = unit or _UNITS[u]
    s = re.sub(r"[\(\[\{]\s*([^\)\]\}]*?)\s*[\)\]\}]", r" \1 ", s)
    s = s.replace("%", " % ").replace("#", " # ")
    toks = [t for t in re.split(r"[\s_\-\.,:;/\\=]+", s) if t]
    words: list[str] = []
    for i, t in enumerate(toks):
        if t == "in" and i + 1 < len(toks) and toks[i + 1] in _UNITS:
            continue
        if t in _UNITS and (t != "g" or words or i > 0) and (t != "phi" or words):
            unit = unit or _UNITS[t]
            if t in ("%", "percent", "fraction"):
                words.append(t if t != "%" else "percent")
            continue
        # "size_mm", "d50mm", "aperture_um" written as one token
        m = re.match(r"^([a-z]+?)(mm|um|phi)$", t)
        if m and m.group(1) in _SIZE_WORDS | {"aperture", "diameter", "size"}:
            unit = unit or _UNITS[m.group(2)]
            t = m.group(1)
        words.append(t)
    return words, unit


def classify_header(name) -> Header:
    """The role and unit of a column header (see the module docstring)."""
    words, unit = _tokens(name)
    ws = set(words)
    n = str(name)
    if not words:
        return Header(n, "other", unit)
    if any(ws == w for w in _SAMPLE_WORDS):
        return Header(n, "sample", unit)
    joined = "".join(w for w in words if w not in ("percent",))
    m = re.match(r"^d(\d+(?:\.\d+)?)(mm|um|phi)?$", joined)
    if m:
        return Header(n, "percentile", unit or (m.group(2) and _UNITS[m.group(2)]), float(m.group(1)))
    if any(ws == w for w in _PCTCOL_WORDS):
        return Header(n, "pcol", unit)
    if words[0] in _LOWER_WORDS and ws - {words[0]} <= _EDGE_WORDS:
        return Header(n, "lower", unit)
    if words[0] in _UPPER_WORDS and ws - {words[0]} <= _EDGE_WORDS:
        return Header(n, "upper", unit)
    if ws & _FINER_WORDS:
        return Header(n, "finer", unit)
    if ws & _RETAINED_WORDS and ws & _CUM_WORDS:
        return Header(n, "cum_retained", unit)
    if ws & (_RETAINED_WORDS | _MASS_WORDS):
        pct = unit in ("%", "fraction") or "percent" in ws
        return Header(n, "pct_retained" if pct else "retained", unit)
    if ws == {"cumulative"} or ws == {"cumulative", "percent"}:
        return Header(n, "finer", unit)
    if ws & _NUMBER_WORDS and ws & {"sieve", "mesh", "sieb"}:
        return Header(n, "sieve_number", unit)
    if ws <= _SIZE_WORDS and "percent" not in ws:
        if "phi" in ws:
            unit = "phi"
        return Header(n, "size", unit)
    if any(ws == w for w in _VALUE_WORDS):
        return Header(n, "value", unit)
    return Header(n, "other", unit)


def _size_conv(h: Header, where: str):
    """A function turning the column's numbers into mm."""
    u = h.unit
    if u in (None, "mm"):
        return lambda v: np.asarray(v, dtype=np.float64)
    if u == "um":
        return lambda v: np.asarray(v, dtype=np.float64) * 1e-3
    if u == "cm":
        return lambda v: np.asarray(v, dtype=np.float64) * 10.0
    if u == "phi":
        return lambda v: np.exp2(-np.asarray(v, dtype=np.float64))
    raise ValueError(f"{where}: column {h.name!r} holds sizes but its unit is {u!r} (use mm, µm, cm or phi)")


# ------------------------------------------------------------------------------------------------
# files


def expand_paths(paths) -> list[Path]:
    """Paths with shell-style globs expanded (for shells that pass ``lab/*.xlsx`` unexpanded), in order,
    without repeats. A pattern that matches nothing is an error naming it."""
    out: list[Path] = []
    for p in paths:
        s = str(p)
        if not Path(s).exists() and any(c in s for c in "*?["):
            hits = sorted(glob.glob(s))
            if not hits:
                raise OSError(f"{s}: no file matches this pattern")
            out.extend(Path(h) for h in hits)
        else:
            out.append(Path(s))
    seen: set[str] = set()
    uniq = []
    for p in out:
        k = str(p.resolve()) if p.exists() else str(p)
        if k not in seen:
            seen.add(k)
            uniq.append(p)
    return uniq


def _decode(p: Path, raw: bytes) -> str:
    for enc in ("utf-8-sig", "cp1252"):
        try:
            return raw.decode(enc)
        except UnicodeDecodeError:
            continue
    return raw.decode("latin-1")


def _sniff_delimiter(lines: list[str]) -> str:
    """The delimiter that splits most lines into the same number (> 1) of fields; ``;`` then tab then
    ``,`` on ties (a ``;`` file may hold decimal commas)."""
    best, score = ",", -1
    for d in (";", "\t", ","):
        counts = [len(next(csv.reader([ln], delimiter=d))) for ln in lines]
        counts = [c for c in counts if c > 1]
        if not counts:
            continue
        mode = max(set(counts), key=counts.count)
        sc = counts.count(mode)
        if sc > score:
            best, score = d, sc
    return best


def _raw_csv(p: Path) -> list[list[object]]:
    raw = p.read_bytes()
    if not raw.strip(b"\xef\xbb\xbf \t\r\n"):
        raise ValueError(f"{p}: the file is empty")
    if raw[:4] == b"PK\x03\x04":
        raise ValueError(
            f"{p}: this is a zip archive (an XLSX workbook?), not a CSV text file: rename it .xlsx"
        )
    if b"\x00" in raw[:4096]:
        raise ValueError(f"{p}: this is a binary file, not a CSV text file")
    text = _decode(p, raw)
    lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
    if not any(ln.strip() for ln in lines):
        raise ValueError(f"{p}: the file has only comments or blank lines, no table")
    delim = _sniff_delimiter([ln for ln in lines if ln.strip()])
    rows = list(csv.reader(io.StringIO("\n".join(lines)), delimiter=delim))
    comma_decimal = delim != ","
    out: list[list[object]] = []
    for r in rows:
        out.append([_cell(c, comma_decimal) for c in r])
    return out


_NUM_RX = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _cell(c, comma_decimal: bool = True):
    """A CSV/XLSX cell: a float for a number (decimal comma accepted), None for blank, else the text."""
    if c is None:
        return None
    if isinstance(c, bool):
        return str(c)
    if isinstance(c, (int, float, np.integer, np.floating)):
        x = float(c)
        return None if math.isnan(x) else x
    s = str(c).strip().replace("\u00a0", " ")
    if not s or s in ("-", "–", "—"):  # a dash: nothing on this sieve
        return None
    t = s.replace(" ", "")
    if comma_decimal and re.match(r"^[+-]?\d*,\d+$", t):
        t = t.replace(",", ".")
    if _NUM_RX.match(t):
        return float(t)
    return s


def _raw_xlsx(p: Path, sheet) -> list[list[object]]:
    head = p.read_bytes()[:8]
    if not head:
        raise ValueError(f"{p}: the file is empty")
    if head[:4] == b"\xd0\xcf\x11\xe0":
        raise ValueError(f"{p}: an old binary Excel (.xls) workbook: save it as .xlsx or .csv")
    if head[:4] != b"PK\x03\x04":
        raise ValueError(
            f"{p}: not an XLSX workbook (XLSX files are zip archives; this one is not - a CSV file renamed "
            ".xlsx? rename it .csv)"
        )
    try:
        import openpyxl
    except ImportError:
        raise RuntimeError("reading .xlsx needs the package openpyxl (pip install openpyxl)") from None
    try:
        wb = openpyxl.load_workbook(p, read_only=True, data_only=True)
    except Exception as exc:  # noqa: BLE001 - openpyxl raises many kinds for a damaged file
        raise ValueError(f"{p}: not a readable XLSX workbook ({type(exc).__name__}: {exc})") from None
    try:
        names = wb.sheetnames
        if sheet is None:
            ws = wb[names[0]]
        elif isinstance(sheet, int) or (isinstance(sheet, str) and sheet.isdigit() and sheet not in names):
            i = int(sheet)
            if not 0 <= i < len(names):
                raise ValueError(f"{p}: sheet index {i} out of range: the workbook has sheets {names}")
            ws = wb[names[i]]
        elif sheet in names:
            ws = wb[sheet]
        else:
            raise ValueError(f"{p}: no sheet {sheet!r}; the workbook has sheets {names}")
        rows = [[_cell(c) for c in r] for r in ws.iter_rows(values_only=True)]
    finally:
        wb.close()
    return rows


def _raw_rows(path, sheet) -> list[list[object]]:
    p = Path(path)
    if not p.is_file():
        raise OSError(f"{p}: no such file")
    suf = p.suffix.lower()
    if suf in (".xlsx", ".xlsm"):
        return _raw_xlsx(p, sheet)
    if suf in (".csv", ".txt", ".tsv"):
        if sheet is not None:
            raise ValueError(f"{p}: --sheet is for XLSX workbooks, this is a CSV file")
        return _raw_csv(p)
    if suf == ".xls":
        raise ValueError(f"{p}: old binary Excel (.xls) workbooks are not read: save it as .xlsx or .csv")
    raise ValueError(f"{p}: unknown file type {suf!r} (use .csv or .xlsx)")


def _nonempty(r) -> list[int]:
    return [j for j, c in enumerate(r) if c is not None]


def _header_ok(r) -> bool:
    hs = [classify_header(c) for c in r if isinstance(c, str)]
    roles = [h.role for h in hs]
    if "size" in roles:
        return True
    if roles.count("percentile") >= 2:
        return True
    return "lower" in roles and "upper" in roles


def _find_header(rows, where: str) -> int:
    for i, r in enumerate(rows[:HEADER_SEARCH_ROWS]):
        if len(_nonempty(r)) < 2 or not _header_ok(r):
            continue
        below = rows[i + 1 : i + 4]
        if any(isinstance(c, float) for b in below for c in b):
            return i
    # no recognisable header: the first non-empty row (samples_from_frame then names what is missing)
    for i, r in enumerate(rows):
        if _nonempty(r):
            return i
    raise ValueError(f"{where}: the table is empty")


def read_table(
    path: str | os.PathLike,
    sheet: str | int | None = None,
    header_row: int | None = None,
    skip_rows: int | None = None,
):
    """The table in the file as a DataFrame (cells: float, text or None): CSV (comma, semicolon or tab,
    ``#`` comment lines, UTF-8 with or without BOM, else Windows-1252) or XLSX (first sheet, or ``sheet``).

    The header row is detected below any title rows, or given: ``header_row`` (1-based row number as a
    spreadsheet shows it, counting the rows of the file) or ``skip_rows`` (rows to skip before the header).
    The table ends at the first empty row below the header."""
    import pandas as pd

    p = Path(path)
    rows = _raw_rows(p, sheet)
    where = str(p)
    if header_row is not None and skip_rows is not None:
        raise ValueError("give header_row or skip_rows, not both (--header-row N is --skip-rows N-1)")
    if header_row is not None:
        if header_row < 1:
            raise ValueError(f"header_row = {header_row}: rows count from 1")
        h = header_row - 1
    elif skip_rows is not None:
        if skip_rows < 0:
            raise ValueError(f"skip_rows = {skip_rows}: must be ≥ 0")
        h = skip_rows
    else:
        h = _find_header(rows, where)
    if h >= len(rows) or not _nonempty(rows[h]):
        raise ValueError(f"{where}: row {h + 1} (the header row) is empty or past the end ({len(rows)} rows)")
    body = []
    for r in rows[h + 1 :]:
        if not _nonempty(r):
            if body:
                break
            continue
        body.append(r)
    hdr = rows[h]
    width = max([len(hdr)] + [len(r) for r in body])
    keep = [j for j in range(width) if any(j < len(r) and r[j] is not None for r in body)]
    names = []
    for j in keep:
        c = hdr[j] if j < len(hdr) else None
        if c is None:
            raise ValueError(f"{where}: column {j + 1} has values but no header in row {h + 1}")
        names.append(str(c if not isinstance(c, float) else f"{c:g}").strip())
    if not keep:
        raise ValueError(f"{where}: the table below the header row {h + 1} has no values")
    data = [[(r[j] if j < len(r) else None) for j in keep] for r in body]
    if not data:
        raise ValueError(f"{where}: the table below the header row {h + 1} ({names}) has no rows")
    df = pd.DataFrame(data, columns=names, dtype=object)
    df.attrs["header_row"] = h + 1
    return df


ALL_SHEETS = "*"


def sheet_names(path: str | os.PathLike) -> list[str]:
    """The sheet names of an XLSX workbook."""
    p = Path(path)
    _raw_xlsx(p, None)  # the same checks (a zip, readable) and errors as reading it
    import openpyxl

    wb = openpyxl.load_workbook(p, read_only=True)
    try:
        return list(wb.sheetnames)
    finally:
        wb.close()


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
    percentile or class-edge header (a cover sheet, a chart) are skipped with a :class:`GrainSizeWarning`."""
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
    unnamed sample is just ``bar``); names must end up unique. Every file is read before any is used."""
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


# --------------------------------------------------------------------------------------------


def _heads(df) -> list[Header]:
    return [classify_header(c) for c in df.columns]


def _with(hs: list[Header], *roles: str) -> list[Header]:
    return [h for h in hs if h.role in roles]


def _to_float(x) -> float:
    c = _cell(x)
    if c is None:
        return float("nan")
    if isinstance(c, float):
        return c
    raise TypeError(c)


def _numeric(series, what: str, where: str) -> np.ndarray:
    out = np.empty(len(series))
    for i, x in enumerate(series.tolist()):
        try:
            out[i] = _to_float(x)
        except TypeError:
            raise ValueError(f"{where}: {what} must be numbers, got {x!r} in row {i + 1}") from None
    return out


_PAN_RX = re.compile(
    r"^(pan|bottom ?pan|receiver|receiving pan|bottom|fines|rest|schale|auffangschale|boden|bodenschale|"
    r"untersieb|feinanteil)\b|^<|^pan\b|\bpan$"
)
_TOTAL_RX = re.compile(r"^(total|totals|sum|summe|gesamt|gesamtmasse|total mass|total weight|σ|Σ)\b")


def _size_cells(raw, h: Header, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sizes as numbers or NaN, pan rows, total rows) of a size column."""
    n = len(raw)
    sizes = np.full(n, np.nan)
    pan = np.zeros(n, dtype=bool)
    total = np.zeros(n, dtype=bool)
    for i, x in enumerate(raw.tolist()):
        c = _cell(x)
        if c is None:
            continue
        if isinstance(c, float):
            sizes[i] = c
            continue
        t = _fold(c)
        m = re.match(r"^([+-]?\d+(?:[.,]\d+)?)\s*(mm|um|µm)?$", t)
        if m:
            sizes[i] = float(m.group(1).replace(",", "."))
            continue
        if _TOTAL_RX.match(t):
            total[i] = True
        elif _PAN_RX.search(t):
            pan[i] = True
        else:
            raise ValueError(
                f"{where}, column {h.name!r}: sizes must be numbers, a pan row (pan, receiver, bottom pan, "
                f"<0.063) or a total row, got {x!r} in row {i + 1}"
            )
    if h.unit != "phi":
        pan |= sizes == 0
    return sizes, pan, total


def _detect(df, hs: list[Header], source: str) -> str:
    where = source or "table"
    roles = [h.role for h in hs]
    if roles.count("percentile") >= 2 or ("pcol" in roles and "sample" in roles):
        return "percentiles"
    if "lower" in roles and "upper" in roles:
        return "classes"
    if "size" not in roles:
        raise ValueError(
            f"{where}: cannot tell the layout: no size column (e.g. 'Sieve size (mm)', 'Grain size [mm]', "
            "'aperture_um', 'phi', 'Siebweite (mm)'), no lower/upper class edges and no D16/D50/D84 columns "
            f"among {[h.name for h in hs]}"
        )
    if "retained" in roles or "pct_retained" in roles:
        return "sieve"
    if "finer" in roles or "cum_retained" in roles:
        return "finer"
    sc = next((h for h in _with(hs, "size") if h.unit is not None), _with(hs, "size")[0])
    others = [h for h in hs if h.role in ("other", "value")]
    sizes, pan, total = _size_cells(df[sc.name], sc, where)
    if pan.any() or total.any():
        return "sieve"
    if "sample" in roles:
        vals = [h.name for h in others]
        raise ValueError(
            f"{where}: long table with value column(s) {vals}: cannot tell % finer from masses retained; "
            "name the value column 'finer'/'% passing' or 'retained'/'mass', or pass --layout finer|sieve"
        )
    order = np.argsort(sizes)
    for h in others:
        v = _numeric(df[h.name], "values", f"{where}, column {h.name!r}")[order]
        v = v[~np.isnan(v)]
        if v.size == 0 or np.any(np.diff(v) < 0) or v[0] < 0 or v[-1] > 100.0:
            return "sieve"
    raise ValueError(
        f"{where}: the columns {[h.name for h in others]} could be % finer or masses retained on sieves: "
        "pass the layout (--layout finer or --layout sieve), or name the columns with 'finer'/'passing' or "
        "'retained'/'mass'"
    )


def samples_from_frame(
    df,
    layout: str = "auto",
    source: str = "",
    percentile_method: str = "lognormal",
    default_name: str = "sample",
) -> list[GrainSizeSample]:
    """Samples from a DataFrame laid out as described in the module docstring. ``default_name`` names a
    table's only sample when no column does (a lab sheet with 'Mass retained (g)')."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout = {layout!r}: must be one of {', '.join(LAYOUTS)}")
    where = source or "table"
    df = df.copy()
    df.columns = [str(c).strip() for c in df.columns]
    dup = sorted({c for c in df.columns if list(df.columns).count(c) > 1})
    if dup:
        raise ValueError(f"{where}: column names must be unique, repeated: {dup}")
    hs = _heads(df)
    if layout == "auto":
        layout = _detect(df, hs, source)
    if layout == "percentiles":
        out = _percentiles(df, hs, where, percentile_method)
    elif layout == "classes":
        out = _classes(df, hs, where)
    else:
        out = _curves(df, hs, where, layout, default_name)
    if not out:
        raise ValueError(f"{where}: no samples found")
    names = [s.name for s in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{where}: sample names must be unique, repeated: {dup}")
    return out


def _groups(df, scol: list[Header], value_cols: list[Header], where: str, default_name: str, named: bool):
    """(name, sub-frame, value column) for long (sample column) or wide (one column per sample) tables.
    ``named``: the value columns are named by their role (mass retained …), not by a sample."""
    if scol:
        sc = scol[0].name
        if len(value_cols) != 1:
            raise ValueError(
                f"{where}: a long table (column {sc!r}) needs exactly one value column, got "
                f"{[h.name for h in value_cols]}"
            )
        for name, sub in df.groupby(sc, sort=False):
            nm = f"{name:g}" if isinstance(name, float) else str(name)
            yield nm, sub, value_cols[0]
    else:
        if not value_cols:
            raise ValueError(f"{where}: no sample columns besides the size column(s)")
        if named and len(value_cols) == 1:
            yield default_name, df, value_cols[0]
            return
        for c in value_cols:
            yield c.name, df, c


def _value_columns(hs: list[Header], layout: str, where: str) -> tuple[list[Header], bool, list[str]]:
    """(value columns, named by role, notes) of a sieve/finer/diameters table."""
    order = {
        "sieve": ("retained", "pct_retained"),
        "finer": ("finer", "cum_retained"),
        "diameters": ("value",),
    }[layout]
    notes: list[str] = []
    for role in order:
        cols = _with(hs, role)
        if cols:
            derived = [
                h.name
                for h in hs
                if h.role in ("retained", "pct_retained", "finer", "cum_retained") and h not in cols
            ]
            if derived:
                notes.append(f"read from {[c.name for c in cols]}; derived column(s) {derived} not used")
            return cols, True, notes
    cols = [h for h in hs if h.role in ("other", "value")]
    if layout in ("sieve", "finer") and not cols:
        have = [h.name for h in hs]
        want = "masses retained" if layout == "sieve" else "% finer"
        raise ValueError(f"{where}: layout {layout!r} needs a column of {want}; the columns are {have}")
    return cols, False, notes


def _curves(df, hs, where, layout, default_name) -> list[GrainSizeSample]:
    size = _with(hs, "size")
    if not size:
        raise ValueError(
            f"{where}: layout {layout!r} needs a size column ('Sieve size (mm)', aperture, diameter …)"
        )
    sh = next((h for h in size if h.unit is not None), size[0])  # 'Sieve size (mm)' before 'Sieve'
    hs = [h for h in hs if h.role != "size" or h is sh]
    conv = _size_conv(sh, where)
    scol = _with(hs, "sample")
    values, named, notes = _value_columns([h for h in hs if h is not sh], layout, where)
    out = []
    for name, sub, vh in _groups(df, scol, values, where, default_name, named):
        label = f"{where}, sample {name!r}"
        s_num, is_pan, is_total = _size_cells(sub[sh.name], sh, f"{where}")
        v = _numeric(sub[vh.name], "values", f"{label}, column {vh.name!r}")
        if layout == "sieve":
            if vh.unit == "kg":
                v = v * 1000.0
            elif vh.unit == "mg":
                v = v * 1e-3
            v0 = np.nan_to_num(v, nan=0.0)
            body = ~is_total
            if np.any(v0[body] < 0):
                raise ValueError(f"{label}: masses retained must be ≥ 0, got {v0[body & (v0 < 0)].tolist()}")
            _check_total(v0, is_total, body, label, vh)
            pan = float(v0[is_pan].sum())
            keep = ~is_pan & ~is_total & ~np.isnan(s_num)
            lost = ~keep & ~is_pan & ~is_total & (v0 != 0)
            if lost.any():
                i = int(np.nonzero(lost)[0][0])
                raise ValueError(f"{label}: a mass of {v0[i]:g} in row {i + 1} has no sieve size")
            sizes = conv(s_num[keep])
            smp = GrainSizeSample.from_sieve(sizes, v0[keep], pan=pan, name=name)
            if named:
                check = _check_passing(sub, hs, sh, s_num, keep, v0, pan, label)
                if check:
                    smp = dataclasses.replace(smp, notes=tuple(smp.notes) + (check,))
        elif layout == "finer":
            keep = ~np.isnan(v) & ~np.isnan(s_num) & ~is_pan & ~is_total
            sizes, p = conv(s_num[keep]), v[keep]
            if vh.role == "cum_retained":
                if vh.unit in ("g", "kg", "mg"):
                    raise ValueError(
                        f"{label}: column {vh.name!r} holds cumulative masses; give the masses retained "
                        "per sieve or the % passing"
                    )
                p = (100.0 if np.nanmax(p) > 1.0 else 1.0) - p
            if p.size and np.nanmax(p) <= 1.0 and vh.unit != "%":
                p = 100.0 * p  # fractions 0–1
            smp = GrainSizeSample.from_percent_finer(sizes, p, name=name)
        elif layout == "diameters":
            keep = ~np.isnan(v) & ~np.isnan(s_num)
            d, f = conv(s_num[keep]), v[keep]
            order = np.argsort(d)
            smp = GrainSizeSample.from_representative_diameters(
                d[order], _as_fractions(f[order], label), name
            )
        else:  # pragma: no cover - layouts are checked above
            raise ValueError(f"layout {layout!r}")
        if notes:
            smp = dataclasses.replace(smp, notes=tuple(smp.notes) + tuple(notes))
        out.append(smp)
    return out


PASSING_TOL = 1.0  # percentage points: labs print % passing to 0.1 or to whole percent


def _check_passing(sub, hs, sh, s_num, keep, v, pan, label) -> str | None:
    """A sheet with masses *and* a % passing column: the % passing the masses give at each sieve against
    the stated one. A difference above :data:`PASSING_TOL` points is reported (warning + note): the masses
    are what is read, but one of the two columns is wrong."""
    fin = [h for h in hs if h.role == "finer" and h is not sh]
    if not fin:
        return None
    stated = _numeric(sub[fin[0].name], "values", f"{label}, column {fin[0].name!r}")
    total = float(v[keep].sum()) + pan
    if total <= 0:
        return None
    idx = np.nonzero(keep)[0]
    order = idx[np.argsort(s_num[idx])]  # fine to coarse
    finer = pan + np.concatenate([[0.0], np.cumsum(v[order])[:-1]])
    derived = 100.0 * finer / total
    st = stated[order]
    ok = ~np.isnan(st)
    if not ok.any():
        return None
    if np.nanmax(st) <= 1.0 and fin[0].unit != "%":
        st = 100.0 * st
    diff = np.abs(derived[ok] - st[ok])
    k = int(np.argmax(diff))
    if diff[k] <= PASSING_TOL:
        return None
    size = s_num[order][ok][k]
    msg = (
        f"the column {fin[0].name!r} says {st[ok][k]:.4g} % passing {size:g} mm but the masses give "
        f"{derived[ok][k]:.4g} % (the masses are used)"
    )
    warnings.warn(f"{label}: {msg}", GrainSizeWarning, stacklevel=4)
    return msg


def _check_total(v: np.ndarray, is_total: np.ndarray, body: np.ndarray, label: str, vh: Header) -> None:
    if not is_total.any():
        return
    if is_total.sum() > 1:
        raise ValueError(f"{label}: more than one total row")
    stated = float(v[is_total][0])
    summed = math.fsum(v[body].tolist())
    unit = " g" if vh.unit in (None, "g", "kg", "mg") else (" %" if vh.unit == "%" else "")
    if abs(stated - summed) > TOTAL_REL_TOL * max(abs(stated), abs(summed)):
        raise ValueError(
            f"{label}: the total row says {stated:.6g}{unit} but the rows above sum to {summed:.6g}{unit} "
            f"(difference {stated - summed:+.6g}{unit}, more than {100 * TOTAL_REL_TOL:g} %)"
        )


def _as_fractions(v: np.ndarray, label: str) -> np.ndarray:
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0)
    if np.any(v < 0):
        raise ValueError(f"{label}: class values must be ≥ 0, got {v[v < 0].tolist()}")
    s = float(v.sum())
    if s <= 0:
        raise ValueError(f"{label}: class values sum to 0")
    if abs(s - 1.0) <= FRACTION_SUM_TOL:
        return v
    if abs(s - 100.0) <= 0.1:
        return v / 100.0
    warnings.warn(
        f"{label}: class values sum to {s:.6g}, neither 1 nor 100: taken as masses and normalised",
        GrainSizeWarning,
        stacklevel=4,
    )
    return v / s


def _classes(df, hs, where) -> list[GrainSizeSample]:
    lo_c, hi_c = _with(hs, "lower"), _with(hs, "upper")
    if not (lo_c and hi_c):
        raise ValueError(
            f"{where}: layout 'classes' needs 'lower' and 'upper' class-edge columns, got "
            f"{[h.name for h in hs]}"
        )
    lc, uc = lo_c[0], hi_c[0]
    scol = _with(hs, "sample")
    values = [h for h in hs if h not in (lc, uc) and h.role != "sample"]
    out = []
    for name, sub, vh in _groups(df, scol, values, where, "sample", False):
        label = f"{where}, sample {name!r}"
        lo = _size_conv(lc, where)(_numeric(sub[lc.name], "lower edges", label))
        hi = _size_conv(uc, where)(_numeric(sub[uc.name], "upper edges", label))
        if lc.unit == "phi":  # φ edges: the lower φ is the coarser edge
            lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        v = _numeric(sub[vh.name], "class values", label)
        order = np.argsort(lo)
        lo, hi, v = lo[order], hi[order], v[order]
        if np.any(hi <= lo):
            i = int(np.nonzero(hi <= lo)[0][0])
            raise ValueError(f"{label}: upper edge {hi[i]:g} mm ≤ lower edge {lo[i]:g} mm in class {i + 1}")
        if np.any(~np.isclose(hi[:-1], lo[1:], rtol=1e-9, atol=0)):
            i = int(np.nonzero(~np.isclose(hi[:-1], lo[1:], rtol=1e-9, atol=0))[0][0])
            raise ValueError(
                f"{label}: classes must be contiguous, but class {i + 1} ends at {hi[i]:g} mm and class "
                f"{i + 2} starts at {lo[i + 1]:g} mm"
            )
        edges = np.concatenate([lo, hi[-1:]])
        out.append(GrainSizeSample.from_class_fractions(edges, _as_fractions(v, label), name))
    return out


def _percentiles(df, hs, where, method) -> list[GrainSizeSample]:
    pcol = _with(hs, "pcol")
    scol = _with(hs, "sample")
    out = []
    if pcol:  # long: sample, percentile, size
        size = _with(hs, "size")
        if not (scol and size):
            raise ValueError(f"{where}: long percentile table needs columns sample, percentile and size")
        conv = _size_conv(size[0], where)
        for name, sub in df.groupby(scol[0].name, sort=False):
            label = f"{where}, sample {name!r}"
            p = _numeric(sub[pcol[0].name], "percentiles", label)
            d = conv(_numeric(sub[size[0].name], "sizes", label))
            out.append(_from_pct(dict(zip(p.tolist(), d.tolist(), strict=True)), str(name), method, label))
        return out
    pc = _with(hs, "percentile")
    if len(pc) < 2:
        raise ValueError(f"{where}: layout 'percentiles' needs at least two D<p> columns (D16, D50, D84 …)")
    for i, row in df.reset_index(drop=True).iterrows():
        name = str(row[scol[0].name]) if scol else f"sample {i + 1}"
        label = f"{where}, sample {name!r}"
        pct = {}
        for h in pc:
            val = row[h.name]
            try:
                x = _to_float(val)
            except TypeError:
                raise ValueError(f"{label}: {h.name} must be a number, got {val!r}") from None
            if math.isnan(x):
                continue
            pct[float(h.p)] = float(_size_conv(h, where)(x))
        out.append(_from_pct(pct, name, method, label))
    return out


def _from_pct(pct: dict, name: str, method: str, label: str) -> GrainSizeSample:
    try:
        return GrainSizeSample.from_percentiles(pct, name=name, method=method)
    except ValueError as exc:
        raise ValueError(f"{label}: {exc}") from None
