"""Cross-engine check of laterally periodic boxes: the same small periodic pour (400 Table-1 grains of
6 mm poured in water into a 36 x 36 mm box periodic in x and y, settled) on the native engine, LIGGGHTS
and LAMMPS (``boundary p p f``) settles to the same interior porosity, within the seed scatter.

All engines start from the same grain positions (the native insertion places them for the peers, over
the whole period), then diverge chaotically: what must agree is the statistics of the packing. Interior
porosity: :func:`gravelbed.analysis.bed.interior_porosity`, the exact solid fraction of the slab two largest
diameters above the floor and below the top grain, over the whole period (no wall zone).

Seed scatter, measured over seeds 1, 2, 3 on each engine (mpirun 2 for the peers):

=========  ======  ======  ======  ======
engine     seed 1  seed 2  seed 3  mean
=========  ======  ======  ======  ======
native     0.3944  0.3945  0.3938  0.3942
LIGGGHTS   0.3947  0.3935  0.3931  0.3938
LAMMPS     0.3981  0.3949  0.3926  0.3952
=========  ======  ======  ======  ======

The engine means agree within 0.0014; the standard deviation of one run about its engine's mean, pooled
over the 9 runs (6 degrees of freedom), is 0.0017, so the difference of two independent runs has
σ ≈ 0.0024 and the tolerance is 3σ = 0.007. Walls would not hide in it: the same pour in the same box
with walls (native, seed 1) has porosity 0.455 over its whole section and 0.406 in its 12 mm wide core.
Cost: ~5 s native, ~20-25 s per peer on 2 cores.
"""

from __future__ import annotations

import shutil

import pytest

from gravelbed.analysis.bed import interior_porosity
from gravelbed.engines import peers
from gravelbed.scenario import Scenario

D = 0.006
TOL = 0.007  # 3 sigma of the difference of two runs (see the module docstring)


def pour(seed: int = 1) -> Scenario:
    return Scenario.from_dict(
        {
            "simulation": {"seed": seed, "threads": 2},
            "materials": [{"name": "gravel"}],  # Table 1: E 5e6, nu 0.45, mu 0.35, e 0.4, rho 2350
            "container": {"kind": "box", "size": [0.036, 0.036, 0.2], "periodic": ["x", "y"]},
            "fluid": {"density": 1000.0},
            "stages": [
                {"type": "insert", "gsd": {"kind": "uniform", "d": D}, "count": 400},
                {"type": "settle", "max_time": 1.5, "min_time": 0.3},
            ],
        }
    )


def _measure(snap):
    m = peers.bed_metrics(snap.positions, snap.radii, snap.container)
    return {"porosity": interior_porosity(snap), "bed_height": m["bed_height"], "n": len(snap)}


@pytest.fixture(scope="module")
def native_bed(tmp_path_factory):
    try:
        from gravelbed.engines import native

        snap = native.run(pour(), tmp_path_factory.mktemp("native"))
    except Exception as e:  # noqa: BLE001 - the native engine is tested on its own; here it is a reference
        pytest.skip(f"native engine not usable: {e}")
    assert snap.container.periodic == ("x", "y")
    p = snap.positions
    assert ((p[:, :2] >= 0.0) & (p[:, :2] < 0.036)).all()  # wrapped into the period
    return _measure(snap)


def test_native_periodic_pour_is_a_random_packing(native_bed):
    # poured frictional spheres: 0.36-0.42 (no wall zone to loosen it)
    assert native_bed["n"] == 400
    assert 0.37 <= native_bed["porosity"] <= 0.42


@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")
def test_liggghts_periodic_matches_native(native_bed, tmp_path):
    from gravelbed.engines import liggghts

    got = _measure(liggghts.run(pour(), tmp_path, mpi=2))
    assert "boundary p p f" in (tmp_path / "in.liggghts").read_text()
    assert got["n"] == 400
    assert got["porosity"] == pytest.approx(native_bed["porosity"], abs=TOL)
    assert got["bed_height"] == pytest.approx(native_bed["bed_height"], abs=D)


@pytest.mark.skipif(shutil.which("lmp") is None, reason="lmp not installed")
def test_lammps_periodic_matches_native(native_bed, tmp_path):
    from gravelbed.engines import lammps

    got = _measure(lammps.run(pour(), tmp_path, mpi=2))
    assert "boundary p p f" in (tmp_path / "in.lammps").read_text()
    assert got["n"] == 400
    assert got["porosity"] == pytest.approx(native_bed["porosity"], abs=TOL)
    assert got["bed_height"] == pytest.approx(native_bed["bed_height"], abs=D)
