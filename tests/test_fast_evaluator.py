"""The Rust evaluator of the folded surrogate (``gravelbed._dem.folded_forward``, crates/surrogate)
against the numpy reference path of :func:`gravelbed.learn.evaluator.folded_forward`.

The activation and the evaluator are tested bit by bit in Rust (crates/surrogate/tests); here: the
Python path uses it, agrees with numpy on real model shapes, inside and far outside the training
range, keeps the input validation and the NaN behaviour, and is independent of the thread count.
"""

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from gravelbed.learn import evaluator
from gravelbed.learn.evaluator import fold_network, folded_forward, rust_evaluator
from gravelbed.learn.inputs import InputError
from gravelbed.learn.portable import OutOfTrainingRangeWarning, PhysicalBoundsWarning, load_model

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "examples" / "coupling" / "model.json"  # a trained model: 3 inputs, 8 hidden, K = 5

pytestmark = pytest.mark.skipif(
    rust_evaluator() is None, reason="gravelbed._dem has no folded_forward (extension not rebuilt)"
)


def _network(p: int, h: int, K: int, seed: int):
    """A random folded ensemble of the trained networks' size: standardised inputs, |W1| ~ 1."""
    rs = np.random.RandomState(seed)
    x_mean = rs.uniform(0.0, 0.5, p)
    x_scale = rs.uniform(0.05, 0.3, p)
    W1 = rs.normal(0.0, 1.5, (K, p, h))
    b1 = rs.normal(0.0, 1.0, (K, h))
    W2 = rs.normal(0.0, 1.0, (K, h))
    b2 = rs.normal(0.0, 0.3, K)
    A, c, B, d = fold_network(x_mean, x_scale, W1, b1, W2, b2, 0.35, 0.05)
    X = x_mean + x_scale * rs.normal(0.0, 1.5, (5000, p))
    return X, A, c, B, d


def _both(X, A, c, B, d, precision="f64"):
    return (
        folded_forward(X, A, c, B, d, evaluator="rust", precision=precision),
        folded_forward(X, A, c, B, d, evaluator="numpy"),
    )


@pytest.mark.parametrize(
    "p,h,K",
    [(3, 8, 1), (10, 8, 1), (3, 8, 5), (10, 8, 5), (12, 16, 5)],
    ids=["paper-cls2", "paper-cls1", "cls2-K5", "cls1-K5", "v2-like"],
)
def test_rust_equals_numpy_on_model_shapes(p, h, K):
    X, A, c, B, d = _network(p, h, K, seed=p * 100 + h + K)
    rust, ref = _both(X, A, c, B, d)  # members
    assert rust.shape == ref.shape == (X.shape[0], K)
    assert np.max(np.abs(rust - ref)) <= 1e-9
    Bm, dm = B.sum(axis=1, keepdims=True) / K, np.array([d.mean()])
    rust, ref = _both(X, A, c, Bm, dm)  # ensemble mean
    assert np.max(np.abs(rust - ref)) <= 1e-12  # a few ulp in practice
    # f32: these random networks have |A| up to ~30 on standardised inputs of ~5 sigma (rounding of
    # the first layer ~1e-6 of its terms) and outputs of ~0.05 per unit: within 1e-5
    for Bx, dx in ((B, d), (Bm, dm)):
        rust, ref = _both(X, A, c, Bx, dx, precision="f32")
        assert np.max(np.abs(rust - ref)) <= 1e-5


@pytest.mark.parametrize("precision,tol", [("f64", 1e-9), ("f32", 1e-6)])
def test_rust_equals_numpy_on_the_example_model(precision, tol):
    rust, ref = load_model(MODEL), load_model(MODEL)
    ref.evaluator = "numpy"
    rust.evaluator = "rust"
    rust.precision = precision
    rs = np.random.RandomState(4)
    f = rs.uniform(0.0, 1.0, 20000)
    loc = rs.uniform(rust.train_min[0], rust.train_max[0], f.size)  # inside the training range
    X = np.column_stack([loc, f, 1.0 - f])
    assert np.max(np.abs(rust.predict(X) - ref.predict(X))) <= tol
    assert np.max(np.abs(rust.predict_members(X) - ref.predict_members(X))) <= tol
    dr, dn = rust.predict_details(X), ref.predict_details(X)
    for k in ("porosity", "lower", "upper", "std"):
        assert np.max(np.abs(dr[k] - dn[k])) <= tol, k
    for k in ("clipped", "out_of_range"):
        assert np.array_equal(dr[k], dn[k]), k


