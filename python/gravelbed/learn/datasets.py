"""The paper's data classifications and its eight datasets (section 3.4).

Data-classification-1: location l + 9 area fractions f1..f9 with edges 0.125, 0.25, 0.5, 1, 2, 4, 8, 16 mm
(f1: d < 0.125 mm, ..., f9: d >= 16 mm). Data-classification-2: location l + ``fine`` (d < 2 mm) and
``coarse`` (d >= 2 mm). Datasets (paper numbering):

====  ==============  ============  ====
 #     classification  regime        axis
====  ==============  ============  ====
 1     1               bridging      z
 2     2               bridging      z
 3     1               percolation   z
 4     2               percolation   z
 5     1               bridging      x
 6     2               bridging      x
 7     1               percolation   x
 8     2               percolation   x
====  ==============  ============  ====

Each dataset is a Parquet table, one row per plane: ``run_id, plane, location, <features>, porosity, split``
with JSON metadata under the key ``gravelbed`` (see docs/datasets.md); a regime may be given several
packings, whose planes then share the table, told apart by ``run_id``. The ``split`` column is the paper's
seeded random 80/20 split of planes; datasets 1/2 (and 3/4, ...) share the same split so the
classifications compare on the same test planes. Adjacent planes are nearly identical, so a random split of
planes leaks: for several packings use :func:`split_by_run` (whole packings held out; ``gravelbed train
--split packing``), the honest figure (see DESIGN.md).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..analysis import sections
from ..grains.classes import C2_EDGE_MM
from ..grains.classes import PAPER_CLASS_EDGES_MM as C1_EDGES_MM
from ..io.atomic import atomic_write_text
from ..io.tables import read_parquet, write_parquet

__all__ = [
    "C1_EDGES_MM",
    "C2_EDGE_MM",
    "DATASETS",
    "feature_columns",
    "dataset_frame",
    "build_datasets",
    "datasets_from_profiles",
    "PackingProfiles",
    "load_dataset",
    "random_split",
    "split_by_run",
    "combine",
    "run_id_of",
    "read_dataset",
    "dataset_features",
]

#: dataset number -> (classification, regime, axis), as numbered in the paper
DATASETS = {
    1: (1, "bridging", "z"),
    2: (2, "bridging", "z"),
    3: (1, "percolation", "z"),
    4: (2, "percolation", "z"),
    5: (1, "bridging", "x"),
    6: (2, "bridging", "x"),
    7: (1, "percolation", "x"),
    8: (2, "percolation", "x"),
}
_REGIMES = ("bridging", "percolation")
_AXES = ("z", "x")


def feature_columns(classification: int) -> list[str]:
    """Feature columns (after ``location``) of a classification: f1..f9 or fine, coarse."""
    if classification == 1:
        return [f"f{j}" for j in range(1, len(C1_EDGES_MM) + 2)]
    if classification == 2:
        return ["fine", "coarse"]
    raise ValueError(f"classification: {classification!r} is not allowed (allowed: 1, 2)")


def run_id_of(snapshot) -> str:
    """Id of the packing: provenance['run_id'] if set, else a short hash of scenario + seed + grain
    geometry."""
    prov = getattr(snapshot, "provenance", None) or {}
    if prov.get("run_id"):
        return str(prov["run_id"])
    h = hashlib.sha256()
    h.update(json.dumps(prov.get("scenario"), sort_keys=True, default=str).encode())
    h.update(str(prov.get("seed")).encode())
    h.update(np.ascontiguousarray(snapshot.positions, dtype=float).tobytes())
    h.update(np.ascontiguousarray(snapshot.radii, dtype=float).tobytes())
    return "run-" + h.hexdigest()[:12]


def random_split(n: int, seed: int, test_fraction: float = 0.2, key: Sequence[int] = ()) -> np.ndarray:
    """Seeded random split of n rows: array of "train"/"test" with exactly round(test_fraction n) test
    rows."""
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction: {test_fraction} must be in (0, 1)")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), *map(int, key)]))
    n_test = int(round(test_fraction * n))
    out = np.full(n, "train", dtype=object)
    out[rng.permutation(n)[:n_test]] = "test"
    return out


def split_by_run(df: pd.DataFrame, test_fraction: float = 0.2, seed: int = 0) -> pd.Series:
    """Split by packing: whole run_ids go to test (at least one, at most all but one run).

    Returns a Series of "train"/"test" aligned with ``df`` (rows of a run never straddle the split), the
    honest hold-out when several packings are available: neighbouring planes of one packing are nearly the
    same sample.
    """
    runs = np.array(sorted(df["run_id"].astype(str).unique()))
    if len(runs) < 2:
        raise ValueError(f"run_id: split_by_run needs at least 2 packings, got {len(runs)}")
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction: {test_fraction} must be in (0, 1)")
    rng = np.random.default_rng(seed)
    n_test = min(max(1, int(round(test_fraction * len(runs)))), len(runs) - 1)
    test_runs = set(rng.permutation(runs)[:n_test].tolist())
    return pd.Series(np.where(df["run_id"].astype(str).isin(test_runs), "test", "train"), index=df.index)


def dataset_frame(prof: pd.DataFrame, classification: int, run_id: str, classify_by: str = "sphere"):
    """Dataset table of one classification from a profile computed with the C1 edges."""
    cols = [f"f{j}_{classify_by}" for j in range(1, len(C1_EDGES_MM) + 2)]
    missing = [c for c in cols if c not in prof.columns]
    if missing:
        raise ValueError(f"profile: lacks columns {missing} (compute it with class_edges_mm=C1_EDGES_MM)")
    f = np.nan_to_num(prof[cols].to_numpy(dtype=float), nan=0.0)  # no grain cut: all fractions 0
    out = pd.DataFrame({"run_id": run_id, "plane": prof["plane"].to_numpy(), "location": prof["location"]})
    if classification == 1:
        for j in range(f.shape[1]):
            out[f"f{j + 1}"] = f[:, j]
    else:
        k = C1_EDGES_MM.index(C2_EDGE_MM) + 1  # classes below 2 mm
        out["fine"] = f[:, :k].sum(axis=1)
        out["coarse"] = f[:, k:].sum(axis=1)
    out["porosity"] = prof["porosity"].to_numpy()
    return out


def _distinct(run_ids: Sequence[str], regime: str) -> None:
    """Refuse the same packing twice in one regime: a split by packing needs distinct ``run_id``\\ s."""
    seen: dict[str, int] = {}
    for k, rid in enumerate(run_ids):
        if rid in seen:
            raise ValueError(
                f"{regime}: packings {seen[rid] + 1} and {k + 1} have the same run_id {rid!r} (the same "
                "packing given twice?); a split by packing needs distinct packings"
            )
        seen[rid] = k


def _packings(regime: str, snapshots) -> list:
    """The packings of one regime as a list (one snapshot or a sequence of them), each a distinct run_id."""
    snaps = list(snapshots) if isinstance(snapshots, (list, tuple)) else [snapshots]
    if not snaps:
        raise ValueError(f"{regime}: no packing given")
    _distinct([run_id_of(s) for s in snaps], regime)
    return snaps


class PackingProfiles(NamedTuple):
    """The plane profiles of one packing: its ``run_id`` and ``{axis: profile}`` for ``"z"`` and ``"x"``.

    A profile is a frame of :func:`gravelbed.analysis.sections.profile` computed with the paper's class
    edges (``class_edges_mm=C1_EDGES_MM``, ``fines_mm=C2_EDGE_MM``), in memory or read back by
    :func:`gravelbed.io.tables.read_profile` from the sections stage's ``profile_<regime>_<axis>.parquet``.
    """

    run_id: str
    profiles: Mapping[str, pd.DataFrame]


def _check_classify_by(classify_by: str) -> None:
    if classify_by not in sections.CLASSIFY_BY:
        raise ValueError(f"classify_by: {classify_by!r} is not allowed (allowed: 'sphere', 'section')")


def build_datasets(
    bridging_snapshot,
    percolation_snapshot,
    outdir,
    z_planes: int = 500,
    x_planes: int = 800,
    seed: int = 0,
    classify_by: str = "sphere",
    test_fraction: float = 0.2,
    surface: float | str = "auto",
) -> dict[int, Path]:
    """Write Dataset-1..8 (``dataset-<n>.parquet``) and ``index.json`` to ``outdir``; returns {n: path}.

    ``bridging_snapshot`` and ``percolation_snapshot`` are one packing each (the paper) or a sequence of
    packings (distinct ``run_id``s): every table then holds the planes of all packings of its regime, in
    the order given, each row with the ``run_id`` of its packing, so that ``gravelbed train --split
    packing`` can hold whole packings out. The stored ``split`` is the paper's seeded random 80/20 split
    of the planes of each packing (key [regime, axis], and [regime, axis, k] for the k-th further
    packing, so adding packings leaves the first one's split unchanged). All eight tables are computed
    before anything is written (an error leaves ``outdir`` untouched).

    The profiles are computed here (``z_planes``/``x_planes`` planes, classified by ``classify_by`` only);
    :func:`datasets_from_profiles` builds the same tables from profiles already computed, as the
    reproduction's datasets stage does from the files of its sections stage.
    """
    _check_classify_by(classify_by)
    snaps = {"bridging": _packings("bridging", bridging_snapshot)}
    snaps["percolation"] = _packings("percolation", percolation_snapshot)
    run_ids = {regime: [run_id_of(s) for s in snaps[regime]] for regime in _REGIMES}
    nplanes = {"z": z_planes, "x": x_planes}

    def profile_of(regime: str, k: int, axis: str) -> pd.DataFrame:
        return sections.profile(
            snaps[regime][k],
            axis=axis,
            planes=nplanes[axis],
            classify_by=classify_by,
            class_edges_mm=C1_EDGES_MM,
            fines_mm=C2_EDGE_MM,
            surface=surface,
        )

    return _write_datasets(run_ids, profile_of, outdir, seed, classify_by, test_fraction)


def datasets_from_profiles(
    bridging: PackingProfiles | Sequence[PackingProfiles],
    percolation: PackingProfiles | Sequence[PackingProfiles],
    outdir,
    seed: int = 0,
    classify_by: str = "sphere",
    test_fraction: float = 0.2,
) -> dict[int, Path]:
    """Write Dataset-1..8 and ``index.json`` to ``outdir`` from profiles computed before; returns {n: path}.

    Parameters
    ----------
    bridging, percolation
        The packings of each regime, one or a sequence (distinct ``run_id``\\ s), each with its z- and
        x-profile holding the ``f<j>_<classify_by>`` columns of the paper's class edges (a profile
        computed with ``classify_by=("sphere", "section")`` serves both classifications).
    outdir
        Folder of the tables (created by the writer).
    seed, test_fraction
        The seeded random split of the planes, as in :func:`build_datasets`.
    classify_by
        Which fractions of the profile the features are: ``"sphere"`` or ``"section"``.

    Returns
    -------
    dict[int, Path]
        Dataset number -> the Parquet file written.

    The tables are those :func:`build_datasets` writes from the snapshots with the same plane counts, with
    one difference in the last bits: the ``porosity`` column is the profile's, and ``profile`` sums a
    plane's solid area over the classes of its first classification, so a profile computed with
    ``("sphere", "section")`` gives the ``classify_by="section"`` datasets a porosity within a few ulp of
    the one ``build_datasets(classify_by="section")`` computes (tests/test_datasets.py measures it);
    with ``classify_by="sphere"`` the files are byte-identical.
    """
    _check_classify_by(classify_by)
    given = {"bridging": bridging, "percolation": percolation}
    packs: dict[str, list[PackingProfiles]] = {}
    for regime in _REGIMES:
        g = given[regime]
        packs[regime] = [g] if isinstance(g, PackingProfiles) else list(g)
        if not packs[regime]:
            raise ValueError(f"{regime}: no packing given")
        _distinct([p.run_id for p in packs[regime]], regime)
        for p in packs[regime]:
            for axis in _AXES:
                _check_profile(p.profiles.get(axis), regime, axis, p.run_id)
    run_ids = {regime: [p.run_id for p in packs[regime]] for regime in _REGIMES}

    def profile_of(regime: str, k: int, axis: str) -> pd.DataFrame:
        return packs[regime][k].profiles[axis]

    return _write_datasets(run_ids, profile_of, outdir, seed, classify_by, test_fraction)


def _check_profile(prof, regime: str, axis: str, rid: str) -> None:
    """A profile of the right axis with the paper's class edges (else its f<j> columns mean other classes)."""
    where = f"{regime} {axis}-profile of {rid}"
    if prof is None:
        raise ValueError(f"{where}: missing (each packing needs a 'z' and an 'x' profile)")
    meta = prof.attrs.get("gravelbed") or {}
    if meta.get("axis") != axis:
        raise ValueError(f"{where}: its metadata says axis {meta.get('axis')!r}")
    edges = [float(e) for e in meta.get("class_edges_mm") or []]
    if edges != [float(e) for e in C1_EDGES_MM] or meta.get("fines_mm") != float(C2_EDGE_MM):
        raise ValueError(
            f"{where}: class edges {edges} mm, fines {meta.get('fines_mm')} mm; the datasets need "
            f"{list(C1_EDGES_MM)} mm and {C2_EDGE_MM} mm"
        )


