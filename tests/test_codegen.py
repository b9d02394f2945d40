"""Fortran and C code generated from a surrogate model: compiled with gfortran/gcc, checked against Python.

Reference: ``PortableModel.predict`` / ``predict_details`` (numpy). Tolerance 1e-12 absolute on porosity
(values in (0, 1)): the generated code holds the same folded weights bit for bit (17 significant digits
round-trip every double, checked below), so the only differences are the summation order of dot products
of ≤ 40 terms (≤ n·u·Σ|terms| ≈ 1e-14 here) and the last-ulp rounding of the libm ``tanh``; a weight
printed with even 12 digits would already give differences of ~1e-10 and fail.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.coupling import codegen
from gravelbed.learn.estimator import PorosityFNN
from gravelbed.learn.evaluator import folded_forward
from gravelbed.learn.portable import (
    _PORE_EPS,
    FORMAT,
    FORMAT_VERSION,
    IN_PACKING,
    PAPER_CLASS_EDGES_MM,
    PortableModel,
    load_model,
    model_scope,
)
from gravelbed.learn.toy import toy_dataset


@pytest.fixture(autouse=True)
def _float64_evaluator(monkeypatch):
    """The generated Fortran/C is double precision: compare it with the double-precision evaluator
    (the default f32 kernels are tested against it in tests/test_fast_evaluator.py, to 1e-6)."""
    from gravelbed.learn import evaluator

    monkeypatch.setattr(evaluator, "DEFAULT_PRECISION", "f64")


GFORTRAN = shutil.which("gfortran")
GCC = shutil.which("gcc")
need_gfortran = pytest.mark.skipif(GFORTRAN is None, reason="gfortran is not installed (scripts/install)")
need_gcc = pytest.mark.skipif(GCC is None, reason="gcc is not installed (scripts/install)")
FFLAGS = ["-std=f2008", "-O2", "-Wall", "-Wextra", "-pedantic"]
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic"]
TOL = 1e-12
N_RANDOM = 1000

OK, OOR, CLIPPED = 0, 1, 2
E_NFRAC, E_NONFINITE, E_NEGATIVE, E_SUM = -1, -2, -3, -4


# ------------------------------------------------------------------------------------------ models


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny trained model: location + fine/coarse, 3 members (interval), class edge 2 mm."""
    df, _ = toy_dataset(2, n_runs=4, planes=40, seed=3)
    feats = ["location", "fine", "coarse"]
    est = PorosityFNN(n_ensemble=3, hidden=6, max_iter=150, n_iter_no_change=10).fit(
        df[feats], df["porosity"], groups=df["run_id"]
    )
    est.metadata_ = {"classification": 2, "class_edges_mm": [2.0]}
    path = tmp_path_factory.mktemp("model") / "model.json"
    est.save(path)
    return path


def _random_model(seed: int = 5, location: bool = False, K: int = 2, h: int = 5, interval: bool = False):
    """A PortableModel built directly: 9 classes (edges of classification 1), optionally the location
    first, K members of h units, optionally an interval; the output scale is large enough that some
    predictions leave (0, 1) and get clipped."""
    rs = np.random.RandomState(seed)
    fracs = [f"f{i}" for i in range(1, 10)]
    feats = (["location"] if location else []) + fracs
    p = len(feats)
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "input_schema": {
            "features": feats,
            "fraction_features": fracs,
            "fraction_sum_tolerance": 1e-3,
            "class_edges_mm": list(PAPER_CLASS_EDGES_MM),
            "classification": 1,
        },
        "scaler": {"mean": rs.uniform(0.05, 0.2, p).tolist(), "scale": rs.uniform(0.05, 0.15, p).tolist()},
        "target": {"mean": 0.45, "scale": 0.4},
        "members": [
            {
                "W1": rs.randn(p, h).tolist(),
                "b1": rs.randn(h).tolist(),
                "W2": rs.randn(h).tolist(),
                "b2": float(rs.randn()),
            }
            for _ in range(K)
        ],
        "training_range": {"min": [0.0] * p, "max": rs.uniform(0.3, 0.6, p).tolist()},
    }
    if interval:
        doc["interval"] = {"level": 0.9, "multiplier": 1.7, "tau": 0.004}
    return PortableModel(doc)


# ------------------------------------------------------------------------------------------ drivers


