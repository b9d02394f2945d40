"""Snapshots: the state of a packing (one file per packing) and its exchange formats.

* HDF5 (native, h5py): group ``/particles`` holds one dataset per field (``id`` uint64, ``type`` uint32 —
  the 0-based material index, ``position``/``velocity``/``angular_velocity`` (n, 3) float64, ``radius``,
  ``mass``); group ``/container`` carries the geometry as attributes (``periodic``: the laterally periodic
  axes of a box as ``"x,y"``, ``"x"``, ``"y"`` or ``""``; absent in older files = none); the root carries
  ``time``,
  ``format = "gravelbed-snapshot"``, ``format_version`` and ``provenance`` (a JSON string: scenario, seed,
  engine, engine_version, gravelbed_version, created). Writes are atomic (temporary file in the same
  folder, then ``os.replace``), so a crash never leaves a half-written snapshot under the final name.
* LAMMPS/LIGGGHTS ``dump custom`` text (:func:`write_lammps_dump`, :func:`read_lammps_dump`). LAMMPS types
  are 1-based: type = material index + 1.
* Legacy VTK POLYDATA (:func:`write_vtk`) that ParaView opens: one vertex per grain, point arrays
  ``radius``, ``id``, ``type``, ``velocity``. In ParaView use the *Glyph* filter, glyph type *Sphere*,
  scale array ``radius`` (scale factor 2, since the sphere source has radius 0.5).
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .io.atomic import atomic_path

__all__ = [
    "Container",
    "Snapshot",
    "SnapshotError",
    "read_lammps_dump",
    "write_lammps_dump",
    "write_vtk",
    "bed_top",
    "interior_porosity",
    "equivalent_bed_height",
]

FORMAT = "gravelbed-snapshot"
FORMAT_VERSION = 1
_FIELDS = ("id", "type", "position", "velocity", "angular_velocity", "radius", "mass")


class SnapshotError(ValueError):
    """A snapshot file that cannot be read or written, with the reason."""


# ---------------------------------------------------------------------------------------------------------
# atomic writes: one home, gravelbed.io.atomic


def __getattr__(name: str):
    """``gravelbed.snapshot.atomic_write`` (a context manager) is deprecated for one release: it is
    :class:`gravelbed.io.atomic.atomic_path`."""
    if name == "atomic_write":
        import warnings

        warnings.warn(
            "gravelbed.snapshot.atomic_write is deprecated and will be removed: "
            "use gravelbed.io.atomic.atomic_path",
            DeprecationWarning,
            stacklevel=2,
        )
        return atomic_path
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------------------------------------------------
# data classes


def _t3(v):
    return None if v is None else tuple(float(x) for x in v)


@dataclass(frozen=True)
class Container:
    """Geometry of the container, mirroring the Rust ``Container``: ``kind`` is "box" or "cylinder"."""

    kind: str
    lo: tuple[float, float, float] | None = None
    hi: tuple[float, float, float] | None = None
    center: tuple[float, float] | None = None
    radius: float | None = None
    z_lo: float | None = None
    z_hi: float | None = None
    open_top: bool = True
    periodic: tuple[str, ...] = ()
    """laterally periodic axes of a box ("x", "y"); empty for walls all round (and for old files)"""

    def __post_init__(self):
        try:
            self._normalise()
        except SnapshotError:
            raise
        except (TypeError, ValueError, IndexError) as e:
            raise SnapshotError(
                f"container: geometry is not a set of numbers of the right shape ({e})"
            ) from None

    def _normalise(self) -> None:
        if not isinstance(self.kind, str):
            raise SnapshotError(f"container kind = {self.kind!r}: must be 'box' or 'cylinder'")
        per = self.periodic
        if isinstance(per, str):
            per = [a for a in per.replace(",", " ").split() if a]
        per = tuple(sorted(str(a) for a in per))
        if any(a not in ("x", "y") for a in per) or len(set(per)) != len(per):
            raise SnapshotError(f"container periodic = {per!r}: allowed axes are 'x' and 'y', each once")
        if per and self.kind != "box":
            raise SnapshotError(f"container periodic = {per!r}: periodic axes need a box container")
        object.__setattr__(self, "periodic", per)
        if self.kind == "box":
            if self.lo is not None and self.hi is not None and (len(self.lo) != 3 or len(self.hi) != 3):
                raise SnapshotError(
                    f"container: lo and hi need 3 values each, got {self.lo!r} and {self.hi!r}"
                )
            if self.lo is None or self.hi is None:
                raise SnapshotError("a box container needs lo and hi")
            object.__setattr__(self, "lo", _t3(self.lo))
            object.__setattr__(self, "hi", _t3(self.hi))
            object.__setattr__(self, "z_lo", self.lo[2] if self.z_lo is None else float(self.z_lo))
            object.__setattr__(self, "z_hi", self.hi[2] if self.z_hi is None else float(self.z_hi))
        elif self.kind == "cylinder":
            if self.center is None or self.radius is None or self.z_lo is None or self.z_hi is None:
                raise SnapshotError("a cylinder container needs center, radius, z_lo and z_hi")
            if len(self.center) != 2:
                raise SnapshotError(f"container: center needs 2 values, got {self.center!r}")
            object.__setattr__(self, "center", tuple(float(x) for x in self.center))
            object.__setattr__(self, "radius", float(self.radius))
            object.__setattr__(self, "z_lo", float(self.z_lo))
            object.__setattr__(self, "z_hi", float(self.z_hi))
        else:
            raise SnapshotError(f"container kind = {self.kind!r}: must be 'box' or 'cylinder'")
        nums = (
            [*self.lo, *self.hi] if self.kind == "box" else [*self.center, self.radius, self.z_lo, self.z_hi]
        )
        if not all(math.isfinite(x) for x in nums):
            raise SnapshotError(f"container: non-finite geometry {self.to_dict()}")
        if self.kind == "box" and not all(b > a for a, b in zip(self.lo, self.hi, strict=True)):
            raise SnapshotError(f"container: hi {list(self.hi)} must exceed lo {list(self.lo)} on every axis")
        if self.kind == "cylinder" and not (self.radius > 0 and self.z_hi > self.z_lo):
            raise SnapshotError(f"container: needs radius > 0 and z_hi > z_lo, got {self.to_dict()}")

    def min_width(self) -> float:
        """Narrowest extent of the container (m): no grain can be wider."""
        if self.kind == "box":
            return float(min(b - a for a, b in zip(self.lo, self.hi, strict=True)))
        return float(min(2.0 * self.radius, self.z_hi - self.z_lo))

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        """(x, y, z) periodic flags."""
        return ("x" in self.periodic, "y" in self.periodic, False)

    def cross_section_area(self) -> float:
        """Horizontal (z-plane) area, m²."""
        if self.kind == "box":
            return (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])
        return math.pi * self.radius**2

    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Axis-aligned bounding box (lo, hi)."""
        if self.kind == "box":
            return self.lo, self.hi
        cx, cy = self.center
        r = self.radius
        return (cx - r, cy - r, self.z_lo), (cx + r, cy + r, self.z_hi)

    def outside(self, positions: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Boolean mask of the grains that have left the container: wholly beyond a side wall or the floor
        (centre more than one radius past it), above a closed lid, or, with an open top, higher than one
        container height above the rim (a grain that is never coming back). Non-finite positions count as
        outside. This is the test of lost grains during a run and of every snapshot read."""
        p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        top = self.z_hi + r if not self.open_top else np.full(r.shape, 2.0 * self.z_hi - self.z_lo)
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(p).all(axis=1) | (p[:, 2] < self.z_lo - r) | (p[:, 2] > top)
            if self.kind == "box":
                for k in (0, 1):
                    bad |= (p[:, k] < self.lo[k] - r) | (p[:, k] > self.hi[k] + r)
            else:
                rho = np.hypot(p[:, 0] - self.center[0], p[:, 1] - self.center[1])
                bad |= rho > self.radius + r
        return bad

    def describe_outside(self, ids, positions, radii) -> str | None:
        """None if every grain lies in the container, else one line: how many left, and the first."""
        bad = self.outside(positions, radii)
        if not bad.any():
            return None
        k = int(np.flatnonzero(bad)[0])
        p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)[k]
        return (
            f"{int(bad.sum())} of {bad.size} grains lie outside the {self.kind} container (first: id "
            f"{int(np.asarray(ids)[k])} at ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m)"
        )

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "open_top": self.open_top}
        if self.kind == "box":
            d.update(lo=list(self.lo), hi=list(self.hi))
            if self.periodic:
                d["periodic"] = list(self.periodic)
        else:
            d.update(center=list(self.center), radius=self.radius, z_lo=self.z_lo, z_hi=self.z_hi)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Container:
        kind = d.get("kind")
        if kind == "box":
            per = d.get("periodic", ())
            return cls(
                kind="box",
                lo=d["lo"],
                hi=d["hi"],
                open_top=bool(d.get("open_top", True)),
                periodic=per if isinstance(per, str) else tuple(per),
            )
        if kind == "cylinder":
            return cls(
                kind="cylinder",
                center=d["center"],
                radius=d["radius"],
                z_lo=d["z_lo"],
                z_hi=d["z_hi"],
                open_top=bool(d.get("open_top", True)),
            )
        raise SnapshotError(f"container kind = {kind!r}: must be 'box' or 'cylinder'")

    @classmethod
    def from_scenario(cls, c) -> Container:
        """From a :mod:`gravelbed.scenario` container model."""
        return cls.from_dict(c.engine_json())


@dataclass
class Snapshot:
    """Grains (one row each) in a container at a time, with the provenance of how they were made."""

    ids: np.ndarray
    types: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray
    radii: np.ndarray
    masses: np.ndarray
    container: Container
    time: float = 0.0
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(np.asarray(self.radii))
        self.ids = np.ascontiguousarray(self.ids, dtype=np.uint64).reshape(n)
        self.types = np.ascontiguousarray(self.types, dtype=np.uint32).reshape(n)
        self.radii = np.ascontiguousarray(self.radii, dtype=np.float64).reshape(n)
        self.masses = np.ascontiguousarray(self.masses, dtype=np.float64).reshape(n)
        for name in ("positions", "velocities", "angular_velocities"):
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if a.shape != (n, 3):
                raise SnapshotError(f"{name} has shape {a.shape}, expected ({n}, 3)")
            setattr(self, name, a)
        self.time = float(self.time)

    def __len__(self) -> int:
        return int(self.radii.shape[0])

    def problems(self) -> str | None:
        """None for a plausible packing, else one line saying what is wrong: a NaN/inf value, a radius or
        mass that is not positive, a duplicate id, a grain wider than the container (e.g. a file in mm read
        as m), or grains outside the container (:meth:`Container.outside`)."""
        n = len(self)
        if n == 0:
            return None
        for name, a in (
            ("positions", self.positions),
            ("velocities", self.velocities),
            ("angular_velocities", self.angular_velocities),
            ("radii", self.radii),
            ("masses", self.masses),
        ):
            bad = ~np.isfinite(a)
            if bad.any():
                k = int(np.flatnonzero(bad.reshape(n, -1).any(axis=1))[0])
                return f"{name}: NaN or infinite value at grain id {int(self.ids[k])} (row {k})"
        for name, a in (("radius", self.radii), ("mass", self.masses)):
            if not (a > 0).all():
                k = int(np.flatnonzero(~(a > 0))[0])
                return f"{name} = {a[k]:g} at grain id {int(self.ids[k])} (row {k}): must be > 0"
        u, c = np.unique(self.ids, return_counts=True)
        if (c > 1).any():
            return (
                f"id {int(u[c > 1][0])} appears {int(c[c > 1][0])} times ({int((c > 1).sum())} duplicate ids)"
            )
        width = self.container.min_width()
        dmax = float(self.radii.max()) * 2.0
        if dmax > width:
            return (
                f"largest grain diameter {dmax:.4g} m exceeds the container's narrowest width {width:.4g} m "
                "(radii in another unit than the coordinates?)"
            )
        return self.container.describe_outside(self.ids, self.positions, self.radii)

    def check(self, source: str | os.PathLike = "snapshot") -> Snapshot:
        """Raise :class:`SnapshotError` naming ``source`` if :meth:`problems` finds any; returns self."""
        why = self.problems()
        if why:
            raise SnapshotError(f"{source}: {why}")
        return self

    @property
    def diameters(self) -> np.ndarray:
        return 2.0 * self.radii

    # ------------------------------------------------------------------ HDF5
    def save(self, path: str | os.PathLike) -> None:
        """Write HDF5, atomically; every dataset carries a Fletcher-32 checksum that h5py verifies on
        read. A snapshot with NaN values, non-positive radii or grains outside its container is refused."""
        import h5py

        path = Path(path)
        self.check(path)
        # the HDF5 image is built in memory and written with plain file I/O: a full disk is then a clean
        # OSError, never HDF5 failing inside its own close (which can abort the process)
        buf = io.BytesIO()
        with h5py.File(buf, "w") as f:
            self._write_h5(f)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(buf.getbuffer())
                fh.flush()
                os.fsync(fh.fileno())

    def _write_h5(self, f) -> None:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["time"] = self.time
        f.attrs["n_particles"] = len(self)
        f.attrs["provenance"] = json.dumps(self.provenance, default=_json_default)
        g = f.create_group("particles")
        for name, arr in (
            ("id", self.ids),
            ("type", self.types),
            ("position", self.positions),
            ("velocity", self.velocities),
            ("angular_velocity", self.angular_velocities),
            ("radius", self.radii),
            ("mass", self.masses),
        ):
            g.create_dataset(name, data=arr, fletcher32=len(arr) > 0)
        c = f.create_group("container")
        for k, v in self.container.to_dict().items():
            if k != "periodic":
                c.attrs[k] = v
        # always written ("" = none), so analysis knows; files without it are not periodic
        c.attrs["periodic"] = ",".join(self.container.periodic)

    @classmethod
    def load(cls, path: str | os.PathLike, check: bool = True) -> Snapshot:
        """Read a snapshot; with ``check`` (default) refuse one whose grains are implausible or lie outside
        its container (:meth:`problems`), so that no analysis measures empty space."""
        import h5py

        path = Path(path)
        if not path.exists():
            raise SnapshotError(f"{path}: no such file")
        try:
            f = h5py.File(path, "r")
        except OSError:
            raise SnapshotError(f"{path}: not an HDF5 file (a gravelbed snapshot is HDF5)") from None
        try:
            with f:
                if f.attrs.get("format") != FORMAT:
                    raise SnapshotError(
                        f"{path}: an HDF5 file but not a gravelbed snapshot (no format attribute)"
                    )
                if "particles" not in f:
                    raise SnapshotError(f"{path}: missing group /particles")
                g = f["particles"]
                missing = [k for k in _FIELDS if k not in g]
                if missing:
                    raise SnapshotError(
                        f"{path}: missing field(s) {', '.join('/particles/' + m for m in missing)}"
                    )
                if "container" not in f:
                    raise SnapshotError(f"{path}: missing group /container")
                cd = {k: _unnp(v) for k, v in f["container"].attrs.items()}
                try:
                    container = Container.from_dict(cd)
                except KeyError as e:
                    raise SnapshotError(f"{path}: container lacks attribute {e}") from None
                except SnapshotError as e:
                    raise SnapshotError(f"{path}: {e}") from None
                except (TypeError, ValueError) as e:
                    raise SnapshotError(f"{path}: container attributes are not numbers ({e})") from None
                try:
                    prov = json.loads(f.attrs.get("provenance", "{}"))
                except (json.JSONDecodeError, TypeError, UnicodeDecodeError):
                    raise SnapshotError(f"{path}: provenance attribute is not valid JSON") from None
                if not isinstance(prov, dict):
                    raise SnapshotError(f"{path}: provenance attribute is not a JSON object")
                arrays = {}
                for k in _FIELDS:
                    try:
                        arrays[k] = g[k][()]
                    except OSError as e:  # a Fletcher-32 mismatch or a damaged chunk
                        raise SnapshotError(f"{path}: /particles/{k} is corrupt ({e})") from None
                    except (TypeError, ValueError, AttributeError) as e:
                        raise SnapshotError(f"{path}: /particles/{k} is not a data array ({e})") from None
                try:
                    t = float(f.attrs.get("time", 0.0))
                    snap = cls(
                        ids=arrays["id"],
                        types=arrays["type"],
                        positions=arrays["position"],
                        velocities=arrays["velocity"],
                        angular_velocities=arrays["angular_velocity"],
                        radii=arrays["radius"],
                        masses=arrays["mass"],
                        container=container,
                        time=t,
                        provenance=prov,
                    )
                except SnapshotError as e:
                    raise SnapshotError(f"{path}: {e}") from None
                except (TypeError, ValueError) as e:
                    raise SnapshotError(f"{path}: fields of inconsistent shape or type ({e})") from None
                if check:
                    snap.check(path)
                return snap
        except SnapshotError:
            raise
        except (OSError, KeyError, TypeError, ValueError, AttributeError, RuntimeError) as e:
            raise SnapshotError(f"{path}: damaged snapshot file ({type(e).__name__}: {e})") from None


def _unnp(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, bytes):
        return v.decode()
    return v


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, _dt.datetime):
        return o.isoformat()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# ---------------------------------------------------------------------------------------------------------
# LAMMPS / LIGGGHTS dump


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
        except (IndexError, ValueError):
            raise SnapshotError(f"{path}:{i + 1}: truncated or malformed dump header") from None
        cols = head.split()[2:]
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
    r = col(size_col)
    if size_col == "diameter":
        r = r / 2.0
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


# ---------------------------------------------------------------------------------------------------------
# VTK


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


# ---------------------------------------------------------------------------------------------------------
# quick bed measures (the full cross-section analysis lives in gravelbed.analysis.sections)


def bed_top(snap: Snapshot) -> float:
    """Top of the highest grain, m (the container floor if empty)."""
    if len(snap) == 0:
        return float(snap.container.z_lo)
    return float(np.max(snap.positions[:, 2] + snap.radii))


def _clipped_sphere_volume(pos, r, inside, fully_in, fully_out, k: int = 20) -> float:
    """Σ volume(sphere ∩ region). Spheres wholly in or out are exact; the rest by a k³ mid-point grid over
    each sphere's bounding cube (relative error per boundary sphere ~1/k; they average out)."""
    vol = 4.0 / 3.0 * math.pi * r**3
    total = float(vol[fully_in].sum())
    part = ~(fully_in | fully_out)
    if part.any():
        g = (np.arange(k) + 0.5) / k * 2.0 - 1.0
        gx, gy, gz = np.meshgrid(g, g, g, indexing="ij")
        unit = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        unit = unit[(unit**2).sum(axis=1) <= 1.0]
        for p, rr, v in zip(pos[part], r[part], vol[part], strict=True):
            total += v * float(inside(p + rr * unit).mean())
    return total


def interior_porosity(snap: Snapshot, margin: float | None = None, top: float | None = None) -> float:
    """Porosity of the interior of the bed: 1 − (volume of spheres clipped to an interior region) / (its
    volume). The region is the container shrunk by ``margin`` (default 2 × the largest diameter) from the
    side walls and the floor, and from the bed top (top of the highest grain) downwards. A periodic axis has
    no side walls: the region spans the whole period there and a sphere straddling the seam counts once,
    whole (its parts on both sides); periodic in x and y, the region is a slab and the result exact."""
    if len(snap) == 0:
        raise ValueError("empty snapshot")
    c = snap.container
    m = 2.0 * float(snap.diameters.max()) if margin is None else float(margin)
    zt = bed_top(snap) if top is None else float(top)
    z0, z1 = c.z_lo + m, zt - m
    if z1 <= z0:
        raise ValueError(f"bed too thin for an interior region (margin {m:g} m)")
    p, r = snap.positions, snap.radii
    if c.kind == "box":
        per = np.array(c.periodic_axes())
        mm = np.where(per, 0.0, m)
        lo = np.array([c.lo[0] + mm[0], c.lo[1] + mm[1], z0])
        hi = np.array([c.hi[0] - mm[0], c.hi[1] - mm[1], z1])
        if np.any(hi <= lo):
            raise ValueError(f"container too narrow for an interior region (margin {m:g} m)")
        region_vol = float(np.prod(hi - lo))
        if per[0] and per[1]:  # a slab: exact cap volumes (a straddling sphere is whole in the period)
            ua = np.clip(z0 - p[:, 2], -r, r)
            ub = np.clip(z1 - p[:, 2], -r, r)
            solid = float(np.sum(math.pi * (r * r * (ub - ua) - (ub**3 - ua**3) / 3.0)))
            return 1.0 - solid / region_vol
        # a periodic coordinate never takes a sphere out of the region: test the others only
        lo_t = np.where(per, -np.inf, lo)
        hi_t = np.where(per, np.inf, hi)
        fin = np.all((p - r[:, None] >= lo_t) & (p + r[:, None] <= hi_t), axis=1)
        fout = np.any((p + r[:, None] <= lo_t) | (p - r[:, None] >= hi_t), axis=1)

        def inside(q):
            return np.all((q >= lo_t) & (q <= hi_t), axis=1)
    else:
        cx, cy = c.center
        rin = c.radius - m
        if rin <= 0:
            raise ValueError(f"container too narrow for an interior region (margin {m:g} m)")
        rho = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
        fin = (rho + r <= rin) & (p[:, 2] - r >= z0) & (p[:, 2] + r <= z1)
        fout = (rho - r >= rin) | (p[:, 2] + r <= z0) | (p[:, 2] - r >= z1)

        def inside(q):
            return (np.hypot(q[:, 0] - cx, q[:, 1] - cy) <= rin) & (q[:, 2] >= z0) & (q[:, 2] <= z1)

        region_vol = math.pi * rin**2 * (z1 - z0)
    solid = _clipped_sphere_volume(p, r, inside, fin, fout)
    return 1.0 - solid / region_vol


def equivalent_bed_height(snap: Snapshot, porosity: float) -> float:
    """Height of a bed of the given porosity holding all the grains' solid volume, m."""
    solid = float((4.0 / 3.0 * math.pi * snap.radii**3).sum())
    return solid / (snap.container.cross_section_area() * (1.0 - porosity))
