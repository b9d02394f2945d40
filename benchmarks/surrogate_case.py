"""Write the shipped sample-level surrogate as raw float64 files for the Rust stage benchmark.

    python benchmarks/surrogate_case.py DIR
    cargo run --release -p gravelbed-surrogate --example stages -- DIR [rows] [stage]

crates/surrogate has no JSON reader (it takes the folded weights from Python), so this writes what
``PortableModel`` hands to ``gravelbed._dem``: the folded network (A, c, the ensemble-mean B and d, and the
block-diagonal members' B and d), the applicability domain (standardised training points, mean, scale,
range bounds, threshold), the bounds of the training-range test (tolerance included), the input-check
arguments (fraction columns, tolerance) and the raw training rows (the domain's points in input units,
fractions clipped at 0 as the benchmark does), each as little-endian float64 ``NAME.f64`` plus ``meta.txt``
with the shapes."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gravelbed.learn.portable import load_shipped_model


def main(out: str) -> None:
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    m = load_shipped_model()
    D = m.domain
    X = D.points * D.scale + D.mean
    frac = m._fraction_idx
    X[:, frac] = np.maximum(X[:, frac], 0.0)
    arrays = {
        "A": m._A,
        "c": m._c,
        "B_mean": m._Bmean,
        "d_mean": m._dmean,
        "B_members": m._B,
        "d_members": m._d,
        "points": D.points,
        "mean": D.mean,
        "scale": D.scale,
        "lo": D.lo,
        "hi": D.hi,
        "train_x": X,
        # the training-range bounds of predict's range test (tolerance included, as PortableModel)
        "range_lo": m.train_min - m._range_tol(),
        "range_hi": m.train_max + m._range_tol(),
    }
    for name, a in arrays.items():
        np.ascontiguousarray(a, dtype="<f8").tofile(d / f"{name}.f64")
    p, h = m._A.shape
    meta = {
        "inputs": p,
        "hidden": h,
        "members": m._B.shape[1],
        "points": D.points.shape[0],
        "threshold": repr(float(D.threshold)),
        "tol": repr(float(m.fraction_sum_tolerance)),
        "fraction_idx": ",".join(map(str, frac)),
    }
    (d / "meta.txt").write_text("".join(f"{k} {v}\n" for k, v in meta.items()))


if __name__ == "__main__":
    main(sys.argv[1])