def _fortran_driver(has_loc: bool, has_int: bool) -> str:
    loc = ", location=loc" if has_loc else ""
    lines = [
        "program driver",
        "  use gravelbed_porosity_mod",
        "  implicit none",
        "  integer :: n, r, e1, e2, e3",
        "  real(dp) :: loc, m(GRAVELBED_NFRAC), m2(GRAVELBED_NFRAC + 1), p1, p2, p3, hw",
        "  m2 = 0.0_dp",
        "  m2(1) = 1.0_dp",
        "  call gravelbed_porosity(GRAVELBED_NFRAC + 1, m2, p1, e1)",
        "  call gravelbed_porosity(GRAVELBED_NFRAC - 1, m2(1:GRAVELBED_NFRAC - 1), p2, e2)",
        "  write (*, '(2(es26.17e3, 1x, i3, 1x))') p1, e1, p2, e2",
        "  read (*, *) n",
        "  do r = 1, n",
        "    read (*, *) loc, m",
        f"    call gravelbed_porosity(GRAVELBED_NFRAC, m, p1, e1{loc})",
        "    p2 = p1",
        "    e2 = e1",
        "    p3 = 0.0_dp",
        "    hw = 0.0_dp",
        "    e3 = 0",
    ]
    if has_loc:
        lines.append("    call gravelbed_porosity(GRAVELBED_NFRAC, m, p2, e2)")
    if has_int:
        lines.append(f"    call gravelbed_porosity_interval(GRAVELBED_NFRAC, m, p3, hw, e3{loc})")
    lines += [
        "    write (*, '(es26.17e3, 1x, i3, 1x, es26.17e3, 1x, i3, 1x, 2(es26.17e3, 1x), i3)') &",
        "      p1, e1, p2, e2, p3, hw, e3",
        "  end do",
        "end program driver",
        "",
    ]
    return "\n".join(lines)


def _c_driver(has_loc: bool, has_int: bool) -> str:
    call1 = (
        "gravelbed_porosity_at_c(GRAVELBED_NFRAC, m, loc, &p1)"
        if has_loc
        else "gravelbed_porosity_c(GRAVELBED_NFRAC, m, &p1)"
    )
    call3 = "0"
    if has_int:
        call3 = (
            "gravelbed_porosity_interval_at_c(GRAVELBED_NFRAC, m, loc, &p3, &hw)"
            if has_loc
            else "gravelbed_porosity_interval_c(GRAVELBED_NFRAC, m, &p3, &hw)"
        )
    return f"""#include <stdio.h>
#include "gravelbed_porosity.h"
int main(void)
{{
    double m[GRAVELBED_NFRAC + 1] = {{1.0}}, loc, p1, p2, p3 = 0.0, hw = 0.0;
    int n, r, j, e1, e2, e3;
    e1 = gravelbed_porosity_c(GRAVELBED_NFRAC + 1, m, &p1);
    e2 = gravelbed_porosity_c(GRAVELBED_NFRAC - 1, m, &p2);
    printf("%.17g %d %.17g %d\\n", p1, e1, p2, e2);
    if (scanf("%d", &n) != 1) return 1;
    for (r = 0; r < n; ++r) {{
        if (scanf("%lf", &loc) != 1) return 1;
        for (j = 0; j < GRAVELBED_NFRAC; ++j)
            if (scanf("%lf", &m[j]) != 1) return 1;
        e1 = {call1};
        e2 = gravelbed_porosity_c(GRAVELBED_NFRAC, m, &p2);
        e3 = {call3};
        printf("%.17g %d %.17g %d %.17g %.17g %d\\n", p1, e1, p2, e2, p3, hw, e3);
    }}
    (void)loc;
    return 0;
}}
"""


def _run(cmd, cwd, stdin=None) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, cwd=cwd, input=stdin, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{r.stdout}\n{r.stderr}"
    return r


def _compile_fortran(model, workdir, has_loc, has_int) -> str:
    codegen.write_fortran(model, workdir / "gravelbed_porosity.f90")
    (workdir / "driver.f90").write_text(_fortran_driver(has_loc, has_int))
    r = _run([GFORTRAN, *FFLAGS, "-c", "gravelbed_porosity.f90"], workdir)
    assert "Warning" not in r.stderr, r.stderr  # the generated module compiles cleanly
    _run([GFORTRAN, *FFLAGS, "-o", "fdriver", "gravelbed_porosity.o", "driver.f90"], workdir)
    return str(workdir / "fdriver")


