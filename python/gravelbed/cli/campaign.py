"""``gravelbed campaign``: a DEM campaign (design points x seeds), resumable, with its progress views."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, err_console, fail, guard, out_console
from ._options import MAX_THREADS


@app.command()
def campaign(
    design: Annotated[Path, typer.Argument(help="campaign design TOML (see docs/campaign.md)")],
    outdir: Annotated[Path, typer.Option("-o", "--outdir", help="campaign folder (resumable)")],
    jobs: Annotated[int, typer.Option("--jobs", "-j", min=1, help="packings at once (local processes)")] = 1,
    threads: Annotated[
        int | None,
        typer.Option("--threads", min=1, max=MAX_THREADS, help="threads per packing (default cores // jobs)"),
    ] = None,
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="dask.distributed scheduler tcp://HOST:PORT")
    ] = None,
    retry_failed: Annotated[
        bool, typer.Option("--retry-failed", help="rerun packings recorded as failed or timeout")
    ] = False,
    plan: Annotated[bool, typer.Option("--plan", help="write the points table only, run nothing")] = False,
    collect: Annotated[
        bool,
        typer.Option(
            "--collect",
            help="run no DEM: write the campaign tables from the results in OUTDIR and --store "
            "(packings with neither: pending)",
        ),
    ] = False,
    order: Annotated[
        str,
        typer.Option(
            "--order",
            help="design (the design's order) | cheapest (fewest estimated grains first: a campaign cut "
            "short still spans every family)",
        ),
    ] = "design",
    family: Annotated[
        list[str] | None,
        typer.Option(
            "--family",
            help="run only this family's packings (repeatable; the tables still list every packing): "
            "spend the CPU where the surrogate errs most first",
        ),
    ] = None,
    store: Annotated[
        Path | None,
        typer.Option(
            "--store",
            help="results store by scenario fingerprint (result + profile, no snapshots): packings found "
            "there are not run again; finished ones are added (commit it with the design)",
        ),
    ] = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="no progress bar: one line per finished packing (logs)")
    ] = False,
) -> None:
    """Run a DEM campaign: every design point and seed packed once, skipped if done, resumable; writes
    OUTDIR/points.parquet first, then OUTDIR/campaign.parquet and OUTDIR/profiles.parquet."""

    def go():
        from ..workflows.campaign import load_design, run_campaign, summarize
        from ..workflows.campaign.runner import budget_corner, plan_only

        if plan and collect:
            raise ValueError("--plan and --collect: give one (--plan writes the points only)")
        loaded = load_design(design)
        if plan:
            pts = plan_only(loaded, outdir)
            n_out = int((~pts["in_budget"]).sum())
            out_console.print(
                f"wrote {outdir / 'points.parquet'}: {len(pts)} packings, {n_out} out of the grain budget",
                highlight=False,
            )
            out_console.print(budget_corner(pts).to_string(index=False), highlight=False, soft_wrap=True)
            return
        import signal

        def _term(signum, frame):  # `kill PID`: stop like Ctrl-C (the table is written, workers stop)
            raise KeyboardInterrupt

        signal.signal(signal.SIGTERM, _term)
        prog = _CampaignLines() if quiet else _CampaignBar()
        try:
            res = run_campaign(
                loaded,
                outdir,
                store=store,
                jobs=jobs,
                threads=threads,
                scheduler=scheduler,
                retry_failed=retry_failed,
                order=order,
                collect_only=collect,
                families=family,
                progress=prog,
                log=lambda m: out_console.print(m, highlight=False),
            )
        except KeyboardInterrupt:
            table = outdir / "campaign.parquet"
            # the table is written at the end of a run: before that, the packings' own folders hold it
            kept = (
                f"{table} holds what is done"
                if table.exists()
                else f"the finished packings are in {outdir / 'runs'}"
            )
            fail(f"interrupted: {kept}; rerun the same command to resume")
        finally:
            if isinstance(prog, _CampaignBar):
                prog.close()
        import pandas as pd

        table = pd.read_parquet(res.table)
        s = res.status
        out_console.print(
            f"wrote {res.table} ({len(table)} rows) and {res.profiles}: {s.ok} ok, {s.failed} failed, "
            f"{s.out_of_budget} out of budget, {s.skipped} found done",
            highlight=False,
            soft_wrap=True,
        )
        out_console.print(summarize(table).round(1).to_string(index=False), highlight=False, soft_wrap=True)

    guard(go, inputs=[design])


class _CampaignLines:
    """One line per finished packing, for background runs (logs)."""

    def __init__(self):
        self.seen = 0

    def __call__(self, s) -> None:
        if s.done == self.seen or s.last is None:
            return
        self.seen = s.done
        r = s.last
        how = "found done" if r.get("skipped") else f"{float(r.get('wall_time_s', 0.0)):.0f} s"
        why = f" ({r['reason']})" if r.get("reason") and r.get("status") != "ok" else ""
        out_console.print(
            f"[{s.done}/{s.total}] {r.get('packing_id')} {r.get('status')} {how}{why}",
            highlight=False,
            markup=False,
            soft_wrap=True,
        )


class _CampaignBar:
    """Rich progress for `gravelbed campaign`: done / failed / running, ETA."""

    def __init__(self):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(
            TextColumn("[bold]packings"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[info]}"),
            TimeElapsedColumn(),
            console=err_console,
        )
        self.task = None
        self.bar.start()

    def __call__(self, s) -> None:
        if self.task is None:
            self.task = self.bar.add_task("campaign", total=s.total, info="")
        ran = s.done - s.skipped - s.out_of_budget
        eta = ""
        if ran > 0 and s.elapsed_s > 0:
            left = s.total - s.done
            sec = left * s.elapsed_s / ran
            eta = f" ETA {sec / 3600:.1f} h" if sec > 5400 else f" ETA {sec / 60:.0f} min"
        info = f"ok {s.ok} failed {s.failed} out-of-budget {s.out_of_budget} running {s.running}{eta}"
        self.bar.update(self.task, completed=s.done, info=info)

    def close(self) -> None:
        self.bar.stop()
