"""One error path: every user error of every command exits 2 with one line on stderr naming the file (and
the field), nothing on stdout, no traceback; Ctrl-C during start-up is one line too."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from _snapshots import five_grain_snapshot
from typer.testing import CliRunner

from gravelbed.cli import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _model(tmp_path, name="model.json", **tamper) -> Path:
    doc = {
        "format": "gravelbed-fnn",
        "format_version": 1,
        "input_schema": {"features": ["f1", "f2"], "fraction_features": ["f1", "f2"]},
        "scaler": {"mean": [0.5, 0.5], "scale": [0.2, 0.2]},
        "target": {"mean": 0.4, "scale": 0.05},
        "members": [{"W1": [[0.1, 0.2], [0.3, 0.4]], "b1": [0.0, 0.0], "W2": [0.5, 0.5], "b2": 0.0}],
        "training_range": {"min": [0.0, 0.0], "max": [1.0, 1.0]},
    }
    doc.update(tamper)
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def _snapshot(tmp_path) -> Path:
    return five_grain_snapshot(tmp_path / "s.h5")


def _cases(tmp_path):
    bad_toml = tmp_path / "bad.toml"
    bad_toml.write_text(
        '[container]\nkind = "box"\nsize = [0.1, 0.1, nan]\n'
        '[[stages]]\ntype = "insert"\ngsd = { kind = "uniform", d = 0.008 }\ncount = 5\n'
    )
    not_h5 = tmp_path / "notes.h5"
    not_h5.write_text("not hdf5")
    empty_dump = tmp_path / "e.dump"
    empty_dump.write_text("")
    not_parquet = tmp_path / "d.parquet"
    not_parquet.write_bytes(b"PAR1 broken")
    nan_model = _model(tmp_path, "nan_model.json", target={"mean": float("nan"), "scale": 0.05})
    snap = _snapshot(tmp_path)
    a_file = tmp_path / "afile"
    a_file.write_text("a file of the user's, not a folder")
    garbled = tmp_path / "garbled.csv"
    garbled.write_bytes(bytes(range(128, 256)) * 20)
    no_location = tmp_path / "no_location.csv"
    no_location.write_text("a,porosity\n1,0.3\n")
    scenario = ROOT / "examples" / "pour_uniform_small.toml"
    return [
        (["pack", str(scenario), "-o", str(a_file)], "afile: is a file, where a folder is needed"),
        (["pack", str(scenario), "-o", str(a_file / "sub")], "afile: is a file"),
        (["plot", "profile", str(garbled), "-o", str(tmp_path / "g.png")], "garbled.csv: not a readable"),
        (["plot", "profile", str(no_location), "-o", str(tmp_path / "g.png")], "column 'location'"),
        (["pack", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "o")], "missing.toml"),
        (["pack", str(bad_toml), "-o", str(tmp_path / "o")], "container.size[2]"),
        (["info", str(not_h5)], "notes.h5"),
        (["export", str(not_h5), "--format", "vtk", "-o", str(tmp_path / "x.vtk")], "notes.h5"),
        (["export", str(nan_model), "--format", "c", "-o", str(tmp_path / "g.c")], "target.mean"),
        (["export", str(nan_model), "--format", "fortran", "-o", str(tmp_path / "g.f90")], "nan_model.json"),
        (["import", str(empty_dump), "-o", str(tmp_path / "i.h5")], "e.dump"),
        (["predict", "--model", str(nan_model), "--fractions", "0.5,0.5"], "target.mean"),
        (["predict", "--model", str(_model(tmp_path)), "--fractions", "0.5,x"], "--fractions"),
        (["evaluate", str(_model(tmp_path)), str(not_parquet)], "d.parquet"),
        (["sections", str(not_h5), "-o", str(tmp_path / "p.parquet")], "notes.h5"),
        (
            [
                "export",
                str(snap),
                "--format",
                "vtk",
                "-o",
                str(tmp_path / "sub" / "x.vtk"),
                "--default-location",
                "1",
            ],
            "--default-location",
        ),
    ]


def test_every_user_error_is_one_line_on_stderr_exit_2(tmp_path):
    for args, words in _cases(tmp_path):
        r = runner.invoke(app, args)
        assert r.exit_code == 2, (args, r.output, r.exception)
        assert r.stdout == "", (args, r.stdout)
        err = r.stderr.strip()
        assert words in err, (args, err)
        assert "Traceback" not in err and len(err.splitlines()) == 1, (args, err)
        assert not any(p.suffix in (".vtk", ".c", ".h", ".f90") for p in tmp_path.iterdir()), args


_INTERRUPT = """
import sys
class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == "gravelbed.cli.sections":  # a command group the CLI imports at start-up
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
from gravelbed.cli import main
main()
"""


def test_ctrl_c_during_start_up_is_one_line():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run(
        [sys.executable, "-c", _INTERRUPT, "--help"], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "interrupted during start-up" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_help_still_works_in_a_subprocess():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run(
        [sys.executable, "-m", "gravelbed.cli", "--help"], capture_output=True, text=True, env=env
    )
    assert r.returncode == 0 and "pack" in r.stdout


@pytest.mark.parametrize(
    "args,words",
    [
        (
            ["pack", "s.toml", "-o", "out", "--threads", "5000"],
            "'--threads': Input should be less than or equal to 1024",
        ),
        (["sections", "s.h5", "--planes", "abc"], "'--planes': Input should be a valid integer"),
        (["pack"], "Missing argument 'scenario'"),
        (["nosuch"], "No such command 'nosuch'"),
        (["info", "s.h5", "--no-such-option"], "No such option: --no-such-option"),
    ],
)
def test_command_line_errors_are_one_line_on_stderr_exit_2(tmp_path, args, words):
    # typer's own parsing errors (ranges, types, missing or unknown names) printed a usage line, a hint and
    # an error box; the console script now gives them the one line of every other user error
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run(
        [sys.executable, "-m", "gravelbed.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
    )
    err = r.stderr.strip()
    assert r.returncode == 2 and r.stdout == "", (args, r.stdout, err)
    assert "Traceback" not in err and len(err.splitlines()) == 1, (args, err)
    assert err.startswith("error: ") and words in err and "--help)" in err, (args, err)
    assert list(tmp_path.iterdir()) == [], args


def test_no_arguments_still_print_the_help():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    r = subprocess.run(
        [sys.executable, "-m", "gravelbed.cli"], capture_output=True, text=True, env=env, timeout=120
    )
    assert r.returncode == 2 and r.stdout.count("Usage:") == 1 and "pack" in r.stdout, r.stdout
    assert r.stderr == ""


@pytest.mark.parametrize("cmd", ["train", "baselines"])
def test_plugin_commands_are_guarded(tmp_path, cmd):
    bad = tmp_path / "d.parquet"
    bad.write_bytes(b"not parquet")
    if cmd == "train":
        args = [cmd, str(bad), "-o", str(tmp_path / "out.json")]
    else:
        args = [cmd, "--dataset", str(bad), "-o", str(tmp_path / "out")]
    r = runner.invoke(app, args)
    assert r.exit_code == 2 and "d.parquet" in r.stderr and r.stdout == "", (r.output, r.exception)
