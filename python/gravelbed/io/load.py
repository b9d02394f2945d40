"""Loading a packing from a file, whatever wrote it: a gravelbed HDF5 snapshot or a LAMMPS/LIGGGHTS
``dump custom`` file (``*.dump``, ``*.lammpstrj``, ``dump.*``), optionally put into another container (for
a dump, whose box bounds are otherwise taken as the container)."""

from __future__ import annotations

import os
from pathlib import Path

from ..snapshot import Container, Snapshot, SnapshotError
from .dump import read_lammps_dump

__all__ = ["is_dump", "load_snapshot"]


def is_dump(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a LAMMPS/LIGGGHTS dump by its name (``.dump``, ``.lammpstrj``, ``dump*``)."""
    name = Path(path).name.lower()
    return name.endswith((".dump", ".lammpstrj")) or name.startswith("dump")


def load_snapshot(
    path: str | os.PathLike, container: Container | None = None, container_label: str | None = None
) -> Snapshot:
    """Load a snapshot: HDF5 through :meth:`Snapshot.load`, or a dump through :func:`read_lammps_dump`.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    container : Container, optional
        Replaces the file's container (a dump's box bounds otherwise); the grains are checked against it.
    container_label : str, optional
        Where ``container`` came from (e.g. a scenario file), named in the error if the grains do not fit.

    Raises
    ------
    SnapshotError
        The file does not exist, is not a snapshot or dump, or its grains do not fit ``container``.
    """
    p = Path(path)
    if not p.exists():
        raise SnapshotError(f"snapshot: {p} does not exist")
    if is_dump(p):
        return read_lammps_dump(p, container=container)
    snap = Snapshot.load(p)
    if container is not None:
        snap.container = container
        snap.check(f"{p} in the container of {container_label or 'the caller'}")
    return snap
