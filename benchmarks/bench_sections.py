"""Benchmark: cross-section profiles, 500 planes through 3e5 spheres (gravelbed.analysis.sections.profile).

    python benchmarks/bench_sections.py [--n 300000] [--planes 500] [--repeat 3]

Grains: the paper's bridging mixture scaled to n grains (Case-3: gravel D_m = 7.1 mm, sigma_g 1.375, fines
d_m = 0.353 mm, clipped to 0.1-2 mm; 1878 gravel : 120000 fines), centres uniform in the paper's box
0.15 x 0.15 x 0.1 m. Positions overlap (this is a timing of the geometry, not a packing); the cost depends
only on how many (sphere, plane) cuts there are. A second case puts 3e5 equal 3 mm spheres in the same box
(about 15 cuts per sphere). Each case is timed for z- and x-planes with both classifications, against a
naive loop that visits every sphere for every plane (vectorised over the spheres with numpy), and the
results are checked equal.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from gravelbed.analysis import sections as se
from gravelbed.analysis import synthetic as sy
from gravelbed.grains.classes import PAPER_CLASS_EDGES_MM
from gravelbed.snapshot import Container

EDGES = np.array(PAPER_CLASS_EDGES_MM)


def bed(n: int, kind: str, seed: int = 0):
    rng = np.random.default_rng(seed)
    lo, hi = np.array([0, 0, 0.0]), np.array([0.15, 0.15, 0.1])
    if kind == "bridging":
        n_g = max(1, round(n * 1878 / (1878 + 120000)))
        dg = sy.lognormal_diameters(n_g, 0.0071, 1.375, rng)
        df = sy.lognormal_diameters(n - n_g, 0.000353, 1.933, rng, d_min=1e-4, d_max=2e-3)
        d = np.concatenate([dg, df])
    else:
        d = np.full(n, 0.003)
    r = d / 2
    pos = lo + r[:, None] + (hi - lo - 2 * r[:, None]) * rng.random((n, 3))
    return sy.make_snapshot(pos, r, Container(kind="box", lo=tuple(lo), hi=tuple(hi)))


def naive(snap, axis: str, planes: np.ndarray, surface: float):
    """Every plane visits every sphere: A_s and per-class areas by sphere diameter (no clipping at walls or
    surface, so it does less than profile() for x-planes)."""
    ax = {"x": 0, "z": 2}[axis]
    s, r = snap.positions[:, ax], snap.radii
    cls = np.searchsorted(EDGES, 2e3 * r, side="right")
    As = np.zeros(len(planes))
    ca = np.zeros((len(planes), len(EDGES) + 1))
    for k, p in enumerate(planes):
        u = p - s
        m = (u >= -r) & (u < r)
        a = math.pi * (r[m] ** 2 - u[m] ** 2)
        As[k] = a.sum()
        ca[k] = np.bincount(cls[m], weights=a, minlength=len(EDGES) + 1)
    return As, ca


def timeit(fn, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=300_000)
    ap.add_argument("--planes", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{args.planes} planes x {args.n} spheres, best of {args.repeat}")
    head = ("case", "axis", "cuts", "profile s", "+auto surf", "naive s", "ratio")
    print("{:<10} {:<4} {:>10} {:>10} {:>10} {:>9} {:>7}".format(*head))
    for kind in ("bridging", "mono3mm"):
        snap = bed(args.n, kind)
        zs = float((snap.positions[:, 2] + snap.radii).max())
        for axis in ("z", "x"):

            def run(snap=snap, axis=axis, zs=zs):
                return se.profile(snap, axis, planes=args.planes, classify_by="both", surface=zs)

            t_fast, prof = timeit(run, args.repeat)
            t_auto, _ = timeit(lambda snap=snap, axis=axis: se.profile(snap, axis, planes=args.planes), 1)
            planes = prof["location"].to_numpy()
            t_naive, (As, ca) = timeit(lambda s=snap, a=axis, p=planes, z=zs: naive(s, a, p, z), 1)
            cuts = int(prof["n_cut"].sum())
            if axis == "z":  # no grain crosses the walls: the naive sums must agree
                assert np.allclose(As, prof["A_s"].to_numpy(), rtol=1e-9, atol=0)
                f = prof[[f"f{j}_sphere" for j in range(1, len(EDGES) + 2)]].to_numpy()
                ok = As > 0
                assert np.allclose(ca[ok] / As[ok, None], f[ok], atol=1e-9)
            print(
                f"{kind:<10} {axis:<4} {cuts:>10d} {t_fast:>10.3f} {t_auto:>10.3f} {t_naive:>9.3f} "
                f"{t_naive / t_fast:>6.1f}x"
            )


if __name__ == "__main__":
    main()
