"""``gravelbed model-input``: a river/coastal model's bed-layer input with gravelbed porosities."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from ._app import app, guard, out_console
from ._options import Friction, Protocol

#: the names ``--porosity-from`` takes: gravelbed.coupling.layers.SURROGATE_METHOD (the default, the shipped
#: sample-level surrogate) and PREDICTOR_METHODS (not imported here: numpy; tests/test_layering.py keeps the
#: copies equal)
SURROGATE_METHOD = "surrogate"
PREDICTOR_METHODS = ("komura", "carling-reader", "wu-wang", "wooster", "wooster-phi", "frings", "lpm", "cpm")


@app.command("model-input")
def model_input_cmd(
    layers: Path = typer.Argument(..., help="layers file (.csv or .toml; top layer first)"),  # noqa: B008
    model: str = typer.Option(..., "--model", "-m", help="gaia | delft3d | schism | mustang | hecras"),  # noqa: B008
    output: Path = typer.Option(..., "-o", "--output", help="file to write"),  # noqa: B008
    porosity_from: str = typer.Option(  # noqa: B008
        SURROGATE_METHOD,
        "--porosity-from",
        help=f"{SURROGATE_METHOD} (the shipped sample-level surrogate, default) | "
        f"{' | '.join(PREDICTOR_METHODS)} | MODEL.json (a gravelbed surrogate, either kind)",
    ),
    friction: Friction = None,
    protocol: Protocol = None,
    location: float | None = typer.Option(  # noqa: B008
        None,
        "--location",
        help="input 'location' (m) of a per-plane surrogate (MODEL.json); default: mid training range",
    ),
    density: float | None = typer.Option(None, "--density", help="grain density, kg/m³ (default 2650)"),  # noqa: B008
    active_layer_m: float | None = typer.Option(  # noqa: B008
        None,
        "--active-layer-m",
        help="gaia: ACTIVE LAYER THICKNESS, m (default: the top layer's thickness)",
    ),
) -> None:
    """Write a model's bed-layer input (GAIA, Delft3D, SCHISM, MUSTANG, HEC-RAS) with gravelbed
    porosities."""
    from ..coupling import write_model_input
    from ..coupling.safe_text import layer_text  # a name is checked when read; printed safe all the same

    def go():
        bed, por, written = write_model_input(
            layers,
            model,
            output,
            porosity_from,
            location=location,
            density=density,
            active_layer_m=active_layer_m,
            friction=friction,
            protocol=protocol,
        )
        t = Table(title=f"{model}: porosity per layer ({por.method})")
        cols = ["layer", "thickness (m)", "D50 (mm)", "porosity"]
        if por.intervals:
            cols.append(f"{100 * por.level:.0f}% interval" if por.level is not None else "interval")
        cols.append("note")
        for c in cols:
            t.add_column(c, justify="left" if c in ("layer", "note") else "right", overflow="fold")
        ivs = por.intervals or [None] * len(bed.layers)
        for lay, n, flag, iv in zip(bed.layers, por.values, por.flags, ivs, strict=True):
            row = [
                layer_text(lay.name),
                f"{lay.thickness_m:.4g}",
                f"{lay.sample.percentile(50):.4g}",
                f"{n:.4f}",
            ]
            if por.intervals:
                row.append(f"{iv[0]:.3f}-{iv[1]:.3f}" if iv is not None else "")
            t.add_row(*row, flag)
        out_console.print(t)
        for lay, dom in zip(bed.layers, por.domain, strict=False):
            out_console.print(f"{layer_text(lay.name)}: {dom}", highlight=False, markup=False)
        for p in written:
            out_console.print(f"wrote {p}", highlight=False)

    guard(go, inputs=[layers])
