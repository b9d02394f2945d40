"""Counts on the command line have upper limits (a typo of 1e8 planes or threads hung the machine), and a
dataset table is checked column by column when it is read: a missing, non-numeric or non-finite column, or
a porosity outside 0–1, is one line naming the file and the column, exit 2 — not a KeyError traceback, and
not a model trained on strings or on porosity −5."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _snapshots import five_grain_snapshot
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.cli._options import MAX_HIDDEN, MAX_PLANES, MAX_THREADS
from gravelbed.io.tables import write_parquet
from gravelbed.learn.datasets import load_dataset

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


@pytest.mark.parametrize(
    "args,option",
    [
        (["sections", "s.h5", "-o", "p.parquet", "--planes", str(MAX_PLANES + 1)], "--planes"),
        (["dataset", "--bridging", "s.h5", "-o", "d", "--z-planes", str(MAX_PLANES + 1)], "--z-planes"),
        (["pack", "scenario.toml", "-o", "o", "--threads", str(MAX_THREADS + 1)], "--threads"),
        (["campaign", "design.toml", "-o", "o", "--threads", str(MAX_THREADS + 1)], "--threads"),
        (["train", "d.parquet", "-o", "m.json", "--hidden", str(MAX_HIDDEN + 1)], "--hidden"),
        (["reproduce", "-o", "o", "--z-planes", "0"], "--z-planes"),
    ],
)
def test_counts_above_the_limit_are_refused_before_anything_runs(tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (args, r.output)
    assert option in r.output
    assert list(tmp_path.iterdir()) == []


def _dataset(tmp_path, **columns):
    df = pd.DataFrame({"location": [0.01, 0.02, 0.03], "fine": [0.2, 0.3, 0.4], "porosity": [0.3, 0.35, 0.4]})
    for k, v in columns.items():
        if v is None:
            del df[k]
        else:
            df[k] = v
    p = tmp_path / "d.parquet"
    write_parquet(df, p, {"classification": 1, "feature_columns": ["location", "fine"]})
    return p


def test_a_valid_dataset_loads(tmp_path):
    df, meta = load_dataset(_dataset(tmp_path))
    assert len(df) == 3 and meta["feature_columns"] == ["location", "fine"]


@pytest.mark.parametrize(
    "tamper,words",
    [
        ({"porosity": None}, "column 'porosity' is missing"),
        ({"fine": None}, "column 'fine' is missing"),
        ({"fine": ["a", "b", "c"]}, "column 'fine' must be numeric"),
        ({"location": [0.0, np.nan, 0.1]}, "column 'location' row 1 is not finite"),
        ({"porosity": [0.3, -5.0, 0.4]}, "porosity row 1 = -5, allowed 0-1"),
    ],
)
def test_a_tampered_dataset_is_one_line_naming_file_and_column(tmp_path, tamper, words):
    p = _dataset(tmp_path, **tamper)
    with pytest.raises(ValueError, match=words):
        load_dataset(p)
    model = ROOT / "python" / "gravelbed" / "data" / "models" / "porosity-sample-v2.json"
    for args in (["train", str(p), "-o", str(tmp_path / "m.json")], ["evaluate", str(model), str(p)]):
        r = runner.invoke(app, args)
        err = r.stderr.strip()
        assert r.exit_code == 2, (args, r.output, r.exception)
        assert "Traceback" not in err and len(err.splitlines()) == 1, (args, err)
    assert not (tmp_path / "m.json").exists()


def test_a_given_surface_above_the_container_is_refused(tmp_path):
    snap = five_grain_snapshot(tmp_path / "s.h5", hi=(0.1, 0.1, 0.3))
    out = tmp_path / "p.parquet"
    r = runner.invoke(app, ["sections", str(snap), "-o", str(out), "--surface", "100"])
    err = r.stderr.strip()
    assert r.exit_code == 2 and "surface: 100.0 m is outside the bed" in err and "0.3 m" in err, err
    assert not out.exists()
    r = runner.invoke(app, ["sections", str(snap), "-o", str(out), "--surface", "0.3"])
    assert r.exit_code == 0, r.output


def test_an_output_suffix_that_does_not_match_the_format_is_refused(tmp_path):
    from gravelbed.io.tables import write_profile

    with pytest.raises(ValueError, match=r"must end in \.parquet or \.csv"):
        write_profile(pd.DataFrame({"location": [0.0], "porosity": [0.4]}), tmp_path / "s.txt")
    r = runner.invoke(app, ["export", "--format", "fortran", "-o", str(tmp_path / "x.c")])
    assert r.exit_code == 2 and "must end in one of .f90" in r.stderr, r.output
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("address", ["not a url", "tcp://<script>:99999", "tcp://host:0"])
def test_a_bad_scheduler_address_is_refused_before_the_campaign_folder_is_written(tmp_path, address):
    out = tmp_path / "c"
    design = ROOT / "examples" / "campaign_tiny.toml"
    r = runner.invoke(app, ["campaign", str(design), "-o", str(out), "--scheduler", address, "-q"])
    err = r.stderr.strip()
    assert r.exit_code == 2 and "tcp://HOST:PORT" in err and len(err.splitlines()) == 1, r.output
    assert not out.exists()


def test_validate_refuses_a_runs_folder_that_does_not_exist(tmp_path):
    r = runner.invoke(
        app, ["validate", "mcgeary", "-o", str(tmp_path / "v"), "--runs", str(tmp_path / "none")]
    )
    assert r.exit_code == 2 and "--runs" in r.stderr and "is not a folder" in r.stderr, r.output
