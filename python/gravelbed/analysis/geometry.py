"""The geometry under the cross-section and slab analyses (:mod:`gravelbed.analysis.sections`,
:mod:`gravelbed.analysis.slabs`), lengths in m:

* exact areas of a circle clipped to a rectangle (``circle_rect_area``) or a disc (``circle_disc_area``),
  closed-form, vectorised;
* the bed of a packing: ``BedGeometry`` (container footprint, floor, top, surface z_s) from
  ``bed_geometry``; ``bed_surface`` the half-solid-fraction level of the windowed horizontal profile
  (see the module documentation of :mod:`gravelbed.analysis.sections` and docs/sections.md);
* laterally periodic boxes: positions wrapped into the period, the periodic images of the spheres that
  straddle a seam, and the clip bounds of a region along an axis (none along a periodic one).

``SectionsError`` (bad input; the message names the argument and its allowed range) is defined here and
re-exported by :mod:`gravelbed.analysis.sections`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SectionsError",
    "BedGeometry",
    "bed_geometry",
    "bed_surface",
    "circle_rect_area",
    "circle_disc_area",
]


class SectionsError(ValueError):
    """Bad input to the cross-section analysis; the message names the argument and its allowed range."""


# -------------------------------------------------------------------------------- geometry helpers


def _antideriv_sqrt(u: np.ndarray, r: np.ndarray) -> np.ndarray:
    """G(u) = integral of sqrt(r^2 - t^2) dt from 0 to u, for |u| <= r.

    Written as (u s + r^2 atan2(u, s)) / 2 with one s = sqrt((r - u)(r + u)) so that the errors of s cancel to
    first order near |u| = r (a circle tangent to a wall then gets its area to round-off).
    """
    s = np.sqrt(np.maximum((r - u) * (r + u), 0.0))
    return 0.5 * (u * s + r * r * np.arctan2(u, s))


def _int_min_c_s(c: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Integral over u in [a, b] (clipped to [-r, r]) of min(c, sqrt(r^2 - u^2)), for c >= 0."""
    a = np.clip(a, -r, r)
    b = np.clip(b, -r, r)
    w = np.sqrt(np.maximum(r * r - c * c, 0.0))  # where the half-chord exceeds c
    a2 = np.clip(a, -w, w)
    b2 = np.clip(b, -w, w)
    return (
        c * (b2 - a2)
        + _antideriv_sqrt(b, r)
        - _antideriv_sqrt(a, r)
        - _antideriv_sqrt(b2, r)
        + _antideriv_sqrt(a2, r)
    )


def circle_rect_area(cx, cy, r, x0, x1, y0, y1) -> np.ndarray:
    """Exact area of the disc (cx, cy, r) inside the rectangle [x0, x1] x [y0, y1] (vectorised, broadcasting).

    area = int_{x0}^{x1} (h(y1 - cy) - h(y0 - cy)) dx with h(Y) = sign(Y) min(|Y|, sqrt(r^2 - (x - cx)^2)).
    """
    cx, cy, r, x0, x1, y0, y1 = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (cx, cy, r, x0, x1, y0, y1))
    )
    a = x0 - cx
    b = x1 - cx
    Y1 = y1 - cy
    Y0 = y0 - cy
    out = np.sign(Y1) * _int_min_c_s(np.abs(Y1), a, b, r) - np.sign(Y0) * _int_min_c_s(np.abs(Y0), a, b, r)
    return np.maximum(out, 0.0)


def circle_disc_area(cx, cy, r, dx, dy, R) -> np.ndarray:
    """Exact area of the disc (cx, cy, r) inside the disc (dx, dy, R) (lens area, vectorised)."""
    cx, cy, r, dx, dy, R = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (cx, cy, r, dx, dy, R)))
    d = np.hypot(cx - dx, cy - dy)
    out = np.zeros_like(d)
    inside = d + r <= R
    out[inside] = math.pi * r[inside] ** 2
    contains = (d + R <= r) & ~inside
    out[contains] = math.pi * R[contains] ** 2
    lens = (d < r + R) & ~inside & ~contains
    if lens.any():
        dd, rr, RR = d[lens], r[lens], R[lens]
        c1 = np.clip((dd * dd + rr * rr - RR * RR) / (2 * dd * rr), -1, 1)
        c2 = np.clip((dd * dd + RR * RR - rr * rr) / (2 * dd * RR), -1, 1)
        k = (-dd + rr + RR) * (dd + rr - RR) * (dd - rr + RR) * (dd + rr + RR)
        out[lens] = rr * rr * np.arccos(c1) + RR * RR * np.arccos(c2) - 0.5 * np.sqrt(np.maximum(k, 0.0))
    return out


# -------------------------------------------------------------------------------- bed geometry


