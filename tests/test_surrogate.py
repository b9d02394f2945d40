"""The porosity FNN surrogate: accuracy on a known function, portability, guards, errors, CLI."""

import json
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

from gravelbed.analysis.metrics import coverage, rmse
from gravelbed.io.hashing import file_sha256
from gravelbed.learn.estimator import PorosityFNN
from gravelbed.learn.evaluator import fold_network, folded_forward, mlp_forward
from gravelbed.learn.inputs import InputError
from gravelbed.learn.model_selection import cv_hidden_sizes, split_indices
from gravelbed.learn.onnx import export_onnx
from gravelbed.learn.portable import (
    FORMAT,
    HELD_OUT_PACKINGS,
    IN_PACKING,
    OutOfTrainingRangeWarning,
    PhysicalBoundsWarning,
    PortableModel,
    load_model,
    model_scope,
    predict_porosity,
)
from gravelbed.learn.toy import toy_dataset, toy_porosity, write_toy_dataset
from gravelbed.learn.training import train_dataset

pytestmark = pytest.mark.filterwarnings("ignore::gravelbed.learn.portable.OutOfTrainingRangeWarning")

FEATS = ["location", "fine", "coarse"]
FAST = {"max_iter": 300, "n_iter_no_change": 20}


@pytest.fixture(scope="module")
def toy():
    df, meta = toy_dataset(2, n_runs=6, planes=50, noise=0.002, seed=3)
    return df, meta


@pytest.fixture(scope="module")
def fitted(toy):
    df, _ = toy
    tr = df["split"] == "train"
    est = PorosityFNN(n_ensemble=3, **FAST).fit(
        df.loc[tr, FEATS], df.loc[tr, "porosity"], groups=df.loc[tr, "run_id"]
    )
    return est


def test_fnn_recovers_known_smooth_function(toy):
    """Stated accuracy: RMSE against the noise-free function < 0.006 (noise σ = 0.002)."""
    df, _ = toy
    tr = (df["split"] == "train").to_numpy()
    est = PorosityFNN(max_iter=1000, calibration_fraction=0.0, random_state=1)
    assert est.fit(df.loc[tr, FEATS], df.loc[tr, "porosity"]) is est
    te = df.loc[~tr]
    truth = toy_porosity(te["fine"].to_numpy(), te["location"].to_numpy())
    err = rmse(est.predict(te[FEATS]), truth)
    assert err < 0.006, err


def test_numpy_evaluator_matches_sklearn(fitted, toy):
    df, _ = toy
    X = df[FEATS]
    ref = fitted.predict_sklearn(X)
    # folded fast path, ensemble mean: the default f32 Rust kernels (1e-6, tests/test_fast_evaluator.py)
    assert np.max(np.abs(fitted.predict(X) - ref)) < 1e-6
    m = PortableModel(fitted.to_dict())  # a copy: fitted.portable() is shared by the module's tests
    m.precision = "f64"  # the double-precision kernels against the literal evaluator, to 1e-12
    Xa = X.to_numpy()
    args = (m.x_mean, m.x_scale, m.W1, m.b1, m.W2, m.b2, m.y_mean, m.y_scale)
    literal = mlp_forward(Xa, *args)  # the literal evaluator (scaler, logistic, linear output)
    assert np.max(np.abs(literal.mean(axis=0) - ref)) < 1e-12
    assert np.max(np.abs(m.predict_members(Xa) - literal)) < 1e-12
    sk_members = np.stack([net.predict(fitted.scaler_.transform(Xa)) for net in fitted.members_])
    assert np.max(np.abs(literal - (sk_members * fitted.y_scale_ + fitted.y_mean_))) < 1e-12
    # chunking and threads do not change the result beyond BLAS rounding of the last bit
    assert np.allclose(mlp_forward(Xa, *args, chunk=7), literal, rtol=0, atol=1e-15)
    A, c, B, d = fold_network(*args)
    one = folded_forward(Xa, A, c, B, d)
    assert np.allclose(folded_forward(Xa, A, c, B, d, chunk=16, threads=2), one, rtol=0, atol=1e-15)


