"""Exact solid volumes of horizontal slabs of a packing: slab porosity and fine-fraction profiles, and the
bulk porosity of an interior region (the volumetric counterparts of the planes of :mod:`.sections`).

A sphere's volume between two heights is closed form (:func:`sphere_slab_volume`, two caps). Grains wholly
inside the lateral region of the bed count with that exact volume; a grain crossing a side boundary (a wall,
or the ``wall_margin`` kept from it) counts with 24-point Gauss-Legendre quadrature over height of its
exactly clipped circle areas (:func:`gravelbed.analysis.geometry.circle_rect_area` /
:func:`~gravelbed.analysis.geometry.circle_disc_area`). Periodic axes are handled as in :mod:`.sections`:
no wall there, a grain straddling the seam counted once, whole. The bed geometry (floor, surface) is
:func:`gravelbed.analysis.geometry.bed_geometry`'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from .geometry import (
    BedGeometry,
    SectionsError,
    _check_snapshot,
    _clip_bounds,
    _d_volume,
    _wrap,
    bed_geometry,
    circle_disc_area,
    circle_rect_area,
)
from .sections import _provenance, profile

if TYPE_CHECKING:  # pragma: no cover
    from ..snapshot import Snapshot

__all__ = ["sphere_slab_volume", "slab_profile", "fine_fraction_profile", "bulk_porosity"]


def sphere_slab_volume(centre, radius, a, b) -> np.ndarray:
    """Exact volume of the sphere (centre, radius) between the planes a <= s <= b (1-D coordinate; caps)."""
    centre, radius, a, b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (centre, radius, a, b)))
    ua = np.clip(a - centre, -radius, radius)
    ub = np.clip(b - centre, -radius, radius)

    def F(u):  # volume of the sphere below centre + u
        return math.pi * (radius * radius * u - u**3 / 3.0)

    return np.maximum(F(ub) - F(ua), 0.0)


def _slab_pairs(s: np.ndarray, r: np.ndarray, edges: np.ndarray):
    """(sphere, slab) index pairs for spheres overlapping slabs [edges[j], edges[j+1]] (edges ascending)."""
    nslab = len(edges) - 1
    j0 = np.clip(np.searchsorted(edges, s - r, side="right") - 1, 0, nslab)
    j1 = np.clip(np.searchsorted(edges, s + r, side="left"), 0, nslab)
    counts = np.maximum(j1 - j0, 0)
    total = int(counts.sum())
    sph = np.repeat(np.arange(len(s)), counts)
    start = np.cumsum(counts) - counts
    slab = np.repeat(j0, counts) + (np.arange(total) - np.repeat(start, counts))
    return sph, slab


def _slab_volumes(s: np.ndarray, r: np.ndarray, edges: np.ndarray, weights: np.ndarray | None = None):
    """Exact solid volume in each slab [edges[j], edges[j+1]) (edges ascending), no lateral clipping."""
    nslab = len(edges) - 1
    sph, slab = _slab_pairs(s, r, edges)
    if len(sph) == 0:
        return np.zeros(nslab)
    v = sphere_slab_volume(s[sph], r[sph], edges[slab], edges[slab + 1])
    if weights is not None:
        v = v * weights[sph]
    return np.bincount(slab, weights=v, minlength=nslab)[:nslab]


_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)


def _lateral_region(geom: BedGeometry, margin: float = 0.0):
    """Horizontal region of the bed shrunk by ``margin``: ("rect", x0, x1, y0, y1) or ("disc", cx, cy, R)."""
    if geom.kind == "cylinder":
        R = geom.radius - margin
        if not R > 0:
            raise SectionsError(f"wall_margin: {margin} m must be < the cylinder radius {geom.radius} m")
        return ("disc", geom.center[0], geom.center[1], R), math.pi * R * R
    # no wall, no margin across a periodic axis: the whole period, unclipped (see _clip_bounds)
    mx = 0.0 if geom.periodic[0] else margin
    my = 0.0 if geom.periodic[1] else margin
    x0, x1 = geom.lo[0] + mx, geom.hi[0] - mx
    y0, y1 = geom.lo[1] + my, geom.hi[1] - my
    if not (x1 > x0 and y1 > y0):
        raise SectionsError(f"wall_margin: {margin} m leaves no region inside the box")
    area = (x1 - x0) * (y1 - y0)
    x0, x1 = _clip_bounds(geom, 0, x0, x1)
    y0, y1 = _clip_bounds(geom, 1, y0, y1)
    return ("rect", x0, x1, y0, y1), area


def _lateral_area(lat, cx, cy, rho):
    if lat[0] == "disc":
        return circle_disc_area(cx, cy, rho, lat[1], lat[2], lat[3])
    return circle_rect_area(cx, cy, rho, lat[1], lat[2], lat[3], lat[4])


def _clipped_slab_volumes(pos, rad, edges, lat, weights=None):
    """Solid volume in each slab of ``edges`` inside the horizontal region ``lat``.

    Exact (closed form) for grains wholly inside the region; 24-point Gauss-Legendre quadrature over height
    of the exact clipped circle areas for the grains crossing its side boundary.
    """
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    if lat[0] == "disc":
        dist = np.hypot(x - lat[1], y - lat[2])
        inside = dist + rad <= lat[3]
        outside = dist - rad >= lat[3]
    else:
        _, x0, x1, y0, y1 = lat
        inside = (x - rad >= x0) & (x + rad <= x1) & (y - rad >= y0) & (y + rad <= y1)
        outside = (x + rad <= x0) | (x - rad >= x1) | (y + rad <= y0) | (y - rad >= y1)
    w = np.ones(len(rad)) if weights is None else np.asarray(weights, float)
    out = _slab_volumes(z[inside], rad[inside], edges, w[inside])
    cross = np.nonzero(~inside & ~outside)[0]
    if len(cross):
        sph, slab = _slab_pairs(z[cross], rad[cross], edges)
        if len(sph):
            i = cross[sph]
            r = rad[i]
            a = np.maximum(edges[slab], z[i] - r)
            b = np.minimum(edges[slab + 1], z[i] + r)
            zq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * _GL_X[None, :]
            rho = np.sqrt(np.maximum(r[:, None] ** 2 - (zq - z[i][:, None]) ** 2, 0.0))
            A = _lateral_area(lat, x[i][:, None], y[i][:, None], rho)
            v = 0.5 * (b - a) * (A * _GL_W[None, :]).sum(axis=1) * w[i]
            out = out + np.bincount(slab, weights=v, minlength=len(edges) - 1)[: len(edges) - 1]
    return out


def fine_fraction_profile(
    snapshot: Snapshot,
    axis: str = "z",
    planes: int | None = None,
    positions=None,
    fines_mm: float = 2.0,
    classify_by: str = "sphere",
    mode: str = "planar",
    **kw,
) -> pd.DataFrame:
    """Fine-sediment fraction profile: columns location, fine (and porosity).

    mode="planar": area fraction of fines among the solid in each plane (eq. 10 with one edge at
    ``fines_mm``); mode="slab" (z only): exact volume fraction of fines among the solid in ``planes`` equal
    slabs (what a freeze-core or layer sample measures, e.g. the paper's Figure 9 comparison with Gibson et
    al.).
    """
    if mode == "planar":
        df = profile(snapshot, axis, planes, positions, classify_by, (fines_mm,), fines_mm, **kw)
        out = df[["axis", "plane", "location", "porosity"]].copy()
        out["fine"] = df[f"fine_{classify_by}"]
        out.attrs = df.attrs
        return out
    if mode == "slab":
        if axis != "z":
            raise SectionsError(f"axis: {axis!r} is not allowed with mode='slab' (allowed: 'z')")
        return slab_profile(snapshot, slabs=planes or 50, fines_mm=fines_mm, **kw)
    raise SectionsError(f"mode: {mode!r} is not allowed (allowed: 'planar', 'slab')")


def slab_profile(
    snapshot: Snapshot,
    slabs: int = 50,
    edges: Sequence[float] | None = None,
    fines_mm: float = 2.0,
    surface: float | str = "auto",
    surface_window: float | None = None,
    wall_margin: float = 0.0,
) -> pd.DataFrame:
    """Exact volumetric porosity and fine fraction of horizontal slabs (closed-form sphere/slab volumes).

    The slab volume is footprint area x thickness; grains poking through a side wall count with the part
    inside (see :func:`_clipped_slab_volumes`). Default slabs: ``slabs`` equal slabs from the floor to the
    bed surface. ``wall_margin`` (m) keeps the slabs that far from the side walls (as in
    :func:`bulk_porosity`; 0 = the whole footprint).
    """
    pos, rad = _check_snapshot(snapshot)
    geom = bed_geometry(snapshot, surface=surface, surface_window=surface_window)
    if edges is None:
        if isinstance(slabs, bool) or not isinstance(slabs, (int, np.integer)) or slabs < 1:
            raise SectionsError(f"slabs: {slabs!r} must be an integer >= 1")
        e = np.linspace(geom.z_floor, geom.z_surface, slabs + 1)
    else:
        e = np.asarray(edges, dtype=float)
        if e.size < 2 or (np.diff(e) <= 0).any():
            raise SectionsError("edges: slab edges must be at least 2 strictly increasing heights (m)")
    if not (np.isfinite(wall_margin) and wall_margin >= 0):
        raise SectionsError(f"wall_margin: {wall_margin} must be >= 0 m")
    lat, area = _lateral_region(geom, float(wall_margin))
    pos = _wrap(pos, geom)
    vs = _clipped_slab_volumes(pos, rad, e, lat)
    fine = ((2e3 * rad) < fines_mm).astype(float)
    vf = _clipped_slab_volumes(pos, rad, e, lat, weights=fine)
    vol = area * np.diff(e)
    with np.errstate(invalid="ignore", divide="ignore"):
        df = pd.DataFrame(
            {
                "axis": "z",
                "slab": np.arange(len(e) - 1),
                "z_lo": e[:-1],
                "z_hi": e[1:],
                "location": 0.5 * (e[:-1] + e[1:]),
                "V_t": vol,
                "V_s": vs,
                "porosity": 1.0 - vs / vol,
                "fine": np.where(vs > 0, vf / vs, np.nan),
            }
        )
    df.attrs["gravelbed"] = {
        "kind": "slab_profile",
        "fines_mm": float(fines_mm),
        "geometry": asdict(geom),
        "provenance": _provenance(snapshot),
    }
    return df


def bulk_porosity(
    snapshot: Snapshot,
    wall_margin: float | None = None,
    top_margin: float | None = None,
    bottom_margin: float | None = None,
    surface: float | str = "auto",
    surface_window: float | None = None,
) -> dict[str, float]:
    """Volumetric porosity of the bed region kept ``wall_margin`` from the side walls, ``bottom_margin``
    above the floor and ``top_margin`` below the surface (defaults: 2 x the volume-weighted d50 each; 0
    allowed). A periodic axis has no side walls: the region spans the whole period there (no margin), and
    a grain straddling the seam counts once, whole.

    Solid volume is exact for grains wholly inside the region laterally (closed-form slab volumes) and
    computed by 24-point Gauss-Legendre quadrature of the exact clipped circle areas over height for the
    grains crossing a side boundary (relative error < 1e-6 per such grain for smooth cases). Returns
    porosity, solid and region volumes.
    """
    pos, rad = _check_snapshot(snapshot)
    geom = bed_geometry(snapshot, surface=surface, surface_window=surface_window)
    d50 = _d_volume(rad, 0.5)
    wm = 2 * d50 if wall_margin is None else float(wall_margin)
    tm = 2 * d50 if top_margin is None else float(top_margin)
    bm = 2 * d50 if bottom_margin is None else float(bottom_margin)
    for name, v in (("wall_margin", wm), ("top_margin", tm), ("bottom_margin", bm)):
        if not (np.isfinite(v) and v >= 0):
            raise SectionsError(f"{name}: {v} must be >= 0 m")
    z0, z1 = geom.z_floor + bm, geom.z_surface - tm
    if not z1 > z0:
        raise SectionsError(
            f"top_margin/bottom_margin: the region [{z0:.6g}, {z1:.6g}] m is empty "
            f"(bed from {geom.z_floor:.6g} to surface {geom.z_surface:.6g} m)"
        )
    lat, area = _lateral_region(geom, wm)
    vs = float(_clipped_slab_volumes(_wrap(pos, geom), rad, np.array([z0, z1]), lat)[0])
    vt = area * (z1 - z0)
    return {
        "porosity": 1.0 - vs / vt,
        "solid_volume": vs,
        "region_volume": vt,
        "z_lo": z0,
        "z_hi": z1,
        "wall_margin": wm,
        "z_surface": geom.z_surface,
    }