@dataclass(frozen=True)
class BedGeometry:
    """Where the bed is: container footprint, floor, grain top and the detected (or given) surface height."""

    kind: str  # "box" | "cylinder"
    lo: tuple[float, float, float]  # bounding box of the bed region (z top = surface)
    hi: tuple[float, float, float]
    center: tuple[float, float] | None
    radius: float | None
    z_floor: float
    z_top: float  # highest grain top
    z_surface: float
    surface_method: str
    surface_window: float | None
    periodic: tuple[bool, bool] = (False, False)  # x, y periodic (box only)

    def footprint_area(self) -> float:
        if self.kind == "cylinder":
            return math.pi * self.radius**2
        return (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])


def _check_snapshot(snapshot) -> tuple[np.ndarray, np.ndarray]:
    if snapshot is None or len(snapshot.radii) == 0:
        raise SectionsError("snapshot: it holds no grains (need at least 1 sphere)")
    pos = np.asarray(snapshot.positions, dtype=float).reshape(-1, 3)
    rad = np.asarray(snapshot.radii, dtype=float).reshape(-1)
    if len(pos) != len(rad):
        raise SectionsError(f"snapshot: positions ({len(pos)}) and radii ({len(rad)}) differ in length")
    if not (np.isfinite(pos).all() and np.isfinite(rad).all()) or (rad <= 0).any():
        raise SectionsError("snapshot: positions and radii must be finite and radii > 0")
    return pos, rad


def _d_volume(rad: np.ndarray, q: float) -> float:
    """Diameter of which a fraction q of the solid volume is finer (volume-weighted quantile)."""
    d = 2 * rad
    order = np.argsort(d)
    v = rad[order] ** 3
    cv = np.cumsum(v) / v.sum()
    return float(d[order][min(np.searchsorted(cv, q), len(d) - 1)])


def _d90_volume(rad: np.ndarray) -> float:
    return _d_volume(rad, 0.9)


def _footprint(container, pos, rad):
    kind = getattr(container, "kind", None) if container is not None else None
    if kind == "cylinder":
        cx, cy = (float(v) for v in container.center)
        R = float(container.radius)
        lo = [cx - R, cy - R, container.z_lo]
        hi = [cx + R, cy + R, container.z_hi]
        return "cylinder", lo, hi, (cx, cy), R
    if kind == "box":
        return "box", list(container.lo), list(container.hi), None, None
    if kind is None:  # no container: bounding box of the grains
        lo = list((pos - rad[:, None]).min(axis=0))
        hi = list((pos + rad[:, None]).max(axis=0))
        return "box", lo, hi, None, None
    raise SectionsError(f"snapshot.container.kind: {kind!r} is not supported (allowed: 'box', 'cylinder')")


