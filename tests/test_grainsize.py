"""Grain-size conventions and statistics (gravelbed.grains.sample).

References used as test oracles:
* a published worked example: Parker's GSD calculator (G. Parker, 1D Sediment Transport Morphodynamics
  e-book, ch. 2), whose Python port ``mperignon/STR_python`` tests (``STR_code/test_GSD_calculator.py``)
  pin the numbers below for the % finer curve (4, 100) (2, 99) (1, 97) (0.5, 83.4) (0.25, 42)
  (0.125, 10) (0.062, 3.2) (0.031, 2);
* Delft3D's source (``bedcomposition_module.f90``: φ of D in m, σφ = logsedsig / ln 2, the mixture
  sorting of ``getporosity``);
* closed forms derived in the tests: moments of a two-class sample (a Bernoulli variable), percentiles
  of log-uniform classes, Folk & Ward measures of a normal distribution in φ.
* GRADISTAT v9.1 output for a five-class sample (250–1400 µm, 15/25/30/20/10 %), as reported by the
  tests of the open-source ``d-handy/SedStat`` (``tests/test_statistics.py``, ``TestAgainstGRADISTATv91``:
  "entered into GRADISTAT's Single Sample Data Input sheet … read back from Single Sample Statistics").
  That is a third-party transcription of a GRADISTAT run, not a table of the Blott & Pye (2001) paper,
  which was not reachable; G2Sd's example data ``granulo`` is an R binary with no published outputs.
"""

import math

import numpy as np
import pytest
from scipy.special import ndtri

from gravelbed.grains import sample as gs
from gravelbed.grains.sample import GrainSizeSample, GrainSizeWarning

PARKER = [(4, 100), (2, 99), (1, 97), (0.5, 83.4), (0.25, 42), (0.125, 10), (0.062, 3.2), (0.031, 2)]


@pytest.fixture
def parker():
    with pytest.warns(GrainSizeWarning, match="2 % finer than 0.031 mm"):
        return GrainSizeSample.from_percent_finer([d for d, _ in PARKER], [p for _, p in PARKER], "parker")


def test_parker_worked_example(parker):
    # lower end extrapolated to 0 % along the two finest points (ψ scale), as Parker's calculator does
    assert parker.edges_mm[0] == pytest.approx(0.0097643881366852696, rel=1e-12)
    assert parker.percentile(70) == pytest.approx(0.39951691807960471, rel=1e-12)
    assert parker.percentile(50) == pytest.approx(0.28583147875448067, rel=1e-12)
    assert parker.percentile(30) == pytest.approx(0.19277635317599259, rel=1e-12)
    geo = parker.moments()["geometric"]
    assert geo["mean_mm"] == pytest.approx(0.2729234998323391, rel=1e-12)
    assert geo["sigma_g"] == pytest.approx(2.1681747768957598, rel=1e-12)


GRADISTAT_EDGES_MM = [0.250, 0.355, 0.500, 0.710, 1.000, 1.400]
GRADISTAT_FRACTIONS = [0.15, 0.25, 0.30, 0.20, 0.10]


def test_gradistat_v91_reference_sample():
    """Every statistic to the 6 decimals reported (µm and φ as GRADISTAT prints them)."""
    s = GrainSizeSample.from_class_fractions(GRADISTAT_EDGES_MM, GRADISTAT_FRACTIONS)
    m, fw = s.moments(), s.folk_ward()
    um = 1000.0
    a, g, lg = m["arithmetic"], m["geometric"], m["logarithmic"]
    tol = 1.5e-6
    assert a["mean_mm"] * um == pytest.approx(624.750000, abs=1e-4)
    assert a["sorting_mm"] * um == pytest.approx(262.897199, abs=1e-4)
    assert a["skewness"] == pytest.approx(0.800024, abs=tol)
    assert a["kurtosis"] == pytest.approx(2.827894, abs=tol)
    assert g["mean_mm"] * um == pytest.approx(565.234825, abs=1e-4)
    assert g["sigma_g"] == pytest.approx(1.511053, abs=tol)
    assert g["skewness"] == pytest.approx(0.104357, abs=tol)
    assert g["kurtosis"] == pytest.approx(2.134044, abs=tol)
    assert lg["mean_phi"] == pytest.approx(0.823078, abs=tol)
    assert lg["sorting_phi"] == pytest.approx(0.595554, abs=tol)
    assert lg["skewness"] == pytest.approx(-0.104357, abs=tol)
    assert lg["kurtosis"] == pytest.approx(2.134044, abs=tol)
    # Folk & Ward: logarithmic (φ) and geometric (µm: 2^−M, 2^σ, skewness of opposite sign)
    assert fw["mean_phi"] == pytest.approx(0.817982, abs=tol)
    assert fw["sorting_phi"] == pytest.approx(0.645783, abs=tol)
    assert fw["skewness"] == pytest.approx(-0.033002, abs=tol)
    assert fw["kurtosis"] == pytest.approx(0.918079, abs=tol)
    assert fw["mean_mm"] * um == pytest.approx(567.234673, abs=1e-4)
    assert fw["sigma_g"] == pytest.approx(1.564588, abs=tol)
    assert s.percentile(10) * um == pytest.approx(315.838866, abs=1e-4)
    assert s.percentile(50) * um == pytest.approx(561.995432, abs=1e-4)
    assert s.percentile(90) * um == pytest.approx(1000.0, abs=1e-4)
    assert fw["classes"]["sorting"] == "moderately well sorted" and fw["classes"]["mean"] == "coarse sand"


