"""Packing engines. Each backend module exposes one function::

    run(scenario, outdir, resume=False, progress=None) -> Snapshot

``native`` is gravelbed's own Rust engine; ``liggghts`` and ``lammps`` run the same scenario on the peers.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["ENGINES", "EngineUnavailable", "get_engine"]

ENGINES = ("native", "liggghts", "lammps")


class EngineUnavailable(RuntimeError):
    """The requested backend is unknown or cannot be imported."""


def get_engine(name: str) -> ModuleType:
    """The backend module for ``name`` (one of :data:`ENGINES`).

    Parameters
    ----------
    name : str
        ``"native"`` (gravelbed's Rust engine), ``"liggghts"`` or ``"lammps"``.

    Returns
    -------
    module
        The backend module; its ``run(scenario, outdir, resume=False, progress=None)`` returns a
        :class:`gravelbed.snapshot.Snapshot` (SI units: m, kg, s).

    Raises
    ------
    EngineUnavailable
        If ``name`` is not one of :data:`ENGINES`, its module (or the compiled ``gravelbed._dem`` it needs)
        is not installed, or the module has no ``run``.
    """
    if name not in ENGINES:
        raise EngineUnavailable(f"engine {name!r}: must be one of {', '.join(ENGINES)}")
    try:
        mod = importlib.import_module(f"gravelbed.engines.{name}")
    except ModuleNotFoundError as e:
        if e.name in (f"gravelbed.engines.{name}", "gravelbed._dem"):
            what = (
                "the Rust extension gravelbed._dem is not built (run `pip install -e .`)"
                if e.name == "gravelbed._dem"
                else f"module gravelbed.engines.{name} is not installed in this version"
            )
            raise EngineUnavailable(f"engine {name!r} is not available: {what}") from None
        raise
    if not hasattr(mod, "run"):
        raise EngineUnavailable(f"engine {name!r}: gravelbed.engines.{name} has no run() function")
    return mod
