"""The output of :mod:`gravelbed.workflows.sample_porosity`: the long result table (one row per sample and
method), the statistics and summary tables, the CSV / XLSX / JSON writers (atomic) and the flag marks of the
console view.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import atomic_write, atomic_write_text
from .sample_rows import PHYSICAL_RANGE

__all__ = [
    "OUTPUT_SUFFIXES",
    "FLAG_MARKS",
    "FLAG_LEGEND",
    "check_output",
    "result_tables",
    "write_results",
    "write_xlsx",
    "flag_marks",
]

_CSV_COLUMNS = (
    "sample",
    "method",
    "kind",
    "porosity",
    "lower",
    "upper",
    "level",
    "domain",
    "domain_distance",
    "D50_mm",
    "sigma_phi_moments",
    "sigma_phi_folk_ward",
    "inputs",
    "flags",
    "file",
)

OUTPUT_SUFFIXES = (".csv", ".xlsx")


def check_output(path) -> str:
    """The output kind ('csv' or 'xlsx') of ``path``; any other suffix is refused before anything is
    read or written."""
    suf = Path(path).suffix.lower()
    if suf not in OUTPUT_SUFFIXES:
        raise ValueError(
            f"{path}: unknown output type {suf or '(none)'!r}: use .csv (the long table, with the JSON "
            "beside it) or .xlsx (a workbook with one sheet per table)"
        )
    return suf[1:]


def _json_safe(x):
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _fmt_inputs(d: dict) -> str:
    return "; ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items())


def result_tables(results: list[dict[str, Any]]) -> dict[str, Any]:
    """The results as DataFrames: ``porosity`` (one row per sample × method, the CSV), ``summary`` (one
    row per sample), ``conductivity`` (sample × method), ``statistics`` (one row per sample) and
    ``notes`` (what the reader did to each sample)."""
    import pandas as pd

    rows, summ, cond, notes = [], [], [], []
    for r in results:
        st = r["statistics"]
        for p in r["predictions"]:
            rows.append(
                {
                    "sample": r["name"],
                    "method": p["method"],
                    "kind": p["kind"],
                    "porosity": p["porosity"],
                    "lower": p["lower"],
                    "upper": p["upper"],
                    "level": p.get("level"),
                    "domain": p.get("domain"),
                    "domain_distance": p.get("domain_distance"),
                    "D50_mm": st["D50_mm"],
                    "sigma_phi_moments": st["moments_logarithmic_sorting_phi"],
                    "sigma_phi_folk_ward": st["fw_sorting_phi"],
                    "inputs": _fmt_inputs(p["inputs"]),
                    "flags": " | ".join(p["flags"]),
                    "file": r.get("file", ""),
                }
            )
        sm = r["summary"]
        sur = sm["surrogate"] or {}
        summ.append(
            {
                "sample": r["name"],
                "file": r.get("file", ""),
                "D50_mm": st["D50_mm"],
                "sigma_phi_moments": st["moments_logarithmic_sorting_phi"],
                "folk_1954_group": st["folk_1954_group"],
                "recommended": sm["recommended"],
                "recommended_method": sm.get("recommended_method", "formulas"),
                "basis": sm["basis"],
                "median_valid": sm["median"] if sm["n_valid"] else None,
                "min_valid": sm["min"] if sm["n_valid"] else None,
                "max_valid": sm["max"] if sm["n_valid"] else None,
                "n_valid": sm["n_valid"],
                "n_formulas": sm["n_formulas"],
                "valid_methods": "; ".join(sm["valid_methods"]),
                "surrogate_method": sur.get("method"),
                "surrogate": sur.get("porosity"),
                "surrogate_lower": sur.get("lower"),
                "surrogate_upper": sur.get("upper"),
                "surrogate_level": sur.get("level"),
                "surrogate_in_domain": sur.get("in_domain"),
                "surrogate_domain_distance": sur.get("domain_distance"),
            }
        )
        for c in r["conductivity"]:
            cond.append(
                {
                    "sample": r["name"],
                    "method": c["method"],
                    "K_m_per_s": c["K_m_per_s"],
                    "valid": c["valid"],
                    "porosity": c["inputs"].get("porosity", sm["recommended"]),
                    "inputs": _fmt_inputs(c["inputs"]),
                    "flags": " | ".join(c["flags"]),
                    "source": c["source"],
                }
            )
        for n in r["notes"]:
            notes.append({"sample": r["name"], "file": r.get("file", ""), "note": n})
    return {
        "porosity": pd.DataFrame(rows, columns=list(_CSV_COLUMNS)),
        "summary": pd.DataFrame(summ),
        "conductivity": pd.DataFrame(cond),
        "statistics": pd.DataFrame([r["statistics"] for r in results]),
        "notes": pd.DataFrame(notes, columns=["sample", "file", "note"]),
    }


_UNIT_HEADERS = {
    "porosity": "porosity (-)",
    "lower": "lower (-)",
    "upper": "upper (-)",
    "level": "interval level (-)",
    "domain_distance": "domain distance (standardised)",
    "surrogate_level": "surrogate interval level (-)",
    "surrogate_domain_distance": "surrogate domain distance (standardised)",
    "recommended": "recommended porosity (-)",
    "median_valid": "median of valid (-)",
    "min_valid": "min of valid (-)",
    "max_valid": "max of valid (-)",
    "surrogate": "surrogate (-)",
    "surrogate_lower": "surrogate lower (-)",
    "surrogate_upper": "surrogate upper (-)",
    "sigma_phi_moments": "σφ moments (φ)",
    "sigma_phi_folk_ward": "σφ Folk & Ward (φ)",
    "K_m_per_s": "K (m/s)",
}


def _unit_header(c: str) -> str:
    """Column name with its unit in brackets, for the workbook ('D50_mm' -> 'D50 (mm)')."""
    if c in _UNIT_HEADERS:
        return _UNIT_HEADERS[c]
    for suf, unit in (("_mm", "mm"), ("_percent", "%"), ("_phi", "φ")):
        if c.endswith(suf):
            return f"{c[: -len(suf)].replace('_', ' ')} ({unit})"
    if c.startswith("phi") and c[3:].isdigit():
        return f"φ{c[3:]} (φ)"
    return c


def write_xlsx(path, tables: dict[str, Any], settings: dict | None = None) -> None:
    """A workbook with one sheet per table (units in the column headers) and a ``settings`` sheet."""
    import pandas as pd

    def write(tmp):
        buf = io.BytesIO()  # pandas checks the file name's extension; the temporary file has none
        with pd.ExcelWriter(buf, engine="openpyxl") as xw:
            for name, df in tables.items():
                out = df.rename(columns={c: _unit_header(c) for c in df.columns})
                out.to_excel(xw, sheet_name=name, index=False)
                ws = xw.sheets[name]
                for j, c in enumerate(out.columns, start=1):
                    width = min(60, max([len(str(c))] + [len(f"{v}") for v in out.iloc[:200, j - 1]]) + 2)
                    ws.column_dimensions[ws.cell(row=1, column=j).column_letter].width = width
                ws.freeze_panes = "B2"
            st = pd.DataFrame(
                [{"setting": k, "value": json.dumps(_json_safe(v))} for k, v in (settings or {}).items()]
            )
            st.to_excel(xw, sheet_name="settings", index=False)
        Path(tmp).write_bytes(buf.getvalue())

    atomic_write(path, write)


def write_results(
    results: list[dict[str, Any]],
    out_path,
    json_path=None,
    settings: dict | None = None,
    statistics_path=None,
) -> None:
    """The results, all written atomically: ``out_path`` .csv: the long table (one row per sample ×
    method); .xlsx: a workbook with the sheets of :func:`result_tables`. The JSON document at
    ``json_path`` if given, and with ``statistics_path`` a CSV of the grain-size statistics (one row per
    sample, GRADISTAT-level)."""
    kind = check_output(out_path)
    tables = result_tables(results)
    if kind == "xlsx":
        write_xlsx(out_path, tables, settings)
    else:
        df = tables["porosity"]
        atomic_write(out_path, lambda tmp: df.to_csv(tmp, index=False, float_format="%.6g"))
    if statistics_path is not None:
        st = tables["statistics"]
        atomic_write(statistics_path, lambda tmp: st.to_csv(tmp, index=False, float_format="%.6g"))
    if json_path is not None:
        doc = {
            "format": "gravelbed-porosity",
            "format_version": 3,
            "settings": settings or {},
            "samples": results,
        }
        atomic_write_text(
            json_path, json.dumps(_json_safe(doc), indent=1, ensure_ascii=False, allow_nan=False) + "\n"
        )


FLAG_MARKS = {
    "validity": "V",
    "physical": "P",
    "ambiguous": "A",
    "training": "T",
    "domain": "D",
    "clipped": "C",
    "in-packing": "I",
}
FLAG_LEGEND = (
    "V: outside the formula's validity range",
    f"P: porosity outside the plausible range [{PHYSICAL_RANGE[0]:g}, {PHYSICAL_RANGE[1]:g}]",
    "A: formula input ambiguous in its sources (Frings' p: both readings shown)",
    "T: surrogate input outside its training range (per-plane model)",
    "D: surrogate outside its training domain (input range or distance to the training GSDs): an "
    "extrapolation, interval widened",
    "C: surrogate output clipped to (0, 1)",
    "I: surrogate interval and scores in-packing (not measured on new beds)",
)


def flag_marks(p: dict[str, Any]) -> str:
    return "".join(sorted({FLAG_MARKS.get(c, "?") for c in p.get("flag_codes", [])}))
