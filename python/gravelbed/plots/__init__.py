"""Figures (matplotlib, Agg backend), one module per kind; names load on first use, so that importing
:mod:`gravelbed.plots.save` alone (the saver every writer uses) sets no plotting style.

* :mod:`.save`: :func:`save_figure`, the one saver (atomic, the figure closed);
* :mod:`.profiles`: porosity / fine-fraction profiles (Figures 9, 11a/d, 12a/b), grain-size curves (Figure
  10), the two classifications side by side, the campaign-skill panels, :func:`read_table`;
* :mod:`.parity`: every parity plot (one panel, one panel per method, points on an axes).
"""

from typing import Any

_LAZY = {
    "save_figure": "save",
    "FIGURE_SUFFIXES": "save",
    "plot_profile": "profiles",
    "plot_gsd_curves": "profiles",
    "plot_classify_by": "profiles",
    "classify_by_docs_figure": "profiles",
    "plot_campaign_skill": "profiles",
    "read_table": "profiles",
    "plot_parity": "parity",
    "parity_plot": "parity",
    "parity_axes": "parity",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
