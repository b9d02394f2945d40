"""`gravelbed train --campaign` fits the sample-level model on a campaign table and writes a model with its
card (training domain, campaign hash, held-out skill); `gravelbed evaluate MODEL --by gsd` reports skill on
GSDs the refitted model never saw, next to the training mean and the noise floor."""

import json

from _synthetic_campaign import NOISE, write_campaign
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.io.hashing import file_sha256
from gravelbed.learn.portable import load_model

runner = CliRunner()


def test_train_on_a_campaign_writes_a_sample_model_with_its_card(tmp_path):
    write_campaign(tmp_path / "c.parquet", n_lognormal=20, n_bimodal=10)
    out = tmp_path / "m.json"
    r = runner.invoke(app, ["train", "--campaign", str(tmp_path / "c.parquet"), "-o", str(out), "--no-select",
                            "--no-skill", "--ensemble", "2"])  # fmt: skip
    assert r.exit_code == 0, r.output
    m = load_model(out)
    assert m.kind == "sample" and m.domain is not None and m.interval["level"] == 0.9
    card = json.loads(out.read_text())["model_card"]
    assert card["campaign"]["sha256"] == file_sha256(tmp_path / "c.parquet")
    assert card["training_domain"]["gsds"] == 30 and card["training_domain"]["packings"] == 60


def test_evaluate_by_gsd_scores_held_out_gsds_below_the_training_mean(tmp_path):
    write_campaign(tmp_path / "c.parquet", n_lognormal=20, n_bimodal=10)
    out = tmp_path / "m.json"
    args = ["train", "--campaign", str(tmp_path / "c.parquet"), "-o", str(out), "--no-select", "--no-skill"]
    assert runner.invoke(app, [*args, "--ensemble", "2"]).exit_code == 0
    r = runner.invoke(app, ["evaluate", str(out), "--by", "gsd", "--campaign", str(tmp_path / "c.parquet")])
    assert r.exit_code == 0, r.output
    assert "held out by grain size distribution" in r.output and "noise floor" in r.output


def test_held_out_skill_beats_the_training_mean_and_nears_the_noise(tmp_path):
    from gravelbed.learn.campaign_data import load_campaign
    from gravelbed.learn.skill import skill_tables

    write_campaign(tmp_path / "c.parquet", n_lognormal=30, n_bimodal=20)
    data = load_campaign(tmp_path / "c.parquet")
    params = {
        "feature_set": "percentiles",
        "hidden": 8,
        "alpha": 0.1,
        "n_ensemble": 2,
        "cv": 4,
        "max_iter": 400,
    }
    t = skill_tables(data, params, schemes=("gsd",))["tables"]["gsd"].set_index("method")
    sur = t.loc["surrogate (sample-level)", "RMSE"]
    # the law spans ~0.05 in porosity; a model of it on held-out GSDs is far better than the mean
    assert sur < 0.35 * t.loc["training mean", "RMSE"]
    assert sur < 4 * t.loc["seed-to-seed noise floor", "RMSE"]


def test_train_needs_exactly_one_source(tmp_path):
    r = runner.invoke(app, ["train", "-o", str(tmp_path / "m.json")])
    assert r.exit_code == 2 and "--campaign" in r.output
    assert not (tmp_path / "m.json").exists()


def test_noise_level_of_the_synthetic_campaign_is_recovered(tmp_path):
    from gravelbed.learn.campaign_data import load_campaign
    from gravelbed.learn.skill import noise_floor

    write_campaign(tmp_path / "c.parquet", n_lognormal=40, n_bimodal=40)
    nf = noise_floor(load_campaign(tmp_path / "c.parquet"))
    # 80 pairs: the pooled sd has a relative standard error of 1/sqrt(2·80) = 8 %
    assert abs(nf["sigma_seed"] / NOISE - 1) < 0.25


def test_the_formulas_are_made_only_with_the_design_that_drew_the_campaign(tmp_path):
    """The skill tables' formulas rebuild each packing's GSD from the design: with another design (the
    synthetic campaign's hash is not the shipped design's) or none there are none; with the shipped design
    and campaign, one row per packing and a column per formula, porosities in (0, 1)."""
    import numpy as np

    from gravelbed.learn.campaign_data import load_campaign
    from gravelbed.workflows.campaign.formulas import campaign_formulas, shipped_design

    write_campaign(tmp_path / "c.parquet", n_lognormal=10, n_bimodal=5)
    design = shipped_design()
    assert campaign_formulas(load_campaign(tmp_path / "c.parquet"), design) is None
    shipped = load_campaign()
    assert campaign_formulas(shipped, None) is None
    rows = np.array([int(np.flatnonzero(shipped.family == f)[0]) for f in np.unique(shipped.family)[:3]])
    table = campaign_formulas(shipped.subset(rows), design)
    assert table is not None and len(table) == len(rows) and table.shape[1] >= 5
    v = table.to_numpy(dtype=float)
    assert np.all((v[np.isfinite(v)] > 0) & (v[np.isfinite(v)] < 1)) and np.isfinite(v).mean() > 0.5
