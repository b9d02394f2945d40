"""Fortran and C generated from a sample-level (v2) surrogate, compiled with gfortran/gcc, checked against
Python: ``PortableModel.predict_details`` on ``features_from_sample(GrainSizeSample.from_class_fractions(
edges, fractions))``.

Tolerance 1e-9 absolute on every descriptor, porosity and interval bound. The generated code holds the
weights, the domain and the grid constants bit for bit (17 significant digits), and computes the
descriptors with the same operations as GrainSizeSample (running class sums, log-linear percentiles,
``np.interp`` in log D); what differs is the summation of the fractions (compensated there, ``math.fsum``
here), dot-product order and last-ulp rounding of libm/numpy ``log``, ``exp``, ``tanh``: measured
differences are ~1e-15. The models are built here (random weights on a domain fitted by
:class:`~gravelbed.learn.domain.ApplicabilityDomain` to real descriptor rows), for both feature sets; the
shipped model, when installed, is checked the same way.
"""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.coupling import codegen
from gravelbed.coupling.codegen import SAMPLE_CODES, SAMPLE_DESCRIPTORS
from gravelbed.grains.descriptors import scale_free_descriptors
from gravelbed.grains.sample import GrainSizeSample
from gravelbed.learn.campaign_training import shipped_model_path
from gravelbed.learn.domain import ApplicabilityDomain
from gravelbed.learn.features import FEATURE_SETS, PROTOCOLS, feature_row, features_from_sample
from gravelbed.learn.inputs import InputError
from gravelbed.learn.portable import FORMAT, FORMAT_VERSION, PortableModel, load_model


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
TOL = 1e-9
N_RANDOM = 1000
MAXC = 64  # most classes a driver reads

OK, OOR, CLIPPED, FAR = 0, 1, 2, 4
E_NFRAC, E_NONFINITE, E_NEGATIVE, E_SUM, E_EDGES, E_FACTOR = -1, -2, -3, -4, -5, -6


# ------------------------------------------------------------------------------------------ GSDs


def _lognormal(rs, sigma=(1.1, 2.2)):
    s = GrainSizeSample.lognormal(10 ** rs.uniform(-0.5, 2.0), rs.uniform(*sigma))
    return np.array(s.edges_mm), np.array(s.fractions)


def _random_classes(rs, n=None):
    """Host-model classes: 1-25 classes of random widths at a random size, Dirichlet fractions (some 0)."""
    n = int(rs.integers(1, 26)) if n is None else n
    e = 10 ** rs.uniform(-1.0, 1.5) * np.cumprod(np.r_[1.0, 2 ** rs.uniform(0.05, 1.5, n)])
    f = rs.dirichlet(np.full(n, rs.uniform(0.3, 3.0)))
    if n > 2 and rs.random() < 0.3:
        f[rs.integers(0, n)] = 0.0
        f /= f.sum()
    return e, f


def _bimodal(rs):
    """Gravel plus sand: two log-normal modes on one ¼-φ grid (fines finer than D50/10 for small d/D)."""
    e = 2.0 ** np.arange(-4.0, 7.01, 0.25)
    psi = np.log2(np.sqrt(e[:-1] * e[1:]))
    big, small = rs.uniform(3.0, 5.0), rs.uniform(-3.0, 1.0)
    f = (1 - (w := rs.uniform(0.05, 0.45))) * np.exp(-0.5 * ((psi - big) / 0.4) ** 2)
    f = f / f.sum() + w * (g := np.exp(-0.5 * ((psi - small) / 0.3) ** 2)) / g.sum()
    return e, f / f.sum()


def _gsds(n: int, seed: int = 0):
    """Random GSDs as (edges, fractions, friction, vibrated): log-normal (mostly inside a campaign-like
    domain), host-model classes and bimodal mixtures (mostly outside), extreme friction."""
    rs = np.random.default_rng(seed)
    out = []
    for i in range(n):
        k = i % 4
        e, f = _lognormal(rs) if k < 2 else _random_classes(rs) if k == 2 else _bimodal(rs)
        fr = float(rs.uniform(0.2, 0.6)) if i % 10 else float(rs.uniform(0.0, 1.5))
        out.append((e, f, fr, int(rs.integers(0, 2))))
    return out


