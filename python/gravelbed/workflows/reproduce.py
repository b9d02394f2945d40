"""One-command reproduction of the paper's pipeline: ``gravelbed reproduce --scale small|paper -o run/``.

Paper: V. H. Bui, M. D. Bui, P. Rutschmann (2019), Combination of Discrete Element Method and Artificial
Neural Network for Predicting Porosity of Gravel-Bed River, Water 11(7), 1461, doi:10.3390/w11071461,
sections 3.3-3.5: DEM infiltration of fines into a gravel bed in the bridging (Case-3) and percolation
(Case-4) regime, 500 z-planes and 800 x-planes of each bed, Dataset-1...8, one FNN per dataset, Tables 5
and 6 (R, RMSE, MAE on the test planes), Figures 9, 11 and 12.

Stages, each in its own folder under OUTDIR with a ``manifest.json`` beside its outputs::

    dem/bridging, dem/percolation   scenario -> snapshot.h5 (gravel pack, fines fed and settled)
    sections                        profile_<regime>_<axis>.parquet (eqs 5-10), slabs_<regime>.parquet
    datasets                        dataset-1...8.parquet, index.json (gravelbed.datasets.build_datasets)
    fnn/dataset-<n>                 model.json, report.json, predictions.parquet (gravelbed.surrogate)
    report                          OUTDIR/tables.md, OUTDIR/figures/*.png, OUTDIR/summary.json

A manifest holds the hash of the stage's inputs (scenario fingerprint, upstream files' SHA-256, parameters,
gravelbed version) and the SHA-256 of each output. A stage is skipped when its manifest's input hash equals
the current one and every output is present with the recorded hash; otherwise it runs, and the stages
downstream see new upstream hashes and run too (a stage whose upstream was rerun with byte-identical
output stays skipped). A DEM stage that was interrupted resumes from the engine checkpoint in its folder
(``gravelbed.engines.native``, bit-identical continuation) when the checkpoint's scenario fingerprint
matches; with ``runs`` a finished snapshot of the same scenario (same fingerprint, native engine) found
in ``runs/*/snapshot.h5`` is copied in instead of running the DEM again. Every file is written atomically.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import shutil
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from .._version import __version__
from ..io.atomic import atomic_write, atomic_write_text
from ..io.hashing import file_sha256, json_sha256
from ..io.paths import examples_dir

if TYPE_CHECKING:  # pragma: no cover
    from ..progress import Progress

__all__ = [
    "PAPER",
    "PAPER_TABLES",
    "SCALES",
    "STAGE_ORDER",
    "ReproduceSettings",
    "make_settings",
    "StageResult",
    "scenario_files",
    "reproduce",
]

PAPER = (
    "V. H. Bui, M. D. Bui, P. Rutschmann (2019), Combination of Discrete Element Method and Artificial "
    "Neural Network for Predicting Porosity of Gravel-Bed River, Water 11(7), 1461, doi:10.3390/w11071461"
)
#: the paper's Table 5 (Datasets 1-4, z) and Table 6 (Datasets 5-8, x): FNN scores on the test planes,
#: copied from the paper's text (/work/shared/reference/seed-paper-dem-ann-porosity.txt, section 3.5)
PAPER_TABLES: dict[int, dict[str, float]] = {
    1: {"R": 0.965968, "RMSE": 0.015736, "MAE": 0.009580},
    2: {"R": 0.989206, "RMSE": 0.008786, "MAE": 0.006548},
    3: {"R": 0.990841, "RMSE": 0.007807, "MAE": 0.004898},
    4: {"R": 0.994024, "RMSE": 0.005753, "MAE": 0.003155},
    5: {"R": 0.9298, "RMSE": 0.0113, "MAE": 0.0080},
    6: {"R": 0.9786, "RMSE": 0.0063, "MAE": 0.0050},
    7: {"R": 0.9236, "RMSE": 0.0097, "MAE": 0.0056},
    8: {"R": 0.9748, "RMSE": 0.0060, "MAE": 0.0041},
}
REGIMES = ("bridging", "percolation")
NEAREST_PLANE = "nearest training plane"
#: scale -> scenario file names (looked up in the examples folder) and the paper's plane counts
SCALES: dict[str, dict[str, Any]] = {
    "small": {
        "bridging": "case3_bridging_small.toml",
        "percolation": "case4_percolation_small.toml",
        "z_planes": 500,
        "x_planes": 800,
    },
    "paper": {
        "bridging": "case3_bridging_paper.toml",
        "percolation": "case4_percolation_paper.toml",
        "z_planes": 500,
        "x_planes": 800,
    },
}
STAGE_ORDER = ("dem", "sections", "datasets", "fnn", "report")


class ReproduceSettings(BaseModel):
    """Parameters of the analysis stages (the DEM is set by the two scenarios)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    z_planes: Annotated[int, Field(ge=10, le=100_000)] = 500
    """planes along the depth (paper: 500)"""
    x_planes: Annotated[int, Field(ge=10, le=100_000)] = 800
    """planes along the flume (paper: 800)"""
    classify_by: Literal["sphere", "section"] = "section"
    """grain-size class of a cut grain: its circle on the plane (paper eq. 8) or the grain's own diameter"""
    fig9_slabs: Annotated[int, Field(ge=2, le=1000)] = 10
    """slabs of the volumetric fine-fraction profile of Fig. 9 (the paper reduced 500 points to 10)"""
    split_seed: Annotated[int, Field(ge=0)] = 0
    """seed of the random 80/20 split of planes (the paper's split)"""
    hidden: Annotated[int, Field(ge=1, le=1024)] = 8
    """hidden units of the FNN (paper: 8)"""
    n_ensemble: Annotated[int, Field(ge=1, le=100)] = 5
    """networks per dataset; the prediction is their mean (paper: 1)"""
    max_iter: Annotated[int, Field(ge=1, le=1_000_000)] = 2000
    """Adam epochs at most (early stopping on a validation share of the training planes)"""
    fnn_seed: Annotated[int, Field(ge=0)] = 0
    """seed of the FNN initialisation and minibatches"""
    threads: Annotated[int, Field(ge=1)] | None = None
    """DEM worker threads (results do not depend on it)"""


