"""Porosity of a user's grain-size samples: ``gravelbed porosity SAMPLES.csv|xlsx -o out.csv``.

For every sample (read by :mod:`gravelbed.io.samples`): each empirical predictor of
:mod:`gravelbed.grains.predictors`, fed exactly the statistics its entry in ``predictors.PREDICTOR_INPUTS``
declares (computed by ``predictors.sample_statistics``: D50 in mm, σφ by moments over the class φ
mid-points, σg = 2^σφ, the fraction finer than each size of ``frings_p_mm``), the linear (LPM) and
compressible (CPM) packing models on the sample's own classes (log mid-point diameters, monosized porosity
n0), and the surrogate with its calibrated prediction interval: by default the shipped sample-level model
(:data:`SHIPPED`, ``gravelbed/data/models/porosity-sample-v2.json``), or a user's model (``--model``, either
kind), or none (``model=None``, ``--no-model``). A sample outside a formula's working validity range or the
surrogate's training domain is *flagged* (the warnings are collected, not printed); so is every formula
result outside :data:`PHYSICAL_RANGE`, each reading of Frings' ambiguous p (one row per reading,
``predictors.FRINGS_P_READINGS_MM``), and the interval of a per-plane surrogate that was not measured on
held-out packings ("in-packing").
Writes a long CSV (one row per sample and method) and a JSON file that also holds the grain-size
statistics of every sample (``out.json`` beside ``out.csv`` unless ``--json`` says otherwise).

**Sample-level model** (``kind: "sample"``, the shipped v2): its inputs are the scale-free descriptors of
the sample's own curve (:func:`gravelbed.learn.features.features_from_sample`: ψ of D10, D16, D84, D90
relative to D50, Folk & Ward sorting and skewness, the fraction finer than D50/10; no absolute size) and
the packing factors ``friction`` (default :data:`gravelbed.learn.features.DEFAULT_FRICTION`) and
``protocol`` (poured | vibrated). Every row says whether the sample lies inside the model's applicability
domain (``domain`` = inside | outside, ``domain_distance`` = standardised distance to the nearest training
GSD; :class:`gravelbed.learn.domain.ApplicabilityDomain`); outside it the row carries the flag ``domain``
(mark ``D``) and its interval is widened by distance / threshold.

**Recommended value** (:func:`summarise`): the sample-level surrogate's porosity when the sample lies inside
its training domain and its value is not flagged (clipped or implausible); otherwise the median of the
formulas valid for the sample (of all formulas when none is valid). ``basis`` says which, and why the
surrogate was not used. A per-plane model (in-packing skill) is shown but never recommended.

A per-plane surrogate takes the fractions in the model's own classes (``input_schema.class_edges_mm``,
open-ended first and last class, as the datasets classify; checked against the file's classification first,
see ``_model_class_edges``) and the plane ``location`` when the model has it. A bulk sample has no location:
by default :func:`gravelbed.learn.portable.default_location` is used (the middle of the model's
training range of
``location``: an interior plane, away from floor, walls and surface, where the packing is bulk-like);
``--location`` overrides it. The surrogate was trained on plane *area* fractions; for a random plane through
an isotropic bed they equal the volume (= mass, one grain density) fractions (Delesse's principle), which is
what a sieve gives.

One module per job: this one holds the formulas' rows, the recommended value and the entry points
(:func:`sample_results`, :func:`predict_samples`, :func:`read_and_predict`, ``porosity_from_*``);
:mod:`.sample_surrogate` the surrogate's rows, :mod:`.sample_tables` the tables and writers,
:mod:`.sample_rows` what they share (the row, the plausibility flag, the ``model`` argument). Every name
that lived here before the split is importable from here. Size (~600 lines, a third of them this
documentation and the numpydoc sections of the five entry points): what is left is the one job of turning
a sample into its rows and its recommended value.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any

import numpy as np

from ..grains import predictors
from ..grains.sample import GrainSizeSample
from .sample_rows import (  # noqa: F401  (PHYSICAL_RANGE: importable from here, as before)
    PHYSICAL_RANGE,
    SHIPPED,
    VALIDITY_REL_TOL,
    _physical_flag,
    _row,
    resolve_model,
)
from .sample_surrogate import (  # noqa: F401  (_model_class_edges: importable from here, as the CLI does)
    _model_class_edges,
    _sample_surrogate,
    _surrogate,
    default_location,
    surrogate_inputs,
    surrogate_rows,
)
from .sample_tables import (  # noqa: F401  (the output half, importable from here as before)
    FLAG_LEGEND,
    FLAG_MARKS,
    OUTPUT_SUFFIXES,
    check_output,
    flag_marks,
    result_tables,
    write_results,
    write_xlsx,
)

__all__ = [
    "SHIPPED",
    "resolve_model",
    "parse_percentiles",
    "surrogate_rows",
    "predict_samples",
    "sample_results",
    "porosity_table",
    "porosity_from_sieve",
    "porosity_from_percentiles",
    "porosity_from_files",
    "read_and_predict",
    "summarise",
    "outside_validity",
    "default_location",
    "surrogate_inputs",
    "result_tables",
    "write_results",
]


def outside_validity(key: str, stats: dict[str, float], rel_tol: float = VALIDITY_REL_TOL) -> list[str]:
    """Messages for every statistic of predictor ``key`` outside its working range by more than
    ``rel_tol`` of the bound (empty: inside)."""
    entry = predictors.PREDICTOR_INPUTS[key]
    out = []
    for sid, (lo, hi) in entry["validity"].items():
        x = float(stats[sid])
        tol_lo = rel_tol * max(abs(lo), 1e-12)
        tol_hi = rel_tol * max(abs(hi), 1e-12)
        if x < lo - tol_lo or x > hi + tol_hi:
            out.append(
                f"{entry['label']}: {sid} = {x:.4g} outside [{lo:g}, {hi:g}], the range this predictor is "
                "used for (see docs/predictors.md)"
            )
    return out


def _frings_sizes(frings_p_mm) -> tuple[float, ...]:
    """The reference sizes (mm) of Frings' p to show: one number or a sequence, each finite and > 0."""
    sizes = (frings_p_mm,) if isinstance(frings_p_mm, (int, float)) else tuple(frings_p_mm)
    if not sizes:
        raise ValueError("frings_p_mm: give at least one reference size (mm)")
    out = []
    for v in sizes:
        v = float(v)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"frings_p_mm: {v!r} must be a size > 0 mm")
        out.append(v)
    return tuple(out)


