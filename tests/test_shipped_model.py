"""The shipped sample-level surrogate (v2) as the default of every porosity command: ``gravelbed porosity``,
``report``, ``predict``, ``model-input`` and the Python API, with its interval, its training-domain flag and
the recommended value; a user's per-plane model still replaces it with ``--model``.

The shipped file is replaced when the campaign model is final (same format); the samples used here are
chosen by their place relative to any such domain: a narrow log-normal gravel (σg 1.5, no fines) at the
default friction lies inside, a friction of 5 or a sample spanning three orders of magnitude lies far
outside. A test that relies on a sample being inside says so first.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import gravelbed
from gravelbed.cli import app
from gravelbed.grains.sample import GrainSizeSample
from gravelbed.learn.portable import HELD_OUT_GSDS, load_shipped_model, model_scope, shipped_model_path
from gravelbed.workflows.sample_porosity import SHIPPED, predict_samples, sample_results

ROOT = Path(__file__).resolve().parents[1]
SIEVES = ROOT / "examples" / "samples" / "sieve_example.csv"
LAYERS = ROOT / "examples" / "layers" / "three_layer_bed.csv"
runner = CliRunner()
NARROW = {16: 4.0, 50: 6.0, 84: 9.0}  # log-normal, σg = 1.5: the kind of gravel the campaign packed
WIDE = {16: 0.2, 50: 6.0, 84: 200.0}  # σg ≈ 32: far wider than any packing the grain budget allows


def _narrow():
    return GrainSizeSample.from_percentiles(NARROW, name="narrow")


def _pct() -> str:
    """The shipped interval's level as ``predict`` prints it ("90%")."""
    return f"{100 * load_shipped_model().interval['level']:.0f}%"


def _surrogate_row(samples, **options) -> dict:
    (res,) = sample_results(samples, **options)
    (row,) = [p for p in res["predictions"] if p["kind"] == "surrogate"]
    return row


def _inside_narrow() -> dict:
    row = _surrogate_row([_narrow()])
    assert row["domain"] == "inside", f"the narrow log-normal gravel left the model's domain: {row['flags']}"
    return row


def test_the_shipped_model_loads_and_is_sample_level():
    m = load_shipped_model()
    assert shipped_model_path().name == "porosity-sample-v2.json" and shipped_model_path().is_file()
    assert m.kind == "sample"
    assert m.domain is not None and m.interval["level"] > 0
    assert "location" not in m.features and {"friction", "vibrated"} <= set(m.features)


def test_the_shipped_models_interval_is_scored_on_held_out_gsds_not_in_packing():
    assert model_scope(load_shipped_model()) == HELD_OUT_GSDS
    row = _surrogate_row([_narrow()])
    assert "in-packing" not in row["flag_codes"]


def test_porosity_on_the_default_gives_a_surrogate_row_with_interval_and_domain_flag(tmp_path):
    out = tmp_path / "out.csv"
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out)])
    assert r.exit_code == 0, r.output
    df = pd.read_csv(out, keep_default_na=False)
    sur = df[df["kind"] == "surrogate"]
    assert list(sur["sample"]) == ["bar_head", "riffle", "pool_tail"]  # one row per sample, by the formulas
    level = load_shipped_model().interval["level"]
    for row in sur.to_dict("records"):
        assert float(row["lower"]) < float(row["porosity"]) < float(row["upper"])
        assert float(row["level"]) == level
        assert row["domain"] in ("inside", "outside") and math.isfinite(float(row["domain_distance"]))
        assert ("outside its training domain" in row["flags"]) == (row["domain"] == "outside")


def test_domain_flag_has_its_mark_in_the_console_legend(tmp_path):
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0 and "D: surrogate outside its training domain" in r.output, r.output