def make_settings(**values) -> ReproduceSettings:
    """``ReproduceSettings(**values)``; bad values raise one ``ValueError`` naming each field and rule."""
    from pydantic import ValidationError

    try:
        return ReproduceSettings(**values)
    except ValidationError as e:
        msgs = [
            f"{'.'.join(map(str, err['loc']))}: {err['msg']} (got {err.get('input')!r})" for err in e.errors()
        ]
        raise ValueError("; ".join(msgs)) from None


@dataclass
class StageResult:
    """What one stage did in this invocation."""

    name: str
    ran: bool
    wall_s: float
    folder: Path
    manifest: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------------------------------
# scenario files


def scenario_files(scale: str, examples: str | Path | None = None) -> dict[str, Path]:
    """{regime: scenario path} of a scale, looked up by file name in ``examples`` (default: the repository's
    examples folder)."""
    if scale not in SCALES:
        raise ValueError(f"scale: {scale!r} is not allowed (allowed: {', '.join(map(repr, SCALES))})")
    folder = Path(examples) if examples is not None else examples_dir()
    out = {}
    for regime in REGIMES:
        p = folder / SCALES[scale][regime]
        if not p.exists():
            raise FileNotFoundError(f"--scale {scale}: scenario {p} does not exist (give --examples DIR)")
        out[regime] = p
    return out


def _as_scenario(s):
    from ..scenario import Scenario, load_scenario

    return s if isinstance(s, Scenario) else load_scenario(s)


# ------------------------------------------------------------------------------------------------------
# manifests


