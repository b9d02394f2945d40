"""The paper's eight datasets (gravelbed.datasets): numbering, schema, split, by-packing split, CLI."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from gravelbed.analysis import sections as se
from gravelbed.analysis import slabs
from gravelbed.analysis import synthetic as sy
from gravelbed.learn import datasets as ds

BOX = ((0, 0, 0), (0.03, 0.03, 0.025))


@pytest.fixture(scope="module")
def beds():
    b = sy.layered_bed("bridging", BOX, n_gravel=60, n_fines=500, seed=1, max_attempts=100)
    p = sy.layered_bed("percolation", BOX, n_gravel=60, n_fines=500, seed=2, max_attempts=100)
    return b, p


@pytest.fixture(scope="module")
def built(beds, tmp_path_factory):
    out = tmp_path_factory.mktemp("datasets")
    paths = ds.build_datasets(*beds, out, seed=7)
    return out, paths


def test_eight_datasets_numbered_as_in_the_paper(built):
    out, paths = built
    assert sorted(paths) == list(range(1, 9))
    expect = {
        1: (1, "bridging", "z"),
        2: (2, "bridging", "z"),
        3: (1, "percolation", "z"),
        4: (2, "percolation", "z"),
        5: (1, "bridging", "x"),
        6: (2, "bridging", "x"),
        7: (1, "percolation", "x"),
        8: (2, "percolation", "x"),
    }
    index = json.loads((out / "index.json").read_text())
    for n, (c, regime, axis) in expect.items():
        df, meta = ds.load_dataset(paths[n])
        assert (meta["dataset"], meta["classification"], meta["regime"], meta["axis"]) == (n, c, regime, axis)
        assert index[str(n)]["file"] == f"dataset-{n}.parquet"
        assert len(df) == (500 if axis == "z" else 800)
        assert meta["target"] == "porosity" and meta["seed"] == 7


def test_schema_of_the_contract(built):
    _, paths = built
    df, meta = ds.load_dataset(paths[1])
    f9 = [f"f{j}" for j in range(1, 10)]
    assert list(df.columns) == ["run_id", "plane", "location", *f9, "porosity", "split"]
    assert meta["feature_columns"] == ["location", *f9]
    assert meta["class_edges_mm"] == [0.125, 0.25, 0.5, 1, 2, 4, 8, 16]
    assert pd.api.types.is_string_dtype(df["run_id"]) and df["plane"].dtype == np.int64
    assert set(meta) >= {
        "dataset",
        "classification",
        "axis",
        "regime",
        "feature_columns",
        "target",
        "class_edges_mm",
        "seed",
        "provenance",
    }
    s = df[f9].sum(axis=1).to_numpy()
    empty = df["porosity"].to_numpy() == 1.0  # planes cutting no grain: all fractions 0
    assert s[~empty] == pytest.approx(np.ones((~empty).sum())) and (s[empty] == 0).all()
    assert meta["empty_planes"] == empty.sum()
    df2, meta2 = ds.load_dataset(paths[2])
    assert list(df2.columns) == ["run_id", "plane", "location", "fine", "coarse", "porosity", "split"]
    assert meta2["class_edges_mm"] == [2.0]
    # classification 2 is classification 1 summed at 2 mm
    assert df2["fine"].to_numpy() == pytest.approx(df[f9[:5]].sum(axis=1).to_numpy())
    assert (df2["fine"] + df2["coarse"]).to_numpy()[~empty] == pytest.approx(np.ones((~empty).sum()))
    assert df2["porosity"].to_numpy() == pytest.approx(df["porosity"].to_numpy())


def test_split_80_20_seeded_and_shared_by_the_two_classifications(beds, built, tmp_path):
    _, paths = built
    for n, (n_train, n_test) in {1: (400, 100), 5: (640, 160)}.items():
        a, _ = ds.load_dataset(paths[n])
        b, _ = ds.load_dataset(paths[n + 1])
        assert (a["split"] == "train").sum() == n_train and (a["split"] == "test").sum() == n_test
        assert (a["split"] == b["split"]).all()
    # same seed -> same split; another seed -> another
    again = ds.build_datasets(*beds, tmp_path / "again", seed=7)
    other = ds.build_datasets(*beds, tmp_path / "other", seed=8)
    s0 = ds.load_dataset(paths[3])[0]["split"]
    assert (ds.load_dataset(again[3])[0]["split"] == s0).all()
    assert not (ds.load_dataset(other[3])[0]["split"] == s0).all()


def test_features_match_the_profile(beds, built):
    _, paths = built
    df, meta = ds.load_dataset(paths[7])
    prof = se.profile(beds[1], "x", planes=800, class_edges_mm=ds.C1_EDGES_MM)
    assert df["location"].to_numpy() == pytest.approx(prof["location"].to_numpy())
    assert df["porosity"].to_numpy() == pytest.approx(prof["porosity"].to_numpy())
    assert df["f5"].to_numpy() == pytest.approx(np.nan_to_num(prof["f5_sphere"].to_numpy()))
    assert meta["empty_planes"] == int((prof["n_cut"] == 0).sum()) > 0  # planes at the walls cut nothing
    assert df["run_id"].iloc[0] == "synthetic-percolation-2" == meta["run_id"]


def test_split_by_run_and_combine(beds, built, tmp_path):
    _, paths = built
    # a third packing with another run id
    extra = sy.layered_bed("bridging", BOX, n_gravel=60, n_fines=300, seed=3, max_attempts=100)
    p3 = ds.build_datasets(extra, beds[1], tmp_path / "third", z_planes=50, x_planes=50, seed=1)
    df, meta = ds.combine([paths[2], paths[4], p3[2]], test_fraction=0.34, seed=0)
    assert meta["split"]["method"] == "by-run" and len(meta["run_ids"]) == 3
    for _, g in df.groupby("run_id"):
        assert g["split"].nunique() == 1  # a packing never straddles the split
    assert set(df["split"]) == {"train", "test"}
    assert "split_random" in df.columns
    with pytest.raises(ValueError, match="at least 2 packings"):
        ds.split_by_run(ds.load_dataset(paths[1])[0])
    with pytest.raises(ValueError, match="mix classifications"):
        ds.combine([paths[1], paths[2]])


def _profiles_written_and_read(snap, folder, z_planes, x_planes):
    """The sections stage's profile files of one packing (sphere and section at once), read back."""
    from gravelbed.io.tables import read_profile, write_profile

    profs = {}
    for axis, n in (("z", z_planes), ("x", x_planes)):
        prof = se.profile(
            snap,
            axis=axis,
            planes=n,
            classify_by=("sphere", "section"),
            class_edges_mm=ds.C1_EDGES_MM,
            fines_mm=ds.C2_EDGE_MM,
        )
        path = folder / f"profile_{axis}.parquet"
        write_profile(prof, path)
        profs[axis] = read_profile(path)
    return ds.PackingProfiles(ds.run_id_of(snap), profs)