def test_scales_round_trip_and_delft3d_offset():
    d = np.array([0.002, 0.0625, 1.0, 2.0, 16.0, 256.0])
    assert np.allclose(gs.mm_from_phi(gs.phi_from_mm(d)), d, rtol=1e-14)
    assert np.allclose(gs.mm_from_psi(gs.psi_from_mm(d)), d, rtol=1e-14)
    assert np.allclose(gs.psi_from_mm(d), -gs.phi_from_mm(d))
    assert gs.phi_from_mm(2.0) == -1.0 and gs.phi_from_mm(0.0625) == 4.0  # Krumbein: 2 mm = −1 φ
    # Delft3D: φ of D in metres = Krumbein φ + log2(1000)
    assert np.allclose(gs.delft3d_phi_from_m(d / 1000) - gs.phi_from_mm(d), math.log2(1000), rtol=1e-14)
    assert np.allclose(gs.m_from_delft3d_phi(gs.delft3d_phi_from_m(d / 1000)), d / 1000, rtol=1e-14)
    assert round(float(gs.delft3d_phi_from_m(65e-6)), 1) == 13.9  # Delft3D's default "-log(65um)/log(2)"


def test_sorting_conversions():
    s = np.array([0.0, 0.35, 1.0, 2.5])
    assert np.allclose(gs.sigma_g_from_sigma_phi(s), 2.0**s)
    assert np.allclose(gs.sigma_phi_from_sigma_g(gs.sigma_g_from_sigma_phi(s)), s, atol=1e-15)
    assert np.allclose(gs.ln_sigma_g_from_sigma_phi(s), np.log(2.0**s))
    assert np.allclose(gs.sigma_phi_from_ln_sigma_g(gs.ln_sigma_g_from_sigma_phi(s)), s)
    with pytest.raises(ValueError, match="sigma_g"):
        gs.sigma_phi_from_sigma_g(0.9)


def test_delft3d_mixture_sorting_hand_values():
    # two equal fractions two φ apart: σ = 1; each with its own σφ = 1 (logsedsig = ln 2): σ² = 1 + 1
    assert gs.delft3d_mixture_sorting([0.5, 0.5], [1e-3, 4e-3]) == pytest.approx(1.0, rel=1e-14)
    val = gs.delft3d_mixture_sorting([0.5, 0.5], [1e-3, 4e-3], [math.log(2), math.log(2)])
    assert val == pytest.approx(math.sqrt(2.0), rel=1e-14)
    with pytest.raises(ValueError, match="same length"):
        gs.delft3d_mixture_sorting([1.0], [1e-3, 2e-3])


