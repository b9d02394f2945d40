"""Baseline comparison: same test rows for every method, table and parity plot written."""

import numpy as np
import pytest

from gravelbed.grains import predictors as P
from gravelbed.learn import baselines as B
from gravelbed.learn.portable import PAPER_CLASS_EDGES_MM
from gravelbed.learn.toy import write_toy_dataset
from gravelbed.learn.training import train_dataset
from gravelbed.workflows.baselines import run_baselines

pytestmark = pytest.mark.filterwarnings("ignore::gravelbed.learn.portable.OutOfTrainingRangeWarning")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bl")
    p2, p1 = d / "toy2.parquet", d / "toy1.parquet"
    write_toy_dataset(p2, classification=2, n_runs=5, planes=30, seed=1)
    write_toy_dataset(p1, classification=1, n_runs=5, planes=30, seed=2)
    return p2, p1


def test_run_baselines_writes_table_and_plots(files, tmp_path):
    table = run_baselines(
        list(files), tmp_path, fnn_params={"max_iter": 80, "n_iter_no_change": 10}, n_ensemble=2
    )
    assert (tmp_path / "baselines.csv").exists() and (tmp_path / "baselines.md").exists()
    assert (tmp_path / "parity_toy2.png").stat().st_size > 1000 and (tmp_path / "parity_toy1.png").exists()
    methods = set(table["method"])
    expected = ["Komura (1963)", "Carling & Reader (1982)", "Wu & Wang (2006)", "Frings et al. (2011)"]
    expected += ["Wooster et al. (2008), σφ", "LPM (n0 fitted)", "CPM (n0 fitted)", "training mean"]
    for name in expected:
        assert name in methods
    # every method is scored on the same test rows of a dataset
    for _, g in table.groupby("dataset"):
        assert g["n"].nunique() == 1
    assert np.all(table["RMSE"] >= 0)


def test_with_saved_model(files, tmp_path):
    est, _ = train_dataset(files[0], n_ensemble=1, max_iter=50, honest=False)
    est.save(tmp_path / "m.json")
    rows, preds, y = B.compare(files[0], tmp_path / "m.json")
    assert rows[0]["method"] == "FNN (saved model)" and rows[0]["trained_on_this_dataset"]
    assert all(p.shape == y.shape for p in preds.values())


def test_class_edges():
    assert B.class_edges({}, ["fine", "coarse"]) == [2.0]
    assert B.class_edges({}, [f"f{i}" for i in range(1, 10)]) == list(PAPER_CLASS_EDGES_MM)
    with pytest.raises(ValueError):
        B.class_edges({}, ["a", "b", "c"])


def test_cli(files, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app  # every command reports through the CLI's one error path

    model = tmp_path / "m.json"
    r = CliRunner().invoke(
        app, ["train", str(files[0]), "-o", str(model), "--ensemble", "1", "--max-iter", "40"]
    )
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(
        app, ["baselines", "--dataset", str(files[0]), "--model", str(model), "-o", str(tmp_path)]
    )
    assert r.exit_code == 0, r.output
    assert "Wu & Wang" in r.output and (tmp_path / "baselines.md").exists()


def test_empirical_rows_use_the_declared_statistics_by_hand():
    # one plane, classification 2: half fine [0.0625, 2) mm, half coarse [2, 64) mm ->
    # D50 = 2 mm, σφ = 2.5 (class φ mid-points 1.5 and −3.5), σg = 2^2.5,
    # p (finer than 5 mm) = 0.5 + 0.5·ln(5/2)/ln(32) = 0.632193
    F = np.array([[0.5, 0.5]])
    y = np.array([0.3])
    preds, notes = B.predict_baselines(F, y, F, [2.0])
    assert preds["Komura (1963)"][0] == pytest.approx(0.245 + 0.0864 / 0.2**0.21, abs=1e-12)
    assert preds["Carling & Reader (1982)"][0] == pytest.approx(0.370007, abs=2e-6)
    assert preds["Wu & Wang (2006)"][0] == pytest.approx(0.311515, abs=2e-6)
    assert preds["Wooster et al. (2008), σg"][0] == pytest.approx(0.42 * 2 ** (-0.458 * 2.5), abs=1e-12)
    assert preds["Wooster et al. (2008), σφ"][0] == pytest.approx(0.621 * np.exp(-0.457 * 2.5), abs=1e-12)
    assert preds["Frings et al. (2011)"][0] == pytest.approx(0.353 - 0.17 + 0.146 * 0.632193, abs=1e-6)
    # σg = 5.66 lies outside Wooster's [1, 4]; D50 = 2 mm is inside Carling & Reader's [2, 128]
    assert notes["Wooster et al. (2008), σg"]["inside_validity"] == 0.0
    assert notes["Carling & Reader (1982)"]["inside_validity"] == 1.0
    assert notes["Frings et al. (2011)"]["p_finer_than_mm"] == 5.0
    preds2, _ = B.predict_baselines(F, y, F, [2.0], frings_p_mm=2.0)
    assert preds2["Frings et al. (2011)"][0] == pytest.approx(0.353 - 0.17 + 0.146 * 0.5, abs=1e-12)


def test_cli_rejects_bad_options(files, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app  # every command reports through the CLI's one error path

    for opt in (["--cpm-k", "0"], ["--frings-p-mm", "-1"]):
        r = CliRunner().invoke(app, ["baselines", "--dataset", str(files[0]), "-o", str(tmp_path), *opt])
        assert r.exit_code == 2 and opt[0] in r.output, r.output


def test_fitted_n0_reports_when_it_hits_its_bound():
    F = np.array([[0.3, 0.7], [0.5, 0.5], [0.8, 0.2]])
    _, notes = B.predict_baselines(F, np.full(3, 0.9), F, [2.0])  # n = 0.9: no sphere packing
    assert notes["LPM (n0 fitted)"]["n0_at_bound"] and notes["CPM (n0 fitted)"]["n0_at_bound"]
    assert notes["LPM (n0 fitted)"]["n0"] == pytest.approx(B.N0_FIT_BOUNDS[1], abs=1e-3)
    y = P.lpm_porosity(F, P.representative_diameters([2.0]), 0.38)
    _, notes = B.predict_baselines(F, y, F, [2.0])  # generated with n0 = 0.38: recovered, inside
    assert notes["LPM (n0 fitted)"]["n0"] == pytest.approx(0.38, abs=1e-4)
    assert not notes["LPM (n0 fitted)"]["n0_at_bound"]
