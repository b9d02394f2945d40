"""``gravelbed export``, ``gravelbed import`` and ``gravelbed info``: snapshots and models in and out."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from ._app import app, fail, guard, out_console
from .pack import porosity_with_margins, settle_lines


class ExportFormat(StrEnum):
    lammps_dump = "lammps-dump"  # snapshot -> LAMMPS/LIGGGHTS dump
    vtk = "vtk"  # snapshot -> VTK (ParaView)
    fortran = "fortran"  # surrogate model JSON -> Fortran 2008 module (gravelbed.coupling.codegen)
    c = "c"  # surrogate model JSON -> C99 header + source (gravelbed.coupling.codegen)


@app.command()
def export(
    fmt: Annotated[ExportFormat, typer.Option("--format", "-f", help="output format")],
    output: Annotated[Path, typer.Option("-o", "--output", help="file to write (.c: the .h goes beside it)")],
    source: Annotated[
        Path | None,
        typer.Argument(
            help="snapshot .h5 (lammps-dump, vtk) or model JSON (fortran, c; default: the shipped model)"
        ),
    ] = None,
    model: Annotated[
        Path | None,
        typer.Option(
            "--model",
            help="fortran/c: surrogate model JSON (gravelbed train; default: the shipped sample-level model)",
        ),
    ] = None,
    default_location: Annotated[
        float | None,
        typer.Option(
            "--default-location",
            help="fortran/c, per-plane models: location l (m) used when the caller passes none (default: "
            "mid training range)",
        ),
    ] = None,
) -> None:
    """Write a snapshot as a LAMMPS/LIGGGHTS dump or VTK file, or a surrogate model as Fortran or C source
    (by default the shipped sample-level model: porosity from the host model's grain size classes)."""

    def go():
        if fmt in (ExportFormat.fortran, ExportFormat.c):
            from ..coupling.codegen import write_c, write_fortran

            if source is not None and model is not None:
                fail("give the model once: as the argument or with --model")
            path = model if model is not None else source
            if path is None:
                from ..learn.campaign_training import shipped_model_path

                path = shipped_model_path()
                if not path.is_file():
                    fail(f"the shipped model {path} is not installed; pass --model MODEL.json")
            if fmt is ExportFormat.fortran:
                write_fortran(path, output, default_location=default_location)
                out_console.print(
                    f"wrote {output} (Fortran module gravelbed_porosity_mod, from {path})", highlight=False
                )
            else:
                header, src = write_c(path, output, default_location=default_location)
                out_console.print(f"wrote {header} and {src} (C99, from {path})", highlight=False)
            return
        if source is None:
            fail(f"--format {fmt.value} exports a snapshot: give the snapshot .h5")
        if model is not None:
            fail("--model is for --format fortran|c (a surrogate model), not for snapshots")
        if default_location is not None:
            fail("--default-location is for --format fortran|c (a surrogate model), not for snapshots")
        from ..io.dump import write_lammps_dump
        from ..io.vtk import write_vtk
        from ..snapshot import Snapshot

        snap = Snapshot.load(source)
        (write_lammps_dump if fmt is ExportFormat.lammps_dump else write_vtk)(snap, output)
        out_console.print(f"wrote {output} ({fmt.value}, {len(snap)} grains)", highlight=False)

    guard(go, inputs=[source, model])


#: what ``import -o`` may be named: the HDF5 snapshot it writes (Snapshot.load reads either)
SNAPSHOT_SUFFIXES = (".h5", ".hdf5")


@app.command("import")
def import_(
    dump: Annotated[Path, typer.Argument(help="LAMMPS/LIGGGHTS dump custom file")],
    output: Annotated[Path, typer.Option("-o", "--output", help="snapshot .h5 to write")],
    container_from: Annotated[
        Path | None, typer.Option("--container-from", help="take the container from this scenario")
    ] = None,
    density: Annotated[
        float, typer.Option(help="grain density (kg/m³) if the dump has no mass column")
    ] = 2350.0,
    frame: Annotated[int, typer.Option(help="frame index (default: the last)")] = -1,
) -> None:
    """Read a LAMMPS/LIGGGHTS dump into a snapshot."""

    def go():
        from ..io.dump import read_lammps_dump
        from ..scenario import MAX_DENSITY
        from ..snapshot import Container

        # the options before any file is read or written (a density of -1 was reported as a negative mass
        # of the first grain; x.txt got HDF5 bytes)
        if not 0 < density <= MAX_DENSITY:
            raise ValueError(
                f"--density = {density:g}: must be a grain density in (0, {MAX_DENSITY:g}] kg/m³ (as a "
                "scenario's materials)"
            )
        if output.suffix.lower() not in SNAPSHOT_SUFFIXES:
            raise ValueError(
                f"output: {str(output)!r} must end in {' or '.join(SNAPSHOT_SUFFIXES)} (an HDF5 snapshot)"
            )
        cont = None
        scn = None
        if container_from is not None:
            from ..scenario import load_scenario

            scn = load_scenario(container_from)
            cont = Container.from_scenario(scn.container)
        snap = read_lammps_dump(dump, container=cont, frame=frame, density=density)
        if scn is not None:
            snap.provenance["scenario"] = scn.to_json_dict()
        snap.save(output)
        out_console.print(f"wrote {output} ({len(snap)} grains)", highlight=False)

    guard(go, inputs=[dump, container_from])


@app.command()
def info(snapshot: Annotated[Path, typer.Argument(help="snapshot .h5")]) -> None:
    """Grain count, sizes, bed height and a bulk porosity estimate of a snapshot."""

    def go():
        import numpy as np

        from ..analysis.bed import bed_top, equivalent_bed_height
        from ..snapshot import Snapshot

        snap = Snapshot.load(snapshot)
        c = snap.container
        p = snap.provenance
        lines = [
            f"snapshot      {snapshot}",
            f"grains        {len(snap)}  (types: {', '.join(map(str, np.unique(snap.types).tolist()))})",
            f"container     {c.kind} "
            + (
                f"lo={c.lo} hi={c.hi}"
                if c.kind == "box"
                else f"center={c.center} radius={c.radius:g} z=[{c.z_lo:g}, {c.z_hi:g}]"
            )
            + (" open top" if c.open_top else " closed")
            + (f", periodic in {', '.join(c.periodic)}" if c.periodic else ""),
            f"time          {snap.time:.6g} s",
            f"engine        {p.get('engine', '?')} {p.get('engine_version', '')}  seed {p.get('seed', '?')}"
            if "imported_from" not in p
            else f"imported from {p['imported_from']} (timestep {p.get('timestep', '?')})",
        ]
        settle = settle_lines(snap)
        if settle:
            lines += [f"settled       {line}" for line in settle]
        elif "engine" in p:
            lines.append("settled       not recorded (snapshot written by an older gravelbed)")
        if len(snap):
            d = snap.diameters
            lines.append(
                f"diameters     {d.min() * 1e3:.4g} – {d.max() * 1e3:.4g} mm (mean {d.mean() * 1e3:.4g})"
            )
            lines.append(f"bed top       {bed_top(snap):.4g} m (top of the highest grain)")
            phi, used, why = porosity_with_margins(snap)
            if phi is None:
                lines.append(f"porosity      n/a ({why})")
            else:
                lines.append(f"porosity      {phi:.4f} (interior: {used} from the walls, floor and top)")
                h = equivalent_bed_height(snap, phi)
                lines.append(f"bed height    {h:.4g} m (solid volume / (A·(1−φ)))")
        out_console.print("\n".join(lines), highlight=False)

    guard(go)