@pytest.mark.parametrize("q", [0.5, 0.25, 0.9])
def test_moments_of_two_classes_are_bernoulli(q):
    """Classes [1, 2) and [2, 4) mm with fractions 1−q, q: every moment is that of a two-point variable."""
    s = GrainSizeSample.from_class_fractions([1, 2, 4], [1 - q, q])
    m = s.moments()
    pq = q * (1 - q)
    skew, kurt = (1 - 2 * q) / math.sqrt(pq), (1 - 3 * pq) / pq
    a = m["arithmetic"]  # arithmetic mid-points 1.5 and 3 mm
    assert a["mean_mm"] == pytest.approx(1.5 + 1.5 * q, rel=1e-14)
    assert a["sorting_mm"] == pytest.approx(1.5 * math.sqrt(pq), rel=1e-13)
    assert a["skewness"] == pytest.approx(skew, abs=1e-12)
    assert a["kurtosis"] == pytest.approx(kurt, rel=1e-12)
    lg = m["logarithmic"]  # φ mid-points −0.5 and −1.5: the coarse class is the "upper" value in d
    assert lg["mean_phi"] == pytest.approx(-0.5 - q, rel=1e-14)
    assert lg["sorting_phi"] == pytest.approx(math.sqrt(pq), rel=1e-13)
    assert lg["skewness"] == pytest.approx(-skew, abs=1e-12)
    assert lg["kurtosis"] == pytest.approx(kurt, rel=1e-12)
    g = m["geometric"]  # the same numbers on the metric scale
    assert g["mean_mm"] == pytest.approx(2.0 ** -lg["mean_phi"], rel=1e-14)
    assert g["sigma_g"] == pytest.approx(2.0 ** lg["sorting_phi"], rel=1e-14)
    assert g["skewness"] == pytest.approx(skew, abs=1e-12)
    assert g["kurtosis"] == pytest.approx(kurt, rel=1e-12)


def test_percentiles_cu_cc_log_uniform_classes():
    s = GrainSizeSample.from_class_fractions([1, 2, 4], [0.5, 0.5])
    # cumulative linear in log2 D: D_p = 2^(2p/100)
    for p in (0, 10, 25, 30, 50, 60, 75, 100):
        assert s.percentile(p) == pytest.approx(2.0 ** (2 * p / 100), rel=1e-14)
    u = s.uniformity()
    assert u["Cu"] == pytest.approx(2.0, rel=1e-14)  # 2^1.2 / 2^0.2
    assert u["Cc"] == pytest.approx(2.0**-0.2, rel=1e-14)  # 2^1.2 / (2^0.2 · 2^1.2)
    assert s.fraction_finer(math.sqrt(2)) == pytest.approx(0.25, rel=1e-14)
    assert s.fraction_finer(0.5) == 0.0 and s.fraction_finer(5.0) == 1.0
    with pytest.raises(ValueError, match="percentile"):
        s.percentile(101)


def test_rebinning_to_open_ended_classes():
    s = GrainSizeSample.from_class_fractions([1, 2, 4], [0.5, 0.5])
    assert np.allclose(s.class_fractions([2.0]), [0.5, 0.5], atol=1e-15)
    assert np.allclose(s.class_fractions([math.sqrt(2), 2 * math.sqrt(2)]), [0.25, 0.5, 0.25])
    assert np.allclose(s.class_fractions([0.125, 0.25]), [0, 0, 1])  # all coarser than the last edge
    assert np.allclose(s.class_fractions([8.0, 16.0]), [1, 0, 0])
    with pytest.raises(ValueError, match="inner_edges_mm"):
        s.class_fractions([2.0, 1.0])


def test_folk_ward_of_a_log_normal_equals_normal_theory():
    """φ of a log-normal is normal(μ, σ): M = μ, σ_I = σ(z84/2 + z95/3.3), Sk = 0, K = z95/(2.44 z75)."""
    d_g, sigma_phi = 6.0, 1.3
    # fine classes (1/64 φ) and ±6σ: the truncated tails (2e-9) and the interpolation error stay < 2e-5
    s = GrainSizeSample.lognormal(d_g, 2.0**sigma_phi, step_phi=1 / 64, span=6.0)
    fw = s.folk_ward()
    z84, z95, z75 = ndtri(0.84), ndtri(0.95), ndtri(0.75)
    assert fw["mean_phi"] == pytest.approx(-math.log2(d_g), abs=1e-9)
    assert fw["sorting_phi"] == pytest.approx(sigma_phi * (z84 / 2 + z95 / 3.3), rel=5e-5)
    assert abs(fw["skewness"]) < 1e-9
    assert fw["kurtosis"] == pytest.approx(z95 / (2.44 * z75), rel=5e-5)
    assert fw["classes"] == {
        "mean": "fine gravel",
        "sorting": "poorly sorted",
        "skewness": "symmetrical",
        "kurtosis": "mesokurtic",
    }
    # method of moments of the same sample: σφ and the normal kurtosis 3 (midpoint rule: var + h²/12)
    lg = s.moments()["logarithmic"]
    assert lg["mean_phi"] == pytest.approx(-math.log2(d_g), abs=1e-9)
    assert lg["sorting_phi"] == pytest.approx(sigma_phi, rel=2e-5)
    assert lg["kurtosis"] == pytest.approx(3.0, rel=1e-5)