def _features(model: PortableModel, gsds) -> np.ndarray:
    """Python's model inputs of every GSD (negative round-off taken as 0, as the generated code does)."""
    rows = []
    for e, f, fr, vb in gsds:
        smp = GrainSizeSample.from_class_fractions(e, np.maximum(f, 0.0))
        ft = features_from_sample(smp, fr, PROTOCOLS[vb])
        rows.append([ft[name] for name in model.features])
    return np.array(rows)


def _expected(model: PortableModel, X: np.ndarray):
    """Python's porosity, lower, upper and status code (bits: 1 range, 2 clipped, 4 far) per row."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = model.predict_details(X, warn=False)
    dom = model.check_domain(X)
    code = (
        (~dom["in_range"]) * OOR + d["clipped"] * CLIPPED + (dom["distance"] > model.domain.threshold) * FAR
    )
    assert np.array_equal(code & (OOR | FAR) == 0, dom["inside"])  # bits 1, 4 clear <=> inside the domain
    return d, code.astype(int), dom


# ------------------------------------------------------------------------------------------ models


def _training_rows(seed: int = 1, n_gsd: int = 60):
    """Campaign-like training rows: log-normal GSDs and skewed ones (host-model classes), two seeds each
    (same inputs, one group). Skewed ones matter: log-normal samples alone have a skewness of ~1e-16,
    whose standard deviation would then scale round-off into the network's input."""
    rs = np.random.default_rng(seed)
    rows, groups = [], []
    for g in range(n_gsd):
        e, f = _lognormal(rs) if g % 3 else _random_classes(rs)
        ft = features_from_sample(GrainSizeSample.from_class_fractions(e, f), rs.uniform(0.2, 0.6),
                                  PROTOCOLS[g % 2])  # fmt: skip
        rows += [ft, ft]
        groups += [g, g]
    return rows, np.array(groups)


def _sample_model(feature_set: str, seed: int = 3, y_scale: float = 0.03, K: int = 3, h: int = 6) -> dict:
    """A sample-level model document: random weights, the scaler and ApplicabilityDomain of real
    descriptor rows, a conformal-style interval. ``y_scale`` large lets far inputs leave (0, 1)."""
    feats = FEATURE_SETS[feature_set]
    rows, groups = _training_rows()
    X = np.array([[r[f] for f in feats] for r in rows])
    rs = np.random.RandomState(seed)
    p = len(feats)
    scale = X.std(axis=0)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": "sample",
        "input_schema": {
            "features": feats,
            "fraction_features": [f for f in feats if f.startswith("frac_psi")],
            "fraction_sum_tolerance": 1e-3,
            "feature_set": feature_set,
        },
        "scaler": {"mean": X.mean(axis=0).tolist(), "scale": np.where(scale > 0, scale, 1.0).tolist()},
        "target": {"mean": 0.38, "scale": y_scale},
        "members": [
            {
                "W1": rs.randn(p, h).tolist(),
                "b1": rs.randn(h).tolist(),
                "W2": rs.randn(h).tolist(),
                "b2": float(rs.randn()),
            }
            for _ in range(K)
        ],  # fmt: skip
        "training_range": {"min": X.min(axis=0).tolist(), "max": X.max(axis=0).tolist()},
        "domain": ApplicabilityDomain.fit(X, groups).to_doc(),
        "interval": _interval(feature_set, X, rs),
        "dataset": {"file": "campaign.parquet", "sha256": "0" * 64, "kind": "campaign"},
    }


