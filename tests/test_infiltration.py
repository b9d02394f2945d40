"""Regime criteria (Gibson et al. 2010 thresholds, characteristic diameters by hand) and the
surface-clogging / bottom-up classifier on packings whose answer is known."""

import importlib
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gravelbed.analysis.infiltration import (
    analyse_snapshot,
    assess_regime,
    assess_scenario,
    clogging_verdict,
    gibson_regime,
)
from gravelbed.analysis.synthetic import lattice_packing, layered_bed, make_snapshot
from gravelbed.cli import app
from gravelbed.grains import distributions as G
from gravelbed.grains.distributions import gsd_mass_percentile
from gravelbed.snapshot import Container

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
runner = CliRunner()


# ------------------------------------------------------------------ regime criteria


@pytest.mark.parametrize(
    ("ratio", "regime"),
    [
        (7.8, "bridging"),
        (10.59, "bridging"),
        (10.6, "transitional"),
        (15.4, "transitional"),
        (15.41, "percolation"),
    ],
)
def test_gibson_thresholds(ratio, regime):
    assert gibson_regime(ratio) == regime


def test_gibson_rejects_nonsense():
    with pytest.raises(ValueError, match="D15/d85"):
        gibson_regime(-1.0)


def test_lognormal_percentile_by_hand():
    # practically untruncated (6 sigma): D84 = d_m sigma^z84, z84 = 0.994458 -> 2^0.994458 = 1.99233 mm
    g = G.LogNormalGSD(d_m=1e-3, sigma_g=2.0, truncate_sigma=6.0)
    assert gsd_mass_percentile(g, 84.0) == pytest.approx(1.99233e-3, rel=1e-5)
    # count basis: mass median = d_n exp(3 ln^2 sigma) (Hatch-Choate) = exp(3 * 0.480453) = 4.22650 mm; the
    # number truncation at +6 sigma is only 3.92 sigma above the mass median and cuts 4e-5 of the mass, which
    # moves the median by ~5e-5 (relative)
    gc = G.LogNormalGSD(d_m=1e-3, sigma_g=2.0, truncate_sigma=6.0, basis="count")
    assert gsd_mass_percentile(gc, 50.0) == pytest.approx(4.22650e-3, rel=2e-4)


def test_the_old_percentile_name_warns_and_agrees():
    g = G.LogNormalGSD(d_m=1e-3, sigma_g=2.0, truncate_sigma=6.0)
    from gravelbed.analysis import infiltration

    with pytest.warns(DeprecationWarning, match="gsd_mass_percentile"):
        assert infiltration.percentile_diameter(g, 84.0) == gsd_mass_percentile(g, 84.0)
    sys.modules.pop("gravelbed.infiltration", None)  # the old path's shim warns when it is imported
    with pytest.warns(DeprecationWarning, match="gravelbed.infiltration"):
        old_module = importlib.import_module("gravelbed.infiltration")
    with pytest.warns(DeprecationWarning, match="gsd_mass_percentile"):
        assert old_module.percentile_diameter(g, 15.0) == gsd_mass_percentile(g, 15.0)


def test_lognormal_percentile_matches_a_large_sample():
    """Exact percentiles vs the mass-weighted percentiles of 10^6 sampled grains. The mass above d85 of the
    wide fines GSD sits in the few thousand coarsest grains, so the sample's d85 scatters by ~1 %."""
    cases = [
        (G.LogNormalGSD(d_m=7.104e-3, sigma_g=1.375, truncate_sigma=2.0), 0.005),
        (G.LogNormalGSD(d_m=0.353e-3, sigma_g=1.933, truncate_sigma=2.0), 0.02),
    ]
    for g, tol in cases:
        d = G.sample_count(g, 1_000_000, np.random.default_rng(3))
        for p in (15, 50, 85):
            assert gsd_mass_percentile(g, p) == pytest.approx(G.characteristic_diameter(d, p), rel=tol)