def test_verbal_class_limits():
    c = gs.folk_ward_classes
    assert c(-5.0, 0.3499, 0.0, 1.0)["mean"] == "very coarse gravel"
    assert c(-4.99, 0.35, 0.0, 1.0)["sorting"] == "well sorted"
    assert c(0.0, 0.3499, 0.0, 1.0)["sorting"] == "very well sorted"
    assert c(9.5, 4.0, 0.1, 1.11)["mean"] == "clay"
    assert c(9.5, 4.0, 0.1, 1.11)["sorting"] == "extremely poorly sorted"
    assert c(0, 1, 0.1, 1.11)["skewness"] == "fine skewed"
    assert c(0, 1, 0.1, 1.11)["kurtosis"] == "mesokurtic"
    assert c(0, 1, -0.3, 1.5)["skewness"] == "very coarse skewed"
    assert c(0, 1, -0.3, 1.5)["kurtosis"] == "leptokurtic"
    assert c(0, 1, 0.3, 0.669)["skewness"] == "very fine skewed"
    assert c(0, 1, 0.3, 0.669)["kurtosis"] == "very platykurtic"
    assert c(0, 1, 0.0, 3.01)["kurtosis"] == "extremely leptokurtic"


def test_representative_diameters_are_log_mid_points():
    d, f = [1.0, 4.0, 16.0], [0.2, 0.5, 0.3]
    s = GrainSizeSample.from_representative_diameters(d, f)
    assert np.allclose(s.diameters_mm, d, rtol=1e-14)
    assert np.allclose(s.edges_mm, [0.5, 2.0, 8.0, 32.0], rtol=1e-14)
    geo = s.moments()["geometric"]
    assert geo["mean_mm"] == pytest.approx(2.0 ** float(np.dot(f, np.log2(d))), rel=1e-14)
    one = GrainSizeSample.from_representative_diameters([3.0], [1.0])
    assert one.moments()["logarithmic"]["sorting_phi"] == 0.0


def test_sieve_table_to_classes():
    with pytest.warns(GrainSizeWarning, match="coarser than 4 mm"):
        s = GrainSizeSample.from_sieve([4, 2, 1, 0.5], [40, 30, 20, 10], pan=0.0)
    # mass on a sieve lies between its aperture and the next larger one; the top class is one step up
    assert np.allclose(s.edges_mm, [0.5, 1, 2, 4, 8])
    assert np.allclose(s.fractions, [0.1, 0.2, 0.3, 0.4])
    with pytest.warns(GrainSizeWarning, match="finer than 0.5 mm"):
        s2 = GrainSizeSample.from_sieve([8, 4, 2, 1, 0.5], [0, 40, 30, 20, 5], pan=5)
    # pan 5 % at 0.5 mm, 10 % finer than 1 mm: the straight line in log2 D reaches 0 % at 0.25 mm
    assert s2.edges_mm[0] == pytest.approx(0.25, rel=1e-14)
    assert np.allclose(s2.fractions, [0.05, 0.05, 0.2, 0.3, 0.4])
    with pytest.warns(GrainSizeWarning, match="put in the class 1–2 mm"):
        s3 = GrainSizeSample.from_sieve([8, 4, 2], [0, 1, 1], pan=2, lower_mm=1.0)
    assert s3.edges_mm[0] == 1.0 and s3.fractions[0] == pytest.approx(0.5)


def test_percentiles_constructors():
    d_g, sg = 8.0, 2.5
    z = {16: ndtri(0.16), 50: 0.0, 84: ndtri(0.84)}
    pct = {p: d_g * sg**zp for p, zp in z.items()}
    s = GrainSizeSample.from_percentiles(pct, method="lognormal")
    assert s.percentile(50) == pytest.approx(d_g, rel=1e-12)  # the median is a class edge
    assert s.moments()["geometric"]["sigma_g"] == pytest.approx(sg, rel=0.01)
    with pytest.warns(GrainSizeWarning, match="16 % (finer|coarser)"):
        si = GrainSizeSample.from_percentiles(pct, method="interpolate", lower_mm=1.0, upper_mm=64.0)
    for p, dp in pct.items():
        assert si.percentile(p) == pytest.approx(dp, rel=1e-12)
    with pytest.raises(ValueError, match="at least 2"):
        GrainSizeSample.from_percentiles({50: 3.0})
    with pytest.raises(ValueError, match="increase with p"):
        GrainSizeSample.from_percentiles({16: 5.0, 84: 2.0})
    with pytest.raises(ValueError, match="method"):
        GrainSizeSample.from_percentiles(pct, method="spline")