# the wide log-normal's misfit
@pytest.mark.filterwarnings("ignore::gravelbed.grains.sample.GrainSizeWarning")
@pytest.mark.parametrize(
    "sample, options",
    [(NARROW, {"friction": 5.0}), (WIDE, {})],
    ids=["friction-5", "three-decades-wide"],
)
def test_a_sample_far_outside_the_domain_is_flagged_and_its_interval_wider(sample, options):
    inside = _inside_narrow()
    row = _surrogate_row([GrainSizeSample.from_percentiles(sample, name="far")], **options)
    assert row["domain"] == "outside" and "domain" in row["flag_codes"]
    assert row["domain_distance"] > 2 * inside["domain_distance"]
    assert row["upper"] - row["lower"] > 2 * (inside["upper"] - inside["lower"])


def test_the_same_gsd_at_2_mm_and_at_200_mm_gets_the_same_prediction():
    """Scale invariance: apertures × 100 (D50 ≈ 2 mm → 200 mm), the same masses."""
    sizes = np.array([8.0, 4.0, 2.0, 1.0, 0.5])
    retained = [0.0, 30.0, 40.0, 20.0, 10.0]
    rows = []
    for scale in (1.0, 100.0):
        df = gravelbed.porosity_from_sieve(sizes * scale, retained, pan=0.0, name=f"x{scale:g}")
        rows.append(df[df["kind"] == "surrogate"].iloc[0])
    assert rows[1]["D50_mm"] == pytest.approx(100 * rows[0]["D50_mm"], rel=1e-12)
    for col in ("porosity", "lower", "upper", "domain_distance"):
        assert rows[1][col] == pytest.approx(rows[0][col], rel=1e-9, abs=1e-12), col


def test_recommended_is_the_surrogate_inside_its_domain():
    s = _narrow()
    inside = _inside_narrow()
    (res,) = sample_results([s])
    sm = res["summary"]
    assert sm["recommended_method"] == "surrogate"
    assert sm["recommended"] == inside["porosity"] and "inside its training domain" in sm["basis"]


def test_recommended_is_the_formula_median_outside_the_domain():
    s = _narrow()
    (res,) = sample_results([s], friction=5.0)
    (formulas_only,) = sample_results([s], model=None)
    sm = res["summary"]
    assert sm["surrogate"]["in_domain"] is False and sm["recommended_method"] == "formulas"
    assert sm["recommended"] == formulas_only["summary"]["recommended"]
    assert "outside its training domain" in sm["basis"]


def test_no_model_gives_the_formulas_alone(tmp_path):
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out), "--no-model"])
    assert r.exit_code == 0, r.output
    df = pd.read_csv(out)
    assert "surrogate" not in set(df["kind"]) and set(df["kind"]) == {"empirical", "packing"}


@pytest.mark.parametrize(
    "args, words",
    [
        (["--friction", "12"], ("--friction", "[0, 10]")),
        (["--friction", "-0.1"], ("--friction", "[0, 10]")),
        (["--protocol", "shaken"], ("--protocol", "poured, vibrated")),
        (["--no-model", "--friction", "0.4"], ("--friction", "--no-model")),
        (["--no-model", "--model", str(SIEVES)], ("--model", "--no-model")),
        (["--location", "0.01"], ("--location", "sample-level")),
    ],
)
def test_bad_surrogate_options_of_porosity_are_one_line_exit_2(tmp_path, args, words):
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out), *args])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert lines[0].startswith("error:") and all(w in lines[0] for w in words), lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "cmd",
    [
        ["predict", "--percentiles", "D16=4,D50=6,D84=9"],
        ["model-input", str(LAYERS), "--model", "gaia", "-o", "OUT"],
        ["report", str(SIEVES), "-o", "OUT.html"],
    ],
    ids=["predict", "model-input", "report"],
)
def test_the_other_commands_refuse_a_bad_friction_in_one_line(tmp_path, cmd):
    cmd = [c.replace("OUT", str(tmp_path / "out")) for c in cmd]
    r = runner.invoke(app, [*cmd, "--friction", "11"])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert "--friction" in lines[0] and "[0, 10]" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_predict_with_a_sample_file_gives_the_porosity_commands_values(tmp_path):
    out = tmp_path / "o.csv"
    assert runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out)]).exit_code == 0
    sur = pd.read_csv(out).query("kind == 'surrogate'")
    r = runner.invoke(app, ["predict", "--sample", str(SIEVES)])
    assert r.exit_code == 0, r.output
    for row in sur.itertuples():
        assert f"sample {row.sample}:" in r.stdout
        iv = f"({_pct()} {HELD_OUT_GSDS} interval {row.lower:.4f} – {row.upper:.4f})"
        assert f"porosity {row.porosity:.4f}  {iv}" in r.stdout
    assert r.stdout.count("training domain: ") == 3


