"""Empirical predictors and packing models against hand-computed values and known limits."""

import importlib
import inspect
import json
import math
import sys

import numpy as np
import pytest

from gravelbed.grains import predictors as P

PAPER_EDGES = [0.125, 0.25, 0.5, 1, 2, 4, 8, 16]


# -- empirical formulas: arguments chosen so that the power terms are 1 (hand values) ----------
def test_komura_hand_values():
    assert P.komura(10.0) == pytest.approx(0.245 + 0.0864, abs=1e-15)  # (0.1·10)^0.21 = 1
    assert P.komura(1.0) == pytest.approx(0.3851243924, abs=1e-9)  # 0.0864·10^0.21 = 0.1401244


def test_komura_matches_public_restatement_with_d50_in_metres():
    # Marina (Milbradt) getPorosityKomuraSimmons: d50 in m, 0.245 + 0.0864 / (0.1·d50·1e3)^0.21
    for d_m in (0.0004, 0.004, 0.04):
        ref = 0.245 + 0.0864 / math.pow(0.1 * d_m * 1.0e3, 0.21)
        assert P.komura(d_m * 1e3) == pytest.approx(ref, rel=1e-14)
    # the unit matters: feeding metres instead of mm changes n by more than 0.1
    assert P.komura(0.004) - P.komura(4.0) > 0.1


def test_carling_reader_hand_values_and_sign():
    assert P.carling_reader(1.0) == pytest.approx(-0.0333 + 0.4665, abs=1e-15)
    assert P.carling_reader(1.0, constant=0.0333) == pytest.approx(0.4998, abs=1e-15)
    # 2^0.21 = e^0.145561 = 1.156688; 0.4665 / 1.156688 = 0.403307
    assert P.carling_reader(2.0) == pytest.approx(0.370007, abs=2e-6)
    assert P.carling_reader(10.0) == pytest.approx(0.2543415684, abs=1e-9)
    # def_2_alt.f90 river_alt_from_deform: poros_cob_sml = -0.0333 + 0.4665/(1000*d50)**0.21, d50 in m
    for d_m in (0.005, 0.03, 0.1):
        ref = -0.0333 + 0.4665 / (1000 * d_m) ** 0.21
        assert P.carling_reader(d_m * 1e3) == pytest.approx(ref, rel=1e-14)


def test_wu_wang_hand_values_and_cms_restatement():
    assert P.wu_wang(0.998) == pytest.approx(0.13 + 0.21, abs=1e-15)  # (0.998 + 0.002)^0.21 = 1
    assert P.wu_wang(10.0) == pytest.approx(0.2594795127, abs=1e-9)
    # USACE CMS sed_poro_wu_wang(diam50 [mm]): p = 0.13 + 0.21/((diam50 + 0.002)**0.21)
    for d_mm in (0.05, 0.3, 2.0, 30.0):
        assert P.wu_wang(d_mm) == pytest.approx(0.13 + 0.21 / (d_mm + 0.002) ** 0.21, rel=1e-14)
    # 2.002^0.21 = e^(0.21·0.694147) = 1.156931 -> 0.13 + 0.181515
    assert P.wu_wang(2.0) == pytest.approx(0.311515, abs=2e-6)


def test_wooster_both_versions():
    assert P.wooster(1.0) == pytest.approx(0.42)  # default: geometric, uniform bed
    assert P.wooster(2.0) == pytest.approx(0.3057578053, abs=1e-9)  # 0.42·e^(−0.458·ln 2)
    assert P.wooster(2.0, "geometric") == pytest.approx(P.wooster(2.0))
    assert P.wooster(0.0, "phi") == pytest.approx(0.621)
    assert P.wooster(1.0, "phi") == pytest.approx(0.621 * math.exp(-0.457))
    with pytest.raises(ValueError):
        P.wooster(1.0, "other")


def _schism_wooster(sd50_m, frac, a=0.42, b=-0.458):
    """Independent transcription of SCHISM sed_comp_poro_noncoh (src/Sediment/sed_poro.F90)."""
    frac = np.asarray(frac, float) / np.sum(frac)
    psi = np.log(np.asarray(sd50_m) * 1000.0) / np.log(2.0)
    psim = np.sum(psi * frac)
    siggeo = np.sum(frac * (psi - psim) ** 2.0) ** 0.5
    stdgeo = max(1.0, min(2.0**siggeo, 4.0))
    return a * stdgeo**b


