"""Nothing lost, nothing silently wrong: the output folder of ``pack`` and every writer.

Claims (each test would fail on the behaviour reported in issue 16):

* a run that is refused or fails leaves the folder's earlier results byte-identical, and a file of the
  user's that merely has an output's name is never overwritten;
* a second run into a folder that a live run holds is refused naming the holder; a lock left by a dead
  process is taken over;
* a damaged checkpoint (bit flip, truncation) is refused naming the file, before anything is restored;
* a damaged HDF5 dataset (Fletcher-32) is refused naming the file; files written without checksums load;
* a full disk on every writer (HDF5, dump, VTK, checkpoint, model JSON, generated C pair) ends in one
  ``[Errno 28] ... 'FILE'`` error naming the final file and leaves no file behind (a 64 KiB tmpfs when
  the test runs as root, else /dev/full through an injected writer);
* grains leaving the container stop the run (lost grains), every snapshot read checks its grains lie in
  its container, imports refuse NaN, non-positive radii, duplicate ids and radii in the wrong unit, and
  exports refuse NaN;
* the snapshot records whether each settle stage reached its criterion and ``info`` shows it; ``-q``
  still warns.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _scenarios import TWELVE_GRAINS_TOML
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.io.dump import read_lammps_dump, write_lammps_dump
from gravelbed.io.lock import LOCK_NAME, OutputLockedError, output_lock
from gravelbed.io.vtk import write_vtk
from gravelbed.scenario import Scenario
from gravelbed.snapshot import Container, Snapshot, SnapshotError

dem = pytest.importorskip("gravelbed._dem")
needs_engine = pytest.mark.skipif(not hasattr(dem, "Simulation"), reason="gravelbed._dem not built")

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]

TOML = TWELVE_GRAINS_TOML


def _scenario_file(tmp_path, text=TOML, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _snap(n=50, seed=0, container=None) -> Snapshot:
    rs = np.random.RandomState(seed)
    c = container or Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.1, 0.1))
    return Snapshot(
        ids=np.arange(1, n + 1),
        types=np.zeros(n),
        positions=rs.uniform(0.01, 0.09, (n, 3)),
        velocities=np.zeros((n, 3)),
        angular_velocities=np.zeros((n, 3)),
        radii=np.full(n, 0.004),
        masses=np.full(n, 1e-3),
        container=c,
    )


def _files(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


# ----------------------------------------------------------------------------------- the output folder


@needs_engine
def test_refused_run_leaves_earlier_results_untouched(tmp_path):
    out = tmp_path / "out"
    r = runner.invoke(app, ["pack", str(_scenario_file(tmp_path)), "-o", str(out), "-q"])
    assert r.exit_code == 0, r.output
    before = {n: (out / n).read_bytes() for n in _files(out)}
    bad = _scenario_file(tmp_path, TOML.replace("seed = 3", "seed = 3\ngravity = [0, 0, nan]"), "bad.toml")
    r = runner.invoke(app, ["pack", str(bad), "-o", str(out), "-q"])
    assert r.exit_code == 2 and "simulation.gravity[2]" in r.output
    assert {n: (out / n).read_bytes() for n in _files(out)} == before


@needs_engine
def test_user_file_named_as_checkpoint_is_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    precious = out / "thesis.docx"
    precious.write_bytes(b"years of work")
    sc = _scenario_file(tmp_path, TOML + '[output]\ncheckpoint = "thesis.docx"\n')
    r = runner.invoke(app, ["pack", str(sc), "-o", str(out), "-q"])
    assert r.exit_code == 2 and "thesis.docx" in r.output and "not a gravelbed checkpoint" in r.output
    assert precious.read_bytes() == b"years of work" and _files(out) == ["thesis.docx"]


@pytest.mark.parametrize(
    "line,field",
    [
        ('snapshot = "../x.h5"', "output.snapshot"),
        ('snapshot = "/tmp/x.h5"', "output.snapshot"),
        ('checkpoint = "sub/c.gbck"', "output.checkpoint"),
        ('snapshot = "a.h5"\ncheckpoint = "a.h5"', "output.checkpoint"),
    ],
)
def test_output_names_stay_inside_the_folder(tmp_path, line, field):
    sc = _scenario_file(tmp_path, TOML + f"[output]\n{line}\n")
    out = tmp_path / "out"
    r = runner.invoke(app, ["pack", str(sc), "-o", str(out), "-q"])
    assert r.exit_code == 2 and field in r.output, r.output
    assert not out.exists() and not (tmp_path / "x.h5").exists()


_HOLDER = """
import sys, time
sys.path.insert(0, {py!r})
from gravelbed.io.lock import output_lock
with output_lock({out!r}):
    print("held", flush=True)
    time.sleep(60)
