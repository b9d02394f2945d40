"""ParaView time series of a packing run: VTK XML UnstructuredGrid frames (``.vtu``) and their ``.pvd`` index.

One frame holds one vertex per grain (its centre, m) with the point arrays ``radius`` (m), ``velocity``
(m/s, 3 components), ``angular_velocity`` (rad/s, 3 components), ``type`` (material index + 1, as in the
legacy VTK and LAMMPS dump exports), ``material`` (0-based index into the scenario's ``[[materials]]``) and
``id``, plus the field array ``TimeValue`` (simulated time, s). Arrays are stored inline as base64 binary
(little endian, UInt64 size headers) — exact float64 values, about a third the size of ASCII. The index
``series.pvd`` is a VTK ``Collection`` with one ``DataSet`` per frame and its ``timestep`` attribute (s);
ParaView opens it as one time-dependent dataset.

Every file is written atomically (:func:`gravelbed.io.atomic.atomic_write`): a frame appears complete or not
at all, and the index is rewritten after each frame, so an interrupted run leaves a valid series of the
frames written so far. The format is small and documented (https://docs.vtk.org/en/latest/design_documents/
VTKFileFormats.html), so it is written here with numpy and ``xml.etree`` rather than through a mesh I/O
dependency (which would not write the ``.pvd`` index anyway).
"""

from __future__ import annotations

import base64
import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_write, atomic_write_text, stale_temporaries

__all__ = ["write_vtu", "read_vtu", "read_pvd", "write_pvd", "VtuSeries", "VtuSeriesError"]

_FRAME_RE = re.compile(r"frame_(\d{6,})\.vtu")
_VTK_TYPES = {
    np.dtype("<f8"): "Float64",
    np.dtype("<f4"): "Float32",
    np.dtype("<i8"): "Int64",
    np.dtype("<i4"): "Int32",
    np.dtype("<u8"): "UInt64",
    np.dtype("<u1"): "UInt8",
}
_NP_TYPES = {v: k for k, v in _VTK_TYPES.items()}
VTK_VERTEX = 1


class VtuSeriesError(RuntimeError):
    """A series that cannot be written or continued (e.g. a ``.pvd`` of the user's under our name)."""


def _b64(a: np.ndarray) -> str:
    raw = np.ascontiguousarray(a).tobytes()
    return base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")


def _data_array(parent: ET.Element, name: str | None, a: np.ndarray, ncomp: int = 1) -> None:
    attrs = {"type": _VTK_TYPES[a.dtype], "format": "binary"}
    if name is not None:
        attrs["Name"] = name
    if ncomp > 1:
        attrs["NumberOfComponents"] = str(ncomp)
    el = ET.SubElement(parent, "DataArray", attrs)
    el.text = _b64(a)


def write_vtu(
    path: str | os.PathLike,
    *,
    positions: np.ndarray,
    radii: np.ndarray,
    velocities: np.ndarray,
    angular_velocities: np.ndarray,
    materials: np.ndarray,
    ids: np.ndarray,
    time: float,
) -> None:
    """Write one frame (grain centres as vertices with their point arrays) atomically to ``path``."""
    pos = np.asarray(positions, dtype="<f8").reshape(-1, 3)
    n = len(pos)
    arrays = {
        "radius": np.asarray(radii, dtype="<f8").reshape(n),
        "velocity": np.asarray(velocities, dtype="<f8").reshape(n, 3),
        "angular_velocity": np.asarray(angular_velocities, dtype="<f8").reshape(n, 3),
        "type": np.asarray(materials, dtype="<i4").reshape(n) + 1,
        "material": np.asarray(materials, dtype="<i4").reshape(n),
        "id": np.asarray(ids, dtype="<i8").reshape(n),
    }
    root = ET.Element(
        "VTKFile",
        {"type": "UnstructuredGrid", "version": "1.0", "byte_order": "LittleEndian", "header_type": "UInt64"},
    )
    grid = ET.SubElement(root, "UnstructuredGrid")
    fd = ET.SubElement(grid, "FieldData")
    tv = ET.SubElement(
        fd, "DataArray", {"type": "Float64", "Name": "TimeValue", "NumberOfTuples": "1", "format": "ascii"}
    )
    tv.text = repr(float(time))
    piece = ET.SubElement(grid, "Piece", {"NumberOfPoints": str(n), "NumberOfCells": str(n)})
    pd = ET.SubElement(piece, "PointData", {"Scalars": "radius", "Vectors": "velocity"})
    for name, a in arrays.items():
        _data_array(pd, name, a, 1 if a.ndim == 1 else a.shape[1])
    _data_array(ET.SubElement(piece, "Points"), None, pos, 3)
    cells = ET.SubElement(piece, "Cells")
    _data_array(cells, "connectivity", np.arange(n, dtype="<i8"))
    _data_array(cells, "offsets", np.arange(1, n + 1, dtype="<i8"))
    _data_array(cells, "types", np.full(n, VTK_VERTEX, dtype="<u1"))
    tree = ET.ElementTree(root)
    atomic_write(path, lambda tmp: tree.write(tmp, encoding="utf-8", xml_declaration=True))