def _read_manifest(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _up_to_date(folder: Path, manifest: dict[str, Any] | None, ihash: str) -> bool:
    if not manifest or manifest.get("input_hash") != ihash:
        return False
    outs = manifest.get("outputs") or {}
    return bool(outs) and all(
        (folder / rel).is_file() and file_sha256(folder / rel) == sha for rel, sha in outs.items()
    )


class _Pipeline:
    """Runs stages with manifests; reports one line per stage through ``log``."""

    def __init__(self, outdir: Path, log: Callable[[str], None], progress_factory: Callable[[], Progress]):
        self.outdir = outdir
        self.log = log
        self.progress_factory = progress_factory
        self.results: list[StageResult] = []

    def stage(
        self,
        name: str,
        folder: Path,
        inputs: dict[str, Any],
        outputs: list[str],
        run: Callable[[Path], dict[str, Any] | None],
    ) -> StageResult:
        """Run ``run(folder)`` unless the stage is up to date; ``run`` writes ``outputs`` (paths relative to
        ``folder``) and returns extra information for the manifest."""
        inputs = {**inputs, "gravelbed_version": __version__}
        ihash = json_sha256(inputs)
        mpath = folder / "manifest.json"
        old = _read_manifest(mpath)
        if _up_to_date(folder, old, ihash):
            self.log(f"· {name}: up to date, skipped")
            res = StageResult(name, False, 0.0, folder, old)
            self.results.append(res)
            return res
        folder.mkdir(parents=True, exist_ok=True)
        mpath.unlink(missing_ok=True)  # an interrupted run must not leave a manifest that looks complete
        self.log(f"▶ {name}")
        t0 = time.perf_counter()
        info = run(folder) or {}
        wall = time.perf_counter() - t0
        missing = [o for o in outputs if not (folder / o).is_file()]
        if missing:
            raise RuntimeError(f"stage {name}: did not write {missing}")  # a bug in the stage, not user input
        manifest = {
            "stage": name,
            "input_hash": ihash,
            "inputs": inputs,
            "outputs": {o: file_sha256(folder / o) for o in outputs},
            "wall_s": wall,
            "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "info": info,
        }
        atomic_write_text(mpath, json.dumps(manifest, indent=1, default=str) + "\n")
        self.log(f"✓ {name} {_fmt_s(wall)}")
        res = StageResult(name, True, wall, folder, manifest)
        self.results.append(res)
        return res


def _silent(msg: str) -> None:
    pass


def _to_stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


def _fmt_s(s: float) -> str:
    return f"{s:.1f} s" if s < 120 else f"{s / 60:.1f} min"


# ------------------------------------------------------------------------------------------------------
# stage: DEM (pack the gravel, feed the fines, settle)


class _StageTimer:
    """Progress sink that forwards to another one and adds up the wall time spent in each scenario stage.

    The driver reports the label of the stage a chunk belonged to and runs the stages in order, so a label
    that differs from the current stage's moves the pointer to its next occurrence (labels may repeat)."""

    def __init__(self, inner):
        self.inner = inner
        self.labels: list[str] = []
        self.seconds: list[float] = []
        self._i = 0
        self._t = time.perf_counter()

    def start(self, total_time, stages):
        self.labels, self.seconds, self._i = list(stages), [0.0] * len(stages), 0
        self._t = time.perf_counter()
        self.inner.start(total_time, stages)

    def update(self, *, stage, sim_time, step, kinetic_energy, n, completed=None, inserted=None):
        now = time.perf_counter()
        if self.labels[self._i] != stage:
            self._i = self.labels.index(stage, self._i + 1)
        self.seconds[self._i] += now - self._t
        self._t = now
        self.inner.update(
            stage=stage,
            sim_time=sim_time,
            step=step,
            kinetic_energy=kinetic_energy,
            n=n,
            completed=completed,
            inserted=inserted,
        )

    def message(self, text):
        self.inner.message(text)

    def finish(self):
        self.inner.finish()


def _phase_of_stages(scn) -> list[str]:
    """'pack' for the stages before the first insert of a second material (the fines), else 'infiltrate'."""
    first = None
    phase = "pack"
    out = []
    for st in scn.stages:
        if st.type == "insert":
            first = st.material if first is None else first
            if st.material != first:
                phase = "infiltrate"
        out.append(phase)
    return out


def _seed_snapshot(runs: Path, fingerprint: str) -> Path | None:
    """A finished native snapshot under ``runs`` (``runs/snapshot.h5`` or ``runs/*/snapshot.h5``) whose
    scenario has ``fingerprint``."""
    from ..scenario import Scenario, ScenarioError
    from ..snapshot import Snapshot, SnapshotError

    for cand in [runs / "snapshot.h5", *sorted(runs.glob("*/snapshot.h5"))]:
        if not cand.is_file():
            continue
        try:
            prov = Snapshot.load(cand).provenance
            fp = Scenario.from_dict(prov.get("scenario") or {}).fingerprint()
        except (SnapshotError, ScenarioError, OSError):
            continue
        if fp == fingerprint and prov.get("engine") == "native":
            return cand
    return None


def _dem_stage(pipe: _Pipeline, regime: str, scn, runs: Path | None) -> StageResult:
    from ..engines import native

    fp = scn.fingerprint()
    folder = pipe.outdir / "dem" / regime
    labels = [scn.stage_label(i) for i in range(len(scn.stages))]

    def run(folder: Path) -> dict[str, Any]:
        snap_path = folder / scn.output.snapshot
        seed = _seed_snapshot(runs, fp) if runs is not None else None
        if seed is not None:
            atomic_write(snap_path, lambda tmp: shutil.copyfile(seed, tmp))
            pipe.log(f"  seeded from {seed} (same scenario fingerprint)")
            return {"seeded_from": str(seed), "n_grains": _n_grains(snap_path)}
        ckpt = folder / scn.output.checkpoint
        resume = False
        if ckpt.exists():
            try:
                state, fp_old, _ = native.read_checkpoint(ckpt)
                resume = fp_old == fp
            except native.NativeRunError:
                resume = False
            if resume:
                pipe.log(f"  resuming from {ckpt} (stage {state.stage + 1}/{len(scn.stages)})")
        timer = _StageTimer(pipe.progress_factory())
        snap = native.run(scn, folder, resume=resume, progress=timer)
        by_phase: dict[str, float] = {}
        for phase, seconds in zip(_phase_of_stages(scn), timer.seconds, strict=True):
            by_phase[phase] = by_phase.get(phase, 0.0) + seconds
        return {
            "resumed": resume,
            "n_grains": len(snap),
            "sim_time_s": float(snap.time),
            "wall_s_by_scenario_stage": [[lab, sec] for lab, sec in zip(labels, timer.seconds, strict=True)],
            "wall_s_by_phase": by_phase,
        }

    inputs = {
        "scenario_fingerprint": fp,
        "engine": "native",
        "snapshot_name": scn.output.snapshot,
        "scenario": scn.fingerprint_content(),
    }
    return pipe.stage(f"dem/{regime}", folder, inputs, [scn.output.snapshot], run)


def _n_grains(path: Path) -> int:
    from ..snapshot import Snapshot

    return len(Snapshot.load(path))


# ------------------------------------------------------------------------------------------------------
# stage: sections


def _sections_stage(pipe: _Pipeline, snaps: dict[str, Path], st: ReproduceSettings) -> StageResult:
    from ..analysis import sections
    from ..analysis.slabs import slab_profile
    from ..io.tables import write_profile
    from ..learn.datasets import C1_EDGES_MM, C2_EDGE_MM
    from ..snapshot import Snapshot

    planes = {"z": st.z_planes, "x": st.x_planes}
    outputs = [f"profile_{r}_{a}.parquet" for r in REGIMES for a in planes] + [
        f"slabs_{r}.parquet" for r in REGIMES
    ]

    def run(folder: Path) -> dict[str, Any]:
        info = {}
        for regime in REGIMES:
            snap = Snapshot.load(snaps[regime])
            for axis, n in planes.items():
                df = sections.profile(
                    snap,
                    axis=axis,
                    planes=n,
                    classify_by=("sphere", "section"),
                    class_edges_mm=C1_EDGES_MM,
                    fines_mm=C2_EDGE_MM,
                )
                write_profile(df, folder / f"profile_{regime}_{axis}.parquet")
            slabs = slab_profile(snap, slabs=st.fig9_slabs, fines_mm=C2_EDGE_MM)
            write_profile(slabs, folder / f"slabs_{regime}.parquet")
            geom = slabs.attrs["gravelbed"]["geometry"]
            info[regime] = {
                "n_grains": len(snap),
                "z_floor": geom["z_floor"],
                "z_surface": geom["z_surface"],
                "bulk_porosity_slabs": float(
                    1.0 - slabs["V_s"].sum() / slabs["V_t"].sum()
                ),  # volume-weighted: the bed below the surface
                "fine_fraction_bed": float(
                    (slabs["fine"].fillna(0) * slabs["V_s"]).sum() / slabs["V_s"].sum()
                ),
                "fine_fraction_slabs_top_down": slabs["fine"][::-1].fillna(0).round(4).tolist(),
            }
        return info

    inputs = {
        "snapshots": {r: file_sha256(p) for r, p in snaps.items()},
        "z_planes": st.z_planes,
        "x_planes": st.x_planes,
        "fig9_slabs": st.fig9_slabs,
    }
    return pipe.stage("sections", pipe.outdir / "sections", inputs, outputs, run)


# ------------------------------------------------------------------------------------------------------
# stage: datasets


def _datasets_stage(pipe: _Pipeline, snaps: dict[str, Path], st: ReproduceSettings) -> StageResult:
    from ..learn import datasets
    from ..snapshot import Snapshot

    outputs = [f"dataset-{n}.parquet" for n in datasets.DATASETS] + ["index.json"]

    def run(folder: Path) -> None:
        b = Snapshot.load(snaps["bridging"])
        p = Snapshot.load(snaps["percolation"])
        datasets.build_datasets(
            b, p, folder, st.z_planes, st.x_planes, seed=st.split_seed, classify_by=st.classify_by
        )

    inputs = {
        "snapshots": {r: file_sha256(p) for r, p in snaps.items()},
        "z_planes": st.z_planes,
        "x_planes": st.x_planes,
        "classify_by": st.classify_by,
        "split_seed": st.split_seed,
    }
    return pipe.stage("datasets", pipe.outdir / "datasets", inputs, outputs, run)


# ------------------------------------------------------------------------------------------------------
# stage: one FNN per dataset


def _fnn_stage(pipe: _Pipeline, n: int, dataset: Path, st: ReproduceSettings) -> StageResult:
    from .. import surrogate
    from ..io.tables import write_parquet

    outputs = ["model.json", "report.json", "predictions.parquet"]

    def run(folder: Path) -> dict[str, Any]:
        pipe.log(f"  training {st.n_ensemble} FNN(s) on Dataset-{n}")
        est, rep = surrogate.train_dataset(
            dataset,
            hidden=st.hidden,
            n_ensemble=st.n_ensemble,
            seed=st.fnn_seed,
            split="paper",
            honest=False,  # one packing per dataset: there is no split by packing
            max_iter=st.max_iter,
        )
        est.save(folder / "model.json")
        atomic_write_text(folder / "report.json", json.dumps(rep, indent=1, default=str) + "\n")
        df, meta = surrogate.read_dataset(dataset)
        features, _ = surrogate.dataset_features(df, meta)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", surrogate.OutOfTrainingRangeWarning)
            d = est.portable().predict_details(df[features])
        pred = pd.DataFrame(
            {
                "plane": df["plane"].to_numpy(),
                "location": df["location"].to_numpy(),
                "porosity": df["porosity"].to_numpy(),
                "predicted": d["porosity"],
                "lower": d["lower"],
                "upper": d["upper"],
                "split": df["split"].astype(str).to_numpy(),
            }
        )
        write_parquet(pred, folder / "predictions.parquet", {"dataset": n, "axis": meta["axis"]})
        return {"test": rep["test"], "train": rep["train"], "n_iter": est.n_iter_}

    inputs = {
        "dataset": file_sha256(dataset),
        "hidden": st.hidden,
        "n_ensemble": st.n_ensemble,
        "max_iter": st.max_iter,
        "fnn_seed": st.fnn_seed,
        "split": "paper",
    }
    return pipe.stage(f"fnn/dataset-{n}", pipe.outdir / "fnn" / f"dataset-{n}", inputs, outputs, run)


# ------------------------------------------------------------------------------------------------------
# stage: report (tables, figures, summary)


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}"


