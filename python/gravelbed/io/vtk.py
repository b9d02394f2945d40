"""Legacy VTK (ASCII) POLYDATA of one snapshot, which ParaView opens: one vertex per grain, point arrays
``radius``, ``id``, ``type`` (material index + 1, as in a dump) and ``velocity``. In ParaView use the
*Glyph* filter, glyph type *Sphere*, scale array ``radius`` (scale factor 2, since the sphere source has
radius 0.5). The time series of a run (VTK XML ``.vtu`` frames and a ``.pvd`` index) is :mod:`.vtu`."""

from __future__ import annotations

import os

from ..snapshot import Snapshot
from .atomic import atomic_path

__all__ = ["write_vtk"]


def write_vtk(snap: Snapshot, path: str | os.PathLike) -> None:
    """Legacy VTK (ASCII) POLYDATA: points = grain centres, vertices, point data radius/id/type/velocity."""
    snap.check(path)
    n = len(snap)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="ascii") as f:
            f.write("# vtk DataFile Version 3.0\n")
            f.write(f"gravelbed snapshot t={snap.time:.9g} s n={n}\n")
            f.write("ASCII\nDATASET POLYDATA\n")
            f.write(f"POINTS {n} double\n")
            f.write("\n".join(" ".join(f"{x:.17g}" for x in p) for p in snap.positions.tolist()))
            f.write("\n" if n else "")
            f.write(f"VERTICES {n} {2 * n}\n")
            f.write("".join(f"1 {i}\n" for i in range(n)))
            f.write(f"POINT_DATA {n}\n")
            f.write("SCALARS radius double 1\nLOOKUP_TABLE default\n")
            f.write("".join(f"{x:.17g}\n" for x in snap.radii.tolist()))
            f.write("SCALARS id unsigned_long 1\nLOOKUP_TABLE default\n")
            f.write("".join(f"{x}\n" for x in snap.ids.tolist()))
            f.write("SCALARS type int 1\nLOOKUP_TABLE default\n")
            f.write("".join(f"{x + 1}\n" for x in snap.types.tolist()))
            f.write("VECTORS velocity double\n")
            f.write("".join(" ".join(f"{x:.9g}" for x in v) + "\n" for v in snap.velocities.tolist()))
