"""``gravelbed reproduce``: the paper end to end, resumable; one styled line per stage on stderr."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from ._app import app, err_console, fail, guard
from ._options import MAX_HIDDEN, MAX_PLANES, MAX_THREADS, check_seed

# the stage lines of gravelbed.workflows.reproduce, styled by their first character
_STYLES = {"·": "dim", "▶": "bold", "✓": "green"}


def _stage_log(msg: str) -> None:
    style = _STYLES.get(msg[:1])
    if style is None:
        err_console.print(msg, highlight=False, markup=False)
    elif style == "green":  # '✓ name 1.2 s': the mark and the name in green, the time plain
        mark, name, rest = (msg.split(" ", 2) + ["", ""])[:3]
        err_console.print(f"[green]{escape(mark)} {escape(name)}[/] {escape(rest)}", highlight=False)
    else:
        err_console.print(f"[{style}]{escape(msg)}[/]", highlight=False)


@app.command("reproduce")
def reproduce_cmd(
    outdir: Annotated[Path, typer.Option("-o", "--outdir", help="output folder (resumable)")],
    scale: Annotated[str, typer.Option("--scale", help="small | paper")] = "small",
    runs: Annotated[
        Path | None,
        typer.Option("--runs", help="folder of finished runs (*/snapshot.h5) to reuse for the DEM stages"),
    ] = None,
    examples: Annotated[
        Path | None, typer.Option("--examples", help="folder with the scenario files of the scales")
    ] = None,
    z_planes: Annotated[
        int | None, typer.Option("--z-planes", min=1, max=MAX_PLANES, help="planes along the depth")
    ] = None,
    x_planes: Annotated[
        int | None, typer.Option("--x-planes", min=1, max=MAX_PLANES, help="planes along the flume")
    ] = None,
    classify_by: Annotated[str, typer.Option("--classify-by", help="section (paper) | sphere")] = "section",
    hidden: Annotated[
        int, typer.Option("--hidden", min=1, max=MAX_HIDDEN, help="hidden units of the FNN (paper: 8)")
    ] = 8,
    ensemble: Annotated[int, typer.Option("--ensemble", help="networks per dataset (paper: 1)")] = 5,
    max_iter: Annotated[int, typer.Option("--max-iter", help="Adam epochs at most")] = 2000,
    seed: Annotated[int, typer.Option("--seed", help="seed of the split and of the FNNs")] = 0,
    threads: Annotated[
        int | None, typer.Option("--threads", min=1, max=MAX_THREADS, help="DEM worker threads")
    ] = None,
    until: Annotated[
        str | None, typer.Option("--until", help="stop after: dem | sections | datasets | fnn")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress output")] = False,
) -> None:
    """Pack, infiltrate, cut, build Dataset-1…8, train 8 FNNs, write Tables 5/6 and Figs 9, 11, 12."""

    def go():
        from ..workflows.reproduce import SCALES, make_settings, reproduce, scenario_files
        from .progress import RichProgress

        check_seed(seed)
        files = scenario_files(scale, examples)
        spec = SCALES[scale]
        st = make_settings(
            z_planes=spec["z_planes"] if z_planes is None else z_planes,
            x_planes=spec["x_planes"] if x_planes is None else x_planes,
            classify_by=classify_by,
            hidden=hidden,
            n_ensemble=ensemble,
            max_iter=max_iter,
            split_seed=seed,
            fnn_seed=seed,
            threads=threads,
        )
        try:
            reproduce(
                files["bridging"],
                files["percolation"],
                outdir,
                st,
                runs=runs,
                until=until,
                quiet=quiet,
                log=None if quiet else _stage_log,
                progress_factory=None if quiet else (lambda: RichProgress(console=err_console)),
            )
        except KeyboardInterrupt:
            fail(
                "interrupted: run the same command again to go on (finished stages are kept, the DEM "
                "resumes from its last checkpoint)"
            )

    guard(go)
