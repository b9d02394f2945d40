"""The Rust applicability-domain search and input checks (``gravelbed._dem.DomainIndex``,
``check_inputs``; crates/surrogate) against their numpy references in :mod:`gravelbed.learn.domain` and
:mod:`gravelbed.learn.inputs`, on the shipped v2 model: same distances (to ~1e-15), same verdicts, same
bits for any thread count, the same error for each kind of bad input, and pruning that really prunes."""

import warnings

import numpy as np
import pytest

from gravelbed.learn.domain import _rust_domain_index
from gravelbed.learn.inputs import InputError, _check_values
from gravelbed.learn.portable import load_shipped_model

pytestmark = pytest.mark.skipif(
    _rust_domain_index() is None, reason="gravelbed._dem has no DomainIndex (extension not rebuilt)"
)


@pytest.fixture(scope="module")
def model():
    return load_shipped_model()


def _queries(model, kind: str, n: int = 4000, seed: int = 0) -> np.ndarray:
    """Rows of raw inputs: training rows, mixtures of two training GSDs (valid GSDs, mostly inside),
    jittered training rows, random Dirichlet GSDs (mostly far outside)."""
    D = model.domain
    X = D.points * D.scale + D.mean
    # the round trip through the standardised points leaves ~1e-19 below an empty class: clip, as the
    # training rows were (the input check refuses a negative fraction)
    frac = [k for k, f in enumerate(model.features) if f.startswith("frac_psi")]
    X[:, frac] = np.maximum(X[:, frac], 0.0)
    rs = np.random.default_rng(seed)
    i, j = rs.integers(0, len(X), n), rs.integers(0, len(X), n)
    if kind == "train":
        return np.ascontiguousarray(X[i])
    if kind == "mix":
        lam = rs.uniform(0, 1, (n, 1))
        q = lam * X[i] + (1 - lam) * X[j]
        q[:, -1] = rs.integers(0, 2, n)
        return q
    if kind == "jitter":
        q = X[i].copy()
        q[:, :16] = np.clip(q[:, :16] + rs.normal(0, 0.02, (n, 16)), 0, None)
        q[:, :16] /= q[:, :16].sum(axis=1, keepdims=True)
        return q
    q = np.zeros((n, X.shape[1]))
    q[:, 3:12] = rs.dirichlet(np.ones(9), n)
    q[:, 16] = rs.uniform(0.2, 0.6, n)
    q[:, 17] = rs.integers(0, 2, n)
    return q


def _brute(model, M):
    D = model.domain
    Z = (M - D.mean) / D.scale
    return np.array([np.sqrt(((D.points - z) ** 2).sum(axis=1)).min() for z in Z])


@pytest.mark.parametrize("kind", ["train", "mix", "jitter", "dirichlet"])
def test_rust_distance_equals_numpy_and_brute_force(model, kind):
    M = _queries(model, kind)
    rust = model.domain.check(M, evaluator="rust")
    ref = model.domain.check(M, evaluator="numpy")
    exact = _brute(model, M[:1500])
    tol = 1e-12 * np.maximum(exact, 1.0)
    assert np.all(np.abs(rust["distance"][:1500] - exact) <= tol)
    assert np.all(np.abs(rust["distance"] - ref["distance"]) <= 1e-12 * np.maximum(ref["distance"], 1.0))
    np.testing.assert_array_equal(rust["in_range"], ref["in_range"])
    # the verdict may differ only for a distance within rounding of the threshold
    diff = rust["inside"] != ref["inside"]
    assert np.all(np.abs(ref["distance"][diff] - model.domain.threshold) <= 1e-12)
    np.testing.assert_allclose(rust["widen"], ref["widen"], rtol=1e-12)


def test_rust_domain_is_bit_identical_for_any_thread_count(model):
    M = np.vstack([_queries(model, k, 3000, seed=2) for k in ("mix", "dirichlet")])
    d1 = model.domain.check(M, evaluator="rust", threads=1)["distance"]
    for t in (2, 3, None):
        d = model.domain.check(M, evaluator="rust", threads=t)["distance"]
        assert d.tobytes() == d1.tobytes(), t
    # a row's result does not depend on the rows around it
    sub = model.domain.check(M[777:778], evaluator="rust")["distance"]
    assert sub.tobytes() == d1[777:778].tobytes()


def test_non_finite_rows_and_the_pruning_ratio(model):
    M = _queries(model, "mix", 200, seed=4)
    M[3, 2], M[5, 0], M[5, 1] = np.nan, np.inf, np.nan
    M[7, 16] = -np.inf
    for ev in ("rust", "numpy"):
        d = model.domain.check(M, evaluator=ev)
        assert np.isnan(d["distance"][[3, 5]]).all() and d["distance"][7] == np.inf, ev
        assert not d["inside"][[3, 5, 7]].any(), ev
    ix = model.domain._index
    _, st = ix.search_stats(_queries(model, "mix", 2000, seed=5))
    # brute force computes every training row's distance; the pruned search bounds a fraction of them
    # (in a subspace of fewer dimensions) and computes very few exact distances
    assert ix.dims < ix.inputs
    assert st["bounds"] / st["rows"] < 0.5 * ix.points
    assert st["exact"] / st["rows"] < 5


