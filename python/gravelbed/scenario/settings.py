"""Scenario tables other than geometry and stages: ``[simulation]``, ``[[materials]]``, ``[fluid]``,
``[output]``; the Rayleigh time of a material."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BeforeValidator,
    Field,
)

from ._base import MAX_DENSITY, Vec3, _Model


class SimulationSettings(_Model):
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    dt: Annotated[float | None, Field(gt=0)] = None
    rayleigh_fraction: Annotated[float, Field(gt=0, le=0.2)] = 0.15
    threads: Annotated[int | None, Field(ge=1, le=1024)] = None
    skin: Annotated[float | None, Field(gt=0)] = None
    limit_force: bool = False
    # opt-in: blow-up when an overlap exceeds this fraction of the smaller radius (2 = one sphere inside
    # the other). Off by default: soft (E 5 MPa) fines under 10 mm gravel reach ~1 physically (same in
    # LIGGGHTS). The default safety test stops a run when a contact closes faster than half the smaller
    # radius per step, a grain's state is not finite or a grain leaves the container.
    max_overlap_fraction: Annotated[float | None, Field(gt=0, le=2.0)] = None
    rolling_model: Literal["none", "cdt", "epsd"] = "none"
    gravity: Vec3 = (0.0, 0.0, -9.81)
    chunk_time: Annotated[float, Field(gt=0, le=10.0)] = 0.005
    """simulated time between kinetic-energy checks, progress updates and possible checkpoints (s)"""


class Material(_Model):
    name: Annotated[str, Field(min_length=1)]
    density: Annotated[float, Field(gt=0, le=MAX_DENSITY)] = 2350.0
    youngs_modulus: Annotated[float, Field(gt=0, le=1e13)] = 5.0e6
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] = 0.45
    restitution: Annotated[float, Field(gt=0, le=1.0)] = 0.4
    friction: Annotated[float, Field(ge=0, le=10.0)] = 0.35
    rolling_friction: Annotated[float, Field(ge=0, le=10.0)] = 0.0
    rolling_damping: Annotated[float, Field(ge=0, le=100.0)] = 0.0
    """viscous damping ratio of the epsd rolling model (LIGGGHTS coefficientRollingViscousDamping)"""


def rayleigh_time(radius: float, density: float, youngs_modulus: float, poisson_ratio: float) -> float:
    """T_R = π R √(ρ/G) / (0.1631 ν + 0.8766), G = E / (2(1+ν))."""
    g = youngs_modulus / (2.0 * (1.0 + poisson_ratio))
    return math.pi * radius * math.sqrt(density / g) / (0.1631 * poisson_ratio + 0.8766)


class Fluid(_Model):
    """Quiescent fluid filling the container: buoyancy, and Schiller–Naumann drag if ``drag``."""

    density: Annotated[float, Field(gt=0, le=1e5)] = 1000.0
    dynamic_viscosity: Annotated[float, Field(gt=0, le=1e3)] = 1.0e-3
    drag: bool = False


def _plain_file_name(v: Any) -> Any:
    """An output name must be a plain file name inside the output folder: no folder part, no '..', not
    absolute, no control character (checked before the type, so the message says what is wrong)."""
    if isinstance(v, str):
        if v in ("", ".", "..") or "/" in v or "\\" in v or not v.isprintable() or Path(v).is_absolute():
            raise ValueError(
                "must be a plain file name inside the output folder (no '/', '\\', '..', absolute path)"
            )
        if len(v.encode("utf-8")) > 200:
            raise ValueError("must be at most 200 bytes long")
    return v


FileName = Annotated[str, BeforeValidator(_plain_file_name)]


class Output(_Model):
    snapshot: FileName = "snapshot.h5"
    checkpoint: FileName = "checkpoint.gbck"
    checkpoint_interval: Annotated[float, Field(gt=0)] = 60.0
    checkpoint_clock: Literal["wall", "simulated"] = "wall"
    """interval in seconds of wall-clock time, or of simulated time; checkpoints also at every stage end"""
