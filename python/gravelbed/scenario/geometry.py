"""``[container]`` (box, optionally laterally periodic, or cylinder) and insertion regions (box, cylinder,
slab): models, the engine JSON of a region, and the fit checks of a region in its container."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import (
    Field,
    field_validator,
    model_serializer,
    model_validator,
)

from ._base import Pos, PosVec3, Vec2, Vec3, _Model


class _ContainerModel(_Model):
    @model_serializer(mode="wrap")
    def _omit_empty_periodic(self, handler):
        # an empty ``periodic`` is left out, so that the JSON (and the fingerprint) of a scenario without
        # periodic axes is what it was before the key existed: its runs and checkpoints stay valid
        d = handler(self)
        if isinstance(d, dict) and not d.get("periodic"):
            d.pop("periodic", None)
        return d


class BoxContainer(_ContainerModel):
    kind: Literal["box"] = "box"
    lo: Vec3 | None = None
    hi: Vec3 | None = None
    size: PosVec3 | None = None
    """shorthand for lo = (0, 0, 0), hi = size"""
    open_top: bool = True
    wall_material: str | None = None
    """name of the wall material (default: the first material)"""
    periodic: list[str] = []
    """laterally periodic axes, any of ``["x", "y"]`` (default none): no walls on those axes, the box
    ``[lo, hi)`` is one period (grains wrap, contacts act across the seam). Each period must exceed
    2 (d_max + skin). Engines: native; LIGGGHTS and LAMMPS as ``boundary p p f`` (``p f f``, ...)."""

    @field_validator("periodic")
    @classmethod
    def _axes(cls, v: list[str]) -> list[str]:
        for k, ax in enumerate(v):
            if ax not in ("x", "y"):
                raise ValueError(
                    f"entry {k} is {ax!r}: allowed axes are 'x' and 'y' (z has the floor and the open top)"
                )
            if ax in v[:k]:
                raise ValueError(f"axis {ax!r} given twice; list each of 'x', 'y' at most once")
        return v

    @model_validator(mode="after")
    def _geom(self) -> BoxContainer:
        if self.size is not None:
            if self.lo is not None or self.hi is not None:
                raise ValueError("give either size or lo/hi, not both")
            self.lo, self.hi = (0.0, 0.0, 0.0), tuple(float(s) for s in self.size)
            self.size = None
        if self.lo is None or self.hi is None:
            raise ValueError("a box needs lo and hi (or size)")
        for ax, a, b in zip("xyz", self.lo, self.hi, strict=True):
            if not b > a:
                raise ValueError(f"hi.{ax} = {b} must be larger than lo.{ax} = {a}")
        return self

    @property
    def z_lo(self) -> float:
        return self.lo[2]

    @property
    def z_hi(self) -> float:
        return self.hi[2]

    def cross_section_area(self) -> float:
        return (self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1])

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        """(x, y, z) periodic flags."""
        return ("x" in self.periodic, "y" in self.periodic, False)

    def engine_json(self) -> dict:
        d = {"kind": "box", "lo": list(self.lo), "hi": list(self.hi), "open_top": self.open_top}
        if self.periodic:
            d["periodic"] = sorted(self.periodic)
        return d


class CylinderContainer(_ContainerModel):
    kind: Literal["cylinder"] = "cylinder"
    radius: Pos
    height: Pos
    center: Vec2 = (0.0, 0.0)
    z_lo: float = 0.0
    open_top: bool = True
    wall_material: str | None = None
    periodic: list[str] = []
    """not available for a cylinder (refused unless empty)"""

    @field_validator("periodic")
    @classmethod
    def _no_periodic(cls, v: list[str]) -> list[str]:
        if v:
            raise ValueError("periodic boundaries need kind = 'box' (a cylinder has a wall all round)")
        return v

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        """(x, y, z) periodic flags: none for a cylinder."""
        return (False, False, False)

    @property
    def z_hi(self) -> float:
        return self.z_lo + self.height

    def cross_section_area(self) -> float:
        return math.pi * self.radius**2

    def engine_json(self) -> dict:
        return {
            "kind": "cylinder",
            "center": list(self.center),
            "radius": self.radius,
            "z_lo": self.z_lo,
            "z_hi": self.z_hi,
            "open_top": self.open_top,
        }


Container = Annotated[BoxContainer | CylinderContainer, Field(discriminator="kind")]


class BoxRegion(_Model):
    kind: Literal["box"] = "box"
    lo: Vec3
    hi: Vec3

    @model_validator(mode="after")
    def _geom(self) -> BoxRegion:
        for ax, a, b in zip("xyz", self.lo, self.hi, strict=True):
            if not b > a:
                raise ValueError(f"hi.{ax} = {b} must be larger than lo.{ax} = {a}")
        return self


class CylinderRegion(_Model):
    kind: Literal["cylinder"] = "cylinder"
    center: Vec2
    radius: Pos
    z_lo: float
    z_hi: float

    @model_validator(mode="after")
    def _geom(self) -> CylinderRegion:
        if not self.z_hi > self.z_lo:
            raise ValueError(f"z_hi = {self.z_hi} must be larger than z_lo = {self.z_lo}")
        return self


class SlabRegion(_Model):
    """The container's whole cross-section between two heights."""

    kind: Literal["slab"] = "slab"
    z_lo: float
    z_hi: float

    @model_validator(mode="after")
    def _geom(self) -> SlabRegion:
        if not self.z_hi > self.z_lo:
            raise ValueError(f"z_hi = {self.z_hi} must be larger than z_lo = {self.z_lo}")
        return self


