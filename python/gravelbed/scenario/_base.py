"""The shared base of the scenario models: strict pydantic settings, vector types, limits."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
)


def _as_tuple(v: Any) -> Any:
    """TOML arrays arrive as lists; the strict models take fixed-length vectors as tuples."""
    return tuple(v) if isinstance(v, list) else v


Pos = Annotated[float, Field(gt=0)]
NonNeg = Annotated[float, Field(ge=0)]
Vec3 = Annotated[tuple[float, float, float], BeforeValidator(_as_tuple)]
Vec2 = Annotated[tuple[float, float], BeforeValidator(_as_tuple)]
PosVec3 = Annotated[tuple[Pos, Pos, Pos], BeforeValidator(_as_tuple)]

#: the most grains one insert stage may ask for (by count, or estimated from mass or bed_height)
MAX_GRAINS = 100_000_000

#: the densest grain material (kg/m³) a scenario's ``[[materials]]`` (and ``gravelbed import --density``) take
MAX_DENSITY = 1e5


class _Model(BaseModel):
    # strict: no coercion (count = true or "100" is refused, not read as 1 or 100); finite: NaN and inf are
    # refused at validation, where the field can be named, instead of failing later in the engine
    model_config = ConfigDict(extra="forbid", validate_default=True, strict=True, allow_inf_nan=False)