def _interval(feature_set: str, X: np.ndarray, rs: np.random.RandomState) -> dict:
    """A conformal-style interval: with the ensemble spread for the percentile inputs, with an error-scale
    model (``scale``: log-scale a + w.x, clipped to its range over the training rows less a margin, so that
    the clip is exercised) for the other input sets."""
    iv = {"level": 0.9, "multiplier": 2.1, "tau": 0.004, "method": "split-conformal (test)"}
    if feature_set == "percentiles":
        return iv
    sd = X.std(axis=0)
    w = 0.3 * rs.randn(X.shape[1]) / np.where(sd > 0, sd, 1.0)
    a = -5.5 - float(np.dot(w, X.mean(axis=0)))
    t = a + X @ w
    lo, hi = np.quantile(t, [0.1, 0.9])
    return {**iv, "tau": 0.0005, "scale": {"intercept": a, "weights": w.tolist(), "min": lo, "max": hi}}


@pytest.fixture(scope="module", params=["percentiles", "fractions", "fractions+percentiles"])
def model_file(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / f"sample-{request.param}.json"
    path.write_text(json.dumps(_sample_model(request.param)))
    return path


# ------------------------------------------------------------------------------------------ drivers

_F_DRIVER = f"""program driver
  use gravelbed_porosity_mod
  implicit none
  integer :: n, r, nrow, vb, e1, e2, e3, j
  real(dp) :: ed({MAXC + 1}), m({MAXC}), fr, p1, l1, u1, p2, l2, u2, x(GRAVELBED_NFEAT)
  ed = 0.0_dp
  m = 0.0_dp
  read (*, *) nrow
  do r = 1, nrow
    read (*, *) n, (ed(j), j = 1, n + 1), (m(j), j = 1, n), fr, vb
    call gravelbed_porosity_gsd(n, ed(1:n + 1), m(1:max(n, 1)), p1, l1, u1, e1, friction=fr, vibrated=vb)
    call gravelbed_descriptors(n, ed(1:n + 1), m(1:max(n, 1)), x, e3, fr, vb)
    call gravelbed_porosity_descriptors(GRAVELBED_NFEAT, x, p2, l2, u2, e2)
    write (*, '(3(es26.17e3, 1x), i3, 1x, 3(es26.17e3, 1x), i3, 1x, i3, *(1x, es26.17e3))') &
      p1, l1, u1, e1, p2, l2, u2, e2, e3, x
  end do
  read (*, *) nrow
  do r = 1, nrow
    read (*, *) n, (x(j), j = 1, GRAVELBED_NFEAT)
    call gravelbed_porosity_descriptors(n, x, p2, l2, u2, e2)
    write (*, '(3(es26.17e3, 1x), i3)') p2, l2, u2, e2
  end do
  write (*, '(i3)') 0
end program driver
"""

_C_DRIVER = f"""#include <stdio.h>
#include "gravelbed_porosity.h"
int main(void)
{{
    double ed[{MAXC + 1}] = {{0}}, m[{MAXC}] = {{0}}, x[GRAVELBED_NFEAT], fr, p1, l1, u1, p2, l2, u2;
    int n, r, nrow, vb, j, e1, e2, e3;
    if (scanf("%d", &nrow) != 1) return 1;
    for (r = 0; r < nrow; ++r) {{
        if (scanf("%d", &n) != 1) return 1;
        for (j = 0; j <= n; ++j) if (scanf("%lf", &ed[j]) != 1) return 1;
        for (j = 0; j < n; ++j) if (scanf("%lf", &m[j]) != 1) return 1;
        if (scanf("%lf %d", &fr, &vb) != 2) return 1;
        e1 = gravelbed_porosity_gsd_c(n, ed, m, fr, vb, &p1, &l1, &u1);
        e3 = gravelbed_descriptors_c(n, ed, m, fr, vb, x);
        e2 = gravelbed_porosity_descriptors_c(GRAVELBED_NFEAT, x, &p2, &l2, &u2);
        printf("%.17g %.17g %.17g %d %.17g %.17g %.17g %d %d", p1, l1, u1, e1, p2, l2, u2, e2, e3);
        for (j = 0; j < GRAVELBED_NFEAT; ++j) printf(" %.17g", x[j]);
        printf("\\n");
    }}
    if (scanf("%d", &nrow) != 1) return 1;
    for (r = 0; r < nrow; ++r) {{
        if (scanf("%d", &n) != 1) return 1;
        for (j = 0; j < GRAVELBED_NFEAT; ++j) if (scanf("%lf", &x[j]) != 1) return 1;
        e2 = gravelbed_porosity_descriptors_c(n, x, &p2, &l2, &u2);
        printf("%.17g %.17g %.17g %d\\n", p2, l2, u2, e2);
    }}
#ifdef CHECK_NULL /* the C implementation refuses a NULL output (the Fortran bind(c) entries cannot) */
    ed[0] = 1.0; ed[1] = 2.0; m[0] = 1.0;
    printf("%d\\n", gravelbed_porosity_gsd_c(1, ed, m, GRAVELBED_DEFAULT_FRICTION, GRAVELBED_DEFAULT_VIBRATED,
                                              0, &l1, &u1));
#else
    printf("0\\n");
#endif
    return 0;
}}
"""


def _run(cmd, cwd, stdin=None) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, cwd=cwd, input=stdin, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{r.stdout}\n{r.stderr}"
    return r


def _build(model, workdir, lang: str) -> str:
    """Generate, compile warning-free and link the driver; returns the executable."""
    workdir.mkdir(exist_ok=True)
    if lang == "fortran":
        codegen.write_fortran(model, workdir / "gravelbed_porosity.f90")
        (workdir / "driver.f90").write_text(_F_DRIVER)
        r = _run([GFORTRAN, *FFLAGS, "-c", "gravelbed_porosity.f90"], workdir)
        assert "Warning" not in r.stderr, r.stderr
        _run([GFORTRAN, *FFLAGS, "-o", "drv", "gravelbed_porosity.o", "driver.f90"], workdir)
    elif lang == "c":
        codegen.write_c(model, workdir / "gravelbed_porosity.c")
        (workdir / "driver.c").write_text(_C_DRIVER)
        r = _run([GCC, *CFLAGS, "-c", "gravelbed_porosity.c"], workdir)
        assert "warning" not in r.stderr, r.stderr
        _run([GCC, *CFLAGS, "-DCHECK_NULL", "-o", "drv", "gravelbed_porosity.o", "driver.c", "-lm"], workdir)
    else:  # the C driver against the Fortran module's bind(c) entries, through the one header
        codegen.write_c(model, workdir / "gravelbed_porosity.c")
        codegen.write_fortran(model, workdir / "gravelbed_porosity.f90")
        (workdir / "driver.c").write_text(_C_DRIVER)
        _run([GFORTRAN, *FFLAGS, "-c", "gravelbed_porosity.f90"], workdir)
        _run([GCC, *CFLAGS, "-c", "driver.c"], workdir)
        _run([GFORTRAN, "-o", "drv", "driver.o", "gravelbed_porosity.o"], workdir)
    return str(workdir / "drv")


def _text(gsds, direct=()) -> str:
    lines = [str(len(gsds))]
    for e, f, fr, vb in gsds:
        lines.append(" ".join([str(len(f)), *map(repr, map(float, e)), *map(repr, map(float, f)), repr(fr),
                               str(vb)]))  # fmt: skip
    lines.append(str(len(direct)))
    lines += [" ".join([str(n), *map(repr, map(float, x))]) for n, x in direct]
    return "\n".join(lines) + "\n"


def _parse(out: str, n_gsd: int, n_direct: int):
    lines = out.strip().splitlines()
    assert len(lines) == n_gsd + n_direct + 1, out[-2000:]
    gsd = np.array([[float(v) for v in ln.split()] for ln in lines[:n_gsd]]).reshape(n_gsd, -1)
    direct = np.array([[float(v) for v in ln.split()] for ln in lines[n_gsd : n_gsd + n_direct]])
    return gsd, direct.reshape(n_direct, 4), int(lines[-1])


def _run_driver(exe, workdir, gsds, direct=()):
    return _parse(_run([exe], workdir, _text(gsds, direct)).stdout, len(gsds), len(direct))


def _check_agreement(model: PortableModel, got: np.ndarray, gsds) -> dict:
    """Every output of the GSD entry, the descriptors and the descriptor entry against Python."""
    X = _features(model, gsds)
    d, code, dom = _expected(model, X)
    p = len(model.features)
    errs = {
        "descriptors": np.max(np.abs(got[:, 9 : 9 + p] - X)),
        "porosity": np.max(np.abs(got[:, 0] - d["porosity"])),
        "lower": np.max(np.abs(got[:, 1] - d["lower"])),
        "upper": np.max(np.abs(got[:, 2] - d["upper"])),
        "descriptor entry": np.max(np.abs(got[:, 4:7] - got[:, 0:3])),
    }
    assert all(v < TOL for v in errs.values()), errs
    assert np.array_equal(got[:, 3].astype(int), code)
    assert np.array_equal(got[:, 7].astype(int), code)
    assert np.all(got[:, 8] == 0)
    return {"errs": errs, "code": code, "dom": dom, "details": d}


# ------------------------------------------------------------------------------------------ tests


def test_descriptor_table_covers_every_model_input():
    """The generated code computes every input either feature set can take (and nothing is missed if a
    feature is added to gravelbed.learn.features)."""
    row = feature_row(scale_free_descriptors(GrainSizeSample.lognormal(5.0, 1.6)), 0.3, "vibrated")
    assert set(row) == set(SAMPLE_DESCRIPTORS) and len(SAMPLE_DESCRIPTORS) == 25
    assert all(set(fs) <= set(SAMPLE_DESCRIPTORS) for fs in FEATURE_SETS.values())


@need_gfortran
@need_gcc
@pytest.mark.parametrize("lang", ["fortran", "c", "c-calls-fortran"])
def test_generated_code_matches_python_on_random_gsds(model_file, tmp_path, lang):
    """1000 random GSDs, inside and outside the domain: descriptors, porosity, interval and status code of
    the GSD entry and of the descriptor entry (fed the descriptors the code computed) equal Python's."""
    m = load_model(model_file)
    gsds = _gsds(N_RANDOM, seed=11)
    gsds.append((np.array([1.0, 2.0, 4.0]), np.array([-1e-13, 1.0 + 1e-13]), 0.35, 0))  # round-off < 0
    exe = _build(model_file, tmp_path / lang, lang)
    got, _, null_out = _run_driver(exe, tmp_path / lang, gsds)
    r = _check_agreement(m, got, gsds)
    code = r["code"]
    paths = {bits for bits in (OK, OOR, FAR, OOR | FAR) if np.any((code & (OOR | FAR)) == bits)}
    # every path exercised (inside, range only, far only, both) — but with all 25 inputs no random GSD is
    # far from every training row and still inside every range; "far only" is the same generated code,
    # exercised by the models of one feature set
    need = {OK, OOR, OOR | FAR} | ({FAR} if len(m.features) < len(SAMPLE_DESCRIPTORS) else set())
    assert paths >= need, (paths, np.bincount(code))
    assert null_out == (E_NFRAC if lang == "c" else 0)  # C: a NULL output pointer is refused


@need_gfortran
def test_fortran_optional_factors_default_to_the_python_defaults(tmp_path):
    """Without friction and vibrated the Fortran entry uses gravelbed's defaults (0.35, poured)."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_sample_model("percentiles")))
    m = load_model(path)
    d = tmp_path / "f"
    d.mkdir()
    codegen.write_fortran(path, d / "gravelbed_porosity.f90")
    (d / "t.f90").write_text(
        "program t\n  use gravelbed_porosity_mod\n  implicit none\n  integer :: e\n  real(dp) :: p, lo, up\n"
        "  call gravelbed_porosity_gsd(2, [1.0_dp, 2.0_dp, 4.0_dp], [0.5_dp, 0.5_dp], p, lo, up, e)\n"
        "  write (*, '(3(es26.17e3, 1x), i3)') p, lo, up, e\nend program t\n"
    )
    _run([GFORTRAN, *FFLAGS, "-o", "t", "gravelbed_porosity.f90", "t.f90"], d)
    p, lo, up, e = _run([str(d / "t")], d).stdout.split()
    X = _features(m, [(np.array([1.0, 2.0, 4.0]), np.array([0.5, 0.5]), 0.35, 0)])
    det, code, _ = _expected(m, X)
    assert abs(float(p) - det["porosity"][0]) < TOL and abs(float(up) - det["upper"][0]) < TOL
    assert abs(float(lo) - det["lower"][0]) < TOL and int(e) == code[0]


@need_gfortran
@need_gcc
def test_outside_the_domain_warning_code_and_widened_interval(tmp_path):
    """A sand-gravel mixture on frictional grains (friction 1.5, training 0.2-0.6), far from every
    training point: warning bits 1 and 4, the value returned, and the interval widened by distance /
    threshold exactly as in Python."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_sample_model("percentiles")))
    m = load_model(path)
    e = 2.0 ** np.arange(-4.0, 7.01, 0.25)
    psi = np.log2(np.sqrt(e[:-1] * e[1:]))
    f = 0.7 * np.exp(-0.5 * ((psi - 4.5) / 0.3) ** 2) / np.exp(-0.5 * ((psi - 4.5) / 0.3) ** 2).sum()
    f += 0.3 * np.exp(-0.5 * ((psi + 2.0) / 0.3) ** 2) / np.exp(-0.5 * ((psi + 2.0) / 0.3) ** 2).sum()
    gsd = [(e, f / f.sum(), 1.5, 0)]
    X = _features(m, gsd)
    det, code, dom = _expected(m, X)
    ratio = dom["distance"][0] / m.domain.threshold
    assert ratio > 2 and code[0] & FAR and code[0] & OOR
    plain = m.interval_halfwidth(det["std"], None, X, dom["inside"])[0]  # the half-width before widening
    for lang in ("fortran", "c"):
        exe = _build(path, tmp_path / lang, lang)
        got, _, _ = _run_driver(exe, tmp_path / lang, gsd)
        poros, lower, upper, ierr = got[0, :4]
        assert int(ierr) == code[0] and np.isfinite(poros)
        assert abs(poros - det["porosity"][0]) < TOL
        assert abs(lower - det["lower"][0]) < TOL and abs(upper - det["upper"][0]) < TOL
        assert lower > 0 or upper < 1  # one side not cut at 0 or 1
        half = upper - poros if upper < 1 else poros - lower
        assert abs(half - plain * ratio) < TOL and half > 2 * plain


def _python_refuses(e, f, fr, vb) -> bool:
    """True when GrainSizeSample / feature_row refuse the GSD (a ValueError), as they must."""
    try:
        smp = GrainSizeSample.from_class_fractions(e, f)
        feature_row(scale_free_descriptors(smp), fr, PROTOCOLS[vb] if vb in (0, 1) else "shaken")
    except ValueError:
        return True
    return False


def _bad_gsds():
    """(gsd, code): every invalid input of the GSD entry."""
    e, f = np.array([1.0, 2.0, 4.0, 8.0]), np.array([0.2, 0.5, 0.3])
    cases = []

    def add(code, e=e, f=f, fr=0.35, vb=0):
        cases.append(((np.asarray(e, float), np.asarray(f, float), fr, vb), code))

    add(E_NFRAC, e=[1.0], f=[])
    add(E_NONFINITE, e=[1.0, np.nan, 4.0, 8.0])
    add(E_NONFINITE, e=[1.0, 2.0, 4.0, np.inf])
    add(E_NONFINITE, f=[0.2, np.nan, 0.3])
    add(E_NONFINITE, fr=float("inf"))
    add(E_EDGES, e=[1.0, 2.0, 2.0, 8.0])
    add(E_EDGES, e=[1.0, 4.0, 2.0, 8.0])
    add(E_EDGES, e=[0.0, 2.0, 4.0, 8.0])
    add(E_EDGES, e=[-1.0, 2.0, 4.0, 8.0])
    add(E_NEGATIVE, f=[-1e-9, 0.5 + 1e-9, 0.5])
    add(E_SUM, f=f * 1.01)
    add(E_SUM, f=f * 0.99)
    add(E_SUM, f=[0.0, 0.0, 0.0])
    add(E_FACTOR, fr=-0.01)
    add(E_FACTOR, fr=10.5)
    add(E_FACTOR, vb=2)
    add(E_FACTOR, vb=-1)
    for gsd, _ in cases:
        assert _python_refuses(*gsd), gsd
    return cases


@need_gfortran
@need_gcc
@pytest.mark.parametrize("lang", ["fortran", "c"])
def test_invalid_inputs_give_their_code_and_nan(model_file, tmp_path, lang):
    m = load_model(model_file)
    cases = _bad_gsds()
    good = _features(m, [(np.array([1.0, 2.0, 4.0]), np.array([0.3, 0.7]), 0.35, 0)])[0]
    p = len(m.features)
    direct = [(p + 1, good), (p - 1, good), (p, np.where(np.arange(p) == 0, np.nan, good)),
              (p, np.where(np.arange(p) == p - 2, np.inf, good))]  # fmt: skip
    codes = [E_NFRAC, E_NFRAC, E_NONFINITE, E_NONFINITE]
    if m.fraction_features:  # the descriptor entry checks given fractions as Python's predict does
        i, j = (m.features.index(f) for f in m.fraction_features[:2])
        neg = good.copy()
        neg[i], neg[j] = -1e-6, neg[j] + neg[i] + 1e-6
        is_frac = np.isin(m.features, m.fraction_features)
        direct += [(p, neg), (p, np.where(is_frac, good * 1.01, good))]
        codes += [E_NEGATIVE, E_SUM]
        for row in (neg, direct[-1][1]):
            with pytest.raises(InputError):
                m.predict_details(row[None, :], warn=False)
    exe = _build(model_file, tmp_path / lang, lang)
    got, got_direct, _ = _run_driver(exe, tmp_path / lang, [c[0] for c in cases], direct)
    assert got[:, 3].astype(int).tolist() == [c[1] for c in cases]
    assert got[:, 8].astype(int).tolist() == [c[1] for c in cases]  # gravelbed_descriptors: same codes
    assert np.all(np.isnan(got[:, 0:3])) and np.all(np.isnan(got[:, 9:]))
    assert got_direct[:, 3].astype(int).tolist() == codes and np.all(np.isnan(got_direct[:, :3]))


@need_gfortran
@need_gcc
def test_clipped_porosity_sets_bit_2(tmp_path):
    """A model with a wide output scale leaves (0, 1) far from the training GSDs: clipped, bit 2 added."""
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_sample_model("percentiles", seed=5, y_scale=0.6, K=2, h=8)))
    m = load_model(path)
    gsds = _gsds(400, seed=4)
    code = _expected(m, _features(m, gsds))[1]
    assert np.any(code & CLIPPED) and np.any(code == OK)
    for lang in ("fortran", "c"):
        got, _, _ = _run_driver(_build(path, tmp_path / lang, lang), tmp_path / lang, gsds)
        _check_agreement(m, got, gsds)


