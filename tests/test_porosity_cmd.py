"""`gravelbed porosity`: every predictor fed the statistic it declares, the surrogate with its interval,
flags outside validity/training ranges, CSV + JSON output, clean errors.

The expected values are computed here from hand-derived statistics of the example sample "binary"
(tests/data/samples/classes_wide.csv: 20 % in 0.5–1 mm, 80 % in 8–16 mm):
D50 = 8·2^((0.5 − 0.2)/0.8) mm; σφ (moments over φ mid-points 0.5 and −3.5) = 4·√(0.2·0.8) = 1.6;
fraction finer than 5 mm = 0.2, finer than 0.5 mm = 0; fine (< 2 mm) = 0.2, coarse = 0.8.
"""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from gravelbed.cli import app
from gravelbed.grains import predictors as P
from gravelbed.io.samples import read_samples
from gravelbed.workflows.sample_porosity import predict_samples, sample_results

DATA = Path(__file__).parent / "data" / "samples"
runner = CliRunner()
D50 = 8 * 2 ** ((0.5 - 0.2) / 0.8)
SPHI = 4 * math.sqrt(0.2 * 0.8)
#: rows per sample: every PREDICTOR_INPUTS entry, Frings once per reading of p, LPM and CPM
N_METHODS = len(P.PREDICTOR_INPUTS) - 1 + len(P.FRINGS_P_READINGS_MM) + 2
FRINGS = [f"Frings et al. (2011), p < {v:g} mm" for v in P.FRINGS_P_READINGS_MM]


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    """A tiny surrogate on the toy data of classification 2 (location, fine, coarse), K = 2."""
    from gravelbed.learn.estimator import PorosityFNN
    from gravelbed.learn.toy import toy_dataset

    df, meta = toy_dataset(classification=2, n_runs=4, planes=30, seed=0)
    feats = meta["feature_columns"]
    est = PorosityFNN(hidden=3, n_ensemble=2, random_state=0, max_iter=200)
    est.fit(df[feats], df["porosity"], fraction_features=["fine", "coarse"])
    p = tmp_path_factory.mktemp("model") / "toy2.json"
    est.save(p, metadata={"class_edges_mm": [2.0], "classification": 2})
    return p, float(df["location"].min()), float(df["location"].max())


def _rows(csv):
    return pd.read_csv(csv, keep_default_na=False)


def test_cli_without_model_predictors_get_their_declared_inputs(tmp_path):
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--no-model"])
    assert r.exit_code == 0, r.output
    df = _rows(out)
    b = df[df["sample"] == "binary"].set_index("method")
    assert len(b) == N_METHODS
    assert float(b.loc["Komura (1963)", "porosity"]) == pytest.approx(float(P.komura(D50)), rel=1e-5)
    assert float(b.loc["Wu & Wang (2006)", "porosity"]) == pytest.approx(float(P.wu_wang(D50)), rel=1e-5)
    sg = 2.0**SPHI
    wooster_g = float(P.wooster(sg, "geometric"))
    assert float(b.loc["Wooster et al. (2008), σg", "porosity"]) == pytest.approx(wooster_g, rel=1e-5)
    frings = 0.353 - 0.068 * SPHI + 0.146 * 0.2  # p < 5 mm: the 0.5-1 mm class
    assert float(b.loc["Frings et al. (2011), p < 5 mm", "porosity"]) == pytest.approx(frings, rel=1e-5)
    frings = 0.353 - 0.068 * SPHI  # p < 0.5 mm: nothing that fine
    assert float(b.loc["Frings et al. (2011), p < 0.5 mm", "porosity"]) == pytest.approx(frings, rel=1e-5)
    lpm = float(P.lpm_binary(0.8, 1 / 16, 0.36, 0.36))  # the two classes present, d ratio √0.5/√128
    assert float(b.loc["LPM (n0 = 0.36)", "porosity"]) == pytest.approx(lpm, rel=1e-5)
    assert float(b.loc["Komura (1963)", "D50_mm"]) == pytest.approx(D50, rel=1e-5)
    assert float(b.loc["Komura (1963)", "sigma_phi_moments"]) == pytest.approx(SPHI, rel=1e-5)
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["format"] == "gravelbed-porosity"
    st = {s["name"]: s for s in doc["samples"]}["binary"]["statistics"]
    assert st["D50_mm"] == pytest.approx(D50, rel=1e-12)
    assert st["fw_class_sorting"] in ("poorly sorted", "very poorly sorted")


