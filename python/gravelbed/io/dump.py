"""LAMMPS/LIGGGHTS ``dump custom`` text, read and written.

Written: ``ITEM: ATOMS id type x y z vx vy vz radius omegax omegay omegaz mass`` with the container's
bounding box as the box (``pp`` on its periodic axes). Read: one frame of any ``dump custom`` file with
``id type``, positions (``x y z``, unwrapped ``xu yu zu`` or scaled ``xs ys zs``) and ``radius`` or
``diameter``. LAMMPS types are 1-based: type = material index + 1. Errors are :class:`SnapshotError`
naming the file (and line where one is known). Refused: a triclinic box (``BOX BOUNDS xy xz yz ...``: its
tilt would be lost), a column name given twice in the ``ITEM: ATOMS`` header, and a radius above
:data:`MAX_RADIUS` (checked before the masses are computed from it).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from pathlib import Path

import numpy as np

from ..snapshot import Container, Snapshot, SnapshotError
from .atomic import atomic_path

__all__ = ["MAX_RADIUS", "read_lammps_dump", "write_lammps_dump"]

#: The largest grain radius (m) a dump may give: grains up to 10 m across, the largest diameter a scenario's
#: grain-size distribution accepts (gravelbed.grains.distributions). A radius of 1e200 (a unit mix-up, a
#: corrupted column) overflowed the mass ρ·4/3·π·r³ to inf with a numpy warning on the terminal.
MAX_RADIUS = 5.0


def write_lammps_dump(snap: Snapshot, path: str | os.PathLike, timestep: int | None = None) -> None:
    """``dump custom`` text: ``ITEM: ATOMS id type x y z vx vy vz radius omegax omegay omegaz mass``
    (type = material index + 1). The box bounds are the container's bounding box."""
    snap.check(path)
    if timestep is None:
        timestep = int(snap.provenance.get("step", 0) or 0)
    lo, hi = snap.container.bounds()
    n = len(snap)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="ascii") as f:
            f.write(f"ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{n}\n")
            flags = " ".join("pp" if p else "ff" for p in snap.container.periodic_axes())
            f.write(f"ITEM: BOX BOUNDS {flags}\n")
            for a, b in zip(lo, hi, strict=True):
                f.write(f"{a:.17g} {b:.17g}\n")
            f.write("ITEM: ATOMS id type x y z vx vy vz radius omegax omegay omegaz mass\n")
            num = np.column_stack(
                [snap.positions, snap.velocities, snap.radii, snap.angular_velocities, snap.masses]
            )
            ids = snap.ids
            types = snap.types.astype(np.int64) + 1
            lines = [
                f"{i} {t} " + " ".join(f"{x:.17g}" for x in row)
                for i, t, row in zip(ids.tolist(), types.tolist(), num.tolist(), strict=True)
            ]
            f.write("\n".join(lines))
            if lines:
                f.write("\n")


def _read_frames(path: Path):
    """Yield (timestep, box_lines, columns, rows, box_flags) for each frame of a dump file (box_flags: the
    boundary flags after ``ITEM: BOX BOUNDS``, e.g. ``["pp", "pp", "ff"]``; empty if the header has none)."""
    with open(path, encoding="ascii", errors="replace") as f:
        lines = f.read().splitlines()
    i = 0
    n_lines = len(lines)
    while i < n_lines:
        line = lines[i].strip()
        if not line:
            i += 1
            continue
        if not line.startswith("ITEM: TIMESTEP"):
            raise SnapshotError(f"{path}:{i + 1}: expected 'ITEM: TIMESTEP', found {line[:40]!r}")
        try:
            ts = int(lines[i + 1].split()[0])
            if not lines[i + 2].startswith("ITEM: NUMBER OF ATOMS"):
                raise SnapshotError(f"{path}:{i + 3}: expected 'ITEM: NUMBER OF ATOMS'")
            n = int(lines[i + 3].split()[0])
            if not lines[i + 4].startswith("ITEM: BOX BOUNDS"):
                raise SnapshotError(f"{path}:{i + 5}: expected 'ITEM: BOX BOUNDS'")
            flags = lines[i + 4].split()[3:]
            box = [lines[i + 5 + k].split() for k in range(3)]
            head = lines[i + 8]
            if not head.startswith("ITEM: ATOMS"):
                raise SnapshotError(f"{path}:{i + 9}: expected 'ITEM: ATOMS ...'")
        except SnapshotError:  # a ValueError too: its own line and reason, not the generic one below
            raise
        except (IndexError, ValueError):
            raise SnapshotError(f"{path}:{i + 1}: truncated or malformed dump header") from None
        if {"xy", "xz", "yz"} & set(flags):  # the tilt would be lost: refused, not read as a box
            raise SnapshotError(
                f"{path}:{i + 5}: triclinic box (BOX BOUNDS with xy xz yz tilt factors): gravelbed reads "
                "orthogonal boxes only (ITEM: BOX BOUNDS with three boundary flags, e.g. 'pp pp ff', and a "
                "'lo hi' pair per axis)"
            )
        cols = head.split()[2:]
        dup = next((c for k, c in enumerate(cols) if c in cols[:k]), None)
        if dup is not None:
            raise SnapshotError(
                f"{path}:{i + 9}: column {dup!r} appears twice in the ITEM: ATOMS header (each column once)"
            )
        rows = lines[i + 9 : i + 9 + n]
        if len(rows) < n:
            raise SnapshotError(f"{path}: frame at timestep {ts} announces {n} atoms but has {len(rows)}")
        yield ts, box, cols, rows, flags
        i += 9 + n


