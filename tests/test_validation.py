"""Validation against the paper's experiments (gravelbed.validation, docs/validation.md).

No DEM runs here: the cases are fed synthetic packings whose snapshot provenance carries the case's
scenario, so the reuse-by-fingerprint path picks them up; lattices give exactly known porosities.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gravelbed.analysis import metrics
from gravelbed.analysis.synthetic import binary_packing, lattice_packing, layered_bed
from gravelbed.engines import native
from gravelbed.scenario import load_scenario
from gravelbed.workflows.validation import report as V
from gravelbed.workflows.validation.mcgeary import mcgeary_fractions, mcgeary_scenario

SC_POROSITY = 1.0 - math.pi / 6.0  # simple cubic lattice of touching spheres

TINY_SCENARIO = """\
[simulation]
seed = {seed}
[container]
kind = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.05, 0.05, 0.1]
[[stages]]
type = "insert"
gsd = {{ kind = "uniform", d = 0.008 }}
count = 10
"""


def _as_run(snap, scenario, path: Path) -> Path:
    """Save ``snap`` as if the native engine had run ``scenario``."""
    snap.provenance = {"engine": "native", "scenario": scenario.to_json_dict(), "seed": 0}
    path.parent.mkdir(parents=True, exist_ok=True)
    snap.save(path)
    return path


# ------------------------------------------------------------------------ reference data


def test_reference_files_have_provenance_and_source_values():
    mc = V.load_reference("mcgeary")
    for key in ("citation", "doi", "how_obtained", "uncertainty", "missing"):
        assert mc.meta[key], key
    t = mc.require_table()
    # McGeary (1961) states 62.5 % (single size) and 86.0 % at 72.7 vol % coarse (binary limit)
    row0 = t[t.fine_fraction == 0.0].iloc[0]
    assert row0.porosity == pytest.approx(1 - 0.625, abs=1e-12)
    row1 = t[t.fine_fraction > 0].iloc[0]
    assert row1.fine_fraction == pytest.approx(1 - 0.727, abs=1e-12)
    assert row1.porosity == pytest.approx(1 - 0.860, abs=1e-12)
    nv = V.load_reference("navaratnam")
    assert nv.meta["doi"] == "10.3390/w10050561"
    run1 = nv.require_table().query("run == 'run1' and quantity == 'bulk'")
    assert run1.porosity.iloc[0] == 0.48  # Bui et al. section 3.2: measured Run 1 bulk 0.48
    assert nv.meta["paper_dem"]["bulk_porosity"] == 0.47


def test_reference_without_values_says_what_is_missing():
    gb = V.load_reference("gibson")
    assert gb.table is None and "figure" in gb.meta["missing"]
    with pytest.raises(V.ReferenceMissing, match="no measured values"):
        gb.require_table()


def test_missing_reference_files_give_clear_messages(tmp_path):
    with pytest.raises(V.ReferenceMissing, match="not found.*missing"):
        V.load_reference("mcgeary", tmp_path)
    shutil.copy(V.reference_dir() / "mcgeary1961_binary.json", tmp_path)
    with pytest.raises(V.ReferenceMissing, match="mcgeary1961_binary.csv.*not found"):
        V.load_reference("mcgeary", tmp_path)
    bad = json.loads((tmp_path / "mcgeary1961_binary.json").read_text())
    del bad["how_obtained"]
    (tmp_path / "mcgeary1961_binary.json").write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="lacks how_obtained"):
        V.load_reference("mcgeary", tmp_path)
    with pytest.raises(ValueError, match="allowed: mcgeary"):
        V.load_reference("nonsense")


# ------------------------------------------------------------------------ scenarios


def test_mcgeary_mixtures_and_their_fine_fraction():
    fr = mcgeary_fractions()
    assert len(fr) == 13 and fr[0] == 0.0 and max(fr) == pytest.approx(0.30) and 0.273 in fr
    for f in (0.0, 0.273):
        scn = mcgeary_scenario(f)
        vols = []
        for i, st in enumerate(scn.stages):
            if st.type == "insert":
                r, _ = native.grain_list(scn, i)
                vols.append((st.gsd.d, float(np.sum(r**3))))
        coarse = sum(v for d, v in vols if d == 0.010)
        fine = sum(v for d, v in vols if d == 0.0014)
        # sampled by mass: the fine volume fraction equals f to within one grain
        assert fine / (coarse + fine) == pytest.approx(f, abs=2e-3)
    assert mcgeary_scenario(0.1, final_settle=0.6).stages[-1].max_time == 0.6
    with pytest.raises(ValueError, match="final_settle"):
        mcgeary_scenario(0.1, final_settle=0.0)
    with pytest.raises(ValueError, match="fine_fraction"):
        mcgeary_scenario(1.0)
    with pytest.raises(ValueError, match="scale"):
        mcgeary_scenario(0.1, scale="huge")


def test_mcgeary_vibration_protocols():
    """``paper``: 1 mm / 0.06 s = 1.12 g; ``mcgeary``: 250 Hz at 7.5 g (middle of McGeary's 5-10 g)."""
    from gravelbed.workflows.validation.mcgeary import MCGEARY_PROTOCOLS

    def g_peak(p):
        return p["amplitude"] * (2 * math.pi / p["period"]) ** 2 / 9.81

    assert g_peak(MCGEARY_PROTOCOLS["paper"]) == pytest.approx(1.118, abs=1e-3)
    mg = MCGEARY_PROTOCOLS["mcgeary"]
    assert 1 / mg["period"] == pytest.approx(250.0) and g_peak(mg) == pytest.approx(7.5)
    assert mg["amplitude"] == pytest.approx(29.8e-6, abs=0.05e-6)
    scn = mcgeary_scenario(
        0.1, vibration_amplitude=mg["amplitude"], vibration_period=0.004, vibration_periods=100
    )
    vib = [st for st in scn.stages if st.type == "vibrate"][0]
    assert (vib.amplitude, vib.period, vib.duration) == (mg["amplitude"], 0.004, pytest.approx(0.4))
    assert scn.stages[-1].type == "settle" and scn.stages[-1].ke_per_particle is None  # default criterion
    with pytest.raises(ValueError, match=r"vibration_amplitude: 0.02 must be in \(0, 0.01\]"):
        mcgeary_scenario(0.1, vibration_amplitude=0.02)
    with pytest.raises(ValueError, match="vibration_period"):
        mcgeary_scenario(0.1, vibration_period=0.0)


def test_reuse_needs_the_same_fingerprint(tmp_path):
    a = mcgeary_scenario(0.0)
    b = mcgeary_scenario(0.0, seed=2)
    _as_run(lattice_packing("sc", 3, 0.01), a, tmp_path / "x" / "snapshot.h5")
    assert V.find_snapshot(a, [tmp_path]) == tmp_path / "x" / "snapshot.h5"
    assert V.find_snapshot(b, [tmp_path]) is None


# ------------------------------------------------------------------------ report pipeline


def test_mcgeary_pipeline_scores_against_the_stated_values(tmp_path):
    runs = tmp_path / "runs"
    fr = [0.0, 0.273]
    # f = 0: a simple cubic lattice of 10 mm spheres, 6 cells wide: the region one D from the walls, the
    # floor and the flat lattice top is whole cells, porosity exactly 1 - pi/6
    _as_run(lattice_packing("sc", (6, 6, 5), 0.010), mcgeary_scenario(0.0), runs / "a" / "snapshot.h5")
    box = ((0, 0, 0), (0.06, 0.06, 0.05))
    mix = binary_packing(0.010, 0.0014, n_coarse=40, n_fine=500, box=box, seed=1)
    _as_run(mix, mcgeary_scenario(0.273), runs / "b" / "snapshot.h5")
    res = V.validate("mcgeary", tmp_path / "report", runs=[runs], fractions=fr, log=lambda m: None)
    rep = tmp_path / "report"
    for name in ("validation.md", "scores.csv", "mcgeary.csv", "mcgeary.png"):
        assert (rep / name).stat().st_size > 0, name
    sim = pd.read_csv(rep / "mcgeary.csv")
    assert sim.reused.all()
    assert sim.porosity.iloc[0] == pytest.approx(SC_POROSITY, abs=1e-7)
    assert sim.at_rest.all() and (sim.rms_speed == 0).all()  # static packings: at rest
    sc = pd.read_csv(rep / "scores.csv").iloc[0]
    x, y = sim.porosity.to_numpy(), np.array([0.375, 0.140])
    assert sc.RMSE == pytest.approx(metrics.rmse(x, y), rel=1e-6)
    assert sc.MAE == pytest.approx(metrics.mae(x, y), rel=1e-6)
    assert np.isnan(sc.R) and sc.paper_RMSE == 0.0165  # R undefined with 2 points; Table 2
    assert "Missing" in res[0].markdown and "0.0165" in (rep / "validation.md").read_text()


def test_navaratnam_and_gibson_pipelines(tmp_path):
    ex = tmp_path / "examples"
    ex.mkdir()
    for seed, name in enumerate(
        (V.NAVARATNAM_SCENARIO, *V.GIBSON_SCENARIOS.values()),
    ):
        (ex / name).write_text(TINY_SCENARIO.format(seed=seed))
    runs = tmp_path / "runs"
    # Navaratnam: 8 mm SC lattice, 8 cells wide: interior (2 d50 margins) = whole cells = 1 - pi/6
    _as_run(
        lattice_packing("sc", (8, 8, 7), 0.008),
        load_scenario(ex / V.NAVARATNAM_SCENARIO),
        runs / "n" / "snapshot.h5",
    )
    for regime, name in V.GIBSON_SCENARIOS.items():
        snap = layered_bed(regime, ((0, 0, 0), (0.04, 0.04, 0.03)), 60, 400, seed=3, max_attempts=100)
        _as_run(snap, load_scenario(ex / name), runs / regime / "snapshot.h5")
    rep = tmp_path / "report"
    V.validate("navaratnam", rep, runs=[runs], examples=ex, log=lambda m: None)
    sc = pd.read_csv(rep / "scores.csv").iloc[0]
    assert sc.RMSE == pytest.approx(abs(SC_POROSITY - 0.48), abs=1e-7)
    assert sc.paper_RMSE == 0.048585
    V.validate("gibson", rep, runs=[runs], examples=ex, log=lambda m: None)
    sig = pd.read_csv(rep / "gibson_signature.csv").set_index("regime")
    assert sig.loc["bridging", "signature"].startswith("surface clogging")
    assert sig.loc["percolation", "signature"].startswith("filled from the bottom")
    prof = pd.read_csv(rep / "gibson_bridging.csv")
    assert len(prof) == 10 and prof.fine.between(0, 1).all()
    assert (rep / "gibson.png").stat().st_size > 0


def test_cli_rejects_unknown_case(tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    r = CliRunner().invoke(app, ["validate", "nonsense", "-o", str(tmp_path)])
    assert r.exit_code == 2
    assert "allowed" in r.output
    r = CliRunner().invoke(app, ["validate", "mcgeary", "-o", str(tmp_path), "--protocol", "loud"])
    assert r.exit_code != 0 and "--protocol" in r.output and "paper, mcgeary" in r.output