def test_flags_follow_the_declared_validity_ranges(tmp_path):
    with pytest.warns(UserWarning):
        samples = read_samples(DATA / "sieve_wide.csv")
    df = predict_samples(samples, model=None)  # one row per sample × formula
    assert isinstance(df, pd.DataFrame) and len(df) == len(samples) * N_METHODS
    n_flagged = 0
    for s in samples:
        stats = P.sample_statistics(s)
        by_label = df[df["sample"] == s.name].set_index("method")
        for key, entry in P.PREDICTOR_INPUTS.items():
            inside = bool(P.inside_validity(key, stats))
            if key == "frings":  # always flagged (ambiguous p): the validity code says the range
                for label in FRINGS:
                    codes = by_label.loc[label, "flag_codes"].split(",")
                    assert ("validity" in codes) != inside, (s.name, label)
            else:
                row = by_label.loc[entry["label"]]
                assert bool(row["valid"]) == inside and (row["flags"] == "") == inside, (s.name, key)
            n_flagged += not inside
    assert n_flagged > 0  # the poorly sorted samples leave Wooster's range


def test_cli_with_model_interval_location_and_training_range(tmp_path, model_file):
    from gravelbed.learn.portable import load_model

    path, lo, hi = model_file
    m = load_model(path)
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--model", str(path)])
    assert r.exit_code == 0, r.output
    df = _rows(out)
    sur = df[(df["sample"] == "binary") & (df["kind"] == "surrogate")].iloc[0]
    loc = 0.5 * (lo + hi)  # documented default: middle of the training range of location
    expect = m.predict_details({"location": [loc], "fine": [0.2], "coarse": [0.8]}, warn=False)
    assert float(sur["porosity"]) == pytest.approx(float(expect["porosity"][0]), rel=1e-5)
    assert float(sur["lower"]) == pytest.approx(float(expect["lower"][0]), rel=1e-5)
    assert float(sur["upper"]) == pytest.approx(float(expect["upper"][0]), rel=1e-5)
    assert float(sur["lower"]) < float(sur["porosity"]) < float(sur["upper"])
    assert "fine=0.2" in sur["inputs"] and "coarse=0.8" in sur["inputs"]
    # a location far outside the training range: flagged, not refused
    out2 = tmp_path / "o2.csv"
    r = runner.invoke(
        app,
        ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out2), "--model", str(path),
         "--location", str(hi + 1.0), "--json", str(tmp_path / "x.json")],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    sur2 = _rows(out2).query("kind == 'surrogate'")
    assert all("location" in f and "training range" in f for f in sur2["flags"])
    assert (tmp_path / "x.json").is_file() and not out2.with_suffix(".json").exists()