def test_paper_cases_by_hand():
    """Case-3 and Case-4 of the paper (2-sigma truncation, mass basis). By hand: in the truncated mass
    distribution p = 0.15 lies at u = Phi(-2) + 0.15 (1 - 2 Phi(-2)) = 0.165932, z = -0.97043 (and +0.97043
    for p = 0.85). Case-3: D15 = 7.104 * 1.375^-0.97043 = 5.2153 mm, d85 = 0.353 * 1.933^0.97043 =
    0.66918 mm, ratio 7.794 (bridging). Case-4: D15 = 7.482 * 1.324^-0.97043 = 5.6982 mm,
    d85 = 0.142 * 1.837^0.97043 = 0.25620 mm, ratio 22.24 (percolation); D_m/d_m = 52.69 - the paper's
    "52,69" with a decimal comma - inside its 30-70 percolation range."""
    ln = G.LogNormalGSD
    c3 = assess_regime(
        ln(d_m=7.104e-3, sigma_g=1.375, truncate_sigma=2), ln(d_m=0.353e-3, sigma_g=1.933, truncate_sigma=2)
    )
    assert c3.D15 == pytest.approx(5.2153e-3, rel=2e-4)
    assert c3.d85 == pytest.approx(0.66918e-3, rel=2e-4)
    assert c3.D15_over_d85 == pytest.approx(7.794, rel=1e-3)
    assert c3.regime == "bridging" and not c3.in_paper_percolation_range
    c4 = assess_regime(
        ln(d_m=7.482e-3, sigma_g=1.324, truncate_sigma=2), ln(d_m=0.142e-3, sigma_g=1.837, truncate_sigma=2)
    )
    assert c4.D15 == pytest.approx(5.6982e-3, rel=2e-4)
    assert c4.d85 == pytest.approx(0.25620e-3, rel=2e-4)
    assert c4.D15_over_d85 == pytest.approx(22.24, rel=1e-3)
    assert c4.D50_over_d50 == pytest.approx(52.69, rel=1e-3)
    assert c4.regime == "percolation" and c4.in_paper_percolation_range


def test_uniform_pair():
    a = assess_regime(G.UniformGSD(d=0.01), G.UniformGSD(d=0.001))
    assert a.D15_over_d85 == pytest.approx(10.0) and a.regime == "bridging"
    with pytest.raises(ValueError, match="coarser"):
        assess_regime(G.UniformGSD(d=0.001), G.UniformGSD(d=0.01))


@pytest.mark.parametrize(
    ("name", "regime"),
    [
        ("case3_bridging_small.toml", "bridging"),
        ("case3_bridging_paper.toml", "bridging"),
        ("case4_percolation_small.toml", "percolation"),
        ("case4_percolation_paper.toml", "percolation"),
    ],
)
def test_example_cases_are_in_their_regime(name, regime):
    assert assess_scenario(EXAMPLES / name).regime == regime


def test_cli_regime():
    r = runner.invoke(app, ["regime", "--gravel", "7.104", "1.375", "--fines", "0.353", "1.933"])
    assert r.exit_code == 0, r.output
    assert "bridging" in r.output and "7.79" in r.output
    r = runner.invoke(app, ["regime", str(EXAMPLES / "case4_percolation_paper.toml")])
    assert r.exit_code == 0, r.output
    assert "percolation" in r.output
    r = runner.invoke(app, ["regime", "--gravel", "7.1", "0.5", "--fines", "0.3", "1.5"])
    assert r.exit_code == 2 and "--gravel" in r.output and "≥ 1" in r.output


# ------------------------------------------------------------------ profile classifier


