"""Quick measures of a bed from its grains alone: the top of the highest grain, the porosity of the bed's
interior region and the height of an equivalent bed (the plane and slab analysis is :mod:`.sections` and
:mod:`.slabs`)."""

from __future__ import annotations

import math

import numpy as np

from ..snapshot import Snapshot

__all__ = ["bed_top", "interior_porosity", "equivalent_bed_height"]


def bed_top(snap: Snapshot) -> float:
    """Top of the highest grain, m (the container floor if empty)."""
    if len(snap) == 0:
        return float(snap.container.z_lo)
    return float(np.max(snap.positions[:, 2] + snap.radii))


def _clipped_sphere_volume(pos, r, inside, fully_in, fully_out, k: int = 20) -> float:
    """Σ volume(sphere ∩ region). Spheres wholly in or out are exact; the rest by a k³ mid-point grid over
    each sphere's bounding cube (relative error per boundary sphere ~1/k; they average out)."""
    vol = 4.0 / 3.0 * math.pi * r**3
    total = float(vol[fully_in].sum())
    part = ~(fully_in | fully_out)
    if part.any():
        g = (np.arange(k) + 0.5) / k * 2.0 - 1.0
        gx, gy, gz = np.meshgrid(g, g, g, indexing="ij")
        unit = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        unit = unit[(unit**2).sum(axis=1) <= 1.0]
        for p, rr, v in zip(pos[part], r[part], vol[part], strict=True):
            total += v * float(inside(p + rr * unit).mean())
    return total


def interior_porosity(snap: Snapshot, margin: float | None = None, top: float | None = None) -> float:
    """Porosity of the interior of the bed: 1 − (volume of spheres clipped to an interior region) / (its
    volume). The region is the container shrunk by ``margin`` (default 2 × the largest diameter) from the
    side walls and the floor, and from the bed top (top of the highest grain) downwards. A periodic axis has
    no side walls: the region spans the whole period there and a sphere straddling the seam counts once,
    whole (its parts on both sides); periodic in x and y, the region is a slab and the result exact."""
    if len(snap) == 0:
        raise ValueError("empty snapshot")
    c = snap.container
    m = 2.0 * float(snap.diameters.max()) if margin is None else float(margin)
    zt = bed_top(snap) if top is None else float(top)
    z0, z1 = c.z_lo + m, zt - m
    if z1 <= z0:
        raise ValueError(f"bed too thin for an interior region (margin {m:g} m)")
    p, r = snap.positions, snap.radii
    if c.kind == "box":
        per = np.array(c.periodic_axes())
        mm = np.where(per, 0.0, m)
        lo = np.array([c.lo[0] + mm[0], c.lo[1] + mm[1], z0])
        hi = np.array([c.hi[0] - mm[0], c.hi[1] - mm[1], z1])
        if np.any(hi <= lo):
            raise ValueError(f"container too narrow for an interior region (margin {m:g} m)")
        region_vol = float(np.prod(hi - lo))
        if per[0] and per[1]:  # a slab: exact cap volumes (a straddling sphere is whole in the period)
            ua = np.clip(z0 - p[:, 2], -r, r)
            ub = np.clip(z1 - p[:, 2], -r, r)
            solid = float(np.sum(math.pi * (r * r * (ub - ua) - (ub**3 - ua**3) / 3.0)))
            return 1.0 - solid / region_vol
        # a periodic coordinate never takes a sphere out of the region: test the others only
        lo_t = np.where(per, -np.inf, lo)
        hi_t = np.where(per, np.inf, hi)
        fin = np.all((p - r[:, None] >= lo_t) & (p + r[:, None] <= hi_t), axis=1)
        fout = np.any((p + r[:, None] <= lo_t) | (p - r[:, None] >= hi_t), axis=1)

        def inside(q):
            return np.all((q >= lo_t) & (q <= hi_t), axis=1)
    else:
        cx, cy = c.center
        rin = c.radius - m
        if rin <= 0:
            raise ValueError(f"container too narrow for an interior region (margin {m:g} m)")
        rho = np.hypot(p[:, 0] - cx, p[:, 1] - cy)
        fin = (rho + r <= rin) & (p[:, 2] - r >= z0) & (p[:, 2] + r <= z1)
        fout = (rho - r >= rin) | (p[:, 2] + r <= z0) | (p[:, 2] - r >= z1)

        def inside(q):
            return (np.hypot(q[:, 0] - cx, q[:, 1] - cy) <= rin) & (q[:, 2] >= z0) & (q[:, 2] <= z1)

        region_vol = math.pi * rin**2 * (z1 - z0)
    solid = _clipped_sphere_volume(p, r, inside, fin, fout)
    return 1.0 - solid / region_vol


def equivalent_bed_height(snap: Snapshot, porosity: float) -> float:
    """Height of a bed of the given porosity holding all the grains' solid volume, m."""
    solid = float((4.0 / 3.0 * math.pi * snap.radii**3).sum())
    return solid / (snap.container.cross_section_area() * (1.0 - porosity))