def test_save_load_predict_identical(fitted, toy, tmp_path):
    df, _ = toy
    path = tmp_path / "model.json"
    fitted.save(path)
    loaded = load_model(path)
    X = df[FEATS]
    assert np.array_equal(loaded.predict(X), fitted.predict(X))
    lo1, hi1 = fitted.predict_interval(X)[1:]
    lo2, hi2 = predict_porosity(path, X, interval=True)[1:]
    assert np.array_equal(lo1, lo2) and np.array_equal(hi1, hi2)
    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["input_schema"]["features"] == FEATS
    assert doc["input_schema"]["units"]["location"] == "m"
    assert len(doc["members"]) == 3 and doc["gravelbed_version"]
    assert {"mean", "scale"} <= set(doc["scaler"]) and "training" in doc


def test_prediction_needs_neither_sklearn_nor_pandas(fitted, tmp_path):
    path = tmp_path / "m.json"
    fitted.save(path)
    code = (
        "import sys, numpy as np\n"
        "from gravelbed.learn.portable import load_model, predict_porosity\n"
        f"m = load_model({str(path)!r})\n"
        "p = predict_porosity(m, np.array([[0.01, 0.3, 0.7], [0.02, 0.2, 0.8]]))\n"
        "assert p.shape == (2,) and np.all((p > 0) & (p < 1))\n"
        "bad = [k for k in sys.modules if k.split('.')[0] in ('sklearn', 'pandas', 'scipy')]\n"
        "assert not bad, bad\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr


def test_predict_porosity_accepts_array_row_dataframe_mapping(fitted, toy):
    df, _ = toy
    X = df[FEATS].iloc[:5]
    ref = predict_porosity(fitted, X.to_numpy())
    shuffled = df[["porosity", "coarse", "run_id", "fine", "location"]].iloc[:5]
    assert np.array_equal(predict_porosity(fitted, shuffled), ref)
    assert np.array_equal(predict_porosity(fitted, {k: X[k].to_numpy() for k in FEATS}), ref)
    assert predict_porosity(fitted, X.to_numpy()[0]) == pytest.approx(ref[0], abs=0)


@pytest.mark.parametrize(
    "X, match",
    [
        (np.zeros((2, 4)), "4 columns but the model takes 3"),
        (np.zeros((2, 2, 3)), "must be"),
        (np.array([0.01, 0.3]), "single input row must have 3"),
        (np.array([[0.01, 0.3, 0.6]]), "sum to 0.9"),
        (np.array([[0.01, -0.1, 1.1]]), "negative fraction"),
        (np.array([[np.nan, 0.3, 0.7]]), "non-finite"),
        (np.empty((0, 3)), "no rows"),
    ],
)
def test_clear_errors(fitted, X, match):
    with pytest.raises(InputError, match=match):
        predict_porosity(fitted, X)


def test_missing_dataframe_column(fitted, toy):
    df, _ = toy
    with pytest.raises(InputError, match="lacks the model's input column"):
        predict_porosity(fitted, df[["location", "fine"]])


def test_fraction_tolerance_is_accepted(fitted):
    predict_porosity(fitted, np.array([[0.01, 0.3, 0.7 + 5e-4]]))


def test_out_of_training_range_warns(fitted):
    with pytest.warns(OutOfTrainingRangeWarning, match="outside the training range") as rec:
        predict_porosity(fitted, np.array([[0.5, 0.99, 0.01]]))  # location 0.5 m, never trained on
    # the inputs out of range with what was asked and what was trained on, 4 digits (not every
    # input's 17-digit training extremes)
    (msg,) = [str(w.message) for w in rec if issubclass(w.category, OutOfTrainingRangeWarning)]
    lo, hi = fitted.train_min_[0], fitted.train_max_[0]
    assert f"location 0.5..0.5 (trained on {lo:.4g}..{hi:.4g})" in msg, msg
    assert not re.search(r"\d\.\d{6,}", msg), msg
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mid = (fitted.train_min_ + fitted.train_max_) / 2
        predict_porosity(fitted, np.array([[mid[0], 0.3, 0.7]]))


def test_output_is_clipped_to_unit_interval(fitted):
    doc = fitted.to_dict()
    for m in doc["members"]:
        m["b2"] += 1e3  # push the linear output far above 1
    bad = PortableModel(doc)
    with pytest.warns(PhysicalBoundsWarning):
        p = bad.predict(np.array([[0.01, 0.3, 0.7]]))
    assert 0 < p[0] < 1
    d = bad.predict_details(np.array([[0.01, 0.3, 0.7]]), warn=False)
    assert d["clipped"][0] and 0 <= d["lower"][0] <= d["upper"][0] <= 1


def test_interval_is_calibrated_and_reported(fitted, toy):
    df, _ = toy
    te = df[df["split"] == "test"]
    p, lo, hi = fitted.predict_interval(te[FEATS])
    assert np.all(lo <= p) and np.all(p <= hi) and np.all(hi > lo)
    cov = coverage(te["porosity"], lo, hi)
    assert 0.5 <= cov <= 1.0
    assert fitted.interval_["n_calibration"] > 0 and fitted.interval_["multiplier"] > 0
    _, lo50, hi50 = fitted.predict_interval(te[FEATS], level=0.5)
    assert np.all(hi50 - lo50 < hi - lo)


def test_sklearn_conventions(fitted):
    from sklearn.base import clone

    c = clone(fitted)
    assert c.get_params() == fitted.get_params() and not hasattr(c, "members_")
    assert hasattr(fitted, "members_") and hasattr(fitted, "scaler_") and fitted.n_features_in_ == 3
    with pytest.raises(RuntimeError, match="not fitted"):
        c.predict(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="invalid parameter"):
        c.set_params(nonsense=1)
    assert "n_ensemble=3" in repr(fitted)


def test_seeded_and_reproducible(toy):
    df, _ = toy
    X, y = df[FEATS].iloc[:120], df["porosity"].iloc[:120]
    a = PorosityFNN(n_ensemble=2, max_iter=30, random_state=7).fit(X, y)
    b = PorosityFNN(n_ensemble=2, max_iter=30, random_state=7).fit(X, y)
    c = PorosityFNN(n_ensemble=2, max_iter=30, random_state=8).fit(X, y)
    assert a.to_dict()["members"] == b.to_dict()["members"]
    assert a.to_dict()["members"] != c.to_dict()["members"]


def test_cv_hidden_sizes_curve(toy):
    df, _ = toy
    curve = cv_hidden_sizes(
        df[FEATS], df["porosity"], sizes=(2, 6), n_splits=3, groups=df["run_id"], max_iter=40
    )
    assert [c["hidden"] for c in curve] == [2, 6]
    assert all(len(c["rmse_folds"]) == 3 and c["rmse_mean"] > 0 for c in curve)


def test_splits(toy):
    df, _ = toy
    tr, te = split_indices(df, "packing", seed=0)
    assert not set(df["run_id"].iloc[tr]) & set(df["run_id"].iloc[te])
    tr, te = split_indices(df, "paper")
    assert set(df["split"].iloc[te]) == {"test"} and len(tr) + len(te) == len(df)
    with pytest.raises(ValueError):
        split_indices(df, "nope")


@pytest.fixture(scope="module")
def toy_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("ds") / "toy2.parquet"
    write_toy_dataset(path, classification=2, n_runs=5, planes=40, seed=5)
    return path


def test_train_dataset_metadata_and_hash(toy_file, tmp_path):
    est, rep = train_dataset(toy_file, n_ensemble=2, max_iter=60, n_iter_no_change=10)
    assert rep["sha256"] == file_sha256(toy_file)
    assert {"test", "train", "packing_split_test"} <= set(rep)
    est.save(tmp_path / "m.json")
    doc = json.loads((tmp_path / "m.json").read_text())
    assert doc["dataset"]["sha256"] == rep["sha256"] and doc["split"] == "paper"
    assert doc["metrics"]["test"]["n"] == rep["n_test"] and doc["input_schema"]["class_edges_mm"] == [2.0]


def test_cli_train_evaluate_predict(toy_file, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app  # every command reports through the CLI's one error path

    run = CliRunner().invoke
    model = tmp_path / "model.json"
    r = run(app, ["train", str(toy_file), "-o", str(model), "--ensemble", "2", "--max-iter", "60"])
    assert r.exit_code == 0, r.output
    assert "RMSE" in r.output and "MAE" in r.output and model.exists()
    r = run(app, ["evaluate", str(model), str(toy_file)])
    assert r.exit_code == 0 and "R" in r.output, r.output
    r = run(app, ["predict", "--model", str(model), "--fractions", "0.3,0.7", "--location", "0.01"])
    assert r.exit_code == 0 and "porosity" in r.output, r.output
    # no --location: the middle of the training range, the default of porosity, model-input and the export
    r = run(app, ["predict", "--model", str(model), "--fractions", "0.3,0.7"])
    assert r.exit_code == 0 and "middle of the model's training range" in r.output, r.output
    m = load_model(model)
    i = m.features.index("location")
    mid = 0.5 * (m.train_min[i] + m.train_max[i])
    expect = m.predict_details({"location": [mid], "fine": [0.3], "coarse": [0.7]}, warn=False)
    assert f"porosity {expect['porosity'][0]:.4f}" in r.output
    assert "fine (d < 2 mm) = 0.3, coarse (d >= 2 mm) = 0.7" in r.output
    r = run(app, ["predict", "--model", str(model), "--fractions", "0.3,0.6", "--location", "0.01"])
    assert r.exit_code == 2 and "sum to" in r.output
    r = run(app, ["predict", "--model", str(model), "--fractions", "0.3", "--location", "0.01"])
    assert r.exit_code == 2 and "takes 2 fractions" in r.output and "coarse (d >= 2 mm)" in r.output


def test_load_rejects_other_files(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a gravelbed surrogate"):
        load_model(p)
    p.write_text("not json")
    with pytest.raises(ValueError, match="not a JSON model"):
        load_model(p)


def test_onnx_export(fitted, tmp_path):
    pytest.importorskip("skl2onnx")
    ort = pytest.importorskip("onnxruntime")
    path = tmp_path / "m.onnx"
    export_onnx(fitted, path)
    sess = ort.InferenceSession(str(path))
    X = np.array([[0.01, 0.3, 0.7]])
    out = sess.run(None, {"X": X})[0].ravel()
    assert out[0] == pytest.approx(fitted.predict(X)[0], abs=1e-9)


def test_predict_porosity_defaults_a_missing_location_to_mid_training_range(fitted, toy):
    """The Python API takes the same default as predict, porosity, model-input and the export."""
    df, _ = toy
    X = df[FEATS].iloc[:3]
    m = fitted.portable()
    i = m.features.index("location")
    mid = 0.5 * (m.train_min[i] + m.train_max[i])
    fr = {"fine": X["fine"].to_numpy(), "coarse": X["coarse"].to_numpy()}
    ref = predict_porosity(fitted, {**fr, "location": np.full(3, mid)})
    assert np.array_equal(predict_porosity(fitted, fr), ref)
    other = predict_porosity(fitted, {**fr, "location": np.full(3, 0.01)})
    assert np.array_equal(predict_porosity(fitted, fr, location=0.01), other)
    with pytest.raises(InputError, match="location is for a mapping"):
        predict_porosity(fitted, X.to_numpy(), location=0.01)


@pytest.mark.parametrize("split, scope", [("paper", IN_PACKING), ("packing", HELD_OUT_PACKINGS)])
def test_model_file_says_the_scope_of_its_scores(toy_file, tmp_path, split, scope):
    est, _ = train_dataset(toy_file, n_ensemble=2, split=split, max_iter=60, n_iter_no_change=10)
    est.save(tmp_path / "m.json")
    doc = json.loads((tmp_path / "m.json").read_text())
    assert doc["scope"] == scope == doc["metrics"]["test"]["scope"]
    assert model_scope(load_model(tmp_path / "m.json")) == scope


def test_cli_prints_the_paper_split_scores_and_interval_as_in_packing(toy_file, tmp_path):
    from typer.testing import CliRunner

    from gravelbed.cli import app

    def run(app, args):  # wide enough that no column header wraps
        return CliRunner().invoke(app, args, env={"COLUMNS": "200"})

    model = tmp_path / "model.json"
    r = run(app, ["train", str(toy_file), "-o", str(model), "--ensemble", "2", "--max-iter", "60"])
    assert r.exit_code == 0 and "test (paper split, in-packing)" in r.output, r.output
    r = run(app, ["evaluate", str(model), str(toy_file)])
    assert r.exit_code == 0 and "test rows, in-packing" in r.output, r.output
    r = run(app, ["predict", "--model", str(model), "--fractions", "0.3,0.7"])
    assert r.exit_code == 0 and "% in-packing interval" in r.output, r.output