def _compile_c(model, workdir, has_loc, has_int) -> str:
    codegen.write_c(model, workdir / "gravelbed_porosity.c")
    (workdir / "driver.c").write_text(_c_driver(has_loc, has_int))
    r = _run([GCC, *CFLAGS, "-c", "gravelbed_porosity.c"], workdir)
    assert "warning" not in r.stderr, r.stderr
    _run([GCC, *CFLAGS, "-o", "cdriver", "gravelbed_porosity.o", "driver.c", "-lm"], workdir)
    return str(workdir / "cdriver")


# ------------------------------------------------------------------------------------------ inputs


def _inputs(model: PortableModel, n: int, seed: int = 0):
    """Random good rows (some outside the training range), then crafted bad rows with their codes."""
    rs = np.random.RandomState(seed)
    nf = len(model.fraction_features)
    fr = rs.dirichlet(np.full(nf, 0.7), size=n)
    if "location" in model.features:
        i = model.features.index("location")
        lo, hi = model.train_min[i], model.train_max[i]
        loc = rs.uniform(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo), n)
    else:
        loc = np.zeros(n)
    good = np.column_stack([loc, fr])
    tiny = good[0].copy()
    tiny[1:] = 0.0
    tiny[1] = -1e-13  # round-off below zero: accepted, taken as 0
    tiny[2] = 1.0
    bad, codes = [], []
    for make, code in (
        (lambda r: r.__setitem__(1, np.nan), E_NONFINITE),
        (lambda r: r.__setitem__(2, np.inf), E_NONFINITE),
        (lambda r: (r.__setitem__(1, -1e-9), r.__setitem__(2, r[2] + 1e-9)), E_NEGATIVE),
        (lambda r: r.__setitem__(slice(1, None), r[1:] * 1.01), E_SUM),
        (lambda r: r.__setitem__(slice(1, None), r[1:] * 0.99), E_SUM),
    ):
        row = good[1].copy()
        make(row)
        bad.append(row)
        codes.append(code)
    if "location" in model.features:
        row = good[1].copy()
        row[0] = np.nan
        bad.append(row)
        codes.append(E_NONFINITE)
    return good, tiny, np.array(bad), codes


def _as_text(rows: np.ndarray) -> str:
    return f"{len(rows)}\n" + "\n".join(" ".join(repr(float(v)) for v in r) for r in rows) + "\n"


def _parse(out: str):
    lines = out.strip().splitlines()
    first = lines[0].split()
    head = (float(first[0]), int(first[1]), float(first[2]), int(first[3]))
    rows = np.array([[float(v) for v in ln.split()] for ln in lines[1:]])
    return head, rows


