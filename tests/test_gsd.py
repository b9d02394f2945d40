"""Grain size distributions: sampling converges to the stated distribution within statistical tolerances.

Tolerances: a class's *number* share is Binomial(n, p)/n, so |p̂ − p| < 5·√(p(1−p)/n) fails with
probability < 1e-6. A *mass* share is a ratio estimator f̂ = ΣX/ΣY (X = grain volume if in the class,
Y = grain volume); to first order its standard error is √(Var(X − f̂Y)/n)/mean(Y) (delta method), estimated
from the sample itself; we allow 5 standard errors. The samples are seeded, so the tests are deterministic.
"""

import math

import numpy as np
import pytest
from pydantic import TypeAdapter, ValidationError

from gravelbed.grains import distributions as gsd
from gravelbed.grains.distributions import GSD, DiscreteGSD, LogNormalGSD, SizesGSD, UniformGSD

ADAPTER = TypeAdapter(GSD)


def ratio_se(x, y):
    f = x.sum() / y.sum()
    return math.sqrt(np.var(x - f * y) / len(x)) / y.mean()


def test_uniform_count_mass_height():
    g = UniformGSD(d=0.008)
    rng = gsd.stage_rng(1, 0)
    assert np.all(gsd.sample_count(g, 10, rng) == 0.008)
    v1 = math.pi / 6 * 0.008**3
    d = gsd.sample_mass(g, 100 * v1 * 2350 + 0.4 * v1 * 2350, 2350, rng)
    assert len(d) == 100  # nearest count to the target mass
    d = gsd.sample_bed_height(g, 0.05, 0.01, rng, porosity=0.4)
    assert abs(len(d) * v1 - 0.05 * 0.01 * 0.6) <= v1 / 2


def test_discrete_mass_fractions_converge():
    edges = [0.001, 0.002, 0.004, 0.008, 0.016]
    fr = [0.1, 0.2, 0.3, 0.4]
    g = DiscreteGSD(edges=edges, fractions=fr)
    n = 40_000
    d = gsd.sample_count(g, n, gsd.stage_rng(7, 3))
    assert d.min() >= edges[0] and d.max() <= edges[-1]
    got = gsd.class_mass_fractions(d, edges)
    v = d**3
    k = np.searchsorted(edges, d, side="right") - 1
    for c in range(4):
        se = ratio_se(v * (k == c), v)
        assert abs(got[c] - fr[c]) < 5 * se, (c, got[c], fr[c], se)
    # number shares are binomial
    w, _ = gsd._number_weights(g)
    counts = np.bincount(k, minlength=4) / n
    for c in range(4):
        assert abs(counts[c] - w[c]) < 5 * math.sqrt(w[c] * (1 - w[c]) / n)


def test_discrete_loguniform_within_class():
    g = DiscreteGSD(edges=[0.002, 0.008], fractions=[1.0])
    d = gsd.sample_count(g, 20_000, gsd.stage_rng(0, 0))
    u = np.log(d / 0.002) / np.log(4.0)  # uniform on [0, 1] if log-uniform
    # mean of U(0,1) has standard error 1/sqrt(12 n)
    assert abs(u.mean() - 0.5) < 5 / math.sqrt(12 * len(u))
    assert abs(np.median(u) - 0.5) < 0.02


def test_sizes_binary_mass_fraction():
    g = SizesGSD(diameters=[0.010, 0.0014], fractions=[0.6, 0.4])
    d = gsd.sample_mass(g, 2.0, 2350, gsd.stage_rng(1, 0))
    assert set(np.unique(d)) == {0.010, 0.0014}
    v = d**3
    fine = v * (d < 0.005)
    assert abs(fine.sum() / v.sum() - 0.4) < 5 * ratio_se(fine, v)
    assert abs(2350 * math.pi / 6 * v.sum() - 2.0) < 2350 * math.pi / 6 * 0.010**3


@pytest.mark.parametrize("sigma_g", [1.2, 1.9])
def test_lognormal_count_basis_recovers_parameters(sigma_g):
    g = LogNormalGSD(d_m=0.005, sigma_g=sigma_g, truncate_sigma=6.0, basis="count")
    n = 20_000
    d = gsd.sample_count(g, n, gsd.stage_rng(3, 1))
    ln = np.log(d)
    s = math.log(sigma_g)
    assert abs(ln.mean() - math.log(0.005)) < 5 * s / math.sqrt(n)
    assert abs(ln.std() - s) < 5 * s / math.sqrt(2 * n)
    gm, gs = gsd.geometric_stats(d, basis="count")
    assert gm == pytest.approx(0.005, rel=5 * s / math.sqrt(n))


def test_lognormal_mass_basis_recovers_parameters():
    """The stated d_m, σg describe the mass distribution (Hatch–Choate shift of the number median)."""
    g = LogNormalGSD(d_m=0.007104, sigma_g=1.375, truncate_sigma=5.0)  # the paper's Case-3 gravel
    d = gsd.sample_count(g, 60_000, gsd.stage_rng(5, 0))
    v = d**3
    ln = np.log(d)
    mu_w = (v * ln).sum() / v.sum()
    assert abs(mu_w - math.log(0.007104)) < 5 * ratio_se(v * ln, v)
    gm, gs = gsd.geometric_stats(d, basis="mass")
    assert gs == pytest.approx(1.375, rel=0.01)
    # D50 by mass of a log-normal is its geometric mean
    assert gsd.characteristic_diameter(d, 50) == pytest.approx(0.007104, rel=0.01)