def _empirical(s: GrainSizeSample, n0: float, cpm_K: float, frings_p_mm) -> list[dict[str, Any]]:
    """Every entry of ``predictors.PREDICTOR_INPUTS`` fed the statistics it declares (computed by
    ``predictors.sample_statistics``), then the LPM and CPM on the sample's own classes. Flags: outside
    the predictor's validity range (code ``validity``), porosity outside :data:`PHYSICAL_RANGE`
    (``physical``). A predictor that takes a fraction finer than a reference size (Frings et al. 2011,
    whose p is ambiguous in every source reached) gives one row per size in ``frings_p_mm`` (default
    ``predictors.FRINGS_P_READINGS_MM``, both readings), labelled "…, p < X mm" and flagged
    ``ambiguous``."""
    sizes = _frings_sizes(frings_p_mm)
    readings = " or ".join(f"{v:g} mm" for v in predictors.FRINGS_P_READINGS_MM)
    stats_at = {v: predictors.sample_statistics(s, p_size_mm=v) for v in sizes}
    rows = []
    for key, entry in predictors.PREDICTOR_INPUTS.items():
        takes_p = "fraction_finer" in entry["arguments"].values()
        for size in sizes if takes_p else sizes[:1]:
            stats = stats_at[size]
            label = f"{entry['label']}, p < {size:g} mm" if takes_p else entry["label"]
            value = float(np.asarray(predictors.predict_empirical(key, stats, warn=False)).ravel()[0])
            flags = outside_validity(key, stats)
            codes = ["validity"] * len(flags)
            if takes_p:
                flags.append(
                    f"{label}: the reference size of p is ambiguous ({readings} in the sources reached, "
                    "see docs/predictors.md); every reading is shown, none counts in the recommended value"
                )
                codes.append("ambiguous")
            phys = _physical_flag(value, label)
            flags, codes = flags + phys, codes + ["physical"] * len(phys)
            inputs = {sid: stats[sid] for sid in entry["arguments"].values()}
            if takes_p:
                inputs["p_size_mm"] = size
            inputs.update(entry["options"])
            rows.append(_row(label, "empirical", value, flags, inputs, codes))
    F, d = s.f[None, :], s.diameters_mm
    lpm = float(predictors.lpm_porosity(F, d, n0)[0])
    label = f"LPM (n0 = {n0:g})"
    phys = _physical_flag(lpm, label)
    rows.append(
        _row(label, "packing", lpm, phys, {"n0": n0, "classes": s.n_classes}, ["physical"] * len(phys))
    )
    cpm = float(predictors.cpm_porosity(F, d, K=cpm_K, n0=n0)[0])
    inputs = {"n0": n0, "K": cpm_K, "classes": s.n_classes}
    label = f"CPM K={cpm_K:g} (n0 = {n0:g})"
    phys = _physical_flag(cpm, label)
    rows.append(_row(label, "packing", cpm, phys, inputs, ["physical"] * len(phys)))
    return rows