def _errors(model, M, evaluator):
    model.evaluator = evaluator
    try:
        with pytest.raises(InputError) as exc:
            model.predict(M, warn=False)
    finally:
        model.evaluator = None
    return str(exc.value)


@pytest.mark.parametrize("problem", ["nan", "inf", "negative", "sum"])
def test_rust_and_numpy_checks_give_the_same_error(model, problem):
    M = _queries(model, "train", 20000, seed=6)
    if problem == "nan":
        M[12345, 4] = np.nan
        M[17000, 0] = np.inf
    elif problem == "inf":
        M[9000, 17] = -np.inf
    elif problem == "negative":
        M[15000, 7] -= 0.3
        M[15000, 8] += 0.3
        M[16000, 2] = -1e-3
        M[16000, 3] += 1e-3
    else:
        M[5000:5003, 9] += 0.01
    msg = _errors(model, M, "rust")
    assert msg == _errors(model, M, "numpy")
    assert {"nan": "row 12345", "inf": "row 9000", "negative": "row 15000", "sum": "row 5000"}[problem] in msg


def test_rust_checks_return_the_column_range(model):
    M = _queries(model, "jitter", 10000, seed=7)
    tol = model.fraction_sum_tolerance
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = _check_values(M, model.features, model._fraction_idx, tol, "rust", None)
        n = _check_values(M, model.features, model._fraction_idx, tol, "numpy", None)
    np.testing.assert_array_equal(r[0], n[0])
    np.testing.assert_array_equal(r[1], n[1])


def test_predict_details_agrees_between_rust_and_numpy(model):
    M = np.vstack([_queries(model, k, 500, seed=8) for k in ("train", "mix", "dirichlet")])
    out = {}
    for ev, prec in (("rust", "f64"), ("numpy", None), ("rust", "f32")):
        model.evaluator, model.precision = ev, prec
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out[ev, prec] = model.predict_details(M)
    model.evaluator = model.precision = None
    rust, ref, r32 = out["rust", "f64"], out["numpy", None], out["rust", "f32"]
    np.testing.assert_array_equal(rust["inside_domain"], ref["inside_domain"])
    for key in ("porosity", "lower", "upper", "domain_distance"):
        np.testing.assert_allclose(rust[key], ref[key], rtol=1e-12, atol=1e-12)
    # the default f32 network moves porosity and interval by < 1e-6, the domain not at all
    np.testing.assert_array_equal(r32["inside_domain"], ref["inside_domain"])
    np.testing.assert_array_equal(r32["domain_distance"], rust["domain_distance"])
    for key in ("porosity", "lower", "upper"):
        np.testing.assert_allclose(r32[key], ref[key], rtol=0, atol=1e-6)


def test_flag_search_gives_the_exact_verdict_at_the_threshold(model):
    """Rows on mixtures of two training GSDs placed by bisection where the exact (Rust) distance
    crosses the threshold, then stepped by a few ulps of the mixing weight: ``flags`` (the k-d tree
    search) must give ``check``'s verdict on every one, and both verdicts must occur within 1e-12 of
    the threshold (the boundary is really exercised)."""
    D = model.domain
    X = D.points * D.scale + D.mean
    frac = [k for k, f in enumerate(model.features) if f.startswith("frac_psi")]
    X[:, frac] = np.maximum(X[:, frac], 0.0)
    rs = np.random.default_rng(9)
    i, j = rs.integers(0, len(X), 3000), rs.integers(0, len(X), 3000)
    mid = 0.5 * X[i] + 0.5 * X[j]
    far = np.nonzero(D.check(mid, evaluator="rust")["distance"] > D.threshold)[0][:24]
    assert len(far) >= 8
    A, B = X[i[far]], X[j[far]]

    def dist(lam):
        return D.check((1 - lam)[:, None] * A + lam[:, None] * B, evaluator="rust")["distance"]

    lo, hi = np.zeros(len(far)), np.full(len(far), 0.5)  # dist(lo) = 0 <= threshold < dist(hi)
    for _ in range(60):
        m = 0.5 * (lo + hi)
        ok = dist(m) <= D.threshold
        lo, hi = np.where(ok, m, lo), np.where(ok, hi, m)
    rows = []
    for lam in (lo, hi):
        for s in range(-4, 5):
            lam_s = lam + s * np.spacing(lam)
            rows.append((1 - lam_s)[:, None] * A + lam_s[:, None] * B)
    M = np.vstack(rows)
    ref = D.check(M, evaluator="rust")
    near = np.abs(ref["distance"] - D.threshold) <= 1e-12
    assert ref["in_range"].all() and ref["inside"][near].any() and (~ref["inside"][near]).any()
    for threads in (1, 2):
        f = D.flags(M, evaluator="rust", threads=threads)
        np.testing.assert_array_equal(f["inside"], ref["inside"])
        np.testing.assert_array_equal(f["in_range"], ref["in_range"])