def test_datasets_from_the_profile_files_are_the_datasets_of_the_snapshots(beds, built, tmp_path):
    """The reproduction's datasets stage reads the profile files. By sphere the files are byte-identical to
    those computed from the snapshots; by section every column but the porosity is, and the porosity differs
    in the last bits only (measured: 1.5 eps): the profile sums a plane's solid area over the classes of its
    first classification (sphere), a section-only profile over the section classes."""
    out, paths = built  # build_datasets(*beds, seed=7): sphere, 500 z- and 800 x-planes
    for r in "bp":
        (tmp_path / r).mkdir()
    packs = [_profiles_written_and_read(b, tmp_path / r, 500, 800) for b, r in zip(beds, "bp", strict=True)]
    new = ds.datasets_from_profiles(*packs, tmp_path / "sphere", seed=7)
    assert sorted(new) == sorted(paths)
    for n in paths:
        assert new[n].read_bytes() == paths[n].read_bytes(), f"dataset-{n}"
    assert (tmp_path / "sphere" / "index.json").read_bytes() == (out / "index.json").read_bytes()

    old = ds.build_datasets(*beds, tmp_path / "old-section", seed=7, classify_by="section")
    new = ds.datasets_from_profiles(*packs, tmp_path / "section", seed=7, classify_by="section")
    worst = 0.0
    for n in old:
        (a, ma), (b, mb) = ds.load_dataset(old[n]), ds.load_dataset(new[n])
        assert ma == mb and list(a.columns) == list(b.columns)
        rest = [c for c in a.columns if c != "porosity"]
        pd.testing.assert_frame_equal(a[rest], b[rest], check_exact=True)
        pa, pb = a["porosity"].to_numpy(), b["porosity"].to_numpy()
        worst = max(worst, float(np.abs(pa - pb).max()))
    eps = np.finfo(float).eps  # porosity = 1 - A_s/A_t: rounding of the sum shows on the scale of 1
    assert 0 < worst <= 4 * eps, f"porosity differs by {worst / eps} eps"


