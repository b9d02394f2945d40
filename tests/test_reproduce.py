"""The reproduction pipeline on a tiny scenario pair: the whole chain runs, a second call skips every stage,
a changed input reruns that stage and its downstream only, an interrupted pack resumes from its checkpoint,
and ``runs`` seeds the DEM stages from finished snapshots."""

import json
import shutil

import numpy as np
import pytest

from gravelbed.analysis.metrics import scores
from gravelbed.io.tables import read_parquet
from gravelbed.scenario import Scenario
from gravelbed.snapshot import Snapshot
from gravelbed.workflows import reproduce as R

dem = pytest.importorskip("gravelbed._dem")
if not hasattr(dem, "Simulation"):
    pytest.skip("gravelbed._dem is not built with Simulation yet", allow_module_level=True)


def tiny(seed: int, fines_d: float) -> Scenario:
    """100 gravel grains (7 mm) settled in a 4 cm box of water, then 200 fines fed from above and settled."""
    lognormal = {"kind": "lognormal", "sigma_g": 1.2, "truncate_sigma": 2.0}
    return Scenario.from_dict(
        {
            "simulation": {"seed": seed, "chunk_time": 0.01, "threads": 1},
            "materials": [{"name": "gravel"}, {"name": "fines"}],
            "container": {"kind": "box", "size": [0.04, 0.04, 0.1]},
            "fluid": {"density": 1000.0},
            "output": {"checkpoint_clock": "simulated", "checkpoint_interval": 0.05},
            "stages": [
                {"type": "insert", "material": "gravel", "gsd": {**lognormal, "d_m": 0.007}, "count": 100},
                {"type": "settle", "max_time": 0.2, "min_time": 0.05},
                {
                    "type": "insert",
                    "material": "fines",
                    "gsd": {**lognormal, "d_m": fines_d},
                    "count": 200,
                    "region": {"kind": "slab", "z_lo": 0.06, "z_hi": 0.1},
                    "mode": "rate",
                    "duration": 0.05,
                    "batches": 5,
                },
                {"type": "settle", "max_time": 0.15, "min_time": 0.05},
            ],
        }
    )


SETTINGS = R.ReproduceSettings(z_planes=40, x_planes=50, n_ensemble=1, max_iter=60)
BRIDGING, PERCOLATION = tiny(1, 0.0025), tiny(2, 0.0015)


def ran(results) -> set[str]:
    return {r.name for r in results if r.ran}


ALL = {"dem/bridging", "dem/percolation", "sections", "datasets", "report"} | {
    f"fnn/dataset-{n}" for n in range(1, 9)
}


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    res = R.reproduce(BRIDGING, PERCOLATION, out, SETTINGS, quiet=True)
    return out, res


