"""The model file is validated on load, and nothing from it reaches generated code unchecked.

A model file may come from a stranger. Claims tested here:

* every tampered or truncated model file is refused with a :class:`ModelFileError` that names the file and
  the field (never a KeyError/AttributeError traceback, never a model that predicts NaN);
* a feature name that is not an identifier is refused on load, so ``*/`` or a newline can never end a
  comment in the generated C or Fortran; free-text metadata printed into comments is reduced to safe
  characters;
* (property) fuzzed model documents and fuzzed bytes make the loader raise only ``ModelFileError``, and C
  and Fortran generated from models with fuzzed metadata compile to objects that define exactly the
  documented entry points and nothing else (no constructor, no extra symbol).
"""

from __future__ import annotations

import copy
import json
import math
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.coupling import codegen
from gravelbed.learn.portable import (
    FORMAT,
    FORMAT_VERSION,
    IN_PACKING,
    PortableModel,
    load_model,
    model_scope,
)
from gravelbed.learn.schema import ModelFileError

GCC = shutil.which("gcc")
GFORTRAN = shutil.which("gfortran")
NM = shutil.which("nm")


def _doc(p_frac: int = 2, h: int = 3, K: int = 2, location: bool = True, seed: int = 0) -> dict:
    rs = np.random.RandomState(seed)
    fracs = [f"f{i}" for i in range(1, p_frac + 1)]
    feats = (["location"] if location else []) + fracs
    p = len(feats)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "created": "2026-01-01T00:00:00+00:00",
        "gravelbed_version": "0.1.0",
        "dataset": {"file": "ds.parquet", "sha256": "0" * 64},
        "input_schema": {
            "features": feats,
            "fraction_features": fracs,
            "fraction_sum_tolerance": 1e-3,
            "class_edges_mm": [2.0 * (i + 1) for i in range(p_frac - 1)],
        },
        "scaler": {"mean": rs.uniform(0.1, 0.2, p).tolist(), "scale": rs.uniform(0.1, 0.2, p).tolist()},
        "target": {"mean": 0.4, "scale": 0.05},
        "members": [
            {"W1": rs.randn(p, h).tolist(), "b1": rs.randn(h).tolist(), "W2": rs.randn(h).tolist(), "b2": 0.1}
            for _ in range(K)
        ],
        "training_range": {"min": [0.0] * p, "max": [1.0] * p},
        "interval": {"level": 0.9, "multiplier": 1.5, "tau": 0.01},
    }


def _write(tmp_path, doc, name="model.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(doc), encoding="utf-8")
    return str(path)


def test_valid_document_loads(tmp_path):
    m = load_model(_write(tmp_path, _doc()))
    assert m.features == ["location", "f1", "f2"]
    p = m.predict({"location": [0.5], "f1": [0.3], "f2": [0.7]})
    assert np.isfinite(p).all()


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return doc


_DELETE = object()

# (where, new value, words the message must hold)
TAMPERED = [
    (("members", 0, "W1", 1, 2), float("nan"), "members[0].W1[1][2]"),
    (("members", 1, "b2"), float("inf"), "members[1].b2"),
    # finite but so large that a prediction overflows to NaN (schema.py: the bounds)
    (("members", 0, "W1", 0, 0), 1e308, "members[0].W1[0][0]"),
    (("members", 0, "b2"), -1e7, "members[0].b2"),
    (("scaler", "scale", 0), 1e-300, "scaler.scale[0]"),
    (("target", "mean"), 1e300, "target.mean"),
    (("scaler", "scale", 0), 0.0, "scaler.scale[0]"),
    (("scaler", "mean"), [0.1], "scaler.mean"),
    (("target", "scale"), "0.05", "target.scale"),
    (("target",), _DELETE, "target"),
    (("members",), [], "members"),
    (("members", 1, "W1"), [[0.0, 0.0]] * 3, "members[1].W1[0]"),
    (("members", 1, "b1"), [0.0, 0.0], "members[1].b1"),
    (("members", 0, "W2"), [1.0], "members[0].W2"),
    (("input_schema", "features", 1), "f1*/ int x; /*", "input_schema.features[1]"),
    (("input_schema", "features", 1), "f1\nend module", "input_schema.features[1]"),
    (("input_schema", "features"), ["location", "f1", "f1"], "duplicate"),
    (("input_schema", "fraction_features"), ["f1", "zz"], "input_schema.fraction_features"),
    (("input_schema", "fraction_sum_tolerance"), True, "input_schema.fraction_sum_tolerance"),
    (("input_schema", "class_edges_mm"), [2.0, 1.0], "class_edges_mm"),
    (("training_range", "min", 0), 5.0, "training_range.min[0]"),
    (("training_range", "max"), None, "training_range.max"),
    (("interval", "level"), 1.5, "interval"),
    (("interval",), {"level": 0.9}, "interval"),
    (("interval", "scale"), {"intercept": -5.0, "weights": [0.1], "min": -6.0, "max": -4.0}, "scale.weights"),
    (("interval", "scale"), {"intercept": -5.0, "weights": [0.1] * 3, "min": -4.0, "max": -6.0}, "scale.min"),
    (("interval", "scale"), {"intercept": -5.0, "weights": [0.1] * 3, "min": -6.0, "max": 800.0}, "max"),
    (
        ("interval", "scale"),
        {"intercept": float("nan"), "weights": [0.1] * 3, "min": -6.0, "max": -4.0},
        "scale.intercept",
    ),  # fmt: skip
    (("format_version",), "1", "format_version"),
    (("kind",), "evil", "kind"),
    (("input_schema",), [], "input_schema"),
]


@pytest.mark.parametrize("where,value,words", TAMPERED, ids=[t[2] for t in TAMPERED])
def test_tampered_model_refused_naming_file_and_field(tmp_path, where, value, words):
    doc = _set(copy.deepcopy(_doc()), where, value)
    path = _write(tmp_path, doc)
    with pytest.raises(ModelFileError) as ei:
        load_model(path)
    msg = str(ei.value)
    assert msg.startswith(path + ":"), msg
    assert words in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "content,words",
    [
        (b"", "not a JSON model file"),
        (b'{"format": "gravelbed-fnn", "members": [', "not a JSON model file"),
        (b"\xff\xfe\x00garbage", "not UTF-8"),
        (b"[1, 2, 3]", "not a gravelbed surrogate model"),
        (b'{"format": "something-else"}', "not a gravelbed surrogate model"),
        (b'{"format": "gravelbed-fnn", "format_version": 99}', "newer"),
        (b"[" * 100000, "model file"),
    ],
)
def test_truncated_or_foreign_files_refused(tmp_path, content, words):
    path = tmp_path / "m.json"
    path.write_bytes(content)
    with pytest.raises(ModelFileError, match=words):
        load_model(path)


