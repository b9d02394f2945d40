"""The sample-level surrogate's inputs are scale-free (the same GSD at 2 mm and at 200 mm gives the same
inputs), follow a log-normal's σ (ψ84 − ψ16 = 2 log2 σg), and agree between a fine grain-size description
and the coarser sieve table a user gives (percentile interpolation)."""

import math

import numpy as np
import pytest
from _synthetic_campaign import lognormal_sample

from gravelbed.grains.sample import GrainSizeSample
from gravelbed.learn.features import FEATURE_SETS, features_from_sample


def test_inputs_do_not_depend_on_absolute_size():
    a = features_from_sample(lognormal_sample(1.6, d50_mm=2.0))
    b = features_from_sample(lognormal_sample(1.6, d50_mm=200.0))
    for k in FEATURE_SETS["percentiles"] + FEATURE_SETS["fractions"]:
        assert a[k] == pytest.approx(b[k], abs=1e-12), k


def test_lognormal_psi_spread_is_twice_log2_sigma():
    from scipy.stats import norm

    # truncated at ±2σ and renormalised: the 84th percentile sits at z84 < 1
    lo = norm.cdf(-2.0)
    z84 = norm.ppf(lo + 0.84 * (1 - 2 * lo))
    for sg in (1.2, 1.5, 1.8):
        f = features_from_sample(lognormal_sample(sg, n=96))
        # discretised in 96 classes, interpolated log-linearly: 1 % of the spread
        assert f["psi_d84"] - f["psi_d16"] == pytest.approx(2 * z84 * math.log2(sg), rel=0.01)


def test_half_phi_sieve_table_gives_nearly_the_inputs_of_the_fine_description():
    fine = lognormal_sample(1.7, d50_mm=8.0, n=96)
    e = 2.0 ** np.arange(math.floor(math.log2(fine.edges[0]) * 2) / 2, math.log2(fine.edges[-1]) + 0.5, 0.5)
    e = np.clip(e, fine.edges[0], fine.edges[-1])
    e = np.unique(e)
    F = fine.fraction_finer(e)
    sieve = GrainSizeSample.from_class_fractions(e, np.diff(F) / np.diff(F).sum())
    a, b = features_from_sample(fine), features_from_sample(sieve)
    for k in ("psi_d10", "psi_d16", "psi_d84", "psi_d90"):
        # log-linear interpolation inside ½-φ classes of a curved CDF: ≤ 0.05 in ψ (3.5 % in size)
        assert a[k] == pytest.approx(b[k], abs=0.05), k
    assert a["fw_sorting_phi"] == pytest.approx(b["fw_sorting_phi"], rel=0.06)  # φ5 and φ95 in the open tails


def test_bad_factors_are_rejected():
    s = lognormal_sample(1.3)
    with pytest.raises(ValueError, match="protocol"):
        features_from_sample(s, protocol="tamped")
    with pytest.raises(ValueError, match="friction"):
        features_from_sample(s, friction=float("nan"))
