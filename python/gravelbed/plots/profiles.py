"""Figures (matplotlib, Agg backend): profiles, grain-size curves, parity plots.

* :func:`plot_profile` - porosity and/or fine fraction against depth (z-planes: quantity on the horizontal
  axis, height on the vertical, like the paper's Figures 9 and 11a/d) or against x (Figure 12a/b).
* :func:`plot_gsd_curves` - cumulative grain-size curves (percent finer by area) at chosen planes (Figure
  10a/d).
* :func:`plot_classify_by` - the two classifications (sphere vs section) side by side on one packing.
* :func:`plot_parity` - predicted against reference porosity (Figures 11b/c/e/f, 12c-f).

Every ``save`` goes through :func:`save_figure`: the suffix picks the format (.png, .pdf, .svg);
``pdf=True`` with a .png path writes the PDF alongside.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..grains.classes import PAPER_CLASS_EDGES_MM  # noqa: E402
from .save import save_figure  # noqa: E402

__all__ = [
    "plot_profile",
    "plot_gsd_curves",
    "plot_classify_by",
    "classify_by_docs_figure",
]

_COLORS = ["#8b008b", "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#17becf"]
_STYLES = ["-", "--", "-.", ":", (0, (5, 1, 1, 1)), (0, (1, 1))]  # tell profiles apart in grey print too
_MM = 1000.0  # lengths are drawn in mm: beds of this size are centimetres deep
_FONT = {
    "font.size": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
}
plt.rcParams.update(_FONT)  # legible at print size (a 3-inch panel)


def _meta(df: pd.DataFrame) -> dict:
    return df.attrs.get("gravelbed", {}) if hasattr(df, "attrs") else {}


def _fine_column(df: pd.DataFrame, classify_by: str | None) -> str | None:
    if "fine" in df.columns and classify_by is None:
        return "fine"
    cands = [f"fine_{classify_by}"] if classify_by else ["fine_sphere", "fine_section", "fine"]
    return next((c for c in cands if c in df.columns), None)


def plot_profile(
    profiles: pd.DataFrame | Sequence[tuple[str, pd.DataFrame]],
    quantities: Sequence[str] = ("porosity", "fine"),
    classify_by: str | None = None,
    ax=None,
    title: str | None = None,
    depth: bool = False,
):
    """Porosity / fine-fraction profile(s). ``profiles``: one profile or [(label, profile), ...] of one axis.

    z-profiles are drawn with height (or depth below the surface, ``depth=True``) on the vertical axis,
    x-profiles with x on the horizontal axis. Returns the figure.
    """
    if isinstance(profiles, pd.DataFrame):
        profiles = [("", profiles)]
    profiles = list(profiles)
    if not profiles:
        raise ValueError("profiles: need at least one profile")
    axes_ = {str(df["axis"].iloc[0]) if "axis" in df.columns and len(df) else "z" for _, df in profiles}
    if len(axes_) != 1:
        raise ValueError(f"profiles: mix axes {sorted(axes_)}; plot one axis at a time")
    axis = axes_.pop()
    qs = [q for q in quantities if q in ("porosity", "fine")]
    if not qs:
        raise ValueError(f"quantities: {quantities!r} (allowed: 'porosity', 'fine')")
    if ax is None:
        n = len(qs)
        size = (3.2 * n, 4.5) if axis == "z" else (7.0, 2.6 * n)
        fig, axs = (
            plt.subplots(1, n, figsize=size, sharey=True)
            if axis == "z"
            else plt.subplots(n, 1, figsize=size, sharex=True)
        )
        axs = np.atleast_1d(axs)
    else:
        axs = np.atleast_1d(ax)
        fig = axs[0].figure
    for k, (label, df) in enumerate(profiles):
        color = _COLORS[k % len(_COLORS)]
        style = _STYLES[k % len(_STYLES)]
        loc = df["location"].to_numpy() * _MM
        if axis == "z" and depth:
            zs = _meta(df).get("geometry", {}).get("z_surface", float(np.nanmax(df["location"])))
            loc = zs * _MM - loc
        for a, q in zip(axs, qs, strict=False):
            col = "porosity" if q == "porosity" else _fine_column(df, classify_by)
            if col is None or col not in df.columns:
                continue
            v = df[col].to_numpy()
            if axis == "z":
                a.plot(v, loc, linestyle=style, color=color, lw=1.2, label=label or None)
            else:
                a.plot(loc, v, linestyle=style, color=color, lw=1.2, label=label or None)
    names = {"porosity": "porosity", "fine": "fine fraction"}
    for a, q in zip(axs, qs, strict=False):
        if axis == "z":
            a.set_xlabel(names[q])
            a.grid(alpha=0.3)
            a.set_xlim(left=0.0)  # fractions: no negative axis, even for a zero fine fraction
            if a.get_xlim()[1] <= 0.0:
                a.set_xlim(0.0, 1.0)
        else:
            a.set_ylabel(names[q])
            a.grid(alpha=0.3)
            a.set_ylim(bottom=0.0)
            if a.get_ylim()[1] <= 0.0:
                a.set_ylim(0.0, 1.0)
    if axis == "z":
        axs[0].set_ylabel("depth below surface (mm)" if depth else "z (mm)")
        if depth:
            axs[0].invert_yaxis()
    else:
        axs[-1].set_xlabel(f"{axis} (mm)")
    if any(label for label, _ in profiles):
        axs[0].legend(handlelength=3.0)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_gsd_curves(
    prof: pd.DataFrame,
    planes: Sequence[int] | None = None,
    n_curves: int = 10,
    classify_by: str | None = None,
    ax=None,
    title: str | None = None,
):
    """Cumulative grain-size curves (percent finer by solid area) at chosen planes (indices), default 10
    evenly spaced ones. Sizes are the class edges of the profile; the open top class is drawn at twice the
    last edge."""
    meta = _meta(prof)
    edges = meta.get("class_edges_mm")
    mcb = meta.get("classify_by") or ["sphere"]
    cb = classify_by or (mcb if isinstance(mcb, str) else mcb[0])
    suffix = f"_{cb}"
    cols = sorted(
        (
            c
            for c in prof.columns
            if c.startswith("f") and c.endswith(suffix) and c[1 : -len(suffix)].isdigit()
        ),
        key=lambda c: int(c[1 : -len(suffix)]),
    )
    if not cols:  # a classification-1 dataset: f1..f9
        cols = sorted((c for c in prof.columns if c[0] == "f" and c[1:].isdigit()), key=lambda c: int(c[1:]))
    if not cols and {"fine", "coarse"} <= set(prof.columns):  # a classification-2 dataset
        cols, edges = ["fine", "coarse"], [2.0]
    if not cols:
        raise ValueError("profile: has no fraction columns (f1_<classify_by>.., f1..f9 or fine/coarse)")
    if edges is None or len(edges) != len(cols) - 1:
        edges = list(PAPER_CLASS_EDGES_MM)[: len(cols) - 1]
    if planes is None:
        planes = np.linspace(0, len(prof) - 1, min(n_curves, len(prof))).round().astype(int)
    planes = list(planes)
    bad = [p for p in planes if not 0 <= p < len(prof)]
    if bad:
        raise ValueError(f"planes: {bad} outside 0..{len(prof) - 1}")
    sizes = np.array([*edges, 2 * edges[-1]], dtype=float)  # upper edge of each class
    if ax is None:
        fig, ax = plt.subplots(figsize=(5.5, 4.0))
    else:
        fig = ax.figure
    cmap = plt.get_cmap("viridis")
    for k, p in enumerate(planes):
        f = prof[cols].iloc[p].to_numpy(dtype=float)
        cum = 100 * np.cumsum(np.nan_to_num(f))
        loc = prof["location"].iloc[p]
        ax.semilogx(
            sizes,
            cum,
            "o-",
            ms=3,
            lw=1,
            color=cmap(k / max(len(planes) - 1, 1)),
            label=f"plane {p} ({loc * _MM:.1f} mm)",
        )
    ax.set_xlabel("grain size d (mm)")
    ax.set_ylabel("percent finer (by area, %)")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3, which="both")
    ax.legend(ncol=2)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def plot_classify_by(
    snapshot,
    planes: int = 200,
    class_edges_mm: Sequence[float] = PAPER_CLASS_EDGES_MM,
    fines_mm: float = 2.0,
    title: str | None = None,
):
    """``classify_by="sphere"`` vs ``"section"`` on one packing (the figure of docs/sections.md).

    Left: class area fractions pooled over all z-planes, both ways. Right: fine fraction (d < fines_mm)
    against z, both ways. Returns the figure.
    """
    from ..analysis import sections

    prof = sections.profile(
        snapshot, "z", planes=planes, classify_by="both", class_edges_mm=class_edges_mm, fines_mm=fines_mm
    )
    edges = list(class_edges_mm)
    m = len(edges) + 1
    labels = [f"<{edges[0]:g}"] + [f"{a:g}-{b:g}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    labels.append(f">={edges[-1]:g}")
    As = prof["A_s"].to_numpy()
    pooled = {}
    for cb in ("sphere", "section"):
        f = prof[[f"f{j}_{cb}" for j in range(1, m + 1)]].to_numpy()
        pooled[cb] = np.nansum(f * As[:, None], axis=0) / np.nansum(As)
    z = prof["location"].to_numpy()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9.0, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    x = np.arange(m)
    a1.bar(x - 0.2, 100 * pooled["sphere"], 0.4, color=_COLORS[0], label="sphere (grain diameter D_i)")
    a1.bar(x + 0.2, 100 * pooled["section"], 0.4, color=_COLORS[2], label="section (circle diameter D_ik)")
    a1.set_xticks(x, labels, rotation=45)
    a1.set_xlabel("class (mm)")
    a1.set_ylabel("share of the cut solid area (%)")
    a1.legend()
    a1.grid(alpha=0.3, axis="y")
    a2.plot(prof["fine_sphere"], z * _MM, "-", color=_COLORS[0], lw=1.2, label="sphere")
    a2.plot(prof["fine_section"], z * _MM, "--", color=_COLORS[2], lw=1.2, label="section")
    a2.set_xlabel(f"fine fraction (d < {fines_mm:g} mm), by area")
    a2.set_ylabel("z (mm)")
    a2.set_xlim(left=0.0)
    a2.legend()
    a2.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def classify_by_docs_figure(out="docs/figures/classify_by.png", seed: int = 0) -> list[Path]:
    """Regenerate the figure of docs/sections.md: a synthetic binary RSA packing (6 mm + 1.5 mm grains)."""
    from ..analysis import synthetic

    box = ((0, 0, 0), (0.04, 0.04, 0.03))
    snap = synthetic.binary_packing(0.006, 0.0015, n_coarse=150, n_fine=1500, box=box, seed=seed)
    title = "binary RSA packing: 6 mm and 1.5 mm spheres, 300 z-planes"
    fig = plot_classify_by(snap, planes=300, title=title)
    return save_figure(fig, out)


def plot_campaign_skill(table: pd.DataFrame, held_out: dict, title: str | None = None, held: str = "GSD"):
    """Three panels of a campaign and the sample-level surrogate's held-out predictions: porosity against
    σg of the log-normal beds (by protocol), against the fines fraction of the bimodal mixtures (coloured
    by size ratio d/D), and predicted (``held`` held out) against DEM porosity with interval, per family."""
    from ..learn.campaign_data import row_families

    fig, axs = plt.subplots(1, 3, figsize=(13.5, 4.4))
    ok = table
    kind = row_families(ok)  # a named family counts with its kind
    ln = ok[kind == "lognormal"]
    for prot, mk in (("poured", "o"), ("vibrated", "s")):
        s = ln[ln["protocol"] == prot]
        axs[0].plot(s["sigma_g"], s["porosity"], mk, ms=4, alpha=0.7, label=prot)
    axs[0].set_xlabel("σg of the packed grains (–)")
    axs[0].set_ylabel("bulk interior porosity (–)")
    axs[0].set_title("log-normal beds")
    axs[0].grid(alpha=0.3)
    axs[0].legend()
    bi = ok[kind == "bimodal"]
    if len(bi):
        sc = axs[1].scatter(bi["param_fines_fraction"], bi["porosity"], c=bi["param_size_ratio"], s=16,
                            cmap="viridis")  # fmt: skip
        fig.colorbar(sc, ax=axs[1], label="size ratio d/D (–)", pad=0.02)
    axs[1].set_xlabel("fines mass fraction of the design (–)")
    axs[1].set_ylabel("bulk interior porosity (–)")
    axs[1].set_title("bimodal gravel–sand mixtures")
    axs[1].grid(alpha=0.3)
    rows = np.asarray(held_out["rows"])
    y = ok["porosity"].to_numpy(dtype=float)[rows]
    p = np.asarray(held_out["pred"], float)
    lo, hi = np.asarray(held_out["lower"], float), np.asarray(held_out["upper"], float)
    fam = kind[rows]
    for i, f in enumerate(sorted(set(fam))):
        m = fam == f
        axs[2].errorbar(y[m], p[m], yerr=[p[m] - lo[m], hi[m] - p[m]], fmt="o", ms=3, lw=0.5, alpha=0.6,
                        color=_COLORS[i % len(_COLORS)], label=f)  # fmt: skip
    a, b = float(min(y.min(), p.min())), float(max(y.max(), p.max()))
    axs[2].plot([a, b], [a, b], "k-", lw=0.8)
    axs[2].set_xlabel("DEM porosity (–)")
    axs[2].set_ylabel(f"surrogate, {held} held out (–)")
    axs[2].set_ylim(a - 0.03, b + 0.03)  # intervals widened far outside the domain run off the panel
    axs[2].set_title("held-out predictions with their interval")
    axs[2].grid(alpha=0.3)
    axs[2].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# -------------------------------------------------------------------------------- CLI


def read_table(path: Path) -> pd.DataFrame:
    """A profile or dataset table (.parquet or .csv) for the figures; ValueError naming the file if not."""
    from ..io.tables import PROFILE_SUFFIXES, read_profile

    if not path.exists():
        raise ValueError(f"profile: {path} does not exist")
    if path.suffix.lower() not in PROFILE_SUFFIXES:
        raise ValueError(f"profile: {path.name!r} must be a .parquet or .csv profile/dataset")
    try:
        df = read_profile(path)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        # a binary or garbled file renamed .csv: the codec's message alone did not say which file
        raise ValueError(f"profile: {path}: not a readable table ({type(e).__name__}: {e})") from None
    for c in ("location", "porosity"):  # a table without them drew an empty figure, or a bare KeyError
        if c not in df.columns:
            raise ValueError(f"profile: {path}: column {c!r} is missing (profiles and datasets have it)")
    return df
