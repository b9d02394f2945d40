"""Snapshot I/O: HDF5 round trip (exact), atomic writes, clear errors, LAMMPS dump and VTK."""

import math

import h5py
import numpy as np
import pytest

from gravelbed.analysis.bed import bed_top, equivalent_bed_height, interior_porosity
from gravelbed.io.atomic import atomic_path
from gravelbed.io.dump import read_lammps_dump, write_lammps_dump
from gravelbed.io.vtk import write_vtk
from gravelbed.snapshot import Container, Snapshot, SnapshotError

BOX = Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.08, 0.3))
CYL = Container(kind="cylinder", center=(0.0, 0.0), radius=0.09, z_lo=0.0, z_hi=0.7, open_top=False)


def make(n=50, seed=0, container=BOX) -> Snapshot:
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.001, 0.005, n)
    return Snapshot(
        ids=np.arange(1, n + 1, dtype=np.uint64) * 3,
        types=rng.integers(0, 3, n).astype(np.uint32),
        positions=rng.random((n, 3)) * 0.05,
        velocities=rng.normal(size=(n, 3)),
        angular_velocities=rng.normal(size=(n, 3)),
        radii=r,
        masses=2350 * 4 / 3 * math.pi * r**3,
        container=container,
        time=1.2345678901234567,
        provenance={"seed": 3, "engine": "test", "scenario": {"a": [1, 2]}, "step": 17},
    )