def read_vtu(path: str | os.PathLike) -> dict[str, np.ndarray | float]:
    """The arrays of a frame written by :func:`write_vtu`: ``points`` (n, 3), the point arrays by name,
    ``connectivity``/``offsets``/``types`` and ``time`` (s)."""
    root = ET.parse(path).getroot()
    if root.get("type") != "UnstructuredGrid" or root.get("header_type") != "UInt64":
        raise ValueError(f"{path}: not a VTK XML UnstructuredGrid with UInt64 headers")
    piece = root.find("UnstructuredGrid/Piece")
    if piece is None:
        raise ValueError(f"{path}: no Piece")
    out: dict[str, np.ndarray | float] = {}
    for section in ("PointData", "Points", "Cells"):
        for el in piece.findall(f"{section}/DataArray"):
            raw = base64.b64decode(el.text or "")
            nbytes = int(np.frombuffer(raw[:8], dtype="<u8")[0])
            a = np.frombuffer(raw[8 : 8 + nbytes], dtype=_NP_TYPES[el.get("type", "")])
            k = int(el.get("NumberOfComponents", "1"))
            out[el.get("Name") or "points"] = a.reshape(-1, k) if k > 1 else a
    tv = root.find("UnstructuredGrid/FieldData/DataArray[@Name='TimeValue']")
    out["time"] = float((tv.text or "nan").strip()) if tv is not None else math.nan
    return out


def write_pvd(path: str | os.PathLike, frames: list[tuple[float, str]]) -> None:
    """Write the ``.pvd`` index atomically: one ``DataSet`` (``timestep`` s, ``file`` relative to the
    index's folder) per (time, file) pair."""
    root = ET.Element("VTKFile", {"type": "Collection", "version": "1.0", "byte_order": "LittleEndian"})
    coll = ET.SubElement(root, "Collection")
    for t, f in frames:
        ET.SubElement(coll, "DataSet", {"timestep": repr(float(t)), "group": "", "part": "0", "file": f})
    ET.indent(root)
    text = ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
    atomic_write_text(path, text)


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """(timestep s, file) of every ``DataSet`` of a ``.pvd`` index; :class:`VtuSeriesError` if ``path`` is
    not one (``FileNotFoundError`` if there is no file)."""
    if not Path(path).exists():
        raise FileNotFoundError(2, "no such file", str(path))
    try:
        root = ET.parse(path).getroot()
        if root.tag != "VTKFile" or root.get("type") != "Collection":
            raise ValueError
        return [(float(d.get("timestep", "")), d.get("file", "")) for d in root.iter("DataSet")]
    except (ET.ParseError, ValueError, OSError):
        raise VtuSeriesError(
            f"{path}: exists and is not a VTK .pvd index; refusing to overwrite it (choose another output "
            "folder)"
        ) from None


