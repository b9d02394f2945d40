"""Bad input found by the third hostile-user sweep: each is one line on stderr naming the file (or option),
the field and the allowed range, exit 2, and nothing is written (no output file, no output folder)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from _scenarios import TWELVE_GRAINS_TOML
from typer.testing import CliRunner

from gravelbed.cli import app

runner = CliRunner()

_HEAD = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\n"
_BOX = "ITEM: BOX BOUNDS pp pp ff\n0 0.1\n0 0.1\n0 0.1\n"
_ATOMS = "ITEM: ATOMS id type x y z radius\n1 1 0.05 0.05 0.01 0.004\n2 1 0.03 0.03 0.03 0.004\n"


def _refused(args: list[str], *words: str) -> str:
    """Run ``gravelbed ARGS``; assert exit 2, one line on stderr holding ``words``, nothing on stdout."""
    r = runner.invoke(app, args)
    err = r.stderr.strip()
    assert r.exit_code == 2, (args, r.output, r.exception)
    assert r.stdout == "", (args, r.stdout)
    assert "Traceback" not in err and len(err.splitlines()) == 1, (args, err)
    for w in words:
        assert w in err, (args, err)
    return err


def _dump(tmp_path: Path, text: str, name: str = "in.dump") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -- gravelbed import ------------------------------------------------------------------------------------


def test_import_refuses_a_triclinic_box(tmp_path):
    tri = "ITEM: BOX BOUNDS xy xz yz pp pp ff\n0 0.1 0.01\n0 0.1 0\n0 0.1 0\n"
    dump = _dump(tmp_path, _HEAD + tri + _ATOMS)
    out = tmp_path / "s.h5"
    _refused(["import", str(dump), "-o", str(out)], "in.dump:5", "triclinic box", "orthogonal boxes only")
    assert not out.exists()


def test_import_refuses_a_column_named_twice(tmp_path):
    atoms = "ITEM: ATOMS id type x y z radius x\n" + (
        "1 1 0.05 0.05 0.01 0.004 0.07\n2 1 0.03 0.03 0.03 0.004 0.02\n"
    )
    dump = _dump(tmp_path, _HEAD + _BOX + atoms)
    out = tmp_path / "s.h5"
    _refused(["import", str(dump), "-o", str(out)], "in.dump:9", "column 'x' appears twice")
    assert not out.exists()


@pytest.mark.parametrize("density", ["-1", "0", "nan", "1e6"])
def test_import_density_is_an_option_with_a_range(tmp_path, density):
    dump = _dump(tmp_path, _HEAD + _BOX + _ATOMS)
    out = tmp_path / "s.h5"
    err = _refused(["import", str(dump), "-o", str(out), "--density", density], "--density", "(0, 100000]")
    assert "mass" not in err
    assert not out.exists()


@pytest.mark.parametrize("column,value", [("radius", "1e200"), ("radius", "inf"), ("diameter", "1e308")])
def test_import_a_huge_size_is_a_range_error_not_a_numpy_warning(tmp_path, column, value):
    atoms = f"ITEM: ATOMS id type x y z {column}\n1 1 0.05 0.05 0.01 {value}\n2 1 0.03 0.03 0.03 0.004\n"
    dump = _dump(tmp_path, _HEAD + _BOX + atoms)
    out = tmp_path / "s.h5"
    top = "5 m" if column == "radius" else "10 m"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _refused(["import", str(dump), "-o", str(out)], "in.dump", f"column {column!r}", f"≤ {top}")
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    assert not out.exists()


@pytest.mark.parametrize("name", ["x.txt", "x.dump", "x"])
def test_import_output_must_be_an_h5_snapshot(tmp_path, name):
    dump = _dump(tmp_path, _HEAD + _BOX + _ATOMS)
    _refused(["import", str(dump), "-o", str(tmp_path / name)], "must end in .h5 or .hdf5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.dump"]
    r = runner.invoke(app, ["import", str(dump), "-o", str(tmp_path / "ok.h5")])
    assert r.exit_code == 0 and (tmp_path / "ok.h5").is_file(), r.output


# -- --seed, baselines --frings-p-mm / --cpm-k -------------------------------------------------------------


def _seed_args(cmd: str, tmp_path: Path, seed: str) -> list[str]:
    data = tmp_path / "d.parquet"
    data.write_bytes(b"PAR1 (never read: the options are checked first)")
    return {
        "baselines": ["baselines", "--dataset", str(data), "-o", str(tmp_path / "out"), "--seed", seed],
        "train": ["train", str(data), "-o", str(tmp_path / "m.json"), "--seed", seed],
        "dataset": ["dataset", "--bridging", "b.h5", "--percolation", "p.h5", "-o", str(tmp_path / "out")]
        + ["--seed", seed],
        "reproduce": ["reproduce", "-o", str(tmp_path / "out"), "--seed", seed],
    }[cmd]


@pytest.mark.parametrize("cmd", ["baselines", "train", "dataset", "reproduce"])
@pytest.mark.parametrize("seed", ["-1", str(2**32)])
def test_a_seed_out_of_range_names_the_option_and_its_range(tmp_path, cmd, seed):
    _refused(_seed_args(cmd, tmp_path, seed), f"--seed = {seed}", "[0, 4294967295]")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.parquet"]  # no output folder or model


@pytest.mark.parametrize(
    "option,value", [("--frings-p-mm", "inf"), ("--frings-p-mm", "0"), ("--cpm-k", "inf"), ("--cpm-k", "nan")]
)
def test_baselines_wants_finite_positive_predictor_settings(tmp_path, option, value):
    args = _seed_args("baselines", tmp_path, "0") + [option, value]
    _refused(args, f"{option} = {value}", "must be a finite", "> 0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.parquet"]


# -- no output folder before the input is valid ------------------------------------------------------------


def test_demo_with_too_many_grains_makes_no_folder(tmp_path):
    from gravelbed.workflows.demo import run_demo

    out = tmp_path / "demo"
    _refused(["demo", "-o", str(out), "--grains", "200000000", "-q"], "--grains = 200000000", "100000000")
    assert not out.exists()
    with pytest.raises(ValueError, match="stages"):  # the domain call, without the CLI's check
        run_demo(out, grains=200_000_000)
    assert not out.exists()


def test_reproduce_with_a_bad_examples_scenario_makes_no_folder(tmp_path):
    from gravelbed.workflows.reproduce import SCALES

    examples = tmp_path / "examples"
    examples.mkdir()
    for name in SCALES["small"].values():
        if isinstance(name, str) and name.endswith(".toml"):
            (examples / name).write_text("junk = \n")
    out = tmp_path / "repro"
    _refused(["reproduce", "-o", str(out), "--examples", str(examples), "-q"], "not valid TOML")
    assert not out.exists()


def test_baselines_with_a_bad_split_makes_no_folder(tmp_path):
    from gravelbed.learn.toy import write_toy_dataset

    data = tmp_path / "toy.parquet"
    write_toy_dataset(data, classification=2, n_runs=3, planes=10, seed=1)
    out = tmp_path / "bl"
    _refused(["baselines", "--dataset", str(data), "-o", str(out), "--split", "nonsense"], "nonsense")
    assert not out.exists()


def test_output_path_drops_only_folders_that_do_not_exist(tmp_path, monkeypatch):
    from gravelbed.io.paths import output_path

    monkeypatch.chdir(tmp_path)
    assert output_path("sub/../pack2") == Path("pack2")
    assert output_path("a/b/../../c") == Path("c")
    assert output_path("sub/..") == Path(".")
    assert output_path("plain/out") == Path("plain/out")
    (tmp_path / "real" / "deep").mkdir(parents=True)
    (tmp_path / "link").symlink_to(tmp_path / "real" / "deep")
    assert output_path("link/../x") == Path("link/../x")  # '..' of a link is not the folder before it
    assert output_path("real/nope/../x") == Path("real/x")


def test_pack_makes_no_folder_that_the_path_only_passes_through(tmp_path, monkeypatch):
    from gravelbed import _dem

    monkeypatch.chdir(tmp_path)
    scenario = tmp_path / "s.toml"
    scenario.write_text(TWELVE_GRAINS_TOML)
    # refused under the output lock (no checkpoint to resume): the folder the lock made goes again
    _refused(["pack", str(scenario), "-o", "new", "--resume", "-q"], "no checkpoint to resume from")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    if not hasattr(_dem, "Simulation"):
        pytest.skip("gravelbed._dem not built")
    r = runner.invoke(app, ["pack", str(scenario), "-o", "sub/../pack2", "-q"])
    assert r.exit_code == 0, (r.output, r.exception)
    assert (tmp_path / "pack2" / "snapshot.h5").is_file()
    assert not (tmp_path / "sub").exists()


# -- plot gsd --n / --planes --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def profile(tmp_path_factory) -> Path:
    from _snapshots import five_grain_snapshot

    d = tmp_path_factory.mktemp("gsd")
    p = d / "p.parquet"
    r = runner.invoke(app, ["sections", str(five_grain_snapshot(d / "s.h5")), "-o", str(p), "--planes", "20"])
    assert r.exit_code == 0, r.output
    return p


@pytest.mark.parametrize(
    "args,words",
    [
        (["--n", "0"], ("--n = 0", "[1, 100000]")),
        (["--n", "-5"], ("--n = -5", "[1, 100000]")),
        (["--planes", "a,b"], ("--planes: 'a,b'", "plane indices")),
        (["--planes", "3,99"], ("--planes: [99] outside 0..19", "p.parquet")),
    ],
)
def test_plot_gsd_names_the_option_and_its_range(profile, tmp_path, args, words):
    out = tmp_path / "g.png"
    _refused(["plot", "gsd", str(profile), "-o", str(out), *args], *words)
    assert not out.exists()
    r = runner.invoke(app, ["plot", "gsd", str(profile), "-o", str(out), "--n", "3"])
    assert r.exit_code == 0 and out.is_file(), r.output


# -- numbers in messages: D50=16, never np.float64(16.0) ----------------------------------------------------


def test_percentile_errors_print_plain_numbers(tmp_path):
    import numpy as np

    from gravelbed.grains.sample import GrainSizeSample

    err = _refused(["predict", "--percentiles", "D10=16,D50=6"], "D10=16, D50=6")
    assert "np." not in err and "float64" not in err
    one = tmp_path / "one.csv"
    one.write_text("sample,D16,D50,D84\nA,,16,\nB,1,5,20\n")  # sample A gives only its D50
    err = _refused(["predict", "--sample", str(one)], "one.csv, sample 'A'", "got D50=16")
    assert "{" not in err and "np." not in err
    with pytest.raises(ValueError, match="got D50=16$"):
        GrainSizeSample.from_percentiles({np.float64(50.0): np.float64(16.0)})


# -- a blank mass cell in a sieve table ------------------------------------------------------------------


@pytest.mark.parametrize(
    "table,where",
    [
        ("Sieve size (mm),Mass retained (g)\n16,10\n8,\n4,30\npan,5\n", "row 2 below the header (size 8 mm)"),
        ("Sieve size (mm),Mass retained (g)\n16,10\n8,20\n4,30\npan,\n", "row 4 below the header (the pan)"),
        ("sample,Sieve size (mm),Mass retained (g)\nA,16,10\nA,8,20\nB,16,5\nB,8,\n", "sample 'B'"),
    ],
)
@pytest.mark.filterwarnings("ignore::gravelbed.grains.sample.GrainSizeWarning")
def test_a_blank_mass_cell_is_refused_not_read_as_zero(tmp_path, table, where):
    from gravelbed.io.samples import read_samples

    sieve = tmp_path / "sieve.csv"
    sieve.write_text(table)
    with pytest.raises(ValueError, match="write 0"):
        read_samples(sieve)
    out = tmp_path / "out.csv"
    _refused(["porosity", str(sieve), "-o", str(out)], "sieve.csv", "'Mass retained (g)'", where, "write 0")
    assert not out.exists()


@pytest.mark.filterwarnings("ignore::gravelbed.grains.sample.GrainSizeWarning")
def test_a_zero_or_a_dash_is_an_empty_sieve(tmp_path):
    from gravelbed.io.samples import read_samples

    zero, dash = tmp_path / "zero.csv", tmp_path / "dash.csv"
    zero.write_text("Sieve size (mm),Mass retained (g)\n16,10\n8,0\n4,30\npan,5\n")
    dash.write_text("Sieve size (mm),Mass retained (g)\n16,10\n8,-\n4,30\npan,5\n")
    (a,), (b,) = read_samples(zero), read_samples(dash)
    assert list(a.fractions) == list(b.fractions) and a.fractions[-2] == 0.0


def test_a_blank_mass_cell_of_a_workbook_is_refused(tmp_path):
    openpyxl = pytest.importorskip("openpyxl")
    from gravelbed.io.samples import read_samples

    wb = openpyxl.Workbook()
    ws = wb.active
    for row in (["Sieve size (mm)", "Mass retained (g)"], [16, 10], [8, None], [4, 30], ["pan", 5]):
        ws.append(row)
    path = tmp_path / "lab.xlsx"
    wb.save(path)
    with pytest.raises(ValueError, match=r"lab\.xlsx.*row 2 below the header \(size 8 mm\).*write 0"):
        read_samples(path)


# -- --level --------------------------------------------------------------------------------------------

_SIEVE = "Sieve size (mm),Mass retained (g)\n16,10\n8,40\n4,30\n2,15\nPan,5\n"


@pytest.mark.parametrize("level", ["0", "1", "-0.5", "16", "nan"])
def test_an_interval_level_outside_0_1_names_the_option(tmp_path, level):
    # 0 gave a zero-width interval and nan the calibrated level, silently; 16 a message without the option
    sieve = tmp_path / "sieve.csv"
    sieve.write_text(_SIEVE)
    _refused(["predict", "--percentiles", "D16=2,D50=8,D84=16", "--level", level], "--level = ", "(0, 1)")
    out = tmp_path / "p.csv"
    _refused(["porosity", str(sieve), "-o", str(out), "--level", level], "--level = ", "(0, 1)")
    html = tmp_path / "r.html"
    _refused(["report", str(sieve), "-o", str(html), "--level", level], "--level = ", "(0, 1)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sieve.csv"]


def test_the_model_refuses_an_interval_level_outside_0_1():
    from gravelbed.learn.portable import load_shipped_model

    m = load_shipped_model()
    for level in (0.0, 1.0, float("nan"), 16.0):
        with pytest.raises(ValueError, match=r"an interval level must be in \(0, 1\)"):
            m.interval_halfwidth(np.zeros(1), level=level, X=np.zeros((1, len(m.features))))


@pytest.mark.parametrize(
    "text,where,words",
    [
        (
            _HEAD.replace("NUMBER OF ATOMS", "NUMBER OF GRAINS") + _BOX + _ATOMS,
            "in.dump:3",
            "ITEM: NUMBER OF ATOMS",
        ),
        (_HEAD + _BOX.replace("BOX BOUNDS", "BOX") + _ATOMS, "in.dump:5", "ITEM: BOX BOUNDS"),
        (_HEAD + _BOX + _ATOMS.replace("ITEM: ATOMS", "ITEM: GRAINS"), "in.dump:9", "ITEM: ATOMS"),
    ],
)
def test_import_names_the_dump_header_line_it_expected(tmp_path, text, where, words):
    # these specific messages were replaced by "truncated or malformed dump header" (they are ValueErrors)
    dump = _dump(tmp_path, text)
    out = tmp_path / "s.h5"
    _refused(["import", str(dump), "-o", str(out)], where, f"expected '{words}")
    assert not out.exists()