def summarise(predictions: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and range over the formulas (empirical predictors and packing models) with no flag, and
    the recommended value with its ``basis`` and ``recommended_method`` ("surrogate" | "formulas"):

    * the surrogate's porosity when it is a sample-level model (``model_kind`` "sample", interval measured
      on held-out GSDs), the sample lies inside its training domain and its value carries no flag
      (``clipped``, ``physical``): the model was trained on DEM packings of such GSDs, the formulas on other
      beds each;
    * otherwise the median of the formulas valid for the sample (robust to one odd formula), or, when none
      is valid, the median of all of them, said so in ``basis``. Every reading of a formula whose input is
      ambiguous (Frings' p) carries a flag, so none of them is counted as valid: one formula would
      otherwise weigh twice. A per-plane surrogate (in-packing) is never recommended.

    The surrogate is reported beside it (``surrogate``: porosity, interval and level, domain and distance,
    whether it lies inside the formulas' range and whether its interval is in-packing)."""
    formulas = [p for p in predictions if p["kind"] in ("empirical", "packing")]
    valid = [p for p in formulas if not p["flags"]]
    use = valid or formulas
    v = np.array([p["porosity"] for p in use])
    med = float(np.median(v))
    out: dict[str, Any] = {
        "median": med,
        "min": float(v.min()),
        "max": float(v.max()),
        "n_valid": len(valid),
        "n_formulas": len(formulas),
        "valid_methods": [p["method"] for p in valid],
        "recommended": med,
        "recommended_method": "formulas",
    }
    if valid:
        formula_basis = f"median of the {len(valid)} of {len(formulas)} formulas valid for this sample"
    else:
        formula_basis = (
            f"no formula is valid for this sample: median of all {len(formulas)}, use with caution"
        )
    out["basis"] = formula_basis
    sur = [p for p in predictions if p["kind"] == "surrogate"]
    out["surrogate"] = None
    if not sur:
        return out
    p = sur[0]
    in_domain = p.get("domain", "inside" if "training" not in p["flag_codes"] else "outside") == "inside"
    sample_level = p.get("model_kind") == "sample"
    dist = p.get("domain_distance")
    out["surrogate"] = {
        "method": p["method"],
        "model_kind": p.get("model_kind", "plane"),
        "porosity": p["porosity"],
        "lower": p["lower"],
        "upper": p["upper"],
        "level": p.get("level"),
        "in_domain": in_domain,
        "domain_distance": dist,
        "inside_formula_range": out["min"] <= p["porosity"] <= out["max"],
        "in_packing": "in-packing" in p["flag_codes"],
    }
    bad = sorted({"clipped", "physical"} & set(p["flag_codes"]))
    at = f" (distance {dist:.3g} to the nearest training GSD)" if dist is not None else ""
    if sample_level and in_domain and not bad:
        out["recommended"] = float(p["porosity"])
        out["recommended_method"] = "surrogate"
        out["basis"] = (
            f"the sample-level surrogate: the sample lies inside its training domain{at}; formulas: "
            f"{formula_basis} = {med:.3f}"
        )
    elif sample_level and not in_domain:
        out["basis"] = f"{formula_basis} (the surrogate is not used: outside its training domain{at})"
    elif sample_level:
        out["basis"] = f"{formula_basis} (the surrogate is not used: its value is flagged {', '.join(bad)})"
    else:
        out["basis"] = (
            f"{formula_basis} (a per-plane surrogate is shown, never recommended: in-packing skill)"
        )
    out["surrogate"]["recommended"] = out["recommended_method"] == "surrogate"
    return out


#: fraction names of the paper's two data classifications (the dataset contract, gravelbed.learn.datasets)
def parse_percentiles(text: str) -> dict[float, float]:
    """``"D10=1.2,D50=6,D90=20"`` → {10: 1.2, 50: 6.0, 90: 20.0} (p % finer: size in mm), the input of
    :meth:`GrainSizeSample.from_percentiles` (``gravelbed predict --percentiles``). A malformed item is a
    ValueError naming ``--percentiles`` and the expected form."""
    import re

    form = "give D<p>=<size in mm> pairs separated by commas, e.g. D10=1.2,D50=6,D90=20"
    out: dict[float, float] = {}
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ValueError(f"--percentiles {text!r}: {form}")
    for it in items:
        m = re.fullmatch(r"[Dd]\s*(\d+(?:\.\d+)?)\s*=\s*([^=]+)", it)
        if m is None:
            raise ValueError(f"--percentiles: {it!r} is not D<p>=<size>; {form}")
        p = float(m.group(1))
        try:
            d = float(m.group(2))
        except ValueError:
            raise ValueError(f"--percentiles: {it!r}: the size must be a number (mm); {form}") from None
        if not (0.0 < p < 100.0) or not (math.isfinite(d) and d > 0):
            raise ValueError(f"--percentiles: {it!r}: p must lie in (0, 100) and the size be > 0 mm")
        if p in out:
            raise ValueError(f"--percentiles: D{p:g} given twice")
        out[p] = d
    if len(out) < 2:
        raise ValueError(f"--percentiles {text!r}: at least two percentiles are needed; {form}")
    return out


def sample_results(
    samples: list[GrainSizeSample],
    model: str | os.PathLike | Any | None = SHIPPED,
    *,
    location: float | None = None,
    level: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
    n0: float = 0.36,
    cpm_K: float = predictors.CPM_K_POURED,
    frings_p_mm: float | tuple[float, ...] = predictors.FRINGS_P_READINGS_MM,
    temperature_c: float = 20.0,
) -> list[dict[str, Any]]:
    """The full record of every sample, for the writers, the JSON document and the report (the table a
    user wants is :func:`predict_samples`; :func:`result_tables` turns these records into all the tables).

    Per sample: {"name", "file", "source", "notes", "statistics", "predictions": [...], "summary",
    "conductivity"}; each prediction {"method", "kind", "porosity", "lower", "upper", "inputs", "flags",
    "flag_codes"}; ``frings_p_mm``: the reference size(s) of Frings' p, one row each (default both readings,
    ``predictors.FRINGS_P_READINGS_MM``); ``summary`` as :func:`summarise`; ``conductivity`` the rows of
    :func:`gravelbed.grains.conductivity.conductivity` at the recommended porosity (water at
    ``temperature_c``); ``statistics`` the sample's summary with the GRADISTAT statistics
    (:func:`gravelbed.grains.statistics.gradistat`). ``model``: :data:`SHIPPED` (default: the shipped
    sample-level model), None (the formulas alone), a path to a model JSON or a loaded
    :class:`gravelbed.learn.portable.PortableModel`. ``friction`` and ``protocol`` are inputs of a
    sample-level
    model (defaults 0.35, poured; :func:`gravelbed.learn.inputs.check_factors`), ``location`` of a per-plane
    model that takes one; ``level`` the interval's (default the model's)."""
    from ..grains.conductivity import conductivity
    from ..grains.statistics import gradistat

    if not samples:
        raise ValueError("no samples")
    if not (0.0 < n0 < 1.0):
        raise ValueError(f"n0 = {n0}: the monosized porosity must lie in (0, 1)")
    given = [o for o, v in (("--location", location), ("--level", level), ("--friction", friction),
                            ("--protocol", protocol)) if v is not None]  # fmt: skip
    if model is None and given:
        raise ValueError(
            f"{', '.join(given)}: option(s) of the surrogate, but no model is used (--no-model); leave "
            "them out, or drop --no-model"
        )
    if friction is not None or protocol is not None:
        from ..learn.inputs import check_factors

        check_factors(friction, protocol)  # a bad value is refused before any model is read
    sur: list[list[dict[str, Any]]] = [[] for _ in samples]
    m, name = resolve_model(model)
    if m is not None:
        if m.kind == "sample":
            if location is not None:
                raise ValueError(
                    f"--location: {name} is a sample-level model, it reads the whole grain size distribution "
                    "and takes no plane location (--location is for a per-plane model given with --model)"
                )
            rows = _sample_surrogate(m, samples, friction, protocol, level, name)
        else:
            if friction is not None or protocol is not None:
                raise ValueError(
                    f"--friction/--protocol: {name} is a per-plane model (class fractions and a plane "
                    "location); friction and protocol are inputs of a sample-level model (the shipped one)"
                )
            if "location" not in m.features and location is not None:
                raise ValueError("--location was given but this model does not take a location")
            rows = _surrogate(m, samples, location, level, name)
        for i, row in enumerate(rows):
            sur[i] = [row]
    results = []
    for s, srow in zip(samples, sur, strict=True):
        preds = _empirical(s, n0, cpm_K, frings_p_mm) + srow
        summ = summarise(preds)
        stats = s.summary()
        stats.update(gradistat(s))
        results.append(
            {
                "name": s.name,
                "file": s.file,
                "source": s.source,
                "notes": list(s.notes),
                "statistics": stats,
                "predictions": preds,
                "summary": summ,
                "conductivity": conductivity(s, summ["recommended"], temperature_c=temperature_c),
            }
        )
    return results


def read_and_predict(
    paths,
    *,
    layout: str = "auto",
    sheet: str | int | None = None,
    header_row: int | None = None,
    skip_rows: int | None = None,
    percentile_method: str = "lognormal",
    model=SHIPPED,
    location: float | None = None,
    level: float | None = None,
    friction: float | None = None,
    protocol: str | None = None,
    n0: float = 0.36,
    frings_p_mm: float | tuple[float, ...] = predictors.FRINGS_P_READINGS_MM,
    temperature_c: float = 20.0,
) -> tuple[list[GrainSizeSample], list[dict[str, Any]], list[str]]:
    """Read the sample files (globs expanded) and predict: (samples, records of :func:`sample_results`,
    the reader's notes as text). Everything is read and checked before anything is written."""
    from ..io.samples import read_many

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        smp = read_many(
            paths,
            layout,
            sheet=sheet,
            percentile_method=percentile_method,
            header_row=header_row,
            skip_rows=skip_rows,
        )
    notes = [str(w.message) for w in caught]
    res = sample_results(
        smp,
        model,
        location=location,
        level=level,
        friction=friction,
        protocol=protocol,
        n0=n0,
        frings_p_mm=frings_p_mm,
        temperature_c=temperature_c,
    )
    return smp, res, notes


def predict_samples(samples: list[GrainSizeSample], model=SHIPPED, **options) -> Any:
    """The porosity of ``samples`` by every method as a tidy DataFrame: one row per sample × method, with
    the columns of the CSV (``sample``, ``method``, ``kind``, ``porosity``, ``lower``/``upper``/``level``
    (the surrogate's interval), ``domain`` (inside | outside its training domain) and ``domain_distance``,
    ``D50_mm``, ``sigma_phi_moments``, ``sigma_phi_folk_ward``, ``inputs``, ``flags``, ``file``) plus
    ``valid`` (no flag), ``flag_codes`` and the sample's ``recommended`` value, its ``recommended_method``
    (surrogate | formulas) and ``basis``. ``model``: :data:`SHIPPED` (default, the shipped sample-level
    surrogate), None (formulas only), a path to a model JSON or a loaded
    :class:`gravelbed.learn.portable.PortableModel`; ``options``: friction, protocol, location,
    level, n0, cpm_K,
    frings_p_mm, temperature_c (as :func:`sample_results`, which gives the per-sample statistics, summary
    and conductivity as well).

    Parameters
    ----------
    samples : list of GrainSizeSample
        The samples (diameters in mm), at least one.
    model : str, os.PathLike, PortableModel or None
        :data:`SHIPPED`, a model JSON, a loaded model, or None for the formulas alone.
    **options
        ``friction`` (−), ``protocol``, ``location`` (m), ``level``, ``n0`` (monosized porosity, −),
        ``cpm_K``, ``frings_p_mm`` (mm), ``temperature_c`` (°C), as :func:`sample_results`.

    Returns
    -------
    pandas.DataFrame
        One row per sample × method; porosity, ``lower``, ``upper`` and ``recommended`` as void fractions
        (−), ``D50_mm`` in mm.

    Raises
    ------
    ValueError
        For a bad option (e.g. an option of the surrogate with ``model=None``, ``n0`` outside (0, 1)).
    gravelbed.learn.schema.ModelFileError
        If ``model`` is a path that is not a readable model file, or the shipped model is missing.
    gravelbed.learn.inputs.InputError
        If the surrogate refuses the samples' inputs (e.g. a ``protocol`` it does not know).
    """
    res = sample_results(list(samples), model, **options)
    df = result_tables(res)["porosity"]
    codes, valid, rec, how, basis = [], [], [], [], []
    for r in res:
        for p in r["predictions"]:
            codes.append(",".join(p["flag_codes"]))
            valid.append(not p["flags"])
            rec.append(r["summary"]["recommended"])
            how.append(r["summary"]["recommended_method"])
            basis.append(r["summary"]["basis"])
    return df.assign(valid=valid, flag_codes=codes, recommended=rec, recommended_method=how, basis=basis)


porosity_table = predict_samples
"""The same as :func:`predict_samples` (the name of the top-level ``gravelbed.porosity_table``)."""


def porosity_from_sieve(
    sizes_mm, retained, pan: float = 0.0, name: str = "sample", model=SHIPPED, **options
) -> Any:
    """Porosity by every method for one sieve analysis: apertures (mm) with the mass retained on each
    sieve and the pan mass (any mass unit); a DataFrame as :func:`predict_samples` (default: the formulas
    and the shipped surrogate; ``friction=``, ``protocol=`` its packing factors, ``model=None`` none).

    Parameters
    ----------
    sizes_mm : array_like
        Sieve apertures, mm.
    retained : array_like
        Mass retained on each sieve, any one unit.
    pan : float
        Mass in the pan, same unit.
    name : str
        The sample's name.
    model : str, os.PathLike, PortableModel or None
        As :func:`predict_samples`.
    **options
        ``friction`` (−), ``protocol``, ``location`` (m), ``level``, ``n0`` (monosized porosity, −),
        ``cpm_K``, ``frings_p_mm`` (mm), ``temperature_c`` (°C), as :func:`sample_results`.

    Returns
    -------
    pandas.DataFrame
        As :func:`predict_samples`.

    Raises
    ------
    ValueError
        For a sieve table :meth:`GrainSizeSample.from_sieve` refuses, or as :func:`predict_samples`.
    gravelbed.learn.schema.ModelFileError, gravelbed.learn.inputs.InputError
        As :func:`predict_samples`.
    """
    s = GrainSizeSample.from_sieve(sizes_mm, retained, pan=pan, name=name)
    return predict_samples([s], model, **options)


def porosity_from_percentiles(
    percentiles, name: str = "sample", model=SHIPPED, method: str = "lognormal", **options
) -> Any:
    """Porosity by every method for a sample given as percentiles {p: D_p mm} (or the text
    ``"D10=1.2,D50=6,D90=20"``, :func:`parse_percentiles`): a log-normal through the given D50
    (``method="interpolate"``: the points of the curve; :meth:`GrainSizeSample.from_percentiles`); a
    DataFrame as :func:`predict_samples` (default: the formulas and the shipped surrogate).

    Parameters
    ----------
    percentiles : mapping of float to float, or str
        {p: D_p} with p in (0, 100) (% finer) and D_p in mm, at least two; or ``"D16=2.1,D50=6.3"``.
    name : str
        The sample's name.
    model : str, os.PathLike, PortableModel or None
        As :func:`predict_samples`.
    method : {"lognormal", "interpolate"}
        How the percentiles become a curve (:meth:`GrainSizeSample.from_percentiles`).
    **options
        ``friction`` (−), ``protocol``, ``location`` (m), ``level``, ``n0`` (monosized porosity, −),
        ``cpm_K``, ``frings_p_mm`` (mm), ``temperature_c`` (°C), as :func:`sample_results`.

    Returns
    -------
    pandas.DataFrame
        As :func:`predict_samples`.

    Raises
    ------
    ValueError
        For malformed percentile text (naming ``--percentiles``), percentiles
        :meth:`GrainSizeSample.from_percentiles` refuses, or as :func:`predict_samples`.
    gravelbed.learn.schema.ModelFileError, gravelbed.learn.inputs.InputError
        As :func:`predict_samples`.
    """
    if isinstance(percentiles, str):
        percentiles = parse_percentiles(percentiles)
    s = GrainSizeSample.from_percentiles(percentiles, name=name, method=method)
    return predict_samples([s], model, **options)


def porosity_from_files(*paths, model=SHIPPED, layout: str = "auto", sheet=None, **options) -> Any:
    """Porosity by every method for every sample in CSV/XLSX files (globs allowed; see
    :mod:`gravelbed.io.samples`); a DataFrame as :func:`predict_samples` (default: the formulas and the
    shipped surrogate), with the ``file`` column.

    Parameters
    ----------
    *paths : str or os.PathLike
        Files or glob patterns.
    model : str, os.PathLike, PortableModel or None
        As :func:`predict_samples`.
    layout : str
        As :func:`gravelbed.io.samples.read_samples`.
    sheet : str or int, optional
        As :func:`gravelbed.io.samples.read_samples`.
    **options
        ``header_row``, ``skip_rows``, ``percentile_method`` go to the reader
        (:func:`gravelbed.io.samples.read_many`), the others to :func:`predict_samples`.

    Returns
    -------
    pandas.DataFrame
        As :func:`predict_samples`.

    Raises
    ------
    OSError, ValueError
        As :func:`gravelbed.io.samples.read_many` (a missing file, a table that fits no layout, ...) and
        :func:`predict_samples`.
    gravelbed.learn.schema.ModelFileError, gravelbed.learn.inputs.InputError
        As :func:`predict_samples`.
    """
    from ..io.samples import read_many

    read_keys = ("header_row", "skip_rows", "percentile_method")
    read = {k: options.pop(k) for k in read_keys if k in options}
    smp = read_many(paths, layout, sheet=sheet, **read)
    return predict_samples(smp, model, **options)