@dataclass
class VtuSeries:
    """Frames every ``every`` seconds of simulated time into ``outdir/frames/frame_NNNNNN.vtu``, indexed by
    ``outdir/series.pvd``.

    A frame is written at the end of the first chunk at or after each multiple of ``every`` (so an
    interval below ``simulation.chunk_time`` gives one frame per chunk) and at the end of the run. The
    state of the series is the index file alone: :meth:`open` with ``resume=True`` keeps the frames up to
    the time the run resumes from and continues their numbering, so a resumed run yields the same series,
    without duplicates, as an uninterrupted one. A fresh run replaces an earlier run's series; frames of
    the earlier run that the new series does not list are removed when the new run ends."""

    outdir: Path
    every: float
    index_name: str = "series.pvd"
    frames_dir: str = "frames"
    frames: list[tuple[float, str]] = field(default_factory=list)
    _next: float = 0.0
    _tol: float = 0.0

    def __post_init__(self) -> None:
        self.outdir = Path(self.outdir)
        if not (isinstance(self.every, int | float) and math.isfinite(self.every) and self.every > 0):
            raise VtuSeriesError(f"--vtk-every = {self.every!r}: must be a finite time > 0 s")
        self.every = float(self.every)

    @property
    def index_path(self) -> Path:
        return self.outdir / self.index_name

    def check(self) -> None:
        """Refuse, before anything is written, an index path that holds a file of the user's."""
        p = self.index_path
        if p.is_dir():
            raise VtuSeriesError(f"{p}: is a folder; cannot write the .pvd index there")
        if p.exists() and p.stat().st_size > 0:
            read_pvd(p)
        d = self.outdir / self.frames_dir
        if d.exists() and not d.is_dir():
            raise VtuSeriesError(f"{d}: is a file; cannot write the .vtu frames there")

    def open(self, sim_time: float, dt: float, resume: bool) -> None:
        """Start the series at simulated time ``sim_time`` (s); time step ``dt`` (s) sets the tolerance."""
        self.check()
        # temporary files of a run killed while writing (ours alone: the caller holds the folder's lock)
        for tmp in stale_temporaries(self.outdir, self.index_name):
            tmp.unlink(missing_ok=True)
        for tmp in stale_temporaries(self.outdir / self.frames_dir, "frame_*.vtu", pattern=True):
            tmp.unlink(missing_ok=True)
        self._tol = 0.5 * dt
        self.frames = []
        if resume and self.index_path.exists() and self.index_path.stat().st_size > 0:
            self.frames = [(t, f) for t, f in read_pvd(self.index_path) if t <= sim_time + self._tol]
        self._next = self._due_after(self.frames[-1][0]) if self.frames else self.every

    def _due_after(self, t: float) -> float:
        return (math.floor((t + self._tol) / self.every) + 1) * self.every

    def due(self, sim_time: float) -> bool:
        return sim_time >= self._next - self._tol

    def write(self, sim_time: float, arrays: dict[str, np.ndarray]) -> Path:
        """Write the next frame from the engine's ``arrays()`` at ``sim_time`` and rewrite the index."""
        name = f"{self.frames_dir}/frame_{len(self.frames):06d}.vtu"
        path = self.outdir / name
        write_vtu(
            path,
            positions=arrays["position"],
            radii=arrays["radius"],
            velocities=arrays["velocity"],
            angular_velocities=arrays["angular_velocity"],
            materials=arrays["material"],
            ids=arrays["id"],
            time=sim_time,
        )
        self.frames.append((float(sim_time), name))
        write_pvd(self.index_path, self.frames)
        self._next = self._due_after(sim_time)
        return path

    def close(self, sim_time: float, arrays_fn) -> None:
        """The final frame (unless the last one is of ``sim_time``), then the removal of stale frames."""
        if not self.frames or self.frames[-1][0] < sim_time - self._tol:
            self.write(sim_time, arrays_fn())
        elif not self.index_path.exists():
            write_pvd(self.index_path, self.frames)
        keep = {Path(f).name for _, f in self.frames}
        d = self.outdir / self.frames_dir
        for p in d.glob("frame_*.vtu"):
            if _FRAME_RE.fullmatch(p.name) and p.name not in keep:
                p.unlink(missing_ok=True)
