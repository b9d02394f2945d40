"""GRADISTAT-level statistics (gravelbed.grains.statistics) against hand-derived values and GRADISTAT
v9.1's own percentiles for its five-class reference sample (tests/test_grainsize.py has the source)."""

import math

import pytest

from gravelbed.grains.sample import GrainSizeSample
from gravelbed.grains.statistics import WENTWORTH_CLASSES, folk_1954_group, gradistat


def test_gradistat_reference_sample_ratios_and_texture():
    s = GrainSizeSample.from_class_fractions(
        [0.250, 0.355, 0.500, 0.710, 1.000, 1.400], [0.15, 0.25, 0.3, 0.2, 0.1]
    )
    g = gradistat(s)
    d10, d90 = 0.315838866, 1.0  # GRADISTAT's D10 and D90 (µm / 1000)
    assert g["D90/D10"] == pytest.approx(d90 / d10, rel=1e-6)
    assert g["D90-D10_mm"] == pytest.approx(d90 - d10, rel=1e-6)
    assert g["phi(D10)-phi(D90)"] == pytest.approx(math.log2(d90 / d10), rel=1e-6)
    assert g["sand_percent"] == pytest.approx(100.0) and g["gravel_percent"] == 0 and g["mud_percent"] == 0
    assert g["folk_1954_group"] == "Sand" and g["folk_1954_group_code"] == "S"
    assert g["coarse sand_percent"] == pytest.approx(30 + 20)  # 0.5–0.71 and 0.71–1 mm
    assert g["medium sand_percent"] == pytest.approx(15 + 25) and g[
        "very coarse sand_percent"
    ] == pytest.approx(10)
    assert g["sample_type"] == "unimodal" and g["mode1_mm"] == pytest.approx(math.sqrt(0.5 * 0.71))
    assert g["sediment_name"] == "Coarse Sand"


def test_trask_krumbein_and_percentiles_of_a_log_normal():
    s = GrainSizeSample.lognormal(8.0, 2.0, step_phi=0.05)  # σφ = 1: D75/D25 = 2^(2·0.6745)
    g = gradistat(s)
    z75 = 0.6744897501960817
    assert g["D75/D25"] == pytest.approx(2 ** (2 * z75), rel=2e-3)
    assert g["trask_sorting_So"] == pytest.approx(2**z75, rel=1e-3)
    assert g["krumbein_QD_phi"] == pytest.approx(z75, rel=2e-3)
    assert g["phi50"] == pytest.approx(-3.0, abs=1e-9)  # φ of the median 8 mm
    # 16 % coarser: D84 = 8 mm · 2^z84, z84 = Φ⁻¹(0.84) = 0.9945
    assert g["phi16"] == pytest.approx(-3.0 - 0.994457883209753, abs=2e-3)
    total = sum(g[f"{n}_percent"] for n, _, _ in WENTWORTH_CLASSES)
    assert total == pytest.approx(100.0, abs=1e-9)


def test_modes_of_a_bimodal_mixture():
    s = GrainSizeSample.from_class_fractions(
        [0.25, 0.5, 1, 2, 4, 8, 16, 32], [0.05, 0.3, 0.1, 0.02, 0.08, 0.4, 0.05]
    )
    g = gradistat(s)
    assert g["sample_type"] == "bimodal"
    assert g["mode1_mm"] == pytest.approx(math.sqrt(8 * 16)) and g["mode2_mm"] == pytest.approx(
        math.sqrt(0.5)
    )


@pytest.mark.parametrize(
    ("gravel", "sand", "mud", "code"),
    [
        (85, 10, 5, "G"),
        (50, 10, 40, "mG"),
        (50, 30, 20, "msG"),
        (50, 46, 4, "sG"),
        (20, 20, 60, "gM"),
        (20, 50, 30, "gmS"),
        (20, 79, 1, "gS"),
        (2, 8, 90, "(g)M"),
        (2, 30, 68, "(g)sM"),
        (2, 60, 38, "(g)mS"),
        (2, 97, 1, "(g)S"),
        (0, 5, 95, "M"),
        (0, 30, 70, "sM"),
        (0, 70, 30, "mS"),
        (0, 95, 5, "S"),
    ],
)
def test_folk_1954_groups(gravel, sand, mud, code):
    assert folk_1954_group(gravel, sand, mud)[0] == code


def test_sediment_name_for_a_sandy_gravel():
    # 60 % medium gravel (8–16 mm), 36 % coarse sand (0.5–1 mm), 4 % mud: sand:mud 9:1 -> sandy gravel
    s = GrainSizeSample.from_class_fractions([0.04, 0.063, 0.5, 1, 8, 16], [0.04, 0.0, 0.36, 0.0, 0.6])
    g = gradistat(s)
    assert g["folk_1954_group_code"] == "sG"
    assert g["sediment_name"] == "Coarse Sandy Medium Gravel"
