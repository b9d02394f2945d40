"""Benchmark of the porosity surrogate: prediction throughput and training time.

    nice -n 5 python benchmarks/bench_surrogate.py --skip-training      # throughput only
    nice -n 5 python benchmarks/bench_surrogate.py --only-shipped --repeat 3   # the shipped model only (2.)
    python benchmarks/bench_surrogate.py                         # toy datasets shaped like the paper's
    python benchmarks/bench_surrogate.py --datasets data/dataset-*.parquet   # the real Dataset-1..8
    python benchmarks/bench_surrogate.py --json results.json --rows 2000000

1. Batch throughput (float64 rows/s) in one run, on the same rows, of: the numpy reference
   evaluator (``evaluator="numpy"``, one thread), the Rust evaluator of ``gravelbed._dem``
   (crates/surrogate) on one thread and on all cores, both with and without the input checks,
   and scikit-learn's own ``predict`` (StandardScaler + MLPRegressor, averaged over members);
   with the ratios Rust / numpy and Rust / scikit-learn. Networks: the paper's single network
   (3 or 10 inputs, 8 hidden units), the K = 5 ensemble of it, and a "v2-like" ensemble
   (12 inputs, 16 hidden units, K = 5). Each figure is the best of ``--repeat`` runs, as a
   wall-clock rate and as a rate per CPU-second of this process (all its threads): on a shared,
   loaded machine the CPU-time rate is the fairer one; the load average is printed.
2. The shipped sample-level model (v2, ``--shipped``, on by default): end to end ``predict`` on rows
   resampled from its training inputs and on mixtures of two training GSDs, for numpy and Rust in the
   same run: the network alone (``validate=False, warn=False``), + the input checks (``validate=True,
   warn=False``), + the range and applicability-domain checks (``predict(X)``); rows/s wall-clock and
   per CPU-second, with the load average; and the pruning of the Rust domain search (subspace bounds
   and exact distances per row against brute force's one distance per training row).
3. Time to train all eight datasets (paper: about 4 h each), with the paper's single network and
   with the K = 5 ensemble used by ``gravelbed train``. Without ``--datasets`` the datasets are
   toy tables with the paper's sizes (500 z-planes, 800 x-planes; classifications 1 and 2).
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import tempfile
import time
import warnings

import numpy as np

from gravelbed.learn.estimator import PorosityFNN
from gravelbed.learn.portable import OutOfTrainingRangeWarning, load_shipped_model
from gravelbed.learn.toy import toy_dataset, toy_porosity, write_toy_dataset
from gravelbed.learn.training import train_dataset


def _both(fn, repeat: int) -> tuple[float, float]:
    """(best wall-clock seconds, best CPU seconds of this process, all threads) over ``repeat``
    calls; both clocks are read around the same calls."""
    wall = cpu = float("inf")
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def _rows_like(X: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """n rows resampled from the training rows (so they lie inside the training range)."""
    rs = np.random.RandomState(seed)
    return np.ascontiguousarray(X[rs.randint(0, X.shape[0], n)])


def _v2_like_table(n: int = 600, seed: int = 5):
    """A training table with 12 inputs (location + 11 class fractions summing to 1) and the toy
    porosity of the fine share (classes 1-5): only the network's shape matters here."""
    import pandas as pd

    rs = np.random.RandomState(seed)
    F = rs.dirichlet(np.ones(11), n)
    loc = rs.uniform(0.0, 0.05, n)
    por = toy_porosity(F[:, :5].sum(axis=1), loc) + 0.002 * rs.randn(n)
    feats = ["location"] + [f"f{i}" for i in range(1, 12)]
    df = pd.DataFrame(np.column_stack([loc, F]), columns=feats)
    df["porosity"] = por
    return df, feats


def _networks():
    """(name, training table, features, hidden, K) of the benchmarked networks."""
    out = []
    for classification in (2, 1):
        df, _ = toy_dataset(classification, n_runs=8, planes=60, seed=1)
        feats = (
            ["location", "fine", "coarse"]
            if classification == 2
            else ["location"] + [f"f{i}" for i in range(1, 10)]
        )
        for K in (1, 5):
            out.append((f"paper, class. {classification}", df, feats, 8, K))
    df, feats = _v2_like_table()
    out.append(("v2-like", df, feats, 16, 5))
    return out


