"""``gravelbed sections``, ``gravelbed dataset`` and ``gravelbed plot profile|gsd``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ..grains.classes import PAPER_CLASS_EDGES_MM
from ._app import app, fail, fail_with, guarded
from ._options import MAX_PLANES, check_seed


@app.command("sections")
@guarded
def sections_cmd(
    snapshot: Annotated[Path, typer.Argument(help="snapshot (.h5) or LAMMPS/LIGGGHTS dump")],
    output: Annotated[Path, typer.Option("-o", "--output", help="profile .parquet (or .csv)")],
    axis: Annotated[str, typer.Option("--axis", help="plane normal: z (depth) or x (along the flume)")] = "z",
    planes: Annotated[
        int, typer.Option("--planes", min=1, max=MAX_PLANES, help="number of evenly spaced planes")
    ] = 500,
    classify_by: Annotated[
        str,
        typer.Option("--classify-by", help="sphere (grain d, default) | section (circle D_ik) | both"),
    ] = "sphere",
    class_edges: Annotated[
        str, typer.Option("--class-edges", help="class edges in mm, comma separated, increasing")
    ] = ",".join(f"{e:g}" for e in PAPER_CLASS_EDGES_MM),
    fines_mm: Annotated[float, typer.Option("--fines-mm", help="fines: d < this (mm)")] = 2.0,
    csv: Annotated[bool, typer.Option("--csv", help="also write a CSV next to the Parquet file")] = False,
    surface: Annotated[str, typer.Option("--surface", help="bed surface height in m, or auto")] = "auto",
    extent: Annotated[
        str, typer.Option("--extent", help="z range: bed (floor to surface) | grains (to the top)")
    ] = "bed",
    container_from: Annotated[
        Path | None, typer.Option("--container-from", help="scenario TOML whose container to use")
    ] = None,
):
    """Porosity and grain-size fractions of cross-sections (paper eqs. 5-10), one row per plane."""
    import numpy as np

    from ..analysis.sections import profile
    from ..io.load import load_snapshot
    from ..io.tables import write_profile

    try:
        edges = [float(v) for v in class_edges.split(",") if v.strip()]
    except ValueError:
        fail(f"--class-edges: {class_edges!r} is not a comma-separated list of numbers (mm)")
    try:
        surf: float | str = surface if surface == "auto" else float(surface)
    except ValueError:
        fail(f"--surface: {surface!r} must be 'auto' or a height in m")
    try:
        cont = None
        if container_from is not None:
            from ..scenario import load_scenario
            from ..snapshot import Container

            cont = Container.from_scenario(load_scenario(container_from).container)
        snap = load_snapshot(snapshot, cont, container_label=str(container_from))
        df = profile(
            snap,
            axis=axis,
            planes=planes,
            classify_by=classify_by,
            class_edges_mm=edges,
            fines_mm=fines_mm,
            surface=surf,
            extent=extent,
        )
        written = write_profile(df, output, csv=csv)
    except (ValueError, OSError, KeyError) as e:  # SnapshotError / SectionsError are ValueErrors
        fail_with(e)
    for w in written:
        typer.echo(f"wrote {w}")
    bulk = float(np.nanmean(df["porosity"]))
    typer.echo(f"{len(df)} {axis}-planes, mean planar porosity {bulk:.4f}")


@app.command("dataset")
@guarded
def dataset_cmd(
    bridging: Annotated[
        list[Path], typer.Option("--bridging", help="bridging packing (.h5 or dump); repeat for several")
    ],
    percolation: Annotated[
        list[Path],
        typer.Option("--percolation", help="percolation packing (.h5 or dump); repeat for several"),
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="output folder")] = Path("datasets"),
    z_planes: Annotated[
        int, typer.Option("--z-planes", min=1, max=MAX_PLANES, help="planes along depth")
    ] = 500,
    x_planes: Annotated[
        int, typer.Option("--x-planes", min=1, max=MAX_PLANES, help="planes along the flume")
    ] = 800,
    seed: Annotated[int, typer.Option("--seed", help="seed of the 80/20 split")] = 0,
    classify_by: Annotated[str, typer.Option("--classify-by", help="sphere | section")] = "sphere",
):
    """Datasets 1-8 of the paper (classifications 1 and 2; bridging/percolation; z and x planes).

    Several packings per regime (``--bridging A --bridging B``) go into the same tables, each row with the
    run_id of its packing, so that ``gravelbed train --split packing`` can hold whole packings out."""
    from ..io.load import load_snapshot
    from ..learn.datasets import build_datasets

    check_seed(seed)
    try:
        b = [load_snapshot(f) for f in bridging]
        p = [load_snapshot(f) for f in percolation]
        paths = build_datasets(b, p, output, z_planes, x_planes, seed=seed, classify_by=classify_by)
    except (ValueError, OSError, KeyError) as e:
        fail_with(e)
    for n, path in paths.items():
        typer.echo(f"Dataset-{n}: {path}")
    typer.echo(f"packings: {len(bridging)} bridging, {len(percolation)} percolation (run_id column)")


plot_app = typer.Typer(
    help="Figures: profiles (Fig. 9, 11, 12) and grain-size curves (Fig. 10).", no_args_is_help=True
)


@plot_app.command("profile")
@guarded
def profile_cmd(
    profiles: Annotated[list[Path], typer.Argument(help="profile(s) .parquet/.csv of one axis")],
    output: Annotated[Path, typer.Option("-o", "--output", help="figure .png/.pdf/.svg")],
    quantity: Annotated[str, typer.Option("--quantity", help="porosity | fine | both")] = "both",
    classify_by: Annotated[str | None, typer.Option("--classify-by", help="sphere | section")] = None,
    depth: Annotated[bool, typer.Option("--depth", help="z: depth below the surface")] = False,
    pdf: Annotated[bool, typer.Option("--pdf", help="also write a PDF")] = False,
):
    """Porosity and fine fraction against depth or x."""
    from ..plots.profiles import plot_profile, read_table
    from ..plots.save import save_figure

    try:
        dfs = [(p.stem if len(profiles) > 1 else "", read_table(p)) for p in profiles]
        qs = ("porosity", "fine") if quantity == "both" else (quantity,)
        fig = plot_profile(dfs, qs, classify_by=classify_by, depth=depth)
        out = save_figure(fig, output, pdf=pdf)
    except (ValueError, OSError, KeyError) as e:
        fail_with(e)
    for p in out:
        typer.echo(f"wrote {p}")


@plot_app.command("gsd")
@guarded
def gsd_cmd(
    profile: Annotated[Path, typer.Argument(help="profile .parquet/.csv (or a classification-1 dataset)")],
    output: Annotated[Path, typer.Option("-o", "--output", help="figure .png/.pdf/.svg")],
    planes: Annotated[str | None, typer.Option("--planes", help="plane indices, comma separated")] = None,
    n_curves: Annotated[
        int, typer.Option("--n", help=f"number of evenly spaced planes (1-{MAX_PLANES})")
    ] = 10,
    classify_by: Annotated[str | None, typer.Option("--classify-by", help="sphere | section")] = None,
    pdf: Annotated[bool, typer.Option("--pdf", help="also write a PDF")] = False,
):
    """Cumulative grain-size curves at chosen planes (Figure 10a/d)."""
    from ..plots.profiles import plot_gsd_curves, read_table
    from ..plots.save import save_figure

    # the options before the table is read (--n 0 drew an empty figure; --n -5 and --planes a,b were
    # numpy's and int()'s messages, without the option)
    if not 1 <= n_curves <= MAX_PLANES:
        raise ValueError(f"--n = {n_curves}: must be a number of planes in [1, {MAX_PLANES}]")
    try:
        pl = [int(v) for v in planes.split(",")] if planes else None
    except ValueError:
        raise ValueError(
            f"--planes: {planes!r} must be plane indices (whole numbers from 0) separated by commas"
        ) from None
    try:
        df = read_table(profile)
        bad = [k for k in pl or [] if not 0 <= k < len(df)]
        if bad:
            raise ValueError(f"--planes: {bad} outside 0..{len(df) - 1}, the planes of {profile}")
        fig = plot_gsd_curves(df, pl, n_curves=n_curves, classify_by=classify_by)
        out = save_figure(fig, output, pdf=pdf)
    except (ValueError, OSError, KeyError) as e:
        fail_with(e)
    for p in out:
        typer.echo(f"wrote {p}")


app.add_typer(plot_app, name="plot")
