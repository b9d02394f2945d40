"""Folders the package finds relative to itself, computed in one place so that moving a module never
changes what ``Path(__file__).parents[k]`` means; and the one tidying of a user's output path
(:func:`output_path`)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PACKAGE_DIR", "examples_dir", "output_path"]

#: the installed ``gravelbed`` package folder (``python/gravelbed`` in a source checkout)
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def examples_dir() -> Path:
    """The repository's ``examples/`` folder when running from a source checkout (``python/gravelbed`` →
    ``../../examples``), else ``./examples`` (an installed package ships no examples)."""
    here = PACKAGE_DIR.parent.parent / "examples"
    return here if here.is_dir() else Path("examples")


def output_path(path: str | os.PathLike) -> Path:
    """``path`` with each ``..`` that follows a folder which does not exist taken out together with that
    folder: ``sub/../pack2`` is ``pack2`` when there is no ``sub``. Making ``sub/../pack2`` as it is
    (``mkdir -p``) also makes the folder ``sub``, which nothing needs and which stays behind. A ``..`` after
    a folder that exists is kept: that folder may be a symbolic link, whose ``..`` is not the folder before
    it in the text (a folder that does not exist cannot be a link). Everything else is left as written
    (relative stays relative, so messages show the user's own spelling)."""
    p = Path(path)
    if ".." not in p.parts:
        return p
    parts: list[str] = []
    for part in p.parts:
        if part == ".." and parts and parts[-1] != ".." and not os.path.lexists(Path(*parts)):
            parts.pop()
        else:
            parts.append(part)
    return Path(*parts) if parts else Path(".")