def _shipped():
    path = shipped_model_path()
    if not path.is_file():
        pytest.skip(f"no shipped model at {path}")
    return path


@need_gfortran
@need_gcc
def test_shipped_model_exports_and_matches_python(tmp_path):
    """The shipped default model: both languages agree with Python on log-normal GSDs (inside its
    domain when narrow) and on host-model classes and mixtures."""
    path = _shipped()
    m = load_model(path)
    rs = np.random.default_rng(8)
    gsds = [(*_lognormal(rs, (1.1, 1.7)), float(rs.uniform(0.2, 0.6)), i % 2) for i in range(300)]
    gsds += _gsds(300, seed=9)
    for lang in ("fortran", "c"):
        got, _, _ = _run_driver(_build(path, tmp_path / lang, lang), tmp_path / lang, gsds)
        code = _check_agreement(m, got, gsds)["code"]
        assert np.any(code == OK) and np.any(code & FAR)


def test_header_documents_codes_domain_and_keeps_model_text_out_of_code(tmp_path):
    doc = _sample_model("fractions")
    doc["interval"]["method"] = "conformal */ int evil = 1; /* \n end module"
    doc["dataset"]["file"] = "x\n  call system('rm -rf /')"
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    f90 = codegen.fortran_source(path)
    header, src = codegen.c_sources(path)
    for name, value, meaning in SAMPLE_CODES:
        assert f"{value:>3d} {name}: {meaning}" in header and f"{name} = {value}" in f90
        assert f"#define {name} ({value})" in header
    assert "int evil" not in src and "*/ int" not in header and "\n  call system" not in f90
    assert f"{doc['domain']['threshold']:.9g}" in header
    assert "frac_psi_m4_m3p5: mass fraction with -4 <= log2(D/D50) < -3.5" in f90
    assert f90.isascii() and header.isascii() and src.isascii()