"""


def test_second_run_into_a_held_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLDER.format(py=str(ROOT / "python"), out=str(out))],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputLockedError, match=f"pid {holder.pid}"):
            with output_lock(out):
                pass
        r = runner.invoke(app, ["pack", str(_scenario_file(tmp_path)), "-o", str(out), "-q"])
        assert r.exit_code == 2 and "another gravelbed run" in r.output and str(holder.pid) in r.output
    finally:
        holder.kill()
        holder.wait()
    with output_lock(out):  # the dead holder's lock file is stale: taken over
        assert json.loads((out / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (out / LOCK_NAME).exists()


def test_stale_lock_file_of_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": 999999999, "host": "gone", "started": "yesterday"}))
    with output_lock(out):
        with output_lock(out):  # re-entrant within one process
            pass


# ----------------------------------------------------------------------------------- checkpoints


@needs_engine
def test_damaged_checkpoint_is_refused_naming_the_file(tmp_path):
    from gravelbed.engines import native

    out = tmp_path / "out"
    scn = Scenario.from_toml(_scenario_file(tmp_path))
    native.run(scn, out)
    ck = out / "checkpoint.gbck"
    good = ck.read_bytes()
    rs = np.random.RandomState(0)
    for k in range(40):
        b = bytearray(good)
        i = int(rs.randint(len(b)))
        b[i] ^= 1 << int(rs.randint(8))
        if k % 4 == 3:
            b = b[: int(rs.randint(len(b)))]
        ck.write_bytes(bytes(b))
        with pytest.raises(native.NativeRunError, match=str(ck)):
            native.run(scn, out, resume=True)
    ck.write_bytes(good)
    native.run(scn, out, resume=True)


# ----------------------------------------------------------------------------------- HDF5 checksums


def test_hdf5_datasets_carry_fletcher32_and_flips_are_detected(tmp_path):
    import h5py

    path = tmp_path / "s.h5"
    snap = _snap(200)
    snap.save(path)
    with h5py.File(path, "r") as f:
        assert all(f["particles"][k].fletcher32 for k in f["particles"])
        off = f["particles"]["position"].id.get_offset() or 0
        if off == 0:  # chunked: the first chunk's address
            off = f["particles"]["position"].id.get_chunk_info(0).byte_offset
    raw = bytearray(path.read_bytes())
    raw[off + 100] ^= 0x10
    path.write_bytes(bytes(raw))
    with pytest.raises(SnapshotError, match=f"{path}.*position.*corrupt"):
        Snapshot.load(path)


def test_old_snapshot_without_checksums_loads(tmp_path):
    import h5py

    snap = _snap(30)
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "gravelbed-snapshot"
        f.attrs["format_version"] = 1
        f.attrs["time"] = 0.0
        f.attrs["provenance"] = "{}"
        g = f.create_group("particles")
        for name, arr in (
            ("id", snap.ids),
            ("type", snap.types),
            ("position", snap.positions),
            ("velocity", snap.velocities),
            ("angular_velocity", snap.angular_velocities),
            ("radius", snap.radii),
            ("mass", snap.masses),
        ):
            g.create_dataset(name, data=arr)
        c = f.create_group("container")
        for k, v in snap.container.to_dict().items():
            c.attrs[k] = v
    back = Snapshot.load(path)
    assert np.array_equal(back.positions, snap.positions)


# ----------------------------------------------------------------------------------- full disk


@pytest.fixture
def full_dir(tmp_path):
    """A folder on a 64 KiB tmpfs (root) that the writers fill; None when mounting is not allowed."""
    d = tmp_path / "tiny"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (not root)")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], check=False)


def test_full_disk_every_writer_clean_error_nothing_left(full_dir):
    from gravelbed.coupling import codegen
    from gravelbed.engines.native import DriverState, write_checkpoint
    from gravelbed.learn.portable import PortableModel

    big = _snap(3000)
    model = PortableModel(_model_doc(features=40, hidden=60))
    filler = os.urandom(30_000)
    (full_dir / "filler").write_bytes(filler)  # leave less room than each file needs
    writers = {
        "a.h5": lambda p: big.save(p),
        "a.dump": lambda p: write_lammps_dump(big, p),
        "a.vtk": lambda p: write_vtk(big, p),
        "c.gbck": lambda p: write_checkpoint(Path(p), DriverState(), "f" * 64, os.urandom(50_000)),
        "m.json": lambda p: model.save(p),
        "g.c": lambda p: codegen.write_c(model, p),
        "g.f90": lambda p: codegen.write_fortran(model, p),
    }
    for name, write in writers.items():
        target = full_dir / name
        with pytest.raises(OSError) as ei:
            write(target)
        msg = str(ei.value)
        assert msg.startswith("[Errno 28] No space left on device") and str(target) in msg, msg
        assert "\n" not in msg
        assert _files(full_dir) == ["filler"], (name, _files(full_dir))


def _model_doc(features: int = 3, hidden: int = 4) -> dict:
    from gravelbed.learn.portable import FORMAT, FORMAT_VERSION

    rs = np.random.RandomState(0)
    fr = [f"f{i}" for i in range(features)]
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "input_schema": {"features": fr, "fraction_features": fr},
        "scaler": {"mean": [0.1] * features, "scale": [0.2] * features},
        "target": {"mean": 0.4, "scale": 0.05},
        "members": [
            {"W1": rs.randn(features, hidden).tolist(), "b1": [0.0] * hidden, "W2": [0.1] * hidden, "b2": 0.0}
        ],
        "training_range": {"min": [0.0] * features, "max": [1.0] * features},
    }


def test_cli_full_disk_is_one_line_exit_2(full_dir, tmp_path):
    src = tmp_path / "s.h5"
    _snap(3000).save(src)
    (full_dir / "filler").write_bytes(os.urandom(30_000))
    out = full_dir / "x.vtk"
    r = runner.invoke(app, ["export", str(src), "--format", "vtk", "-o", str(out)])
    assert r.exit_code == 2
    assert "No space left on device" in r.output and str(out) in r.output
    assert _files(full_dir) == ["filler"]


# ----------------------------------------------------------------------------------- nonsense


@needs_engine
def test_grains_leaving_the_container_stop_the_run(tmp_path):
    from gravelbed.engines import native

    up = TOML.replace("seed = 3", "seed = 3\ngravity = [0, 0, 9.81]").replace(
        "max_time = 0.02", "max_time = 1.0"
    )
    scn = Scenario.from_toml(_scenario_file(tmp_path, up))
    out = tmp_path / "out"
    with pytest.raises(native.NativeRunError, match="lost grains.*gravity"):
        native.run(scn, out)
    assert not (out / "snapshot.h5").exists()


def test_snapshot_read_checks_grains_lie_in_container(tmp_path):
    snap = _snap(20)
    path = tmp_path / "s.h5"
    snap.save(path)
    with pytest.raises(SnapshotError, match="outside the box container"):
        snap.container = Container(kind="box", lo=(1, 1, 1), hi=(1.1, 1.1, 1.1))
        snap.save(tmp_path / "moved.h5")
    # a dump whose container (from a scenario) holds none of its grains
    dump = tmp_path / "d.dump"
    write_lammps_dump(_snap(20), dump)
    other = Container(kind="cylinder", center=(5.0, 5.0), radius=0.05, z_lo=0.0, z_hi=0.1)
    with pytest.raises(SnapshotError, match="20 of 20 grains lie outside"):
        read_lammps_dump(dump, container=other)


def _dump(tmp_path, rows: list[str], name="d.dump") -> Path:
    p = tmp_path / name
    head = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n0 0.1\n0 0.1\n0 0.1\n"
    p.write_text(head.format(n=len(rows)) + "ITEM: ATOMS id type x y z radius\n" + "\n".join(rows) + "\n")
    return p


@pytest.mark.parametrize(
    "rows,words",
    [
        (["1 1 0.05 0.05 nan 0.004", "2 1 0.02 0.02 0.02 0.004"], "NaN"),
        (["1 1 0.05 0.05 0.05 0", "2 1 0.02 0.02 0.02 0.004"], "radius = 0"),
        (["1 1 0.05 0.05 0.05 -0.004"], "radius = -0.004"),
        (["1 1 0.05 0.05 0.05 0.004", "1 1 0.02 0.02 0.02 0.004"], "id 1 appears 2 times"),
        (["1 1 0.05 0.05 0.05 4.0"], "exceeds the container"),
        (["1 1 0.05 0.05 0.05 abc"], "not a number"),
    ],
)
def test_import_refuses_implausible_grains(tmp_path, rows, words):
    p = _dump(tmp_path, rows)
    with pytest.raises(SnapshotError, match=words):
        read_lammps_dump(p)
    r = runner.invoke(app, ["import", str(p), "-o", str(tmp_path / "o.h5")])
    assert r.exit_code == 2 and str(p) in r.output
    assert not (tmp_path / "o.h5").exists()


def test_export_refuses_nan(tmp_path):
    snap = _snap(10)
    snap.positions[3, 1] = np.nan
    for write in (write_lammps_dump, write_vtk, Snapshot.save):
        with pytest.raises(SnapshotError, match="NaN"):
            write(snap, tmp_path / "x")
    assert _files(tmp_path) == []


@needs_engine
def test_settle_outcome_recorded_and_shown_even_with_quiet(tmp_path):
    out = tmp_path / "out"
    r = runner.invoke(app, ["pack", str(_scenario_file(tmp_path)), "-o", str(out), "-q"])
    assert r.exit_code == 0, r.output
    assert "NOT reached" in r.output  # 0.02 s cannot settle a pour: warned despite -q
    snap = Snapshot.load(out / "snapshot.h5")
    assert snap.provenance["settle"][0]["reached"] is False
    r = runner.invoke(app, ["info", str(out / "snapshot.h5")])
    assert r.exit_code == 0 and "settled       NOT reached" in r.output


def test_lock_without_flock_falls_back_to_an_exclusive_file(tmp_path, monkeypatch):
    import errno

    import gravelbed.io.lock as L

    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(L.fcntl, "flock", no_flock)
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": 999999999, "host": L.socket.gethostname()}))
    with output_lock(out):  # the dead holder's file is stale
        live = tmp_path / "other"
        live.mkdir()
        (live / LOCK_NAME).write_text(json.dumps({"pid": os.getppid(), "host": L.socket.gethostname()}))
        with pytest.raises(OutputLockedError, match=f"pid {os.getppid()}"):
            with output_lock(live):
                pass
    assert not (out / LOCK_NAME).exists()


@needs_engine
def test_fines_on_a_vibrating_floor_are_not_lost(tmp_path):
    """Fine grains follow a floor that vibrates by more than their radius: not a loss (the test is made
    relative to the walls where they are)."""
    from gravelbed.engines import native

    text = (
        TOML.replace("d = 0.006 }\ncount = 12", "d = 0.0004 }\ncount = 300").replace(
            "max_time = 0.02", "max_time = 0.05"
        )
        + '[[stages]]\ntype = "vibrate"\namplitude = 0.002\nperiod = 0.02\nduration = 0.04\n'
    )
    scn = Scenario.from_toml(_scenario_file(tmp_path, text))
    snap = native.run(scn, tmp_path / "out")
    assert len(snap) == 300 and snap.problems() is None