# f32 far outside: the first layer's terms grow with the scale and a unit whose pre-activation
# lands near 0 carries their f32 rounding (measured 1.7e-6 at 1e2, 2.3e-5 at 1e4, 4e-8 once every
# unit saturates at 1e6 and beyond); such rows are far outside the domain anyway
@pytest.mark.parametrize("precision,tol", [("f64", 1e-9), ("f32", 1e-4)])
@pytest.mark.parametrize("scale", [1e2, 1e4, 1e8, -1e6])
def test_rows_far_outside_the_range_saturate_alike(scale, precision, tol):
    X, A, c, B, d = _network(10, 8, 5, seed=9)
    Xfar = X * scale  # pre-activations of |u| up to ~1e9: every unit at exactly +-1
    rust, ref = _both(Xfar, A, c, B, d, precision)
    assert np.all(np.isfinite(rust))
    assert np.max(np.abs(rust - ref)) <= tol
    m = load_model(MODEL)
    m.precision = precision
    rows = np.array([[0.01, 0.3, 0.7]]) * scale
    members = {}
    for ev in ("rust", "numpy"):
        m.evaluator = ev
        members[ev] = m.predict_members(rows, validate=False)
        with pytest.warns(OutOfTrainingRangeWarning):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", PhysicalBoundsWarning)
                m.predict(rows, validate=False)
    assert np.max(np.abs(members["rust"] - members["numpy"])) <= tol


def test_nan_rows_are_rejected_or_stay_nan_as_with_numpy():
    m = load_model(MODEL)
    f = np.linspace(0.0, 1.0, 40)
    X = np.column_stack([np.full(f.size, 0.01), f, 1.0 - f])
    X[[3, 17], [1, 0]] = np.nan
    X[25, 2] = np.inf
    raised, raw = {}, {}
    for ev in ("rust", "numpy"):
        m.evaluator = ev
        with pytest.raises(InputError) as info:  # validation first, whatever the evaluator
            m.predict(X)
        raised[ev] = str(info.value)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw[ev] = (m.predict(X, validate=False), m.predict_members(X, validate=False))
    assert raised["rust"] == raised["numpy"] and "row 3" in raised["rust"]
    for r, n in zip(raw["rust"], raw["numpy"], strict=True):
        assert np.array_equal(np.isnan(r), np.isnan(n))
        ok = ~np.isnan(n)
        assert np.max(np.abs(r[ok] - n[ok])) <= 1e-6  # the default, f32
    assert np.isnan(raw["rust"][0][[3, 17]]).all() and np.isnan(raw["rust"][1][:, [3, 17]]).all()


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_thread_counts_give_identical_bits(precision):
    X, A, c, B, d = _network(12, 16, 5, seed=2)
    X = np.tile(X, (4, 1))  # 20000 rows: several parallel chunks of 2048
    one = folded_forward(X, A, c, B, d, threads=1, evaluator="rust", precision=precision)
    for threads in (2, 4, None):
        y = folded_forward(X, A, c, B, d, threads=threads, evaluator="rust", precision=precision)
        assert np.array_equal(y.view(np.uint64), one.view(np.uint64)), threads


