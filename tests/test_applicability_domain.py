"""The applicability domain flags GSDs unlike the training ones (outside the input range, or far from every
training GSD inside it), widens their interval, warns, and survives a save/load; a tampered domain in a
model file is one clear error naming the field."""

import functools
import json

import numpy as np
import pytest

from gravelbed.learn.domain import ApplicabilityDomain
from gravelbed.learn.portable import OutsideDomainWarning, PortableModel, load_model
from gravelbed.learn.sample_model import SamplePorosityRegressor
from gravelbed.learn.schema import ModelFileError


@functools.cache
def _fitted():
    return _model(np.random.default_rng(3))


def _model(rng):
    # training GSDs on two separated clusters in a 9-input space: the gap between them is inside the range
    a = rng.normal(-1.0, 0.15, size=(40, 9))
    b = rng.normal(1.0, 0.15, size=(40, 9))
    X = np.repeat(np.vstack([a, b]), 2, axis=0)
    y = 0.35 + 0.02 * X[:, 0] + 0.002 * rng.standard_normal(len(X))
    g = np.repeat(np.arange(80), 2)
    return SamplePorosityRegressor(hidden=4, alpha=0.1, n_ensemble=2, cv=4, max_iter=300).fit(X, y, g), X


def test_training_rows_are_inside_and_a_hole_in_the_range_is_outside():
    est, X = _fitted()
    m = PortableModel(est.to_doc())
    d = m.check_domain(X)
    assert d["in_range"].all() and d["inside"].mean() > 0.95
    hole = np.zeros((1, 9))  # between the clusters: every input inside the range, far from every GSD
    h = m.check_domain(hole)
    assert h["in_range"][0] and not h["inside"][0] and h["widen"][0] > 1.5


def test_outside_is_flagged_widened_and_warned():
    est, X = _fitted()
    m = PortableModel(est.to_doc())
    rows = np.vstack([X[:1], np.zeros((1, 9)), np.full((1, 9), 5.0)])
    with pytest.warns(OutsideDomainWarning, match="2 of 3 input rows"):
        d = m.predict_details(rows, validate=False, warn=False)
        m.check_domain(rows, warn=True)
    assert list(d["inside_domain"]) == [True, False, False]
    w = d["upper"] - d["lower"]
    assert w[1] > 1.5 * w[0] and w[2] > w[1]


def test_domain_round_trips_through_the_model_file(tmp_path):
    est, X = _fitted()
    PortableModel(est.to_doc()).save(tmp_path / "m.json")
    m = load_model(tmp_path / "m.json")
    ref = ApplicabilityDomain.fit(X, np.repeat(np.arange(80), 2))
    assert m.domain.threshold == pytest.approx(ref.threshold, rel=1e-12)
    np.testing.assert_array_equal(m.check_domain(X)["inside"], ref.check(X)["inside"])


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d["domain"]["points"][3].__setitem__(2, float("nan")), "domain.points[3][2]"),
        (lambda d: d["domain"]["points"][1].pop(), "domain.points[1]"),
        (lambda d: d["domain"].__setitem__("threshold", -1.0), "domain.threshold"),
        (lambda d: d["domain"]["scale"].pop(), "domain.scale"),
    ],
)
def test_tampered_domain_is_one_clear_error(tmp_path, edit, field):
    est, _ = _fitted()
    doc = est.to_doc()
    edit(doc)
    p = tmp_path / "m.json"
    p.write_text(json.dumps(doc).replace("NaN", '"nan"'))
    if "nan" in p.read_text():
        doc2 = json.loads(p.read_text())
        p.write_text(json.dumps(doc2))
    with pytest.raises(ModelFileError, match=r"m\.json: " + field.replace("[", r"\[").replace("]", r"\]")):
        load_model(p)


def test_a_trace_of_mass_in_a_rarely_filled_class_is_not_a_huge_distance():
    """A class that one training GSD fills with a trace (std ~1e-5) must not turn 0.1 % of a sample's mass
    there into hundreds of standard units: with the sample-level model's unit floor of 0.01 (mass fraction)
    the distance stays that of the other inputs; without it the same row is far outside."""
    rng = np.random.default_rng(3)
    n = 40
    X = np.column_stack([rng.uniform(0.2, 0.8, n), np.zeros(n)])
    X[0, 1] = 1e-4  # one training GSD with a trace of mass in the second class
    groups = np.arange(n)
    row = np.array([[X[5, 0], 0.001]])  # a training GSD with 0.1 % of its mass moved into that class
    floored = ApplicabilityDomain.fit(X, groups, slack=np.array([0.0, 0.01]), min_scale=np.array([0.0, 0.01]))
    bare = ApplicabilityDomain.fit(X, groups, slack=np.array([0.0, 0.01]))
    d_floor = floored.check(row)["distance"][0]
    d_bare = bare.check(row)["distance"][0]
    assert floored.check(row)["inside"][0] and d_floor < floored.threshold
    assert d_floor == pytest.approx(0.1, rel=0.01)  # 0.001 / 0.01 units
    assert d_bare > 100 * bare.threshold and not bare.check(row)["inside"][0]


@pytest.mark.parametrize("n", [0, 1, 17, 5003])
def test_flag_only_domain_test_gives_the_flags_of_the_exact_one(n):
    """ApplicabilityDomain.flags (the Rust flag-only search: stops at the first training row within the
    threshold) gives exactly check()'s in_range and inside, for Rust and numpy, with NaN and inf rows,
    rows near the threshold, 0 and 1 row and counts that are not a multiple of any tile or chunk."""
    from gravelbed.learn.portable import load_shipped_model

    D = load_shipped_model().domain
    rng = np.random.default_rng(n)
    X = D.points * D.scale + D.mean
    a, b = X[rng.integers(0, len(X), n)], X[rng.integers(0, len(X), n)]
    lam = rng.uniform(-0.3, 1.3, (n, 1))  # mixtures, some past either end (outside the domain)
    M = lam * a + (1.0 - lam) * b + 0.02 * rng.standard_normal((n, X.shape[1])) * D.scale
    if n > 2:
        M[1, 3], M[2, 0] = np.nan, np.inf
    ref = D.check(M, evaluator="numpy")
    if n > 1000:
        assert 0.2 < ref["inside"].mean() < 0.95
    for ev in ("rust", "numpy"):
        for threads in (1, 2):
            f = D.flags(M, evaluator=ev, threads=threads)
            np.testing.assert_array_equal(f["in_range"], ref["in_range"])
            np.testing.assert_array_equal(f["inside"], ref["inside"])