def test_utf8_bom_model_loads(tmp_path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(_doc()).encode())
    assert load_model(path).n_members == 2


def test_cli_predict_and_export_refuse_tampered_model_with_exit_2(tmp_path):
    doc = _set(copy.deepcopy(_doc()), ("members", 0, "W1", 0, 0), float("nan"))
    path = _write(tmp_path, doc)
    r = CliRunner().invoke(app, ["predict", "--model", path, "--fractions", "0.5,0.5", "--location", "0.5"])
    assert r.exit_code == 2, r.output
    assert "members[0].W1[0][0]" in r.output
    out = tmp_path / "gen.c"
    r = CliRunner().invoke(app, ["export", path, "--format", "c", "-o", str(out)])
    assert r.exit_code == 2, r.output
    assert "members[0].W1[0][0]" in r.output
    assert not out.exists() and not out.with_suffix(".h").exists()


def test_a_scope_text_from_the_file_is_shown_only_if_it_is_a_known_one(tmp_path):
    # printed beside every interval: a newline or terminal escapes from a foreign file must not reach it
    for scope in ("*/ #include </etc/passwd>\nlooks official", "\x1b[31mred", ""):
        m = PortableModel({**_doc(), "scope": scope}, source="m.json")
        assert model_scope(m) == IN_PACKING
    assert (
        model_scope(PortableModel({**_doc(), "scope": "held-out packings"}, source="m.json"))
        == "held-out packings"
    )


def test_comment_text_cannot_close_a_comment():
    for evil in ["*/ int evil(void){return 1;} /*", "x\nend module\n", "a\\\nb", "??/", "\u2028", '"']:
        t = codegen.comment_text(evil)
        assert "*/" not in t and "\n" not in t and "\\" not in t and "?" not in t and '"' not in t
        assert t.isprintable()


def test_header_name_with_comment_or_quote_is_refused():
    m = PortableModel(_doc())
    for bad in ['x".h', "x*/.h", "a\nb.h"]:
        with pytest.raises(ValueError, match="header name"):
            codegen.c_sources(m, header_name=bad)
    codegen.c_sources(m, header_name="mod èle.h")  # spaces and non-ASCII stay allowed


def test_c_pair_from_two_models_does_not_compile(tmp_path):
    if GCC is None:
        pytest.skip("gcc not installed")
    h1, _ = codegen.c_sources(PortableModel(_doc(seed=1)), header_name="g.h")
    _, c2 = codegen.c_sources(PortableModel(_doc(seed=2)), header_name="g.h")
    (tmp_path / "g.h").write_text(h1)
    (tmp_path / "g.c").write_text(c2)
    r = subprocess.run(
        [GCC, "-std=c99", "-c", "g.c", "-o", "g.o"], cwd=tmp_path, capture_output=True, text=True
    )
    assert r.returncode != 0 and "another model" in r.stderr


