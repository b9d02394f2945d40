"""Synthetic packings for testing the cross-section analysis (numpy only, no DEM).

* :func:`lattice_packing` - simple cubic, body-centred cubic and face-centred cubic lattices of touching
  spheres in a box of whole lattice cells, with the periodic images that poke into the box, so that every
  plane and slab has the infinite-lattice value (solid fractions pi/6, pi*sqrt(3)/8, pi/(3*sqrt(2))).
* :func:`random_packing` - random sequential addition (RSA) of polydisperse spheres in a box, largest
  first, without overlaps (with each other or with the walls). RSA is not a mechanically stable packing
  (solid fraction about 0.3 for sizes within a factor of ~2), but its geometry is exact and known, which is
  what the tests need.
* :func:`layered_bed` - a gravel RSA skeleton with fines added by RSA at a depth-dependent rate:
  ``"bridging"`` (fines concentrated in a top layer, like the paper's Case-3) or ``"percolation"`` (fines
  filling the bed from the floor up, Case-4). Useful for building datasets before real DEM packings exist;
  porosities are not physical.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..snapshot import Container, Snapshot

__all__ = [
    "LATTICE_SOLID_FRACTION",
    "make_snapshot",
    "lattice_packing",
    "lognormal_diameters",
    "random_packing",
    "binary_packing",
    "layered_bed",
]

#: solid fraction of the infinite lattices of touching spheres
LATTICE_SOLID_FRACTION = {
    "sc": math.pi / 6,
    "bcc": math.pi * math.sqrt(3) / 8,
    "fcc": math.pi / (3 * math.sqrt(2)),
}
_BASIS = {
    "sc": np.array([[0.0, 0.0, 0.0]]),
    "bcc": np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.5]]),
    "fcc": np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]]),
}
#: lattice constant / sphere diameter for touching spheres
_A_OVER_D = {"sc": 1.0, "bcc": 2.0 / math.sqrt(3), "fcc": math.sqrt(2)}
DENSITY = 2350.0  # kg/m3, the paper's Table 1


def make_snapshot(
    positions,
    radii,
    container: Container,
    types=None,
    density: float = DENSITY,
    provenance: dict | None = None,
) -> Snapshot:
    """A Snapshot at rest from positions (n, 3) and radii (n,) (m)."""
    pos = np.ascontiguousarray(positions, dtype=float).reshape(-1, 3)
    rad = np.ascontiguousarray(radii, dtype=float).reshape(-1)
    n = len(rad)
    return Snapshot(
        ids=np.arange(1, n + 1, dtype=np.uint64),
        types=np.zeros(n, dtype=np.uint32) if types is None else np.asarray(types, dtype=np.uint32),
        positions=pos,
        velocities=np.zeros((n, 3)),
        angular_velocities=np.zeros((n, 3)),
        radii=rad,
        masses=density * 4.0 / 3.0 * math.pi * rad**3,
        container=container,
        time=0.0,
        provenance=dict(provenance or {}),
    )


def lattice_constant(kind: str, diameter: float) -> float:
    return _A_OVER_D[kind] * diameter


def lattice_packing(
    kind: str = "sc",
    cells: int | Sequence[int] = 4,
    diameter: float = 0.01,
    shift: float | Sequence[float] | None = None,
    images: bool = True,
    periodic: Sequence[str] = (),
) -> Snapshot:
    """Lattice of touching spheres in the box [0, n_x a] x [0, n_y a] x [0, n_z a].

    Sites are (i + b + shift) a for the basis b of ``kind`` ("sc", "bcc", "fcc"); default shift 0.5 for SC
    (spheres exactly fill the box) and 0.25 for BCC/FCC. With ``images`` every site whose sphere intersects
    the box (also from outside) is included, so the part of the lattice inside the box is exactly periodic.
    The lattice layers normal to z lie at z = (k + shift) a (and (k + shift + 1/2) a for BCC and FCC).
    ``periodic`` (any of "x", "y"): the box is periodic along those axes; there the lattice has exactly the
    sites of its n cells, wrapped into [0, n a) (no images: a sphere poking through a face is the same
    sphere that re-enters through the opposite one), so a shift of 0 puts spheres across the seam.
    """
    kind = kind.lower()
    if kind not in _BASIS:
        raise ValueError(f"kind: {kind!r} is not allowed (allowed: 'sc', 'bcc', 'fcc')")
    n = np.broadcast_to(np.asarray(cells, dtype=int), (3,))
    if (n < 1).any():
        raise ValueError(f"cells: {cells!r} must be >= 1")
    a = lattice_constant(kind, diameter)
    r = diameter / 2
    sh = np.broadcast_to(
        np.asarray(0.5 if kind == "sc" and shift is None else (0.25 if shift is None else shift)), (3,)
    )
    per = tuple(sorted(set(periodic)))
    if any(ax not in ("x", "y") for ax in per):
        raise ValueError(f"periodic: {periodic!r}: allowed axes are 'x' and 'y'")
    pmask = np.array(["x" in per, "y" in per, False])
    ext = 1 if images else 0
    grids = [np.arange(n[k]) if pmask[k] else np.arange(-ext - 1, n[k] + ext + 1) for k in range(3)]
    cell = np.stack(np.meshgrid(*grids, indexing="ij"), axis=-1).reshape(-1, 3).astype(float)
    pts = (cell[:, None, :] + _BASIS[kind][None, :, :] + sh[None, None, :]).reshape(-1, 3) * a
    hi = n * a
    pts[:, pmask] = np.mod(pts[:, pmask], hi[pmask])
    if images:
        # strict intersection of the sphere with the box (a periodic axis never takes a sphere out)
        dx = np.maximum(np.maximum(-pts, pts - hi), 0.0)
        dx[:, pmask] = 0.0
        keep = np.sqrt((dx * dx).sum(axis=1)) < r * (1 - 1e-12)
    else:
        inside = (pts - r >= -1e-12 * a) & (pts + r <= hi + 1e-12 * a)
        inside[:, pmask] = True
        keep = inside.all(axis=1)
    pts = pts[keep]
    container = Container(
        kind="box", lo=(0.0, 0.0, 0.0), hi=tuple(float(v) for v in hi), open_top=True, periodic=per
    )
    return make_snapshot(
        pts,
        np.full(len(pts), r),
        container,
        provenance={
            "scenario": {"synthetic": "lattice", "kind": kind, "cells": n.tolist(), "diameter": diameter},
            "seed": None,
            "engine": "synthetic",
        },
    )


def lognormal_diameters(n: int, d_mean: float, sigma_g: float, rng, d_min=None, d_max=None) -> np.ndarray:
    """n diameters with geometric mean ``d_mean`` and geometric standard deviation ``sigma_g`` (>= 1),
    clipped."""
    d = d_mean * np.exp(np.log(sigma_g) * rng.standard_normal(n))
    lo = d_mean / sigma_g**2 if d_min is None else d_min
    hi = d_mean * sigma_g**2 if d_max is None else d_max
    return np.clip(d, lo, hi)


class _Level:
    """Padded uniform grid of the spheres of one size band (cell size = the band's largest diameter)."""

    def __init__(self, lo, hi, cell):
        self.lo = np.asarray(lo, float)
        self.cell = float(cell)
        self.shape = np.maximum(np.ceil((np.asarray(hi, float) - self.lo) / self.cell).astype(int), 1)
        ncell = int(np.prod(self.shape))
        self.cap = 4
        self.occ = np.full((ncell, self.cap), -1, dtype=np.int64)
        self.cnt = np.zeros(ncell, dtype=np.int64)
        self.r_max = 0.0

    def _coords(self, p):
        return np.clip(((p - self.lo) // self.cell).astype(np.int64), 0, self.shape - 1)

    def _flat(self, c):
        return (c[..., 0] * self.shape[1] + c[..., 1]) * self.shape[2] + c[..., 2]

    def add(self, idx, p, r):
        c = int(self._flat(self._coords(p)))
        if self.cnt[c] == self.cap:
            occ = np.full((len(self.occ), 2 * self.cap), -1, dtype=np.int64)
            occ[:, : self.cap] = self.occ
            self.occ, self.cap = occ, 2 * self.cap
        self.occ[c, self.cnt[c]] = idx
        self.cnt[c] += 1
        self.r_max = max(self.r_max, r)

    def candidates(self, P, r):
        """Indices (m, k) of the spheres that may overlap spheres of radius r at P (m, 3); -1 = none."""
        reach = int(np.ceil((self.r_max + r) / self.cell))
        c = self._coords(P)
        off = np.arange(-reach, reach + 1)
        o = np.stack(np.meshgrid(off, off, off, indexing="ij"), axis=-1).reshape(-1, 3)
        nb = np.clip(c[:, None, :] + o[None, :, :], 0, self.shape - 1)
        return self.occ[self._flat(nb)].reshape(len(P), -1)


class _Grid:
    """Spheres inserted so far, in size bands of a factor 2 (multi-level grid: the cost of a query does not
    grow with the size ratio)."""

    def __init__(self, lo, hi, cell=None):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.levels: dict[int, _Level] = {}
        self.pos = np.full((1, 3), np.inf)  # row n is a sentinel far away
        self.rad = np.zeros(1)
        self._n = 0

    def _band(self, r):
        return int(np.floor(np.log2(r)))

    def add(self, p, r):
        if self._n + 1 >= len(self.rad):
            cap = 2 * len(self.rad) + 64
            pos = np.full((cap, 3), np.inf)
            rad = np.zeros(cap)
            pos[: self._n] = self.pos[: self._n]
            rad[: self._n] = self.rad[: self._n]
            self.pos, self.rad = pos, rad
        self.pos[self._n] = p
        self.rad[self._n] = r
        b = self._band(r)
        if b not in self.levels:
            self.levels[b] = _Level(self.lo, self.hi, 2.0 ** (b + 2))  # >= the band's largest diameter
        self.levels[b].add(self._n, p, r)
        self._n += 1

    def free(self, P, r):
        """Bool (m,): the spheres of radius r at P overlap nothing inserted."""
        ok = np.ones(len(P), dtype=bool)
        sentinel = len(self.rad) - 1
        for lev in self.levels.values():
            idx = lev.candidates(P, r)
            idx = np.where(idx < 0, sentinel, idx)
            d2 = ((self.pos[idx] - P[:, None, :]) ** 2).sum(axis=2)
            ok &= (d2 >= (self.rad[idx] + r) ** 2).all(axis=1)
        return ok

    @property
    def n(self):
        return self._n


def _rsa(
    grid: _Grid,
    radii: np.ndarray,
    lo,
    hi,
    rng,
    max_attempts: int,
    z_sampler: Callable[[int, float], np.ndarray] | None = None,
    stop_after: int = 25,
) -> np.ndarray:
    """Insert spheres of ``radii`` (in order) without overlap; returns a bool mask of the inserted ones.

    Candidates are tested in batches (4, 8, ... 256 at once); the first free one in a batch is taken. After
    ``stop_after`` spheres in a row found no place the region is taken as jammed and the rest are skipped.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    ok = np.zeros(len(radii), dtype=bool)
    batch = 4
    fails = 0
    for n, r in enumerate(radii):
        if fails >= stop_after:
            break
        a, b = lo + r, hi - r
        if (b < a).any():
            continue
        tries = 0
        m = batch
        while tries < max_attempts:
            m = min(m, max_attempts - tries)
            cand = a + (b - a) * rng.random((m, 3))
            if z_sampler is not None:
                cand[:, 2] = np.clip(z_sampler(m, r), a[2], b[2])
            free = grid.free(cand, r)
            tries += m
            if free.any():
                grid.add(cand[int(np.argmax(free))], r)
                ok[n] = True
                break
            m = min(2 * m, 256)
        batch = max(4, min(256, m // 2)) if ok[n] else batch
        fails = 0 if ok[n] else fails + 1
    return ok


def random_packing(
    diameters: Sequence[float] | np.ndarray,
    box: tuple[Sequence[float], Sequence[float]] = ((0, 0, 0), (0.05, 0.05, 0.05)),
    seed: int = 0,
    max_attempts: int = 2000,
    types=None,
) -> Snapshot:
    """Random sequential addition of spheres of the given diameters (m) in a box, largest first, no overlaps.

    Spheres that find no free place within ``max_attempts`` tries are left out
    (``provenance['n_requested']``).
    """
    lo, hi = (np.asarray(v, float) for v in box)
    d = np.asarray(diameters, dtype=float).reshape(-1)
    if d.size == 0 or (d <= 0).any():
        raise ValueError("diameters: need at least one diameter, all > 0 m")
    order = np.argsort(-d, kind="stable")
    rng = np.random.default_rng(seed)
    grid = _Grid(lo, hi)
    ok = _rsa(grid, d[order] / 2, lo, hi, rng, max_attempts)
    t = np.zeros(len(d), dtype=np.uint32) if types is None else np.asarray(types, dtype=np.uint32)
    container = Container(kind="box", lo=tuple(lo.tolist()), hi=tuple(hi.tolist()), open_top=True)
    return make_snapshot(
        grid.pos[: grid.n],
        grid.rad[: grid.n],
        container,
        types=t[order][ok],
        provenance={
            "scenario": {"synthetic": "rsa", "box": [lo.tolist(), hi.tolist()]},
            "seed": seed,
            "engine": "synthetic",
            "n_requested": int(len(d)),
        },
    )


def binary_packing(
    coarse_d: float = 0.008,
    fine_d: float = 0.001,
    n_coarse: int = 60,
    n_fine: int = 1500,
    box: tuple[Sequence[float], Sequence[float]] = ((0, 0, 0), (0.04, 0.04, 0.04)),
    seed: int = 0,
) -> Snapshot:
    """RSA packing of two sizes (types 0 = coarse, 1 = fine)."""
    d = np.concatenate([np.full(n_coarse, coarse_d), np.full(n_fine, fine_d)])
    t = np.concatenate([np.zeros(n_coarse), np.ones(n_fine)])
    snap = random_packing(d, box, seed=seed, types=t)
    snap.provenance["scenario"].update({"synthetic": "binary", "coarse_d": coarse_d, "fine_d": fine_d})
    return snap


def layered_bed(
    regime: str = "bridging",
    box: tuple[Sequence[float], Sequence[float]] = ((0, 0, 0), (0.05, 0.05, 0.04)),
    n_gravel: int = 250,
    n_fines: int = 4000,
    gravel: tuple[float, float] = (0.0071, 1.375),
    fines: tuple[float, float] = (0.001, 1.3),
    seed: int = 0,
    layer: float | None = None,
    max_attempts: int = 300,
) -> Snapshot:
    """Synthetic gravel + fines bed: a gravel RSA skeleton, then fines by RSA with a depth-dependent density.

    gravel, fines: (geometric mean diameter m, geometric standard deviation). ``regime="bridging"``: fines
    z drawn from an exponential layer of thickness ``layer`` (default 2 gravel diameters) below the top of
    the gravel; ``"percolation"``: fines z drawn from an exponential layer above the floor (thickness 1/3
    of the bed), i.e. the bed fills from the bottom. Types: 0 gravel, 1 fines. The paper's fines (0.14-0.35
    mm) would need millions of grains in a realistic box; the default fines are 1 mm to keep the bed small.
    """
    if regime not in ("bridging", "percolation"):
        raise ValueError(f"regime: {regime!r} is not allowed (allowed: 'bridging', 'percolation')")
    rng = np.random.default_rng(seed)
    lo, hi = (np.asarray(v, float) for v in box)
    dg = np.sort(lognormal_diameters(n_gravel, gravel[0], gravel[1], rng))[::-1]
    df = np.sort(lognormal_diameters(n_fines, fines[0], fines[1], rng))[::-1]
    grid = _Grid(lo, hi)
    okg = _rsa(grid, dg / 2, lo, hi, rng, max_attempts * 4)
    ng = grid.n
    z_top = float((grid.pos[:ng, 2] + grid.rad[:ng]).max()) if ng else hi[2]
    H = z_top - lo[2]
    lam = (2 * gravel[0] if layer is None else layer) if regime == "bridging" else H / 3

    def z_sampler(m, r):
        # exponential truncated to the bed height (inverse CDF), so no fines pile up at a clipped boundary
        span = max(H - 2 * r, 0.0)
        e = -lam * np.log1p(-rng.random(m) * (1 - np.exp(-span / lam)))
        return (z_top - r - e) if regime == "bridging" else (lo[2] + r + e)

    okf = _rsa(grid, df / 2, lo, np.array([hi[0], hi[1], z_top]), rng, max_attempts, z_sampler=z_sampler)
    types = np.concatenate([np.zeros(int(okg.sum())), np.ones(int(okf.sum()))])
    container = Container(kind="box", lo=tuple(lo.tolist()), hi=tuple(hi.tolist()), open_top=True)
    return make_snapshot(
        grid.pos[: grid.n],
        grid.rad[: grid.n],
        container,
        types=types,
        provenance={
            "scenario": {
                "synthetic": "layered_bed",
                "regime": regime,
                "box": [lo.tolist(), hi.tolist()],
                "gravel": list(gravel),
                "fines": list(fines),
                "n_gravel": n_gravel,
                "n_fines": n_fines,
            },
            "seed": seed,
            "engine": "synthetic",
            "run_id": f"synthetic-{regime}-{seed}",
        },
    )
