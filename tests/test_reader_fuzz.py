"""Readers of files from elsewhere raise only the project's own error type, whatever the bytes.

Property-based (hypothesis, bounded): LAMMPS/LIGGGHTS dumps with lines dropped, duplicated or tokens
replaced by junk (``nan``, ``-1``, ``1e400``, words, empty); HDF5 snapshots with flipped bytes, truncated,
or with attributes and datasets replaced by values of the wrong type or shape. Every read either returns a
snapshot that passes :meth:`Snapshot.problems` (finite, positive radii, unique ids, grains inside the
container) or raises :class:`SnapshotError` naming the file.
"""

from __future__ import annotations

import warnings

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gravelbed.io.dump import read_lammps_dump, write_lammps_dump
from gravelbed.snapshot import Container, Snapshot, SnapshotError

FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
# Byte-level damage to an HDF5 file is read by libhdf5 itself, in C: some flips of a global-heap
# collection header (where h5py keeps variable-length string attributes) make it loop for ever in
# H5HG__cache_heap_deserialize instead of failing, which no Python code can interrupt. So the
# byte-flipping tests draw a fixed set of examples (the same ones every run, all of them ending in
# a snapshot or a SnapshotError) rather than new ones per run that can hang CI.
FUZZ_BYTES = settings(FUZZ, derandomize=True)


def _snap(n=8, seed=1) -> Snapshot:
    rs = np.random.RandomState(seed)
    return Snapshot(
        ids=np.arange(1, n + 1),
        types=rs.randint(0, 2, n),
        positions=rs.uniform(0.01, 0.09, (n, 3)),
        velocities=rs.randn(n, 3),
        angular_velocities=rs.randn(n, 3),
        radii=rs.uniform(0.002, 0.005, n),
        masses=rs.uniform(1e-4, 1e-3, n),
        container=Container(kind="box", lo=(0, 0, 0), hi=(0.1, 0.1, 0.1)),
    )


def _outcome(read, path):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            snap = read(path)
    except SnapshotError as e:
        assert str(path) in str(e), str(e)
        return None
    assert snap.problems() is None
    return snap


_JUNK = st.sampled_from(
    ["nan", "-nan", "inf", "-1", "0", "1e400", "abc", "", "ITEM:", "3.5", "99999999999999999999"]
)


@pytest.fixture(scope="module")
def dump_text(tmp_path_factory):
    p = tmp_path_factory.mktemp("d") / "a.dump"
    write_lammps_dump(_snap(), p)
    return p.read_text()


@FUZZ
@given(data=st.data())
def test_fuzzed_dumps_raise_only_snapshot_error(tmp_path, dump_text, data):
    lines = dump_text.splitlines()
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["drop", "dup", "token", "line"]))
        i = data.draw(st.integers(0, len(lines) - 1))
        if op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "token":
            toks = lines[i].split() or [""]
            toks[data.draw(st.integers(0, len(toks) - 1))] = data.draw(_JUNK)
            lines[i] = " ".join(toks)
        else:
            lines[i] = data.draw(st.text(max_size=30))
    p = tmp_path / "f.dump"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8", errors="replace")
    _outcome(read_lammps_dump, p)


@settings(FUZZ_BYTES, max_examples=60)
@given(raw=st.binary(max_size=400))
def test_arbitrary_bytes_as_dump_or_snapshot(tmp_path, raw):
    p = tmp_path / "x.bin"
    p.write_bytes(raw)
    _outcome(read_lammps_dump, p)
    _outcome(Snapshot.load, p)


@pytest.fixture(scope="module")
def h5_bytes(tmp_path_factory):
    p = tmp_path_factory.mktemp("h") / "s.h5"
    _snap(40).save(p)
    return p.read_bytes()


@FUZZ_BYTES
@given(data=st.data())
def test_flipped_or_truncated_snapshots_raise_only_snapshot_error(tmp_path, h5_bytes, data):
    b = bytearray(h5_bytes)
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        b = b[: data.draw(st.integers(0, len(b)))]
    p = tmp_path / "f.h5"
    p.write_bytes(bytes(b))
    _outcome(Snapshot.load, p)


_WRONG = st.sampled_from(
    [
        "text",
        b"\xff\xfe",
        np.float64(np.nan),
        np.array([1.0, 2.0]),
        np.zeros((3, 3)),
        np.int64(-5),
        np.array(["a", "b"], dtype="S1"),
    ]
)
_FIELDS = ["id", "type", "position", "velocity", "angular_velocity", "radius", "mass"]


@FUZZ
@given(
    where=st.sampled_from(
        ["attr:provenance", "attr:time", "attr:format", "attr:format_version"]
        + ["cont:kind", "cont:lo", "cont:hi", "cont:radius", "cont:open_top"]
        + [f"data:{f}" for f in _FIELDS]
    ),
    value=_WRONG,
)
def test_tampered_snapshot_fields_raise_only_snapshot_error(tmp_path, where, value):
    p = tmp_path / "t.h5"
    _snap(10).save(p)
    kind, name = where.split(":")
    with h5py.File(p, "a") as f:
        if kind == "attr":
            f.attrs[name] = value
        elif kind == "cont":
            f["container"].attrs[name] = value
        else:
            del f["particles"][name]
            f["particles"].create_dataset(name, data=value)
    _outcome(Snapshot.load, p)


@pytest.mark.parametrize(
    "where,value,words",
    [
        ("attr:format_version", 99, "format_version = 99"),
        ("attr:format_version", "1", "format_version = '1'"),
        ("cont:open_top", "maybe", "container.open_top = 'maybe'"),
        ("cont:open_top", 2, "container.open_top = 2"),
    ],
)
def test_a_newer_format_or_a_non_boolean_flag_is_refused(tmp_path, where, value, words):
    # both loaded before: a newer file was read as if it were this format, 'maybe' as True
    p = tmp_path / "t.h5"
    _snap(10).save(p)
    kind, name = where.split(":")
    with h5py.File(p, "a") as f:
        (f.attrs if kind == "attr" else f["container"].attrs)[name] = value
    with pytest.raises(SnapshotError, match=words):
        Snapshot.load(p)