def _write_datasets(
    run_ids: Mapping[str, Sequence[str]],
    profile_of: Callable[[str, int, str], pd.DataFrame],
    outdir,
    seed: int,
    classify_by: str,
    test_fraction: float,
) -> dict[int, Path]:
    """The eight tables from ``profile_of(regime, k, axis)`` of each packing k, checked, then written."""
    tables: dict[int, tuple[pd.DataFrame, dict]] = {}
    for ri, regime in enumerate(_REGIMES):
        for ai, axis in enumerate(_AXES):
            parts: dict[int, list[pd.DataFrame]] = {1: [], 2: []}
            packings = []
            for k, rid in enumerate(run_ids[regime]):
                prof = profile_of(regime, k, axis)
                pmeta = prof.attrs["gravelbed"]
                if not np.isfinite(prof["porosity"].to_numpy()).all():
                    raise ValueError(
                        f"{regime} {axis}-planes of {rid}: porosity undefined (A_t = 0) at some plane"
                    )
                # a plane cutting no grain (at a wall) has porosity 1 and no grain-size fractions: they are 0
                empty = int((prof["A_s"].to_numpy() <= 0).sum())
                key = (ri, ai) if k == 0 else (ri, ai, k)
                split = random_split(len(prof), seed, test_fraction, key=key)
                for classification in (1, 2):
                    df = dataset_frame(prof, classification, rid, classify_by)
                    df["split"] = split
                    parts[classification].append(df)
                packings.append(
                    {
                        "run_id": rid,
                        "rows": len(prof),
                        "empty_planes": empty,
                        "split_key": list(key),
                        "geometry": pmeta["geometry"],
                        "provenance": pmeta["provenance"],
                    }
                )
            one = len(packings) == 1
            for classification in (1, 2):
                n = next(k for k, v in DATASETS.items() if v == (classification, regime, axis))
                df = pd.concat(parts[classification], ignore_index=True)
                feats = feature_columns(classification)
                meta = {
                    "dataset": n,
                    "classification": classification,
                    "axis": axis,
                    "regime": regime,
                    # one packing: its id, geometry and provenance as before; several: per packing below
                    "run_id": packings[0]["run_id"] if one else None,
                    "run_ids": [p["run_id"] for p in packings],
                    "feature_columns": ["location", *feats],
                    "target": "porosity",
                    "class_edges_mm": list(C1_EDGES_MM) if classification == 1 else [C2_EDGE_MM],
                    "classify_by": classify_by,
                    "planes": packings[0]["rows"],
                    "empty_planes": sum(p["empty_planes"] for p in packings),
                    "split": {"method": "random-planes", "test_fraction": test_fraction, "key": [ri, ai]},
                    "seed": seed,
                    "geometry": packings[0]["geometry"] if one else None,
                    "provenance": packings[0]["provenance"] if one else None,
                    "packings": packings,
                }
                tables[n] = (df, meta)
    outdir = Path(outdir)
    paths: dict[int, Path] = {}
    for n in sorted(tables):
        df, meta = tables[n]
        p = outdir / f"dataset-{n}.parquet"
        write_parquet(df, p, meta)
        paths[n] = p
    index = {
        str(n): {
            "file": paths[n].name,
            **{k: tables[n][1][k] for k in ("classification", "regime", "axis", "run_ids")},
        }
        for n in paths
    }
    atomic_write_text(outdir / "index.json", json.dumps(index, indent=1))
    return paths


