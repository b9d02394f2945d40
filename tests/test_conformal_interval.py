"""The sample-level surrogate's interval is split-conformal on held-out GSDs: on new GSDs drawn from the
training distribution its coverage matches the nominal level (finite-sample guarantee ≥ level; tolerance:
3 binomial standard deviations of the test count)."""

import math

import numpy as np

from gravelbed.learn.portable import PortableModel
from gravelbed.learn.sample_model import SamplePorosityRegressor, conformal_multiplier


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
