"""No command replaces its own input: ``-o`` naming an input file (by name, symbolic or hard link) exits 2
with one line naming both, and the input keeps its bytes (gravelbed.io.atomic.protect_inputs, held by every
command through the CLI's one error path)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from _snapshots import five_grain_snapshot
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.io.atomic import atomic_write_many, atomic_write_text, protect_inputs

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _cases(tmp_path: Path):
    sample = tmp_path / "sample.csv"
    shutil.copy(ROOT / "examples" / "samples" / "sieve_example.csv", sample)
    layers = tmp_path / "layers.csv"
    shutil.copy(ROOT / "examples" / "layers" / "three_layer_bed.csv", layers)
    model = tmp_path / "model.json"
    shutil.copy(ROOT / "python" / "gravelbed" / "data" / "models" / "porosity-sample-v2.json", model)
    snap = five_grain_snapshot(tmp_path / "snap.h5")
    linked = tmp_path / "linked.h5"
    os.link(snap, linked)
    parquet_link = tmp_path / "snap_link.parquet"
    os.link(snap, parquet_link)
    symlinked = tmp_path / "symlinked.c"
    symlinked.symlink_to(model)
    f90_link = tmp_path / "model_link.f90"
    os.link(model, f90_link)
    return [
        (["porosity", str(sample), "-o", str(sample)], sample),
        (["sections", str(snap), "-o", str(parquet_link)], snap),
        (["export", str(snap), "--format", "vtk", "-o", str(linked)], snap),
        (["export", "--model", str(model), "--format", "fortran", "-o", str(f90_link)], model),
        (["export", str(model), "--format", "c", "-o", str(symlinked)], model),
        (["model-input", str(layers), "--model", "gaia", "-o", str(layers)], layers),
    ]


def test_an_output_over_an_input_is_refused_and_the_input_kept(tmp_path):
    for args, victim in _cases(tmp_path):
        before = victim.read_bytes()
        r = runner.invoke(app, args)
        err = r.stderr.strip()
        assert r.exit_code == 2, (args, r.output, r.exception)
        assert "is an input of this command" in err and len(err.splitlines()) == 1, (args, err)
        assert victim.read_bytes() == before, args
        assert not list(tmp_path.glob(".*.tmp")), args


def test_a_dataset_is_not_replaced_by_the_model_trained_on_it(tmp_path):
    import pandas as pd

    d = tmp_path / "d.parquet"
    pd.DataFrame({"a": [0.1, 0.2], "porosity": [0.3, 0.4]}).to_parquet(d)
    before = d.read_bytes()
    r = runner.invoke(app, ["train", str(d), "-o", str(d)])
    assert r.exit_code == 2, r.output
    assert d.read_bytes() == before


def test_protect_inputs_refuses_before_writing_and_only_inside(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("input")
    with protect_inputs([a, None, tmp_path / "missing.txt"]):
        with pytest.raises(ValueError, match="a.txt: is an input"):
            atomic_write_text(a, "output")
        # all or nothing: the other file of the set is not written either
        with pytest.raises(ValueError, match="is an input"):
            atomic_write_many(
                [(b, lambda t: Path(t).write_text("x")), (a, lambda t: Path(t).write_text("y"))]
            )
        assert not b.exists()
        atomic_write_text(tmp_path / "missing.txt", "a new file is fine")
    assert a.read_text() == "input"
    atomic_write_text(a, "outside the block a write is allowed")
    assert a.read_text().startswith("outside")


def test_a_glob_protects_the_files_it_matches(tmp_path):
    a = tmp_path / "s1.csv"
    a.write_text("x")
    with protect_inputs([tmp_path / "s*.csv"]), pytest.raises(ValueError, match="is an input"):
        atomic_write_text(a, "y")


def test_every_output_is_checked_before_the_first_is_written(tmp_path):
    # porosity wrote -o and only then refused --json naming the input; infiltration-profile wrote --csv and
    # only then refused --plot's suffix
    sample = tmp_path / "sample.csv"
    shutil.copy(ROOT / "examples" / "samples" / "sieve_example.csv", sample)
    mine = tmp_path / "mine.csv"
    mine.write_text("the user's own table\n")
    r = runner.invoke(app, ["porosity", str(sample), "-o", str(mine), "--json", str(sample)])
    assert r.exit_code == 2 and "is an input of this command" in r.stderr, r.output
    snap = five_grain_snapshot(tmp_path / "snap.h5")
    r = runner.invoke(
        app, ["infiltration-profile", str(snap), "--plot", str(tmp_path / "f.txt"), "--csv", str(mine)]
    )
    assert r.exit_code == 2 and "--plot" in r.stderr and ".png" in r.stderr, r.output
    assert mine.read_text() == "the user's own table\n"


def test_demo_does_not_replace_a_users_scenario_in_its_folder(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "scenario.toml").write_text("# my own scenario\n")
    r = runner.invoke(app, ["demo", "-o", str(out), "--grains", "50", "-q", "--threads", "1"])
    assert r.exit_code == 2 and "is not a demo scenario" in r.stderr, r.output
    assert (out / "scenario.toml").read_text() == "# my own scenario\n"
    assert sorted(p.name for p in out.iterdir()) == ["scenario.toml"]


def test_ctrl_c_names_resume_only_where_a_command_can_resume(capsys):
    import typer

    from gravelbed.cli._app import guard

    def interrupt():
        raise KeyboardInterrupt

    with pytest.raises(typer.Exit) as e:
        guard(interrupt)  # report, validate, porosity ...: nothing to resume
    assert e.value.exit_code == 2
    err = capsys.readouterr().err
    assert "interrupted" in err and "nothing was replaced" in err and "--resume" not in err
    with pytest.raises(typer.Exit):
        guard(interrupt, interrupted="interrupted (resume with --resume from the last checkpoint)")
    assert "--resume" in capsys.readouterr().err
