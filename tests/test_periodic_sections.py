"""Sections and bulk porosity of a laterally periodic box are exact: a lattice whose spheres straddle the
seams (centred on the faces x = 0 and y = 0 of the period) gives the infinite-lattice values, each sphere
counted once with its parts on both sides of the seam, and no wall zone is cut off on a periodic axis.

References (closed form, touching spheres of diameter d = lattice constant a for simple cubic): the solid
area fraction of a plane at distance u from a layer of centres is pi (r^2 - u^2) / a^2 (|u| < r); the
solid fraction of whole layers is pi/6. Tolerance 1e-12 (round-off: every area and volume here is closed
form). Without the periodic flag the same spheres lose their halves beyond the faces (the negative control
shows the analysis would then be off by more than 0.05).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gravelbed.analysis import sections, slabs
from gravelbed.analysis.bed import interior_porosity
from gravelbed.analysis.synthetic import lattice_packing
from gravelbed.engines import peers
from gravelbed.snapshot import Container, Snapshot

D = 0.01
A = D  # simple cubic, touching
R = D / 2


def _planar(u):
    """Solid area fraction of a plane at distance u from the nearest layer of a simple cubic lattice."""
    u = np.abs((np.asarray(u) + A / 2) % A - A / 2)
    return np.where(u < R, math.pi * (R * R - u * u) / (A * A), 0.0)


def _lattice(periodic=("x", "y")):
    # shift 0 on x and y: centres on the seams (x = 0 = L, y = 0 = L); 0.5 on z: layers fill [0, 5a]
    return lattice_packing("sc", cells=(4, 3, 5), diameter=D, shift=(0.0, 0.0, 0.5), periodic=periodic)


def test_lattice_straddles_the_seams():
    snap = _lattice()
    assert snap.container.periodic == ("x", "y")
    assert len(snap) == 4 * 3 * 5  # one sphere per cell: none duplicated at the seam
    p = snap.positions
    assert (p[:, 0] == 0.0).sum() == 3 * 5 and (p[:, 1] == 0.0).sum() == 4 * 5


@pytest.mark.parametrize("axes", [("x", "y"), ("x",), ("y",)])
def test_z_sections_exact(axes):
    snap = _lattice(axes)
    if "x" not in axes or "y" not in axes:
        # the non-periodic axis has walls: spheres must lie between them, so shift that axis by a/2
        sh = [0.0 if ax in axes else 0.5 for ax in "xy"] + [0.5]
        snap = lattice_packing("sc", cells=(4, 3, 5), diameter=D, shift=sh, periodic=axes)
    z = np.linspace(0.001, 0.049, 37)
    df = sections.profile(snap, "z", positions=z, surface=5 * A)
    np.testing.assert_allclose(df["porosity"], 1.0 - _planar(z - A / 2), atol=1e-12)
    np.testing.assert_allclose(df["A_t"], 0.04 * 0.03, rtol=1e-12)


def test_x_and_y_sections_exact():
    snap = _lattice()
    for ax, length in (("x", 0.04), ("y", 0.03)):
        s = np.linspace(0.0, length, 23, endpoint=False) + 1e-4
        df = sections.profile(snap, ax, positions=s, surface=5 * A)
        np.testing.assert_allclose(df["porosity"], 1.0 - _planar(s), atol=1e-12)


def test_bulk_and_slab_porosity_exact():
    snap = _lattice()
    # slab [a, 4a] of whole layers: pi/6 whatever the wall margin (no walls on periodic axes)
    for wm in (None, 0.0, 0.005):
        b = slabs.bulk_porosity(snap, wall_margin=wm, bottom_margin=A, top_margin=A, surface=5 * A)
        assert b["porosity"] == pytest.approx(1.0 - math.pi / 6, abs=1e-12)
        assert b["region_volume"] == pytest.approx(0.04 * 0.03 * 3 * A, rel=1e-12)
    sl = slabs.slab_profile(snap, edges=[0.0, A / 2, A, 3 * A], surface=5 * A)
    half = 1.0 - math.pi / 6  # half a layer: half of each sphere
    np.testing.assert_allclose(sl["porosity"], [half, half, half], atol=1e-12)
    assert interior_porosity(snap, margin=A) == pytest.approx(1.0 - math.pi / 6, abs=1e-12)


def test_only_x_periodic_interior_porosity():
    snap = lattice_packing("sc", cells=(4, 3, 5), diameter=D, shift=(0.0, 0.5, 0.5), periodic=("x",))
    # y has walls: a margin of a from them keeps whole cells; x spans the period
    assert interior_porosity(snap, margin=A) == pytest.approx(1.0 - math.pi / 6, abs=1e-12)
    b = slabs.bulk_porosity(snap, wall_margin=A, bottom_margin=A, top_margin=A, surface=5 * A)
    assert b["porosity"] == pytest.approx(1.0 - math.pi / 6, abs=1e-12)


def test_bed_metrics_sample_the_whole_period():
    # point sampling (not exact): the 37 x 37 x nz grid (37: not commensurate with the 4 cells) gives
    # 0.4756 against 0.4764; the same grid with the old wall margin (no periodicity) gives 0.464
    snap = lattice_packing("sc", cells=(4, 4, 8), diameter=D, shift=(0.0, 0.0, 0.5), periodic=("x", "y"))
    m = peers.bed_metrics(snap.positions, snap.radii, snap.container, margin_grains=1.0, n_lateral=37)
    assert m["porosity"] == pytest.approx(1.0 - math.pi / 6, abs=0.003)


def test_without_the_periodic_flag_the_seam_spheres_are_halved():
    snap = _lattice()
    walled = Snapshot(
        **{**snap.__dict__, "container": Container(kind="box", lo=(0, 0, 0), hi=(0.04, 0.03, 0.05))}
    )
    b = slabs.bulk_porosity(walled, wall_margin=0.0, bottom_margin=A, top_margin=A, surface=5 * A)
    assert b["porosity"] > 1.0 - math.pi / 6 + 0.05


def test_snapshot_records_periodicity(tmp_path):
    snap = _lattice(("y",))
    snap.save(tmp_path / "s.h5")
    back = Snapshot.load(tmp_path / "s.h5")
    assert back.container.periodic == ("y",)
    walled = lattice_packing("sc", cells=2, diameter=D)
    walled.save(tmp_path / "w.h5")
    assert Snapshot.load(tmp_path / "w.h5").container.periodic == ()
    # an old file without the attribute reads as not periodic
    import h5py

    with h5py.File(tmp_path / "s.h5", "a") as f:
        del f["container"].attrs["periodic"]
    assert Snapshot.load(tmp_path / "s.h5").container.periodic == ()


def test_dump_round_trip_keeps_periodicity(tmp_path):
    from gravelbed.io.dump import read_lammps_dump, write_lammps_dump

    snap = _lattice(("x",))
    write_lammps_dump(snap, tmp_path / "a.dump")
    assert "ITEM: BOX BOUNDS pp ff ff" in (tmp_path / "a.dump").read_text()
    assert read_lammps_dump(tmp_path / "a.dump").container.periodic == ("x",)
    write_lammps_dump(lattice_packing("sc", cells=2, diameter=D), tmp_path / "b.dump")
    assert read_lammps_dump(tmp_path / "b.dump").container.periodic == ()
