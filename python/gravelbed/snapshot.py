"""Snapshots: the state of a packing (one file per packing) and its exchange formats.

* HDF5 (native, h5py): group ``/particles`` holds one dataset per field (``id`` uint64, ``type`` uint32 —
  the 0-based material index, ``position``/``velocity``/``angular_velocity`` (n, 3) float64, ``radius``,
  ``mass``); group ``/container`` carries the geometry as attributes (``periodic``: the laterally periodic
  axes of a box as ``"x,y"``, ``"x"``, ``"y"`` or ``""``; absent in older files = none); the root carries
  ``time``,
  ``format = "gravelbed-snapshot"``, ``format_version`` and ``provenance`` (a JSON string: scenario, seed,
  engine, engine_version, gravelbed_version, created). Writes are atomic (temporary file in the same
  folder, then ``os.replace``), so a crash never leaves a half-written snapshot under the final name.
The exchange formats live in :mod:`gravelbed.io`: LAMMPS/LIGGGHTS dumps (:mod:`gravelbed.io.dump`), legacy
VTK (:mod:`gravelbed.io.vtk`), ParaView series (:mod:`gravelbed.io.vtu`), and loading either kind of file
(:func:`gravelbed.io.load.load_snapshot`); quick bed measures are :mod:`gravelbed.analysis.bed`. Their old
names here (``gravelbed.snapshot.read_lammps_dump`` ...) still work for one release, with a
``DeprecationWarning``.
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

__all__ = ["Container", "Snapshot", "SnapshotError"]

FORMAT = "gravelbed-snapshot"
FORMAT_VERSION = 1
_FIELDS = ("id", "type", "position", "velocity", "angular_velocity", "radius", "mass")


class SnapshotError(ValueError):
    """A snapshot file that cannot be read or written, with the reason."""


# ---------------------------------------------------------------------------------------------------------
# names that moved out of this module: deprecated here for one release

#: old name -> (module it lives in now, its name there)
_MOVED = {
    "atomic_write": ("gravelbed.io.atomic", "atomic_path"),
    "read_lammps_dump": ("gravelbed.io.dump", "read_lammps_dump"),
    "write_lammps_dump": ("gravelbed.io.dump", "write_lammps_dump"),
    "write_vtk": ("gravelbed.io.vtk", "write_vtk"),
    "bed_top": ("gravelbed.analysis.bed", "bed_top"),
    "interior_porosity": ("gravelbed.analysis.bed", "interior_porosity"),
    "equivalent_bed_height": ("gravelbed.analysis.bed", "equivalent_bed_height"),
}


def __getattr__(name: str):
    """``gravelbed.snapshot.read_lammps_dump`` and the other names of :data:`_MOVED` are deprecated for one
    release: they warn and return the object from its new home."""
    if name in _MOVED:
        import importlib
        import warnings

        module, new = _MOVED[name]
        warnings.warn(
            f"gravelbed.snapshot.{name} is deprecated and will be removed: use {module}.{new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(module), new)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------------------------------------------------
# data classes


def _t3(v):
    return None if v is None else tuple(float(x) for x in v)


def _flag(v, name: str) -> bool:
    """A true/false attribute as HDF5 holds it (a bool, or the integers 0 and 1): anything else, e.g. the
    text 'maybe' (which ``bool`` reads as True), is a SnapshotError naming the attribute."""
    if isinstance(v, bool | np.bool_) or (isinstance(v, int | np.integer) and v in (0, 1)):
        return bool(v)
    raise SnapshotError(f"container.{name} = {v!r}: must be true or false")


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
                open_top=_flag(d.get("open_top", True), "open_top"),
                periodic=per if isinstance(per, str) else tuple(per),
            )
        if kind == "cylinder":
            return cls(
                kind="cylinder",
                center=d["center"],
                radius=d["radius"],
                z_lo=d["z_lo"],
                z_hi=d["z_hi"],
                open_top=_flag(d.get("open_top", True), "open_top"),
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
                ver = _unnp(f.attrs.get("format_version", FORMAT_VERSION))
                if isinstance(ver, bool) or not isinstance(ver, int) or not 1 <= ver <= FORMAT_VERSION:
                    raise SnapshotError(
                        f"{path}: format_version = {ver!r}: this gravelbed reads snapshot format 1 to "
                        f"{FORMAT_VERSION} (a newer file needs a newer gravelbed)"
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
