"""``gravelbed porosity``: porosity of users' grain-size samples by every predictor, and its console view."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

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


def _short(method: str) -> str:
    """A column label for the wide console table: 'Wooster et al. (2008), σg' -> 'Wooster σg'."""
    if method.startswith("surrogate"):
        return "surrogate [interval]"
    head = method.split()[0]
    return head + (" " + method.split(", ")[-1] if ", " in method else "")


def _cell(p: dict[str, Any]) -> str:
    from ..workflows.sample_porosity import flag_marks

    c = f"{p['porosity']:.3f}"
    if p["lower"] is not None:
        c += f" [{p['lower']:.3f}–{p['upper']:.3f}]"
    m = flag_marks(p)
    return c + (f" {m}" if m else "")


def _wide_width(results) -> int:
    methods = [p["method"] for p in results[0]["predictions"]]
    name = max(len(r["name"]) for r in results)
    cells = [
        max(len(_short(m)), max(len(_cell(r["predictions"][j])) for r in results))
        for j, m in enumerate(methods)
    ]
    return 4 + name + 3 + 8 + 3 + 5 + sum(c + 3 for c in cells)


def render_console(results: list[dict[str, Any]], console, title: str = "") -> None:
    """Print the results readable at the console's width: one wide table (a row per sample) when it
    fits, else one block per sample (methods down the page). No cell or name is cut: cells fold."""
    from ..workflows.sample_porosity import FLAG_LEGEND

    if _wide_width(results) <= console.width:
        t = Table(title=title or None)
        t.add_column("sample", overflow="fold")
        t.add_column("D50 mm", justify="right", no_wrap=True)
        t.add_column("σφ", justify="right", no_wrap=True)
        for p in results[0]["predictions"]:
            t.add_column(_short(p["method"]), justify="right", no_wrap=True)
        t.add_column("recommended", justify="right", no_wrap=True)
        for r in results:
            st = r["statistics"]
            cells = [r["name"], f"{st['D50_mm']:.3g}", f"{st['moments_logarithmic_sorting_phi']:.2f}"]
            cells += [_cell(p) for p in r["predictions"]]
            cells.append(f"{r['summary']['recommended']:.3f}")
            t.add_row(*cells)
        console.print(t, soft_wrap=False)
    else:
        if title:
            console.print(f"[bold]{title}[/bold]", highlight=False)
        for r in results:
            _render_sample(r, console)
    console.print("flags (the full messages are in the output files):", highlight=False)
    for line in FLAG_LEGEND:
        console.print(f"  {line}", highlight=False)


def _render_sample(r: dict[str, Any], console) -> None:
    from ..workflows.sample_porosity import flag_marks

    st, sm = r["statistics"], r["summary"]
    head = (
        f"{r['name']}: D50 {st['D50_mm']:.3g} mm, σφ {st['moments_logarithmic_sorting_phi']:.2f}, "
        f"{st['folk_1954_group']}"
    )
    t = Table(title=head, title_justify="left", expand=False, show_edge=True)
    t.add_column("method", overflow="fold")
    t.add_column("porosity", justify="right", no_wrap=True)
    t.add_column("interval", justify="right", no_wrap=True)
    t.add_column("flags", no_wrap=True)
    for p in r["predictions"]:
        iv = f"{p['lower']:.3f}–{p['upper']:.3f}" if p["lower"] is not None else ""
        t.add_row(p["method"], f"{p['porosity']:.3f}", iv, flag_marks(p))
    console.print(t, soft_wrap=False)
    if sm.get("recommended_method") == "surrogate":
        head = f"  recommended {sm['recommended']:.3f}: the surrogate (inside its training domain); formulas "
    else:
        head = f"  recommended {sm['recommended']:.3f}: formulas, "
    if sm["n_valid"]:
        console.print(
            f"{head}median of the {sm['n_valid']} of {sm['n_formulas']} valid {sm['median']:.3f} "
            f"(range {sm['min']:.3f}–{sm['max']:.3f})",
            highlight=False,
        )
    else:
        console.print(
            f"{head}NO formula valid here, median of all {sm['median']:.3f} "
            f"(range {sm['min']:.3f}–{sm['max']:.3f})",
            highlight=False,
        )
    sur = sm["surrogate"]
    if sur is not None:
        where = "inside" if sur["in_domain"] else "OUTSIDE"
        if sur.get("domain_distance") is not None:
            where += f" its training domain (distance {sur['domain_distance']:.3g})"
        else:
            where += " its training domain"
        iv = ""
        if sur["lower"] is not None:
            lv = f"{100 * sur['level']:.0f}% " if sur.get("level") is not None else ""
            iv = f" [{lv}{sur['lower']:.3f}–{sur['upper']:.3f}]"
        if iv and sur.get("in_packing"):
            iv += " (in-packing interval)"
        used = "" if sur.get("recommended") or sur.get("model_kind") != "sample" else ", not used"
        console.print(f"  surrogate {sur['porosity']:.3f}{iv}, {where}{used}", highlight=False)
    ks = []
    for c in r["conductivity"]:
        short = {"Kozeny–Carman (Carrier 2003)": "Kozeny–Carman"}.get(c["method"], c["method"].split(" (")[0])
        ks.append(f"{short} {c['K_m_per_s']:.1e}" + ("" if c["valid"] else " V"))
    console.print(f"  K m/s at n = {sm['recommended']:.3f}: " + ", ".join(ks), highlight=False)


def _model_setting(mod) -> str | None:
    """The model as the settings record it: the user's path, the shipped file's path, or None."""
    if mod is None:
        return None
    if mod == "shipped":
        from ..learn.portable import shipped_model_path

        return f"{shipped_model_path()} (shipped)"
    return str(mod)


@app.command("porosity")
def porosity_cmd(
    samples: Annotated[
        list[Path], typer.Argument(help="CSV or XLSX files of grain-size samples (globs allowed)")
    ],
    output: Annotated[
        Path,
        typer.Option(
            "-o", "--output", help=".csv (one row per sample × method) or .xlsx (one sheet per table)"
        ),
    ],
    model: ModelFile = None,
    no_model: NoModel = False,
    friction: Friction = None,
    protocol: Protocol = None,
    layout: SampleLayout = Layout.auto,
    sheet: Sheet = None,
    header_row: HeaderRow = None,
    skip_rows: SkipRows = None,
    location: Annotated[
        float | None,
        typer.Option(
            "--location",
            help="plane location l (m) for a per-plane surrogate (--model); default: mid training range",
        ),
    ] = None,
    level: Level = None,
    n0: N0 = 0.36,
    frings_p_mm: Annotated[
        list[float] | None,
        typer.Option(
            "--frings-p-mm",
            help="size (mm) of Frings' finer fraction p, one result row each; repeatable "
            "(default: both readings of the sources, 5 and 0.5 mm)",
        ),
    ] = None,
    temperature: Temperature = 20.0,
    percentile_fit: Percentiles = PercentileFit.lognormal,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="JSON to write (default: OUTPUT with .json)")
    ] = None,
    statistics: Annotated[
        Path | None,
        typer.Option(
            "--statistics", help="also write the GRADISTAT-level statistics, one row per sample (CSV)"
        ),
    ] = None,
) -> None:
    """Porosity of every sample by each predictor and the shipped surrogate (with its interval and
    training-domain flag), a recommended value with its basis, flags, and the hydraulic conductivity."""

    def go():
        from ..grains.predictors import FRINGS_P_READINGS_MM
        from ..io.atomic import refuse_inputs
        from ..io.samples import expand_paths
        from ..learn.portable import check_interval_level
        from ..workflows.sample_porosity import check_output, read_and_predict, write_results

        frings = tuple(frings_p_mm) if frings_p_mm else FRINGS_P_READINGS_MM

        check_interval_level(level, "--level")
        check_output(output)
        jpath = json_out if json_out is not None else output.with_suffix(".json")
        refuse_inputs([output, jpath, statistics])
        mod = model_argument(model, no_model)
        if statistics is not None and statistics.suffix.lower() != ".csv":
            raise ValueError(f"{statistics}: --statistics writes a CSV file (.csv)")
        files = expand_paths(samples)
        _, res, notes = read_and_predict(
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
            frings_p_mm=frings,
            temperature_c=temperature,
        )
        for n in notes:
            out_console.print(f"[yellow]note:[/yellow] {escape(n)}", highlight=False)
        settings = {
            "samples_files": [str(f) for f in files],
            "layout": layout.value,
            "sheet": sheet,
            "header_row": header_row,
            "skip_rows": skip_rows,
            "model": _model_setting(mod),
            "location": location,
            "level": level,
            "friction": friction,
            "protocol": protocol,
            "n0": n0,
            "frings_p_mm": list(frings),
            "temperature_c": temperature,
            "percentile_fit": percentile_fit.value,
        }
        write_results(res, output, jpath, settings, statistics)
        what = files[0].name if len(files) == 1 else f"{len(files)} files"
        plural = "s" if len(res) != 1 else ""
        render_console(res, out_console, title=f"porosity of {len(res)} sample{plural} ({what})")
        extra = f" and {statistics}" if statistics is not None else ""
        out_console.print(f"wrote {output}, {jpath}{extra}", highlight=False)

    guard(go, inputs=[*samples, model])