def test_whole_chain_writes_tables_figures_summary(first):
    out, res = first
    assert ran(res) == ALL
    for f in ("tables.md", "summary.json", "figures/fig09_fine_fraction.png", "figures/fig11_depth.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    text = (out / "tables.md").read_text()
    for n in range(1, 9):
        pred, _ = read_parquet(out / "fnn" / f"dataset-{n}" / "predictions.parquet")
        axis = "z" if n <= 4 else "x"
        assert len(pred) == {"z": 40, "x": 50}[axis]
        te = pred[pred["split"] == "test"]
        assert len(te) == round(0.2 * len(pred))  # the paper's 80/20 split of planes
        # the table's scores are those of the test planes' predictions (recomputed independently)
        s = scores(te["predicted"], te["porosity"])
        got = summary["scores_test"][str(n)]
        assert got["RMSE"] == pytest.approx(s["RMSE"], rel=1e-9)
        assert got["MAE"] == pytest.approx(s["MAE"], rel=1e-9)
        assert f"| {n} | " in text
    # the paper's Table 5 (Dataset-1 R) and Table 6 (Dataset-8 MAE), copied into the table
    assert "0.965968" in text and "0.0041" in text
    assert summary["dem"]["bridging"]["n_grains"] == 300
    assert set(summary["dem"]["bridging"]["wall_s_by_phase"]) == {"pack", "infiltrate"}


def test_second_call_skips_everything(first):
    out, _ = first
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    res = R.reproduce(BRIDGING, PERCOLATION, out, SETTINGS, quiet=True)
    assert ran(res) == set()
    after = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert after == before


def test_changed_input_reruns_stage_and_downstream_only(first, tmp_path):
    src, _ = first
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    # more x-planes: sections, datasets, the four x-FNNs and the report; the z-datasets are byte-identical
    more_x = SETTINGS.model_copy(update={"x_planes": 60})
    res = R.reproduce(BRIDGING, PERCOLATION, out, more_x, quiet=True)
    assert ran(res) == {"sections", "datasets", "report"} | {f"fnn/dataset-{n}" for n in (5, 6, 7, 8)}
    # a different percolation scenario: its DEM and everything downstream of it, not the bridging DEM
    res = R.reproduce(BRIDGING, tiny(3, 0.0015), out, more_x, quiet=True)
    assert ran(res) == ALL - {
        "dem/bridging",
        "fnn/dataset-1",
        "fnn/dataset-2",
        "fnn/dataset-5",
        "fnn/dataset-6",
    }
    # a corrupted output reruns its stage; the regenerated file is identical, so nothing downstream runs
    (out / "datasets" / "dataset-3.parquet").write_bytes(b"garbage")
    res = R.reproduce(BRIDGING, tiny(3, 0.0015), out, more_x, quiet=True)
    assert ran(res) == {"datasets"}


def test_interrupted_pack_resumes_and_runs_seed(first, tmp_path):
    src, _ = first
    out = tmp_path / "resume"
    shutil.copytree(src, out)
    ref = Snapshot.load(src / "dem" / "bridging" / "snapshot.h5")
    # a pack that was interrupted: no snapshot, no manifest, only the checkpoint of its last stage end
    (out / "dem" / "bridging" / "snapshot.h5").unlink()
    (out / "dem" / "bridging" / "manifest.json").unlink()
    res = R.reproduce(BRIDGING, PERCOLATION, out, SETTINGS, until="fnn", quiet=True)
    assert res[0].manifest["info"]["resumed"] is True
    got = Snapshot.load(out / "dem" / "bridging" / "snapshot.h5")
    assert np.array_equal(got.positions, ref.positions) and np.array_equal(got.radii, ref.radii)
    # the new snapshot file (new creation time) reruns what depends on the bridging bed, nothing else
    assert ran(res) == {"dem/bridging", "sections", "datasets"} | {f"fnn/dataset-{n}" for n in (1, 2, 5, 6)}
    # seeding a fresh folder from finished runs of the same scenarios: no DEM is run
    runs = tmp_path / "runs"
    for regime in ("bridging", "percolation"):
        (runs / f"case-{regime}").mkdir(parents=True)
        shutil.copy(src / "dem" / regime / "snapshot.h5", runs / f"case-{regime}" / "snapshot.h5")
    fresh = tmp_path / "fresh"
    res = R.reproduce(BRIDGING, PERCOLATION, fresh, SETTINGS, runs=runs, until="dem", quiet=True)
    assert [r.name for r in res] == ["dem/bridging", "dem/percolation"]
    for r, regime in zip(res, ("bridging", "percolation"), strict=True):
        assert r.manifest["info"]["seeded_from"].endswith(f"case-{regime}/snapshot.h5")
        assert not (fresh / "dem" / regime / "checkpoint.gbck").exists()
    # a run of another scenario is not taken
    res = R.reproduce(tiny(5, 0.0025), PERCOLATION, tmp_path / "other", SETTINGS, runs=runs, until="dem")
    assert "seeded_from" not in res[0].manifest["info"] and res[0].manifest["info"]["resumed"] is False


def test_bad_input_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="scale"):
        R.scenario_files("huge")
    with pytest.raises(ValueError, match="until"):
        R.reproduce(BRIDGING, PERCOLATION, tmp_path, SETTINGS, until="plots")
    with pytest.raises(ValueError, match="z_planes"):
        R.ReproduceSettings(z_planes=3)
    assert np.isfinite(R.PAPER_TABLES[4]["RMSE"])


def test_cli_bad_scale_is_one_line(tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    res = CliRunner().invoke(app, ["reproduce", "--scale", "huge", "-o", str(tmp_path)])
    assert res.exit_code == 2
    assert "scale: 'huge' is not allowed" in res.output
