"""``gravelbed validate``: the engine against the paper's experiments (McGeary, Navaratnam, Gibson)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ._app import app, guard
from ._app import out_console as console


@app.command("validate")
def validate_cmd(
    case: Annotated[str, typer.Argument(help="mcgeary | navaratnam | gibson | all")] = "all",
    output: Annotated[Path, typer.Option("-o", "--output", help="report folder")] = Path("report"),
    runs: Annotated[
        list[Path] | None,
        typer.Option("--runs", help="folder with earlier runs to reuse by scenario fingerprint; repeatable"),
    ] = None,
    examples: Annotated[
        Path | None, typer.Option("--examples", help="folder of the example scenarios (Cases 2-4)")
    ] = None,
    mixtures: Annotated[
        int, typer.Option("--mixtures", min=2, max=1000, help="McGeary: number of mixtures")
    ] = 13,
    f_max: Annotated[float, typer.Option("--f-max", help="McGeary: largest fine fraction")] = 0.30,
    scale: Annotated[str, typer.Option("--scale", help="McGeary: small | paper")] = "small",
    friction: Annotated[float, typer.Option("--friction", help="McGeary: grain friction")] = 0.35,
    protocol: Annotated[
        str,
        typer.Option(
            "--protocol",
            help="McGeary vibration: paper (1 mm / 0.06 s, 3 periods) | mcgeary (250 Hz, 7.5 g: "
            "29.8 µm / 4 ms, 100 periods); --amplitude/--vib-period/--periods override",
        ),
    ] = "paper",
    amplitude: Annotated[
        float | None, typer.Option("--amplitude", help="McGeary: vibration amplitude (m)")
    ] = None,
    vib_period: Annotated[
        float | None, typer.Option("--vib-period", help="McGeary: vibration period (s)")
    ] = None,
    periods: Annotated[
        int | None, typer.Option("--periods", min=0, help="McGeary: number of vibration periods")
    ] = None,
    settle: Annotated[
        float,
        typer.Option("--settle", help="McGeary: longest final settling after vibration (s); ends at rest"),
    ] = 1.0,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress bars")] = False,
) -> None:
    """Compare simulations with the paper's experiments: R, RMSE, MAE, plots, into OUTPUT."""
    from .progress import RichProgress

    def go():
        from ..workflows.validation.mcgeary import MCGEARY_PROTOCOLS, mcgeary_fractions
        from ..workflows.validation.report import _fmt, validate

        if not (friction >= 0):
            raise ValueError(f"--friction: {friction} must be >= 0")
        if protocol not in MCGEARY_PROTOCOLS:
            raise ValueError(
                f"--protocol: {protocol!r} is not allowed (allowed: {', '.join(MCGEARY_PROTOCOLS)})"
            )
        pro = MCGEARY_PROTOCOLS[protocol]
        for r in runs or ():
            if not r.is_dir():
                raise ValueError(f"--runs: {r} is not a folder")
        fr = mcgeary_fractions(mixtures, f_max)
        res = validate(
            case,
            output,
            runs or (),
            examples,
            progress_factory=None if quiet else (lambda: RichProgress(console=console, transient=True)),
            log=lambda m: console.print(m, highlight=False),
            fractions=fr,
            scale=scale,
            friction=friction,
            vibration_periods=int(pro["periods"]) if periods is None else periods,
            final_settle=settle,
            vibration_amplitude=pro["amplitude"] if amplitude is None else amplitude,
            vibration_period=pro["period"] if vib_period is None else vib_period,
        )
        for r in res:
            if not r.scores.empty:
                for _, row in r.scores.iterrows():
                    ours = f"R {_fmt(row['R'])}, RMSE {_fmt(row['RMSE'])}, MAE {_fmt(row['MAE'])}"
                    paper = (
                        f"R {_fmt(row['paper_R'])}, RMSE {_fmt(row['paper_RMSE'])}, "
                        f"MAE {_fmt(row['paper_MAE'])}"
                    )
                    console.print(
                        f"[bold]{row['comparison']}[/]: n {row['n']}, {ours} | "
                        f"paper ({row['paper_case']}): {paper}",
                        highlight=False,
                    )
            else:
                console.print(f"[bold]{r.case}[/]: no measured values to score (see the report)")
        console.print(f"wrote {Path(output) / 'validation.md'}", highlight=False)

    guard(go)