def test_wooster_default_reproduces_schism_on_class_fractions():
    rng = np.random.default_rng(3)
    d_m = P.representative_diameters(PAPER_EDGES) / 1000.0
    for _ in range(5):
        F = np.zeros(9)
        F[3:8] = rng.dirichlet(np.ones(5))  # 0.5–16 mm: σg between 1 and 4
        stats = P.empirical_statistics(F[None, :], PAPER_EDGES)
        assert 1.0 < stats["sigma_g_moments"][0] < 4.0
        n = P.predict_empirical("wooster", stats)[0]
        assert n == pytest.approx(_schism_wooster(d_m, F), rel=1e-12)


def test_frings_hand_value():
    assert P.frings(1.5, 0.25) == pytest.approx(0.353 - 0.102 + 0.0365, abs=1e-15)


def test_predictor_inputs_declaration_is_consistent():
    for key, entry in P.PREDICTOR_INPUTS.items():
        fun = getattr(P, entry["function"])
        params = inspect.signature(fun).parameters
        for arg, stat in entry["arguments"].items():
            assert arg in params, (key, arg)
            assert stat in P.INPUT_STATISTICS, (key, stat)
        for opt in entry["options"]:
            assert opt in params, (key, opt)
        assert set(entry["validity"]) <= set(entry["arguments"].values()), key
        json.dumps(entry)  # machine-readable: plain data only
    labels = [e["label"] for e in P.PREDICTOR_INPUTS.values()]
    assert len(set(labels)) == len(labels)


def test_predict_empirical_passes_the_declared_statistics():
    stats = {"d50_mm": np.array([1.0, 10.0]), "sigma_phi_moments": np.array([1.5, 1.0])}
    stats["sigma_g_moments"] = 2.0 ** stats["sigma_phi_moments"]
    stats["fraction_finer"] = np.array([0.25, 0.0])
    assert P.predict_empirical("komura", stats) == pytest.approx(P.komura(stats["d50_mm"]))
    assert P.predict_empirical("wooster_phi", stats)[1] == pytest.approx(0.621 * math.exp(-0.457))
    assert P.predict_empirical("wooster", stats)[1] == pytest.approx(0.42 * 2**-0.458)
    assert P.predict_empirical("frings", stats)[0] == pytest.approx(0.2875, abs=1e-15)
    assert P.inside_validity("wooster", stats).tolist() == [True, True]
    assert P.inside_validity("carling_reader", stats).tolist() == [False, True]
    with pytest.raises(ValueError, match="needs the statistics"):
        P.predict_empirical("frings", {"sigma_phi_moments": stats["sigma_phi_moments"]})
    with pytest.raises(ValueError, match="unknown predictor"):
        P.predict_empirical("nope", stats)


def test_sample_statistics_match_class_fraction_statistics():
    grainsize = pytest.importorskip("gravelbed.grains.sample")
    F = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.15, 0.1, 0.0])
    edges = [0.0625, *PAPER_EDGES, 64.0]
    sample = grainsize.GrainSizeSample.from_class_fractions(edges, F)
    a = P.sample_statistics(sample, p_size_mm=5.0)
    b = P.empirical_statistics(F[None, :], PAPER_EDGES, p_size_mm=5.0)
    for k in P.INPUT_STATISTICS:
        assert a[k] == pytest.approx(b[k][0], rel=1e-12), k


def test_validity_warning():
    with pytest.warns(P.PredictorValidityWarning, match="D50"):
        P.carling_reader(np.array([0.2, 10.0]), warn=True)


# -- grain-size statistics from class fractions ------------------------------------------------
def test_grading_statistics_single_class():
    F = np.zeros((1, 9))
    F[0, 6] = 1.0  # all in 4–8 mm
    st = P.grading_statistics(F, PAPER_EDGES)
    assert st["D50"][0] == pytest.approx(math.sqrt(32.0))  # geometric middle of the class
    assert st["Dg"][0] == pytest.approx(math.sqrt(32.0))
    assert st["sigma_phi"][0] == pytest.approx(0.0, abs=1e-12)
    assert st["sigma_g"][0] == pytest.approx(1.0)


def test_grading_statistics_two_classes():
    # fine [0.0625, 2) mid 0.3536 mm (φ 1.5), coarse [2, 64) mid 11.31 mm (φ −3.5): σφ = 2.5
    st = P.grading_statistics([[0.5, 0.5]], [2.0])
    assert st["D50"][0] == pytest.approx(2.0)
    assert st["sigma_phi"][0] == pytest.approx(2.5)
    assert P.fraction_finer([[0.5, 0.5]], [2.0], 2.0)[0] == pytest.approx(0.5)
    assert P.representative_diameters([2.0]) == pytest.approx([math.sqrt(0.125), math.sqrt(128)])


