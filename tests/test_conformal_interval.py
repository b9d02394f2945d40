"""The sample-level surrogate's interval is split-conformal on held-out GSDs: on new GSDs drawn from the
training distribution its coverage matches the nominal level (finite-sample guarantee ≥ level; tolerance:
3 binomial standard deviations of the test count)."""

import math

import numpy as np

from gravelbed.learn.portable import PortableModel, error_scale
from gravelbed.learn.sample_model import (
    SCALE_TAU_FRACTION,
    SamplePorosityRegressor,
    conformal_multiplier,
    fit_error_scale,
    grouped_folds,
)


def test_conformal_quantile_covers_exchangeable_scores():
    rng = np.random.default_rng(1)
    cov = []
    for _ in range(400):
        s = np.abs(rng.standard_normal(60))
        q = conformal_multiplier(s, 0.9)
        cov.append(abs(rng.standard_normal()) <= q)
    # exact marginal coverage of split conformal with n = 60: ceil(61·0.9)/61 = 0.9016
    assert abs(np.mean(cov) - 0.9016) < 3 * math.sqrt(0.09 / 400)


def _data(n_gsd, rng, seeds=2):
    X = rng.uniform(-1, 1, size=(n_gsd, 9))
    y0 = 0.36 - 0.03 * X[:, 0] + 0.02 * np.tanh(2 * X[:, 1]) + 0.01 * X[:, 2] * X[:, 3]
    Xr = np.repeat(X, seeds, axis=0)
    y = np.repeat(y0, seeds) + 0.003 * rng.standard_normal(n_gsd * seeds)
    return Xr, y, np.repeat(np.arange(n_gsd), seeds)


def test_interval_coverage_on_new_gsds_is_nominal():
    rng = np.random.default_rng(7)
    X, y, g = _data(120, rng)
    est = SamplePorosityRegressor(hidden=8, alpha=0.01, n_ensemble=3, cv=5, level=0.9, max_iter=400).fit(
        X, y, g
    )
    m = PortableModel(est.to_doc())
    Xt, yt, _ = _data(300, rng, seeds=1)
    Xt = np.clip(Xt, X.min(axis=0), X.max(axis=0))
    d = m.predict_details(Xt, validate=False, warn=False)
    inside = d["inside_domain"]
    cov = np.mean((yt[inside] >= d["lower"][inside]) & (yt[inside] <= d["upper"][inside]))
    n = int(inside.sum())
    assert n > 200
    assert abs(cov - 0.9) < 3 * math.sqrt(0.09 / n) + 0.02, cov
    # and it is an interval worth having: narrower than the spread of the data
    assert np.mean(d["upper"] - d["lower"]) < 2 * 1.645 * yt.std()
    # outside the domain the error scale is the largest of the training rows, widened by the distance
    # (an extrapolated linear scale model could otherwise shrink it there)
    far = np.full((1, X.shape[1]), 3.0)
    f = m.predict_details(far, validate=False, warn=False)
    dom = m.check_domain(far)
    assert not f["inside_domain"][0] and dom["widen"][0] > 1
    iv = m.interval
    want = iv["multiplier"] * (np.exp(iv["scale"]["max"]) + iv["tau"]) * dom["widen"][0]
    assert np.isclose(min(f["upper"][0] - f["porosity"][0], f["porosity"][0] - f["lower"][0]), want) or (
        f["lower"][0] == 0.0 or f["upper"][0] == 1.0
    )


def test_error_scale_makes_coverage_even_across_the_input_space():
    """The interval's error-scale model (fitted on out-of-fold errors whose spread grows 12-fold across
    x0, as bimodal mixtures' errors exceed unimodal beds') gives new rows near-nominal coverage in the
    quiet and in the noisy half, where one constant width covers the quiet half almost always and the
    noisy half too rarely; and its width follows the true scale. Tolerance: 3 standard deviations of
    the coverage, binomial over the half's test rows and over the 600 calibration rows."""
    rng = np.random.default_rng(5)

    def draw(n):
        X = rng.uniform(-1, 1, size=(n, 9))
        sigma = np.exp(-6.0 + 1.25 * X[:, 0])
        return X, np.abs(sigma * rng.standard_normal(n)), sigma

    X, err, _ = draw(600)
    groups = np.repeat(np.arange(300), 2)
    folds = grouped_folds(groups, 5, 0)
    scale, oof_sigma = fit_error_scale(X, err, SCALE_TAU_FRACTION * float(np.sqrt(np.mean(err**2))), folds)
    q = conformal_multiplier(err / oof_sigma, 0.9)
    q_const = conformal_multiplier(err, 0.9)
    Xt, et, st = draw(4000)
    half = q * error_scale(scale, Xt)
    for side in (Xt[:, 0] < 0, Xt[:, 0] > 0):
        n = int(side.sum())
        assert abs(np.mean(et[side] <= half[side]) - 0.9) < 3 * math.sqrt(0.09 / n + 0.09 / 600)
    assert np.mean(et[Xt[:, 0] < 0] <= q_const) > 0.97 and np.mean(et[Xt[:, 0] > 0] <= q_const) < 0.83
    ratio = half[Xt[:, 0] > 0.5].mean() / half[Xt[:, 0] < -0.5].mean()
    true = st[Xt[:, 0] > 0.5].mean() / st[Xt[:, 0] < -0.5].mean()
    assert 0.7 * true < ratio < 1.3 * true, (ratio, true)
