"""The fused prediction of the shipped model (``gravelbed._dem.checked_forward``: input checks, training
range, domain flag and network in one pass over row chunks, crates/surrogate ``predict``) against the
separate calls it replaces and the numpy reference: the same outputs (bit for bit against the separate Rust
calls, for any thread count), the same warnings (texts, counts, the caller's line) and the same errors."""

import warnings

import numpy as np
import pytest

import gravelbed.learn.portable as portable
from gravelbed.learn.evaluator import _rust_checked_forward
from gravelbed.learn.inputs import InputError
from gravelbed.learn.portable import load_shipped_model

pytestmark = pytest.mark.skipif(
    _rust_checked_forward("auto") is None,
    reason="gravelbed._dem has no checked_forward (extension not rebuilt)",
)


@pytest.fixture(scope="module")
def model():
    return load_shipped_model()


def _queries(model, n: int, seed: int) -> np.ndarray:
    """Training rows, mixtures of two (mostly inside the domain), random Dirichlet GSDs (outside it, many
    outside the training range too), stacked."""
    D = model.domain
    X = D.points * D.scale + D.mean
    frac = model._fraction_idx
    X[:, frac] = np.maximum(X[:, frac], 0.0)
    rs = np.random.default_rng(seed)
    i, j = rs.integers(0, len(X), n), rs.integers(0, len(X), n)
    lam = rs.uniform(0, 1, (n, 1))
    mix = lam * X[i] + (1 - lam) * X[j]
    mix[:, -1] = rs.integers(0, 2, n)
    far = X[i].copy()
    far[:, frac] = rs.dirichlet(np.ones(len(frac)), n)
    return np.vstack([X[j], mix, far[: n // 10]])


def _run(model, fn, M, fused: bool, monkeypatch, **kw):
    """fn(M) with the fused call or the separate ones, and the warnings it raised."""
    with monkeypatch.context() as mp:
        if not fused:
            mp.setattr(portable, "_rust_checked_forward", lambda evaluator: None)
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always")
            y = fn(M, **kw)
    return y, [(w.category, str(w.message), w.filename) for w in rec]


@pytest.mark.parametrize("precision", ["f32", "f64"])
@pytest.mark.parametrize("threads", [1, 2, None])
def test_fused_predict_equals_the_separate_calls(model, monkeypatch, precision, threads):
    M = _queries(model, 3000, seed=1)
    model.evaluator, model.precision, model.threads = "rust", precision, threads
    try:
        fused, w_fused = _run(model, model.predict, M, True, monkeypatch)
        sep, w_sep = _run(model, model.predict, M, False, monkeypatch)
        members = _run(model, model.predict_members, M, True, monkeypatch)[0]
        members_sep = _run(model, model.predict_members, M, False, monkeypatch)[0]
        quiet, w_quiet = _run(model, model.predict, M, True, monkeypatch, warn=False)
        details, w_details = _run(model, model.predict_details, M, True, monkeypatch)
        details_sep, w_details_sep = _run(model, model.predict_details, M, False, monkeypatch)
    finally:
        model.evaluator = model.precision = model.threads = None
    np.testing.assert_array_equal(fused.view(np.uint64), sep.view(np.uint64))
    np.testing.assert_array_equal(members.view(np.uint64), members_sep.view(np.uint64))
    np.testing.assert_array_equal(quiet.view(np.uint64), sep.view(np.uint64))
    # the same warnings in the same order, attributed to this file (the caller of predict)
    assert w_fused == w_sep
    kinds = [c for c, _, _ in w_fused]
    assert kinds == [portable.OutOfTrainingRangeWarning, portable.OutsideDomainWarning]
    assert all(f == __file__ for _, _, f in w_fused)
    assert w_quiet == []
    assert details.keys() == details_sep.keys()
    for k, v in details.items():
        np.testing.assert_array_equal(v, details_sep[k], err_msg=k)
    assert w_details == w_details_sep and len(w_details) == 2


def test_fused_predict_warnings_match_numpy(model, monkeypatch):
    M = _queries(model, 2000, seed=2)
    model.evaluator = "rust"
    try:
        y, w = _run(model, model.predict, M, True, monkeypatch)
    finally:
        model.evaluator = None
    model.evaluator = "numpy"
    try:
        ref, w_ref = _run(model, model.predict, M, True, monkeypatch)
    finally:
        model.evaluator = None
    assert w == w_ref
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-6)
    # no warning for rows inside: the fused path is silent there too
    inside = model.domain.flags(M)["inside"] & ~model.out_of_range(M)
    assert 0 < inside.sum() < len(M)
    _, w_in = _run(model, model.predict, M[inside], True, monkeypatch)
    assert w_in == []


@pytest.mark.parametrize("problem", ["nan", "inf", "negative", "sum", "empty"])
def test_fused_predict_raises_the_separate_error(model, monkeypatch, problem):
    M = _queries(model, 3000, seed=3)[:5000]
    if problem == "nan":
        M[4321, M.shape[1] - 3] = np.nan  # a late column (the shipped model has 18 or more inputs)
        M[10, 2] = -0.5  # a negative fraction earlier: the non-finite value is still reported first
    elif problem == "inf":
        M[2500, 0] = np.inf
    elif problem == "negative":
        M[3000, 5] -= 0.2
        M[3000, 6] += 0.2
    elif problem == "sum":
        M[1200:1210, 9] += 0.01
        M[4000, 1] += 0.5
    else:
        M = M[:0]
    msgs = []
    for fused, ev in ((True, "rust"), (False, "rust"), (False, "numpy")):
        model.evaluator = ev
        try:
            with monkeypatch.context() as mp:
                if not fused:
                    mp.setattr(portable, "_rust_checked_forward", lambda evaluator: None)
                for call in (model.predict, model.predict_members, model.predict_details):
                    with pytest.raises(InputError) as exc:
                        call(M)
                    msgs.append(str(exc.value))
        finally:
            model.evaluator = None
    assert len(set(msgs)) == 1, msgs