def test_class_fraction_percentile_is_the_rule_of_a_sample():
    """D_p of class fractions (rows, open ends bounded at 0.0625 and 64 mm) and D_p of the
    GrainSizeSample with those bounds as its outer edges: one log-linear rule, two shapes of input."""
    from gravelbed.grains.sample import GrainSizeSample

    F = np.array([[0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.15, 0.1, 0.0], [0.3, 0, 0, 0, 0, 0, 0, 0.2, 0.5]])
    for row in F:
        sample = GrainSizeSample.from_class_fractions([0.0625, *PAPER_EDGES, 64.0], row)
        for p in (5, 10, 16, 50, 84, 90, 99):
            got = P.class_fraction_percentile(row[None, :], PAPER_EDGES, p)[0]
            assert got == pytest.approx(sample.percentile(p), rel=1e-12), p


def test_the_old_percentile_name_warns_and_agrees():
    F = np.array([[0.2, 0.3, 0.5]])
    with pytest.warns(DeprecationWarning, match="class_fraction_percentile"):
        old = P.percentile_diameter(F, [1.0, 4.0], 50.0)
    assert old == P.class_fraction_percentile(F, [1.0, 4.0], 50.0)
    sys.modules.pop("gravelbed.predictors", None)  # the old path's shim warns when it is imported
    with pytest.warns(DeprecationWarning, match="gravelbed.predictors"):
        old_module = importlib.import_module("gravelbed.predictors")
    with pytest.warns(DeprecationWarning, match="class_fraction_percentile"):
        assert old_module.percentile_diameter(F, [1.0, 4.0], 50.0) == old


def test_bad_fractions_rejected():
    with pytest.raises(ValueError):
        P.grading_statistics([[0.5, -0.1, 0.6]], [1.0, 2.0])
    with pytest.raises(ValueError):
        P.class_bounds([2.0, 1.0])


# -- linear packing model --------------------------------------------------------------------
def test_interaction_function_limits_and_value():
    assert P.yzs_filling(0.0) == 1.0 and P.yzs_filling(1.0) == 0.0
    assert P.yzs_occupation(0.0) == 1.0 and P.yzs_occupation(1.0) == 0.0
    # r = 0.5: a = 0.5^3.3 + 1.4·0.5^2.7, b = 0.25 + 0.2·0.5^3.7
    assert P.yzs_filling(0.5) == pytest.approx(0.3169818219, abs=1e-9)
    assert P.yzs_occupation(0.5) == pytest.approx(0.2653893052, abs=1e-9)


def test_lpm_monosized_returns_monosized_porosity():
    assert P.lpm_porosity([[1.0]], [3.0], 0.38)[0] == pytest.approx(0.38)
    assert P.lpm_porosity([[0, 1.0, 0]], [0.5, 3.0, 9.0], 0.38)[0] == pytest.approx(0.38)


def test_lpm_binary_furnas_limit():
    n_min, x_min = P.furnas_minimum_porosity(0.4, 0.4)
    assert n_min == pytest.approx(0.16) and x_min == pytest.approx(1 / 1.4)
    x = np.linspace(0, 1, 200001)
    n = P.lpm_binary(x, 1e-12, 0.4, 0.4)
    assert n.min() == pytest.approx(0.16, abs=1e-5)
    assert x[n.argmin()] == pytest.approx(1 / 1.4, abs=1e-4)


def test_lpm_binary_hand_value_and_multicomponent_agrees():
    # X1 = 0.7 coarse, r = 0.5, n = 0.4: V(1) = 1.50818, V(2) = 1.54282 -> n = 1 − 1/1.54282
    n = P.lpm_binary(0.7, 0.5, 0.4, 0.4)
    assert n == pytest.approx(0.3518355439, abs=1e-9)
    assert P.lpm_porosity([[0.3, 0.7]], [0.5, 1.0], 0.4)[0] == pytest.approx(n, abs=1e-14)


