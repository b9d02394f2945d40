"""Metrics R, RMSE, MAE (paper eqs. 24–26) against numpy references and hand values."""

import math

import numpy as np
import pytest

from gravelbed.analysis import metrics

X = np.array([0.31, 0.35, 0.29, 0.40, 0.38, 0.33])  # predicted
Y = np.array([0.30, 0.36, 0.30, 0.41, 0.36, 0.35])  # measured


def test_r_matches_numpy_corrcoef_and_raw_sums():
    ref = np.corrcoef(X, Y)[0, 1]
    assert metrics.correlation(X, Y) == pytest.approx(ref, abs=1e-14)
    assert metrics.correlation_raw_sums(X, Y) == pytest.approx(ref, abs=1e-10)


def test_rmse_mae_match_numpy():
    assert metrics.rmse(X, Y) == pytest.approx(np.sqrt(np.mean((X - Y) ** 2)), abs=1e-15)
    assert metrics.mae(X, Y) == pytest.approx(np.mean(np.abs(X - Y)), abs=1e-15)


def test_hand_values():
    # x = (1, 2, 3), y = (1, 2, 5): errors 0, 0, 2 -> RMSE sqrt(4/3), MAE 2/3
    x, y = [1.0, 2.0, 3.0], [1.0, 2.0, 5.0]
    assert metrics.rmse(x, y) == pytest.approx(math.sqrt(4 / 3), abs=1e-15)
    assert metrics.mae(x, y) == pytest.approx(2 / 3, abs=1e-15)
    # R: ȳ = 8/3; Σdxdy = (-1)(-5/3)+0+(1)(7/3) = 4; Σdx² = 2; Σdy² = (25+4+49)/9 = 78/9
    assert metrics.correlation(x, y) == pytest.approx(4 / math.sqrt(2 * 78 / 9), abs=1e-15)
    assert metrics.correlation([1, 2, 3], [2, 4, 6]) == pytest.approx(1.0)
    assert metrics.correlation([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)


def test_r_is_stable_for_porosity_like_values():
    rng = np.random.default_rng(0)
    y = 0.3 + 1e-4 * rng.standard_normal(1000)
    x = y + 1e-5 * rng.standard_normal(1000)
    assert metrics.correlation(x, y) == pytest.approx(np.corrcoef(x, y)[0, 1], abs=1e-12)


def test_scores_and_edge_cases():
    s = metrics.scores(X, Y)
    assert set(s) == {"R", "RMSE", "MAE", "n"} and s["n"] == 6
    assert math.isnan(metrics.correlation([0.3, 0.3, 0.3], Y[:3]))
    with pytest.raises(ValueError, match="differ in length"):
        metrics.rmse([1, 2], [1, 2, 3])
    with pytest.raises(ValueError, match="non-finite"):
        metrics.mae([1, np.nan], [1, 2])
    with pytest.raises(ValueError):
        metrics.rmse([], [])
    assert metrics.coverage([1, 2, 3], [0, 2.5, 2], [1.5, 3, 4]) == pytest.approx(2 / 3)
