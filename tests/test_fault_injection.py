"""Fault injection on real runs: SIGKILL at random points, then ``--resume``, ends bit-identical to an
uninterrupted run; a full disk during a run stops it with one error naming the file and leaves the last
good checkpoint, from which the run resumes bit-identically once there is room."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gravelbed.scenario import Scenario
from gravelbed.snapshot import Snapshot

dem = pytest.importorskip("gravelbed._dem")
if not hasattr(dem, "Simulation"):
    pytest.skip("gravelbed._dem is not built", allow_module_level=True)

from gravelbed.engines import native  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("ids", "types", "positions", "velocities", "angular_velocities", "radii", "masses")

TOML = """\
[simulation]
seed = 7
threads = 1
chunk_time = 0.005
[container]
kind = "box"
size = [0.05, 0.05, 0.12]
[output]
checkpoint_clock = "simulated"
checkpoint_interval = 0.01
[[stages]]
type = "insert"
gsd = { kind = "uniform", d = 0.007 }
count = 120
[[stages]]
type = "settle"
max_time = 0.4
[[stages]]
type = "vibrate"
amplitude = 0.0005
period = 0.02
duration = 0.04
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    (d / "s.toml").write_text(TOML)
    return native.run(Scenario.from_toml(d / "s.toml"), d / "out")


def _same(a, b):
    assert a.time == b.time
    for f in FIELDS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


@pytest.mark.parametrize("kills", [1, 3])
def test_sigkill_then_resume_is_bit_identical(tmp_path, reference, kills):
    sc = tmp_path / "s.toml"
    sc.write_text(TOML)
    out = tmp_path / "out"
    ck = out / "checkpoint.gbck"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
    rs = np.random.RandomState(kills)
    killed = 0
    for k in range(kills):
        cmd = [sys.executable, "-m", "gravelbed.cli", "pack", str(sc), "-o", str(out), "-q"]
        if k > 0:
            cmd.append("--resume")
        p = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        want = int(rs.randint(1, 4))  # die after this many new checkpoints (and a random extra delay)
        seen, last = 0, None
        t0 = time.monotonic()
        while p.poll() is None and time.monotonic() - t0 < 120:
            try:
                st = ck.stat()
                sig = (st.st_ino, st.st_mtime_ns)
            except FileNotFoundError:
                sig = None
            if sig is not None and sig != last:
                seen, last = seen + 1, sig
                if seen >= want:
                    time.sleep(float(rs.uniform(0, 0.01)))
                    break
            time.sleep(0.002)
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
        p.wait()
        if (out / "snapshot.h5").exists():  # the kill came after the run had finished: a complete result
            _same(Snapshot.load(out / "snapshot.h5"), reference)
            break
        killed += p.returncode == -signal.SIGKILL
    assert killed >= 1, "no run was killed mid-way (the scenario ran too fast)"
    snap = native.run(Scenario.from_toml(sc), out, resume=True)
    _same(snap, reference)
    assert sorted(os.listdir(out)) == [
        "checkpoint.gbck",
        "snapshot.h5",
    ]  # no temporary file of a killed write


def test_full_disk_during_a_run_keeps_the_last_checkpoint(tmp_path, reference, monkeypatch):
    sc = tmp_path / "s.toml"
    sc.write_text(TOML)
    scn = Scenario.from_toml(sc)
    out = tmp_path / "out"
    real = native.write_checkpoint
    calls = {"n": 0}

    def failing(path, *a, **k):
        calls["n"] += 1
        if calls["n"] == 4:  # the disk fills at the 4th checkpoint

            def no_room(tmp):
                raise OSError(28, "No space left on device")

            from gravelbed.io.atomic import atomic_write

            atomic_write(path, no_room)
        return real(path, *a, **k)

    monkeypatch.setattr(native, "write_checkpoint", failing)
    with pytest.raises(OSError) as ei:
        native.run(scn, out)
    assert str(ei.value) == f"[Errno 28] No space left on device: '{out / 'checkpoint.gbck'}'"
    assert sorted(os.listdir(out)) == ["checkpoint.gbck"]  # the 3rd checkpoint, nothing half-written
    monkeypatch.setattr(native, "write_checkpoint", real)
    _same(native.run(copy.deepcopy(scn), out, resume=True), reference)