def test_predict_with_percentiles_matches_the_python_api():
    r = runner.invoke(app, ["predict", "--percentiles", "D16=4,D50=6,D84=9", "--protocol", "vibrated"])
    assert r.exit_code == 0, r.output
    p, lo, hi = gravelbed.predict_porosity(None, _narrow(), interval=True, protocol="vibrated")
    assert f"porosity {p[0]:.4f}  ({_pct()} {HELD_OUT_GSDS} interval {lo[0]:.4f} – {hi[0]:.4f})" in r.stdout


def test_predict_porosity_fills_the_factors_of_a_feature_mapping():
    from gravelbed.learn.features import features_from_sample

    f = features_from_sample(_narrow(), friction=0.5, protocol="vibrated")
    bare = {k: [v] for k, v in f.items() if k not in ("friction", "vibrated")}
    got = gravelbed.predict_porosity(None, bare, friction=0.5, protocol="vibrated")
    want = gravelbed.predict_porosity(None, _narrow(), friction=0.5, protocol="vibrated")
    assert got[0] == want[0]


def test_model_input_default_is_the_shipped_surrogate_with_its_domain_in_the_header(tmp_path):
    from gravelbed import coupling as MI

    bed, por, written = MI.write_model_input(LAYERS, "gaia", tmp_path / "bed.cas")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # layers outside the domain: the header says so, checked below
        want = gravelbed.predict_porosity(None, [lay.sample for lay in bed.layers])
    # in f32 (the default) the ensemble mean of the members and the mean network differ by ~1e-8
    np.testing.assert_allclose(por.values, want, rtol=0, atol=1e-6)
    head = [ln for ln in written[0].read_text().splitlines() if ln.startswith("/")]
    for lay in bed.layers:
        assert any(
            ln.startswith(f"/   {lay.name}: ") and "the surrogate's training domain (distance " in ln
            for ln in head
        ), lay.name


def test_model_input_cli_default_prints_the_domain_of_every_layer(tmp_path):
    r = runner.invoke(app, ["model-input", str(LAYERS), "--model", "delft3d", "-o", str(tmp_path / "b.mor")])
    assert r.exit_code == 0, r.output
    for name in ("armour", "subsurface", "substrate"):
        assert f"{name}: " in r.output
    assert r.output.count("the surrogate's training domain (distance") == 3


def test_a_per_plane_model_given_with_model_replaces_the_shipped_one(tmp_path):
    from gravelbed.learn.estimator import PorosityFNN
    from gravelbed.learn.toy import toy_dataset

    df, meta = toy_dataset(classification=2, n_runs=4, planes=30, seed=0)
    est = PorosityFNN(hidden=3, n_ensemble=2, random_state=0, max_iter=200)
    est.fit(df[meta["feature_columns"]], df["porosity"], fraction_features=["fine", "coarse"])
    model = tmp_path / "toy2.json"
    est.save(model, metadata={"class_edges_mm": [2.0], "classification": 2})
    out = tmp_path / "o.csv"
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out), "--model", str(model)])
    assert r.exit_code == 0, r.output
    sur = pd.read_csv(out).query("kind == 'surrogate'")
    assert set(sur["method"]) == {"surrogate (toy2.json)"} and len(sur) == 3
    assert all("location=" in s and "fine=" in s for s in sur["inputs"])