def _table_md(title: str, numbers: list[int], scores: dict[int, dict], meta: dict[int, dict], nd: int) -> str:
    lines = [
        f"### {title}",
        "",
        "| Dataset | regime | classification | planes (train/test) | plane spacing (mm) "
        "| R run | R paper | RMSE run | RMSE paper | MAE run | MAE paper |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n in numbers:
        s, p, m = scores[n], PAPER_TABLES[n], meta[n]
        cells = [_fmt(v, nd) for k in ("R", "RMSE", "MAE") for v in (s[k], p[k])]
        lines.append(
            f"| {n} | {m['regime']} | {m['classification']} | {m['n_train']}/{m['n_test']} "
            f"| {m['spacing_mm']:.3f} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines) + "\n"


def _baseline_rows(datasets_dir: Path, fnn: dict[int, StageResult]) -> list[dict[str, Any]]:
    """The empirical predictors and packing models of ``gravelbed.baselines`` on each dataset's test planes,
    beside the saved FNN."""
    from ..learn.baselines import compare

    rows = []
    for n, res in fnn.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # out-of-range inputs of the formulas: scored as they come
            got, _, _ = compare(datasets_dir / f"dataset-{n}.parquet", model=res.folder / "model.json")
        rows += [{**r, "number": n} for r in got]
        rows.append({**_nearest_plane(datasets_dir / f"dataset-{n}.parquet"), "number": n})
    return rows


def _nearest_plane(path: Path) -> dict[str, Any]:
    """Scores of copying the porosity of the nearest training plane to each test plane (no grain sizes):
    what a random split of planes gives away to a model that only memorises."""
    from ..analysis.metrics import scores
    from ..learn.datasets import load_dataset

    df, _ = load_dataset(path)
    tr, te = df[df["split"] == "train"], df[df["split"] == "test"]
    loc = tr["location"].to_numpy()
    order = np.argsort(loc)
    k = np.clip(np.searchsorted(loc[order], te["location"].to_numpy()), 1, len(loc) - 1)
    lo, hi = order[k - 1], order[k]
    x = te["location"].to_numpy()
    pick = np.where(np.abs(x - loc[lo]) <= np.abs(x - loc[hi]), lo, hi)
    s = scores(tr["porosity"].to_numpy()[pick], te["porosity"].to_numpy())
    return {"dataset": path.stem, "split": "paper", "method": NEAREST_PLANE, **s}


def _baselines_md(rows: list[dict[str, Any]]) -> str:
    lines = [
        "### Baselines on the same test planes (RMSE)",
        "",
        "The FNN against the training-set mean, the porosity of the nearest training plane (no grain sizes: "
        "what the random split of planes gives away) and the best of the empirical porosity predictors and "
        "packing models of `gravelbed baselines` (default and fitted monosized porosity, "
        "docs/predictors.md).",
        "",
        "| Dataset | FNN | training mean | nearest training plane | best predictor or packing model "
        "| its RMSE |",
        "|---|---:|---:|---:|---|---:|",
    ]
    for n in sorted({r["number"] for r in rows}):
        mine = [r for r in rows if r["number"] == n]
        fnn = next(r for r in mine if r["method"].startswith("FNN"))
        mean = next(r for r in mine if r["method"] == "training mean")
        near = next(r for r in mine if r["method"] == NEAREST_PLANE)
        best = min((r for r in mine if all(r is not o for o in (fnn, mean, near))), key=lambda r: r["RMSE"])
        lines.append(
            f"| {n} | {_fmt(fnn['RMSE'])} | {_fmt(mean['RMSE'])} | {_fmt(near['RMSE'])} | {best['method']} "
            f"| {_fmt(best['RMSE'])} |"
        )
    return "\n".join(lines) + "\n"


def _tables_text(scores: dict[int, dict], meta: dict[int, dict], st: ReproduceSettings) -> str:
    return (
        "# Tables 5 and 6 analogues: FNN porosity on the test planes\n\n"
        f"Paper columns: Tables 5 and 6 of {PAPER}, at their printed precision.\n"
        f"This run: {st.n_ensemble} network(s) of {st.hidden} sigmoid hidden units per dataset "
        "(prediction = their mean), trained on the paper's seeded random 80/20 split of planes; "
        f"grain-size class of a cut grain by {st.classify_by!r}. Adjacent planes are near duplicates, "
        "so a random split of planes scores interpolation between neighbours (as in the paper).\n\n"
        + _table_md("Table 5 analogue: along the depth (z-planes)", [1, 2, 3, 4], scores, meta, 6)
        + "\n"
        + _table_md("Table 6 analogue: along the flume (x-planes)", [5, 6, 7, 8], scores, meta, 4)
    )


def _save_png(fig, path: Path) -> None:
    from ..plots.save import save_figure

    save_figure(fig, path, dpi=130)


def _fig9(prof: dict[str, pd.DataFrame], slabs: dict[str, pd.DataFrame], path: Path):
    """Fig. 9: fines (grains finer than 2 mm, by their own diameter) as a share of the solid, along depth."""
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, 2, figsize=(7.5, 4.5), sharey=False)
    for ax, regime, tag in zip(axs, REGIMES, "ab", strict=True):
        df, sl = prof[regime], slabs[regime]
        zs = df.attrs["gravelbed"]["geometry"]["z_surface"]
        ax.plot(df["fine_sphere"], zs - df["location"], "-", color="#8b008b", lw=0.8, label="planes (area)")
        ax.plot(sl["fine"], zs - sl["location"], "o-", color="#1f77b4", ms=4, lw=1.0, label="slabs (volume)")
        ax.invert_yaxis()
        ax.set_xlabel("fine fraction (d < 2 mm)")
        ax.set_title(f"({tag}) {regime}", fontsize=10)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("depth below the bed surface (m)")
    axs[0].legend(fontsize=8)
    fig.suptitle("Fig. 9 analogue: fine fraction against depth", fontsize=10)
    fig.tight_layout()
    _save_png(fig, path)


def _fig_fnn(preds: dict[int, pd.DataFrame], pairs, axis: str, title: str, path: Path):
    """Figs 11/12: per regime, DEM and FNN porosity along the axis, then one test-set scatter per dataset."""
    import matplotlib.pyplot as plt

    from ..analysis.metrics import scores

    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, 4)
    colors = {0: "#1f77b4", 1: "#d62728"}
    tags = iter("abcdefgh")
    for row, (regime, numbers) in enumerate(pairs):
        ax = fig.add_subplot(grid[row, :2])
        dem = preds[numbers[0]].sort_values("location")
        if axis == "z":
            ax.plot(dem["porosity"], dem["location"], ":", color="#8b008b", lw=1.4, label="DEM")
        else:
            ax.plot(dem["location"], dem["porosity"], "-.", color="#8b008b", lw=1.2, label="DEM")
        for k, n in enumerate(numbers):
            p = preds[n].sort_values("location")
            xy = (p["predicted"], p["location"]) if axis == "z" else (p["location"], p["predicted"])
            ax.plot(*xy, "-", color=colors[k], lw=0.9, label=f"FNN Dataset-{n}")
        if axis == "z":
            ax.set_xlabel("porosity")
            ax.set_ylabel("z (m)")
        else:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("porosity")
        ax.set_title(f"({next(tags)}) {regime}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        for k, n in enumerate(numbers):
            a = fig.add_subplot(grid[row, 2 + k])
            te = preds[n][preds[n]["split"] == "test"]
            s = scores(te["predicted"], te["porosity"])
            lo = float(min(te["porosity"].min(), te["predicted"].min()))
            hi = float(max(te["porosity"].max(), te["predicted"].max()))
            a.plot([lo, hi], [lo, hi], "k-", lw=0.8)
            a.plot(te["porosity"], te["predicted"], "o", ms=3, alpha=0.6, color=colors[k])
            a.set_aspect("equal", adjustable="datalim")
            a.grid(alpha=0.3)
            a.set_title(f"({next(tags)}) Dataset-{n} test: R {s['R']:.3f}, RMSE {s['RMSE']:.4f}", fontsize=8)
            a.set_xlabel("porosity (DEM)")
            a.set_ylabel("porosity (FNN)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    _save_png(fig, path)


def _report_stage(
    pipe: _Pipeline,
    scenarios: dict[str, Any],
    dem: dict[str, StageResult],
    sec: StageResult,
    ds: StageResult,
    fnn: dict[int, StageResult],
    st: ReproduceSettings,
) -> StageResult:
    from ..io.tables import read_parquet, read_profile
    from ..learn.datasets import DATASETS, load_dataset

    outdir = pipe.outdir
    figs = ["figures/fig09_fine_fraction.png", "figures/fig11_depth.png", "figures/fig12_flume.png"]
    outputs = ["tables.md", "baselines.csv", "summary.json", *figs]

    def run(folder: Path) -> dict[str, Any]:
        prof = {r: read_profile(sec.folder / f"profile_{r}_z.parquet") for r in REGIMES}
        slabs = {r: read_profile(sec.folder / f"slabs_{r}.parquet") for r in REGIMES}
        preds = {n: read_parquet(fnn[n].folder / "predictions.parquet")[0] for n in DATASETS}
        scores, meta = {}, {}
        for n in DATASETS:
            rep = json.loads((fnn[n].folder / "report.json").read_text(encoding="utf-8"))
            df, dmeta = load_dataset(ds.folder / f"dataset-{n}.parquet")
            scores[n] = {k: rep["test"][k] for k in ("R", "RMSE", "MAE", "n", "coverage")}
            scores[n]["train"] = {k: rep["train"][k] for k in ("R", "RMSE", "MAE", "n")}
            loc = np.sort(df["location"].to_numpy())
            meta[n] = {
                "regime": dmeta["regime"],
                "classification": dmeta["classification"],
                "axis": dmeta["axis"],
                "n_train": rep["n_train"],
                "n_test": rep["n_test"],
                "spacing_mm": float(np.mean(np.diff(loc)) * 1e3),
                "empty_planes": dmeta.get("empty_planes"),
            }
        base = _baseline_rows(ds.folder, fnn)
        table = pd.DataFrame(base)
        atomic_write(folder / "baselines.csv", lambda tmp: table.to_csv(tmp, index=False))
        atomic_write_text(folder / "tables.md", _tables_text(scores, meta, st) + "\n" + _baselines_md(base))
        _fig9(prof, slabs, folder / figs[0])
        _fig_fnn(
            preds,
            [("bridging", (1, 2)), ("percolation", (3, 4))],
            "z",
            "Fig. 11 analogue: FNN against DEM porosity along the depth (z-planes)",
            folder / figs[1],
        )
        _fig_fnn(
            preds,
            [("bridging", (5, 6)), ("percolation", (7, 8))],
            "x",
            "Fig. 12 analogue: FNN against DEM porosity along the flume (x-planes)",
            folder / figs[2],
        )
        summary = {
            "paper": PAPER,
            "settings": st.model_dump(),
            "scenarios": {
                r: {"source": scenarios[r]["source"], "fingerprint": scenarios[r]["fingerprint"]}
                for r in REGIMES
            },
            "dem": {r: dem[r].manifest.get("info", {}) for r in REGIMES},
            "beds": sec.manifest.get("info", {}),
            "datasets": {str(n): meta[n] for n in DATASETS},
            "scores_test": {str(n): scores[n] for n in DATASETS},
            "paper_scores_test": {str(n): PAPER_TABLES[n] for n in DATASETS},
            "stage_wall_s": {
                r.name: r.manifest.get("wall_s") for r in [*dem.values(), sec, ds, *fnn.values()]
            },
            "gravelbed_version": __version__,
        }
        atomic_write_text(folder / "summary.json", json.dumps(summary, indent=1, default=str) + "\n")
        return None

    upstream = [*dem.values(), sec, ds, *fnn.values()]
    inputs = {
        "upstream": {r.name: r.manifest["outputs"] for r in upstream},
        "scenario_sources": {r: scenarios[r]["source"] for r in REGIMES},
        "settings": st.model_dump(),
        "paper": PAPER_TABLES,
    }
    res = pipe.stage("report", outdir, inputs, outputs, run)
    return res


# ------------------------------------------------------------------------------------------------------
# the pipeline


def reproduce(
    bridging,
    percolation,
    outdir: str | Path,
    settings: ReproduceSettings | None = None,
    runs: str | Path | None = None,
    until: str | None = None,
    quiet: bool = False,
    log: Callable[[str], None] | None = None,
    progress_factory: Callable[[], Progress] | None = None,
) -> list[StageResult]:
    """Run (or bring up to date) the whole reproduction in ``outdir``; returns what each stage did.

    ``bridging`` / ``percolation``: scenarios (``Scenario`` or TOML path) of Case-3 and Case-4.
    ``runs``: folder of finished runs to seed the DEM stages from (matched by scenario fingerprint).
    ``until``: stop after this stage ('dem', 'sections', 'datasets', 'fnn'; default: all, to 'report').
    ``log``: receives one plain line per stage event (default: stderr, nothing with ``quiet``).
    ``progress_factory``: makes the progress sink of each DEM stage (default: silent).
    """
    from ..progress import NullProgress

    st = settings or ReproduceSettings()
    if until is not None and until not in STAGE_ORDER:
        raise ValueError(f"until: {until!r} is not allowed (allowed: {', '.join(STAGE_ORDER)})")
    last = STAGE_ORDER.index(until) if until else len(STAGE_ORDER) - 1
    runs_dir = Path(runs) if runs is not None else None
    if runs_dir is not None and not runs_dir.is_dir():
        raise FileNotFoundError(f"runs: {runs_dir} is not a folder")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    if log is None:
        log = _silent if quiet else _to_stderr
    pipe = _Pipeline(outdir, log, progress_factory or NullProgress)
    scns, sources = {}, {}
    for regime, s in (("bridging", bridging), ("percolation", percolation)):
        scn = _as_scenario(s)
        if st.threads is not None:
            scn = scn.model_copy(
                update={"simulation": scn.simulation.model_copy(update={"threads": st.threads})}
            )
        scns[regime] = scn
        sources[regime] = {"source": str(s) if not hasattr(s, "stages") else "<Scenario>"}
        sources[regime]["fingerprint"] = scn.fingerprint()

    dem = {r: _dem_stage(pipe, r, scns[r], runs_dir) for r in REGIMES}
    if last < 1:
        return pipe.results
    snaps = {r: dem[r].folder / scns[r].output.snapshot for r in REGIMES}
    sec = _sections_stage(pipe, snaps, st)
    if last < 2:
        return pipe.results
    ds = _datasets_stage(pipe, snaps, st)
    if last < 3:
        return pipe.results
    fnn = {n: _fnn_stage(pipe, n, ds.folder / f"dataset-{n}.parquet", st) for n in PAPER_TABLES}
    if last < 4:
        return pipe.results
    _report_stage(pipe, sources, dem, sec, ds, fnn, st)
    total = sum(r.wall_s for r in pipe.results)
    ran = sum(r.ran for r in pipe.results)
    pipe.log(
        f"reproduction in {outdir}: {ran} of {len(pipe.results)} stages ran ({_fmt_s(total)}); "
        f"see {outdir / 'tables.md'}"
    )
    return pipe.results