def test_lognormal_truncation_honoured():
    g = LogNormalGSD(d_m=0.004, sigma_g=2.0, truncate_sigma=1.0)
    lo, hi = g.limits()
    assert lo == pytest.approx(0.002) and hi == pytest.approx(0.008)
    d = gsd.sample_count(g, 20_000, gsd.stage_rng(0, 2))
    assert d.min() >= lo and d.max() <= hi
    assert d.min() < lo * 1.02 and d.max() > hi * 0.98  # the limits are reached, not undershot
    assert gsd.d_min(g) == lo and gsd.d_max(g) == hi
    g2 = LogNormalGSD(d_m=0.004, sigma_g=2.0, d_min=0.003, d_max=0.005)
    d2 = gsd.sample_count(g2, 5_000, gsd.stage_rng(0, 2))
    assert d2.min() >= 0.003 and d2.max() <= 0.005


def test_mean_grain_volume_matches_sample():
    for g in (
        LogNormalGSD(d_m=0.004, sigma_g=1.6, truncate_sigma=2.0),
        DiscreteGSD(edges=[0.001, 0.002, 0.004], fractions=[0.5, 0.5]),
        SizesGSD(diameters=[0.01, 0.001], fractions=[0.5, 0.5]),
    ):
        v = math.pi / 6 * gsd.sample_count(g, 50_000, gsd.stage_rng(1, 1)) ** 3
        assert abs(v.mean() - gsd.mean_grain_volume(g)) < 5 * v.std() / math.sqrt(len(v))


def test_stage_rng_reproducible_and_independent():
    g = LogNormalGSD(d_m=0.004, sigma_g=1.5)
    a = gsd.sample_mass(g, 0.5, 2350, gsd.stage_rng(42, 2))
    b = gsd.sample_mass(g, 0.5, 2350, gsd.stage_rng(42, 2))
    c = gsd.sample_mass(g, 0.5, 2350, gsd.stage_rng(42, 3))
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:10], c[:10])


def test_characteristic_diameters():
    d = np.full(100, 0.003)
    cd = gsd.characteristic_diameters(d)
    assert all(v == pytest.approx(0.003) for v in cd.values())
    assert list(cd) == ["D10", "D16", "D50", "D84", "D90"]
    mix = np.array([0.001] * 1000 + [0.01])  # by mass, the one 10 mm grain is half of the sample
    assert gsd.characteristic_diameter(mix, 90) > 0.005
    assert gsd.characteristic_diameter(mix, 90, basis="count") == pytest.approx(0.001)


@pytest.mark.parametrize(
    "data, fragment",
    [
        ({"kind": "discrete", "edges": [0.001, 0.002], "fractions": [0.5]}, "sum to 0.5"),
        ({"kind": "discrete", "edges": [0.002, 0.001], "fractions": [1.0]}, "strictly increasing"),
        ({"kind": "discrete", "edges": [0.001, 0.002, 0.003], "fractions": [1.0]}, "2 classes"),
        ({"kind": "sizes", "diameters": [0.01, 0.001], "fractions": [1.0]}, "one mass fraction"),
        ({"kind": "lognormal", "d_m": 0.004, "sigma_g": 0.5}, "greater than or equal to 1"),
        ({"kind": "lognormal", "d_m": 0.004, "sigma_g": 1.5, "d_min": 0.005}, "outside"),
        ({"kind": "uniform", "d": -1}, "greater than 0"),
    ],
)
def test_invalid_gsd(data, fragment):
    with pytest.raises(ValidationError, match=fragment):
        ADAPTER.validate_python(data)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_requested_mass_fractions_are_met_to_within_one_grain(seed):
    """Sizes and sieve classes are drawn stratified: a 20 % fines request in a 12 000-grain binary bed
    gives 20 % to within one grain (independent draws gave 22.3 %), by count and by mass."""
    rng = np.random.default_rng(seed)
    g = gsd.SizesGSD(diameters=[0.01, 0.0014], fractions=[0.8, 0.2])
    for d in (gsd.sample_count(g, 12_000, rng), gsd.sample_mass(g, 0.25, 2650.0, rng)):
        v = d**3
        one_coarse, one_fine = 0.01**3 / v.sum(), 0.0014**3 / v.sum()
        assert abs(v[d < 0.005].sum() / v.sum() - 0.2) <= one_coarse + one_fine
        # a random order, not the classes one after the other
        assert 0.3 < np.mean(d[: len(d) // 2] > 0.005) / np.mean(d > 0.005) < 1.7
    edges = [0.001, 0.002, 0.008, 0.016]
    g2 = gsd.DiscreteGSD(edges=edges, fractions=[0.2, 0.3, 0.5])
    d = gsd.sample_volume(g2, 2e-4, rng)
    volume = float(np.sum(np.pi / 6 * d**3)) * gsd.class_mass_fractions(d, edges)  # m³ per class
    biggest = np.pi / 6 * np.array(edges[1:]) ** 3  # the largest grain each class can hold
    assert np.all(np.abs(volume - 2e-4 * np.array([0.2, 0.3, 0.5])) <= biggest)
    assert len(gsd.sample_count(g2, 777, rng)) == 777
