"""``gravelbed train``, ``evaluate``, ``predict`` (the surrogate) and ``gravelbed baselines``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from ._app import app, err_console, guarded
from ._app import out_console as console
from ._options import MAX_HIDDEN, Friction, Layout, ModelFile, Protocol, check_seed

#: gravelbed.learn.portable.IN_PACKING (not imported here: numpy; tests/test_layering.py keeps the two equal)
IN_PACKING = "in-packing"

#: default of ``baselines --cpm-k``: gravelbed.grains.predictors.CPM_K_POURED (not imported here: numpy);
#: a test in tests/test_layering.py keeps the two equal
CPM_K_POURED = 4.1


def _metrics_table(title: str, columns: dict[str, dict[str, Any]]) -> Table:
    t = Table(title=title)
    t.add_column("Statistical indicator")
    for name in columns:
        t.add_column(name, justify="right")
    for key, fmt in (
        ("R", "{:.6f}"),
        ("RMSE", "{:.6f}"),
        ("MAE", "{:.6f}"),
        ("n", "{:d}"),
        ("coverage", "{:.3f}"),
        ("mean_interval_width", "{:.4f}"),
    ):
        vals = []
        for c in columns.values():
            v = c.get(key)
            vals.append("—" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v))
        label = {"coverage": "interval coverage", "mean_interval_width": "mean interval width"}.get(key, key)
        t.add_row(label, *vals)
    return t


@app.command("train")
@guarded
def train_cmd(
    dataset: Path | None = typer.Argument(  # noqa: B008
        None, exists=True, dir_okay=False, help="dataset Parquet file (per-plane model)"
    ),
    output: Path = typer.Option(..., "-o", "--output", help="model JSON to write"),  # noqa: B008
    campaign: str | None = typer.Option(  # noqa: B008
        None,
        "--campaign",
        help="train the sample-level model on a campaign table (Parquet written by `gravelbed campaign`), "
        "or 'shipped' for the one in the package (reproduces the shipped model without DEM)",
    ),
    select: bool = typer.Option(  # noqa: B008
        True, "--select/--no-select", help="--campaign: choose the model by grouped cross-validation"
    ),
    skill: bool = typer.Option(  # noqa: B008
        True, "--skill/--no-skill", help="--campaign: measure held-out skill for the model card"
    ),
    hidden: int = typer.Option(8, "--hidden", min=1, max=MAX_HIDDEN, help="hidden units (paper: 8)"),  # noqa: B008
    ensemble: int = typer.Option(
        5, "--ensemble", help="networks in the ensemble (interval from their spread)"
    ),  # noqa: B008
    seed: int = typer.Option(0, "--seed"),  # noqa: B008
    split: str = typer.Option(
        "paper", "--split", help="paper (the dataset's split column) | packing | random"
    ),  # noqa: B008
    cv: bool = typer.Option(False, "--cv", help="choose the hidden size by 5-fold cross-validation"),  # noqa: B008
    max_iter: int = typer.Option(2000, "--max-iter"),  # noqa: B008
    honest: bool = typer.Option(True, "--honest/--no-honest", help="also report a split by packing"),  # noqa: B008
):
    """Train the porosity FNN on a dataset (per-plane, the paper's Tables 5/6) or, with --campaign, the
    sample-level model on a DEM campaign (held-out skill by grain size distribution)."""
    check_seed(seed)
    if (dataset is None) == (campaign is None):
        raise ValueError("give a DATASET (per-plane model) or --campaign TABLE|shipped (sample-level model)")
    if campaign is not None:
        _train_campaign(campaign, output, select, skill, ensemble, seed)
        return
    from ..learn.training import train_dataset

    sizes = (2, 4, 6, 8, 12, 16) if cv else None
    est, rep = train_dataset(
        dataset,
        hidden=hidden,
        n_ensemble=ensemble,
        seed=seed,
        split=split,
        cv_sizes=sizes,
        honest=honest,
        max_iter=max_iter,
    )
    est.save(output)
    scope = rep["scope"]  # "in-packing" unless the split was by packing
    cols = {f"test ({split} split, {scope})": rep["test"], "train": rep["train"]}
    if "packing_split_test" in rep:
        cols[f"test (split by packing, {rep['packing_split_test']['scope']})"] = rep["packing_split_test"]
    title = f"FNN {dataset.name}: hidden {rep['hidden']}, K = {ensemble}"
    console.print(_metrics_table(title, cols))
    if scope == IN_PACKING:
        console.print(
            f"note: the {split}-split scores and the interval's coverage are in-packing (the test planes are "
            "neighbours of training planes of the same packings): interpolation inside a packing, not a "
            "skill on new beds" + ("; see the split by packing" if "packing_split_test" in rep else ""),
            highlight=False,
        )
    if "run_ids" in rep:
        ids = rep["run_ids"]
        console.print(f"packings: {len(ids['train'])} in train, {len(ids['test'])} in test", highlight=False)
    if "cv_curve" in rep:
        t = Table(title="cross-validated RMSE by hidden size")
        t.add_column("hidden")
        t.add_column("RMSE mean", justify="right")
        t.add_column("RMSE std", justify="right")
        for c in rep["cv_curve"]:
            t.add_row(str(c["hidden"]), f"{c['rmse_mean']:.6f}", f"{c['rmse_std']:.6f}")
        console.print(t)
    console.print(
        f"wrote {output} (trained in {rep['train_time_s']:.1f} s; dataset sha256 {rep['sha256'][:12]}…)"
    )


def _print_frame(title: str, df, cols: list[str] | None = None) -> None:
    t = Table(title=title)
    cols = [c for c in (cols or list(df.columns)) if c in df.columns]
    for c in cols:
        t.add_column(str(c), justify="left" if df[c].dtype == object else "right")
    for r in df.to_dict(orient="records"):
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, float):
                cells.append("—" if math.isnan(v) else (f"{v:.4f}" if abs(v) < 100 else f"{v:.4g}"))
            else:
                cells.append(str(v))
        t.add_row(*cells)
    console.print(t)


_SKILL_COLS = ["method", "n", "R", "RMSE", "MAE", "bias", "coverage", "width", "inside_domain"]


def _print_skill(sk: dict) -> None:
    names = {
        "gsd": "held out by grain size distribution (grouped K-fold)",
        "gsd_by_family": "held out by GSD, per family (surrogate)",
        "family_by_family": "leave one family out, per family held out (surrogate)",
        "family": "leave one family out",
        "extrapolation": "extrapolation: fines-rich bimodal mixtures held out",
    }
    for k, df in sk["tables"].items():
        cols = ["family", *_SKILL_COLS[1:]] if k.endswith("_by_family") else _SKILL_COLS
        _print_frame(names.get(k, k), df, cols)
    nf = sk["noise_floor"]
    console.print(
        f"seed-to-seed noise floor: {nf['sigma_seed']:.4f} "
        f"({nf['gsds_with_replicates']} GSDs with replicate seeds)",
        highlight=False,
    )


def _train_campaign(campaign: str, output: Path, select: bool, skill: bool, ensemble: int, seed: int) -> None:
    from ..learn.campaign_data import load_campaign
    from ..learn.campaign_training import train_from_campaign
    from ..learn.portable import PortableModel
    from ..workflows.campaign.formulas import campaign_formulas, shipped_design

    data = load_campaign(None if campaign == "shipped" else Path(campaign))
    # the skill tables' formulas, from the shipped design when it drew this campaign (else none)
    formulas = campaign_formulas(data, shipped_design()) if skill else None
    est, rep = train_from_campaign(
        data,
        formulas,
        select=select,
        skill=skill,
        n_ensemble=ensemble,
        seed=seed,
        progress=lambda m: err_console.print(m),
    )
    from ..io.atomic import atomic_write_text
    from ..learn.campaign_training import model_card_markdown

    PortableModel(rep["doc"], source=str(output)).save(output)
    card = output.with_suffix(".card.md")
    atomic_write_text(card, model_card_markdown(rep["doc"]))
    c = rep["campaign"]
    console.print(f"campaign: {c['packings']} packings of {c['gsds']} GSDs {c['by_family']}", highlight=False)
    if "selection" in rep:
        _print_frame("model choice (grouped 5-fold CV RMSE)", rep["selection"],
                     ["candidate", "portable", "rmse", "rmse_se", "weights", "rmse_over_best_portable",
                      "chosen"])  # fmt: skip
    if "skill" in rep:
        _print_skill(rep["skill"])
    ch = rep["doc"]["model_card"]["chosen"]
    console.print(
        f"wrote {output} and its model card {card.name}: {ch} (K = {ensemble}, "
        f"trained in {est.fit_time_s_:.1f} s)",
        highlight=False,
    )


def _evaluate_by(m, model: Path, by: str, campaign: str | None, figure: Path | None = None) -> None:
    from ..learn.skill import skill_tables
    from ..workflows.campaign.formulas import campaign_formulas, shipped_design

    if m.kind != "sample":
        raise ValueError(f"{model}: --by needs a sample-level model (this one is per-plane)")
    tr = m.doc.get("training") or {}
    params = {k: tr[k] for k in ("feature_set", "hidden", "alpha", "n_ensemble", "level", "cv", "max_iter")
              if k in tr}  # fmt: skip
    from ..learn.campaign_data import load_campaign

    data = load_campaign(None if campaign is None else Path(campaign))
    schemes = ("gsd",) if by == "gsd" else ("family", "extrapolation")
    sk = skill_tables(data, params, campaign_formulas(data, shipped_design()), schemes=schemes,
                      progress=lambda msg: err_console.print(msg))  # fmt: skip
    console.print(
        f"{model.name}: its training settings {params}, refitted on each training side", highlight=False
    )
    _print_skill(sk)
    if figure is not None:
        from ..plots.profiles import plot_campaign_skill
        from ..plots.save import save_figure

        scheme = "gsd" if by == "gsd" else "family"
        fig = plot_campaign_skill(
            data.table,
            sk["predictions"][scheme],
            title=f"{model.name}: held out by {by}",
            held="GSD" if by == "gsd" else "family",
        )
        for p in save_figure(fig, figure):
            console.print(f"wrote {p}", highlight=False)


@app.command("evaluate")
@guarded
def evaluate_cmd(
    model: Path = typer.Argument(..., exists=True, dir_okay=False),  # noqa: B008
    dataset: Path | None = typer.Argument(None, exists=True, dir_okay=False),  # noqa: B008
    rows: str = typer.Option("test", "--rows", help="test | train | all (by the dataset's split column)"),  # noqa: B008
    by: str | None = typer.Option(  # noqa: B008
        None,
        "--by",
        help="sample-level model: held-out skill on the campaign, by gsd (grouped K-fold) or family "
        "(leave one family out, and the fines-rich extrapolation fold)",
    ),
    campaign: Path | None = typer.Option(  # noqa: B008
        None,
        "--campaign",
        exists=True,
        dir_okay=False,
        help="--by: campaign table (default: the shipped one)",
    ),
    figure: Path | None = typer.Option(  # noqa: B008
        None, "--figure", dir_okay=False, help="--by: a figure of the campaign and the held-out predictions"
    ),
):
    """Score a saved model on a dataset (R, RMSE, MAE as eqs. 24–26, interval coverage), or with --by its
    skill on campaign packings it never saw (refitted on each training side with the model's settings)."""
    import numpy as np

    from ..io.hashing import file_sha256
    from ..learn.datasets import read_dataset
    from ..learn.portable import load_model, model_scope
    from ..learn.training import evaluate_model

    m = load_model(model)
    if by is not None:
        if by not in ("gsd", "family"):
            raise ValueError(f"--by {by!r}: must be gsd or family")
        _evaluate_by(m, model, by, None if campaign is None else str(campaign), figure)
        return
    if dataset is None:
        raise ValueError("give a DATASET to score the model on, or --by gsd|family")
    df, meta = read_dataset(dataset)
    if rows == "all" or "split" not in df.columns:
        idx = np.arange(len(df))
    else:
        idx = np.flatnonzero(df["split"].astype(str).to_numpy() == rows)
    try:
        res = evaluate_model(m, df, meta, idx)
    except ValueError as e:  # model and dataset do not fit together: say which files
        raise ValueError(f"{dataset} with model {model}: {e}") from None
    ds_sha = file_sha256(dataset)
    trained_on = (m.doc.get("dataset") or {}).get("sha256")
    # in-packing: rows of packings the model was trained on (by run_id where the model records them)
    train_runs = (m.doc.get("run_ids") or {}).get("train")
    if train_runs is not None and "run_id" in df.columns:
        seen = bool(set(df["run_id"].astype(str).to_numpy()[idx]) & set(map(str, train_runs)))
    else:
        seen = trained_on == ds_sha and model_scope(m) == IN_PACKING
    where = f", {IN_PACKING}" if seen else ""
    console.print(_metrics_table(f"{model.name} on {dataset.name} ({rows} rows{where})", {dataset.stem: res}))
    if trained_on == ds_sha:
        console.print("note: this is the dataset the model was trained on")
    if model_scope(m) == IN_PACKING:
        console.print(
            "note: the model's own scores and interval are in-packing (measured on planes of its training "
            "packings)",
            highlight=False,
        )
    if res["out_of_range_rows"]:
        console.print(f"[yellow]{res['out_of_range_rows']} rows outside the training range[/yellow]")


@app.command("predict")
@guarded
def predict_cmd(
    model: ModelFile = None,
    sample: Path | None = typer.Option(  # noqa: B008
        None,
        "--sample",
        help="sample-level model: a grain-size sample file (CSV/XLSX, read as gravelbed porosity reads it); "
        "one prediction per sample in it",
    ),
    percentiles: str | None = typer.Option(  # noqa: B008
        None,
        "--percentiles",
        help="sample-level model: the sample as percentiles in mm, e.g. D10=1.2,D50=6,D90=20 (a log-normal "
        "through the given D50, as gravelbed porosity reads a percentile table)",
    ),
    layout: Layout = typer.Option(Layout.auto, "--layout", help="--sample: file layout (default: detect)"),  # noqa: B008
    friction: Friction = None,
    protocol: Protocol = None,
    fractions: str | None = typer.Option(  # noqa: B008
        None,
        "--fractions",
        help="per-plane model: comma-separated mass fractions of the model's classes, finest first (e.g. "
        "0.2,0.8 for d < 2 mm, d >= 2 mm); the error message names the classes a model takes",
    ),
    location: float | None = typer.Option(  # noqa: B008
        None,
        "--location",
        help="per-plane model: plane location l (m), if the model takes it (default: the middle of its "
        "training range, as gravelbed porosity, model-input and the Fortran/C export use)",
    ),
    level: float | None = typer.Option(None, "--level", help="interval level (default: the calibrated one)"),  # noqa: B008
):
    """Predict the porosity of one grain-size sample (the shipped sample-level model) or composition."""
    from ..learn.portable import check_interval_level, load_model, load_shipped_model

    check_interval_level(level, "--level")
    m = load_model(model) if model is not None else load_shipped_model()
    if m.kind == "sample":
        _predict_sample(m, model, sample, percentiles, layout.value, friction, protocol, fractions, location,
                        level)  # fmt: skip
    else:
        opts = (("--sample", sample), ("--percentiles", percentiles), ("--friction", friction),
                ("--protocol", protocol))  # fmt: skip
        given = [o for o, v in opts if v is not None]
        if given:
            raise ValueError(
                f"{', '.join(given)}: {model} is a per-plane model: it takes --fractions (and --location); "
                "a grain-size sample, friction and protocol are inputs of a sample-level model"
            )
        if fractions is None:
            raise ValueError(f"--fractions: {model} is a per-plane model: give the fractions of its classes")
        _predict_plane(m, fractions, location, level)


def _predict_sample(m, model, sample, percentiles, layout, friction, protocol, fractions, location, level):
    """``predict`` with a sample-level model: every sample of ``--sample FILE`` or the one of
    ``--percentiles``, with its interval and its training-domain test."""
    import warnings

    from ..learn.portable import model_scope
    from ..workflows.sample_porosity import parse_percentiles, surrogate_rows

    wrong = [o for o, v in (("--fractions", fractions), ("--location", location)) if v is not None]
    name = model.name if model is not None else "the shipped model"
    if wrong:
        raise ValueError(
            f"{', '.join(wrong)}: {name} is a sample-level model: it takes a grain-size sample (--sample "
            "FILE or --percentiles D10=..,D50=..,D90=..), not class fractions or a plane location"
        )
    if (sample is None) == (percentiles is None):
        raise ValueError(
            f"{name} is a sample-level model: give one of --sample FILE or --percentiles D10=..,D50=..,D90=.."
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if sample is not None:
            from ..io.samples import read_many

            samples = read_many([sample], layout)
        else:
            from ..grains.sample import GrainSizeSample

            samples = [GrainSizeSample.from_percentiles(parse_percentiles(percentiles), name="percentiles")]
    m, rows = surrogate_rows(samples, m, friction=friction, protocol=protocol, level=level)
    for w in caught:
        err_console.print(f"[yellow]note:[/yellow] {w.message}", soft_wrap=True, highlight=False)
    scope = model_scope(m)
    src = model if model is not None else f"{m.source} (shipped)"
    console.print(f"model: {src}, sample-level", highlight=False, soft_wrap=True)
    thr = m.domain.threshold if m.domain is not None else None
    for s, r in zip(samples, rows, strict=True):
        inp = r["inputs"]
        given = ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in inp.items())
        console.print(f"sample {s.name}: D50 = {s.percentile(50):.4g} mm; inputs: {given}", highlight=False,
                      soft_wrap=True)  # fmt: skip
        if r["lower"] is not None:
            iv = f"  ({100 * r['level']:.0f}% {scope} interval {r['lower']:.4f} – {r['upper']:.4f})"
        else:
            iv = "  (the model carries no interval)"
        console.print(f"porosity {r['porosity']:.4f}{iv}", highlight=False)
        where = "inside" if r["domain"] == "inside" else "OUTSIDE"
        at = ""
        if r["domain_distance"] is not None and thr is not None:
            at = f" (distance {r['domain_distance']:.3g} to the nearest training GSD, threshold {thr:.3g})"
        console.print(f"training domain: {where}{at}", highlight=False)
        for f in r["flags"]:
            err_console.print(f"[yellow]warning:[/yellow] {f}", soft_wrap=True, highlight=False)


def _predict_plane(m, fractions, location, level):
    """``predict`` with a per-plane model: one composition in the model's classes (+ location)."""
    import warnings

    from ..learn.portable import default_location, model_scope
    from ..workflows.sample_porosity import _model_class_edges

    edges = _model_class_edges(m, required=False)  # None: the file records no classes (labels by name)
    names = list(m.fraction_features)
    if edges is not None:
        labels = [f"d < {edges[0]:g} mm"]
        labels += [f"{a:g}-{b:g} mm" for a, b in zip(edges[:-1], edges[1:], strict=True)]
        labels.append(f"d >= {edges[-1]:g} mm")
        names = [f"{n} ({lab})" for n, lab in zip(m.fraction_features, labels, strict=True)]
    try:
        fr = [float(v) for v in fractions.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--fractions must be numbers separated by commas, got {fractions!r}") from None
    row = {}
    if len(fr) != len(m.fraction_features):
        raise ValueError(
            f"the model takes {len(m.fraction_features)} fractions, finest first: "
            f"{', '.join(names)}; got {len(fr)}"
        )
    row.update(dict(zip(m.fraction_features, fr, strict=True)))
    note = ""
    if "location" in m.features:
        if location is None:
            location = default_location(m)
            note = " (the middle of the model's training range)"
        row["location"] = location
    elif location is not None:
        raise ValueError("--location was given but this model does not take a location")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = m.predict_details({k: [v] for k, v in row.items()}, level=level)
    for w in caught:
        err_console.print(f"[yellow]warning:[/yellow] {w.message}", soft_wrap=True)
    given = ", ".join(f"{n} = {v:g}" for n, v in zip(names, fr, strict=True))
    if "location" in row:
        given += f", location = {row['location']:.4g} m{note}"
    console.print(f"inputs: {given}", highlight=False, soft_wrap=True)
    lv = level if level is not None else m.interval.get("level", float("nan"))
    scope = model_scope(m)
    console.print(
        f"porosity {d['porosity'][0]:.4f}  ({100 * lv:.0f}% {scope} interval "
        f"{d['lower'][0]:.4f} – {d['upper'][0]:.4f})",
        highlight=False,
    )


@app.command("baselines")
@guarded
def baselines_cmd(
    dataset: list[Path] = typer.Option(..., "--dataset", exists=True, dir_okay=False, help="repeatable"),  # noqa: B008
    output: Path = typer.Option(..., "-o", "--output", help="output folder"),  # noqa: B008
    model: list[Path] | None = typer.Option(None, "--model", exists=True, help="one per dataset"),  # noqa: B008
    split: str = typer.Option("paper", "--split", help="paper | packing | random"),  # noqa: B008
    seed: int = typer.Option(0, "--seed"),  # noqa: B008
    cpm_k: float = typer.Option(CPM_K_POURED, "--cpm-k", help="CPM compaction index K"),  # noqa: B008
    frings_p_mm: float = typer.Option(  # noqa: B008
        5.0, "--frings-p-mm", help="reference size (mm) of p in Frings et al. (2011), unverified"
    ),
):
    """Score the FNN, empirical predictors and packing models on the same test rows."""
    import numpy as np

    from ..workflows.baselines import run_baselines

    # the options before the output folder is made (inf was accepted; -1 seeds failed inside numpy)
    check_seed(seed)
    if not (math.isfinite(cpm_k) and cpm_k > 0):
        raise ValueError(
            f"--cpm-k = {cpm_k:g}: must be a finite compaction index > 0 (CPM; poured {CPM_K_POURED:g})"
        )
    if not (math.isfinite(frings_p_mm) and frings_p_mm > 0):
        raise ValueError(f"--frings-p-mm = {frings_p_mm:g}: must be a finite size > 0 mm (Frings' p)")
    table = run_baselines(
        dataset,
        output,
        models=model or None,
        split=split,
        seed=seed,
        cpm_K=cpm_k,
        frings_p_mm=frings_p_mm,
    )
    t = Table(title=f"porosity predictors on the test rows ({split} split)")
    for c in ("dataset", "method", "R", "RMSE", "MAE", "n"):
        t.add_column(c, justify="left" if c in ("dataset", "method") else "right")
    for r in table.itertuples():
        R = "—" if not np.isfinite(r.R) else f"{r.R:.4f}"
        t.add_row(r.dataset, r.method, R, f"{r.RMSE:.4f}", f"{r.MAE:.4f}", str(r.n))
    console.print(t)
    console.print(f"wrote {output}/baselines.csv, baselines.md and parity plots")
