"""A table of one layout -> :class:`GrainSizeSample`\\ s (``samples_from_frame``): layout detection, sieve
masses with pan and total rows, % finer (checked against the masses where both are given), class edges,
percentiles."""

from __future__ import annotations

import dataclasses
import math
import re
import warnings

import numpy as np

from ...grains.sample import FRACTION_SUM_TOL, GrainSizeSample, GrainSizeWarning
from .files import _cell, _is_dash
from .headers import Header, _fold, _size_conv, classify_header

LAYOUTS = ("auto", "sieve", "finer", "classes", "diameters", "percentiles")

# A "Total" row may differ from the sum of the masses by this fraction of the total: lab sheets round each
# mass to 0.1 g (or 0.01 g), so ten to twenty rows carry at most ~1 g of rounding on a few kg; 0.1 % is
# well above that and well below a real bookkeeping error (a row missed or typed twice).
TOTAL_REL_TOL = 1e-3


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
    df = df.copy().reset_index(drop=True)  # row k of the table is index k (errors name rows)
    df.columns = [str(c).strip() for c in df.columns]
    dashes = df.map(_is_dash)  # a dash is an empty cell, except in a column of masses (nothing on the sieve)
    df = df.mask(dashes, None)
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
        out = _curves(df, hs, where, layout, default_name, dashes)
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


def _curves(df, hs, where, layout, default_name, dashes) -> list[GrainSizeSample]:
    """Samples of a sieve, finer or diameters table; ``dashes``: where ``df`` had a dash (a mass column
    reads a dash as nothing on the sieve and refuses a blank cell)."""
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
            _refuse_blank_masses(sub, v, s_num, is_pan, is_total, dashes, sh, vh, label)
            v0 = np.nan_to_num(v, nan=0.0)  # the dashes: nothing on these sieves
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


def _refuse_blank_masses(sub, v, s_num, is_pan, is_total, dashes, sh, vh, label) -> None:
    """A blank mass cell on a sieve (or the pan) row is an error naming the row and the column: a blank is
    not a weighing, and it was read as 0 g without a word. A dash means nothing on the sieve (0 g)."""
    dash = dashes.loc[sub.index, vh.name].to_numpy(dtype=bool)
    blank = np.isnan(v) & ~dash & ~is_total & (is_pan | ~np.isnan(s_num))
    if not blank.any():
        return
    i = int(np.flatnonzero(blank)[0])
    size = sub[sh.name].tolist()[i]
    unit = f" {sh.unit}" if sh.unit and isinstance(size, float) else ""
    what = "the pan" if is_pan[i] else f"size {size:g}{unit}" if isinstance(size, float) else f"size {size}"
    raise ValueError(
        f"{label}, column {vh.name!r}: row {int(sub.index[i]) + 1} below the header ({what}) has no value: "
        "a blank cell is not read as 0; write 0 (or a dash) for an empty sieve"
    )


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