def test_the_switch_picks_the_evaluator(monkeypatch):
    calls = []
    real = rust_evaluator()
    real_checked = evaluator._rust_checked_forward("rust")

    def spy(*args, **kw):
        calls.append(("folded_forward", kw))
        return real(*args, **kw)

    def spy_checked(*args, **kw):
        calls.append(("checked_forward", kw))
        return real_checked(*args, **kw)

    monkeypatch.setattr(evaluator, "_rust_forward", spy)
    monkeypatch.setattr(evaluator, "_rust_checked", spy_checked)
    m = load_model(MODEL)
    X = np.array([[0.01, 0.3, 0.7], [0.02, 0.6, 0.4]])
    fast = m.predict(X)
    # the default ("auto") takes Rust, in f32: checks and network in one call
    assert calls == [("checked_forward", {"threads": None, "precision": "f32"})]
    assert np.array_equal(m.predict(X, validate=False), fast)  # unchecked: the network alone
    assert calls[-1] == ("folded_forward", {"threads": None, "precision": "f32"})
    monkeypatch.setattr(evaluator, "DEFAULT_EVALUATOR", "numpy")
    ref = m.predict(X)
    assert len(calls) == 2  # forced to numpy: Rust not called
    assert np.max(np.abs(fast - ref)) <= 1e-6  # f32 against the float64 reference
    m.evaluator = "rust"  # the model's own setting wins over the module default
    m.threads = 2
    m.precision = "f64"
    assert np.max(np.abs(m.predict(X) - ref)) <= 1e-12
    assert calls[-1] == ("checked_forward", {"threads": 2, "precision": "f64"})
    m.precision = None
    monkeypatch.setattr(evaluator, "_rust_checked", None)  # an extension without checked_forward
    assert np.max(np.abs(m.predict(X) - ref)) <= 1e-6  # the separate calls
    assert calls[-1] == ("folded_forward", {"threads": 2, "precision": "f32"})
    monkeypatch.setattr(evaluator, "_rust_forward", None)  # an extension without folded_forward
    m.evaluator = None
    monkeypatch.setattr(evaluator, "DEFAULT_EVALUATOR", "auto")
    assert np.array_equal(m.predict(X), ref)  # auto falls back to numpy
    m.evaluator = "rust"
    with pytest.raises(RuntimeError, match="folded_forward"):
        m.predict(X)
    with pytest.raises(ValueError, match="evaluator"):
        folded_forward(X, m._A, m._c, m._B, m._d, evaluator="fortran")


@pytest.mark.parametrize(
    "bad,arg",
    [
        ({"X": np.zeros((4, 2))}, "`X`"),
        ({"X": np.zeros(3)}, "`X`"),
        ({"c": np.zeros(7)}, "`c`"),
        ({"B": np.zeros((7, 1))}, "`B`"),
        ({"B": np.zeros(8)}, "`B`"),
        ({"d": np.zeros(2)}, "`d`"),
        ({"A": np.zeros((3, 8, 1))}, "`A`"),
        ({"threads": 0}, "`threads`"),
    ],
)
def test_binding_shape_errors_are_value_errors_naming_the_argument(bad, arg):
    from gravelbed import _dem

    kw = {
        "X": np.zeros((4, 3)),
        "A": np.zeros((3, 8)),
        "c": np.zeros(8),
        "B": np.zeros((8, 1)),
        "d": np.zeros(1),
    }
    kw.update(bad)
    with pytest.raises(ValueError, match=arg):
        _dem.folded_forward(**kw)


