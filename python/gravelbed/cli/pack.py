"""``gravelbed pack`` and ``gravelbed demo``: packing a bed, and the summary lines of a packing."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from ..workflows.demo_scenario import DEMO_GRAINS
from ._app import app, err_console, fail, guard, out_console
from ._options import MAX_THREADS


@app.command()
def pack(
    scenario: Annotated[Path, typer.Argument(help="scenario TOML file")],
    outdir: Annotated[Path, typer.Option("-o", "--outdir", help="output folder")],
    resume: Annotated[bool, typer.Option("--resume", help="continue from the checkpoint in OUTDIR")] = False,
    threads: Annotated[
        int | None, typer.Option("--threads", min=1, max=MAX_THREADS, help="worker threads")
    ] = None,
    engine: Annotated[str, typer.Option("--engine", help="native | liggghts | lammps")] = "native",
    mpi: Annotated[
        int | None, typer.Option("--mpi", min=1, help="MPI ranks for --engine liggghts|lammps (default 2)")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bar")] = False,
    vtk_every: Annotated[
        float | None,
        typer.Option(
            "--vtk-every",
            metavar="T",
            help="also write a ParaView time series: a frame every T s of simulated time "
            "(OUTDIR/frames/*.vtu, OUTDIR/series.pvd); native engine only",
        ),
    ] = None,
) -> None:
    """Pack a bed: run SCENARIO's stages and write OUTDIR/snapshot.h5 (with checkpoints)."""

    def go():
        from ..engines import get_engine
        from ..progress import NullProgress
        from ..scenario import load_scenario
        from .progress import RichProgress

        scn = load_scenario(scenario)
        if threads is not None:
            sim = scn.simulation.model_copy(update={"threads": threads})
            scn = scn.model_copy(update={"simulation": sim})
        mod = get_engine(engine)
        prog = NullProgress() if quiet else RichProgress()
        if mpi is not None and engine == "native":
            fail("--mpi is for the MPI peers (--engine liggghts|lammps); the native engine takes --threads")
        if vtk_every is not None and not (math.isfinite(vtk_every) and vtk_every > 0):
            fail(f"--vtk-every = {vtk_every:g}: must be a time > 0 s of simulated time (finite)")
        if vtk_every is not None and engine != "native":
            fail(
                f"--vtk-every is for the native engine; --engine {engine} writes no frames (export its "
                "snapshot with `gravelbed export SNAPSHOT.h5 --format vtk`)"
            )
        extra = {} if mpi is None else {"mpi": mpi}
        if vtk_every is not None:
            extra["vtk_every"] = vtk_every
        from ..io.lock import output_lock

        with output_lock(outdir):  # every engine: one run per output folder at a time
            snap = mod.run(scn, outdir, resume=resume, progress=prog, **extra)
        _print_summary(snap, outdir / scn.output.snapshot)
        if vtk_every is not None:
            from ..io.vtu import read_pvd

            pvd = outdir / "series.pvd"
            out_console.print(
                f"wrote {pvd}: {len(read_pvd(pvd))} frames in {outdir / 'frames'}", highlight=False
            )
        for line in settle_lines(snap):
            if not line.startswith("reached"):
                err_console.print(f"[yellow]warning:[/] {line}", highlight=False)

    guard(go, inputs=[scenario], interrupted="interrupted (resume with --resume from the last checkpoint)")


def porosity_with_margins(snap) -> tuple[float | None, str, str]:
    """(interior porosity, margin used, why not): margins 2, 1, ½ largest diameters, the first that fits."""
    from ..workflows.demo import measure_porosity

    if len(snap) == 0:
        return None, "", "no grains"
    dmax = float(snap.diameters.max())
    why = ""
    for k, label in ((2.0, "2 d_max"), (1.0, "d_max"), (0.5, "d_max/2")):
        try:
            return measure_porosity(snap, k * dmax), label, ""
        except ValueError as e:
            why = str(e)
    return None, "", why


def settle_lines(snap) -> list[str]:
    """One line per settle stage of the run that made ``snap``: whether the settle criterion was reached."""
    out = []
    for e in snap.provenance.get("settle") or []:
        if not isinstance(e, dict):
            continue
        label, t = e.get("label", "?"), e.get("time")
        when = f" after {t:.4g} s" if isinstance(t, int | float) else ""
        if e.get("reached"):
            out.append(f"reached at {label}{when}")
        else:
            out.append(f"NOT reached at {label}: max_time{when} ended the stage before the bed was at rest")
    return out


def _print_summary(snap, path: Path) -> None:
    from ..analysis.bed import bed_top

    phi, used, _ = porosity_with_margins(snap)
    por = f", interior porosity {phi:.4f} ({used} margins)" if phi is not None else ""
    out_console.print(
        f"wrote {path}: {len(snap)} grains, t = {snap.time:.4g} s, bed top {bed_top(snap):.4g} m{por}",
        highlight=False,
    )


@app.command()
def demo(
    outdir: Annotated[Path, typer.Option("-o", "--outdir", help="output folder")] = Path("gravelbed-demo"),
    threads: Annotated[int | None, typer.Option("--threads", min=1, max=MAX_THREADS)] = None,
    grains: Annotated[int, typer.Option("--grains", min=50, help="number of grains")] = DEMO_GRAINS,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
) -> None:
    """Pack a small poured gravel bed in water, print its porosity and draw it (about 15 s on 2 cores)."""

    def go():
        from ..progress import NullProgress
        from ..scenario import MAX_GRAINS
        from ..workflows.demo import run_demo
        from .progress import RichProgress

        if grains > MAX_GRAINS:  # the scenario's limit, named as the option (and before the folder is made)
            raise ValueError(f"--grains = {grains}: must be a number of grains in [50, {MAX_GRAINS}]")
        run_demo(
            outdir,
            threads=threads,
            grains=grains,
            progress=NullProgress() if quiet else RichProgress(),
            log=lambda m: out_console.print(m, highlight=False),
        )

    guard(go)