def _cumulative_volume(z: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Exact solid volume below each height e: sum_i of the sphere volume below e, in O((N + M) log N).

    Below e, sphere i contributes 0 (e <= bottom), 4/3 pi r^3 (e >= top) or the cubic
    P_i(e) = pi [r^2 (e - z) - (e - z)^3 / 3 + 2 r^3 / 3] in between. P_i(top) = 4/3 pi r^3, so
    V(e) = sum_{bottom < e} P_i(e) - sum_{top <= e} (P_i(e) - 4/3 pi r^3), and each sum is a cubic in e whose
    coefficients are prefix sums over the spheres sorted by bottom (resp. top). Heights are taken relative to
    the mean centre to keep the cancellation small.
    """
    z0 = float(z.mean()) if len(z) else 0.0
    zc = z - z0
    ec = np.asarray(e, dtype=float) - z0
    # P(e) = pi [ -e^3/3 + z e^2 + (r^2 - z^2) e + (z^3/3 - r^2 z + 2 r^3/3) ]
    c2 = zc
    c1 = r * r - zc * zc
    c0 = zc**3 / 3 - r * r * zc + 2 * r**3 / 3
    full = 4.0 / 3.0 * r**3

    def prefix(key, extra):
        o = np.argsort(key)
        cols = [np.ones(len(o)), c2[o], c1[o], c0[o] - extra[o]]
        return key[o], [np.concatenate([[0.0], np.cumsum(c)]) for c in cols]

    kb, (nb, s2b, s1b, s0b) = prefix(zc - r, np.zeros_like(r))
    kt, (nt, s2t, s1t, s0t) = prefix(zc + r, full)
    ib = np.searchsorted(kb, ec, side="left")  # bottoms < e
    it = np.searchsorted(kt, ec, side="right")  # tops <= e
    e2, e3 = ec * ec, ec**3
    vb = -nb[ib] * e3 / 3 + s2b[ib] * e2 + s1b[ib] * ec + s0b[ib]
    vt = -nt[it] * e3 / 3 + s2t[it] * e2 + s1t[it] * ec + s0t[it]
    return math.pi * (vb - vt)


def bed_surface(
    pos: np.ndarray, rad: np.ndarray, z_floor: float, area: float, window: float | None = None
) -> tuple[float, float]:
    """Surface height by the half-bulk-solid-fraction rule (see module docstring). Returns (z_s, window)."""
    z = pos[:, 2]
    z_top = float((z + rad).max())
    w = float(window) if window is not None else _d90_volume(rad)
    if not (w > 0):
        raise SectionsError(f"surface_window: {w} must be > 0 m")
    lo = min(z_floor, float((z - rad).min()))
    zc = np.linspace(lo, z_top, 2001)
    cum = _cumulative_volume(z, rad, np.concatenate([zc + w / 2, zc - w / 2]))
    win = (cum[: len(zc)] - cum[len(zc) :]) / (area * w)
    inner = (zc >= z_floor + w) & (zc <= z_top - 2 * w)
    phi_b = float(np.median(win[inner])) if inner.sum() >= 5 else float(win.max())
    if phi_b <= 0:
        return z_top, w
    above = np.nonzero(win >= 0.5 * phi_b)[0]
    k = int(above[-1])
    if k + 1 >= len(zc):
        return z_top, w
    # linear interpolation of the crossing between zc[k] (>= half) and zc[k+1] (< half)
    f0, f1 = win[k] - 0.5 * phi_b, win[k + 1] - 0.5 * phi_b
    t = f0 / (f0 - f1) if f0 != f1 else 0.0
    return float(zc[k] + t * (zc[k + 1] - zc[k])), w


def bed_geometry(snapshot, surface: float | str = "auto", surface_window: float | None = None) -> BedGeometry:
    """Container footprint, floor, grain top and bed surface of a snapshot."""
    pos, rad = _check_snapshot(snapshot)
    container = getattr(snapshot, "container", None)
    kind, lo, hi, center, R = _footprint(container, pos, rad)
    z_floor = lo[2] if lo[2] is not None else float((pos[:, 2] - rad).min())
    z_top = float((pos[:, 2] + rad).max())
    if kind == "cylinder":
        area = math.pi * R * R
    else:
        area = (hi[0] - lo[0]) * (hi[1] - lo[1])
    if isinstance(surface, str):
        if surface != "auto":
            raise SectionsError(f"surface: {surface!r} is not allowed (allowed: 'auto' or a height in m)")
        zs, w = bed_surface(pos, rad, z_floor, area, surface_window)
        method = "half-bulk-solid-fraction"
    else:
        zs = float(surface)
        w = float(surface_window) if surface_window is not None else None  # not used
        method = "given"
        # a surface above the container (or, open at the top, above the highest grain) only adds empty
        # space: 100 m in a 0.3 m box gave a mean planar porosity of 1.0 without a word
        z_max = max(z_top, hi[2]) if hi[2] is not None and math.isfinite(hi[2]) else z_top
        if not (z_floor < zs <= z_max):
            raise SectionsError(
                f"surface: {zs} m is outside the bed (allowed: above the floor z_floor = {z_floor:.6g} m and "
                f"at most {z_max:.6g} m, the top of the container or of the highest grain)"
            )
    hi = [hi[0], hi[1], zs]
    lo = [lo[0], lo[1], z_floor]
    per = _periodic_of(container) if kind == "box" else (False, False)
    return BedGeometry(
        kind, tuple(lo), tuple(hi), center, R, float(z_floor), z_top, float(zs), method, w, per
    )


def _periodic_of(container) -> tuple[bool, bool]:
    per = tuple(getattr(container, "periodic", ()) or ())
    return ("x" in per, "y" in per)


def _wrap(pos: np.ndarray, geom: BedGeometry) -> np.ndarray:
    """Positions wrapped into the period [lo, hi) on the periodic axes (a copy when any)."""
    if not any(geom.periodic):
        return pos
    pos = pos.copy()
    for d in (0, 1):
        if geom.periodic[d]:
            lo, length = geom.lo[d], geom.hi[d] - geom.lo[d]
            w = lo + np.mod(pos[:, d] - lo, length)
            w[w >= lo + length] = lo
            pos[:, d] = w
    return pos


def _clip_bounds(geom: BedGeometry, d: int, lo: float, hi: float) -> tuple[float, float]:
    """Clipping bounds along lateral axis d: (lo, hi), or a period wider each side on a periodic axis (a
    wrapped sphere reaches less than half a period past the seam: never clipped there)."""
    if d < 2 and geom.periodic[d]:
        length = geom.hi[d] - geom.lo[d]
        return geom.lo[d] - length, geom.hi[d] + length
    return lo, hi


def _periodic_images(pos: np.ndarray, rad: np.ndarray, geom: BedGeometry, ax: int):
    """For planes normal to a periodic axis ``ax``: the spheres plus the images (shifted by ∓ one period)
    of those poking through the upper / lower face; returns (pos, rad, index of the sphere each row is)."""
    idx = np.arange(len(rad))
    if ax > 1 or not geom.periodic[ax]:
        return pos, rad, idx
    lo, hi = geom.lo[ax], geom.hi[ax]
    length = hi - lo
    up = np.nonzero(pos[:, ax] + rad > hi)[0]
    down = np.nonzero(pos[:, ax] - rad < lo)[0]
    p_up, p_down = pos[up].copy(), pos[down].copy()
    p_up[:, ax] -= length
    p_down[:, ax] += length
    return (
        np.concatenate([pos, p_up, p_down]),
        np.concatenate([rad, rad[up], rad[down]]),
        np.concatenate([idx, up, down]),
    )