def test_input_validation_names_the_field():
    with pytest.raises(ValueError, match="masses: must be ≥ 0"):
        GrainSizeSample.from_class_masses([1, 2, 4], [1.0, -0.5])
    with pytest.raises(ValueError, match="retained: masses must be ≥ 0"):
        GrainSizeSample.from_sieve([1, 2], [1.0, -1.0])
    with pytest.raises(ValueError, match=r"fractions: sum to 0\.9"):
        GrainSizeSample.from_class_fractions([1, 2, 4], [0.4, 0.5])
    with pytest.raises(ValueError, match=r"edges_mm: must be strictly increasing, but edges_mm\[2\]"):
        GrainSizeSample.from_class_fractions([1, 4, 2], [0.5, 0.5])
    with pytest.raises(ValueError, match="fractions: 3 values"):
        GrainSizeSample.from_class_fractions([1, 2, 4], [0.2, 0.3, 0.5])
    with pytest.raises(ValueError, match="percent_finer: must not decrease"):
        GrainSizeSample.from_percent_finer([1, 2, 4], [0, 60, 50])
    with pytest.raises(ValueError, match="percent_finer: must lie in"):
        GrainSizeSample.from_percent_finer([1, 2], [0, 101])
    with pytest.raises(ValueError, match="diameters_mm"):
        GrainSizeSample.from_representative_diameters([2, 1], [0.5, 0.5])
    with pytest.raises(ValueError, match="edges_mm: sizes must be > 0"):
        GrainSizeSample.from_class_fractions([0, 1], [1.0])
    # within the tolerance: accepted and stored normalised; masses are normalised
    s = GrainSizeSample.from_class_fractions([1, 2, 4], [0.5, 0.5005])
    assert math.fsum(s.fractions) == pytest.approx(1.0, abs=1e-15)
    m = GrainSizeSample.from_class_masses([1, 2, 4], [30.0, 10.0])
    assert np.allclose(m.fractions, [0.75, 0.25])


def test_summary_has_every_statistic(parker):
    row = parker.summary()
    for key in ("D10_mm", "D50_mm", "D90_mm", "Cu", "Cc", "fw_mean_phi", "fw_sorting_phi", "fw_skewness",
                "fw_kurtosis", "fw_class_sorting", "moments_logarithmic_sorting_phi",
                "moments_geometric_sigma_g", "moments_arithmetic_mean_mm"):  # fmt: skip
        assert key in row
    assert row["D50_mm"] == pytest.approx(0.28583147875448067, rel=1e-12)


def test_scenario_gsd_round_trip():
    s = GrainSizeSample.from_class_fractions([1, 2, 4, 8], [0.2, 0.5, 0.3])
    g = s.to_gsd()
    assert np.allclose(g.edges, [0.001, 0.002, 0.004, 0.008]) and np.allclose(g.fractions, s.fractions)
    back = GrainSizeSample.from_gsd(g)
    assert np.allclose(back.edges_mm, s.edges_mm) and np.allclose(back.fractions, s.fractions)
    from gravelbed.grains.distributions import UniformGSD

    with pytest.raises(ValueError, match="DiscreteGSD"):
        GrainSizeSample.from_gsd(UniformGSD(d=0.01))


def test_lower_extension_is_limited_and_flat_curves_step_down():
    with pytest.warns(GrainSizeWarning, match="limited to 4 φ"):
        s = GrainSizeSample.from_percent_finer([1, 2, 4], [30, 30.5, 100])
    assert s.edges_mm[0] == pytest.approx(1 / 16)
    with pytest.warns(GrainSizeWarning, match="flat curve|coarser than 2 mm"):
        f = GrainSizeSample.from_percent_finer([1, 2], [40, 40])
    assert f.edges_mm[0] == pytest.approx(0.5) and f.edges_mm[-1] == pytest.approx(4.0)
    assert np.allclose(f.fractions, [0.4, 0, 0.6])
    with pytest.raises(ValueError, match="0 % everywhere"):
        GrainSizeSample.from_percent_finer([1, 2], [0, 0])