def test_the_workbook_and_json_carry_the_domain_and_the_recommendation_basis(tmp_path):
    out = tmp_path / "o.xlsx"
    r = runner.invoke(app, ["porosity", str(SIEVES), "-o", str(out), "--json", str(tmp_path / "o.json")])
    assert r.exit_code == 0, r.output
    sheets = pd.read_excel(out, sheet_name=None)
    assert {"domain", "domain distance (standardised)", "interval level (-)"} <= set(
        sheets["porosity"].columns
    )
    assert {"recommended_method", "surrogate domain distance (standardised)"} <= set(
        sheets["summary"].columns
    )
    doc = json.loads((tmp_path / "o.json").read_text())
    assert doc["format_version"] == 3 and doc["settings"]["model"].endswith("(shipped)")
    for smp in doc["samples"]:
        (row,) = [p for p in smp["predictions"] if p["kind"] == "surrogate"]
        assert row["domain"] in ("inside", "outside") and row["model_kind"] == "sample"
        assert smp["summary"]["recommended_method"] in ("surrogate", "formulas")


def test_the_report_shows_the_shipped_surrogate_and_its_domain(tmp_path):
    out = tmp_path / "r.html"
    r = runner.invoke(app, ["report", str(SIEVES), "-o", str(out)])
    assert r.exit_code == 0, r.output
    text = out.read_text(encoding="utf-8")
    assert text.count("Surrogate: ") == 3 and "surrogate (shipped)" in text
    assert "<th>training domain</th>" in text
    cells = text.count(">outside (distance ") + text.count(">inside (distance ")
    assert cells == 3  # the surrogate row of each sample's porosity table


def test_predict_samples_default_is_the_shipped_model():
    a = predict_samples([_narrow()])
    b = predict_samples([_narrow()], model=SHIPPED)
    c = predict_samples([_narrow()], model=shipped_model_path())
    assert a["porosity"].tolist() == b["porosity"].tolist() == c["porosity"].tolist()
    assert (a["kind"] == "surrogate").sum() == 1


def test_the_shipped_model_predicts_a_sample_without_sklearn_or_pandas():
    code = (
        "import json, sys\n"
        "import gravelbed\n"
        "from gravelbed.grains.sample import GrainSizeSample\n"
        "s = GrainSizeSample.from_sieve([8, 4, 2, 1], [0, 30, 50, 20], pan=0.0)\n"
        "p = gravelbed.predict_porosity(None, s)\n"
        "heavy = sorted(m for m in ('sklearn', 'pandas') if m in sys.modules)\n"
        "print(json.dumps({'p': float(p[0]), 'heavy': heavy}))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT / "python")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert 0 < res["p"] < 1 and res["heavy"] == []


def test_no_mass_fraction_input_is_standardised_by_a_near_zero_spread():
    """Design-v2 leaves the mass finer than D50/10 at 0–0.08 % (spread 6e-5): standardised by that, a
    natural sample with 5–9 % of such fines lay 1000+ units away and its widened interval became 0–1.
    Every mass-fraction input's unit is floored at 1 % of the mass; the sieve samples stay outside (they
    are) at a distance that still says how far."""
    from gravelbed.learn.features import MASS_FRACTION_FEATURES
    from gravelbed.learn.sample_model import FRACTION_SLACK

    m = load_shipped_model()
    scale = dict(zip(m.features, m.domain.scale, strict=True))
    assert all(scale[f] >= FRACTION_SLACK for f in m.features if f in MASS_FRACTION_FEATURES)
    from gravelbed.io.samples import read_samples

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = sample_results(read_samples(SIEVES))
    dist = [r["summary"]["surrogate"]["domain_distance"] for r in recs]
    assert all(m.domain.threshold < d < 50 * m.domain.threshold for d in dist), dist