def _lattice_with_fines(top: int, bottom: int, middle: int = 0):
    """4 layers of 8 mm simple-cubic gravel (centres at 4, 12, 20, 28 mm; surface exactly at 32 mm) plus
    0.5 mm fines wholly inside the top layer (24-32 mm), the bottom layer (0-8 mm) or the second layer, at
    the layer's mid-plane between four gravel spheres (x, y on the 8 mm grid lines, 5.7 mm from each)."""
    g = lattice_packing("sc", cells=(3, 3, 4), diameter=0.008, images=False)
    mid = {"top": 0.028, "bottom": 0.004, "middle": 0.012}
    fp = [
        [0.008 * (1 + k // 2), 0.008 * (1 + k % 2), mid[where]]
        for where, n in (("top", top), ("bottom", bottom), ("middle", middle))
        for k in range(n)
    ]
    fp = np.array(fp).reshape(-1, 3)
    pos = np.vstack([g.positions, fp])
    rad = np.concatenate([g.radii, np.full(len(fp), 0.25e-3)])
    types = np.concatenate([np.zeros(len(g.radii)), np.ones(len(fp))])
    return make_snapshot(pos, rad, Container(kind="box", lo=(0, 0, 0), hi=(0.024, 0.024, 0.05)), types=types)


def test_clogging_index_by_hand():
    # 3 fines on top, 1 at the bottom: I = (3 - 1)/(3 + 1) = 0.5; 4 layers -> mean per layer = 4/4 = 1
    r = analyse_snapshot(_lattice_with_fines(top=3, bottom=1), slabs=8)
    assert r.z_surface == pytest.approx(0.032, abs=1e-6)
    assert r.layer == pytest.approx(0.008)
    assert r.clogging_index == pytest.approx(0.5, abs=1e-9)
    assert r.top_layer_ratio == pytest.approx(3.0, rel=1e-9)
    assert r.bottom_layer_ratio == pytest.approx(1.0, rel=1e-9)
    assert r.verdict == "surface clogging"
    r = analyse_snapshot(_lattice_with_fines(top=1, bottom=4), slabs=8)
    assert r.clogging_index == pytest.approx(-0.6, abs=1e-9) and r.verdict == "bottom-up filling"
    r = analyse_snapshot(_lattice_with_fines(top=2, bottom=2, middle=4), slabs=8)
    assert r.clogging_index == pytest.approx(0.0, abs=1e-9) and r.verdict == "mixed"


def test_verdict_thresholds():
    assert clogging_verdict(1 / 3) == "surface clogging"
    assert clogging_verdict(0.33) == "mixed"
    assert clogging_verdict(-0.34) == "bottom-up filling"
    assert clogging_verdict(math.nan) == "no fines"


@pytest.mark.parametrize(
    ("regime", "kw", "verdict"),
    [
        ("bridging", {}, "surface clogging"),
        ("percolation", {}, "bottom-up filling"),
        ("bridging", {"layer": 10.0}, "mixed"),  # a 10 m "layer": fines spread evenly over the bed
    ],
)
def test_classifier_on_synthetic_beds(regime, kw, verdict):
    snap = layered_bed(regime, n_gravel=120, n_fines=800, seed=2, **kw)
    r = analyse_snapshot(snap, slabs=8)
    assert r.verdict == verdict, r.summary()
    assert len(r.profile) == 8 and np.isfinite(r.profile["fine"]).all()


def test_profile_needs_gravel_and_fines():
    g = lattice_packing("sc", cells=(3, 3, 4), diameter=0.008, images=False)
    with pytest.raises(ValueError, match="no fines"):
        analyse_snapshot(g)


def test_cli_infiltration_profile(tmp_path):
    snap = _lattice_with_fines(top=3, bottom=1)
    path = tmp_path / "bed.h5"
    snap.save(path)
    r = runner.invoke(
        app,
        [
            "infiltration-profile",
            str(path),
            "--slabs",
            "8",
            "--csv",
            str(tmp_path / "p.csv"),
            "--plot",
            str(tmp_path / "p.png"),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "surface clogging" in r.output and "+0.500" in r.output
    assert (tmp_path / "p.csv").read_text().count("\n") == 9 and (tmp_path / "p.png").stat().st_size > 0


def test_moving_fines_are_reported():
    import dataclasses

    snap = _lattice_with_fines(top=3, bottom=1)
    assert analyse_snapshot(snap, slabs=8).fines_moving == 0.0
    v = np.zeros_like(snap.velocities)
    v[snap.types == 1, 2] = -0.02  # all four fines falling at 2 cm/s, one of them at 0.5 mm/s
    v[np.flatnonzero(snap.types == 1)[0], 2] = -0.0005
    r = analyse_snapshot(dataclasses.replace(snap, velocities=v), slabs=8)
    assert r.fines_moving == pytest.approx(0.75)
