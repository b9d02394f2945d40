"""``gravelbed report``: one self-contained HTML page for users' grain-size samples."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, guard, out_console
from ._options import (
    N0,
    Friction,
    HeaderRow,
    Layout,
    Level,
    ModelFile,
    NoModel,
    PercentileFit,
    Percentiles,
    Protocol,
    SampleLayout,
    Sheet,
    SkipRows,
    Temperature,
    model_argument,
)
from .porosity import _model_setting


@app.command("report")
def report_cmd(
    samples: Annotated[
        list[Path], typer.Argument(help="CSV or XLSX files of grain-size samples (globs allowed)")
    ],
    output: Annotated[Path, typer.Option("-o", "--output", help="HTML page to write (.html)")],
    model: ModelFile = None,
    no_model: NoModel = False,
    friction: Friction = None,
    protocol: Protocol = None,
    layout: SampleLayout = Layout.auto,
    sheet: Sheet = None,
    header_row: HeaderRow = None,
    skip_rows: SkipRows = None,
    location: Annotated[
        float | None, typer.Option("--location", help="plane location l (m) for a per-plane surrogate")
    ] = None,
    level: Level = None,
    n0: N0 = 0.36,
    temperature: Temperature = 20.0,
    percentile_fit: Percentiles = PercentileFit.lognormal,
    title: Annotated[str, typer.Option("--title", help="page title")] = "",
) -> None:
    """One self-contained HTML page: curves, statistics, porosity with spread and flags, conductivity."""

    def go():
        from ..io.samples import expand_paths
        from ..learn.portable import check_interval_level
        from ..workflows.report import build_report, write_report
        from ..workflows.sample_porosity import read_and_predict

        check_interval_level(level, "--level")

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

    guard(go, inputs=[*samples, model])
