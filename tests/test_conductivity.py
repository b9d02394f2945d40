"""Hydraulic conductivity (gravelbed.grains.conductivity): each formula against its closed form, the
Kozeny–Carman specific surface against the uniform-sphere identity, ν of water against tables, the
validity flags and their tolerance."""

import math

import pytest

from gravelbed.grains import conductivity as C
from gravelbed.grains.sample import GrainSizeSample


def test_water_viscosity_against_tables():
    # kinematic viscosity of water (m²/s), e.g. CRC Handbook / ITTC tables: 10 °C 1.306e-6,
    # 20 °C 1.004e-6, 30 °C 0.801e-6; the fit is good to 0.6 % there
    for t, nu in ((10.0, 1.306e-6), (20.0, 1.004e-6), (30.0, 0.801e-6)):
        assert C.water_kinematic_viscosity(t) == pytest.approx(nu, rel=6e-3)
    with pytest.raises(ValueError, match="temperature"):
        C.water_kinematic_viscosity(120.0)


def test_kozeny_carman_uniform_spheres_identity():
    """One narrow class of spheres: D_eff → d and K = (g/ν) n³ d² / (180 (1 − n)²) (C_KC = 5, SF = 6)."""
    d, n, nu = 1.0, 0.4, 1.0e-6
    k = C.kozeny_carman(d, n, nu=nu)
    assert k == pytest.approx(C.G / nu * n**3 * (d * 1e-3) ** 2 / (180 * (1 - n) ** 2), rel=1e-13)
    s = GrainSizeSample.from_class_fractions([0.999, 1.001], [1.0])
    assert C.effective_diameter_mm(s) == pytest.approx(1.0, rel=1e-6)
    # D_eff is the harmonic mean (by mass) of the class diameters: 50 % at 1 mm and 50 % at 4 mm -> 1.6 mm
    two = GrainSizeSample.from_representative_diameters([1.0, 4.0], [0.5, 0.5])
    assert C.effective_diameter_mm(two) == pytest.approx(1 / (0.5 / 1 + 0.5 / 4), rel=1e-12)
    # K scales with D_eff² and with n³/(1−n)²; angular grains (SF 7.5) conduct (6/7.5)² as much
    assert C.kozeny_carman(2 * d, n, nu=nu) == pytest.approx(4 * k, rel=1e-13)
    assert C.kozeny_carman(d, n, 7.5, nu=nu) == pytest.approx(k * (6 / 7.5) ** 2, rel=1e-13)


def test_hazen_and_beyer_closed_forms():
    nu = C.water_kinematic_viscosity(20.0)
    # Hazen at n = 0.36, D10 = 0.2 mm: 6e-4·(1 + 1.0)·(2e-4 m)²·g/ν; the classic K[cm/s] = C·D10[cm]²
    # with C ≈ 100–120 follows: 2.35e-4 m/s = 0.0235 cm/s = 117·(0.02 cm)²
    k = C.hazen(0.2, 0.36, nu=nu)
    assert k == pytest.approx(C.G / nu * 6e-4 * 2.0 * 4e-8, rel=1e-13)
    assert 100 < (k * 100) / 0.02**2 < 120
    kb = C.beyer(0.2, 5.0, nu=nu)
    assert kb == pytest.approx(C.G / nu * 6e-4 * math.log10(100.0) * 4e-8, rel=1e-13)
    assert C.beyer(0.2, 500.0, nu=nu) == 0.0  # log10(500/U) = 0 at its (far-out) end


def test_validity_flags_with_tolerance():
    sand = GrainSizeSample.lognormal(0.5, 1.5)  # D10 ≈ 0.3 mm, Cu ≈ 1.7: inside Hazen and Beyer
    rows = {r["method"]: r for r in C.conductivity(sand, 0.38)}
    assert all(r["valid"] for r in rows.values()), rows
    gravel = GrainSizeSample.lognormal(20.0, 3.0)  # D10 ≈ 4.9 mm: outside all three
    rows = {r["method"]: r for r in C.conductivity(gravel, 0.25)}
    assert not any(r["valid"] for r in rows.values())
    assert any("D10_mm" in f and "above 3" in f for f in rows["Hazen (1892)"]["flags"])
    assert rows["Kozeny–Carman (Carrier 2003)"]["source"].startswith("Carman (1937)")
    # within 0.5 % of a bound is inside: D10 = 3.01 mm against Hazen's 3 mm
    assert not C._flags("hazen", {"D10_mm": 3.01, "Cu": 2.0, "mud_percent": 0})
    assert C._flags("hazen", {"D10_mm": 3.05, "Cu": 2.0, "mud_percent": 0})