def _public_lmpm_porosity(d_desc, y, n0, ratio_of_entrance=0.6):
    """Transcription of a public LinearMixturePackingModel.predict_packing_fraction (Yu & Standish
    1991 with the class grouping of Frings, Kleinhans & Vollmer 2008 and the Yu, Zou & Standish 1996
    a, b). Classes sorted coarse -> fine and spaced so that every class is its own group (then the
    'mixing' terms vanish and the model is the plain multicomponent LPM)."""
    N = len(y)
    V = 1.0 / (1.0 - np.full(N, n0))
    a = lambda r: (1 - r) ** 3.3 + 2.8 * r * (1 - r) ** 2.7  # noqa: E731
    b = lambda r: (1 - r) ** 2.0 + 0.4 * r * (1 - r) ** 3.7  # noqa: E731
    R = ratio_of_entrance
    best = 0.0
    for i in range(N):
        L, M = 0, N - 1
        for j in range(0, i):
            if d_desc[j] * R >= d_desc[i] and d_desc[i] > d_desc[j + 1] * R:
                L = j + 1
                break
        for j in range(i + 1, N):
            if d_desc[j - 1] >= d_desc[i] * R and d_desc[i] * R > d_desc[j]:
                M = j - 1
                break
        assert L == i and M == i  # every class its own group
        Vimix = V[i]
        Vi = Vimix * y[i]
        Vi += sum((Vimix - (Vimix - 1) * b(d_desc[i] / d_desc[j])) * y[j] for j in range(0, L))
        Vi += sum(Vimix * (1 - a(d_desc[j] / d_desc[i])) * y[j] for j in range(M + 1, N))
        best = max(best, Vi)
    return 1.0 - 1.0 / best


def test_lpm_matches_public_multicomponent_implementation():
    rng = np.random.default_rng(7)
    d_desc = np.array([16.0, 8.0, 4.0, 2.0, 1.0])  # adjacent ratio 0.5 < ratio of entrance 0.6
    for _ in range(5):
        y = rng.dirichlet(np.ones(5))
        ours = P.lpm_porosity(y[::-1][None, :], d_desc[::-1], 0.38)[0]  # fine -> coarse order
        assert ours == pytest.approx(_public_lmpm_porosity(d_desc, y, 0.38), rel=1e-12)


# -- compressible packing model ----------------------------------------------------------------
def test_cpm_coefficients():
    assert P.cpm_loosening(0.5, 1.0) == pytest.approx(math.sqrt(1 - 0.5**1.02))
    assert P.cpm_wall(0.5, 1.0) == pytest.approx(1 - 0.5**1.5)
    assert P.cpm_loosening(1.0, 1.0) == 1.0 and P.cpm_wall(1.0, 1.0) == 1.0
    assert P.cpm_loosening(0.0, 1.0) == 0.0 and P.cpm_wall(0.0, 1.0) == 0.0


def test_cpm_virtual_packing_hand_value():
    # β = 0.64, d = (0.5, 1) mm, y = (0.3, 0.7): γ_coarse = 0.64 / (1 − (1 − a)·0.3) = 0.700535,
    # γ_fine = 0.64 / (1 − [0.36 + b·0.64·(1 − 1/0.64)]·0.7) = 0.702598 -> γ = 0.700535
    g = P.cpm_virtual_packing_density([[0.3, 0.7]], [0.5, 1.0], 0.64)
    assert g[0] == pytest.approx(0.7005351438, abs=1e-9)


def test_cpm_K_to_infinity_is_virtual_packing_density():
    F = np.array([[0.3, 0.7], [0.5, 0.5], [0.2, 0.3, 0.5][:2]])
    F = F / F.sum(axis=1, keepdims=True)
    g = P.cpm_virtual_packing_density(F, [0.5, 1.0], 0.64)
    assert 1 - P.cpm_porosity(F, [0.5, 1.0], K=1e12, beta=0.64) == pytest.approx(g, rel=1e-9)
    assert 1 - P.cpm_porosity(F, [0.5, 1.0], K=math.inf, beta=0.64) == pytest.approx(g, rel=1e-14)


def test_cpm_monosized_and_K_relation():
    # monosized: K = (1/β)/(1/Φ − 1/β) -> Φ = K·β/(K + 1)
    assert P.cpm_porosity([[1.0]], [2.0], K=4.1, beta=0.7)[0] == pytest.approx(1 - 4.1 * 0.7 / 5.1, abs=1e-12)
    assert P.cpm_porosity([[0, 1.0]], [1.0, 2.0], K=4.1, n0=0.4)[0] == pytest.approx(0.4, abs=1e-12)
    # more compaction -> denser
    F = [[0.3, 0.7]]
    assert (
        P.cpm_porosity(F, [0.5, 1.0], K=9.0, beta=0.64)[0]
        < P.cpm_porosity(F, [0.5, 1.0], K=4.1, beta=0.64)[0]
    )


def test_cpm_binary_has_a_minimum_inside():
    x = np.linspace(0.0, 1.0, 101)
    F = np.column_stack([1 - x, x])  # fine, coarse
    n = P.cpm_porosity(F, [0.1, 1.0], K=4.1, n0=0.4)
    assert n[0] == pytest.approx(0.4) and n[-1] == pytest.approx(0.4)
    assert n.min() < 0.3 and 0.5 < x[n.argmin()] < 0.9