def bench_throughput(rows: int, repeat: int) -> list[dict]:
    out = []
    for name, df, feats, hidden, K in _networks():
        X = _rows_like(df[feats].to_numpy(), rows)
        # no calibration hold-out: every resampled row then lies inside the training range
        est = PorosityFNN(hidden=hidden, n_ensemble=K, max_iter=200, calibration_fraction=0.0).fit(
            df[feats], df["porosity"]
        )
        m = est.portable()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutOfTrainingRangeWarning)

            def run(evaluator, threads, validate, m=m, X=X):
                def call():
                    m.evaluator, m.threads = evaluator, threads
                    return m.predict(X, validate=validate, warn=validate)

                return call

            def sk(est=est, X=X):
                Z = est.scaler_.transform(X)
                return np.mean([net.predict(Z) for net in est.members_], axis=0) * est.y_scale_ + est.y_mean_

            t = {
                "numpy": _both(run("numpy", 1, False), repeat),
                "numpy_checked": _both(run("numpy", 1, True), repeat),
                "rust_1thread": _both(run("rust", 1, False), repeat),
                "rust": _both(run("rust", None, False), repeat),
                "rust_checked": _both(run("rust", None, True), repeat),
                "sklearn": _both(sk, max(1, repeat // 2)),
            }
            m.evaluator, m.threads = "rust", None
            diff = float(np.max(np.abs(m.predict(X, validate=False) - sk())))
        r = {"network": name, "inputs": len(feats), "hidden": hidden, "ensemble": K, "rows": rows}
        for k, (w, c) in t.items():
            r[f"{k}_per_s"] = rows / w
            r[f"{k}_per_cpu_s"] = rows / c
        for k in ("numpy", "sklearn"):
            r[f"rust_vs_{k}_wall"] = t[k][0] / t["rust"][0]
            r[f"rust_vs_{k}_cpu"] = t[k][1] / t["rust"][1]
        r["max_abs_diff_rust_vs_sklearn"] = diff
        out.append(r)
    return out


def _mixtures(X: np.ndarray, n: int, seed: int = 1) -> np.ndarray:
    """n convex mixtures of two training rows (valid GSDs between the training ones; most lie inside
    the domain, at a nonzero distance), the protocol drawn anew."""
    rs = np.random.RandomState(seed)
    a, b = X[rs.randint(0, len(X), n)], X[rs.randint(0, len(X), n)]
    lam = rs.uniform(0.0, 1.0, (n, 1))
    q = lam * a + (1.0 - lam) * b
    q[:, -1] = rs.randint(0, 2, n)
    return np.ascontiguousarray(q)


def bench_shipped(rows: int, repeat: int) -> list[dict]:
    """End-to-end prediction of the shipped model (see the module documentation, 2.)."""
    m = load_shipped_model()
    D = m.domain
    X = D.points * D.scale + D.mean
    # the round trip through the standardised points leaves ~1e-19 below an empty class: clip, as the
    # training rows were (the input check refuses a negative fraction)
    frac = [i for i, f in enumerate(m.features) if f.startswith("frac_psi")]
    X[:, frac] = np.maximum(X[:, frac], 0.0)
    out = []
    for name, M in (("training rows", _rows_like(X, rows)), ("mixtures", _mixtures(X, rows))):
        r: dict = {"rows": name, "n": rows}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for ev in ("numpy", "rust"):
                for stage, (validate, warn) in (
                    ("network", (False, False)),
                    ("checks", (True, False)),
                    ("domain", (True, True)),
                ):
                    m.evaluator, m.threads = ev, (1 if ev == "numpy" else None)
                    n = rows if ev == "rust" or stage != "domain" else max(rows // 20, 1)
                    Mn = M[:n]
                    w, c = _both(
                        lambda Mn=Mn, v=validate, wn=warn: m.predict(Mn, validate=v, warn=wn), repeat
                    )
                    r[f"{ev}_{stage}_per_s"] = n / w
                    r[f"{ev}_{stage}_per_cpu_s"] = n / c
            m.evaluator = m.threads = None
            ref = D.check(M[: rows // 20], evaluator="numpy")["distance"]
            got = D.check(M[: rows // 20], evaluator="rust")["distance"]
        r["max_rel_diff_distance"] = float(np.max(np.abs(got - ref) / np.maximum(ref, 1.0)))
        _, st = D._index.search_stats(M[: min(rows, 200_000)])
        r["bounds_per_row"] = st["bounds"] / st["rows"]
        r["exact_per_row"] = st["exact"] / st["rows"]
        r["leaves_visited_per_row"] = st["leaves_visited"] / st["rows"]
        r["training_rows"], r["subspace_dims"], r["leaves"] = D._index.points, D._index.dims, D._index.leaves
        out.append(r)
    return out


def bench_training(paths: list[str] | None, ensembles=(1, 5)) -> list[dict]:
    tmp = None
    if not paths:
        tmp = tempfile.mkdtemp(prefix="gravelbed-bench-")
        paths = []
        for n in range(1, 9):
            classification = 1 if n % 2 else 2
            planes = 500 if n <= 4 else 800
            p = os.path.join(tmp, f"toy-dataset-{n}.parquet")
            write_toy_dataset(p, classification=classification, n_runs=1, planes=planes, seed=n, depth=0.15)
            paths.append(p)
    out = []
    for K in ensembles:
        total = cpu = 0.0
        per = []
        for p in paths:
            t0, c0 = time.perf_counter(), time.process_time()
            est, rep = train_dataset(p, n_ensemble=K, honest=False)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            total += dt
            cpu += dc
            per.append(
                {
                    "dataset": os.path.basename(p),
                    "seconds": dt,
                    "cpu_seconds": dc,
                    "n_train": rep["n_train"],
                    "test_RMSE": rep["test"]["RMSE"],
                    "test_R": rep["test"]["R"],
                    "epochs": est.n_iter_,
                }
            )
        out.append(
            {
                "ensemble": K,
                "total_seconds": total,
                "total_cpu_seconds": cpu,
                "datasets": per,
                "toy": tmp is not None,
            }
        )
    return out


def _kernel() -> str:
    """The Rust evaluator's instruction set here, or why there is none."""
    try:
        from gravelbed import _dem

        return _dem.folded_forward_kernel()
    except (ImportError, AttributeError):
        return "none (gravelbed._dem lacks folded_forward)"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--datasets", nargs="*", help="dataset Parquet files (globs allowed)")
    ap.add_argument("--skip-training", action="store_true")
    ap.add_argument(
        "--only-shipped",
        action="store_true",
        help="only the shipped-model benchmark (2.); implies --skip-training",
    )
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)
    if a.only_shipped:
        a.skip_training = True
    paths = sorted({p for g in (a.datasets or []) for p in glob.glob(g)}) or None
    load0 = os.getloadavg()
    res = {
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor(),
            "cpu_count": os.cpu_count(),
            "numpy": np.__version__,
            "rust_kernel": _kernel(),
            "nice": os.nice(0),
        },  # fmt: skip
        "throughput": [] if a.only_shipped else bench_throughput(a.rows, a.repeat),
        "shipped": bench_shipped(a.rows, a.repeat),
    }
    load1 = os.getloadavg()
    res["machine"]["load_average_before_after"] = [load0, load1]
    la = " ".join(f"{v:.1f}" for v in load0), " ".join(f"{v:.1f}" for v in load1)
    print(
        f"{a.rows:.0e} rows, best of {a.repeat}; load average (1, 5, 15 min) {la[0]} before, {la[1]} after, "
        f"on {os.cpu_count()} cores; Rust kernel {res['machine']['rust_kernel']}, nice {os.nice(0)}"
    )
    print("rows/s wall-clock (per CPU-second of the process)")
    cols = ("numpy", "numpy_checked", "rust_1thread", "rust", "rust_checked", "sklearn")
    head = ("numpy", "numpy+checks", "Rust 1 thread", "Rust all cores", "Rust+checks", "sklearn")
    print(
        f"{'network':<16} {'in':>2} {'h':>2} {'K':>1} "
        + " ".join(f"{h:>20}" for h in head)
        + "  Rust/numpy  Rust/sklearn"
    )
    for r in res["throughput"]:
        cells = " ".join(f"{r[f'{k}_per_s']:>9.2e} ({r[f'{k}_per_cpu_s']:.2e})" for k in cols)
        print(
            f"{r['network']:<16} {r['inputs']:>2} {r['hidden']:>2} {r['ensemble']:>1} {cells}"
            f"  {r['rust_vs_numpy_wall']:4.1f} ({r['rust_vs_numpy_cpu']:.1f})"
            f"  {r['rust_vs_sklearn_wall']:5.1f} ({r['rust_vs_sklearn_cpu']:.1f})"
        )
    if res["throughput"]:
        worst = max(r["max_abs_diff_rust_vs_sklearn"] for r in res["throughput"])
        print(f"max |Rust - scikit-learn| over all rows and networks: {worst:.1e}")
    print("shipped model v2, predict() rows/s wall-clock (per CPU-second); numpy one thread, Rust all cores;")
    print("numpy + domain timed on 1/20 of the rows")
    stages = ("network", "checks", "domain")
    print(f"{'rows':<14} " + " ".join(f"{e + ' ' + s_:>22}" for e in ("numpy", "Rust") for s_ in stages))
    for r in res["shipped"]:
        cells = " ".join(
            f"{r[f'{e}_{s_}_per_s']:>10.3g} ({r[f'{e}_{s_}_per_cpu_s']:.3g})"
            for e in ("numpy", "rust")
            for s_ in stages
        )
        print(f"{r['rows']:<14} {cells}")
        print(
            f"{'':<14} domain search: {r['bounds_per_row']:.1f} subspace bounds ({r['subspace_dims']} dims) "
            f"+ {r['exact_per_row']:.2f} exact distances per row ({r['leaves_visited_per_row']:.1f} of "
            f"{r['leaves']} leaves) vs {r['training_rows']} for brute force; max rel. diff of the distance "
            f"Rust vs numpy {r['max_rel_diff_distance']:.1e}"
        )
    if not a.skip_training:
        res["training"] = bench_training(paths)
        for t in res["training"]:
            kind = "toy datasets (paper sizes)" if t["toy"] else "datasets"
            print(
                f"train all 8 {kind}, K = {t['ensemble']}: {t['total_seconds']:.1f} s wall, "
                f"{t['total_cpu_seconds']:.1f} s CPU (paper: ~4 h per dataset)"
            )
            for d in t["datasets"]:
                print(
                    f"   {d['dataset']:<24} {d['seconds']:6.2f} s ({d['cpu_seconds']:.2f} CPU)  "
                    f"n_train {d['n_train']:4d}  test RMSE {d['test_RMSE']:.4f}  R {d['test_R']:.3f}"
                )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
    return res


if __name__ == "__main__":
    main()
