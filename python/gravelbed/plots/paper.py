"""The paper's figures drawn from a run's files (Bui et al. 2019, Water 11(7) 1461), and the infiltration
profile figure.

* :func:`fine_fraction_figure` - Fig. 9 analogue: fines (grains finer than 2 mm, by their own diameter) as
  a share of the solid against depth, planes (area) and slabs (volume), one panel per regime;
* :func:`fnn_figure` - Figs 11/12 analogues: per regime, DEM and FNN porosity along the axis, then one
  test-set parity panel per dataset;
* :func:`infiltration_profiles_figure` - fine fraction and porosity against depth of infiltrated beds with
  each bed's verdict (``gravelbed infiltration-profile --plot``).

Every figure is written by :func:`gravelbed.plots.save.save_figure` (atomic, the figure closed).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from .save import save_figure  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from ..analysis.infiltration import InfiltrationProfile

__all__ = ["fine_fraction_figure", "fnn_figure", "infiltration_profiles_figure"]


def fine_fraction_figure(
    prof: dict[str, pd.DataFrame],
    slabs: dict[str, pd.DataFrame],
    path: str | os.PathLike,
    regimes: Sequence[str] = ("bridging", "percolation"),
) -> None:
    """Fig. 9: fines (grains finer than 2 mm, by their own diameter) as a share of the solid, along depth.

    ``prof``: regime -> z-plane profile (column ``fine_sphere``, ``location`` in m, the bed geometry in
    ``attrs["gravelbed"]["geometry"]``); ``slabs``: regime -> slab profile (``fine``, ``location``); one
    panel per regime, depth below the bed surface in m."""
    fig, grid = plt.subplots(1, len(regimes), figsize=(7.5, 4.5), sharey=False, squeeze=False)
    axs = grid[0]
    for ax, regime, tag in zip(axs, regimes, "abcdefghijklmnopqrstuvwxyz", strict=False):
        df, sl = prof[regime], slabs[regime]
        zs = df.attrs["gravelbed"]["geometry"]["z_surface"]
        ax.plot(df["fine_sphere"], zs - df["location"], "-", color="#8b008b", lw=0.8, label="planes (area)")
        ax.plot(sl["fine"], zs - sl["location"], "o-", color="#1f77b4", ms=4, lw=1.0, label="slabs (volume)")
        ax.invert_yaxis()
        ax.set_xlabel("fine fraction (d < 2 mm)")
        ax.set_title(f"({tag}) {regime}", fontsize=10)
        ax.grid(alpha=0.3)
    axs[0].set_ylabel("depth below the bed surface (m)")
    axs[0].legend(fontsize=8)
    fig.suptitle("Fig. 9 analogue: fine fraction against depth", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)


def fnn_figure(
    preds: dict[int, pd.DataFrame],
    pairs: Sequence[tuple[str, Sequence[int]]],
    axis: str,
    title: str,
    path: str | os.PathLike,
) -> None:
    """Figs 11/12: per regime, DEM and FNN porosity along the axis, then one test-set scatter per dataset.

    ``preds``: dataset number -> predictions (``location`` in m, ``porosity`` of the DEM, ``predicted``,
    ``split``); ``pairs``: one row per regime, ``(regime, (dataset, dataset))``; ``axis``: ``"z"`` (porosity
    on the horizontal axis, like Fig. 11) or ``"x"`` (Fig. 12)."""
    from ..analysis.metrics import scores

    fig = plt.figure(figsize=(12, 7.5))
    grid = fig.add_gridspec(2, 4)
    colors = {0: "#1f77b4", 1: "#d62728"}
    tags = iter("abcdefgh")
    for row, (regime, numbers) in enumerate(pairs):
        ax = fig.add_subplot(grid[row, :2])
        dem = preds[numbers[0]].sort_values("location")
        if axis == "z":
            ax.plot(dem["porosity"], dem["location"], ":", color="#8b008b", lw=1.4, label="DEM")
        else:
            ax.plot(dem["location"], dem["porosity"], "-.", color="#8b008b", lw=1.2, label="DEM")
        for k, n in enumerate(numbers):
            p = preds[n].sort_values("location")
            xy = (p["predicted"], p["location"]) if axis == "z" else (p["location"], p["predicted"])
            ax.plot(*xy, "-", color=colors[k], lw=0.9, label=f"FNN Dataset-{n}")
        if axis == "z":
            ax.set_xlabel("porosity")
            ax.set_ylabel("z (m)")
        else:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("porosity")
        ax.set_title(f"({next(tags)}) {regime}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        for k, n in enumerate(numbers):
            a = fig.add_subplot(grid[row, 2 + k])
            te = preds[n][preds[n]["split"] == "test"]
            s = scores(te["predicted"], te["porosity"])
            lo = float(min(te["porosity"].min(), te["predicted"].min()))
            hi = float(max(te["porosity"].max(), te["predicted"].max()))
            a.plot([lo, hi], [lo, hi], "k-", lw=0.8)
            a.plot(te["porosity"], te["predicted"], "o", ms=3, alpha=0.6, color=colors[k])
            a.set_aspect("equal", adjustable="datalim")
            a.grid(alpha=0.3)
            a.set_title(f"({next(tags)}) Dataset-{n} test: R {s['R']:.3f}, RMSE {s['RMSE']:.4f}", fontsize=8)
            a.set_xlabel("porosity (DEM)")
            a.set_ylabel("porosity (FNN)")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    save_figure(fig, path, dpi=130)


def infiltration_profiles_figure(results: dict[str, InfiltrationProfile], path: str | os.PathLike) -> None:
    """Fine fraction and porosity vs depth below the gravel surface (mm) of one or more beds (label ->
    :class:`gravelbed.analysis.infiltration.InfiltrationProfile`), with each bed's verdict in the legend and
    its top and bottom gravel layers dotted; .png/.pdf/.svg by suffix, written atomically at 130 dpi."""
    fig, ax = plt.subplots(1, 2, figsize=(7.2, 4.4), sharey=True)
    for label, res in results.items():
        p = res.profile
        text = f"{label}: {res.verdict} (I = {res.clogging_index:+.2f})"
        (line,) = ax[0].plot(p["fine"], p["depth"] * 1e3, "o-", ms=4, label=text)
        ax[1].plot(p["porosity"], p["depth"] * 1e3, "s-", ms=4, color=line.get_color())
        for z in (res.layer, res.z_surface - res.z_floor - res.layer):
            ax[0].axhline(z * 1e3, color=line.get_color(), lw=0.7, ls=":")
    ax[0].set_xlabel("fine fraction of the solid (volume)")
    ax[0].set_ylabel("depth below the gravel surface (mm)")
    ax[1].set_xlabel("porosity")
    ax[0].invert_yaxis()
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("fine-fraction profiles (dotted: top and bottom gravel layers)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07 + 0.035 * len(results), 1, 1))
    fig.legend(*ax[0].get_legend_handles_labels(), loc="lower center", fontsize=8, frameon=False)
    # the legend sits below the panels, inside the figure: keep the figure size (no tight crop)
    save_figure(fig, path, dpi=130, bbox_inches=None)
