"""The one-standard-error rule of the sample model's choice: the smallest portable network within one
standard error of the best portable RMSE, ties in size to the larger penalty (gravelbed.learn.selection)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from gravelbed.learn.selection import one_standard_error_choice


def _table(rows: list[tuple[str, bool, float, float, float, float]]) -> pd.DataFrame:
    cols = ["candidate", "portable", "rmse", "rmse_se", "weights", "alpha"]
    return pd.DataFrame(rows, columns=cols).sort_values("rmse", kind="stable").reset_index(drop=True)


def _kept(t: pd.DataFrame) -> str:
    return t.loc[one_standard_error_choice(t), "candidate"]


def test_a_smaller_network_within_one_se_is_kept() -> None:
    t = _table([
        ("wide", True, 0.00381, 0.00030, 865, 0.03),
        ("small", True, 0.00385, 0.00028, 217, 0.1),
        ("boosting", False, 0.00300, 0.00020, math.nan, math.nan),  # not portable: never kept
    ])  # fmt: skip
    assert _kept(t) == "small"


def test_a_smaller_network_beyond_one_se_is_not() -> None:
    t = _table([("wide", True, 0.00381, 0.00003, 865, 0.03), ("small", True, 0.00385, 0.00028, 217, 0.1)])
    assert _kept(t) == "wide"


def test_one_se_is_the_best_candidates_own() -> None:
    # the smaller one's large standard error does not widen the band
    t = _table([("wide", True, 0.0038, 0.0001, 865, 0.03), ("small", True, 0.0040, 0.0050, 217, 0.1)])
    assert _kept(t) == "wide"


def test_equal_size_goes_to_the_larger_penalty_then_lower_rmse() -> None:
    t = _table([
        ("small a-3", True, 0.00380, 0.0003, 217, 1e-3),
        ("small a-1", True, 0.00390, 0.0003, 217, 1e-1),
        ("small a-1 other features", True, 0.00385, 0.0003, 217, 1e-1),
    ])  # fmt: skip
    assert _kept(t) == "small a-1 other features"


def test_no_portable_candidate_is_an_error() -> None:
    t = _table([("boosting", False, 0.003, 0.0002, math.nan, math.nan)])
    with pytest.raises(ValueError, match="no portable candidate"):
        one_standard_error_choice(t)