def test_write_c_is_all_or_nothing(tmp_path, monkeypatch):
    """When the second file cannot be moved into place, the first is put back: no new .h beside an old .c."""
    m1, m2 = PortableModel(_doc(seed=1)), PortableModel(_doc(seed=2))
    out = tmp_path / "g.c"
    h, c = codegen.write_c(m1, out)
    old_h, old_c = h.read_text(), c.read_text()
    import os as _os

    real = _os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst).endswith(".c") and len(calls) == 2:
            raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr("gravelbed.io.atomic.os.replace", flaky)
    with pytest.raises(OSError):
        codegen.write_c(m2, out)
    monkeypatch.undo()
    assert h.read_text() == old_h and c.read_text() == old_c
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.c", "g.h"]


# ------------------------------------------------------------------------------------- properties

_json_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_json = st.recursive(
    _json_leaf,
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
    max_leaves=12,
)

_PATHS = [
    ("input_schema",),
    ("input_schema", "features"),
    ("input_schema", "features", 0),
    ("input_schema", "fraction_features"),
    ("input_schema", "class_edges_mm"),
    ("scaler", "mean"),
    ("scaler", "scale", 1),
    ("target", "mean"),
    ("members", 0),
    ("members", 0, "W1"),
    ("members", 0, "W1", 0),
    ("members", 1, "W2", 0),
    ("training_range",),
    ("training_range", "min"),
    ("interval",),
    ("format_version",),
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(where=st.sampled_from(_PATHS), value=_json)
def test_fuzzed_documents_raise_only_model_file_error(where, value):
    doc = _set(copy.deepcopy(_doc()), where, value)
    try:
        m = PortableModel(doc, source="fuzz.json")
    except ModelFileError as e:
        assert str(e).startswith("fuzz.json: ")
        return
    # accepted: then it must be a usable model with finite predictions
    row = {f: [1.0 / len(m.fraction_features)] for f in m.fraction_features}
    row.update({f: [0.5] for f in m.features if f not in m.fraction_features})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.isfinite(m.predict(row)).all()


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_fuzzed_bytes_raise_only_model_file_error(tmp_path_factory, data):
    raw = bytearray(json.dumps(_doc()).encode())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        raw[i] ^= 1 << data.draw(st.integers(0, 7))
    cut = data.draw(st.integers(0, len(raw)))
    path = tmp_path_factory.mktemp("fz") / "m.json"
    path.write_bytes(bytes(raw[:cut] if data.draw(st.booleans()) else raw))
    try:
        m = load_model(path)
    except ModelFileError:
        return
    assert all(math.isfinite(v) for v in m.x_mean) and np.isfinite(m.W1).all()


def _symbols(obj) -> set[str]:
    out = subprocess.run([NM, "--defined-only", "-g", str(obj)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


_C_ENTRIES = {
    "gravelbed_porosity_c",
    "gravelbed_porosity_at_c",
    "gravelbed_porosity_interval_c",
    "gravelbed_porosity_interval_at_c",
}
_evil_text = st.text(
    alphabet=st.sampled_from(list("*/\\\n\r\"'?!&;{}()# abcXYZ_01é\u2028\t")), min_size=1, max_size=40
)


@pytest.mark.skipif(GCC is None or NM is None, reason="gcc/nm not installed")
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(created=_evil_text, version=_evil_text, dsfile=_evil_text, fname=_evil_text)
def test_generated_c_from_fuzzed_metadata_holds_only_the_model_functions(
    tmp_path, created, version, dsfile, fname
):
    doc = _doc()
    doc.update(created=created, gravelbed_version=version, dataset={"file": dsfile, "sha256": created})
    model_file = tmp_path / "m.json"
    model_file.write_text(json.dumps(doc))
    src_name = codegen.comment_text(fname).replace("/", "_") or "x"
    m = load_model(model_file)
    hdr, src = codegen.c_sources(m, header_name=f"{src_name}.h")
    (tmp_path / f"{src_name}.h").write_text(hdr)
    (tmp_path / "gen.c").write_text(src)
    r = subprocess.run(
        [GCC, "-std=c99", "-Wall", "-Werror", "-Wno-comment", "-c", "gen.c", "-o", "gen.o"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert _symbols(tmp_path / "gen.o") == _C_ENTRIES
    for text in (hdr, src):
        assert "__attribute__" not in text and "constructor" not in text


@pytest.mark.skipif(GFORTRAN is None or NM is None, reason="gfortran/nm not installed")
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(created=_evil_text, version=_evil_text)
def test_generated_fortran_from_fuzzed_metadata_holds_only_the_module(tmp_path, created, version):
    doc = _doc()
    doc.update(created=created, gravelbed_version=version)
    src = codegen.fortran_source(PortableModel(doc))
    (tmp_path / "g.f90").write_text(src)
    r = subprocess.run(
        [GFORTRAN, "-std=f2008", "-c", "g.f90", "-o", "g.o"], cwd=tmp_path, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    syms = _symbols(tmp_path / "g.o")
    assert _C_ENTRIES <= syms | {"gravelbed_porosity_at_c", "gravelbed_porosity_interval_at_c"}
    assert all(s in _C_ENTRIES or s.startswith("__gravelbed_porosity_mod_MOD_") for s in syms), syms