def test_errors_are_one_red_line_and_write_nothing(tmp_path):
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "ambiguous.csv"), "-o", str(out)])
    assert r.exit_code == 2 and "--layout" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["porosity", str(tmp_path / "none.csv"), "-o", str(out)])
    assert r.exit_code == 2 and "no such file" in r.output
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--location", "0.1"])
    assert r.exit_code == 2 and "--model" in r.output
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--n0", "1.5"])
    assert r.exit_code == 2 and "n0" in r.output
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_explicit_layout_and_percentile_table(tmp_path):
    out, st = tmp_path / "p.csv", tmp_path / "stats.csv"
    args = [
        "porosity",
        str(DATA / "ambiguous.csv"),
        "-o",
        str(out),
        "--layout",
        "finer",
        "--statistics",
        str(st),
    ]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    assert set(_rows(out)["sample"]) == {"A", "B"}
    stats = pd.read_csv(st)
    assert list(stats["sample"]) == ["A", "B"] and {"D50_mm", "Cu", "fw_sorting_phi"} <= set(stats.columns)
    # A: 10 % at 1 mm, 60 % at 4 mm: D50 = 2^(2·(0.5 − 0.1)/0.5) mm
    assert float(stats["D50_mm"][0]) == pytest.approx(2 ** (2 * 0.4 / 0.5), rel=1e-5)
    r = runner.invoke(app, ["porosity", str(DATA / "percentiles.csv"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    df = _rows(out)
    d50 = df[df["sample"] == "coarse"]["D50_mm"].to_numpy(dtype=float)
    assert np.allclose(d50, 14.0, rtol=1e-5)  # the given D50, not the least-squares 13.3 mm


def test_model_without_interval_and_clipped_prediction_is_flagged():
    """A hand-made one-member model: y = 3·logistic(50·fine) − 1 → 2 at fine = 0.5, clipped below 1."""
    from gravelbed.grains.sample import GrainSizeSample
    from gravelbed.learn.portable import PortableModel

    doc = {
        "format": "gravelbed-fnn",
        "format_version": 1,
        "input_schema": {"features": ["fine", "coarse"], "fraction_features": ["fine", "coarse"],
                         "class_edges_mm": [2.0]},
        "scaler": {"mean": [0, 0], "scale": [1, 1]},
        "target": {"mean": 0.0, "scale": 1.0},
        "members": [{"W1": [[50.0], [0.0]], "b1": [0.0], "W2": [3.0], "b2": -1.0}],
        "training_range": {"min": [0, 0], "max": [1, 1]},
    }  # fmt: skip
    m = PortableModel(doc)
    s = GrainSizeSample.from_class_fractions([1, 2, 4], [0.5, 0.5])
    (row,) = [p for p in sample_results([s], m)[0]["predictions"] if p["kind"] == "surrogate"]
    assert row["lower"] is None and row["upper"] is None  # no interval in this model
    assert 0.999 < row["porosity"] < 1.0
    assert any("clipped" in f for f in row["flags"])
    assert row["inputs"] == {"fine": 0.5, "coarse": 0.5}
    df = predict_samples([s], m)  # the same row in the table
    (r,) = df[df["kind"] == "surrogate"].to_dict("records")
    assert pd.isna(r["lower"]) and pd.isna(r["upper"]) and r["porosity"] == row["porosity"]
    assert "clipped" in r["flags"] and "clipped" in r["flag_codes"] and not r["valid"]
    assert r["inputs"] == "fine=0.5; coarse=0.5"
    with pytest.raises(ValueError, match="no prediction interval"):
        predict_samples([s], m, level=0.9)
    with pytest.raises(ValueError, match="does not take a location"):
        predict_samples([s], m, location=0.01)


def test_flags_do_not_flip_on_rounding():
    """σφ 1.9995 and 2.004 both show as 2.00 against Wooster-σφ's bound 2: neither is flagged; 2.02 is."""
    from gravelbed.workflows.sample_porosity import VALIDITY_REL_TOL, outside_validity

    assert VALIDITY_REL_TOL == 5e-3
    for sphi, flagged in ((1.9995, False), (2.004, False), (2.02, True)):
        msgs = outside_validity("wooster_phi", {"sigma_phi_moments": sphi})
        assert bool(msgs) is flagged, sphi
    assert "2.02 outside [0, 2]" in outside_validity("wooster_phi", {"sigma_phi_moments": 2.02})[0]


def test_summary_physical_flags_and_conductivity():
    with pytest.warns(UserWarning):
        samples = read_samples(DATA / "sieve_wide.csv")
    res = {r["name"]: r for r in sample_results(samples, model=None)}  # the formulas' recommendation
    riffle = res["riffle"]
    by = {p["method"]: p for p in riffle["predictions"]}
    lpm = by["LPM (n0 = 0.36)"]
    assert lpm["porosity"] < 0.15 and "physical" in lpm["flag_codes"]  # implausible, flagged
    sm = riffle["summary"]
    valid = [p["porosity"] for p in riffle["predictions"] if p["kind"] != "surrogate" and not p["flags"]]
    assert sm["n_valid"] == len(valid) < sm["n_formulas"]
    assert sm["recommended"] == pytest.approx(float(np.median(valid)), rel=1e-15)
    assert (sm["min"], sm["max"]) == (min(valid), max(valid))
    assert "median of the" in sm["basis"]
    ks = {c["method"]: c for c in riffle["conductivity"]}
    assert ks["Kozeny–Carman (Carrier 2003)"]["inputs"]["porosity"] == sm["recommended"]


def test_console_readable_at_80_columns():
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        r = runner.invoke(
            app, ["porosity", str(DATA / "sieve_wide.csv"), "-o", f"{d}/o.csv"], env={"COLUMNS": "80"}
        )
    assert r.exit_code == 0, r.output
    table_lines = [ln for ln in r.output.splitlines() if ln[:1] in "┏┃┡│└"]
    assert table_lines and max(len(ln) for ln in table_lines) <= 80
    assert "…" not in r.output
    for name in ("bar_head", "riffle", "pool_tail", "Wooster et al. (2008), σg", "Carling & Reader (1982)"):
        assert name in r.output
    assert "recommended" in r.output and "Kozeny–Carman" in r.output


@pytest.mark.filterwarnings("ignore::gravelbed.grains.sample.GrainSizeWarning")
def test_top_level_api_returns_dataframes():
    import gravelbed

    assert {"porosity_from_sieve", "porosity_from_files", "porosity_table", "predict_samples"} <= set(
        dir(gravelbed)
    )
    assert gravelbed.predict_samples is gravelbed.porosity_table
    df = gravelbed.porosity_from_sieve([16, 8, 4, 2], [0, 40, 40, 20], pan=0.0, name="s", model=None)
    assert isinstance(df, pd.DataFrame) and set(df["sample"]) == {"s"}
    assert len(df) == N_METHODS
    valid = df[df["valid"]]["porosity"].to_numpy()
    assert df["recommended"].iloc[0] == pytest.approx(float(np.median(valid)), rel=1e-15)
    pc = gravelbed.porosity_from_percentiles({16: 2.0, 50: 6.0, 84: 20.0})
    kom = float(pc.set_index("method").loc["Komura (1963)", "D50_mm"])
    assert kom == pytest.approx(6.0, rel=1e-12)  # the given D50 feeds D50-based formulas
    files = gravelbed.porosity_from_files(DATA / "sieve_wide.csv", DATA / "classes_wide.csv")
    assert set(files["file"].map(lambda f: Path(f).name)) == {"sieve_wide.csv", "classes_wide.csv"}


def test_frings_shows_both_readings_of_p_each_flagged_ambiguous(tmp_path):
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    for smp in json.loads(out.with_suffix(".json").read_text())["samples"]:
        rows = [p for p in smp["predictions"] if p["method"].startswith("Frings")]
        assert [p["method"] for p in rows] == FRINGS
        assert [p["inputs"]["p_size_mm"] for p in rows] == list(P.FRINGS_P_READINGS_MM)
        assert all("ambiguous" in p["flag_codes"] for p in rows)
        assert not set(FRINGS) & set(smp["summary"]["valid_methods"])  # never counted as valid
    assert "A: formula input ambiguous" in r.output


def test_every_formula_result_outside_the_plausible_range_is_flagged():
    from gravelbed.workflows.sample_porosity import PHYSICAL_RANGE, VALIDITY_REL_TOL

    with pytest.warns(UserWarning):
        samples = read_samples(DATA / "sieve_wide.csv")
    samples += read_samples(DATA / "classes_wide.csv")
    lo, hi = PHYSICAL_RANGE[0] * (1 - VALIDITY_REL_TOL), PHYSICAL_RANGE[1] * (1 + VALIDITY_REL_TOL)
    n_outside = 0
    for r in sample_results(samples):
        for p in r["predictions"]:
            outside = not lo <= p["porosity"] <= hi
            assert ("physical" in p["flag_codes"]) == outside, (r["name"], p["method"], p["porosity"])
            n_outside += outside
    assert n_outside > 0


def _unknown_classes(doc):
    """Fractions named as no classification, and no class edges recorded."""
    s = doc["input_schema"]
    s.update(features=["location", "sand", "gravel"], fraction_features=["sand", "gravel"])
    s.update(class_edges_mm=None, classification=None)


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d["input_schema"].update(class_edges_mm=[0.5, 2.0]), "input_schema.class_edges_mm"),
        (lambda d: d["input_schema"].update(classification=1), "input_schema.classification"),
        (lambda d: d.update(dataset={"meta": {"class_edges_mm": [1.0]}}), "dataset.meta.class_edges_mm"),
        (_unknown_classes, "input_schema.class_edges_mm"),
    ],
)
def test_a_model_of_another_classification_is_one_error_line_naming_file_and_field(
    tmp_path, model_file, change, field
):
    doc = json.loads(model_file[0].read_text())
    change(doc)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--model", str(bad)])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert lines[0].startswith("error:") and str(bad) in lines[0] and field in lines[0], lines[0]
    assert not out.exists()


