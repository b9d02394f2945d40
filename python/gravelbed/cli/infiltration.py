"""``gravelbed regime`` and ``gravelbed infiltration-profile``: fines infiltrating a gravel bed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from ._app import app, guard
from ._app import out_console as console
from ._options import MAX_PLANES


@app.command("regime")
def regime_cmd(
    scenario: Annotated[Path | None, typer.Argument(help="scenario TOML (gravel + fines stages)")] = None,
    gravel: Annotated[
        tuple[float, float] | None,
        typer.Option("--gravel", help="gravel log-normal: geometric mean (mm) and sigma_g"),
    ] = None,
    fines: Annotated[
        tuple[float, float] | None,
        typer.Option("--fines", help="fines log-normal: geometric mean (mm) and sigma_g"),
    ] = None,
    truncate_sigma: Annotated[
        float, typer.Option("--truncate-sigma", help="truncation of --gravel/--fines, in sigma_g")
    ] = 2.0,
    basis: Annotated[str, typer.Option("--basis", help="mass | count (of --gravel/--fines)")] = "mass",
) -> None:
    """Infiltration regime of a gravel/fines pair (Gibson et al. 2010 D15/d85 thresholds)."""

    def go():
        from ..analysis.infiltration import _lognormal_mm, assess_regime, assess_scenario

        if scenario is not None:
            if gravel is not None or fines is not None:
                raise ValueError("give either SCENARIO or --gravel and --fines, not both")
            a = assess_scenario(scenario)
            src = str(scenario)
        else:
            if gravel is None or fines is None:
                raise ValueError("give SCENARIO, or both --gravel D_MM SIGMA_G and --fines D_MM SIGMA_G")
            if basis not in ("mass", "count"):
                raise ValueError(f"--basis {basis!r}: allowed 'mass' or 'count'")
            a = assess_regime(
                _lognormal_mm(gravel, truncate_sigma, basis, "gravel"),
                _lognormal_mm(fines, truncate_sigma, basis, "fines"),
            )
            src = "log-normal pair"
        t = Table(title=f"infiltration regime: {src}")
        t.add_column("quantity")
        t.add_column("value", justify="right")
        t.add_row("gravel D15 (mm)", f"{a.D15 * 1e3:.4g}")
        t.add_row("fines d85 (mm)", f"{a.d85 * 1e3:.4g}")
        t.add_row("D15/d85", f"{a.D15_over_d85:.3g}")
        t.add_row("D50/d50", f"{a.D50_over_d50:.3g}")
        t.add_row("Gibson et al. (2010)", f"{a.regime} (bridging < 10.6 < transitional < 15.4 < percolation)")
        t.add_row(
            "paper's D/d 30–70 percolation range", "inside" if a.in_paper_percolation_range else "outside"
        )
        console.print(t)

    guard(go, inputs=[scenario])


@app.command("infiltration-profile")
def profile_cmd(
    snapshots: Annotated[list[Path], typer.Argument(help="snapshot(s) .h5 of infiltrated beds")],
    slabs: Annotated[
        int, typer.Option("--slabs", min=2, max=MAX_PLANES, help="slabs from the floor to the surface")
    ] = 20,
    fines_mm: Annotated[float, typer.Option("--fines-mm", help="fines are finer than this (mm)")] = 2.0,
    plot: Annotated[Path | None, typer.Option("--plot", help="figure of all profiles (.png/.pdf)")] = None,
    csv: Annotated[Path | None, typer.Option("--csv", help="profile table(s) to write (.csv)")] = None,
) -> None:
    """Fine-fraction profile vs depth and the verdict: surface clogging or bottom-up filling."""

    def go():
        import pandas as pd

        from ..analysis.infiltration import InfiltrationProfile, analyse_snapshot
        from ..io.atomic import atomic_write_text, refuse_inputs
        from ..plots.paper import infiltration_profiles_figure
        from ..plots.save import FIGURE_SUFFIXES
        from ..snapshot import Snapshot

        # every output checked before the profiles are computed and before the first is written
        if plot is not None and plot.suffix.lower() not in FIGURE_SUFFIXES:  # save_figure's own test, earlier
            raise ValueError(f"--plot: {str(plot)!r} must end in .png, .pdf or .svg")
        if csv is not None and csv.suffix.lower() != ".csv":
            raise ValueError(f"--csv: {str(csv)!r} must end in .csv")
        if plot is not None and csv is not None and plot.resolve() == csv.resolve():
            raise ValueError(f"--plot and --csv name the same file {plot}")
        refuse_inputs([plot, csv])
        results: dict[str, InfiltrationProfile] = {}
        for path in snapshots:
            res = analyse_snapshot(Snapshot.load(path), slabs=slabs, fines_mm=fines_mm)
            label = path.parent.name if path.name == "snapshot.h5" else path.stem
            results[label] = res
            t = Table(title=f"fine-fraction profile: {path}")
            for c in ("depth (mm)", "z (mm)", "porosity", "fine fraction"):
                t.add_column(c, justify="right")
            for _, r in res.profile.sort_values("depth").iterrows():
                t.add_row(
                    f"{r['depth'] * 1e3:.2f}",
                    f"{r['location'] * 1e3:.2f}",
                    f"{r['porosity']:.3f}",
                    f"{r['fine']:.4f}",
                )
            console.print(t)
            console.print(
                f"gravel {res.n_gravel}, fines {res.n_fines}; bed {res.z_floor * 1e3:.2f}–"
                f"{res.z_surface * 1e3:.2f} mm, layer (gravel D50) {res.layer * 1e3:.2f} mm; fines above "
                f"the surface {100 * res.fines_mass_above_surface:.1f} %\n"
                f"top layer {res.top_layer_ratio:.2f}× and bottom layer "
                f"{res.bottom_layer_ratio:.2f}× the mean fines per layer; "
                f"clogging index {res.clogging_index:+.3f} → [bold]{res.verdict}[/bold]"
            )
            if res.fines_moving > 0.1:
                console.print(
                    f"[yellow]{100 * res.fines_moving:.0f} % of the fines mass still moves faster than "
                    "1 mm/s: the profile is a transient, not the final deposit"
                )
        if csv is not None:
            frames = [r.profile.assign(bed=label) for label, r in results.items()]
            atomic_write_text(csv, pd.concat(frames).to_csv(index=False))
        if plot is not None:
            infiltration_profiles_figure(results, plot)

    guard(go, inputs=snapshots)