def assert_same(a: Snapshot, b: Snapshot):
    for f in ("ids", "types", "positions", "velocities", "angular_velocities", "radii", "masses"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and np.array_equal(x, y), f


@pytest.mark.parametrize("container", [BOX, CYL], ids=["box", "cylinder"])
def test_hdf5_round_trip_exact(tmp_path, container):
    s = make(container=container)
    p = tmp_path / "s.h5"
    s.save(p)
    t = Snapshot.load(p)
    assert_same(s, t)
    assert t.container == container
    assert t.time == s.time
    assert t.provenance == s.provenance
    assert len(t) == 50 and np.array_equal(t.diameters, 2 * s.radii)
    assert [q.name for q in tmp_path.iterdir()] == ["s.h5"]  # no temporary left behind


def test_empty_snapshot_round_trip(tmp_path):
    s = make(n=0)
    s.save(tmp_path / "e.h5")
    assert len(Snapshot.load(tmp_path / "e.h5")) == 0


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    p = tmp_path / "s.h5"
    make().save(p)
    before = p.read_bytes()
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_bytes(b"partial")
            raise RuntimeError("crash")
    assert p.read_bytes() == before
    assert [q.name for q in tmp_path.iterdir()] == ["s.h5"]


def test_load_errors(tmp_path):
    with pytest.raises(SnapshotError, match="no such file"):
        Snapshot.load(tmp_path / "missing.h5")
    txt = tmp_path / "notes.h5"
    txt.write_text("hello")
    with pytest.raises(SnapshotError, match="not an HDF5 file"):
        Snapshot.load(txt)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(SnapshotError, match="not a gravelbed snapshot"):
        Snapshot.load(other)
    p = tmp_path / "s.h5"
    make().save(p)
    with h5py.File(p, "a") as f:
        del f["particles/radius"]
    with pytest.raises(SnapshotError, match="missing field.*/particles/radius"):
        Snapshot.load(p)


def test_shape_checked():
    with pytest.raises(SnapshotError, match=r"positions has shape \(3,\), expected \(1, 3\)"):
        Snapshot(
            ids=[1], types=[0], positions=[0, 0, 0], velocities=np.zeros((1, 3)),
            angular_velocities=np.zeros((1, 3)), radii=[1.0], masses=[1.0], container=BOX,
        )  # fmt: skip


def test_container_area():
    assert BOX.cross_section_area() == pytest.approx(0.008)
    assert CYL.cross_section_area() == pytest.approx(math.pi * 0.09**2)
    with pytest.raises(SnapshotError):
        Container(kind="sphere")


def test_lammps_dump_round_trip(tmp_path):
    s = make()
    p = tmp_path / "d.dump"
    write_lammps_dump(s, p)
    text = p.read_text().splitlines()
    assert text[0] == "ITEM: TIMESTEP" and text[1] == "17"
    assert text[8].startswith("ITEM: ATOMS id type x y z vx vy vz radius")
    assert int(text[9].split()[1]) == s.types[0] + 1  # LAMMPS types are 1-based
    t = read_lammps_dump(p, container=BOX)
    assert_same(s, t)
    t2 = read_lammps_dump(p)  # container from the box bounds
    assert t2.container.lo == BOX.lo and t2.container.hi == BOX.hi


def test_lammps_dump_any_column_order_diameter_and_frames(tmp_path):
    p = tmp_path / "liggghts.dump"
    frame = (
        "ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n"
        "0 0.1\n0 0.1\n0 0.2\nITEM: ATOMS diameter z y x type id\n"
        "0.008 {z} 0.02 0.03 2 7\n0.004 0.05 0.04 0.06 1 5\n"
    )
    p.write_text(frame.format(ts=0, z=0.1) + frame.format(ts=1000, z=0.01))
    s = read_lammps_dump(p, dt=1e-5)
    assert list(s.ids) == [5, 7]  # sorted by id
    assert list(s.types) == [0, 1]
    assert np.allclose(s.radii, [0.002, 0.004])
    assert np.allclose(s.positions[1], [0.03, 0.02, 0.01])  # the last frame
    assert s.time == pytest.approx(0.01)
    assert np.all(s.velocities == 0)
    assert s.masses[1] == pytest.approx(2350 * 4 / 3 * math.pi * 0.004**3)
    first = read_lammps_dump(p, frame=0)
    assert first.positions[1, 2] == pytest.approx(0.1)


def test_lammps_dump_scaled_coordinates(tmp_path):
    p = tmp_path / "s.dump"
    p.write_text(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp ff\n"
        "-0.1 0.1\n0 0.2\n0 1\nITEM: ATOMS id type xs ys zs radius\n1 1 0.5 0.25 0.1 0.01\n"
    )
    s = read_lammps_dump(p)
    assert np.allclose(s.positions[0], [0.0, 0.05, 0.1])


def test_lammps_dump_errors(tmp_path):
    p = tmp_path / "bad.dump"
    p.write_text(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n"
        "0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n1 1 0 0 0\n"
    )
    with pytest.raises(SnapshotError, match="lacks column.*radius"):
        read_lammps_dump(p)
    p.write_text("hello\n")
    with pytest.raises(SnapshotError, match="expected 'ITEM: TIMESTEP'"):
        read_lammps_dump(p)
    p.write_text(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n"
        "0 1\n0 1\n0 1\nITEM: ATOMS id type x y z radius\n1 1 0 0 0 1\n"
    )
    with pytest.raises(SnapshotError, match="announces 3 atoms but has 1"):
        read_lammps_dump(p)


def test_vtk_polydata(tmp_path):
    s = make(n=5)
    p = tmp_path / "s.vtk"
    write_vtk(s, p)
    lines = p.read_text().splitlines()
    assert lines[0].startswith("# vtk DataFile Version")
    assert lines[2] == "ASCII" and lines[3] == "DATASET POLYDATA"
    assert lines[4] == "POINTS 5 double"
    pts = np.array([[float(x) for x in ln.split()] for ln in lines[5:10]])
    assert np.array_equal(pts, s.positions)
    assert lines[10] == "VERTICES 5 10"
    i = lines.index("SCALARS radius double 1")
    assert np.array_equal(np.array(lines[i + 2 : i + 7], dtype=float), s.radii)
    assert "POINT_DATA 5" in lines and "VECTORS velocity double" in lines
    assert "SCALARS id unsigned_long 1" in lines and "SCALARS type int 1" in lines


def test_interior_porosity_simple_cubic_lattice():
    """Spheres of radius a/2 on a cubic lattice of spacing a: porosity 1 − π/6 exactly."""
    a = 0.01
    g = (np.arange(10) + 0.5) * a
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    n = len(pos)
    c = Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.1, 0.2))
    s = Snapshot(
        ids=np.arange(n), types=np.zeros(n), positions=pos, velocities=np.zeros((n, 3)),
        angular_velocities=np.zeros((n, 3)), radii=np.full(n, a / 2), masses=np.ones(n), container=c,
    )  # fmt: skip
    assert bed_top(s) == pytest.approx(0.1)
    # a margin that cuts through sphere centres (boundary spheres computed on a grid)
    assert interior_porosity(s, margin=0.015) == pytest.approx(1 - math.pi / 6, abs=0.005)
    assert interior_porosity(s, margin=0.02) == pytest.approx(1 - math.pi / 6, abs=0.005)
    assert equivalent_bed_height(s, 1 - math.pi / 6) == pytest.approx(0.1)
