"""``gravelbed report``: one self-contained HTML page for users' grain-size samples."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, guard, out_console
from .porosity import (
    FRICTION_HELP,
    MODEL_HELP,
    NO_MODEL_HELP,
    PROTOCOL_HELP,
    Layout,
    PercentileFit,
    _model_setting,
    model_argument,
)


@app.command("report")
def report_cmd(
    samples: Annotated[
        list[Path], typer.Argument(help="CSV or XLSX files of grain-size samples (globs allowed)")
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="HTML page to write (.html)")],
    model: Annotated[Path | None, typer.Option("--model", help=MODEL_HELP)] = None,
    no_model: Annotated[bool, typer.Option("--no-model", help=NO_MODEL_HELP)] = False,
    friction: Annotated[float | None, typer.Option("--friction", help=FRICTION_HELP)] = None,
    protocol: Annotated[str | None, typer.Option("--protocol", help=PROTOCOL_HELP)] = None,
    layout: Annotated[Layout, typer.Option("--layout", help="file layout (default: detect)")] = Layout.auto,
    sheet: Annotated[
        str | None,
        typer.Option(
            "--sheet", help="XLSX sheet name, 0-based index, or '*' for every sheet (default: the first)"
        ),
    ] = None,
    header_row: Annotated[
        int | None,
        typer.Option("--header-row", help="row number (1-based) of the header (default: detect)"),
    ] = None,
    skip_rows: Annotated[
        int | None, typer.Option("--skip-rows", help="rows above the header to skip (default: detect)")
    ] = None,
    location: Annotated[
        float | None, typer.Option("--location", help="plane location l (m) for a per-plane surrogate")
    ] = None,
    level: Annotated[
        float | None, typer.Option("--level", help="interval level (default: the model's)")
    ] = None,
    n0: Annotated[float, typer.Option("--n0", help="monosized porosity of the packing models")] = 0.36,
    temperature: Annotated[
        float, typer.Option("--temperature", help="water temperature (°C) for the conductivity")
    ] = 20.0,
    percentile_fit: Annotated[
        PercentileFit, typer.Option("--percentiles", help="how a percentile table becomes a curve")
    ] = PercentileFit.lognormal,
    title: Annotated[str, typer.Option("--title", help="page title")] = "",
) -> None:
    """One self-contained HTML page: curves, statistics, porosity with spread and flags, conductivity."""

    def go():
        from ..io.samples import expand_paths
        from ..workflows.report import build_report, write_report
        from ..workflows.sample_porosity import read_and_predict

        if output.suffix.lower() not in (".html", ".htm"):
            raise ValueError(f"{output}: the report is an HTML page: name it .html")
        mod = model_argument(model, no_model)
        files = expand_paths(samples)
        smp, res, notes = read_and_predict(
            files,
            layout=layout.value,
            sheet=sheet,
            header_row=header_row,
            skip_rows=skip_rows,
            percentile_method=percentile_fit.value,
            model=mod,
            location=location,
            level=level,
            friction=friction,
            protocol=protocol,
            n0=n0,
            temperature_c=temperature,
        )
        settings = {
            "samples_files": [str(f) for f in files],
            "layout": layout.value,
            "model": _model_setting(mod),
            "location": location,
            "level": level,
            "friction": friction,
            "protocol": protocol,
            "n0": n0,
            "temperature_c": temperature,
            "percentile_fit": percentile_fit.value,
        }
        text = build_report(smp, res, settings, title=title)
        write_report(output, text)
        out_console.print(f"wrote {output} ({len(res)} samples, {len(text) / 1e6:.2f} MB)", highlight=False)

    guard(go)
