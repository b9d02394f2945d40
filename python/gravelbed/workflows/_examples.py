"""The repository's ``examples/`` folder, found from the package root rather than from the calling file's
depth (``Path(__file__).parents[2]`` pointed elsewhere once reproduce and validation moved into
``workflows/``). Private: io/ is to get a public helper for this (issue 14); until then this is its home."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]  # python/gravelbed


def examples_dir() -> Path:
    """``examples/`` of the source checkout holding this package (``<repo>/python/gravelbed`` →
    ``<repo>/examples``), else ``./examples`` (an installed package ships no examples)."""
    here = _PACKAGE.parents[1] / "examples"
    return here if here.is_dir() else Path("examples")