def test_fast_prediction_needs_neither_sklearn_nor_pandas():
    code = (
        "import sys, numpy as np\n"
        "from gravelbed.learn.portable import load_model, rust_evaluator\n"
        f"m = load_model({str(MODEL)!r})\n"
        "p = m.predict(np.array([[0.01, 0.3, 0.7], [0.02, 0.2, 0.8]]))\n"
        "assert p.shape == (2,) and np.all((p > 0) & (p < 1))\n"
        "assert rust_evaluator() is not None and 'gravelbed._dem' in sys.modules\n"
        "bad = [k for k in sys.modules if k.split('.')[0] in ('sklearn', 'pandas', 'scipy')]\n"
        "assert not bad, bad\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr


def test_shipped_model_rust_equals_numpy_for_every_output_and_row_count():
    """The shipped v2 model (K = 5 members of 18 -> 32 -> 1, block-diagonal member outputs) through the
    Rust tiles (8 rows x 8 or 4 units) against the numpy reference: members, mean and predict_details, at
    row counts that are not multiples of the tile, to 1e-12 relative (measured: ~1e-15)."""
    from gravelbed.learn.portable import load_shipped_model

    m = load_shipped_model()
    m.precision = "f64"  # the double-precision kernels (f32: the test below)
    D = m.domain
    X = D.points * D.scale + D.mean
    rng = np.random.default_rng(0)
    for n in (1, 7, 9, 333):
        a, b = X[rng.integers(0, len(X), n)], X[rng.integers(0, len(X), n)]
        lam = rng.uniform(0.0, 1.0, (n, 1))
        M = lam * a + (1.0 - lam) * b  # mixtures of two training GSDs
        res = {}
        for ev in ("rust", "numpy"):
            m.evaluator = ev
            res[ev] = (
                m.predict_members(M, validate=False),
                m.predict(M, validate=False, warn=False),
                m.predict_details(M, validate=False, warn=False),
            )
        m.evaluator = None
        (pr, mr, dr), (pn, mn, dn) = res["rust"], res["numpy"]
        np.testing.assert_allclose(pr, pn, rtol=1e-12, atol=0)
        np.testing.assert_allclose(mr, mn, rtol=1e-12, atol=0)
        for k in ("porosity", "lower", "upper", "std", "domain_distance"):
            np.testing.assert_allclose(dr[k], dn[k], rtol=1e-12, atol=1e-15, err_msg=k)


def test_f32_kernels_agree_with_the_float64_reference_on_the_shipped_model():
    """The default arithmetic of the Rust evaluator (``precision="f32"``, crates/surrogate ``kernel32``)
    on every training row of the shipped model and 20 000 mixtures of two: porosity, members and the
    interval within 1e-6 of the numpy float64 reference (measured 2026-12-21 with the units-in-lanes
    AVX-512 kernel on these rows: 1.5e-8 for the mean, 3.0e-8 for a member; the bound leaves a 30x margin
    and stays 3700x below the held-out RMSE, 3.7e-3); the domain verdict and distance are not touched by
    the precision (the same bits)."""
    from gravelbed.learn.portable import load_shipped_model

    m = load_shipped_model()
    D = m.domain
    X = D.points * D.scale + D.mean
    rng = np.random.default_rng(5)
    a, b = X[rng.integers(0, len(X), 20000)], X[rng.integers(0, len(X), 20000)]
    lam = rng.uniform(0.0, 1.0, (20000, 1))
    for M in (X, lam * a + (1.0 - lam) * b):
        res = {}
        for ev, prec in (("rust", "f32"), ("numpy", None), ("rust", "f64")):
            m.evaluator, m.precision = ev, prec
            res[ev, prec] = (
                m.predict(M, validate=False, warn=False),
                m.predict_members(M, validate=False),
                m.predict_details(M, validate=False, warn=False),
            )
        m.evaluator = m.precision = None
        (p32, k32, d32), (pn, kn, dn) = res["rust", "f32"], res["numpy", None]
        assert np.max(np.abs(p32 - pn)) <= 1e-6
        assert np.max(np.abs(k32 - kn)) <= 1e-6
        for k in ("porosity", "lower", "upper", "std"):
            assert np.max(np.abs(d32[k] - dn[k])) <= 1e-6, k
        assert np.array_equal(d32["inside_domain"], res["rust", "f64"][2]["inside_domain"])
        assert np.array_equal(d32["domain_distance"], res["rust", "f64"][2]["domain_distance"])
        assert np.array_equal(d32["out_of_range"], dn["out_of_range"])
        # the errors are real (f32 is not secretly f64) but tiny
        assert 0.0 < np.max(np.abs(p32 - pn))


def test_precision_is_checked_and_f64_stays_available():
    X, A, c, B, d = _network(12, 16, 5, seed=3)
    with pytest.raises(ValueError, match="precision"):
        folded_forward(X, A, c, B, d, precision="f16")
    from gravelbed import _dem

    with pytest.raises(ValueError, match="`precision`"):
        _dem.folded_forward(X, A, c, B, d, precision="f16")
    ref = folded_forward(X, A, c, B, d, evaluator="numpy")
    assert np.max(np.abs(folded_forward(X, A, c, B, d, evaluator="rust", precision="f64") - ref)) <= 1e-9
    # an existing caller of the binding without `precision` gets the float64 kernels
    assert np.array_equal(_dem.folded_forward(X, A, c, B, d), folded_forward(X, A, c, B, d, precision="f64"))