def read_lammps_dump(
    path: str | os.PathLike,
    container: Container | None = None,
    frame: int = -1,
    density: float = 2350.0,
    dt: float | None = None,
) -> Snapshot:
    """Read one frame (default: the last) of a LAMMPS/LIGGGHTS ``dump custom`` file.

    Needs columns ``id type x y z`` (or ``xu yu zu``, or scaled ``xs ys zs``) and ``radius`` or
    ``diameter``; ``vx vy vz``, ``omegax omegay omegaz`` and ``mass`` are read if present (else zero
    velocities, and masses from ``density``). Types become 0-based material indices. Without
    ``container`` the box bounds become a box container, periodic in x and/or y where the dump's box
    flags say ``pp``. ``time`` = timestep · ``dt`` if ``dt`` is given."""
    path = Path(path)
    if not path.exists():
        raise SnapshotError(f"{path}: no such file")
    frames = list(_read_frames(path))
    if not frames:
        raise SnapshotError(f"{path}: no frame found (not a LAMMPS dump?)")
    try:
        ts, box, cols, rows, flags = frames[frame]
    except IndexError:
        raise SnapshotError(f"{path}: frame {frame} requested but the file has {len(frames)}") from None
    idx = {c: k for k, c in enumerate(cols)}
    try:
        bounds = [(float(b[0]), float(b[1])) for b in box]
    except (ValueError, IndexError):
        raise SnapshotError(f"{path}: cannot parse box bounds") from None

    def pick(*names):
        for group in names:
            if all(c in idx for c in group):
                return group
        return None

    need = {"id", "type"} - set(idx)
    pos_cols = pick(("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"))
    size_col = "radius" if "radius" in idx else ("diameter" if "diameter" in idx else None)
    if need or pos_cols is None or size_col is None:
        miss = sorted(need) + ([] if pos_cols else ["x y z"]) + ([] if size_col else ["radius|diameter"])
        raise SnapshotError(f"{path}: dump lacks column(s) {', '.join(miss)}; has: {' '.join(cols)}")
    n = len(rows)
    if n:
        try:
            data = np.array([r.split() for r in rows], dtype=object)
            if data.ndim != 2 or data.shape[1] < len(cols):
                raise ValueError
        except ValueError:
            raise SnapshotError(f"{path}: rows do not all have {len(cols)} columns") from None
    else:
        data = np.zeros((0, len(cols)), dtype=object)

    def col(name, dtype=float):
        try:
            return data[:, idx[name]].astype(dtype)
        except (ValueError, OverflowError):
            raise SnapshotError(f"{path}: column {name!r} holds a value that is not a number") from None

    ids = col("id", np.int64).astype(np.uint64)
    types = col("type", np.int64)
    if n and types.min() < 1:
        raise SnapshotError(f"{path}: LAMMPS types are 1-based, found type {types.min()}")
    pos = np.column_stack([col(c) for c in pos_cols]) if n else np.zeros((0, 3))
    if pos_cols[0] == "xs":
        for k in range(3):
            pos[:, k] = bounds[k][0] + pos[:, k] * (bounds[k][1] - bounds[k][0])
    size = col(size_col)
    r = size / 2.0 if size_col == "diameter" else size
    big = np.flatnonzero(r > MAX_RADIUS)  # inf too; NaN and r <= 0 are Snapshot.check's
    if big.size:
        k = int(big[0])
        top = MAX_RADIUS if size_col == "radius" else 2 * MAX_RADIUS
        raise SnapshotError(
            f"{path}: column {size_col!r} = {size[k]:g} at grain id {int(ids[k])}: allowed "
            f"0 < {size_col} ≤ {top:g} m (sizes in another unit than metres?)"
        )
    vel = np.column_stack([col(c) for c in ("vx", "vy", "vz")]) if pick(("vx", "vy", "vz")) else None
    om = (
        np.column_stack([col(c) for c in ("omegax", "omegay", "omegaz")])
        if pick(("omegax", "omegay", "omegaz"))
        else None
    )
    if "mass" in idx:
        mass = col("mass")
        mass_src = "dump"
    else:
        mass = density * 4.0 / 3.0 * math.pi * r**3
        mass_src = f"density {density:g} kg/m3"
    if container is None:
        try:
            container = Container(
                kind="box",
                lo=tuple(b[0] for b in bounds),
                hi=tuple(b[1] for b in bounds),
                open_top=True,
                periodic=tuple(ax for ax, f in zip("xy", flags[:2], strict=False) if f == "pp"),
            )
        except SnapshotError as e:
            raise SnapshotError(f"{path}: box bounds: {e}") from None
    order = np.argsort(ids, kind="stable")
    z3 = np.zeros((n, 3))
    snap = Snapshot(
        ids=ids[order],
        types=(types - 1).astype(np.uint32)[order],
        positions=pos[order] if n else z3,
        velocities=(vel if vel is not None else z3)[order] if n else z3,
        angular_velocities=(om if om is not None else z3)[order] if n else z3,
        radii=r[order],
        masses=mass[order],
        container=container,
        time=0.0 if dt is None else ts * dt,
        provenance={
            "imported_from": str(path),
            "format": "lammps-dump",
            "timestep": ts,
            "mass_from": mass_src,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        },
    )
    return snap.check(path)