def test_sample_model_export_refusals(tmp_path):
    doc = _sample_model("percentiles")
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="takes no location"):
        codegen.fortran_source(path, default_location=0.01)
    for edit, msg in (
        (lambda d: d.pop("domain"), "applicability domain"),
        (lambda d: d.pop("interval"), "carries none"),
        (lambda d: d["input_schema"]["features"].__setitem__(0, "d50_mm"), "not descriptors"),
    ):
        bad = copy.deepcopy(doc)
        edit(bad)
        with pytest.raises(ValueError, match=msg):
            codegen.c_sources(PortableModel(bad))


def test_cli_export_defaults_to_the_shipped_model(tmp_path, monkeypatch):
    import gravelbed.learn.campaign_training as ct

    model = tmp_path / "shipped.json"
    model.write_text(json.dumps(_sample_model("percentiles")))
    monkeypatch.setattr(ct, "shipped_model_path", lambda: model)
    runner = CliRunner()
    out = tmp_path / "gravelbed_porosity.c"
    r = runner.invoke(app, ["export", "--format", "c", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "gravelbed_porosity_gsd_c" in (tmp_path / "gravelbed_porosity.h").read_text()
    assert out.read_text() == codegen.c_sources(model)[1]
    f90 = tmp_path / "g.f90"
    r = runner.invoke(app, ["export", "--format", "fortran", "-o", str(f90), "--model", str(model)])
    assert r.exit_code == 0 and "gravelbed_porosity_gsd" in f90.read_text()
    r = runner.invoke(
        app, ["export", str(model), "--format", "fortran", "-o", str(f90), "--model", str(model)]
    )
    assert r.exit_code == 2 and "give the model once" in r.output
    r = runner.invoke(app, ["export", "--format", "fortran", "-o", str(f90), "--default-location", "0.01"])
    assert r.exit_code == 2 and "no location" in r.output
    monkeypatch.setattr(ct, "shipped_model_path", lambda: tmp_path / "missing.json")
    r = runner.invoke(app, ["export", "--format", "fortran", "-o", str(f90)])
    assert r.exit_code == 2 and "not installed" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["export", "--format", "vtk", "-o", str(tmp_path / "x.vtk")])
    assert r.exit_code == 2 and "snapshot" in r.output
