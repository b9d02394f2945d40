"""Running a campaign: points first, then one task per packing on local processes or dask, then the tables.

Layout of the output folder::

    DIR/design.toml        the design file as given (a rerun with a different design is refused)
    DIR/points.parquet     every packing to run: design point, seed, fingerprint, estimated grains —
                           written before any DEM
    DIR/runs/<fp>/         one folder per packing, named by its scenario fingerprint: scenario.json,
                           checkpoint, snapshot.h5, result.json, profile.parquet
    DIR/campaign.parquet   a row per packing (points + results; metadata: zones, groups, design hash)
    DIR/profiles.parquet   the interior depth profiles of the packings that succeeded

A packing whose ``result.json`` exists is skipped; one with a checkpoint resumes from it; so a rerun of
the same command after Ctrl-C, a kill or a reboot continues where it stopped.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...io.atomic import atomic_write_text
from ...io.lock import output_lock
from .design import LoadedDesign, Point, design_from_text, design_json, draw_points, packing_seed
from .packing import (
    PROFILE,
    PSI_EDGES,
    PackingTask,
    build_scenario,
    dimensionless_groups,
    estimate_grains,
    read_result,
    result_from_store,
    run_packing,
)

__all__ = [
    "CampaignStatus",
    "CampaignResult",
    "plan_campaign",
    "run_campaign",
    "collect_tables",
    "summarize",
    "budget_corner",
]


@dataclass
class CampaignStatus:
    """What a progress callback receives after every change."""

    total: int
    done: int = 0  # finished this session or earlier, any status
    ok: int = 0
    failed: int = 0  # failed + timeout
    out_of_budget: int = 0
    skipped: int = 0  # results found from an earlier run
    running: int = 0
    elapsed_s: float = 0.0
    ran_s: list[float] = field(default_factory=list)  # wall times of packings run in this session
    last: dict | None = None


@dataclass
class CampaignResult:
    status: CampaignStatus
    outdir: Path
    table: Path
    profiles: Path
    points: Path


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def plan_campaign(
    loaded: LoadedDesign, outdir: str | Path, threads: int = 1, store: str | Path | None = None
) -> tuple[list[PackingTask], pd.DataFrame]:
    """Every packing task of the design and the points table (nothing is written). ``store``: a results
    store (``packing.store_result``) consulted before a packing runs and filled when it ends."""
    d = loaded.design
    out = Path(outdir)
    tasks = []
    rows = []
    djson = design_json(loaded)
    for p in draw_points(loaded):
        curves = loaded.curves.get(p.family)
        for rep in range(d.seeds):
            seed = packing_seed(d.seed, p, rep)
            scn = build_scenario(d, p, seed, curves)
            fp = scn.fingerprint()
            n_est = estimate_grains(scn)
            pid = f"{p.point_id}-s{rep}"
            tasks.append(
                PackingTask(
                    packing_id=pid,
                    point=p.to_dict(),
                    replicate=rep,
                    seed=seed,
                    design=djson,
                    scenario=scn.to_json_dict(),
                    fingerprint=fp,
                    n_estimated=n_est,
                    folder=str(out / "runs" / fp[:24]),
                    threads=threads,
                    store=None if store is None else str(store),
                )
            )
            rows.append(
                _point_columns(p, d)
                | {
                    "packing_id": pid,
                    "replicate": rep,
                    "seed": seed,
                    "fingerprint": fp,
                    "n_estimated": n_est,
                    "in_budget": n_est <= d.budget.max_grains,
                }
            )
    return tasks, pd.DataFrame(rows)


def plan_only(loaded: LoadedDesign, outdir: str | Path) -> pd.DataFrame:
    """Write the design and the points table into ``outdir`` and return the table (no DEM)."""
    _, points = plan_campaign(loaded, outdir)
    _prepare_outdir(loaded, Path(outdir), points)
    return points


def _point_columns(p: Point, design) -> dict:
    cols = {
        "point_id": p.point_id,
        "family": p.family,
        "kind": p.kind,
        "point_index": p.index,
        "friction": p.friction,
        "protocol": p.protocol,
        "nominal_d50_mm": p.nominal_d50_mm,
    }
    for k, v in p.params.items():
        cols[f"param_{k}"] = v
    r = design.reference
    cols.update(
        {
            "d50_ref_m": r.d50,
            "density": r.density,
            "youngs_modulus": r.youngs_modulus,
            "poisson_ratio": r.poisson_ratio,
            "restitution": r.restitution,
            "pi_E": dimensionless_groups(design, p.friction)["pi_E"],
            "dt_over_TR": r.rayleigh_fraction,
            "boundary": design.box.boundary,
        }
    )
    return cols


def _prepare_outdir(loaded: LoadedDesign, out: Path, points: pd.DataFrame) -> None:
    from ...io.tables import write_parquet

    dfile = out / "design.toml"
    if dfile.is_file():
        old = dfile.read_text(encoding="utf-8")
        if old != loaded.text:
            # the budget may change between invocations (it decides what runs, not what a packing is)
            a = design_json(design_from_text(old, str(dfile), loaded.path.parent if loaded.path else None))
            b = design_json(loaded)
            a.pop("budget"), b.pop("budget")
            if a != b:
                raise ValueError(
                    f"{out}: holds a campaign of a different design ({dfile}); give a new output folder or "
                    "the same design (only [budget] may change)"
                )
            atomic_write_text(dfile, loaded.text)
    else:
        atomic_write_text(dfile, loaded.text)
    write_parquet(points, out / "points.parquet", meta={"design_sha256": loaded.sha256, **_meta(loaded)})


def _meta(loaded: LoadedDesign) -> dict:
    d = loaded.design
    b = d.box
    return {
        "kind": "campaign",
        "design": design_json(loaded),
        "design_sha256": loaded.sha256,
        "zones": {
            "boundary": b.boundary,
            "wall_zone_dmax": 0.0 if b.boundary == "periodic" else b.wall_zone,
            "floor_zone_dmax": b.floor_zone,
            "surface_zone_dmax": b.surface_zone,
            "slab_dmax": b.slab,
            "note": "porosity is volumetric in the interior: the box less the wall zone at each side wall, "
            "the floor zone above the floor and the surface zone below the bed surface (half-bulk-solid-"
            "fraction rule), all in multiples of the point's largest diameter D_max",
        },
        "groups": {
            "pi_E": "rho g D50 / E",
            "friction": "mu (per row)",
            "restitution": "e",
            "poisson_ratio": "nu",
            "dt_over_TR": "dt / T_R(d_min)",
            "protocol": "times in t0 = sqrt(D50/g), lengths in D50 or D_max",
        },
        "psi_edges": PSI_EDGES.tolist(),
        "descriptors": "by mass, from the packed grains (descriptors_from = 'packed'), or from the nominal "
        "GSD for rows not packed (descriptors_from = 'design'); D_p_rel = D_p / D50 of the packed grains; "
        "frac_psi_a_b = mass fraction with a <= log2(D/D50) < b; fines_lt_2mm at the row's nominal_d50_mm",
    }


#: a dask scheduler address: tcp://HOST:PORT, HOST a name, an IPv4 address or [an IPv6 one]
_SCHEDULER = re.compile(
    r"tcp://(?:[A-Za-z0-9](?:[A-Za-z0-9.-]{0,252})|\[[0-9A-Fa-f:.]{2,45}\])"
    r":(?:6553[0-5]|655[0-2]\d|65[0-4]\d\d|6[0-4]\d{3}|[1-5]\d{4}|[1-9]\d{0,3})"
)


def run_campaign(
    loaded: LoadedDesign,
    outdir: str | Path,
    jobs: int = 1,
    threads: int | None = None,
    scheduler: str | object | None = None,
    executor: str | None = None,
    retry_failed: bool = False,
    progress: Callable[[CampaignStatus], None] | None = None,
    log: Callable[[str], None] = print,
    store: str | Path | None = None,
    order: str = "design",
    collect_only: bool = False,
    families: Sequence[str] | None = None,
) -> CampaignResult:
    """Run every packing of the design into ``outdir`` (resumable) and write the campaign tables.

    ``executor``: ``"local"`` (default; ``jobs`` worker processes, each packing on ``threads`` threads,
    default cores // jobs), ``"dask"`` (``scheduler``: a ``tcp://HOST:PORT`` address or a
    ``dask.distributed.Client``; default threads 1 per packing) or ``"inline"`` (this process, one at a
    time; for tests and debugging). ``store``: a folder of finished results by scenario fingerprint
    (result and profile of each packing, no snapshots), consulted before a packing runs and filled when it
    ends; committed with the design (``data/campaign/``), it carries a campaign across sessions and
    machines. ``order``: ``"design"`` (points in design order) or ``"cheapest"`` (fewest estimated grains
    first, ties in design order), so that a campaign stopped early still spans every family.
    ``families``: run only the packings of these families (names of the design's families, e.g.
    ``["bimodal"]``), to spend the CPU where the surrogate errs most first; the tables still hold every
    packing (the others as found in ``outdir``/``store``, or pending).
    ``collect_only``: run no DEM; write the tables from the results already in ``outdir`` and in ``store``
    (a packing with neither is ``pending``): the shipped table is rebuilt this way from the committed store
    while a campaign still runs elsewhere. One run at a time per ``outdir``
    (:func:`gravelbed.io.lock.output_lock`; a second is refused with
    :class:`~gravelbed.io.lock.OutputLockedError`).

    Parameters
    ----------
    loaded : LoadedDesign
        The design (:func:`gravelbed.workflows.campaign.design.load_design`).
    outdir : str or Path
        Folder of the run: one subfolder per packing, the points and the tables.
    jobs : int
        Worker processes of the ``"local"`` executor (≥ 1).
    threads : int, optional
        Engine threads per packing; default cores // ``jobs`` (local), 1 (dask).
    scheduler : str or dask.distributed.Client, optional
        The dask scheduler (``tcp://HOST:PORT``); giving one selects ``executor="dask"``.
    executor : {"local", "dask", "inline"}, optional
        Where the packings run (see above).
    retry_failed : bool
        Run again the packings whose earlier run failed (else they stay failed).
    progress : callable, optional
        Called with a :class:`CampaignStatus` as packings finish.
    log : callable
        Receives the run's one-line messages (default ``print``).
    store : str or Path, optional
        The results store by scenario fingerprint (see above).
    order : {"design", "cheapest"}
        Order in which the packings run.
    collect_only : bool
        Run no DEM, only write the tables from the results found.
    families : sequence of str, optional
        Run only these families of the design.

    Returns
    -------
    CampaignResult
        The final status and the paths of ``outdir``, the campaign table (``campaign.parquet``: porosity
        (−), descriptors, grain sizes relative to D50), the profiles table and the points file.

    Raises
    ------
    ValueError
        For an unknown ``executor`` or ``order``, ``jobs`` < 1, ``jobs`` × ``threads`` over the machine's
        cores (local), or a family the design does not have.
    gravelbed.io.lock.OutputLockedError
        If another run holds ``outdir``.
    """
    out = Path(outdir)
    if executor is None:
        executor = "dask" if scheduler is not None else "local"
    if executor not in ("local", "dask", "inline"):
        raise ValueError(f"executor = {executor!r}: must be 'local', 'dask' or 'inline'")
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: must be ≥ 1")
    if isinstance(scheduler, str) and not _SCHEDULER.fullmatch(scheduler):
        # checked before the campaign folder is written (a bad address failed only after it)
        raise ValueError(f"scheduler = {scheduler!r}: must be a dask address tcp://HOST:PORT (port 1-65535)")
    if order not in ("design", "cheapest"):
        raise ValueError(f"order = {order!r}: must be 'design' or 'cheapest'")
    if threads is None:
        threads = max(1, _cores() // jobs) if executor != "dask" else 1
    if executor == "local" and jobs * threads > _cores():
        raise ValueError(f"--jobs {jobs} × --threads {threads} exceeds the {_cores()} cores of this machine")
    tasks, points = plan_campaign(loaded, out, threads, store)
    if families is not None:
        known = sorted(points["family"].unique())
        unknown = sorted(set(families) - set(known))
        if unknown or not families:
            raise ValueError(f"families = {list(families)}: must be names of the design's families {known}")
    how = _RunSettings(
        jobs=jobs,
        scheduler=scheduler,
        executor=executor,
        retry_failed=retry_failed,
        order=order,
        collect_only=collect_only,
        families=None if families is None else tuple(families),
    )
    with output_lock(out):
        return _run_locked(loaded, out, tasks, points, how, progress, log)


@dataclass(frozen=True)
class _RunSettings:
    """How :func:`run_campaign` runs the packings it planned, checked there (see its parameters)."""

    jobs: int
    scheduler: Any  # str (tcp://HOST:PORT) or a dask.distributed.Client, or None
    executor: str
    retry_failed: bool
    order: str
    collect_only: bool
    families: tuple[str, ...] | None


def _run_locked(
    loaded: LoadedDesign,
    out: Path,
    tasks: list[PackingTask],
    points: pd.DataFrame,
    how: _RunSettings,
    progress: Callable[[CampaignStatus], None] | None,
    log: Callable[[str], None],
) -> CampaignResult:
    """:func:`run_campaign` once it holds the lock of ``out``: the packings of ``tasks`` (one per
    fingerprint) run as ``how`` says, then the tables, written even when the run stops early."""
    _prepare_outdir(loaded, out, points)
    n_in = int(points["in_budget"].sum())
    log(
        f"{len(points)} packings of {points['point_id'].nunique()} design points "
        f"({len(points) - n_in} out of the grain budget) -> {out}"
    )
    # one run per fingerprint (identical scenarios share their folder and result)
    unique: dict[str, PackingTask] = {}
    for t in tasks:
        if how.families is None or t.point["family"] in how.families:
            unique.setdefault(t.fingerprint, t)
    status = CampaignStatus(total=len(unique))
    t_start = time.monotonic()
    notify = progress or (lambda s: None)

    def record(row: dict) -> None:
        status.done += 1
        st = row.get("status")
        if row.get("skipped"):
            status.skipped += 1
        elif st in ("ok", "failed", "timeout"):
            status.ran_s.append(float(row.get("wall_time_s", 0.0)))
        if st == "ok":
            status.ok += 1
        elif st in ("failed", "timeout"):
            status.failed += 1
        elif st == "out_of_budget":
            status.out_of_budget += 1
        status.last = row
        status.elapsed_s = time.monotonic() - t_start
        notify(status)

    todo = list(unique.values())
    if how.order == "cheapest":
        todo.sort(key=lambda t: t.n_estimated)  # stable: ties keep the design order
    try:
        if how.collect_only:  # no DEM: the budget verdict (decided before any DEM) and the stored results
            budget = loaded.design.budget.max_grains
            for t in todo:
                if t.n_estimated > budget:
                    record(run_packing(t))
                elif (row := result_from_store(t) or read_result(t.folder)) is not None:
                    record(row | {"skipped": True})
        elif how.executor == "inline":
            for t in todo:
                status.running = 1
                record(run_packing(t, how.retry_failed))
            status.running = 0
        elif how.executor == "local":
            _run_local(todo, how.jobs, how.retry_failed, status, record, notify)
        else:
            _run_dask(todo, how.scheduler, how.retry_failed, status, record, notify)
    finally:
        status.running = 0
        table, profiles = collect_tables(loaded, out, tasks, points)
    return CampaignResult(status, out, table, profiles, out / "points.parquet")


def _run_local(todo, jobs, retry_failed, status, record, notify) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")  # no fork of a process that may hold engine thread pools
    pending = list(reversed(todo))
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        inflight = set()
        try:
            while pending or inflight:
                while pending and len(inflight) < jobs:
                    inflight.add(pool.submit(run_packing, pending.pop(), retry_failed))
                status.running = len(inflight)
                notify(status)
                done, inflight = wait(inflight, return_when=FIRST_COMPLETED)
                status.running = len(inflight)
                for f in done:
                    try:
                        row = f.result()
                    except BrokenProcessPool as e:
                        raise RuntimeError(
                            f"a worker process died ({e}); rerun the same command to resume (a packing that "
                            "kills its process again can be run alone with --jobs 1 to see why)"
                        ) from None
                    record(row)
        except BaseException:
            # Ctrl-C / SIGTERM: stop the workers now (their packings resume from the checkpoints)
            for f in inflight:
                f.cancel()
            for proc in list((getattr(pool, "_processes", None) or {}).values()):
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_dask(todo, scheduler, retry_failed, status, record, notify) -> None:
    from dask.distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        slots = max(1, sum(client.nthreads().values()))
        futs = [
            client.submit(run_packing, t, retry_failed, key=f"packing-{t.fingerprint[:24]}", pure=False)
            for t in todo
        ]
        left = len(futs)
        status.running = min(left, slots)
        notify(status)
        for f in as_completed(futs):
            row = f.result()
            left -= 1
            status.running = min(left, slots)
            record(row)
    finally:
        if own:
            client.close()


def collect_tables(loaded: LoadedDesign, outdir: Path, tasks: list[PackingTask], points: pd.DataFrame):
    """campaign.parquet (a row per packing, ``status = pending`` where no result exists yet) and
    profiles.parquet from the result folders."""
    from ...io.tables import read_parquet, write_parquet

    rows = []
    profs = []
    seen_prof = set()
    for t, (_, prow) in zip(tasks, points.iterrows(), strict=True):
        res = read_result(t.folder)
        base = prow.to_dict()
        if res is None or res.get("fingerprint") != t.fingerprint:
            rows.append(base | {"status": "pending", "reason": ""})
            continue
        res = {k: v for k, v in res.items() if k not in ("packing_id", "replicate", "seed", "skipped")}
        rows.append(base | res)
        pp = Path(t.folder) / PROFILE
        if res.get("status") == "ok" and pp.is_file() and t.packing_id not in seen_prof:
            df, _ = read_parquet(pp)
            df["packing_id"] = t.packing_id
            profs.append(df)
            seen_prof.add(t.packing_id)
    table = pd.DataFrame(rows)
    for c in ("reason", "engine", "engine_version", "gravelbed_version", "host", "descriptors_from"):
        if c in table:
            table[c] = table[c].fillna("").astype(str)
    for c in ("resumed", "settled"):
        if c in table:
            table[c] = table[c].astype("boolean")
    if "unsettled_stages" in table:
        table["unsettled_stages"] = table["unsettled_stages"].fillna("").astype(str)
    front = ["packing_id", "point_id", "family", "kind", "replicate", "seed", "status", "reason", "porosity"]
    table = table[[c for c in front if c in table] + [c for c in table if c not in front]]
    table = table.sort_values("packing_id", kind="stable").reset_index(drop=True)
    meta = _meta(loaded)
    tpath = outdir / "campaign.parquet"
    write_parquet(table, tpath, meta=meta)
    prof = (
        pd.concat(profs, ignore_index=True).sort_values(["packing_id", "slab"], kind="stable")
        if profs
        else pd.DataFrame(columns=["packing_id", "fingerprint", "slab", "porosity"])
    )
    ppath = outdir / "profiles.parquet"
    write_parquet(prof.reset_index(drop=True), ppath, meta={**meta, "kind": "campaign_profiles"})
    return tpath, ppath


def budget_corner(points: pd.DataFrame) -> pd.DataFrame:
    """Where the grain budget cuts the design: per family and parameter, the range drawn, the range of the
    points out of budget, and the most extreme value still in budget on the side the budget cuts."""
    rows = []
    for fam, g in points.groupby("family", sort=True):
        out = g[~g["in_budget"]]
        for c in [c for c in g.columns if c.startswith("param_")]:
            v = pd.to_numeric(g[c], errors="coerce")
            if v.isna().all() or v.nunique() < 2:
                continue
            vo = v[~g["in_budget"]]
            vi = v[g["in_budget"]]
            rows.append(
                {
                    "family": fam,
                    "parameter": c.removeprefix("param_"),
                    "drawn_min": float(v.min()),
                    "drawn_max": float(v.max()),
                    "out_of_budget": int(len(out)),
                    "out_min": float(vo.min()) if len(vo) else math.nan,
                    "out_max": float(vo.max()) if len(vo) else math.nan,
                    "in_min": float(vi.min()) if len(vi) else math.nan,
                    "in_max": float(vi.max()) if len(vi) else math.nan,
                    "max_estimated_grains": int(g["n_estimated"].max()),
                }
            )
    return pd.DataFrame(rows)


def summarize(table: pd.DataFrame) -> pd.DataFrame:
    """Per family: packings, ok / failed / timeout / out of budget, mean grains and CPU s, packings per
    CPU hour (of the packings that ran to the end)."""
    g = table.groupby("family", sort=True)
    rows = []
    for fam, t in g:
        ok = t[t["status"] == "ok"]
        cpu = float(ok["cpu_time_s"].mean()) if len(ok) else math.nan
        rows.append(
            {
                "family": fam,
                "packings": len(t),
                "ok": int((t["status"] == "ok").sum()),
                "failed": int((t["status"] == "failed").sum()),
                "timeout": int((t["status"] == "timeout").sum()),
                "out_of_budget": int((t["status"] == "out_of_budget").sum()),
                "pending": int((t["status"] == "pending").sum()),
                "mean_grains": float(ok["n_grains"].mean()) if len(ok) else math.nan,
                "mean_cpu_s": cpu,
                "packings_per_cpu_hour": 3600.0 / cpu if cpu and np.isfinite(cpu) else math.nan,
            }
        )
    return pd.DataFrame(rows)
