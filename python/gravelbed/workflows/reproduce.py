"""One-command reproduction of the paper's pipeline: ``gravelbed reproduce --scale small|paper -o run/``.

Paper: V. H. Bui, M. D. Bui, P. Rutschmann (2019), Combination of Discrete Element Method and Artificial
Neural Network for Predicting Porosity of Gravel-Bed River, Water 11(7), 1461, doi:10.3390/w11071461,
sections 3.3-3.5: DEM infiltration of fines into a gravel bed in the bridging (Case-3) and percolation
(Case-4) regime, 500 z-planes and 800 x-planes of each bed, Dataset-1...8, one FNN per dataset, Tables 5
and 6 (R, RMSE, MAE on the test planes), Figures 9, 11 and 12.

Stages, each in its own folder under OUTDIR with a ``manifest.json`` beside its outputs::

    dem/bridging, dem/percolation   scenario -> snapshot.h5 (gravel pack, fines fed and settled)
    sections                        profile_<regime>_<axis>.parquet (eqs 5-10), slabs_<regime>.parquet
    datasets                        dataset-1...8.parquet, index.json, from the sections stage's profile files
                                    (gravelbed.learn.datasets.datasets_from_profiles)
    fnn/dataset-<n>                 model.json, report.json, predictions.parquet (gravelbed.learn.training)
    report                          OUTDIR/tables.md, OUTDIR/figures/*.png, OUTDIR/summary.json

A manifest holds the hash of the stage's inputs (scenario fingerprint, upstream files' SHA-256, parameters,
gravelbed version) and the SHA-256 of each output. A stage is skipped when its manifest's input hash equals
the current one and every output is present with the recorded hash; otherwise it runs, and the stages
downstream see new upstream hashes and run too (a stage whose upstream was rerun with byte-identical
output stays skipped). A DEM stage that was interrupted resumes from the engine checkpoint in its folder
(``gravelbed.engines.native``, bit-identical continuation) when the checkpoint's scenario fingerprint
matches; with ``runs`` a finished snapshot of the same scenario (same fingerprint, native engine) found
in ``runs/*/snapshot.h5`` is copied in instead of running the DEM again. Every file is written atomically.

The manifests and the run-or-reuse of the DEM are :mod:`gravelbed.workflows.stages` (shared with
``gravelbed validate``); the report tables are :mod:`gravelbed.workflows.reproduce_tables`, the figures
:mod:`gravelbed.plots.paper`, the analysis settings :mod:`gravelbed.workflows.reproduce_settings` (re-exported
here). This module wires the stages together.
"""

from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from .._version import __version__
from ..io.atomic import atomic_write, atomic_write_text
from ..io.hashing import file_sha256
from ..io.paths import examples_dir
from .reproduce_settings import ReproduceSettings, make_settings
from .reproduce_tables import PAPER, PAPER_TABLES, baseline_rows, baselines_md, tables_text
from .stages import StageResult, Stages, StageTimer, format_seconds, run_or_reuse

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

REGIMES = ("bridging", "percolation")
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


def _silent(msg: str) -> None:
    pass


def _to_stderr(msg: str) -> None:
    print(msg, file=sys.stderr)


# ------------------------------------------------------------------------------------------------------
# stage: DEM (pack the gravel, feed the fines, settle)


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