def _expected(model: PortableModel, good: np.ndarray):
    """Python's porosity, interval half-width and warning code for rows (loc, fractions...)."""
    feats = model.features
    X = np.empty((len(good), len(feats)))
    for j, f in enumerate(model.fraction_features):
        X[:, feats.index(f)] = np.maximum(good[:, 1 + j], 0.0)
    if "location" in feats:
        X[:, feats.index("location")] = good[:, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = model.predict(X)
        d = model.predict_details(X) if model.interval else None
    raw = folded_forward(X, model._A, model._c, model._Bmean, model._dmean)[:, 0]  # before the guard
    clipped = (raw < _PORE_EPS) | (raw > 1 - _PORE_EPS)
    code = model.out_of_range(X).astype(int) * OOR + clipped.astype(int) * CLIPPED
    hw = model.interval_halfwidth(d["std"]) if d is not None else None
    default = None
    if "location" in feats:
        Xd = X.copy()
        i = feats.index("location")
        Xd[:, i] = 0.5 * (model.train_min[i] + model.train_max[i])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            default = (model.predict(Xd), model.out_of_range(Xd).astype(int))
    return p, (d["porosity"] if d is not None else None), hw, code, default


def _check(model, run, has_loc: bool, has_int: bool):
    good, tiny, bad, codes = _inputs(model, N_RANDOM)
    rows = np.vstack([good, tiny[None, :], bad])
    head, out = _parse(run(_as_text(rows)))
    # nfrac mismatch, both ways: error code and NaN
    assert head[1] == E_NFRAC and head[3] == E_NFRAC and np.isnan(head[0]) and np.isnan(head[2])
    n_ok = len(good) + 1
    p, p_members, hw, code, default = _expected(model, rows[:n_ok])
    assert (code[: len(good)] == OOR).any() and (code[: len(good)] == OK).any()  # both paths exercised
    err = np.max(np.abs(out[:n_ok, 0] - p))
    assert err < TOL, err
    assert np.array_equal(out[:n_ok, 1].astype(int), code)
    if has_loc:  # default location (middle of the training range)
        pd_, oor_d = default
        clip_d = ((pd_ <= _PORE_EPS) | (pd_ >= 1 - _PORE_EPS)).astype(int) * CLIPPED
        assert np.max(np.abs(out[:n_ok, 2] - pd_)) < TOL
        assert np.array_equal(out[:n_ok, 3].astype(int), oor_d * OOR + clip_d)
    if has_int:
        assert np.max(np.abs(out[:n_ok, 4] - p_members)) < TOL
        assert np.max(np.abs(out[:n_ok, 5] - hw)) < TOL
        assert np.array_equal(out[:n_ok, 6].astype(int), code)
    # every bad input: its error code and NaN, never a number
    got = out[n_ok:]
    assert got[:, 1].astype(int).tolist() == codes
    assert np.all(np.isnan(got[:, 0]))
    if has_int:
        assert got[:, 6].astype(int).tolist() == codes and np.all(np.isnan(got[:, 4:6]))
    return err


# ------------------------------------------------------------------------------------------ tests


def test_literals_round_trip_exactly(trained):
    """17 significant digits: every weight in the C and Fortran sources parses back to the same double."""
    spec = codegen.export_spec(trained)
    header, src = codegen.c_sources(trained)
    body = src.split("static const double A_T[NHID * NFEAT] = {", 1)[1].split("};", 1)[0]
    vals = np.array([float(v) for v in re.findall(r"[-+0-9.e]+", body)])
    assert np.array_equal(vals, spec.A.T.ravel())
    f90 = codegen.fortran_source(trained)
    body = f90.split("A_FLAT(", 1)[1].split("reshape", 1)[0]
    vals = np.array([float(v) for v in re.findall(r"([-+0-9.e]+)_dp", body)])
    assert np.array_equal(vals, spec.A.ravel(order="F"))
    assert "fine: d < 2 mm" in f90 and "coarse: d >= 2 mm" in header
    assert f90.isascii() and header.isascii() and src.isascii()


@need_gfortran
def test_fortran_matches_python_trained_model(trained, tmp_path):
    m = load_model(trained)
    exe = _compile_fortran(trained, tmp_path, has_loc=True, has_int=True)
    _check(m, lambda text: _run([exe], tmp_path, text).stdout, has_loc=True, has_int=True)


@need_gcc
def test_c_matches_python_trained_model(trained, tmp_path):
    m = load_model(trained)
    exe = _compile_c(trained, tmp_path, has_loc=True, has_int=True)
    _check(m, lambda text: _run([exe], tmp_path, text).stdout, has_loc=True, has_int=True)


@need_gfortran
@need_gcc
def test_c_driver_calls_fortran_bind_c_entries(trained, tmp_path):
    """The one header serves both: a C program linked against the Fortran module's bind(c) entries."""
    m = load_model(trained)
    codegen.write_c(trained, tmp_path / "gravelbed_porosity.c")  # for the header only
    codegen.write_fortran(trained, tmp_path / "gravelbed_porosity.f90")
    (tmp_path / "driver.c").write_text(_c_driver(True, True))
    _run([GFORTRAN, *FFLAGS, "-c", "gravelbed_porosity.f90"], tmp_path)
    _run([GCC, *CFLAGS, "-c", "driver.c"], tmp_path)
    _run([GFORTRAN, "-o", "mixed", "driver.o", "gravelbed_porosity.o"], tmp_path)
    exe = str(tmp_path / "mixed")
    _check(m, lambda text: _run([exe], tmp_path, text).stdout, has_loc=True, has_int=True)


@need_gfortran
@need_gcc
def test_no_location_no_interval_model_with_clipping(tmp_path):
    """Nine classes, no location input, no interval; some outputs clipped (warning code 2)."""
    m = _random_model()
    good, *_ = _inputs(m, N_RANDOM)
    *_, code, _ = _expected(m, good)
    assert (code & CLIPPED).any()  # the clipping path is exercised
    fdir, cdir = tmp_path / "f", tmp_path / "c"
    fdir.mkdir()
    cdir.mkdir()
    fexe = _compile_fortran(m, fdir, has_loc=False, has_int=False)
    cexe = _compile_c(m, cdir, has_loc=False, has_int=False)
    _check(m, lambda text: _run([fexe], fdir, text).stdout, has_loc=False, has_int=False)
    _check(m, lambda text: _run([cexe], cdir, text).stdout, has_loc=False, has_int=False)
    src = codegen.fortran_source(m)
    assert "location" not in src.split("contains", 1)[1]  # no location argument at all
    assert "f9: d >= 16 mm" in src and "f2: 0.125 mm <= d < 0.25 mm" in src


@need_gfortran
@need_gcc
def test_large_ensemble_arrays_split_within_f2008_limits(tmp_path):
    """10 inputs, 5 members of 16 units: 800 input weights, more than one F2008 statement may hold
    (255 continuation lines), so the array is emitted in parts; both languages still match Python."""
    m = _random_model(seed=9, location=True, K=5, h=16, interval=True)
    src = codegen.fortran_source(m)
    assert "A_FLAT_p4" in src
    fdir, cdir = tmp_path / "f", tmp_path / "c"
    fdir.mkdir()
    cdir.mkdir()
    fexe = _compile_fortran(m, fdir, has_loc=True, has_int=True)
    cexe = _compile_c(m, cdir, has_loc=True, has_int=True)
    _check(m, lambda text: _run([fexe], fdir, text).stdout, has_loc=True, has_int=True)
    _check(m, lambda text: _run([cexe], cdir, text).stdout, has_loc=True, has_int=True)


@need_gfortran
@need_gcc
@pytest.mark.parametrize("location, interval", [(True, False), (False, True)])
def test_other_combinations_of_location_and_interval(tmp_path, location, interval):
    m = _random_model(seed=7, location=location, interval=interval)
    fdir, cdir = tmp_path / "f", tmp_path / "c"
    fdir.mkdir()
    cdir.mkdir()
    fexe = _compile_fortran(m, fdir, has_loc=location, has_int=interval)
    cexe = _compile_c(m, cdir, has_loc=location, has_int=interval)
    _check(m, lambda text: _run([fexe], fdir, text).stdout, has_loc=location, has_int=interval)
    _check(m, lambda text: _run([cexe], cdir, text).stdout, has_loc=location, has_int=interval)


def test_default_location_checked(trained):
    with pytest.raises(ValueError, match="default_location"):
        codegen.export_spec(trained, default_location=1.0)
    with pytest.raises(ValueError, match="no location"):
        codegen.export_spec(_random_model(), default_location=0.01)
    spec = codegen.export_spec(trained, default_location=0.01)
    assert spec.default_location == 0.01


def test_cli_export_fortran_and_c(trained, tmp_path):
    runner = CliRunner()
    f90 = tmp_path / "gravelbed_porosity.f90"
    r = runner.invoke(app, ["export", str(trained), "--format", "fortran", "-o", str(f90)])
    assert r.exit_code == 0, r.output
    assert "module gravelbed_porosity_mod" in f90.read_text()
    c = tmp_path / "gravelbed_porosity.c"
    r = runner.invoke(app, ["export", str(trained), "--format", "c", "-o", str(c)])
    assert r.exit_code == 0, r.output
    assert '#include "gravelbed_porosity.h"' in c.read_text()
    assert "int gravelbed_porosity_c(" in (tmp_path / "gravelbed_porosity.h").read_text()
    # bad requests: one clean error line, exit 2
    r = runner.invoke(app, ["export", str(trained), "--format", "c", "-o", str(tmp_path / "x.f90")])
    assert r.exit_code == 2 and "must end in .c" in r.output
    r = runner.invoke(
        app, ["export", str(trained), "--format", "fortran", "-o", str(f90), "--default-location", "9"]
    )
    assert r.exit_code == 2 and "training range" in r.output
    r = runner.invoke(app, ["export", str(tmp_path / "missing.json"), "--format", "fortran", "-o", str(f90)])
    assert r.exit_code == 2 and "Traceback" not in r.output


def test_header_says_the_interval_is_in_packing(trained):
    assert model_scope(load_model(trained)) == IN_PACKING  # trained without a split by packing
    assert "calibrated to the 0.9 level (in-packing)" in codegen.fortran_source(trained)
    header, _ = codegen.c_sources(trained)
    assert "In-packing: the interval and the model's scores were measured on planes" in header
