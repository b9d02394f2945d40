"""Cross-section porosity and grain-size profiles (gravelbed.analysis.sections): exact lattice values,
cylinder A_t, half-open cut interval, slab volumes, Delesse on random packings, dump independence, bad input.

Quadrature tolerance used below (mean over planes vs volume): for one sphere the planar solid area
f(u) = pi (r^2 - u^2)+ has |f''| = 2 pi on its support and a kink of 2 pi r at each end. The midpoint rule
with planes spaced h errs by at most J h^2 / 8 on a cell holding a kink of size J and by h^3 |f''| / 24 on
a smooth cell, so per sphere |error| <= 2 (2 pi r) h^2 / 8 + (2 r / h + 2) h^3 (2 pi) / 24 ~ (2/3) pi r
h^2, i.e. at most (h / r)^2 / 2 of its volume. Summed over the spheres: |mean planar solid fraction -
volumetric| <= phi (h/r_min)^2/2.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from gravelbed.analysis import sections as se
from gravelbed.analysis import slabs
from gravelbed.analysis import synthetic as sy
from gravelbed.io import tables
from gravelbed.io.dump import read_lammps_dump, write_lammps_dump
from gravelbed.io.load import load_snapshot
from gravelbed.snapshot import Container, Snapshot, SnapshotError

D = 0.01


def quad_tol(phi: float, h: float, r_min: float) -> float:
    return phi * (h / r_min) ** 2 / 2


# -------------------------------------------------------------------------------- closed-form pieces


def test_circle_rect_area_known_cases():
    r = 1.0
    assert se.circle_rect_area(0, 0, r, -2, 2, -2, 2) == pytest.approx(math.pi)
    assert se.circle_rect_area(0, 0, r, 0, 2, -2, 2) == pytest.approx(math.pi / 2)
    assert se.circle_rect_area(0, 0, r, 0, 2, 0, 2) == pytest.approx(math.pi / 4)
    assert se.circle_rect_area(0, 0, r, -3, -1.5, -2, 2) == pytest.approx(0.0, abs=1e-15)
    # circular segment of height 0.5: r^2 acos(0.5) - 0.5 sqrt(0.75)
    seg = math.acos(0.5) - 0.5 * math.sqrt(0.75)
    assert se.circle_rect_area(0, 0, r, 0.5, 5, -5, 5) == pytest.approx(seg, rel=1e-12)
    assert se.circle_rect_area(0, 0, r, -5, 5, -5, -0.5) == pytest.approx(seg, rel=1e-12)


def test_circle_rect_area_vs_grid():
    rng = np.random.default_rng(3)
    g = np.linspace(-2, 2, 2001)
    X, Y = np.meshgrid(g, g, indexing="ij")
    cell = (g[1] - g[0]) ** 2
    for _ in range(6):
        cx, cy = rng.uniform(-0.8, 0.8, 2)
        r = rng.uniform(0.3, 1.0)
        x0, y0 = rng.uniform(-1.2, 0, 2)
        x1, y1 = rng.uniform(0, 1.2, 2)
        inside = ((X - cx) ** 2 + (Y - cy) ** 2 < r * r) & (X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)
        assert se.circle_rect_area(cx, cy, r, x0, x1, y0, y1) == pytest.approx(inside.sum() * cell, abs=5e-3)


def test_circle_disc_area():
    assert se.circle_disc_area(0, 0, 1, 0, 0, 5) == pytest.approx(math.pi)
    assert se.circle_disc_area(0, 0, 5, 0, 0, 1) == pytest.approx(math.pi)
    assert se.circle_disc_area(0, 0, 1, 3, 0, 1) == 0.0
    # two unit circles at distance 1: lens 2 pi/3 - sqrt(3)/2
    assert se.circle_disc_area(0, 0, 1, 1, 0, 1) == pytest.approx(2 * math.pi / 3 - math.sqrt(3) / 2)


def test_sphere_slab_volume_closed_form_and_monte_carlo():
    r = 0.5
    assert slabs.sphere_slab_volume(0, r, -1, 1) == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-14)
    h = 0.2  # cap of height h: pi h^2 (3r - h) / 3
    assert slabs.sphere_slab_volume(0, r, r - h, 9) == pytest.approx(
        math.pi * h * h * (3 * r - h) / 3, rel=1e-13
    )
    assert slabs.sphere_slab_volume(0, r, 2, 3) == 0.0
    rng = np.random.default_rng(0)
    p = rng.uniform(-r, r, (400_000, 3))
    p = p[(p**2).sum(axis=1) < r * r]
    a, b = -0.1, 0.3
    mc = ((p[:, 2] >= a) & (p[:, 2] < b)).mean() * 4 / 3 * math.pi * r**3
    sd = math.sqrt(0.25 / len(p)) * 4 / 3 * math.pi * r**3
    assert slabs.sphere_slab_volume(0, r, a, b) == pytest.approx(mc, abs=4 * sd)


# -------------------------------------------------------------------------------- lattices


@pytest.mark.parametrize(
    "kind, offset, expected",
    [
        ("sc", 0.0, 1 - math.pi / 4),  # plane through the sphere centres
        ("sc", 0.5, 1.0),  # plane where the layers touch: every circle has D_ik = 0
        ("bcc", 0.0, 1 - 3 * math.pi / 16),  # (100) layer: one circle of radius a sqrt(3)/4 per a^2
        ("bcc", 0.25, 1 - math.pi / 4),  # between layers: two circles of r^2 = a^2/8
        ("fcc", 0.0, 1 - math.pi / 4),  # (100) layer: two circles of radius a/(2 sqrt 2) per a^2
        ("fcc", 0.125, 1 - 7 * math.pi / 32),  # two circles of r^2 = 7 a^2 / 64
    ],
)
@pytest.mark.parametrize("axis", ["z", "x", "y"])
def test_lattice_planar_porosity_exact(kind, offset, expected, axis):
    n = 3
    snap = sy.lattice_packing(kind, n, D)
    a = sy.lattice_constant(kind, D)
    shift = 0.5 if kind == "sc" else 0.25
    pos = (np.array([0, 1, 2]) + shift + offset) * a
    df = se.profile(snap, axis, positions=pos, surface=n * a)
    assert df["porosity"].to_numpy() == pytest.approx(np.full(3, expected), abs=1e-12)
    assert df["A_t"].to_numpy() == pytest.approx(np.full(3, (n * a) ** 2), rel=1e-14)


@pytest.mark.parametrize("kind", ["sc", "bcc", "fcc"])
def test_lattice_mean_over_planes_is_volumetric(kind):
    n, K = 3, 600  # 200 planes per lattice period
    snap = sy.lattice_packing(kind, n, D)
    a = sy.lattice_constant(kind, D)
    phi = sy.LATTICE_SOLID_FRACTION[kind]
    h = n * a / K
    for axis in ("z", "x"):
        df = se.profile(snap, axis, planes=K, bounds=(0, n * a), surface=n * a)
        err = abs(df["porosity"].mean() - (1 - phi))
        assert err <= quad_tol(phi, h, D / 2), (kind, axis, err)
    # the exact slab volumes give the lattice value to round-off
    slab = slabs.slab_profile(snap, edges=[0, a, 2 * a, 3 * a], surface=n * a)
    assert slab["porosity"].to_numpy() == pytest.approx(np.full(3, 1 - phi), abs=1e-12)


def test_lattice_surface_detected_exactly_for_sc():
    snap = sy.lattice_packing("sc", (3, 3, 4), D, images=False)
    g = se.bed_geometry(snap, surface_window=D)
    assert g.z_surface == pytest.approx(4 * D, abs=1e-4 * D)
    # the default x range then spans the whole lattice and A_t = width x height
    df = se.profile(snap, "x", planes=60, surface_window=D)
    assert df["A_t"].to_numpy() == pytest.approx(np.full(60, 3 * D * g.z_surface))
    assert df["porosity"].mean() == pytest.approx(1 - math.pi / 6, abs=2e-3)


def test_default_z_planes_are_midpoints_from_floor_to_surface():
    snap = sy.lattice_packing("sc", 2, D, images=False)
    df = se.profile(snap, "z", planes=4, surface=2 * D)
    assert df["location"].to_numpy() == pytest.approx((np.arange(4) + 0.5) * D / 2)
    assert list(df["plane"]) == [0, 1, 2, 3]
    assert (df["axis"] == "z").all()


# -------------------------------------------------------------------------------- cylinder


def _cyl_snapshot(pos, r, R=0.05, z_hi=0.1):
    c = Container(kind="cylinder", center=(0.0, 0.0), radius=R, z_lo=0.0, z_hi=z_hi)
    return sy.make_snapshot(np.atleast_2d(pos), np.atleast_1d(r), c)


def test_cylinder_z_planes_area_and_wall_clipping():
    R, r = 0.05, 0.01
    # one sphere inside, one poking through the wall (centre on the wall: half of every circle is inside)
    snap = _cyl_snapshot([[0.0, 0.0, 0.02], [R, 0.0, 0.05]], [r, r], R)
    df = se.profile(snap, "z", positions=[0.02, 0.05, 0.055], surface=0.09)
    assert df["A_t"].to_numpy() == pytest.approx(np.full(3, math.pi * R * R))
    lens = se.circle_disc_area(R, 0, r, 0, 0, R)
    assert df["A_s"].iloc[0] == pytest.approx(math.pi * r * r)
    assert df["A_s"].iloc[1] == pytest.approx(float(lens))
    rho = math.sqrt(r * r - 0.005**2)
    assert df["A_s"].iloc[2] == pytest.approx(float(se.circle_disc_area(R, 0, rho, 0, 0, R)))
    assert df["porosity"].iloc[0] == pytest.approx(1 - (r / R) ** 2)


def test_cylinder_x_planes_chord_width():
    R, zs = 0.05, 0.04
    snap = _cyl_snapshot([[0.0, 0.0, 0.02]], [0.01], R)
    xs = np.array([-0.049, -0.03, 0.0, 0.025, 0.0499])
    df = se.profile(snap, "x", positions=xs, surface=zs)
    chord = 2 * np.sqrt(R * R - xs**2)
    assert df["A_t"].to_numpy() == pytest.approx(chord * zs)
    assert df["A_s"].iloc[2] == pytest.approx(math.pi * 0.01**2)
    with pytest.raises(se.SectionsError, match="outside the bed"):
        se.profile(snap, "x", positions=[0.051], surface=zs)


def test_x_plane_clips_grains_above_the_surface():
    box = Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.1, 0.1))
    snap = sy.make_snapshot([[0.05, 0.05, 0.03]], [0.01], box)
    df = se.profile(snap, "x", positions=[0.05], surface=0.03)  # the surface through the centre
    assert df["A_s"].iloc[0] == pytest.approx(math.pi * 1e-4 / 2)
    assert df["A_t"].iloc[0] == pytest.approx(0.1 * 0.03)


# -------------------------------------------------------------------------------- eq. 5 interval


def test_sphere_cut_exactly_at_bottom_counts_and_at_top_does_not():
    box = Container(kind="box", lo=(0, 0, 0), hi=(1, 1, 1))
    snap = sy.make_snapshot([[0.5, 0.5, 0.5]], [0.25], box)  # bottom 0.25, top 0.75: exact binary fractions
    df = se.profile(snap, "z", positions=[0.25, 0.5, 0.75], surface=0.9, classify_by="both")
    assert list(df["n_cut"]) == [1, 1, 0]
    assert df["A_s"].to_numpy() == pytest.approx([0.0, math.pi / 16, 0.0], abs=1e-18)
    assert df["porosity"].to_numpy() == pytest.approx([1.0, 1 - math.pi / 16, 1.0])
    # a plane cutting nothing has undefined fractions (NaN), not zeros
    assert np.isnan(df["f1_sphere"].iloc[2])


# -------------------------------------------------------------------------------- classification


def test_classify_by_sphere_vs_section():
    box = Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.1, 0.1))
    # a 10 mm grain cut 4.9 mm from its centre: circle diameter 2 sqrt(25 - 24.01) = 1.99 mm (< 2 mm)
    snap = sy.make_snapshot([[0.05, 0.05, 0.05]], [0.005], box)
    df = se.profile(
        snap,
        "z",
        positions=[0.05 + 0.0049, 0.05],
        classify_by="both",
        class_edges_mm=[2.0, 8.0],
        surface=0.09,
    )
    assert df["f3_sphere"].to_numpy() == pytest.approx([1.0, 1.0])  # 10 mm >= 8 mm: class 3, both planes
    assert df["f1_section"].iloc[0] == pytest.approx(1.0)  # the paper's rule calls the cap fine
    assert df["fine_section"].iloc[0] == pytest.approx(1.0)
    assert df["fine_sphere"].iloc[0] == pytest.approx(0.0)
    assert df["f3_section"].iloc[1] == pytest.approx(1.0)  # through the centre D_ik = 10 mm
    # fractions of each plane sum to one
    f = df[[f"f{j}_sphere" for j in (1, 2, 3)]].to_numpy().sum(axis=1)
    assert f == pytest.approx([1.0, 1.0])


def test_fine_fraction_with_fines_between_edges():
    box = Container(kind="box", lo=(0, 0, 0), hi=(0.05, 0.05, 0.05))
    snap = sy.make_snapshot([[0.01, 0.01, 0.02], [0.03, 0.03, 0.02]], [0.0015 / 2, 0.003], box)
    df = se.profile(snap, "z", positions=[0.02], class_edges_mm=[1.0, 4.0], fines_mm=2.0, surface=0.04)
    a_f, a_c = math.pi * 0.00075**2, math.pi * 0.003**2
    assert df["fine_sphere"].iloc[0] == pytest.approx(a_f / (a_f + a_c))
    # 1.5 mm is in [1, 4), 6 mm in [4, inf): the fine edge at 2 mm is not a class edge and still exact
    assert df["f2_sphere"].iloc[0] == pytest.approx(a_f / (a_f + a_c))
    assert df["f3_sphere"].iloc[0] == pytest.approx(a_c / (a_f + a_c))
    ff = slabs.fine_fraction_profile(snap, positions=[0.02], surface=0.04)
    assert ff["fine"].iloc[0] == pytest.approx(a_f / (a_f + a_c))


# -------------------------------------------------------------------------------- random packings


@pytest.fixture(scope="module")
def rsa():
    rng = np.random.default_rng(11)
    d = sy.lognormal_diameters(400, 0.004, 1.4, rng, d_min=0.0025, d_max=0.008)
    return sy.random_packing(d, ((0, 0, 0), (0.04, 0.04, 0.04)), seed=5, max_attempts=200)


def test_rsa_has_no_overlaps(rsa):
    p, r = rsa.positions, rsa.radii
    d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2))
    gap = d - (r[:, None] + r[None, :])
    np.fill_diagonal(gap, 1.0)
    assert gap.min() >= 0
    assert ((p - r[:, None]) >= 0).all() and ((p + r[:, None]) <= 0.04).all()


def test_delesse_regular_planes(rsa):
    z0, z1, K = 0.005, 0.035, 750
    slab = slabs.slab_profile(rsa, edges=[z0, z1], surface=0.04)
    phi = 1 - slab["porosity"].iloc[0]
    df = se.profile(rsa, "z", planes=K, bounds=(z0, z1), surface=0.04)
    err = abs(df["porosity"].mean() - slab["porosity"].iloc[0])
    assert err <= quad_tol(phi, (z1 - z0) / K, rsa.radii.min())


def test_delesse_random_planes(rsa):
    """Uniformly random plane positions: the mean planar porosity estimates the volumetric one (4 sigma)."""
    rng = np.random.default_rng(2)
    pos = rng.uniform(0.0, 0.04, 400)
    df = se.profile(rsa, "z", positions=pos, surface=0.04)
    vol = slabs.slab_profile(rsa, edges=[0.0, 0.04], surface=0.04)["porosity"].iloc[0]
    sigma = df["porosity"].std(ddof=1) / math.sqrt(len(pos))
    assert abs(df["porosity"].mean() - vol) <= 4 * sigma
    # x-planes, surface at the box top: same volume, other direction
    dfx = se.profile(rsa, "x", positions=pos, surface=0.04)
    sx = dfx["porosity"].std(ddof=1) / math.sqrt(len(pos))
    assert abs(dfx["porosity"].mean() - vol) <= 4 * sx


def test_z_x_y_planes_see_the_same_bed(rsa):
    """With the detected surface, the means over z-, x- and y-planes all estimate the exact volume fraction of
    the region below the surface: A_t and the clipping at the surface describe the same region."""
    g = se.bed_geometry(rsa)
    vol = slabs.slab_profile(rsa, edges=[g.z_floor, g.z_surface])["porosity"].iloc[0]
    K = 400
    h = max(g.z_surface - g.z_floor, 0.04) / K
    for axis in ("z", "x", "y"):
        mean = se.profile(rsa, axis, planes=K)["porosity"].mean()
        assert abs(mean - vol) <= quad_tol(1 - vol, h, rsa.radii.min()), axis


def test_bulk_porosity_default_margins_are_twice_the_volume_weighted_d50(rsa):
    """What the docstring says (2 x d50, not d90): each default margin is 2 x the diameter that half of the
    solid volume is finer than."""
    d = 2 * rsa.radii
    d50, d90 = np.quantile(d, [0.5, 0.9], weights=d**3, method="inverted_cdf")
    assert d90 > 1.2 * d50  # the sizes differ enough to tell which one is used
    res = slabs.bulk_porosity(rsa, surface=0.04)
    assert res["wall_margin"] == pytest.approx(2 * d50, rel=1e-12)
    assert (res["z_lo"], res["z_hi"]) == pytest.approx((2 * d50, 0.04 - 2 * d50), rel=1e-12)


def test_bulk_porosity_vs_monte_carlo(rsa):
    res = slabs.bulk_porosity(rsa, wall_margin=0.006, top_margin=0.004, bottom_margin=0.003, surface=0.04)
    rng = np.random.default_rng(9)
    n = 200_000
    lo, hi = np.array([0.006, 0.006, 0.003]), np.array([0.034, 0.034, 0.036])
    q = lo + (hi - lo) * rng.random((n, 3))
    from scipy.spatial import cKDTree

    solid = np.zeros(n, dtype=bool)
    for hits in cKDTree(q).query_ball_point(rsa.positions, rsa.radii):
        solid[hits] = True
    mc = 1 - solid.mean()
    assert res["porosity"] == pytest.approx(mc, abs=4 * math.sqrt(mc * (1 - mc) / n))
    assert res["region_volume"] == pytest.approx(0.028 * 0.028 * 0.033)


def test_surface_of_a_random_bed_lies_in_the_top_layer(rsa):
    g = se.bed_geometry(rsa)
    tops = rsa.positions[:, 2] + rsa.radii
    assert np.quantile(tops, 0.5) < g.z_surface <= tops.max()


def test_chunking_gives_the_same_result(rsa, monkeypatch):
    ref = se.profile(rsa, "z", planes=300, classify_by="both", surface=0.04)
    monkeypatch.setattr(se, "PAIR_CHUNK", 997)
    got = se.profile(rsa, "z", planes=300, classify_by="both", surface=0.04)
    cols = [c for c in ref.columns if c != "axis"]
    np.testing.assert_allclose(got[cols].to_numpy(float), ref[cols].to_numpy(float), rtol=1e-12, atol=1e-15)


def test_unsorted_positions_keep_their_order(rsa):
    pos = np.array([0.03, 0.01, 0.02])
    a = se.profile(rsa, "z", positions=pos, surface=0.04)
    b = se.profile(rsa, "z", positions=np.sort(pos), surface=0.04)
    assert a["location"].tolist() == pos.tolist()
    assert a["porosity"].to_numpy() == pytest.approx(b["porosity"].to_numpy()[[2, 0, 1]])


# -------------------------------------------------------------------------------- engine independence


def test_same_numbers_from_a_lammps_dump(rsa, tmp_path):
    p = tmp_path / "bed.dump"
    write_lammps_dump(rsa, p)
    back = read_lammps_dump(p, container=rsa.container)
    a = se.profile(rsa, "z", planes=200, classify_by="both")
    b = se.profile(back, "z", planes=200, classify_by="both")
    cols = [c for c in a.columns if c != "axis"]
    np.testing.assert_allclose(b[cols].to_numpy(float), a[cols].to_numpy(float), rtol=1e-12)
    # a LIGGGHTS-style dump written independently (diameter column, other column order, box from the dump)
    q = tmp_path / "dump.liggghts"
    lines = ["ITEM: TIMESTEP", "1000", "ITEM: NUMBER OF ATOMS", str(len(rsa))]
    lines += ["ITEM: BOX BOUNDS ff ff ff", "0 0.04", "0 0.04", "0 0.04", "ITEM: ATOMS id type diameter z y x"]
    for i, (c, r) in enumerate(zip(rsa.positions, rsa.radii, strict=True)):
        lines.append(f"{i + 1} 1 {float(2 * r)!r} {float(c[2])!r} {float(c[1])!r} {float(c[0])!r}")
    q.write_text("\n".join(lines) + "\n")
    c = se.profile(load_snapshot(q), "z", planes=200, classify_by="both")
    np.testing.assert_allclose(c[cols].to_numpy(float), a[cols].to_numpy(float), rtol=1e-12)


# -------------------------------------------------------------------------------- I/O


def test_parquet_and_csv_round_trip_with_provenance(rsa, tmp_path):
    rsa.provenance["seed"] = 5
    df = se.profile(rsa, "z", planes=50, classify_by="both")
    out = tmp_path / "p.parquet"
    written = tables.write_profile(df, out, csv=True)
    assert out in written and (tmp_path / "p.csv") in written
    back = tables.read_profile(out)
    pd.testing.assert_frame_equal(back, df, check_like=False)
    meta = back.attrs["gravelbed"]
    assert meta["provenance"]["seed"] == 5 and meta["axis"] == "z"
    assert meta["classify_by"] == ["sphere", "section"]
    csv = tables.read_profile(tmp_path / "p.csv")
    assert csv["porosity"].to_numpy() == pytest.approx(df["porosity"].to_numpy())
    assert csv.attrs["gravelbed"]["n_spheres"] == len(rsa)


# -------------------------------------------------------------------------------- bad input


def _empty_snapshot():
    box = Container(kind="box", lo=(0, 0, 0), hi=(1, 1, 1))
    z = np.zeros((0, 3))
    return Snapshot(
        ids=np.zeros(0),
        types=np.zeros(0),
        positions=z,
        velocities=z,
        angular_velocities=z,
        radii=np.zeros(0),
        masses=np.zeros(0),
        container=box,
    )


def test_bad_inputs_raise_clear_errors(rsa):
    with pytest.raises(se.SectionsError, match="snapshot: it holds no grains"):
        se.profile(_empty_snapshot())
    with pytest.raises(se.SectionsError, match=r"positions: 1 plane\(s\) along z lie outside the bed"):
        se.profile(rsa, "z", positions=[0.02, 0.5])
    with pytest.raises(se.SectionsError, match="outside the bed"):
        se.profile(rsa, "x", positions=[-0.001])
    with pytest.raises(se.SectionsError, match="class_edges_mm: .* strictly increasing"):
        se.profile(rsa, class_edges_mm=[1.0, 4.0, 2.0])
    with pytest.raises(se.SectionsError, match="class_edges_mm"):
        se.profile(rsa, class_edges_mm=[])
    with pytest.raises(se.SectionsError, match="axis: 'w' is not allowed"):
        se.profile(rsa, "w")
    with pytest.raises(se.SectionsError, match="classify_by: 'circle'"):
        se.profile(rsa, classify_by="circle")
    with pytest.raises(se.SectionsError, match="planes: 0 must be an integer >= 1"):
        se.profile(rsa, planes=0)
    with pytest.raises(se.SectionsError, match="surface"):
        se.profile(rsa, surface=-1.0)
    with pytest.raises(se.SectionsError, match="wall_margin"):
        slabs.bulk_porosity(rsa, wall_margin=0.03)
    assert issubclass(se.SectionsError, ValueError)


def test_cli_sections(tmp_path, rsa):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    runner = CliRunner()
    snap = tmp_path / "bed.h5"
    rsa.save(snap)
    out = tmp_path / "prof.parquet"
    res = runner.invoke(
        app, ["sections", str(snap), "--axis", "x", "--planes", "40", "-o", str(out), "--csv"]
    )
    assert res.exit_code == 0, res.output
    assert len(tables.read_profile(out)) == 40 and (tmp_path / "prof.csv").exists()
    # not HDF5: clear error, exit 2, nothing written
    bad = tmp_path / "not.h5"
    bad.write_text("hello")
    out2 = tmp_path / "none.parquet"
    res = runner.invoke(app, ["sections", str(bad), "-o", str(out2)])
    assert res.exit_code == 2
    assert "HDF5" in res.output
    assert not out2.exists() and not list(tmp_path.glob("none*"))
    # bad class edges / planes outside: exit 2, nothing written
    res = runner.invoke(app, ["sections", str(snap), "-o", str(out2), "--class-edges", "2,1"])
    assert res.exit_code == 2 and "strictly increasing" in res.output and not out2.exists()
    with pytest.raises(SnapshotError):
        load_snapshot(bad)
