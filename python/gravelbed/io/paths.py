"""Folders the package finds relative to itself, computed in one place so that moving a module never
changes what ``Path(__file__).parents[k]`` means."""

from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE_DIR", "examples_dir"]

#: the installed ``gravelbed`` package folder (``python/gravelbed`` in a source checkout)
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def examples_dir() -> Path:
    """The repository's ``examples/`` folder when running from a source checkout (``python/gravelbed`` →
    ``../../examples``), else ``./examples`` (an installed package ships no examples)."""
    here = PACKAGE_DIR.parent.parent / "examples"
    return here if here.is_dir() else Path("examples")
