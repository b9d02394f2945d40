"""The simulation box of a peer run: the container's periodic axes, the ``boundary`` line, positions
wrapped into the period (and their images across it), and the padded domain bounds."""

from __future__ import annotations

import numpy as np

from .state import InitialState

__all__ = ["periodic_axes", "boundary_line", "wrap_periodic", "periodic_images", "domain_bounds"]


def periodic_axes(container) -> tuple[bool, bool, bool]:
    """(x, y, z) periodic flags of a scenario or snapshot container (none for a cylinder)."""
    f = getattr(container, "periodic_axes", None)
    return tuple(bool(v) for v in f()) if f is not None else (False, False, False)


def boundary_line(container) -> str:
    """``boundary p p f`` (``p f f``, ``f p f``, ``f f f``): periodic on the container's periodic axes."""
    return "boundary " + " ".join("p" if p else "f" for p in periodic_axes(container))


def wrap_periodic(container, positions: np.ndarray) -> np.ndarray:
    """Positions wrapped into [lo, hi) on the container's periodic axes (a copy; others unchanged)."""
    pos = np.array(positions, dtype=float, copy=True).reshape(-1, 3)
    for d, p in enumerate(periodic_axes(container)):
        if p and len(pos):
            lo, length = container.lo[d], container.hi[d] - container.lo[d]
            w = lo + np.mod(pos[:, d] - lo, length)
            w[w >= lo + length] = lo  # np.mod of a tiny negative can round up to the length
            pos[:, d] = w
    return pos


def periodic_images(container, positions: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spheres wrapped into the period plus the periodic images of those poking through a periodic face
    (all shift combinations for two periodic axes), for point-in-solid tests near the seam."""
    pos = wrap_periodic(container, positions)
    rad = np.asarray(radii, float)
    out_p, out_r = [pos], [rad]
    per = periodic_axes(container)
    shifts = [(sx, sy) for sx in (-1, 0, 1) for sy in (-1, 0, 1) if (sx, sy) != (0, 0)]
    for sx, sy in shifts:
        if (sx and not per[0]) or (sy and not per[1]):
            continue
        keep = np.ones(len(rad), dtype=bool)
        shift = np.zeros(3)
        for d, s_ in ((0, sx), (1, sy)):
            if s_ == 0:
                continue
            length = container.hi[d] - container.lo[d]
            # image at +L of a sphere through the lower face, at -L of one through the upper face
            keep &= (pos[:, d] - rad < container.lo[d]) if s_ > 0 else (pos[:, d] + rad > container.hi[d])
            shift[d] = s_ * length
        if keep.any():
            out_p.append(pos[keep] + shift)
            out_r.append(rad[keep])
    return np.concatenate(out_p), np.concatenate(out_r)


def domain_bounds(scenario, state: InitialState, extra: float = 0.0) -> tuple[list[float], list[float]]:
    """Simulation box: the container's bounding box padded by two largest diameters (+ ``extra``), and
    above the highest grain; grains that leave it are an error (``thermo_modify lost error``). On a
    periodic axis the box edges are exactly the container's bounds (the period)."""
    c = scenario.container
    if c.kind == "box":
        lo, hi = list(c.lo), list(c.hi)
    else:
        cx, cy = c.center
        lo = [cx - c.radius, cy - c.radius, c.z_lo]
        hi = [cx + c.radius, cy + c.radius, c.z_hi]
    dmax = 2.0 * float(state.radii.max()) if state.n else 0.01
    pad = 2.0 * dmax + extra
    top = max(hi[2], float((state.positions[:, 2] + state.radii).max()) if state.n else hi[2])
    height = hi[2] - lo[2]
    per = periodic_axes(c)
    lo = [lo[0] if per[0] else lo[0] - pad, lo[1] if per[1] else lo[1] - pad, lo[2] - pad]
    hi = [hi[0] if per[0] else hi[0] + pad, hi[1] if per[1] else hi[1] + pad, top + max(pad, 0.25 * height)]
    return lo, hi
