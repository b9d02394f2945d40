"""Tables in files: Parquet with the package's metadata (JSON under the schema metadata key ``gravelbed``)
and CSV with a ``<name>.meta.json`` sidecar. Profiles (:func:`write_profile`), datasets and campaign tables
are written and read here; every write is atomic (:mod:`gravelbed.io.atomic`)."""

from __future__ import annotations

import json
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import atomic_write

__all__ = ["PROFILE_SUFFIXES", "write_parquet", "read_parquet", "write_profile", "read_profile"]

#: the formats a profile table is written in and read from, by file suffix
PROFILE_SUFFIXES = (".parquet", ".csv")


def _jsonable(o):
    """``json.dumps(default=...)`` of the metadata: dataclasses as dicts, numpy arrays and scalars as lists
    and numbers, paths and anything else as text (a metadata value never fails a write)."""
    if is_dataclass(o):
        return asdict(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, Path):
        return str(o)
    return str(o)


def write_parquet(df: pd.DataFrame, path, meta: dict | None = None, key: str = "gravelbed") -> None:
    """Write a DataFrame as Parquet with ``meta`` (default df.attrs[key]) as JSON under metadata key
    ``key``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    meta = df.attrs.get(key, {}) if meta is None else meta
    plain = df.copy()
    plain.attrs = {}
    table = pa.Table.from_pandas(plain, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[key.encode()] = json.dumps(meta, default=_jsonable).encode()
    table = table.replace_schema_metadata(md)
    atomic_write(Path(path), lambda tmp: pq.write_table(table, tmp))


def read_parquet(path, key: str = "gravelbed") -> tuple[pd.DataFrame, dict]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except (pa.ArrowException, OSError, ValueError) as e:
        raise ValueError(
            f"{path}: not a readable Parquet table ({str(e).splitlines()[0] if str(e) else e})"
        ) from None
    md = table.schema.metadata or {}
    try:
        meta = json.loads(md[key.encode()]) if key.encode() in md else {}
    except (ValueError, UnicodeDecodeError):
        raise ValueError(f"{path}: the {key!r} metadata is not valid JSON") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: the {key!r} metadata is not a JSON object")
    df = table.to_pandas()
    df.attrs[key] = meta
    return df, meta


def write_profile(df: pd.DataFrame, path, csv: bool | None = None) -> list[Path]:
    """Write a profile as Parquet (metadata under key ``gravelbed``) or CSV (+ ``<name>.meta.json``).

    The format follows the suffix (.parquet / .csv) unless ``csv`` is given; ``csv=True`` with a .parquet
    path writes both. Returns the paths written.
    """
    path = Path(path)
    if path.suffix.lower() not in PROFILE_SUFFIXES:  # s.txt got Parquet bytes under a text name
        raise ValueError(f"output: {path} must end in .parquet or .csv (the format follows the suffix)")
    meta = df.attrs.get("gravelbed", {})
    written = []
    if path.suffix.lower() == ".csv":
        targets = [("csv", path)]
    else:
        targets = [("parquet", path)]
        if csv:
            targets.append(("csv", path.with_suffix(".csv")))
    for fmt, p in targets:
        if fmt == "parquet":
            write_parquet(df, p, meta)
        else:
            plain = df.copy()
            plain.attrs = {}
            atomic_write(p, lambda tmp, plain=plain: plain.to_csv(tmp, index=False))
            mp = p.with_name(p.name + ".meta.json")
            atomic_write(mp, lambda tmp: Path(tmp).write_text(json.dumps(meta, indent=1, default=_jsonable)))
            written.append(mp)
        written.append(p)
    return written


def read_profile(path) -> pd.DataFrame:
    """Read a profile written by :func:`write_profile` (metadata in ``df.attrs['gravelbed']``)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        df = pd.read_csv(path)
        mp = path.with_name(path.name + ".meta.json")
        df.attrs["gravelbed"] = json.loads(mp.read_text()) if mp.exists() else {}
        return df
    df, _ = read_parquet(path)
    return df