def _dem_stage(pipe: Stages, regime: str, scn, runs: Path | None) -> StageResult:
    fp = scn.fingerprint()
    folder = pipe.outdir / "dem" / regime
    labels = [scn.stage_label(i) for i in range(len(scn.stages))]

    def run(folder: Path) -> dict[str, Any]:
        timer = StageTimer(pipe.progress_factory())
        got = run_or_reuse(
            scn,
            folder,
            [runs] if runs is not None else [],
            timer,
            lambda msg: pipe.log(f"  {msg}"),
            search_outdir=False,  # the stage's own folder is judged by its manifest
            recursive=False,  # runs/snapshot.h5 and runs/*/snapshot.h5, as --runs says
            copy_into_outdir=True,
        )
        if got.reused:
            return {"seeded_from": str(got.source), "n_grains": len(got.snapshot)}
        by_phase: dict[str, float] = {}
        for phase, seconds in zip(_phase_of_stages(scn), timer.seconds, strict=True):
            by_phase[phase] = by_phase.get(phase, 0.0) + seconds
        return {
            "resumed": got.resumed,
            "n_grains": len(got.snapshot),
            "sim_time_s": float(got.snapshot.time),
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


# ------------------------------------------------------------------------------------------------------
# stage: sections


def _sections_stage(pipe: Stages, snaps: dict[str, Path], st: ReproduceSettings) -> StageResult:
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


def _datasets_stage(
    pipe: Stages, snaps: dict[str, Path], sec: StageResult, st: ReproduceSettings
) -> StageResult:
    """Dataset-1...8 from the profile files of the sections stage (not computed a second time).

    The snapshots are read only for the packings' ``run_id``. The sections stage classifies by sphere and
    by section at once, and a profile's porosity is summed over the classes of its first classification,
    so with ``classify_by="section"`` the porosity column is the sphere-summed one, within a few ulp of a
    section-only profile's (see :func:`gravelbed.learn.datasets.datasets_from_profiles`)."""
    from ..io.tables import read_profile
    from ..learn import datasets
    from ..snapshot import Snapshot

    outputs = [f"dataset-{n}.parquet" for n in datasets.DATASETS] + ["index.json"]
    profiles = {r: {a: sec.folder / f"profile_{r}_{a}.parquet" for a in ("z", "x")} for r in REGIMES}

    def run(folder: Path) -> None:
        packs = {
            r: datasets.PackingProfiles(
                datasets.run_id_of(Snapshot.load(snaps[r])),
                {a: read_profile(path) for a, path in profiles[r].items()},
            )
            for r in REGIMES
        }
        datasets.datasets_from_profiles(
            packs["bridging"], packs["percolation"], folder, seed=st.split_seed, classify_by=st.classify_by
        )

    inputs = {
        "profiles": {f"{r}_{a}": file_sha256(path) for r in REGIMES for a, path in profiles[r].items()},
        "snapshots": {r: file_sha256(p) for r, p in snaps.items()},  # the run_ids
        "classify_by": st.classify_by,
        "split_seed": st.split_seed,
    }
    return pipe.stage("datasets", pipe.outdir / "datasets", inputs, outputs, run)


# ------------------------------------------------------------------------------------------------------
# stage: one FNN per dataset


def _fnn_stage(pipe: Stages, n: int, dataset: Path, st: ReproduceSettings) -> StageResult:
    from ..io.tables import write_parquet
    from ..learn.datasets import dataset_features, read_dataset
    from ..learn.portable import OutOfTrainingRangeWarning
    from ..learn.training import train_dataset

    outputs = ["model.json", "report.json", "predictions.parquet"]

    def run(folder: Path) -> dict[str, Any]:
        pipe.log(f"  training {st.n_ensemble} FNN(s) on Dataset-{n}")
        est, rep = train_dataset(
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
        df, meta = read_dataset(dataset)
        features, _ = dataset_features(df, meta)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutOfTrainingRangeWarning)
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


def _report_stage(
    pipe: Stages,
    scenarios: dict[str, Any],
    dem: dict[str, StageResult],
    sec: StageResult,
    ds: StageResult,
    fnn: dict[int, StageResult],
    st: ReproduceSettings,
) -> StageResult:
    from ..io.tables import read_parquet, read_profile
    from ..learn.datasets import DATASETS, load_dataset
    from ..plots.paper import fine_fraction_figure, fnn_figure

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
        base = baseline_rows(ds.folder, fnn)
        table = pd.DataFrame(base)
        atomic_write(folder / "baselines.csv", lambda tmp: table.to_csv(tmp, index=False))
        atomic_write_text(folder / "tables.md", tables_text(scores, meta, st) + "\n" + baselines_md(base))
        fine_fraction_figure(prof, slabs, folder / figs[0], REGIMES)
        fnn_figure(
            preds,
            [("bridging", (1, 2)), ("percolation", (3, 4))],
            "z",
            "Fig. 11 analogue: FNN against DEM porosity along the depth (z-planes)",
            folder / figs[1],
        )
        fnn_figure(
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
    if log is None:
        log = _silent if quiet else _to_stderr
    pipe = Stages(outdir, log, progress_factory or NullProgress)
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
    # the folder only once both scenarios are read and valid (a bad --examples file left an empty one)
    outdir.mkdir(parents=True, exist_ok=True)

    dem = {r: _dem_stage(pipe, r, scns[r], runs_dir) for r in REGIMES}
    if last < 1:
        return pipe.results
    snaps = {r: dem[r].folder / scns[r].output.snapshot for r in REGIMES}
    sec = _sections_stage(pipe, snaps, st)
    if last < 2:
        return pipe.results
    ds = _datasets_stage(pipe, snaps, sec, st)
    if last < 3:
        return pipe.results
    fnn = {n: _fnn_stage(pipe, n, ds.folder / f"dataset-{n}.parquet", st) for n in PAPER_TABLES}
    if last < 4:
        return pipe.results
    _report_stage(pipe, sources, dem, sec, ds, fnn, st)
    total = sum(r.wall_s for r in pipe.results)
    ran = sum(r.ran for r in pipe.results)
    pipe.log(
        f"reproduction in {outdir}: {ran} of {len(pipe.results)} stages ran ({format_seconds(total)}); "
        f"see {outdir / 'tables.md'}"
    )
    return pipe.results
