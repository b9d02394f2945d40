"""Cross-section porosity and grain-size profiles of a packing (paper section 2.2, eqs. 5-10).

A plane k at position s_k (normal along ``axis``) cuts sphere i when s_i - D_i/2 <= s_k < s_i + D_i/2 (eq. 5,
half-open: a plane exactly at a grain's bottom counts it with a zero circle, a plane at its top does not),
giving a circle of diameter D_ik = sqrt(D_i^2 - 4 (s_k - s_i)^2). The solid area A_s,k is the sum of the
circle areas inside the bed region of the plane (eq. 6) and the porosity is P_k = 1 - A_s,k / A_t (eq. 7),
where A_t is the area of that region:

* z-planes: the container's horizontal cross-section (box rectangle or cylinder disc);
* x- (or y-) planes: the part of the plane inside the container and below the bed surface z_s, i.e. the
  rectangle  width(s_k) x (z_s - z_floor)  (for a cylinder, width is the chord 2 sqrt(R^2 - (s_k - x_c)^2)).

Circles are clipped exactly to that region (closed-form circle/rectangle and circle/disc intersection
areas), so a grain that pokes through a wall or above the surface only counts with the part inside, and A_s
and A_t always describe the same region.

Bed surface (x-planes, default z range): the highest height at which the solid fraction averaged over a
horizontal slab of thickness w centred on it (w = volume-weighted d90 of the grains unless given) falls to
half the bulk solid fraction; the bulk value is the median of the same windowed profile between z_floor + w
and z_top - 2w (its maximum when the bed is too thin for that). For a flat-topped lattice with w = one
layer period this is exactly the top of the lattice; for a random bed it is the mid-level of the rough top
layer (the "half-full" level). See docs/sections.md.

Laterally periodic boxes (``container.periodic``, x and/or y): there is no wall on a periodic axis, so no
wall zone is cut off there, and the box [lo, hi) is one period. Positions are wrapped into it; a circle (or
a sphere's slab) is not clipped along a periodic axis, since its part beyond the seam is the part that
re-enters on the other side: a sphere straddling the seam counts once, with all its parts. A plane normal
to a periodic axis also cuts the periodic image of a sphere straddling the seam. A_t is the period's area.

Grain-size fractions (eqs. 8-10): the solid area of each plane split into classes by diameter, either by the
grain's own diameter (``classify_by="sphere"``, default: a cut through the edge of a 10 mm gravel grain is
still gravel) or by the circle diameter D_ik as in the paper (``classify_by="section"``, which moves the
thin caps of coarse grains into the fine classes). Classes are [e_{j-1}, e_j) for edges e (mm), with -inf
and +inf at the ends.

Cost: each sphere is paired only with the planes inside its extent (two ``searchsorted`` calls on the
sorted plane positions), so the work is O(N log K + number of cuts) and memory is bounded by processing the
spheres in chunks.

The geometry these cuts stand on (exact circle areas clipped to a rectangle or a disc, the bed
geometry and surface, positions wrapped into a periodic box and their images) is
:mod:`gravelbed.analysis.geometry`, shared with the slab volumes of :mod:`gravelbed.analysis.slabs`;
its public names are re-exported here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..grains.classes import PAPER_CLASS_EDGES_MM, class_labels
from ..io.tables import _jsonable
from .geometry import (
    BedGeometry,
    SectionsError,
    _check_snapshot,
    _clip_bounds,
    _periodic_images,
    _wrap,
    bed_geometry,
    bed_surface,
    circle_disc_area,
    circle_rect_area,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..snapshot import Snapshot

__all__ = [
    "SectionsError",
    "CLASSIFY_BY",
    "BedGeometry",
    "bed_geometry",
    "bed_surface",
    "profile",
    "circle_rect_area",
    "circle_disc_area",
]

CLASSIFY_BY = ("sphere", "section")
AXES = {"x": 0, "y": 1, "z": 2}
#: (sphere, plane) pairs processed at once; bounds the working memory at about 100 bytes x this
PAIR_CHUNK = 1_000_000


# -------------------------------------------------------------------------------- core kernel


def _search_left(ps: np.ndarray, x: np.ndarray) -> np.ndarray:
    """np.searchsorted(ps, x, side="left") for sorted ps; O(1) per key when the planes are evenly spaced.

    For evenly spaced planes the index is computed arithmetically and then corrected by one step either way
    against the actual plane positions, which makes it identical to searchsorted whatever the rounding.
    """
    K = len(ps)
    if K >= 3:
        h = (ps[-1] - ps[0]) / (K - 1)
        if h > 0 and np.all(np.abs(np.diff(ps) - h) <= 1e-9 * h):
            k = np.clip(np.ceil((x - ps[0]) / h), 0, K).astype(np.int64)
            # k is at most one off: fix so that ps[k-1] < x <= ps[k]
            down = (k > 0) & (ps[np.maximum(k - 1, 0)] >= x)
            k -= down
            up = (k < K) & (ps[np.minimum(k, K - 1)] < x)
            k += up
            return k
    return np.searchsorted(ps, x, side="left")


def _pairs(s: np.ndarray, r: np.ndarray, planes: np.ndarray, lo=None, hi=None):
    """Yield (sphere_index, plane_index) arrays for all cuts, in chunks (planes sorted ascending)."""
    if lo is None:
        lo = _search_left(planes, s - r)  # first plane >= bottom (inclusive)
        hi = _search_left(planes, s + r)  # first plane >= top (exclusive)
    counts = hi - lo
    cum = np.cumsum(counts)
    total = int(cum[-1]) if len(cum) else 0
    if total == 0:
        return
    # chunk boundaries on the sphere index so that each chunk holds about PAIR_CHUNK pairs
    bounds = np.searchsorted(cum, np.arange(PAIR_CHUNK, total, PAIR_CHUNK), side="left")
    bounds = np.unique(np.concatenate([[0], bounds + 1, [len(s)]]))
    for i0, i1 in zip(bounds[:-1], bounds[1:], strict=False):
        c = counts[i0:i1]
        n = int(c.sum())
        if n == 0:
            continue
        sph = np.repeat(np.arange(i0, i1), c)
        start = np.cumsum(c) - c
        offs = np.arange(n) - np.repeat(start, c)
        pl = lo[i0:i1][sph - i0] + offs
        yield sph, pl


def _class_index(d_mm: np.ndarray, edges_mm: np.ndarray) -> np.ndarray:
    """Class j (0-based) with edges[j-1] <= d < edges[j] (eq. 8)."""
    return np.searchsorted(edges_mm, d_mm, side="right")


def _check_edges(class_edges_mm) -> np.ndarray:
    e = np.asarray(class_edges_mm, dtype=float).reshape(-1)
    if e.size == 0:
        raise SectionsError("class_edges_mm: needs at least one edge (mm), e.g. [2.0]")
    if not np.isfinite(e).all() or (e <= 0).any():
        raise SectionsError(f"class_edges_mm: {e.tolist()} must be finite and > 0 mm")
    if (np.diff(e) <= 0).any():
        raise SectionsError(f"class_edges_mm: {e.tolist()} must be strictly increasing")
    return e


def _check_classify(classify_by) -> tuple[str, ...]:
    if isinstance(classify_by, str):
        cb = CLASSIFY_BY if classify_by == "both" else (classify_by,)
    else:
        cb = tuple(classify_by)
    for c in cb:
        if c not in CLASSIFY_BY:
            raise SectionsError(f"classify_by: {c!r} is not allowed (allowed: 'sphere', 'section', 'both')")
    if not cb:
        raise SectionsError("classify_by: empty (allowed: 'sphere', 'section', 'both')")
    return cb


def _plane_range(geom: BedGeometry, ax: int, extent: str) -> tuple[float, float]:
    """Allowed and default ranges of plane positions along axis ``ax``."""
    if ax == 2:
        allowed = (geom.z_floor, max(geom.z_top, geom.z_surface))
        default = (geom.z_floor, geom.z_surface) if extent == "bed" else allowed
        return allowed, default
    allowed = (geom.lo[ax], geom.hi[ax])
    return allowed, allowed


def _resolve_planes(geom, ax, planes, positions, extent, bounds):
    (a_lo, a_hi), (d_lo, d_hi) = _plane_range(geom, ax, extent)
    name = "xyz"[ax]
    if positions is not None:
        if planes is not None:
            raise SectionsError("planes/positions: give one of them, not both")
        p = np.asarray(positions, dtype=float).reshape(-1)
        if p.size == 0:
            raise SectionsError("positions: empty (need at least one plane position in m)")
        if not np.isfinite(p).all():
            raise SectionsError("positions: must be finite (m)")
    else:
        n = 500 if planes is None else planes
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise SectionsError(f"planes: {n!r} must be an integer >= 1")
        if bounds is not None:
            d_lo, d_hi = (float(v) for v in bounds)
            if not d_hi > d_lo:
                raise SectionsError(f"bounds: ({d_lo}, {d_hi}) must be increasing")
        h = (d_hi - d_lo) / n
        p = d_lo + (np.arange(n) + 0.5) * h  # cell midpoints: the plane mean is the midpoint rule of the slab
    tol = 1e-12 * max(1.0, abs(a_lo), abs(a_hi))
    bad = (p < a_lo - tol) | (p > a_hi + tol)
    if bad.any():
        raise SectionsError(
            f"positions: {int(bad.sum())} plane(s) along {name} lie outside the bed "
            f"[{a_lo:.6g}, {a_hi:.6g}] m (first: {p[bad][0]:.6g} m)"
        )
    return p


def _plane_region(geom: BedGeometry, ax: int, p: np.ndarray):
    """Per plane: in-plane region (u0, u1, v0, v1) or disc, and A_t.

    In-plane coordinates: for z-planes (u, v) = (x, y); for x-planes (y, z); for y-planes (x, z).
    Returns (rect bounds arrays or None, disc (cx, cy, R) or None, A_t array).
    """
    if ax == 2:
        if geom.kind == "cylinder":
            At = np.full(p.shape, math.pi * geom.radius**2)
            return None, (geom.center[0], geom.center[1], geom.radius), At
        u0, u1, v0, v1 = geom.lo[0], geom.hi[0], geom.lo[1], geom.hi[1]
        ones = np.ones_like(p)
        At = (u1 - u0) * (v1 - v0) * ones
        u0, u1 = _clip_bounds(geom, 0, u0, u1)
        v0, v1 = _clip_bounds(geom, 1, v0, v1)
        rect = (u0 * ones, u1 * ones, v0 * ones, v1 * ones)
        return rect, None, At
    other = 1 - ax  # x-plane -> width along y; y-plane -> width along x
    if geom.kind == "cylinder":
        c_ax, c_other = geom.center[ax], geom.center[other]
        half = np.sqrt(np.maximum(geom.radius**2 - (p - c_ax) ** 2, 0.0))
        u0, u1 = c_other - half, c_other + half
    else:
        u0 = np.full(p.shape, geom.lo[other])
        u1 = np.full(p.shape, geom.hi[other])
    v0 = np.full(p.shape, geom.z_floor)
    v1 = np.full(p.shape, geom.z_surface)
    At = (u1 - u0) * (v1 - v0)
    if geom.kind == "box" and geom.periodic[other]:
        a, b = _clip_bounds(geom, other, geom.lo[other], geom.hi[other])
        u0, u1 = np.full(p.shape, a), np.full(p.shape, b)
    return (u0, u1, v0, v1), None, At


def _solid_areas(pos, rad, p, ax, rect, disc, d_mm, edges, classify_by):
    """Per plane: solid area, cut count, per-class areas (K, m) for each classification."""
    K = len(p)
    m = len(edges) + 1
    order = np.argsort(p, kind="stable")  # planes: few, keep ties in order
    ps = p[order]
    s = pos[:, ax]
    iu, iv = (0, 1) if ax == 2 else ((1, 2) if ax == 0 else (0, 2))
    cu_all, cv_all = pos[:, iu], pos[:, iv]
    # number of circles per plane (eq. 5 interval) from a difference array, without the pairs
    lo = _search_left(ps, s - rad)
    hi = _search_left(ps, s + rad)
    nk = np.cumsum(np.bincount(lo, minlength=K + 1) - np.bincount(hi, minlength=K + 1))[:K]
    # spheres that may reach out of the plane region (tested with the full radius): only their cuts are
    # clipped
    if rect is not None:
        rect = tuple(np.asarray(b, dtype=float)[order] for b in rect)
        u0, u1, v0, v1 = rect
        near = (
            (cu_all - rad < u0.max())
            | (cu_all + rad > u1.min())
            | (cv_all - rad < v0.max())
            | (cv_all + rad > v1.min())
        )
    else:
        dx, dy, R = disc
        near = np.hypot(cu_all - dx, cv_all - dy) + rad > R
    sphere_cls = _class_index(d_mm, edges)
    cls_area = {cb: np.zeros(K * m) for cb in classify_by}
    for sph, pl in _pairs(s, rad, ps, lo, hi):
        u = ps[pl] - s[sph]
        r = rad[sph]
        rho2 = np.maximum((r - u) * (r + u), 0.0)
        area = math.pi * rho2
        rho = np.sqrt(rho2) if ("section" in classify_by or near.any()) else None
        idx = np.nonzero(near[sph])[0]
        if len(idx):
            i, k, rr = sph[idx], pl[idx], rho[idx]
            cu, cv = cu_all[i], cv_all[i]
            if rect is not None:
                a0, a1, b0, b1 = u0[k], u1[k], v0[k], v1[k]
                out = (cu - rr < a0) | (cu + rr > a1) | (cv - rr < b0) | (cv + rr > b1)
                if out.any():
                    j = idx[out]
                    area[j] = circle_rect_area(cu[out], cv[out], rr[out], a0[out], a1[out], b0[out], b1[out])
            else:
                out = np.hypot(cu - dx, cv - dy) + rr > R
                if out.any():
                    area[idx[out]] = circle_disc_area(cu[out], cv[out], rr[out], dx, dy, R)
        base = pl * m
        for cb in classify_by:
            c = sphere_cls[sph] if cb == "sphere" else _class_index(2e3 * rho, edges)
            cls_area[cb] += np.bincount(base + c, weights=area, minlength=K * m)
    inv = np.empty_like(order)
    inv[order] = np.arange(K)
    cls = {cb: a.reshape(K, m)[inv] for cb, a in cls_area.items()}
    As = next(iter(cls.values())).sum(axis=1)
    return As, nk[inv], cls


def profile(
    snapshot: Snapshot,
    axis: str = "z",
    planes: int | None = None,
    positions: Sequence[float] | np.ndarray | None = None,
    classify_by: str | Sequence[str] = "sphere",
    class_edges_mm: Sequence[float] = PAPER_CLASS_EDGES_MM,
    fines_mm: float = 2.0,
    surface: float | str = "auto",
    surface_window: float | None = None,
    extent: str = "bed",
    bounds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Porosity and grain-size fractions of planes normal to ``axis`` (one row per plane).

    planes: number of evenly spaced planes (at the midpoints of ``planes`` equal cells over the default range:
      z from the floor to the bed surface (``extent="bed"``) or to the highest grain top
      (``extent="grains"``); x/y across the container), or ``positions``: explicit plane coordinates (m)
      inside the bed.
    Columns: axis, plane, location, A_t, A_s, porosity, n_cut, then for each classification cb:
      f1_cb .. fm_cb (area fractions of the classes of ``class_edges_mm``, eq. 10; NaN where a plane cuts no
      grain), fine_cb (area fraction finer than ``fines_mm``). ``DataFrame.attrs["gravelbed"]`` holds the
      metadata.
    """
    if axis not in AXES:
        raise SectionsError(f"axis: {axis!r} is not allowed (allowed: 'z', 'x', 'y')")
    if extent not in ("bed", "grains"):
        raise SectionsError(f"extent: {extent!r} is not allowed (allowed: 'bed', 'grains')")
    ax = AXES[axis]
    edges = _check_edges(class_edges_mm)
    cbs = _check_classify(classify_by)
    if not (np.isfinite(fines_mm) and fines_mm > 0):
        raise SectionsError(f"fines_mm: {fines_mm} must be > 0 mm")
    pos, rad = _check_snapshot(snapshot)
    geom = bed_geometry(snapshot, surface=surface, surface_window=surface_window)
    p = _resolve_planes(geom, ax, planes, positions, extent, bounds)
    rect, disc, At = _plane_region(geom, ax, p)
    pos, rad, _ = _periodic_images(_wrap(pos, geom), rad, geom, ax)
    d_mm = 2e3 * rad
    # fines are computed on a classification with edges + [fines_mm] so that fine is exact even off-edge
    all_edges = np.unique(np.concatenate([edges, [fines_mm]]))
    As, nk, cls = _solid_areas(pos, rad, p, ax, rect, disc, d_mm, all_edges, cbs)
    with np.errstate(invalid="ignore", divide="ignore"):
        porosity = np.where(At > 0, 1.0 - As / At, np.nan)
    data: dict[str, Any] = {
        "axis": np.full(len(p), axis),
        "plane": np.arange(len(p), dtype=np.int64),
        "location": p,
        "A_t": At,
        "A_s": As,
        "porosity": porosity,
        "n_cut": nk,
    }
    m = len(edges) + 1
    # map the refined classes (all_edges) back onto the user's classes
    user_of_all = _class_index(np.concatenate([[0.0], all_edges]), edges)  # class lower bounds -> user class
    fine_mask = np.concatenate([[0.0], all_edges]) < fines_mm
    for cb in cbs:
        a = cls[cb]
        tot = a.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            user = np.zeros((len(p), m))
            np.add.at(user.T, user_of_all, a.T)
            frac = np.where(tot[:, None] > 0, user / tot[:, None], np.nan)
            fine = np.where(tot > 0, a[:, fine_mask].sum(axis=1) / tot, np.nan)
        for j in range(m):
            data[f"f{j + 1}_{cb}"] = frac[:, j]
        data[f"fine_{cb}"] = fine
    df = pd.DataFrame(data)
    df.attrs["gravelbed"] = {
        "kind": "profile",
        "axis": axis,
        "classify_by": list(cbs),
        "class_edges_mm": edges.tolist(),
        "class_labels": class_labels(edges),
        "fines_mm": float(fines_mm),
        "extent": extent,
        "geometry": asdict(geom),
        "n_spheres": int(len(rad)),
        "provenance": _provenance(snapshot),
    }
    return df


def _provenance(snapshot) -> dict:
    prov = getattr(snapshot, "provenance", None) or {}
    try:
        return json.loads(json.dumps(prov, default=_jsonable))
    except (TypeError, ValueError):
        return {"unserialisable": str(prov)}
