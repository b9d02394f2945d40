"""The ``[[stages]]`` of a scenario: insert, settle, vibrate, run."""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

from pydantic import (
    Field,
    model_validator,
)

from ..grains.distributions import GSD
from ._base import MAX_GRAINS, NonNeg, Pos, Vec3, _Model
from .geometry import Region


class _Stage(_Model):
    name: str | None = None


class InsertStage(_Stage):
    """Random sequential insertion of a sampled grain list into a region.

    Amount: exactly one of ``count`` (grains), ``mass`` (kg of solid) or ``bed_height`` (m): the grain
    count for a bed height is estimated from ``assumed_porosity`` (solid volume = height · container
    cross-section · (1 − porosity)); the settled bed's height differs by as much as its real porosity differs.

    ``region`` defaults to the container above the current bed (top of the highest grain at the stage
    start) up to the container's top. ``mode = "at_once"`` inserts the whole list, retrying the grains that
    did not fit after short settling chunks; ``mode = "rate"`` spreads the list evenly over ``duration`` (s)
    in ``batches`` batches (default: one every 0.02 s).
    """

    type: Literal["insert"]
    material: str | None = None
    gsd: GSD
    count: Annotated[int | None, Field(ge=1, le=MAX_GRAINS)] = None
    mass: Annotated[float | None, Field(gt=0)] = None
    bed_height: Annotated[float | None, Field(gt=0)] = None
    assumed_porosity: Annotated[float, Field(ge=0.2, le=0.7)] = 0.40
    region: Region | None = None
    mode: Literal["at_once", "rate"] = "at_once"
    duration: Annotated[float | None, Field(gt=0)] = None
    batches: Annotated[int | None, Field(ge=1)] = None
    velocity: Vec3 = (0.0, 0.0, 0.0)
    max_attempts: Annotated[int, Field(ge=1, le=1_000_000)] = 2000
    max_retries: Annotated[int, Field(ge=0, le=100_000)] = 200
    """at_once: settling chunks to wait for room before giving up on the grains that do not fit"""

    @model_validator(mode="after")
    def _amount(self) -> InsertStage:
        given = [k for k in ("count", "mass", "bed_height") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one amount: count (grains), mass (kg) or bed_height (m)"
                + (f"; got {', '.join(given)}" if given else "")
            )
        if self.mode == "rate" and self.duration is None:
            raise ValueError('mode = "rate" needs duration (s) over which to feed the grains')
        if self.mode == "at_once" and (self.duration is not None or self.batches is not None):
            raise ValueError('duration and batches apply to mode = "rate" only')
        return self

    def n_batches(self) -> int:
        if self.batches is not None:
            return self.batches
        return max(1, round((self.duration or 0.0) / 0.02))


class SettleStage(_Stage):
    """Run until the bed is at rest, checked after each chunk once ``min_time`` has passed, or until
    ``max_time`` (s).

    At rest means, by default, both of

    * the mean kinetic energy per grain (translational + rotational) is below that of the stage's
      mean-mass grain moving at 1 mm/s (a mass-weighted condition: in a mixture it is dominated by the
      heaviest grains), and
    * the root-mean-square translational speed over the grains, unweighted by mass,
      ``sqrt(mean |v|²)``, is below 1 mm/s (a number-weighted condition: it sees the fines, which are
      the majority by count in gravel + fines; a fraction ``q`` of the grains still moving at ``u``
      gives ``u·sqrt(q)``, so 2 cm/s fines keep it open while more than 0.25 % of the grains move,
      but a single rattler among thousands does not, unlike a maximum).

    Giving ``ke_per_particle`` (J) and/or ``rms_speed`` (m/s) replaces the default criterion by the
    given condition(s) only: ``ke_per_particle`` alone is the kinetic-energy test as before (no speed
    condition), ``rms_speed`` alone the speed test only, both give both. The same test runs on every
    engine (native driver; LIGGGHTS and LAMMPS input scripts)."""

    type: Literal["settle"]
    ke_per_particle: Annotated[float | None, Field(gt=0)] = None
    rms_speed: Annotated[float | None, Field(gt=0, le=10.0)] = None
    max_time: Pos = 5.0
    min_time: NonNeg = 0.0
    fail_if_unsettled: bool = False

    #: reference speed of the default criterion (m/s)
    REFERENCE_SPEED: ClassVar[float] = 1e-3

    def thresholds(self, mean_mass: float) -> tuple[float | None, float | None]:
        """``(ke_per_particle J, rms_speed m/s)`` the stage must get below; ``None``: no such condition.
        ``mean_mass`` (kg) is the mean grain mass, used by the default kinetic-energy threshold."""
        if self.ke_per_particle is None and self.rms_speed is None:
            return 0.5 * mean_mass * self.REFERENCE_SPEED**2, self.REFERENCE_SPEED
        return self.ke_per_particle, self.rms_speed

    def at_rest(self, mean_mass: float, ke_per_grain: float, rms_speed: float) -> bool:
        """The criterion on one state: mean kinetic energy per grain ``ke_per_grain`` (J) and rms speed
        over the grains ``rms_speed`` (m/s) below their :meth:`thresholds` (a condition that does not
        apply is met)."""
        ke_thr, v_thr = self.thresholds(mean_mass)
        return (ke_thr is None or ke_per_grain < ke_thr) and (v_thr is None or rms_speed < v_thr)


class VibrateStage(_Stage):
    """Sinusoidal motion of all walls: offset = amplitude · sin(2π t / period) · axis, for ``duration``."""

    type: Literal["vibrate"]
    amplitude: Annotated[float, Field(gt=0, le=1.0)] = 0.001
    period: Annotated[float, Field(gt=0, le=100.0)] = 0.06
    axis: Literal["x", "y", "z"] | Vec3 = "z"
    duration: Pos

    def axis_vector(self) -> Vec3:
        if isinstance(self.axis, str):
            return {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[self.axis]
        n = math.sqrt(sum(a * a for a in self.axis))
        return tuple(a / n for a in self.axis)


class RunStage(_Stage):
    """Run for ``duration`` (s) of simulated time."""

    type: Literal["run"]
    duration: Pos


Stage = Annotated[InsertStage | SettleStage | VibrateStage | RunStage, Field(discriminator="type")]
