"""Sample files in, rows out: paths and globs, CSV (encoding, delimiter, decimal comma) and XLSX cells, the
header row below title rows, the table up to the first empty row (``read_table``), sheet names."""

from __future__ import annotations

import csv
import glob
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from .headers import classify_header

HEADER_SEARCH_ROWS = 60

#: a dash in a cell: nothing on this sieve (a mass of 0); otherwise an empty cell
DASHES = ("-", "–", "—")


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
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with its byte-order mark (Excel's "Unicode text")
        try:
            raw = raw.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise ValueError(f"{p}: starts as UTF-16 text but does not decode as UTF-16") from None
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
        out.append([_raw_cell(c, comma_decimal) for c in r])
    return out


_NUM_RX = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?$")


def _is_dash(c) -> bool:
    return isinstance(c, str) and c.strip().replace("\u00a0", " ") in DASHES


def _raw_cell(c, comma_decimal: bool = True):
    """A cell as the file gives it: :func:`_cell`, except that a dash stays a dash (``"-"``), so that a mass
    column can tell a dash (nothing on the sieve) from a blank (not written). Rows and columns count a dash
    as empty all the same (:func:`_nonempty`)."""
    return "-" if _is_dash(c) else _cell(c, comma_decimal)


def _cell(c, comma_decimal: bool = True):
    """A CSV/XLSX cell: a float for a number (decimal comma accepted), None for blank or a dash, else the
    text."""
    if c is None:
        return None
    if isinstance(c, bool):
        return str(c)
    if isinstance(c, (int, float, np.integer, np.floating)):
        x = float(c)
        return None if math.isnan(x) else x
    s = str(c).strip().replace("\u00a0", " ")
    if not s or s in DASHES:  # blank, or a dash (a mass column tells the two apart: _raw_cell)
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
        rows = [[_raw_cell(c) for c in r] for r in ws.iter_rows(values_only=True)]
    finally:
        wb.close()
    return rows


def _raw_rows(path, sheet) -> list[list[object]]:
    p = Path(path)
    if p.is_dir():
        raise OSError(f"{p}: is a folder, not a sample file (give the files, or a glob such as {p}/*.csv)")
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
    return [j for j, c in enumerate(r) if c is not None and not _is_dash(c)]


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
    keep = [j for j in range(width) if any(j < len(r) and _nonempty([r[j]]) for r in body)]
    names = []
    for j in keep:
        c = hdr[j] if j < len(hdr) else None
        if c is None or _is_dash(c):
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