Region = Annotated[BoxRegion | CylinderRegion | SlabRegion, Field(discriminator="kind")]


def region_engine_json(region, container) -> dict:
    """The engine's Region (box | cylinder) for a scenario region; a slab becomes the container's section."""
    if isinstance(region, BoxRegion):
        return {"kind": "box", "lo": list(region.lo), "hi": list(region.hi)}
    if isinstance(region, CylinderRegion):
        return {
            "kind": "cylinder",
            "center": list(region.center),
            "radius": region.radius,
            "z_lo": region.z_lo,
            "z_hi": region.z_hi,
        }
    if isinstance(container, BoxContainer):
        return {
            "kind": "box",
            "lo": [container.lo[0], container.lo[1], region.z_lo],
            "hi": [container.hi[0], container.hi[1], region.z_hi],
        }
    return {
        "kind": "cylinder",
        "center": list(container.center),
        "radius": container.radius,
        "z_lo": region.z_lo,
        "z_hi": region.z_hi,
    }


def _container_min_width(c) -> float:
    if isinstance(c, BoxContainer):
        return min(c.hi[0] - c.lo[0], c.hi[1] - c.lo[1], c.hi[2] - c.lo[2])
    return min(2 * c.radius, c.height)


def _region_min_extent(r, c) -> float:
    if isinstance(r, BoxRegion):
        return min(h - lo for lo, h in zip(r.lo, r.hi, strict=True))
    if isinstance(r, CylinderRegion):
        return min(2 * r.radius, r.z_hi - r.z_lo)
    return min(_container_min_width(c), r.z_hi - r.z_lo)


def _region_inside(r, c, tol: float = 1e-9) -> str | None:
    """None if region r lies inside container c, else a message."""
    zlo, zhi = c.z_lo, c.z_hi
    if isinstance(r, BoxRegion):
        rz = (r.lo[2], r.hi[2])
    else:
        rz = (r.z_lo, r.z_hi)
    if rz[0] < zlo - tol or rz[1] > zhi + tol:
        return f"z range [{rz[0]:g}, {rz[1]:g}] m is outside the container's [{zlo:g}, {zhi:g}] m"
    if isinstance(r, SlabRegion):
        return None
    if isinstance(c, BoxContainer):
        if isinstance(r, BoxRegion):
            lo, hi = r.lo[:2], r.hi[:2]
        else:
            lo = (r.center[0] - r.radius, r.center[1] - r.radius)
            hi = (r.center[0] + r.radius, r.center[1] + r.radius)
        for k, ax in enumerate("xy"):
            if lo[k] < c.lo[k] - tol or hi[k] > c.hi[k] + tol:
                return (
                    f"{ax} range [{lo[k]:g}, {hi[k]:g}] m is outside the container's "
                    f"[{c.lo[k]:g}, {c.hi[k]:g}] m"
                )
        return None
    cx, cy = c.center
    if isinstance(r, BoxRegion):
        far = max(math.hypot(x - cx, y - cy) for x in (r.lo[0], r.hi[0]) for y in (r.lo[1], r.hi[1]))
    else:
        far = math.hypot(r.center[0] - cx, r.center[1] - cy) + r.radius
    if far > c.radius + tol:
        return f"reaches {far:g} m from the cylinder axis, beyond its radius {c.radius:g} m"
    return None
