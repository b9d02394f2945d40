"""Parity plots, predicted (or simulated) against reference porosity with the 1:1 line: one home for the
three kinds the package draws: one panel (:func:`plot_parity`, Figures 11b/c/e/f and 12c-f), one panel per
method (:func:`parity_plot`, the baselines) and points on a given axes (:func:`parity_axes`, the validation
cases)."""

from __future__ import annotations

import math
import os

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.metrics import scores  # noqa: E402

__all__ = ["plot_parity", "parity_plot", "parity_axes"]

_COLOR = "#1f77b4"


def plot_parity(y_true, y_pred, ax=None, label: str | None = None, title: str | None = None):
    """Predicted against reference porosity with the 1:1 line."""
    y_true = np.asarray(y_true, float)
    y_pred = np.asarray(y_pred, float)
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.2, 4.2))
    else:
        fig = ax.figure
    ax.plot(y_true, y_pred, "o", ms=3, alpha=0.6, color=_COLOR, label=label)
    lo = float(np.nanmin([y_true.min(), y_pred.min()]))
    hi = float(np.nanmax([y_true.max(), y_pred.max()]))
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
    ax.set_xlabel("porosity (reference)")
    ax.set_ylabel("porosity (predicted)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    if label:
        ax.legend()
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def parity_plot(preds: dict[str, np.ndarray], measured: np.ndarray, path: str | os.PathLike, title: str = ""):
    """Grid of predicted-vs-measured scatter plots, one panel per method (R and RMSE in its title), with the
    1:1 line; written to ``path`` (PNG, 120 dpi)."""
    k = len(preds)
    cols = min(4, k)
    rows = math.ceil(k / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    allv = np.concatenate([measured, *[np.clip(p, 0, 1) for p in preds.values()]])
    lo, hi = float(np.min(allv)), float(np.max(allv))
    pad = 0.05 * (hi - lo or 1.0)
    lim = (lo - pad, hi + pad)
    for ax, (method, p) in zip(axes.flat, preds.items(), strict=False):
        s = scores(p, measured)
        ax.plot(lim, lim, color="0.5", lw=0.8)
        ax.scatter(measured, p, s=6, alpha=0.6)
        ax.set_xlim(lim)
        ax.set_ylim(lim)
        ax.set_aspect("equal")
        r = s["R"]
        r_txt = f"R {r:.3f}" if r is not None and np.isfinite(r) else "R undefined (constant)"
        ax.set_title(f"{method}\n{r_txt}  RMSE {s['RMSE']:.4f}", fontsize=9)
        ax.tick_params(labelsize=8)
    for ax in list(axes.flat)[k:]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("predicted porosity", fontsize=9)
    for ax in axes[-1, :]:
        ax.set_xlabel("dataset porosity (DEM)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    from ..io.atomic import atomic_write

    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    finally:
        plt.close(fig)


def parity_axes(ax, simulated, measured, label: str) -> None:
    """Simulated (vertical) against measured (horizontal) points on ``ax``, square limits 0.03 beyond the
    data, the 1:1 line and a legend."""
    x, y = np.asarray(simulated, float), np.asarray(measured, float)
    lo = float(min(x.min(), y.min())) - 0.03
    hi = float(max(x.max(), y.max())) + 0.03
    ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, label="1:1")
    ax.plot(y, x, "o", color="#8b008b", label=label)
    ax.set_xlabel("measured")
    ax.set_ylabel("simulated (gravelbed)")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