def load_dataset(path) -> tuple[pd.DataFrame, dict]:
    """Read a dataset table and its metadata (the JSON under the Parquet key ``gravelbed``)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"dataset: {path} does not exist")
    df, meta = read_parquet(path)
    if not meta:
        raise ValueError(
            f"dataset: {path} has no 'gravelbed' metadata (not written by gravelbed.learn.datasets)"
        )
    _check_columns(path, df, meta)
    return df, meta


def _check_columns(path: Path, df: pd.DataFrame, meta: dict) -> None:
    """ValueError naming the file and the column when the target or a feature column its metadata names is
    missing, not numeric or not finite, or a porosity lies outside [0, 1] (a tampered or hand-edited table
    would otherwise end in a KeyError, or train on strings or on porosity -5)."""
    columns = ["porosity", *(c for c in meta.get("feature_columns") or [] if c != "porosity")]
    for c in columns:
        if c not in df.columns:
            raise ValueError(f"dataset: {path}: column {c!r} is missing (the metadata names it)")
        col = df[c]
        if not pd.api.types.is_numeric_dtype(col) or pd.api.types.is_bool_dtype(col):
            raise ValueError(f"dataset: {path}: column {c!r} must be numeric, got {col.dtype}")
        v = col.to_numpy(dtype=float)
        if not np.isfinite(v).all():
            raise ValueError(
                f"dataset: {path}: column {c!r} row {int(np.argmin(np.isfinite(v)))} is not finite"
            )
    y = df["porosity"].to_numpy(dtype=float)
    if len(y) and not ((y >= 0) & (y <= 1)).all():
        k = int(np.argmax((y < 0) | (y > 1)))
        raise ValueError(f"dataset: {path}: porosity row {k} = {y[k]:g}, allowed 0-1")


def combine(paths: Sequence[str | Path], test_fraction: float = 0.2, seed: int = 0):
    """Concatenate datasets of the same classification and axis from several packings, split by run_id.

    Returns (DataFrame with ``split`` replaced by the by-packing split and ``split_random`` keeping the
    original per-run random split, meta of the first with ``split.method = "by-run"`` and ``run_ids``).
    """
    frames, metas = [], []
    for p in paths:
        df, meta = load_dataset(p)
        frames.append(df)
        metas.append(meta)
    keys = {(m["classification"], m["axis"]) for m in metas}
    if len(keys) != 1:
        raise ValueError(
            f"paths: datasets mix classifications/axes {sorted(keys)}; combine one kind at a time"
        )
    df = pd.concat(frames, ignore_index=True)
    df["split_random"] = df["split"]
    df["split"] = split_by_run(df, test_fraction, seed)
    meta = dict(metas[0])
    meta["split"] = {"method": "by-run", "test_fraction": test_fraction, "seed": seed}
    meta["run_ids"] = sorted(df["run_id"].unique().tolist())
    meta["provenance"] = [m.get("provenance") for m in metas]
    return df, meta


def read_dataset(path: str | os.PathLike):
    """(DataFrame, meta) of a dataset Parquet file (:func:`load_dataset`), as training reads it."""
    return load_dataset(path)


def dataset_features(df, meta: dict) -> tuple[list[str], list[str]]:
    """(features, fraction_features) of a dataset: ``location`` first, then the class fractions."""
    cols = list(meta.get("feature_columns") or [])
    if not cols:
        cols = [c for c in df.columns if c in ("fine", "coarse") or (c[:1] == "f" and c[1:].isdigit())]
    fractions = [c for c in cols if c != "location"]
    features = (["location"] if "location" in df.columns else []) + fractions
    missing = [c for c in features if c not in df.columns]
    if missing:
        raise ValueError(f"dataset lacks feature column(s) {missing}")
    return features, fractions