def test_profiles_of_other_classes_are_refused(beds, tmp_path):
    snap = beds[0]
    wrong = {a: se.profile(snap, a, planes=20, class_edges_mm=(1.0, 2.0)) for a in ("z", "x")}
    good = _profiles_written_and_read(beds[1], tmp_path, 20, 20)  # its run_id: percolation's
    with pytest.raises(ValueError, match="bridging z-profile of .*class edges"):
        ds.datasets_from_profiles(ds.PackingProfiles("b", wrong), good, tmp_path / "x")
    with pytest.raises(ValueError, match="percolation x-profile of .*missing"):
        ds.datasets_from_profiles(good, ds.PackingProfiles("p", {"z": good.profiles["z"]}), tmp_path / "x")
    with pytest.raises(ValueError, match="same run_id"):
        ds.datasets_from_profiles([good, good], good, tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_random_split_counts():
    s = ds.random_split(500, seed=0)
    assert (s == "test").sum() == 100
    assert (ds.random_split(500, seed=0) == s).all()
    with pytest.raises(ValueError, match="test_fraction"):
        ds.random_split(10, 0, test_fraction=1.5)


def test_errors_write_nothing(beds, tmp_path):
    empty = sy.make_snapshot(np.zeros((0, 3)), np.zeros(0), beds[0].container)
    out = tmp_path / "none"
    with pytest.raises(se.SectionsError, match="no grains"):
        ds.build_datasets(beds[0], empty, out)
    assert not out.exists()
    with pytest.raises(ValueError, match="classify_by"):
        ds.build_datasets(beds[0], beds[1], out, classify_by="circle")
    with pytest.raises(FileNotFoundError):
        ds.load_dataset(tmp_path / "missing.parquet")


def test_cli_dataset(beds, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    b, p = tmp_path / "b.h5", tmp_path / "p.h5"
    beds[0].save(b)
    beds[1].save(p)
    out = tmp_path / "dsets"
    res = CliRunner().invoke(
        app,
        [
            "dataset",
            "--bridging",
            str(b),
            "--percolation",
            str(p),
            "-o",
            str(out),
            "--z-planes",
            "50",
            "--x-planes",
            "80",
            "--classify-by",
            "section",
        ],
    )
    assert res.exit_code == 0, res.output
    df, meta = ds.load_dataset(out / "dataset-8.parquet")
    assert len(df) == 80 and meta["classify_by"] == "section"
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    res = CliRunner().invoke(
        app, ["dataset", "--bridging", str(bad), "--percolation", str(p), "-o", str(tmp_path / "x")]
    )
    assert res.exit_code == 2 and "HDF5" in res.output and not (tmp_path / "x").exists()


def test_layered_beds_put_the_fines_where_the_regime_says(beds):
    upper = []
    for snap in beds:
        fines = snap.types == 1
        assert fines.sum() == 500 and (~fines).sum() >= 20
        z = snap.positions[:, 2]
        mid = 0.5 * (z[~fines].min() + z[~fines].max())
        upper.append((z[fines] > mid).mean())
        slab = slabs.slab_profile(snap, slabs=4)
        assert slab["porosity"].between(0, 1).all()
    # bridging: fines in a layer below the top (e-folding 2 gravel diameters, 25 mm bed);
    # percolation: from the floor up
    assert upper[0] > 0.55 and upper[1] < 0.3


@pytest.fixture(scope="module")
def packing_files(beds, tmp_path_factory):
    """Two packings per regime saved as snapshots: the module's beds and two more (other seeds)."""
    d = tmp_path_factory.mktemp("packings")
    more = [sy.layered_bed(r, BOX, n_gravel=60, n_fines=300, seed=s, max_attempts=100)
            for r, s in (("bridging", 3), ("percolation", 4))]  # fmt: skip
    files = {}
    for regime, snaps in (("bridging", (beds[0], more[0])), ("percolation", (beds[1], more[1]))):
        files[regime] = []
        for k, snap in enumerate(snaps):
            files[regime].append(d / f"{regime}-{k}.h5")
            snap.save(files[regime][-1])
    return files


@pytest.fixture(scope="module")
def two_packing_datasets(packing_files, tmp_path_factory):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    out = tmp_path_factory.mktemp("two")
    args = ["dataset", "-o", str(out), "--z-planes", "40", "--x-planes", "40"]
    for regime, files in packing_files.items():
        for f in files:
            args += [f"--{regime}", str(f)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return out


def test_cli_dataset_of_several_packings_writes_each_rows_run_id(packing_files, two_packing_datasets):
    from gravelbed.snapshot import Snapshot

    for n, (_, regime, _) in ds.DATASETS.items():
        df, meta = ds.load_dataset(two_packing_datasets / f"dataset-{n}.parquet")
        ids = [ds.run_id_of(Snapshot.load(f)) for f in packing_files[regime]]
        assert len(set(ids)) == 2 and meta["run_ids"] == ids
        assert df.groupby("run_id", sort=False).size().to_dict() == {i: 40 for i in ids}


def test_adding_a_packing_keeps_the_first_packings_split(beds, tmp_path):
    extra = sy.layered_bed("bridging", BOX, n_gravel=60, n_fines=300, seed=3, max_attempts=100)
    one = ds.build_datasets(beds[0], beds[1], tmp_path / "one", z_planes=40, x_planes=40, seed=2)
    two = ds.build_datasets([beds[0], extra], beds[1], tmp_path / "two", z_planes=40, x_planes=40, seed=2)
    a, b = ds.load_dataset(one[1])[0], ds.load_dataset(two[1])[0]
    assert (b["split"].iloc[:40].to_numpy() == a["split"].to_numpy()).all()


def test_the_same_packing_twice_is_refused(beds, tmp_path):
    with pytest.raises(ValueError, match="bridging: packings 1 and 2 have the same run_id"):
        ds.build_datasets([beds[0], beds[0]], beds[1], tmp_path / "x", z_planes=20, x_planes=20)
    assert not (tmp_path / "x").exists()


def test_cli_train_split_by_packing_puts_no_run_id_on_both_sides(two_packing_datasets, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    data = two_packing_datasets / "dataset-2.parquet"
    model = tmp_path / "m.json"
    args = ["train", str(data), "-o", str(model), "--split", "packing", "--ensemble", "1", "--max-iter", "40"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    runs = json.loads(model.read_text())["run_ids"]
    assert runs["train"] and runs["test"] and not set(runs["train"]) & set(runs["test"])
    assert sorted(runs["train"] + runs["test"]) == sorted(ds.load_dataset(data)[1]["run_ids"])


def test_cli_train_split_by_packing_of_one_packing_names_dataset_and_field(built, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    _, paths = built
    model = tmp_path / "m.json"
    res = CliRunner().invoke(app, ["train", str(paths[2]), "-o", str(model), "--split", "packing"])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert str(paths[2]) in res.output and "run_id" in res.output and "≥ 2 packings" in res.output
    assert not model.exists()