@pytest.mark.parametrize("split, in_packing", [(None, True), ("paper", True), ("packing", False)])
def test_surrogate_rows_say_in_packing_unless_split_by_packing(tmp_path, model_file, split, in_packing):
    doc = json.loads(model_file[0].read_text())
    if split is not None:
        doc["split"] = split
    path = tmp_path / "m.json"
    path.write_text(json.dumps(doc))
    for res in sample_results(read_samples(DATA / "classes_wide.csv"), str(path)):
        (row,) = [p for p in res["predictions"] if p["kind"] == "surrogate"]
        assert ("in-packing" in row["flag_codes"]) == in_packing
        assert res["summary"]["surrogate"]["in_packing"] == in_packing


def test_console_says_the_surrogate_interval_is_in_packing(tmp_path, model_file):
    args = ["porosity", str(DATA / "classes_wide.csv"), "-o", str(tmp_path / "o.csv"), "--model"]
    r = runner.invoke(app, [*args, str(model_file[0])], env={"COLUMNS": "80"})  # one block per sample
    assert r.exit_code == 0, r.output
    assert "(in-packing interval)" in r.output and "I: surrogate interval and scores in-packing" in r.output


def test_every_default_location_comes_from_surrogate_default_location(tmp_path, model_file, monkeypatch):
    """Moving the one default (here to the lower end of the training range) moves it in the porosity and
    predict commands, the Python API and the Fortran/C export alike."""
    from gravelbed.coupling import codegen
    from gravelbed.learn import portable

    path = model_file[0]
    m = portable.load_model(path)
    lo = float(m.train_min[m.features.index("location")])
    assert lo != portable.default_location(m)
    monkeypatch.setattr(portable, "default_location", lambda model: lo)
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(DATA / "classes_wide.csv"), "-o", str(out), "--model", str(path)])
    assert r.exit_code == 0, r.output
    assert all(f"location={lo:.6g};" in s for s in _rows(out).query("kind == 'surrogate'")["inputs"])
    fr = {"fine": [0.2], "coarse": [0.8]}
    assert portable.predict_porosity(m, fr)[0] == portable.predict_porosity(m, {**fr, "location": [lo]})[0]
    r = runner.invoke(app, ["predict", "--model", str(path), "--fractions", "0.2,0.8"])
    assert r.exit_code == 0 and f"location = {lo:.4g} m" in r.output, r.output
    assert codegen.export_spec(path).default_location == lo
